"""Figures of extremals: controls, switching functions and velocities (the paper's Figs. 2-3)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .extremal import Extremal
    from .integrate import HamiltonianFlow


def pyplot():
    """matplotlib.pyplot on the Agg backend (figures go to files; no display is needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, *, dpi: int = 110, rect: tuple | None = None) -> Path:
    """Lay ``fig`` out (within ``rect`` if given, leaving room for a suptitle), write it to
    ``path`` and close it; returns the path."""
    fig.tight_layout(**({"rect": rect} if rect else {}))
    out = Path(path)
    fig.savefig(out, dpi=dpi)
    pyplot().close(fig)
    return out


def _controls_on_grid(ext: Extremal, t: np.ndarray) -> np.ndarray:
    U = np.empty((len(t), len(ext.arcs[0].u)))
    for j, ti in enumerate(t):
        arc = next((a for a in ext.arcs if a.t0 <= ti <= a.t1), ext.arcs[-1])
        U[j] = arc.u
    return U


def plot_extremal(ext: Extremal, flow: HamiltonianFlow, path: str | Path, npoints: int = 3001) -> Path:
    """Controls, switching functions phi_i and the model's velocity-like states against time."""
    plt = pyplot()

    from .extremal import trajectory

    nodes = ext.extra.get("node_values")
    tr = trajectory(flow, ext.costate0, ext.tf, npoints, nodes, ext.extra.get("node_fractions"))
    t, Y = tr.t, tr.y
    phi = np.array([flow.switching(y) for y in Y])
    U = _controls_on_grid(ext, t)
    names = flow.model.controls
    m = len(names)
    fig, axes = plt.subplots(3, m, figsize=(4.2 * m, 8.5), sharex=True, squeeze=False)
    title = f"{ext.model}: " + ", ".join(f"{k} = {v:g}" for k, v in ext.parameters.items()
                                          if k in ("I", "b3", "b")) + f"   t_f = {ext.tf:.8f}"
    fig.suptitle(title)
    for i, name in enumerate(names):
        ax = axes[0, i]
        ax.step(t, U[:, i], where="post", color="C0")
        ax.set_ylim(flow.lo[i] * 1.25, flow.hi[i] * 1.25)
        ax.set_title(f"control {name}")
        for tk in ext.switching_times.get(name, []):
            ax.axvline(tk, color="0.8", lw=0.8, zorder=0)
        ax = axes[1, i]
        ax.plot(t, phi[:, i], color="C1")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(f"switching function phi_{i + 1} = lambda . g_{i + 1}")
    n = flow.n
    show = list(range(n // 2, n))[:m] if n >= 2 * m else list(range(min(m, n)))
    for j, k in enumerate(show):
        ax = axes[2, j]
        ax.plot(t, Y[:, k], color="C2")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(f"state {flow.model.state_names[k]}")
        ax.set_xlabel("t")
    for j in range(len(show), m):
        axes[2, j].axis("off")
    return save_figure(fig, path, dpi=110)
