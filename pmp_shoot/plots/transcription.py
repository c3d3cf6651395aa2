"""Figures of the direct method: a transcription in the layout of the paper's Fig. 5, and a
structure sweep over a parameter (t_f and the watched control's arcs against the parameter)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .figures import literal, pyplot, save_figure, tex

if TYPE_CHECKING:
    from ..direct.data import Transcription
    from ..solution.structure import Structure


def plot_transcription(tr: Transcription, st: Structure | None, path: str | Path) -> Path:
    """Top row: every control u_i at its control points (steps) and its dH/du estimate sigma_i
    (right axis), singular arcs shaded; bottom row: two states (theta and Omega for the vehicle,
    else the last two) and the discrete H_k."""
    plt = pyplot()
    pr = tr.problem
    m = pr.m
    names = pr.state_names
    cols = max(m, 3)
    fig, axes = plt.subplots(2, cols, figsize=(4.6 * cols, 7.2), squeeze=False)
    pars = literal(", ".join(f"{k} = {v:g}" for k, v in tr.parameters.items()))
    tf = f"$t_f$ = {tr.tf:.6f}" if tr.tf_free else f"cost = {tr.cost:.8g}"
    fig.suptitle(f"Heun transcription{' (nodal controls)' if tr.nodal else ''} of {literal(pr.name)}, N = {tr.grid}: "
                 f"{tf} ({tr.status})" + (f" -- {st.label}" if st else "") + f"\n{pars}", fontsize=10)
    edges = tr.control_edges
    for i in range(m):
        ax = axes[0, i]
        u = tr.controls[:, i]
        ax.step(edges, np.r_[u, u[-1]], where="post", color="C0", lw=1.0)
        lo, hi = float(tr.lower[i]), float(tr.upper[i])
        span = [v for v in (lo, hi, float(np.min(u)), float(np.max(u))) if np.isfinite(v)]
        pad = 0.1 * (max(span) - min(span) or 1.0)
        ax.set_ylim(min(span) - pad, max(span) + pad)
        ax.set_title(f"control {tex(pr.control_names[i])}" + (f": {st.controls[i].sequence[:40]}" if st else ""))
        ax.set_xlabel("$t$")
        ax.set_ylabel(tex(pr.control_names[i]))
        if st:
            for a in st.controls[i].singular_arcs:
                ax.axvspan(a.t0, a.t1, color="C2", alpha=0.15, lw=0)
        ax2 = ax.twinx()
        ax2.plot(tr.control_times, tr.switching[:, i], color="C1", lw=0.9)
        ax2.axhline(0.0, color="k", lw=0.5)
        lim = float(np.max(np.abs(tr.switching[:, i]))) or 1.0
        ax2.set_ylim(-1.2 * lim, 1.2 * lim)
        ax2.set_ylabel(f"$\\sigma_{{{i + 1}}}$ (estimate of $\\partial H/\\partial {tex(pr.control_names[i])[1:-1]}$)",
                       color="C1", fontsize=8)
    for j in range(m, cols):
        axes[0, j].axis("off")
    show = [names.index(s) for s in ("theta", "Omega") if s in names] or list(range(max(0, pr.n - 2), pr.n))
    for j, k in enumerate(show[:2]):
        ax = axes[1, j]
        ax.plot(tr.t, tr.states[:, k], color="C2")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_title(tex(names[k]))
        ax.set_xlabel("$t$")
        ax.set_ylabel(tex(names[k]))
    ax = axes[1, 2]
    ax.plot(tr.cell_midpoints, tr.hamiltonian, color="C3", lw=0.8)
    ax.set_title("discrete Hamiltonian $H_k$ ($\\lambda_0 = -1$)")
    ax.set_xlabel("$t$")
    ax.set_ylabel("$H_k$")
    for j in range(3, cols):
        axes[1, j].axis("off")
    if len(show) < 2:
        axes[1, 1].axis("off")
    return save_figure(fig, path, dpi=100, rect=(0, 0, 1, 0.94))


def plot_sweep(records: list[dict], path: str | Path, *, param_label: str, title: str = "",
               bracket: Sequence[float] | None = None, reference: float | None = None,
               path_points: Sequence[tuple[float, float]] = ()) -> Path:
    """t_f (every solve; filled: the best at its value) and the watched control's structure
    (switches, singular arcs and their total length) against the parameter, from the records of
    `pmp_shoot.direct.sweep.StructureSweep`."""
    plt = pyplot()
    if not records:
        raise ValueError("no records to plot")
    watch = records[0]["watch"]
    w, ws = tex(watch), tex(f"{watch}_sing")
    grid = min(r["grid"] for r in records)
    recs = [r for r in records if r["grid"] == grid and r["feasible"]]
    best: dict[float, dict] = {}
    for r in recs:
        if r["value"] not in best or r["tf"] < best[r["value"]]["tf"]:
            best[r["value"]] = r
    xs = sorted(best)
    tested = any("bang_bang_verified" in r for r in recs)

    def colour(r: dict) -> str:
        """C0 bang-bang; C3 singular arcs (that follow u_sing, when tested); C1 arcs that pass the
        depth test only (a discretized fast switching)."""
        if r["bang_bang"]:
            return "C0"
        return "C1" if tested and r.get("bang_bang_verified", False) else "C3"

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.5, 8), sharex=True)
    for r in recs:
        ax1.plot(r["value"], r["tf"], "o", mfc="none", color=colour(r), ms=6)
    ax1.plot(xs, [best[x]["tf"] for x in xs], "-", color="k", lw=1)
    for x in xs:
        ax1.plot(x, best[x]["tf"], "o", color=colour(best[x]), ms=4)
    if path_points:
        pp = sorted(path_points)
        ax1.plot([p for p, _ in pp], [t for _, t in pp], "-", color="C2", lw=1.5,
                 label="indirect bang-bang branch (continuation)")
    ax1.plot([], [], "o", color="C0", label=f"{w} bang-bang (transcription N = {grid})")
    ax1.plot([], [], "o", color="C3", label=f"{w}-singular arcs (transcription N = {grid})"
             + (f", {w} = {ws} on them" if tested else ""))
    if tested:
        ax1.plot([], [], "o", color="C1", label=f"deep interior arcs where {w} $\\neq$ {ws} "
                                                 "(discretized fast switching)")
    ax1.set_ylabel("$t_f$")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.plot(xs, [best[x]["switch_counts"][watch] for x in xs], "s-", color="C1", ms=4, label=f"switches of {w}")
    ax2.plot(xs, [best[x]["singular_arcs"] for x in xs], "o-", color="C3", ms=4,
             label=f"{w}-singular arcs (depth test)")
    if tested:
        ax2.plot(xs, [best[x].get("verified_singular_arcs", 0) for x in xs], "d-", color="k", ms=4,
                 label=f"of them {w} = {ws}")
    ax3 = ax2.twinx()
    ax3.plot(xs, [best[x]["singular_length"] for x in xs], "^--", color="C4", ms=4, label="total singular length")
    ax3.set_ylabel("total singular length", color="C4")
    ax2.set_xlabel(param_label)
    ax2.set_ylabel("count")
    for ax in (ax1, ax2):
        if bracket:
            ax.axvspan(bracket[0], bracket[1], color="0.8", alpha=0.6)
        if reference is not None:
            ax.axvline(reference, color="C2", ls=":", lw=1.2)
    h1, l1 = ax2.get_legend_handles_labels()
    h2, l2 = ax3.get_legend_handles_labels()
    if reference is not None:
        h1.append(plt.Line2D([], [], color="C2", ls=":"))
        l1.append(f"paper: {reference:g}")
    ax2.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper left")
    ax2.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path, dpi=120)
