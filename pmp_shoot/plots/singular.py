"""Figures of regularized (bang-singular) members: their controls and switching functions with the
singular arcs shaded (the paper's Fig. 5 for the vehicle), and a junction zoom across eps."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..flow.flow import HamiltonianFlow
from ..singular.members import Sample, sample
from ..singular.records import member_parameters, member_shooting
from .figures import literal, pyplot, save_figure, tex

#: the paper's Fig. 5 (I = 0.12): u2, u3, lambda5, lambda6, theta, Omega
FIG5_PANELS = ("u2", "u3", "lambda5", "lambda6", "theta", "Omega")


def member_sample(problem, member: Mapping, npoints: int = 20001) -> tuple[HamiltonianFlow, Sample, int]:
    """(flow, the member sampled on ``npoints`` times, the regularized control's index)."""
    fl = HamiltonianFlow(problem, member_parameters(member))
    control = member.get("control") or member.get("regularization", {}).get("control")
    sh, z = member_shooting(fl, control, member)
    return sh.flow, sample(sh, z, npoints), sh.control


def _series(problem, smp: Sample, name: str) -> np.ndarray:
    if name in problem.control_names:
        return smp.U[:, problem.control_names.index(name)]
    if name in problem.state_names:
        return smp.Y[:, problem.state_names.index(name)]
    if name.startswith("lambda") and name[6:].isdigit():
        return smp.Y[:, problem.n + int(name[6:]) - 1]
    if name.startswith("phi_") and name[4:] in problem.control_names:
        return smp.PHI[:, problem.control_names.index(name[4:])]
    raise ValueError(f"no series '{name}' (controls, states, lambda<k>, phi_<control>)")


def plot_member(problem, member: Mapping, path: str | Path, panels: Sequence[str] | None = None,
                npoints: int = 20001) -> Path:
    """The member's ``panels`` against t (default: every control and its switching function;
    `FIG5_PANELS` is the paper's Fig. 5), its singular arcs shaded."""
    plt = pyplot()
    _, smp, i = member_sample(problem, member, npoints)
    names = list(panels or [x for c in problem.control_names for x in (c, f"phi_{c}")])
    cols = 2
    rows = (len(names) + 1) // 2
    fig, ax = plt.subplots(rows, cols, figsize=(12, 3 * rows), sharex=True, squeeze=False)
    for a, name in zip(ax.ravel(), names):
        v = _series(problem, smp, name)
        a.plot(smp.t, v, lw=1.0)
        a.axhline(0.0, color="k", lw=0.5)
        a.set_title(tex(name))
        a.set_ylabel(tex(name))
        for arc in member["singular_arcs"]:
            a.axvspan(arc["t0"], arc["t1"], color="C2", alpha=0.12, lw=0)
    for a in ax.ravel()[len(names):]:
        a.set_visible(False)
    for a in ax[-1]:
        a.set_xlabel("$t$")
    order = member["singular_arcs"][0]["order"] if member["singular_arcs"] else "-"
    shown = ", ".join(f"{k} = {v:g}" for k, v in member_parameters(member).items()
                      if v != problem.defaults.get(k))
    fig.suptitle(f"{literal(problem.name)} ({literal(shown or 'defaults')}): regularized extremal, "
                 f"$\\varepsilon$ = {member['eps']:.2g}, "
                 f"$t_f$ = {member['tf']:.10f}  (shaded: {tex(problem.control_names[i])}-singular arcs, order {order})")
    return save_figure(fig, path, dpi=110, rect=(0, 0, 1, 0.96))


def plot_junction(problem, members: Sequence[Mapping], t0: float, t1: float, path: str | Path,
                  npoints: int = 40001) -> Path:
    """The regularized control near one junction for several eps: the bang pieces piling up
    before the singular arc as eps decreases (the regularized chattering)."""
    plt = pyplot()
    fig, ax = plt.subplots(len(members), 1, figsize=(11, 2.3 * len(members) + 0.6), sharex=True, squeeze=False)
    for a, mem in zip(ax[:, 0], members):
        fl, smp, i = member_sample(problem, mem, npoints)
        mask = (smp.t >= t0) & (smp.t <= t1)
        lo, hi = float(fl.lo[i]), float(fl.hi[i])
        a.plot(smp.t[mask], smp.U[mask, i], lw=0.9, label=tex(problem.control_names[i]))
        pad = 0.15 * (hi - lo)
        a.set_ylim(lo - pad, hi + pad)
        a.set_ylabel(f"{tex(problem.control_names[i])}, $\\varepsilon$ = {mem['eps']:.1e}", fontsize=9)
        for arc in mem["singular_arcs"]:
            if arc["t1"] > t0 and arc["t0"] < t1:
                a.axvspan(max(arc["t0"], t0), min(arc["t1"], t1), color="C2", alpha=0.12, lw=0)
        a.set_xlim(t0, t1)
        c = 0.5 * (lo + hi)
        flips = int(np.count_nonzero(np.diff(np.sign(smp.U[mask, i] - c)) != 0))
        a.text(0.01, 0.85, f"crossings of the centre in the window: {flips}", transform=a.transAxes, fontsize=8)
    ax[-1, 0].set_xlabel("$t$")
    fig.suptitle("the regularized control near a bang-singular junction as $\\varepsilon \\to 0$ "
                 "(shaded: singular arc)")
    return save_figure(fig, path, dpi=110, rect=(0, 0, 1, 0.97))
