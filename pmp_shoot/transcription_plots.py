"""Figure of a transcription in the layout of the paper's Fig. 5: controls with their switching
function estimates, theta and Omega (and the discrete Hamiltonian as a check)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .structure import Structure
    from .transcription import Transcription


def plot_transcription(tr: Transcription, st: Structure | None, path: str | Path) -> Path:
    """Top row: u_i on the grid (steps) and sigma_i (the multiplier estimate of phi_i, right
    axis), singular arcs shaded; bottom row: theta, Omega (or the last two states) and H_k."""
    from .plotting import pyplot, save_figure

    plt = pyplot()

    from .models import get_model

    model = get_model(tr.model)
    m = model.m
    names = model.state_names
    fig, axes = plt.subplots(2, max(m, 3), figsize=(4.6 * max(m, 3), 7.2), squeeze=False)
    pars = ", ".join(f"{k} = {v:g}" for k, v in tr.parameters.items() if k in ("I", "b3", "b"))
    nodal = getattr(tr, "control_scheme", "cell") == "nodal"
    fig.suptitle(f"Heun transcription{' (nodal controls)' if nodal else ''}, N = {tr.grid}: "
                 f"{pars}, t_f = {tr.tf:.6f} ({tr.status})"
                 + (f"  -- {st.label}" if st else ""))
    tm = tr.cell_midpoints
    tu = getattr(tr, "control_times", tm)        # where u and sigma live (grid points if nodal)
    edges = getattr(tr, "control_edges", tr.t)
    for i in range(m):
        ax = axes[0, i]
        ax.step(edges, np.r_[tr.controls[:, i], tr.controls[-1, i]], where="post", color="C0", lw=1.0)
        ax.set_ylim(tr.lower[i] * 1.2, tr.upper[i] * 1.2)
        ax.set_title(f"control {model.controls[i]}" + (f": {st.controls[i].sequence}" if st else ""))
        ax.set_xlabel("t")
        if st:
            for a in st.controls[i].singular_arcs:
                ax.axvspan(a.t0, a.t1, color="C2", alpha=0.15, lw=0)
        ax2 = ax.twinx()
        ax2.plot(tu, tr.switching[:, i], color="C1", lw=0.9)
        ax2.axhline(0.0, color="k", lw=0.5)
        lim = float(np.max(np.abs(tr.switching[:, i]))) or 1.0
        ax2.set_ylim(-1.2 * lim, 1.2 * lim)
        ax2.set_ylabel(f"sigma_{i + 1} (estimate of lambda . g_{i + 1})", color="C1", fontsize=8)
    show = [names.index(s) for s in ("theta", "Omega") if s in names] or list(range(max(0, model.n - 2),
                                                                                   model.n))
    for j, k in enumerate(show[:2]):
        ax = axes[1, j]
        ax.plot(tr.t, tr.states[:, k], color="C2")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_title(names[k])
        ax.set_xlabel("t")
    ax = axes[1, 2]
    ax.plot(tm, tr.hamiltonian, color="C3", lw=0.8)
    ax.set_title("discrete Hamiltonian mu_k . (w_{k+1} - w_k) / h")
    ax.set_xlabel("t")
    for j in range(3, axes.shape[1]):
        axes[1, j].axis("off")
    return save_figure(fig, path, dpi=100)
