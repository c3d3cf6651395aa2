"""Figures of continuation paths (the lines of `pmp_shoot.paths.store`).

`plot_path`: the path's main quantity against the parameter (t_f when it is free, else the cost)
with its folds marked, and below it the switching times of every control (the paper's Fig. 6)
or, for a problem without switches, lambda(0) -- structure changes as dashed lines.
`plot_flags`: a regularized homotopy's t_f and the total lengths of its interior runs and
singular pieces (the keys of the singular family's sweep records).  `plot_fig6`: the paper's
Fig. 6 from a bang-bang path in I and regularized sweeps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .figures import pyplot, save_figure, tex


def _points(lines: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [ln for ln in lines if ln.get("phase", "path") == "path" and ln.get("converged", True) is not False]


def plot_path(lines: Sequence[Mapping[str, Any]], path: str | Path, title: str = "",
              events: Sequence[Mapping[str, Any]] | None = None) -> Path:
    """t_f (or the cost) and the switching times (or lambda(0)) against the parameter, in path order."""
    plt = pyplot()
    pts = _points(lines)
    if not pts:
        raise ValueError("no points to plot")
    name = pts[0].get("parameter", "p")
    p = np.array([ln["value"] for ln in pts], float)
    free = any((ln.get("extremal") or {}).get("tf_free", True) for ln in pts[:1])
    key, label = ("tf", "$t_f$") if free and pts[0].get("tf") is not None else ("cost", "cost")
    y = np.array([np.nan if ln.get(key) is None else ln[key] for ln in pts], float)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.5, 9), sharex=True, gridspec_kw={"height_ratios": [1, 2.2]})
    ax1.plot(p, y, "-", color="k", lw=1.2)
    ax1.plot(p, y, ".", color="k", ms=2.5)
    ax1.set_ylabel(label)
    ax1.grid(alpha=0.3)
    switching = {k: v for k, v in (pts[0].get("switching_times") or {}).items()}
    if any(ln.get("switching_times") and any(ln["switching_times"].values()) for ln in pts):
        for k, n in enumerate(switching):
            xs = [ln["value"] for ln in pts for _ in (ln.get("switching_times") or {}).get(n, [])]
            ts = [t for ln in pts for t in (ln.get("switching_times") or {}).get(n, [])]
            ax2.scatter(xs, ts, s=8, color=f"C{k}", marker="so."[k % 3], label=f"switching times of {tex(n)}",
                        linewidths=0)
        if key == "tf":
            ax2.plot(p, y, "-", color="k", lw=0.8, label="$t_f$")
        ax2.set_ylabel("$t$")
    else:
        lam = np.array([ln.get("costate0") or [np.nan] for ln in pts], float)
        for j in range(lam.shape[1]):
            ax2.plot(p, lam[:, j], "-", lw=1.0, label=f"$\\lambda_{{{j + 1}}}(0)$")
        ax2.set_ylabel("$\\lambda(0)$")
    for e in events if events is not None else [e for ln in lines for e in ln.get("events") or []]:
        if e.get("transient") or e.get("value") is None:
            continue
        if e.get("kind") == "fold":
            ax1.axvline(e["value"], color="C3", lw=0.8, ls=":")
            ax1.annotate(f"fold {tex(name)} = {e['value']:.8g}", (e["value"], np.nanmax(y)), fontsize=8, color="C3",
                         ha="right", va="top")
        else:
            for ax in (ax1, ax2):
                ax.axvline(e["value"], color="0.6", lw=0.7, ls="--")
    ax2.set_xlabel(tex(name))
    ax2.legend(loc="best", fontsize=8, markerscale=2)
    ax2.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path, dpi=120)


def plot_flags(lines: Sequence[Mapping[str, Any]], path: str | Path, control: str, eps: float) -> Path:
    """A regularized homotopy: t_f, and the lengths of the interior runs and singular pieces."""
    plt = pyplot()
    pts = sorted(_points(lines), key=lambda ln: ln["value"])
    if not pts:
        raise ValueError("no points to plot")
    name = pts[0].get("parameter", "p")
    x = [ln["value"] for ln in pts]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    ax[0].plot(x, [ln.get("tf") for ln in pts], ".-", ms=3)
    ax[0].set_ylabel("$t_f$")
    ax[1].plot(x, [ln.get("interior_length", np.nan) for ln in pts], ".-", ms=3, label=f"{tex(control)} interior")
    ax[1].plot(x, [ln.get("singular_pieces_length", np.nan) for ln in pts], ".-", ms=3,
               label=f"{tex(control)} = {tex(control + '_sing')} (singular pieces)")
    ax[1].set_ylabel("total length")
    ax[1].legend(fontsize=8)
    for a in ax:
        a.set_xlabel(tex(name))
        a.grid(alpha=0.3)
    fig.suptitle(f"regularized homotopy in {tex(name)} ($\\varepsilon$ = {eps:.1e})")
    return save_figure(fig, path, dpi=100)


def point_value(line: Mapping[str, Any]) -> float:
    """The parameter value of a path line: its ``value`` (lines of the old engine: ``continuation.value``;
    old sweep rows: the parameter's own key)."""
    if "value" in line:
        return float(line["value"])
    if "continuation" in line:
        return float(line["continuation"]["value"])
    return float(line[line.get("param", "I")])


def plot_fig6(path: Sequence[Mapping[str, Any]], changes: Sequence[Mapping[str, Any]],
              sing: Sequence[Mapping[str, Any]], bb16: Sequence[Mapping[str, Any]],
              finest: Mapping[str, Any] | None, out: str | Path) -> Path:
    """The paper's Fig. 6 from our runs (`scripts/fig6_structure.py`): left, t_f(I) of the
    bang-bang branch (``path``: points of the continuation from I = 2) and of the regularized
    branches (``sing``: from I = 0.12, ``bb16``: from the 16-arc extremal), and their differences;
    right, the structure of u3 -- switching times of the bang-bang branch, the singular pieces and
    interior intervals of the regularized branch, the structure changes (``changes``) and the I*
    bracket of the finest eps run (``finest``)."""
    plt = pyplot()
    path = [r for r in path if r.get("phase", "path") == "path"]
    value_of = point_value
    fig = plt.figure(figsize=(16, 6.2))
    gs = fig.add_gridspec(2, 2, width_ratios=[1, 1.45], height_ratios=[1, 1])
    ax_tf, ax_d, ax_s = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[:, 1])
    I_bb = np.array([point_value(r) for r in path])
    tf_bb = np.array([r["tf"] for r in path])
    x_s = np.array([value_of(r) for r in sing])
    tf_s = np.array([r["tf"] for r in sing])
    ax_tf.plot(I_bb, tf_bb, "-", color="C0", lw=2, label="bang-bang branch from Table 1 (continuation)")
    ax_tf.plot(x_s, tf_s, "--", color="C1", lw=1.5, label="regularized branch from $I$ = 0.12")

    def ref(v):
        return np.interp(v, x_s, tf_s)

    ax_d.plot(I_bb, tf_bb - ref(I_bb), "-", color="C0", lw=2)
    ax_d.axhline(0.0, color="C1", ls="--", lw=1.2)
    if bb16:
        x16 = np.array([value_of(r) for r in bb16])
        tf16 = np.array([r["tf"] for r in bb16])
        ax_tf.plot(x16, tf16, ":", color="C2", lw=1.5,
                   label="regularized branch from the 16-arc $I$ = 2 extremal")
        ax_d.plot(x16, tf16 - ref(x16), ":", color="C2", lw=1.5)
    ax_tf.set_ylabel("$t_f$")
    ax_tf.legend(fontsize=7, loc="lower right")
    ax_tf.set_title("minimum time against the inertia ($|u_i| \\leq 1$)", fontsize=10)
    ax_d.set_ylabel("$t_f - t_f$(branch from $I$ = 0.12)")
    ax_d.set_ylim(-1.2e-2, 2e-3)
    ax_d.set_xlabel("$I$")
    for axis in (ax_tf, ax_d):
        axis.grid(alpha=0.3)
        axis.set_xlim(0.1, 2.02)
    ax = [None, ax_s]

    # right: u3 structure
    for r in path:
        v = point_value(r)
        ts = r["switching_times"].get("u3", [])
        ax[1].plot([v] * len(ts), ts, ".", color="C0", ms=1.6)
    for r in sing:
        v = value_of(r)
        for t0, t1 in r.get("interior", []):
            ax[1].plot([v, v], [t0, t1], "-", color="0.6", lw=0.8)
        for t0, t1 in r.get("singular_pieces", []):
            ax[1].plot([v, v], [t0, t1], "-", color="C3", lw=2.2)
    ax[1].plot([], [], ".", color="C0", label="$u_3$ switching times, bang-bang branch")
    ax[1].plot([], [], "-", color="C3", lw=2.2,
               label="$u_3$ singular pieces ($u_3 = u_{3,\\mathrm{sing}}$), regularized")
    ax[1].plot([], [], "-", color="0.6", lw=0.8, label="$u_3$ interior, fast switching only, regularized")
    for c in changes:
        if c.get("transient"):
            continue
        ax[1].axvline(c["value"], color="C0", ls=":", lw=0.8)
        ax[1].text(c["value"], 0.99, f" {c['kind']} {c['value']:.4f}", rotation=90, fontsize=7,
                   va="top", ha="right", color="C0", transform=ax[1].get_xaxis_transform())
    if finest:
        lo = finest["singular_pieces_bracket"][0]
        hi = finest.get("singular_pieces_length_zero_linear") or lo
        ax[1].axvspan(min(lo, hi), max(lo, hi), color="C3", alpha=0.12,
                      label=f"$I^*$: last singular pieces {lo:.4f}, length $\\to$ 0 at {hi:.4f} "
                            f"($\\varepsilon$ = {finest['eps']:.1e})")
    ax[1].set_xlabel("$I$")
    ax[1].set_ylabel("$t$")
    ax[1].set_xlim(0.1, 2.02)
    ax[1].grid(alpha=0.3)
    ax[1].legend(fontsize=7, loc="lower right")
    ax[1].set_title("structure of $u_3$ against $I$", fontsize=10)
    fig.suptitle("The paper's Fig. 6 from our runs: the homotopy in $I$, bang-bang and bang-singular")
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, out, dpi=110)
