"""The figure of an extremal: controls, switching functions, states and costates against time,
and, for a planar vehicle (states x and z or y, a heading theta), its path in the plane.

For the underwater vehicle this is the paper's Figs. 2-3 (controls and switching functions
lambda4/m1, lambda5/m3, lambda6/I; velocities v1, v3, Omega) with the (x, z) path added.
Labels are math text built from the problem's own names (theta -> $\\theta$, u3 -> $u_3$).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..flow.flow import HamiltonianFlow
from ..solution.extremal import Extremal
from ..solution.trajectory import DenseTrajectory, segments_of
from .figures import literal, pyplot, save_figure, tex


def extremal_figure(ext: Extremal, flow: HamiltonianFlow | None = None, *, path: str | Path | None = None,
                    npoints: int = 3001):
    """The figure of ``ext`` on ``npoints`` times of [0, t_f] (its dense trajectory: the segments
    it was shot on, each from its own start value, the controls and switching functions on each
    segment's own modes; an unconverged one as far as it integrates), laid out and closed in
    pyplot; with ``path`` also written there atomically.  The flow of ``ext``'s problem by default
    (``flow``: one already built)."""
    plt = pyplot()
    dense = ext.dense() if flow is None else DenseTrajectory(flow, segments_of(ext, flow))
    fl = dense.flow
    pr = fl.problem
    t = np.linspace(0.0, dense.tf, max(2, int(npoints)))
    t = t[dense.valid(t)]                       # an unconverged extremal: as far as it integrates
    g = dense.evaluate(t)
    Y = g["y"]
    names = pr.state_names
    planar = "x" in names and ("z" in names or "y" in names)
    n, m = pr.n, pr.m
    rows = 3
    fig, axes = plt.subplots(rows, max(m, 2 if not planar else 3), figsize=(4.2 * max(m, 3), 9.0), squeeze=False)
    for j in range(m):
        ax = axes[0, j]
        ax.plot(t, g["u"][:, j], lw=1.4, color="C0", drawstyle="steps-post")
        for b in (fl.lo[j], fl.hi[j]):
            if np.isfinite(b):
                ax.axhline(b, color="0.6", lw=0.8, ls="--")
        ax.set_title(f"control {tex(pr.control_names[j])}")
        ax.set_xlabel("$t$")
        ax.set_ylabel(tex(pr.control_names[j]))
        ax2 = axes[1, j]
        ax2.plot(t, g["phi"][:, j], lw=1.2, color="C3")
        ax2.axhline(0.0, color="0.5", lw=0.8)
        u = tex(pr.control_names[j])[1:-1]
        ax2.set_title(f"switching function $\\varphi_{{{j + 1}}} = \\partial H/\\partial {u}$")
        ax2.set_xlabel("$t$")
    for j in range(m, axes.shape[1]):
        axes[0, j].axis("off")
        axes[1, j].axis("off")
    ax = axes[2, 0]
    for i in range(n):
        ax.plot(t, Y[:, i], lw=1.2, label=tex(names[i]))
    ax.set_title("states")
    ax.set_xlabel("$t$")
    ax.legend(fontsize=8, ncol=2)
    ax = axes[2, 1]
    for i in range(n):
        ax.plot(t, Y[:, n + i], lw=1.2, label=f"$\\lambda_{{{i + 1}}}$")
    ax.set_title("costates")
    ax.set_xlabel("$t$")
    ax.legend(fontsize=8, ncol=2)
    if planar:
        ix = names.index("x")
        iz = names.index("z") if "z" in names else names.index("y")
        ax = axes[2, 2]
        ax.plot(Y[:, ix], Y[:, iz], color="C0", lw=1.5)
        if "theta" in names:
            ith = names.index("theta")
            k = np.linspace(0, len(t) - 1, 14).astype(int)
            ax.quiver(Y[k, ix], Y[k, iz], np.cos(Y[k, ith]), -np.sin(Y[k, ith]), angles="xy", scale=18,
                      width=0.006, color="C1")
        ax.plot(Y[0, ix], Y[0, iz], "o", color="C2", label="start")
        ax.plot(Y[-1, ix], Y[-1, iz], "s", color="C3", label="end")
        ax.margins(0.08)                            # the end markers and heading arrows inside the frame
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(tex(names[ix]))
        ax.set_ylabel(tex(names[iz]))
        ax.set_title("path" + (" and heading" if "theta" in names else ""))
        ax.legend(fontsize=8)
    for j in range(3 if planar else 2, axes.shape[1]):
        axes[2, j].axis("off")
    cost = f", cost {ext.cost:.8g}" if not pr.minimum_time else ""
    fig.suptitle(f"{literal(pr.description or pr.name)}: $t_f$ = {ext.tf:.10g}{cost}, "
                 f"{len(ext.arcs)} arcs ({'converged' if ext.converged else 'NOT converged'})")
    if path is not None:
        save_figure(fig, path, rect=(0, 0, 1, 0.96))
    else:
        fig.tight_layout(rect=(0, 0, 1, 0.96))
        plt.close(fig)
    return fig


def plot_extremal(ext: Extremal, flow: HamiltonianFlow, path: str | Path, npoints: int = 3001) -> Path:
    """Write the figure of ``ext`` to ``path`` (atomically; the format from its suffix)."""
    extremal_figure(ext, flow, path=path, npoints=npoints)
    return Path(path)
