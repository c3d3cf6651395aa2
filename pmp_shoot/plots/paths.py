"""Figures of continuation paths (the lines of `pmp_shoot.paths.store`).

`plot_path`: the path's main quantity against the parameter (t_f when it is free, else the cost)
with its folds marked, and below it the switching times of every control (the paper's Fig. 6)
or, for a problem without switches, lambda(0) -- structure changes as dashed lines.
`plot_flags`: a regularized homotopy's t_f and the total lengths of its interior runs and
singular pieces (the keys of the singular family's sweep records).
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


def point_value(line: Mapping[str, Any], parameter: str | None = None) -> float:
    """The parameter value of a path line: its ``value`` (lines of the old engine: ``continuation.value``;
    old sweep rows: the parameter's own key, named by the line's ``param`` or by ``parameter``)."""
    if "value" in line:
        return float(line["value"])
    if "continuation" in line:
        return float(line["continuation"]["value"])
    key = line.get("param", parameter)
    if key is None or key not in line:
        raise KeyError(f"a path line without 'value' and without the parameter's key ({key})")
    return float(line[key])
