"""The figure of an atlas: the structure class of every cell over the parameter plane.

`plot_atlas(records, grid, path)` draws each cell as a tile coloured by the structure class of its
best extremal (`pmp_shoot.atlas.records.structure_class`): blues for totally bang-bang (darker
with more switches; the switch count written in the tile), oranges for bang-singular (the number
of singular arcs written; "r" marks a regularized limit, "*" a cell with several extremals),
purple for chattering, greens for smooth controls, light grey with a
cross for a cell without a converged extremal (hatched in the colour of the transcription's
structure when it has one).  On top: the structure-change lines (solid black, thick where the
class changes) and the best-branch-change lines (dashed red) between neighbouring cells, t_f (or
the cost when t_f is fixed) as labelled contours, the marked slices and points (e.g. the paper's
two slices) and a legend.  A one-parameter atlas is drawn as one row of tiles under a plot of
t_f (or the cost) against the parameter.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .figures import pyplot, save_figure, tex

_FAILED = "#e6e6e6"
_CHATTER = "#8e5cb8"


def _best(rec: Mapping[str, Any]) -> Mapping[str, Any] | None:
    return next((b for b in rec.get("branches") or [] if b.get("best")), None)


def _shade(cmap, k: int, kmax: int, lo: float = 0.28, hi: float = 0.85):
    """The colour of count k among 0..kmax on the lighter-to-darker range of ``cmap``."""
    return cmap(lo + (hi - lo) * (k / kmax if kmax > 0 else 0.5))


def _edges(values: Sequence[float]) -> np.ndarray:
    """Tile edges around the cell values (midpoints; the outer ones half a step out)."""
    v = np.asarray(values, float)
    order = np.argsort(v)
    s = v[order]
    if len(s) == 1:
        w = 0.5 * max(abs(s[0]), 1.0) * 0.1
        return np.array([s[0] - w, s[0] + w])
    mid = 0.5 * (s[1:] + s[:-1])
    return np.concatenate([[s[0] - (mid[0] - s[0])], mid, [s[-1] + (s[-1] - mid[-1])]])


def _tile(edges: np.ndarray, values: Sequence[float], k: int) -> tuple[float, float]:
    order = np.argsort(np.asarray(values, float))
    r = int(np.flatnonzero(order == k)[0])
    return float(edges[r]), float(edges[r + 1])


def _colours(records: Sequence[Mapping[str, Any]], plt) -> dict[str, Any]:
    """A colour for every class key of the atlas (``bang-bang:14``, ``bang-singular:4``, ...)."""
    bb = sorted({int(r["switches"]) for r in records if r.get("structure_class") == "bang-bang"
                 and r.get("switches") is not None})
    bs = sorted({int(r.get("singular_arcs") or 0) for r in records if r.get("structure_class") == "bang-singular"})
    out: dict[str, Any] = {"chattering": _CHATTER, "failed": _FAILED, "smooth": plt.cm.Greens(0.45),
                           "saturated": plt.cm.Greens(0.75)}
    for k, n in enumerate(bb):
        out[f"bang-bang:{n}"] = _shade(plt.cm.Blues, k, len(bb) - 1)
    for k, n in enumerate(bs):
        out[f"bang-singular:{n}"] = _shade(plt.cm.Oranges, k, len(bs) - 1, 0.35, 0.8)
    return out


def _key(rec: Mapping[str, Any]) -> str:
    cls = rec.get("structure_class", "failed")
    if cls == "bang-bang" and rec.get("switches") is not None:
        return f"bang-bang:{int(rec['switches'])}"
    if cls == "bang-singular":
        return f"bang-singular:{int(rec.get('singular_arcs') or 0)}"
    return str(cls)


def _estimate_key(rec: Mapping[str, Any]) -> str | None:
    est = rec.get("estimate") or {}
    cls = est.get("class")
    if not cls or cls == "failed":
        return None
    if cls == "bang-bang":
        return f"bang-bang:{est.get('switches')}"
    if cls == "bang-singular":
        return f"bang-singular:{est.get('singular_arcs')}"
    return str(cls)


def _legend_label(key: str) -> str:
    cls, _, n = key.partition(":")
    if cls == "bang-bang":
        return f"bang-bang, {n} switch{'es' if n != '1' else ''}"
    if cls == "bang-singular":
        return f"bang-singular, {n} singular arc{'s' if n != '1' else ''}"
    return {"failed": "no converged extremal", "chattering": "chattering (switches accumulate)",
            "smooth": "smooth", "saturated": "smooth with saturated arcs"}.get(cls, cls)


def plot_atlas(records: Sequence[Mapping[str, Any]], grid: Any, path: str | Path, *,
               boundaries: Sequence[Mapping[str, Any]] = (), marks: Sequence[tuple[str, float, str]] = (),
               points: Sequence[tuple[Mapping[str, float], str]] = (), title: str = "", tf_free: bool = True
               ) -> Path:
    """The atlas figure (module docstring); returns ``path``.  ``tf_free``: contour t_f (else the cost)."""
    plt = pyplot()
    from matplotlib.lines import Line2D  # matplotlib: the plots layer's own dependency, imported when drawing
    from matplotlib.patches import Patch, Rectangle

    by_key = {r["key"]: r for r in records}
    names = list(grid.names)
    axes_values = [list(a.values) for a in grid.axes]
    two = len(names) == 2
    colours = _colours(records, plt)
    quantity, qlabel = ("tf", "$t_f$") if tf_free else ("cost", "cost")
    if two:
        fig, ax = plt.subplots(figsize=(11.5, 7.8))
        top = None
    else:
        fig, (top, ax) = plt.subplots(2, 1, figsize=(10.5, 5.6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    ex = _edges(axes_values[0])
    ey = _edges(axes_values[1]) if two else np.array([0.0, 1.0])
    used: dict[str, Any] = {}
    hatched = False
    many = grid.size > 150
    for cell in grid.cells():
        rec = by_key.get(cell.key)
        x0, x1 = _tile(ex, axes_values[0], cell.index[0])
        y0, y1 = _tile(ey, axes_values[1], cell.index[1]) if two else (0.0, 1.0)
        if rec is None:
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="white", edgecolor="#bbbbbb", lw=0.4))
            continue
        key = _key(rec)
        colour = colours.get(key, _FAILED)
        used[key] = colour
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=colour, edgecolor="white", lw=0.6))
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        if key == "failed":
            est = _estimate_key(rec)
            if est is not None and est in colours:
                ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="none", edgecolor=colours[est],
                                       hatch="////", lw=0.0))
                hatched = True
            ax.plot([cx], [cy], marker="x", color="#777777", ms=5 if many else 7, mew=1.0)
            continue
        text = ""
        if rec.get("structure_class") == "bang-bang":
            text = str(rec.get("switches"))
        elif rec.get("structure_class") == "bang-singular":
            text = f"S{rec.get('singular_arcs')}"
        elif rec.get("structure_class") == "chattering":
            text = "C"
        best = _best(rec) or {}
        if best.get("kind") == "regularized":
            text += "r"
        n_br = sum(1 for b in rec.get("branches") or [] if b.get("converged"))
        if n_br > 1:
            text += "*"
        if text:
            dark = rec.get("structure_class") in ("bang-singular", "chattering") or _darkness(colour) > 0.55
            ax.text(cx, cy, text, ha="center", va="center", fontsize=6 if many else 8, zorder=10,
                    color="white" if dark else "black",
                    bbox=dict(boxstyle="round,pad=0.12", fc=colour, ec="none", alpha=0.9))
    # boundaries between neighbouring cells: the shared tile edge
    for b in boundaries:
        if b["kind"] == "branch" and b.get("change") != "exchange":
            continue
        ka, kb = (by_key.get(k) for k in b["cells"])
        if ka is None or kb is None:
            continue
        ia, ib = ka["index"], kb["index"]
        axis = 0 if ia[0] != ib[0] else 1
        if axis == 0:
            xa = _tile(ex, axes_values[0], max(ia[0], ib[0]) if axes_values[0][ib[0]] > axes_values[0][ia[0]]
                       else min(ia[0], ib[0]))
            xm = xa[0]
            ys = _tile(ey, axes_values[1], ia[1]) if two else (0.0, 1.0)
            seg = ([xm, xm], list(ys))
        else:
            ya = _tile(ey, axes_values[1], max(ia[1], ib[1]) if axes_values[1][ib[1]] > axes_values[1][ia[1]]
                       else min(ia[1], ib[1]))
            seg = (list(_tile(ex, axes_values[0], ia[0])), [ya[0], ya[0]])
        if b["kind"] == "structure":
            ax.plot(*seg, color="black", lw=2.4 if b.get("class_change") else 0.9, solid_capstyle="butt", zorder=4)
        else:
            ax.plot(*seg, color="#d62728", lw=2.0, ls=(0, (3, 2)), zorder=5)
    # t_f (or cost) contours
    if two:
        Z = np.full((len(axes_values[1]), len(axes_values[0])), np.nan)
        for cell in grid.cells():
            rec = by_key.get(cell.key)
            if rec and rec.get("converged") and rec.get(quantity) is not None:
                Z[cell.index[1], cell.index[0]] = float(rec[quantity])
        X, Y = np.meshgrid(axes_values[0], axes_values[1])
        finite = np.isfinite(Z)
        if finite.sum() >= 4 and len(axes_values[0]) > 1 and len(axes_values[1]) > 1 and np.nanmax(Z) > np.nanmin(Z):
            Zm = np.ma.masked_invalid(Z)
            cs = ax.contour(X, Y, Zm, levels=_levels(Z[finite]), colors="#333333", linewidths=0.8, alpha=0.85,
                            zorder=6)
            ax.clabel(cs, fmt="%.4g", fontsize=7, inline=True)
    else:
        xs = [c.parameters[names[0]] for c in grid.cells() if (by_key.get(c.key) or {}).get("converged")]
        ys = [by_key[c.key][quantity] for c in grid.cells() if (by_key.get(c.key) or {}).get("converged")]
        top.plot(xs, ys, "o-", color="k", ms=3, lw=1.0)
        top.set_ylabel(qlabel)
        top.grid(alpha=0.3)
        ax.set_yticks([])
    # marks (the slices and points inside the plane only)
    handles = []

    def inside_x(v: float) -> bool:
        return bool(ex.min() <= v <= ex.max())

    def inside_y(v: float) -> bool:
        return bool(ey.min() <= v <= ey.max())

    for name, value, label in marks:
        style = dict(color="#2ca02c", lw=1.8, ls=(0, (6, 2, 1, 2)), zorder=3.5, alpha=0.9)
        if name == names[0] and inside_x(value):
            ax.axvline(value, **style)
            if top is not None:
                top.axvline(value, **style)
        elif two and name == names[1] and inside_y(value):
            ax.axhline(value, **style)
        else:
            continue
        handles.append(Line2D([], [], **style, label=label or f"{tex(name)} = {value:g}"))
    for values, label in points:
        if two and all(n in values for n in names) and inside_x(values[names[0]]) and inside_y(values[names[1]]):
            ax.plot([values[names[0]]], [values[names[1]]], marker="*", ms=14, color="#2ca02c", mec="black",
                    zorder=8)
            handles.append(Line2D([], [], marker="*", ms=11, color="#2ca02c", mec="black", ls="", label=label))
    located = exchanged = False
    for b in boundaries:
        y = b["at"].get(names[1]) if two else 0.5
        for e in b.get("events") or []:
            if e.get("value") is not None:
                ax.plot([e["value"]], [y], marker="D", ms=4.5, color="white", mec="black", mew=0.8, zorder=9)
                located = True
        if b.get("located"):
            ax.plot([b["located"]["value"]], [y], marker="D", ms=8, color="#d62728", mec="black", mew=1.0, zorder=11)
            exchanged = True
    if located:
        handles.append(Line2D([], [], marker="D", ms=4.5, color="white", mec="black", ls="",
                              label="a structure change located by the continuation"))
    if exchanged:
        handles.append(Line2D([], [], marker="D", ms=7, color="#d62728", mec="black", ls="",
                              label="an exchange of optimality located (the paths' costs cross)"))
    order = sorted(used, key=_order)
    patches = [Patch(facecolor=used[k], edgecolor="#999999", label=_legend_label(k)) for k in order]
    if hatched:
        patches.append(Patch(facecolor=_FAILED, edgecolor="#666666", hatch="////",
                             label="hatched: the transcription's structure"))
    lines = [Line2D([], [], color="black", lw=2.4, label="structure class changes"),
             Line2D([], [], color="black", lw=0.9, label="structure changes within a class"),
             Line2D([], [], color="#d62728", lw=2.0, ls=(0, (3, 2)),
                    label="best branch changes (exchange of optimality)")]
    if two:
        lines.append(Line2D([], [], color="#333333", lw=0.8, label=f"{qlabel} contours"))
    ax.legend(handles=patches + lines + handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              frameon=False, title="tile text: switches, S = singular arcs, C = chattering,\n"
                                   "r = regularized limit, * = several branches",
              title_fontsize=7.5)
    ax.set_xlim(ex.min(), ex.max())
    ax.set_ylim(ey.min(), ey.max())
    ax.set_xlabel(tex(names[0]))
    if two:
        ax.set_ylabel(tex(names[1]))
    fig.suptitle(title or "atlas", fontsize=11)
    return save_figure(fig, path, dpi=130, rect=(0, 0, 1, 0.97))


def _order(key: str) -> tuple[int, int]:
    """The legend's order: by class, then by count."""
    cls, _, n = key.partition(":")
    rank = ("bang-bang", "bang-singular", "chattering", "smooth", "saturated", "failed")
    return (rank.index(cls) if cls in rank else len(rank), int(n) if n.isdigit() else 0)


def _darkness(colour: Any) -> float:
    r, g, b = colour[:3] if not isinstance(colour, str) else (0.5, 0.5, 0.5)
    return 1.0 - (0.299 * r + 0.587 * g + 0.114 * b)


def _levels(z: np.ndarray, n: int = 8) -> np.ndarray:
    """About ``n`` round contour levels inside the range of z."""
    lo, hi = float(np.min(z)), float(np.max(z))
    span = hi - lo
    step = 10 ** math.floor(math.log10(span / n))
    for f in (1, 2, 2.5, 5, 10):
        if span / (f * step) <= n:
            step *= f
            break
    start = math.ceil(lo / step) * step
    return np.arange(start, hi + 1e-12 * max(1.0, abs(hi)), step)
