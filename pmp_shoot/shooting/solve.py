"""From a guess to an Extremal: Newton on a shooting function, then the conditions measured.

- `solve_formulation`: Newton (`newton.newton`) on any formulation from its unknowns, and the
  `Extremal` of the point reached (`extremal_of`), converged or not;
- `shoot`: event-driven multiple shooting from (lambda(0), t_f) -- ``nodes`` segments, then
  ``fallback_nodes`` from the same guess if that fails, the better result kept;
- `refine_structure`: switching-time shooting of a guessed bang-bang structure (arcs with
  control values), the better-conditioned refinement when a structure is known;
- `solve_guess`: the path of ``pmp-shoot solve``: the structure first when the guess carries one,
  then event-driven multiple shooting, which lets the structure change if the maximum condition
  asks for it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import InputError, ShootingError
from ..flow.flow import HamiltonianFlow
from ..runs import runs
from ..solution.extremal import Extremal
from ..solution.measure import measure, symmetry_report
from .formulations import Formulation, MultipleShooting, SwitchingTimeShooting
from .newton import RESIDUAL_TOL, NewtonOptions, NewtonReport, newton

#: Newton options of event-driven shooting (the vehicle's simple shooting has cond ~1e7: a
#: trust region with the exact Jacobian, then Newton polish)
SHOOTING = NewtonOptions(tol=RESIDUAL_TOL, globalization="trust-region", trust_method="dogbox", max_nfev=300, polish=6)
#: Newton options of switching-time shooting (well conditioned: damped Newton)
SWITCHING_TIMES = NewtonOptions(tol=1e-11, globalization="line-search", max_iter=30, polish=0)


def scaled(options: NewtonOptions, shoot: Formulation) -> NewtonOptions:
    """``options`` with the relative convergence test of ``shoot`` (its `residual_scale`) unless
    they carry a scale of their own."""
    return options if options.scale is not None else dataclasses.replace(options, scale=shoot.residual_scale)


def extremal_of(shoot: Formulation, z: np.ndarray, report: NewtonReport, *, method: str, attempts=None,
                measured: dict | None = None) -> Extremal:
    """The Extremal at the unknowns z of ``shoot``, its necessary conditions measured (or taken
    from ``measured``, the `measure` of ``shoot.segments(z)`` already made by the caller)."""
    fl = shoot.flow
    z = np.asarray(z, float)
    segments = shoot.segments(z)
    nu = shoot.nu(z)
    nc = measured if measured is not None else measure(fl, segments, nu)
    tr = nc["trajectory"]
    names = fl.problem.control_names
    st = {name: [float(s.t) for s in tr.switches if s.name == name] for name in names}
    converged = bool(report.converged and tr.converged)
    reason = report.reason
    if report.converged and not tr.converged:
        reason = f"integration of the converged extremal failed: {tr.reason}"
    legendre = nc["checks"].get("legendre")
    if converged and legendre is not None and not legendre["max"] < 0:
        converged = False
        reason = (f"the Legendre condition fails along the extremal: d2H/d{legendre['control']}2 = "
                  f"{legendre['max']:.3g} >= 0 at t = {legendre['t']:.6g} "
                  "(the stationary control is not the maximizer)")
    tf = float(segments[-1].t1)
    extra: dict[str, Any] = {"continuity_defect": nc["continuity_defect"]}
    if np.isfinite(report.tolerance):       # the convergence test used: |S| <= tol x scale = tolerance
        extra["tolerance"] = {"tol": float(report.tolerance / report.scale), "scale": float(report.scale),
                              "tolerance": float(report.tolerance)}
    if isinstance(shoot, MultipleShooting) and shoot.nodes > 1:
        extra["node_fractions"] = [float(v) for v in shoot.fractions]
        extra["node_values"] = [[float(x) for x in v] for v in shoot.node_values(z)]
    if len(nu):
        extra["multipliers"] = [float(v) for v in nu]
    if any(s.arc.mode is not None for s in segments):
        constrained = any(s.arc.boundary is not None for s in segments)
        extra["segments"] = [{"t0": s.t0, "t1": s.t1, "y0": [float(v) for v in s.y0],
                              "mode": list(s.arc.mode) if s.arc.mode is not None else None,
                              **({"sigma0": [int(v) for v in s.arc.sigma0], "detect": [bool(v) for v in s.arc.detect],
                                  "boundary": s.arc.boundary} if constrained else {})}
                             for s in segments]
    y0 = shoot.initial_point(z)
    return Extremal(
        converged=converged, reason=reason, model=fl.problem.name, parameters=dict(fl.values), tf=tf,
        costate0=[float(v) for v in y0[fl.n:]], state0=[float(v) for v in y0[:fl.n]], switching_times=st,
        arcs=nc["arcs"], switches=[s.to_dict() for s in tr.switches], residual_norm=float(report.residual_norm),
        residual_history=[float(h) for h in report.history], hamiltonian_drift=nc["hamiltonian_drift"],
        terminal_error=nc["terminal_error"], maximum_condition=nc["maximum_condition"], cost=float(nc["cost"]),
        tf_free=bool(fl.problem.tf_free), checks=nc["checks"], method=method,
        nodes=int(getattr(shoot, "nodes", 1)), iterations=int(report.iterations),
        condition_number=float(report.condition_number), solve_seconds=float(report.seconds),
        attempts=list(attempts or []), symmetry=symmetry_report(nc["arcs"], tf), extra=extra, problem=fl.problem)


def solve_formulation(shoot: Formulation, z0: np.ndarray, options: NewtonOptions, *, method: str,
                      attempts=None) -> tuple[Extremal, NewtonReport]:
    """Newton on ``shoot`` from z0; the Extremal of the point reached and the report."""
    report = newton(lambda z: shoot(z, jacobian=True), z0, scaled(options, shoot))
    return extremal_of(shoot, report.z, report, method=method, attempts=attempts), report


def _y0(flow: HamiltonianFlow, costate0: Sequence[float], state0: Sequence[float] | None = None) -> np.ndarray:
    lam = np.asarray(costate0, float)
    if lam.shape != (flow.n,) or not np.all(np.isfinite(lam)):
        raise InputError(f"costate guess must be {flow.n} finite numbers, got {np.asarray(costate0).tolist()}")
    x0 = np.where(np.isnan(flow.x0), 0.0, flow.x0) if state0 is None else np.asarray(state0, float)
    x0 = np.where(np.array(flow.problem.initial_free), x0, flow.x0)
    return np.concatenate([x0, lam])


def shoot(flow: HamiltonianFlow, costate0: Sequence[float], tf: float | None, *, nodes: int = 3,
          fallback_nodes: int | None = 5, options: NewtonOptions = SHOOTING, state0: Sequence[float] | None = None,
          nu: Sequence[float] | None = None) -> Extremal:
    """Event-driven multiple shooting from (lambda(0), t_f): ``nodes`` equal segments in t/t_f,
    then ``fallback_nodes`` if that does not converge (the better result is kept; both attempts
    are recorded).  Non-convergence is a reported result."""
    y0 = _y0(flow, costate0, state0)
    attempts: list[tuple[int, NewtonReport, MultipleShooting]] = []
    for N in [nodes] + ([fallback_nodes] if fallback_nodes and fallback_nodes != nodes else []):
        sh = MultipleShooting(flow, np.linspace(0.0, 1.0, N + 1))
        try:
            z0 = sh.initial_vector(y0, tf, nu)
        except ShootingError as exc:
            attempts.append((N, NewtonReport(converged=False, reason=str(exc), z=np.empty(0),
                                             residual_norm=np.inf), sh))
            continue
        report = newton(lambda z, sh=sh: sh(z, jacobian=True), z0, scaled(options, sh))
        attempts.append((N, report, sh))
        if report.converged:
            break
    usable = [a for a in attempts if a[1].z.size]
    if not usable:
        N, rep, sh = attempts[-1]
        raise ShootingError(f"the guess cannot be integrated: {rep.reason}")
    N, report, sh = min(usable, key=lambda a: (not a[1].converged, a[1].residual_norm))
    return extremal_of(sh, report.z, report, method="simple" if N == 1 else "multiple",
                       attempts=[{"nodes": a, "reason": r.reason} for a, r, _ in attempts])


def structure_of_arcs(flow: HamiltonianFlow, arcs: Sequence[Mapping]) -> tuple[np.ndarray, list[int], list[float]]:
    """(sigma on the first arc, switch events, their times) of a bang-bang arc list
    ``[{t0, t1, u}, ...]``; InputError if an arc is not bang in every control."""
    if not arcs:
        raise InputError("no arcs given")
    if any(kind != "bang" for kind in flow.law_kinds):
        raise InputError("switching-time shooting needs bang controls only")
    signs = []
    for k, a in enumerate(arcs):
        u = np.asarray([np.nan if v is None else v for v in a["u"]], float)
        if u.shape != (flow.m,):
            raise InputError(f"arc {k + 1} has {u.size} control values, the problem has {flow.m}")
        s = np.where(np.isclose(u, flow.hi, rtol=1e-9, atol=1e-12), 1,
                     np.where(np.isclose(u, flow.lo, rtol=1e-9, atol=1e-12), -1, 0))
        if np.any(s == 0):
            j = int(np.flatnonzero(s == 0)[0])
            raise InputError(f"arc {k + 1} is not bang in {flow.problem.control_names[j]} (u = {u[j]:g})")
        signs.append(s)
    sigma0 = np.zeros(flow.ne, dtype=np.int64)
    for j in range(flow.m):
        sigma0[flow.control_events(j)[0]] = signs[0][j]
    events, times = [], []
    for k in range(len(signs) - 1):
        for j in np.flatnonzero(signs[k] != signs[k + 1]):
            events.append(flow.control_events(int(j))[0])
            times.append(float(arcs[k]["t1"]))
    return sigma0, events, times


def refine_structure(flow: HamiltonianFlow, costate0: Sequence[float], tf: float | None,
                     arcs: Sequence[Mapping], options: NewtonOptions = SWITCHING_TIMES
                     ) -> tuple[Extremal, NewtonReport]:
    """Switching-time shooting of the bang-bang structure of ``arcs`` from (lambda(0), t_f)."""
    sigma0, events, times = structure_of_arcs(flow, arcs)
    sh = SwitchingTimeShooting(flow, sigma0, events)
    z0 = sh.vector(_y0(flow, costate0), times, tf)
    ext, rep = solve_formulation(sh, z0, options, method="switching-time")
    ext.extra["switching_time_unknowns"] = [
        {"control": flow.problem.control_names[flow.event_control[e]], "t": float(t)}
        for e, t in zip(events, sh.times(rep.z))]
    return ext, rep


def _signs(arcs) -> list[tuple]:
    """The sequence of distinct control-sign tuples of a list of arcs (Arc or {"u": [...]})."""
    def key(a) -> tuple:
        u = a["u"] if isinstance(a, Mapping) else a.u
        return tuple(None if v is None else (1 if v > 0 else -1 if v < 0 else 0) for v in u)

    return [k for k, _, _ in runs(arcs, key=key)]


def solve_guess(flow: HamiltonianFlow, costate0: Sequence[float], tf: float | None, *,
                arcs: Sequence[Mapping] | None = None, nodes: int = 3, fallback_nodes: int | None = 5,
                tol: float = RESIDUAL_TOL) -> Extremal:
    """Refine the guess's structure first (when it carries bang-bang arcs), then solve by
    event-driven multiple shooting.  ``ext.extra["refinement"]`` records the first stage."""
    refinement = None
    lam0, t_final = list(costate0), tf
    if arcs:
        try:
            ref, rep = refine_structure(flow, costate0, tf, arcs)
            refinement = {"method": "switching-time shooting", "converged": bool(rep.converged),
                          "reason": rep.reason, "iterations": int(rep.iterations),
                          "residual_norm": float(rep.residual_norm),
                          "condition_number": float(rep.condition_number), "seconds": float(rep.seconds)}
            if rep.converged:
                lam0, t_final = ref.costate0, ref.tf
                same = _signs(ref.arcs) == _signs(arcs)
                refinement["structure_consistent"] = bool(same)
                if not same:
                    refinement["reason"] += (
                        "; but with these costates the maximum condition selects another structure "
                        f"({len(ref.arcs)} arcs instead of {len(arcs)}): the guessed structure is not "
                        "extremal here (continue in the parameter instead: pmp-shoot continue)")
        except (InputError, ShootingError) as exc:
            refinement = {"method": "switching-time shooting", "converged": False,
                          "reason": f"structure not usable: {exc}"}
    opts = NewtonOptions(tol=tol, globalization="trust-region", trust_method="dogbox", max_nfev=300, polish=6)
    ext = shoot(flow, lam0, t_final, nodes=nodes, fallback_nodes=fallback_nodes, options=opts)
    if refinement is not None:
        ext.extra["refinement"] = refinement
        ext.solve_seconds += float(refinement.get("seconds", 0.0))
    return ext
