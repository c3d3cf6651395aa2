"""Figures of bang-singular (regularized) extremals: the paper's Fig. 5 and a junction zoom."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np


def _trajectory(model, member: Mapping, npoints: int):
    from .regularization import RegularizedFlow, sample, start_from

    params = dict(member["parameters"])
    fl = RegularizedFlow(model, member.get("control", "u3"), params)
    sh, z = start_from(fl, member)
    t, Y, U, _ = sample(sh, z, npoints)
    return fl, t, Y, U


def plot_fig5(model, member: Mapping, path: str | Path, npoints: int = 20001) -> Path:
    """u2, u3, lambda5, lambda6, theta, Omega against t (the paper's Fig. 5), singular arcs
    shaded.  ``member`` is a stored regularized member (JSON line with parameters)."""
    from .plotting import pyplot, save_figure

    plt = pyplot()

    fl, t, Y, U = _trajectory(model, member, npoints)
    fig, ax = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    panels = [(U[:, 1], "u2"), (U[:, 2], "u3"), (Y[:, 10], "lambda5"), (Y[:, 11], "lambda6"),
              (Y[:, 2], "theta"), (Y[:, 5], "Omega")]
    for a, (v, name) in zip(ax.ravel(), panels):
        a.plot(t, v, lw=1.0)
        a.axhline(0.0, color="k", lw=0.5)
        a.set_title(name)
        for arc in member["singular_arcs"]:
            a.axvspan(arc["t0"], arc["t1"], color="C2", alpha=0.12, lw=0)
    ax[1, 1].set_ylim(np.array([-1, 1]) * 1.2 * max(np.max(np.abs(Y[:, 11])) * 0.05, 1e-12))
    for a in ax[-1]:
        a.set_xlabel("t")
    fig.suptitle(f"I = {member['parameters'].get('I')}: regularized extremal, eps = {member['eps']:.2g}, "
                 f"t_f = {member['tf']:.10f}  (shaded: u3-singular arcs, order "
                 f"{member['singular_arcs'][0]['order'] if member['singular_arcs'] else '-'})")
    return save_figure(fig, path, dpi=110)


def plot_junction(model, members: Sequence[Mapping], t0: float, t1: float, path: str | Path,
                  npoints: int = 40001) -> Path:
    """u3 and s = phi3/(2 eps) (clipped) near one junction for several eps: the regularized
    chattering (bang pieces piling up before the singular arc as eps decreases)."""
    from .plotting import pyplot, save_figure

    plt = pyplot()

    fig, ax = plt.subplots(len(members), 1, figsize=(11, 2.3 * len(members) + 0.6), sharex=True,
                           squeeze=False)
    for a, mem in zip(ax[:, 0], members):
        fl, t, Y, U = _trajectory(model, mem, npoints)
        mask = (t >= t0) & (t <= t1)
        a.plot(t[mask], U[mask, 2], lw=0.9, label="u3")
        a.set_ylim(-1.15, 1.15)
        a.set_ylabel(f"eps={mem['eps']:.1e}")
        for arc in mem["singular_arcs"]:
            if arc["t1"] > t0 and arc["t0"] < t1:
                a.axvspan(max(arc["t0"], t0), min(arc["t1"], t1), color="C2", alpha=0.12, lw=0)
        a.set_xlim(t0, t1)
        # sign changes of u3 in the window: the bang pieces of the (regularized) chattering
        flips = int(np.count_nonzero(np.diff(np.sign(U[mask, 2])) != 0))
        a.text(0.01, 0.85, f"sign changes of u3 in the window: {flips}", transform=a.transAxes,
               fontsize=8)
    ax[-1, 0].set_xlabel("t")
    fig.suptitle("u3 near a bang-singular junction as eps -> 0 (shaded: singular arc)")
    return save_figure(fig, path, dpi=110)
