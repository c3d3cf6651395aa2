"""What a regularized extremal (a *member* of the eps family) shows about the singular arcs.

Sampled on a uniform grid, a member of the problem regularized in u_i (`regularization`) is read
as follows (b, c: the half-width and centre of u_i's interval, v = phi_i / (2 eps)):

- *interior runs*: maximal intervals where the regularized law is not saturated, |v| < b;
  runs longer than ``min_singular`` are the member's **singular arcs** (`chattering_report`),
  and the short ones next to their ends the regularized **chattering** (bang pieces and interior
  excursions piling up at the junctions as eps -> 0, McDanell and Powers);
- on each singular arc (`singular_checks`): u_i against the singular control
  u_i_sing(x, lambda) = -A/B (`pmp_shoot.problem.singular`), on the whole arc and on its core
  (a quarter of its length left at each end), which must improve as eps -> 0; the generalized
  Legendre-Clebsch coefficient (-1)^q B (< 0 in its strengthened form); the range of the state
  the control drives alone (the vehicle's Omega, nearly constant on a u3-singular arc, the
  paper's Section IV); the zeros of the other bang controls' switching functions there
  (Proposition 4.1: along a u_i-singular, u_j, u_k-bang arc they vanish at the same times);
- for homotopies in a problem parameter (`sweep_record`): *interior* intervals |u_i - c| <
  ``depth`` b longer than ``min_length``; among them *singular* ones, whose central half has
  rms |u_i - u_i_sing| < ``agree`` b (a regularized fast switching fails this); and pointwise
  *singular pieces*: runs of at least ``min_length`` where u_i is interior AND within ``agree``
  b of u_i_sing.  The three flags (`flags`) are what a homotopy bisects.

`member_structure` turns a member into THE Structure (`pmp_shoot.solution.structure`): singular
arcs of u_i with their feedback test, bang arcs of every bang control.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..flow.flow import HamiltonianFlow
from ..results import Result
from ..runs import runs
from ..shooting.newton import NewtonReport
from ..solution.measure import measure
from ..solution.structure import ControlArc, ControlStructure, Structure
from .regularization import RegularizedShooting, interval


@dataclass(frozen=True)
class MemberOptions:
    """The structure tests of a member (module docstring)."""

    npoints: int = 20001          # sampling of an eps member
    min_singular: float = 0.05    # an interior run at least this long is a singular arc
    window: float = 0.6           # chattering counted this far from a junction
    core: float = 0.25            # u - u_sing on the arc's core: this fraction left at each end
    depth: float = 0.9            # sweeps: interior where |u - c| < depth b
    min_length: float = 0.03      # sweeps: intervals at least this long
    agree: float = 0.05           # sweeps: singular where rms |u - u_sing| < agree b
    sweep_points: int = 8001      # sampling of a sweep member


@dataclass
class Sample:
    """A member on a uniform grid: times, y, controls, H_eps, switching functions (finite rows)."""

    t: np.ndarray
    Y: np.ndarray
    U: np.ndarray
    H: np.ndarray
    PHI: np.ndarray


def sample(shoot: RegularizedShooting, z: np.ndarray, npoints: int = 20001) -> Sample:
    """The member (``shoot``, z) on ``npoints`` uniform times (rows where it failed dropped);
    the bang controls' branch at each row from the sign of their switching functions."""
    t = np.linspace(0.0, shoot.tf(z), npoints)
    Y = shoot.states_at(z, t)
    ok = np.all(np.isfinite(Y), axis=1)
    t, Y = t[ok], Y[ok]
    g = shoot.flow.grid(Y, None, shoot.arc.mode)
    return Sample(t, Y, g["u"], g["H"], g["phi"])


def singular_rows(flow: HamiltonianFlow, control: int, what: str, Y: np.ndarray, U: np.ndarray) -> np.ndarray:
    """A scalar singular-arc kernel (``what``: "control" or "glc", as `HamiltonianFlow.singular`)
    at every row of (Y, U), nan where it is undefined (B = 0).  The same numbers as
    ``[flow.singular(control, what, y, u) for y, u in zip(Y, U)]``, without that call's checks
    and conversions per row (a member's 8001 samples: 70 ms of Python)."""
    if flow.singular_order(control) == 0:
        raise InputError(f"control {flow.problem.control_names[control]} has no singular law")
    fn = getattr(flow.special_kernels((control,)), f"singular_{what}_{control}")
    Y = np.ascontiguousarray(Y, dtype=float)
    U = np.ascontiguousarray(U, dtype=float)
    if Y.ndim != 2 or Y.shape[1] != flow.ny or U.shape[0] != Y.shape[0]:
        raise InputError(f"singular_rows: Y must have shape (k, {flow.ny}) and U k rows, got {Y.shape}, {U.shape}")
    p = flow.p
    out = np.empty(len(Y))
    for k in range(len(Y)):
        try:
            out[k] = fn(Y[k], U[k], p)
        except ZeroDivisionError:
            out[k] = np.nan
    return out


def singular_controls(shoot: RegularizedShooting, Y: np.ndarray, U: np.ndarray) -> np.ndarray:
    """u_i_sing(y, u_others) at every row (nan where the problem derives no singular control)."""
    fl, i = shoot.flow, shoot.control
    if fl.singular_order(i) == 0:
        return np.full(len(Y), np.nan)
    return singular_rows(fl, i, "control", Y, U)


# ---------------------------------------------------------------------------------------------
# runs on a grid
# ---------------------------------------------------------------------------------------------

def interior_runs(t: np.ndarray, v: np.ndarray, lo: float, hi: float, tol: float = 1e-9) -> list[tuple[float, float]]:
    """Maximal intervals on which lo < v < hi (from samples, widened to the neighbouring samples)."""
    inside = (v > lo + tol * (hi - lo)) & (v < hi - tol * (hi - lo))
    n = len(t)
    return [(float(t[k - 1] if k > 0 else t[0]), float(t[min(j, n - 1)])) for flag, k, j in runs(inside) if flag]


def runs_below(t: np.ndarray, a: np.ndarray, level: float, min_length: float) -> list[list[float]]:
    """Maximal intervals where a < level (from samples), at least ``min_length`` long."""
    inside = a < level
    return [[float(t[k]), float(t[j - 1])] for flag, k, j in runs(inside) if flag and t[j - 1] - t[k] >= min_length]


def chattering_report(t: np.ndarray, v: np.ndarray, lo: float, hi: float, *, min_singular: float = 0.1,
                      window: float = 0.6) -> tuple[list[tuple[float, float]], dict]:
    """Singular arcs (interior runs longer than ``min_singular``) and the chattering at their
    junctions: within ``window`` before each entry and after each exit, the interior excursions
    (their count and lengths) and the saturated (bang) pieces between them.  As eps -> 0 the count
    of short pieces near a junction grows: the regularized image of the chattering control."""
    interior = interior_runs(t, v, lo, hi)
    singular = [r for r in interior if r[1] - r[0] >= min_singular]
    junctions = []
    for a, b in singular:
        for side, tj in (("entry", a), ("exit", b)):
            if side == "entry":
                win = [r for r in interior if tj - window <= r[0] and r[1] <= tj + 1e-12 and r != (a, b)]
            else:
                win = [r for r in interior if r[0] >= tj - 1e-12 and r[1] <= tj + window and r != (a, b)]
            junctions.append({"t": tj, "side": side, "excursions": len(win),
                              "excursion_lengths": [r[1] - r[0] for r in win],
                              "bang_pieces": _bang_pieces(win, tj, side)})
    return singular, {"window": window, "min_singular_length": min_singular, "junctions": junctions,
                      "total_short_excursions": int(sum(j["excursions"] for j in junctions))}


def _bang_pieces(win: list[tuple[float, float]], tj: float, side: str) -> list[float]:
    """Lengths of the saturated pieces between consecutive interior excursions next to tj."""
    if not win:
        return []
    pts = sorted(win)
    if side == "entry":
        edges = [(pts[k][1], pts[k + 1][0]) for k in range(len(pts) - 1)] + [(pts[-1][1], tj)]
    else:
        edges = [(tj, pts[0][0])] + [(pts[k][1], pts[k + 1][0]) for k in range(len(pts) - 1)]
    return [float(b - a) for a, b in edges]


# ---------------------------------------------------------------------------------------------
# checks on the singular arcs
# ---------------------------------------------------------------------------------------------

def driven_state(problem, control: int) -> int | None:
    """The state whose dynamics alone contain the control (the vehicle's Omega for u3), or None."""
    u = problem.controls[control].symbol
    hit = [k for k, f in enumerate(problem.dynamics) if f.has(u)]
    return hit[0] if len(hit) == 1 else None


def proposition_41(t: np.ndarray, phi: np.ndarray, control: int, names: Sequence[str]) -> list[dict]:
    """The zeros on a u_i-singular arc of the other switching functions (sign changes, and local
    minima of |phi_j| below 1e-3 of its scale), with the others' values there: Proposition 4.1
    says that they vanish at the same times."""
    recs = []
    m = phi.shape[1]
    for j in range(m):
        if j == control:
            continue
        s = phi[:, j]
        scale = float(np.max(np.abs(s))) or 1.0
        for k in range(1, len(s) - 1):
            cross = s[k - 1] * s[k] <= 0.0 and s[k] != s[k - 1]
            touch = abs(s[k]) <= abs(s[k - 1]) and abs(s[k]) <= abs(s[k + 1]) and abs(s[k]) < 1e-3 * scale
            if cross or touch:
                others = {f"phi_{q + 1}": float(phi[k, q]) for q in range(m) if q not in (control, j)}
                recs.append({"control": j, "name": names[j], "t": float(t[k]), "kind": "crossing" if cross else "touch",
                             "phi": float(s[k]), "scale": scale, "others": others})
    return recs


def singular_checks(shoot: RegularizedShooting, smp: Sample, arcs: Sequence[tuple[float, float]], *,
                    core: float = 0.25) -> list[dict]:
    """Per singular arc (module docstring): u_i - u_i_sing (whole arc, core), u_i_sing's range
    against the bounds, the GLC coefficient's range, the driven state's range (on the arc, its
    core, and over [0, t_f]), Proposition 4.1."""
    fl, i = shoot.flow, shoot.control
    pr = fl.problem
    k_state = driven_state(pr, i)
    q = fl.singular_order(i)
    out = []
    for a, b in arcs:
        mask = (smp.t >= a) & (smp.t <= b)
        cmask = (smp.t >= a + core * (b - a)) & (smp.t <= b - core * (b - a))
        Y, U = smp.Y[mask], smp.U[mask]
        us = singular_controls(shoot, Y, U)
        glc = singular_rows(fl, i, "glc", Y, U) if q else np.full(len(Y), np.nan)
        diff = np.abs(U[:, i] - us)
        cdiff = np.abs(smp.U[cmask, i] - singular_controls(shoot, smp.Y[cmask], smp.U[cmask]))
        rec: dict[str, Any] = {
            "t0": a, "t1": b, "max_abs_u_minus_using": float(diff.max()) if diff.size else None,
            "max_abs_u_minus_using_core": float(cdiff.max()) if cdiff.size else None,
            "rms_u_minus_using_core": float(np.sqrt(np.mean(cdiff ** 2))) if cdiff.size else None,
            "u_sing_range": [float(us.min()), float(us.max())] if us.size else None,
            "u_sing_within_bounds": bool(np.all((us >= fl.lo[i] - 1e-9) & (us <= fl.hi[i] + 1e-9))),
            "glc_range": [float(glc.min()), float(glc.max())] if glc.size else None,
            "glc_strict": bool(glc.size and np.all(glc < 0))}
        if k_state is not None:
            vals = Y[:, k_state]
            rec["driven_state"] = pr.state_names[k_state]
            rec["driven_state_range"] = [float(vals.min()), float(vals.max())]
            core_vals = smp.Y[cmask, k_state]
            if core_vals.size:
                rec["driven_state_core_range"] = [float(core_vals.min()), float(core_vals.max())]
            rec["driven_state_global_range"] = [float(smp.Y[:, k_state].min()), float(smp.Y[:, k_state].max())]
        rec["bang_zero_crossings"] = proposition_41(smp.t[mask], smp.PHI[mask], i, pr.control_names)
        out.append(rec)
    return out


# ---------------------------------------------------------------------------------------------
# a member of the eps family
# ---------------------------------------------------------------------------------------------

@dataclass(kw_only=True)
class RegularizedMember(Result):
    """One regularized extremal with everything measured on it (its JSON line)."""

    SCHEMA = "pmp_shoot.regularized_member/1"

    model: str = ""
    control: str = ""
    eps: float
    tf: float
    tf_free: bool = True
    cost: float                      # J_eps = g + int (L + eps psi(u_i)) dt
    costate0: list[float]
    state0: list[float] = field(default_factory=list)
    multipliers: list[float] = field(default_factory=list)
    residual_norm: float
    hamiltonian_drift: float         # max |H_eps - H_ref| (H_ref = 0 for a free t_f)
    terminal_error: float
    continuity_defect: float
    nodes: int
    iterations: int = 0
    seconds: float = 0.0
    switching_times: dict[str, list[float]] = field(default_factory=dict)
    singular_arcs: list[dict] = field(default_factory=list)
    chattering: dict = field(default_factory=dict)
    singular_checks: list[dict] = field(default_factory=list)
    bounds_ok: bool = True
    node_fractions: list[float] = field(default_factory=list)
    node_values: list[list[float]] = field(default_factory=list)
    parameters: dict = field(default_factory=dict)
    regularization: dict = field(default_factory=dict)


def regularization_text(shoot: RegularizedShooting) -> dict:
    """The regularized problem of a member, in words and numbers."""
    name = shoot.control_name
    c, b = interval(shoot.flow, shoot.control)
    return {"kind": "smooth", "control": name, "eps": shoot.eps, "centre": c, "half_width": b,
            "problem": f"min g + int (L + eps psi({name})) dt; psi(u) = 2 b^2 (1 - sqrt(1 - ((u - c)/b)^2)), "
                       f"{name} = c + v / sqrt(1 + (v/b)^2), v = phi/(2 eps)",
            "normalization": "H_eps = lambda . f - L - eps psi(u) (lambda_0 = -1), = 0 for a free t_f"}


def measure_member(shoot: RegularizedShooting, z: np.ndarray, report: NewtonReport | None = None, *,
                   options: MemberOptions | None = None) -> RegularizedMember:
    """A `RegularizedMember`: the necessary conditions (`pmp_shoot.solution.measure`: H_eps drift,
    terminal conditions, continuity, J_eps by quadrature), the singular arcs and the chattering,
    the checks on each arc."""
    opt = options or MemberOptions()
    fl, i = shoot.flow, shoot.control
    z = np.asarray(z, float)
    nc = measure(fl, shoot.segments(z), shoot.nu(z), npoints=opt.npoints)
    tr = nc["trajectory"]
    ok = np.all(np.isfinite(tr.y), axis=1)
    g = fl.grid(tr.y[ok], None, shoot.arc.mode)
    smp = Sample(tr.t[ok], tr.y[ok], g["u"], g["H"], g["phi"])
    _, b = interval(fl, i)
    v = smp.PHI[:, i] / (2.0 * shoot.eps)
    arcs, chat = chattering_report(smp.t, v, -b, b, min_singular=opt.min_singular, window=opt.window)
    checks = singular_checks(shoot, smp, arcs, core=opt.core)
    names = fl.problem.control_names
    st = {name: [float(s.t) for s in tr.switches if s.name == name] for j, name in enumerate(names) if j != i}
    y0 = shoot.initial_point(z)
    rep_conv = True if report is None else bool(report.converged)
    converged = rep_conv and bool(tr.converged)
    reason = "" if report is None else report.reason
    if rep_conv and not tr.converged:
        reason = f"re-integration failed: {tr.reason}"
    return RegularizedMember(
        converged=converged, reason=reason, model=fl.problem.name, control=names[i], eps=shoot.eps,
        tf=shoot.tf(z), tf_free=bool(fl.problem.tf_free), cost=float(nc["cost"]),
        costate0=[float(x) for x in y0[fl.n:]],
        state0=[float(x) for x in y0[:fl.n]], multipliers=[float(x) for x in shoot.nu(z)],
        residual_norm=float(report.residual_norm) if report is not None else float("nan"),
        hamiltonian_drift=float(nc["hamiltonian_drift"]), terminal_error=float(nc["terminal_error"]),
        continuity_defect=float(nc["continuity_defect"]), nodes=shoot.nodes,
        iterations=int(report.iterations) if report is not None else 0,
        seconds=float(report.seconds) if report is not None else 0.0, switching_times=st,
        singular_arcs=[{"kind": "singular", "control": names[i], "t0": a, "t1": b_, "order": fl.singular_order(i)}
                       for a, b_ in arcs],
        chattering=chat, singular_checks=checks, bounds_ok=bool(all(c["u_sing_within_bounds"] for c in checks)),
        node_fractions=[float(x) for x in shoot.fractions],
        node_values=[[float(x) for x in y] for y in shoot.node_values(z)],
        parameters={**{k: float(val) for k, val in fl.values.items()}, "eps": shoot.eps},
        regularization=regularization_text(shoot))


# ---------------------------------------------------------------------------------------------
# members of a homotopy in a problem parameter
# ---------------------------------------------------------------------------------------------

def sweep_record(shoot: RegularizedShooting, z: np.ndarray, options: MemberOptions | None = None) -> dict:
    """t_f, H drift and the interior / singular intervals and singular pieces of the regularized
    control (module docstring) on ``options.sweep_points`` samples.  Keys (stable, the paper's
    u3 in the names for every problem): tf, cost... see `pmp_shoot.singular` docs."""
    opt = options or MemberOptions()
    smp = sample(shoot, z, opt.sweep_points)
    t, U, i = smp.t, smp.U, shoot.control
    c, b = interval(shoot.flow, i)
    a = np.abs(U[:, i] - c) / b
    us_all = singular_controls(shoot, smp.Y, U)
    deep = runs_below(t, a, opt.depth, opt.min_length)
    half = runs_below(t, a, 0.5, opt.min_length)
    mins = [float(a[(t >= r[0]) & (t <= r[1])].min()) for r in deep]
    agree, peak = [], []
    for r0, r1 in deep:
        q = (t >= r0 + 0.25 * (r1 - r0)) & (t <= r1 - 0.25 * (r1 - r0))
        d = U[q, i] - us_all[q]
        agree.append(float(np.sqrt(np.mean(np.square(d))) / b) if len(d) else float("nan"))
        peak.append(float(np.max(np.abs(us_all[q] - c))) if np.any(q) else float("nan"))
    sing = [r for r, g in zip(deep, agree) if g < opt.agree]
    off = np.where(a < opt.depth, np.abs(U[:, i] - us_all) / b, np.inf)
    pieces = runs_below(t, np.nan_to_num(off, nan=np.inf), opt.agree, opt.min_length)
    y0 = shoot.initial_point(z)
    h_ref = 0.0 if shoot.flow.problem.tf_free else float(smp.H[0])
    return {"tf": shoot.tf(z), "costate0": [float(v) for v in y0[shoot.flow.n:]], "eps": shoot.eps,
            "nodes": shoot.nodes, "hamiltonian_drift": float(np.nanmax(np.abs(smp.H - h_ref))),
            "interior": deep, "interior_count": len(deep),
            "interior_length": float(sum(r[1] - r[0] for r in deep)),
            "longest_interior": float(max([r[1] - r[0] for r in deep], default=0.0)),
            "interior_05_count": len(half), "interior_05_length": float(sum(r[1] - r[0] for r in half)),
            "min_abs_u3_interior": mins, "u3_minus_using_rms": agree, "max_abs_using_core": peak,
            "singular": sing, "singular_count": len(sing), "singular_length": float(sum(r[1] - r[0] for r in sing)),
            "singular_pieces": pieces, "singular_pieces_count": len(pieces),
            "singular_pieces_length": float(sum(r[1] - r[0] for r in pieces)),
            "longest_singular_piece": float(max([r[1] - r[0] for r in pieces], default=0.0))}


def flags(row: Mapping) -> tuple[bool, bool, bool]:
    """(interior intervals, singular intervals (rms test), singular pieces (pointwise test))."""
    return (row["interior_count"] > 0, row.get("singular_count", 0) > 0, row.get("singular_pieces_count", 0) > 0)


# ---------------------------------------------------------------------------------------------
# THE Structure of a member
# ---------------------------------------------------------------------------------------------

def _sign_runs(t: np.ndarray, s: np.ndarray, a: float, b: float) -> list[tuple[float, float, int]]:
    """(t0, t1, sign) runs of the sign ``s`` on [a, b] (cut halfway between samples)."""
    mask = (t >= a) & (t <= b)
    tt, ss = t[mask], np.where(s[mask] >= 0, 1, -1)
    if not len(tt):
        return [(a, b, 1)]
    cuts = [a] + [0.5 * (tt[k] + tt[k + 1]) for k in range(len(tt) - 1) if ss[k] != ss[k + 1]] + [b]
    out = []
    for c0, c1 in zip(cuts[:-1], cuts[1:]):
        mid = (tt >= c0) & (tt <= c1)
        out.append((c0, c1, int(ss[mid][0]) if np.any(mid) else int(ss[np.argmin(np.abs(tt - c0))])))
    return out


def member_structure(shoot: RegularizedShooting, z: np.ndarray, *, npoints: int = 20001, min_singular: float = 0.05,
                     agree: float = 0.05) -> Structure:
    """THE Structure of a member: the regularized control singular on its interior runs longer
    than ``min_singular`` (with rms |u_i - u_i_sing| / b on each core as ``feedback_rms``, tested
    against ``agree``), bang by the sign of phi_i between them; every other bang control bang by
    the sign of its switching function; a smooth control smooth or saturated by its value."""
    smp = sample(shoot, z, npoints)
    fl, i = shoot.flow, shoot.control
    t, tf = smp.t, shoot.tf(z)
    c, b = interval(fl, i)
    cores = [r for r in interior_runs(t, smp.PHI[:, i] / (2.0 * shoot.eps), -b, b) if r[1] - r[0] >= min_singular]
    controls = []
    for j, name in enumerate(fl.problem.control_names):
        arcs: list[ControlArc] = []
        if j == i:
            edges = [0.0] + [x for r in cores for x in r] + [tf]
            for q in range(len(edges) - 1):
                a_, b_ = edges[q], edges[q + 1]
                if b_ <= a_:
                    continue
                if q % 2 == 1:
                    cm = (t >= a_ + 0.25 * (b_ - a_)) & (t <= b_ - 0.25 * (b_ - a_))
                    us = singular_controls(shoot, smp.Y[cm], smp.U[cm])
                    rms = float(np.sqrt(np.mean((smp.U[cm, i] - us) ** 2)) / b) if np.any(cm) else None
                    mean = float(np.mean(smp.U[cm, i])) if np.any(cm) else None
                    arcs.append(ControlArc("singular", a_, b_, value=mean, t0_source="interior run",
                                           t1_source="interior run", feedback_rms=rms))
                else:
                    for c0, c1, sg in _sign_runs(t, smp.PHI[:, i], a_, b_):
                        arcs.append(ControlArc("bang+" if sg > 0 else "bang-", c0, c1, t0_source="switching function",
                                               t1_source="switching function"))
        elif fl.law_kinds[j] == "bang":
            for c0, c1, sg in _sign_runs(t, smp.PHI[:, j], 0.0, tf):
                arcs.append(ControlArc("bang+" if sg > 0 else "bang-", c0, c1, t0_source="switching function",
                                       t1_source="switching function"))
        else:
            u = smp.U[:, j]
            kind = np.where(u >= fl.hi[j], 2, np.where(u <= fl.lo[j], 0, 1))
            for c0, c1, k in _value_runs(t, kind, tf):
                arcs.append(ControlArc(("saturated-", "smooth", "saturated+")[k], c0, c1))
        merged: list[ControlArc] = []       # neighbours of one kind joined; singular arcs stay apart
        for _, first, stop in runs(range(len(arcs)),
                                   key=lambda q: (arcs[q].kind, q if arcs[q].kind == "singular" else -1)):
            arcs[first].t1 = arcs[stop - 1].t1
            merged.append(arcs[first])
        controls.append(ControlStructure(name, merged, feedback_tol=agree if j == i else None))
    return Structure(controls, tf, source=f"regularized member (eps = {shoot.eps:.3g})")


def _value_runs(t: np.ndarray, kind: np.ndarray, tf: float) -> list[tuple[float, float, int]]:
    """(t0, t1, value) runs of the integer samples ``kind`` on [0, tf] (cut halfway between samples)."""
    n = len(t)
    return [(0.0 if k == 0 else 0.5 * (t[k - 1] + t[k]), tf if j == n else 0.5 * (t[j - 1] + t[j]), int(v))
            for v, k, j in runs(kind)]
