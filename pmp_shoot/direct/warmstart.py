"""The indirect method warm-started by the direct one: from no guess at all to an `Extremal`.

transcription (`pmp_shoot.direct.transcription`) -> structure (`pmp_shoot.direct.detection`; a
singular arc on which u does not follow u_sing of the transcription's own y is re-read as
switches: a short bang arc or a fast switching smeared by the grid) -> costate, t_f and node
estimates (the NLP's multipliers, `pmp_shoot.direct.costates`) -> shooting -> a converged,
measured `Extremal`, by the route the structure calls for:

- **totally bang-bang** (every control bang on every arc): switching-time shooting of the
  detected structure (`pmp_shoot.shooting.solve.refine_structure`, well conditioned), then
  event-driven multiple shooting from its result, which lets the maximum condition change the
  structure if it asks for it; if that fails, event-driven multiple shooting from the
  transcription's own node values;
- **singular arcs** (of order 1): multiple shooting of the detected arc structure
  (`pmp_shoot.shooting.bangsingular`: bang arcs, singular arcs in the flow's singular mode, the
  junction conditions at every entry), from the transcription's arc boundaries and node values;
  arcs of order >= 2 are reported, not shot (the control chatters at their junctions);
- **otherwise** (smooth and saturated arcs): event-driven multiple shooting (``nodes`` segments,
  then the next count) from lambda(0), t_f and the node values (x, lambda)(s_k t_f) of the
  transcription.

``extra["warm_start"]`` of the result records the transcription (grid, t_f, cost, IPOPT status,
control scheme, the costate estimate), the detected structure and every route tried.  A route
whose extremal's cost is farther than h max(1, |cost|) from the transcription's has converged to
another extremal: it counts as failed (`consistent`).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np

from ..errors import PmpError, ShootingError, StructureError
from ..flow.flow import HamiltonianFlow
from ..problem.derivation import derive
from ..problem.statement import Problem
from ..results import Result, route_record
from ..shooting.arcspec import specs_from_structure
from ..shooting.bangsingular import BangSingularShooting
from ..shooting.constrained import ConstrainedShooting
from ..shooting.formulations import MultipleShooting
from ..shooting.newton import RESIDUAL_TOL, NewtonOptions
from ..shooting.solve import SHOOTING, refine_structure, shoot, solve_formulation
from ..solution.extremal import Extremal
from ..solution.structure import Structure
from .data import InitialGuess, Transcription
from .detection import detect_structure
from .junctions import constrained_plan
from .transcription import DEFAULTS
from .transcription import solve as transcribe

#: the segment counts of event-driven multiple shooting from a transcription, tried in turn
WARM_START_NODES = (10, 20)


@dataclass(kw_only=True)
class WarmStart(Result):
    """What the warm-started solve did: the transcription, its structure, the extremal, the routes."""

    transcription: Transcription
    structure: Structure | None
    extremal: Extremal | None
    routes: list[dict] = field(default_factory=list)
    seconds: dict = field(default_factory=dict)


def node_values(tr: Transcription, times: Sequence[float]) -> list[np.ndarray]:
    """(x, lambda) of the transcription at the times ``times`` (on its own time axis), linearly
    interpolated between grid points."""
    Y = np.hstack([tr.states, tr.costates])
    return [np.array([np.interp(t, tr.t, Y[:, j]) for j in range(Y.shape[1])]) for t in times]


def _y0(tr: Transcription) -> np.ndarray:
    return np.concatenate([tr.states[0], tr.costates[0]])


def shoot_multiple(flow: HamiltonianFlow, tr: Transcription, nodes: int = 10, options: NewtonOptions = SHOOTING
                   ) -> Extremal:
    """Event-driven multiple shooting (``nodes`` equal segments in t/t_f) from the transcription's
    lambda(0), t_f, nu and node values."""
    fractions = np.linspace(0.0, 1.0, int(nodes) + 1)
    sh = MultipleShooting(flow, fractions)
    ys = node_values(tr, fractions[1:-1] * tr.tf)
    nu = tr.nu if np.size(tr.nu) == sh.layout.multipliers else None
    z0 = sh.vector(_y0(tr), tr.tf if flow.problem.tf_free else None, nu, ys)
    ext, _ = solve_formulation(sh, z0, options, method="multiple" if nodes > 1 else "simple")
    return ext


def shoot_switching_times(flow: HamiltonianFlow, tr: Transcription, st: Structure, tol: float = RESIDUAL_TOL
                          ) -> Extremal:
    """Switching-time shooting of the bang-bang structure ``st`` from the transcription's lambda(0)
    and t_f (`pmp_shoot.shooting.solve.refine_structure`); if it converges, event-driven multiple
    shooting (3, then 5 segments) from its result, which lets the maximum condition change the
    structure (``extra["refinement"]`` records the first stage).  If it does not, that result
    (not converged): shooting from the raw estimate alone would lose the transcription's nodes."""
    bounds = {n: (float(lo), float(hi)) for n, lo, hi in zip(st.names, tr.lower, tr.upper)}
    arcs = [{"t0": a, "t1": b, "u": u} for a, b, u in st.bang_arcs(bounds)]
    tf = tr.tf if flow.problem.tf_free else None
    ref, rep = refine_structure(flow, tr.costate0, tf, arcs)
    record = {"method": "switching-time shooting", "converged": bool(rep.converged), "reason": rep.reason,
              "iterations": int(rep.iterations), "residual_norm": float(rep.residual_norm),
              "condition_number": float(rep.condition_number), "seconds": float(rep.seconds)}
    if not rep.converged:
        ref.extra["refinement"] = record
        return ref
    opts = NewtonOptions(tol=tol, globalization="trust-region", trust_method="dogbox", max_nfev=300, polish=6)
    ext = shoot(flow, ref.costate0, ref.tf if flow.problem.tf_free else None, nodes=3, fallback_nodes=5, options=opts)
    ext.extra["refinement"] = record
    ext.solve_seconds += float(rep.seconds)
    return ext


def shoot_arc_structure(flow: HamiltonianFlow, tr: Transcription, st: Structure,
                        options: NewtonOptions = SHOOTING) -> Extremal:
    """Bang-singular shooting of the detected arc structure (`pmp_shoot.shooting.bangsingular`:
    the singular control's arcs in the flow's singular mode, junction conditions at their
    entries) from the transcription's arc times and node values."""
    singular = [j for j, c in enumerate(st.controls) if c.singular_arcs]
    if len(singular) != 1:
        raise StructureError(f"bang-singular shooting of {len(singular)} controls with singular arcs is not "
                             "supported (one singular control)")
    specs, times = specs_from_structure(st, singular[0], flow.law_kinds, min_bang=0.5 * tr.h)
    sh = BangSingularShooting(flow, specs)
    nu = tr.nu if np.size(tr.nu) == sh.layout.multipliers else None
    z0 = sh.guess_from_states(tr.costates[0], times, lambda ts: np.array(node_values(tr, ts)),
                              state0=tr.states[0], nu=nu)
    ext, report = solve_formulation(sh, z0, options, method="bang-singular")
    T = np.concatenate([[0.0], sh.times(report.z)])
    ext.extra["arc_structure"] = [{"t0": float(T[k]), "t1": float(T[k + 1]), "kinds": dict(zip(st.names, arc.kinds))}
                                  for k, arc in enumerate(specs)]
    return ext


#: damped Newton for the square constrained-arc systems (least squares as fallback)
CONSTRAINED = NewtonOptions(tol=RESIDUAL_TOL, max_iter=40, globalization="line-search", armijo=1e-4, max_halvings=10,
                            fallback=True, polish=6, max_nfev=300)


def shoot_constrained(flow: HamiltonianFlow, tr: Transcription, st: Structure,
                      options: NewtonOptions = CONSTRAINED) -> Extremal:
    """Constrained-arc shooting (`pmp_shoot.shooting.constrained`) of the boundary arcs and touch
    points the transcription shows (`pmp_shoot.direct.junctions.constrained_plan`): lambda(0),
    the junction times and the node values from the transcription (the costate just before an
    entry or a touch point, just after an exit: the two conventions agree off the boundary), the
    jump multipliers from 0."""
    singular = [j for j, kind in enumerate(flow.law_kinds) if kind == "bang" and flow.singular_order(j) > 0]
    items, times = constrained_plan(st, flow.problem, tr.h, singular)
    sh = ConstrainedShooting(flow, items)
    nu = tr.nu if np.size(tr.nu) == sh.layout.multipliers else None
    side = {}
    for jc in sh.junctions:
        side[jc.time] = -1.0 if jc.kind in ("entry", "touch") else 1.0
    T = np.concatenate([[0.0], times])
    nodes_at = []
    for k, a in enumerate(sh.arcs):
        for s in range(a.nodes):
            if k == 0 and s == 0:
                continue
            t = T[k] + s / a.nodes * (T[k + 1] - T[k])
            nodes_at.append(t + (2.0 * tr.h * side.get(k, 0.0) if s == 0 else 0.0))
    z0 = sh.vector(np.concatenate([tr.states[0], tr.costates[0]]), times, nu, node_values(tr, nodes_at))
    ext, report = solve_formulation(sh, z0, options, method="constrained-arc")
    rec = sh.record(report.z)
    ext.extra["constrained_arcs"] = {**rec, "plan": sh.plan, "unknowns": [float(v) for v in report.z]}
    if ext.converged and not rec["signs_ok"]:
        bad = next(c for c in rec["checks"] if not c["ok"])
        ext.converged, ext.reason = False, (f"not an extremal of the constrained problem: a sign condition fails: "
                                            f"{bad['check']} ({bad['value']:.3g})")
    return ext


def consistent(ext: Extremal, tr: Transcription, factor: float = 1.0) -> bool:
    """Whether a shot extremal can be the transcription's: costs within ``factor`` h max(1, |cost|)
    (plus t_f times the transcription's ``cost_bias``, where it smoothed an L1 or norm cost).
    The discretization error is O(h^2); a route that converges farther away has found another
    extremal (the vehicle at I = 0.12, |u3| <= 0.08, N = 1000: 10.0436 from a transcription at
    9.7414, when shooting from lambda(0) alone).  Nearby extremals (within h) are not told apart."""
    bias = float(getattr(tr, "cost_bias", 0.0)) * float(tr.tf)
    return abs(ext.cost - tr.cost) <= factor * tr.h * max(1.0, abs(tr.cost)) + bias


def _failed(flow: HamiltonianFlow, tr: Transcription, reason: str) -> Extremal:
    """An unconverged Extremal at the transcription's estimates (nothing could be shot)."""
    names = flow.problem.control_names
    return Extremal(converged=False, reason=reason, model=flow.problem.name, parameters=dict(flow.values),
                    tf=float(tr.tf), costate0=[float(v) for v in tr.costate0], state0=[float(v) for v in tr.state0],
                    switching_times={n: [] for n in names}, arcs=[], switches=[], residual_norm=math.inf,
                    residual_history=[], hamiltonian_drift=math.nan, terminal_error=math.nan,
                    maximum_condition=math.nan, cost=float(tr.cost), tf_free=bool(flow.problem.tf_free),
                    method="none", problem=flow.problem)


def _route(method: str, ext: Extremal | None, seconds: float, reason: str | None = None) -> dict[str, Any]:
    """A route's record in the one format (`pmp_shoot.results.route_record`); ``method`` repeats
    the route's name under the key older readers know."""
    rec = route_record(method, ext, seconds, reason)
    rec["method"] = method
    return rec


def _record(tr: Transcription, st: Structure | None, routes: list[dict]) -> dict[str, Any]:
    return {"transcription_grid": int(tr.grid), "transcription_tf": float(tr.tf),
            "transcription_cost": float(tr.cost), "transcription_controls": tr.control_scheme,
            "transcription_status": tr.status, "transcription_smoothing": float(tr.smoothing),
            "costate0_estimate": [float(v) for v in tr.costate0],
            "structure": st.to_dict() if st is not None else None,
            "structure_label": st.label if st is not None else None, "routes": routes}


def warm_start(problem: Problem, values: Mapping[str, float] | None = None, *,
               transcription: Transcription | None = None, flow: HamiltonianFlow | None = None,
               nodes: Sequence[int] = WARM_START_NODES, tol: float = RESIDUAL_TOL, verbose: bool = False,
               stream: TextIO | None = None, **options: Any) -> WarmStart:
    """transcription -> structure -> shooting (module docstring); a `WarmStart` (converged when
    its extremal is).  ``options`` go to `pmp_shoot.direct.transcription.solve` (grid, grids,
    controls, starts, seed, smoothing, max_iter, tf_max, progress, ...); ``transcription``: an
    already solved one (then ``options`` are not used).  ``nodes``: the segment counts of
    event-driven multiple shooting, tried in turn."""
    out = stream or sys.stderr
    t0 = time.perf_counter()
    tr = transcription
    if tr is None:
        tr = transcribe(problem, values, verbose=verbose, stream=stream, **options)
    values = dict(tr.parameters)
    t1 = time.perf_counter()
    seconds: dict[str, float] = {"transcription": t1 - t0}
    fl = flow if flow is not None else HamiltonianFlow(problem, values)
    st = detected = detect_structure(tr, flow=fl)
    if any(len(c.singular_arcs) > len(c.verified_singular_arcs) for c in st.controls if c.feedback_tol is not None):
        st = detect_structure(tr, flow=fl, verified_only=True)
    routes: list[dict] = []
    record_of: dict[int, dict] = {}     # id(extremal) -> its route's record

    def done(ext: Extremal | None, reason: str) -> WarmStart:
        seconds["shooting"] = time.perf_counter() - t1
        if ext is not None and id(ext) in record_of:
            record_of[id(ext)]["kept"] = True
        if ext is None:
            ext = _failed(fl, tr, reason)
        ext.extra["warm_start"] = _record(tr, st, routes)
        if detected is not st:
            ext.extra["warm_start"]["structure_detected"] = detected.to_dict()
        return WarmStart(converged=bool(ext.converged), reason=ext.reason if ext.converged else reason,
                         transcription=tr, structure=st, extremal=ext, routes=routes, seconds=seconds)

    if not tr.feasible:
        return done(None, f"transcription failed: IPOPT status {tr.status}")

    def attempt(method: str, fn) -> Extremal | None:
        start = time.perf_counter()
        try:
            ext = fn()
        except (PmpError, ValueError, np.linalg.LinAlgError) as exc:   # a route that cannot be set up
            routes.append(_route(method, None, time.perf_counter() - start, str(exc)))
            if verbose:
                out.write(f"{method}: {exc}\n")
            return None
        if ext.converged and not consistent(ext, tr):
            ext.converged = False
            ext.reason = (f"converged to another extremal: cost {ext.cost:.10g} against the transcription's "
                          f"{tr.cost:.10g}")
        routes.append(_route(method, ext, time.perf_counter() - start))
        record_of[id(ext)] = routes[-1]
        if verbose:
            out.write(f"{method}: {ext.reason}\n")
            out.flush()
        return ext

    laws = derive(problem).laws
    best: Extremal | None = None

    def keep(ext: Extremal | None) -> bool:
        nonlocal best
        if ext is None:
            return False
        if best is None or (ext.converged, -ext.residual_norm) > (best.converged, -best.residual_norm):
            best = ext
        return bool(ext.converged)

    if st.constraints and any(c.arcs for c in st.constraints):
        if keep(attempt("constrained-arc shooting", lambda: shoot_constrained(fl, tr, st))):
            return done(best, "")
    if st.singular_count():
        high = [c.name for j, c in enumerate(st.controls) if c.singular_arcs and fl.singular_order(j) >= 2]
        if high:
            return done(None, f"singular arcs of order >= 2 in {', '.join(high)}: the optimal control chatters at "
                              "their junctions (McDanell and Powers), no finite bang-singular structure exists to "
                              "shoot; the regularization homotopy approximates it (pmp-shoot solve --singular)")
        if keep(attempt("arc-structure shooting", lambda: shoot_arc_structure(fl, tr, st))):
            return done(best, "")
        return done(best, best.reason if best is not None else "arc-structure shooting could not be set up")
    if st.bang_bang and all(law.kind == "bang" for law in laws):
        if keep(attempt("switching-time shooting, then multiple shooting",
                        lambda: shoot_switching_times(fl, tr, st, tol))):
            return done(best, "")
    opts = NewtonOptions(tol=tol, globalization="trust-region", trust_method="dogbox", max_nfev=300, polish=6)
    for K in nodes:
        if keep(attempt(f"multiple shooting ({int(K)} segments)", lambda K=K: shoot_multiple(fl, tr, int(K), opts))):
            return done(best, "")
    return done(best, best.reason if best is not None else "no shooting route could be evaluated")


def guess_transcription_start(flow: HamiltonianFlow, costate0: Sequence[float], tf: float | None, grid: int,
                              controls: str, state0: Sequence[float] | None = None) -> InitialGuess:
    """An initial point of the NLP from a shooting guess: its trajectory (every event located) at
    the grid times, the maximizing controls at the control points, lambda(t_{k+1}) as the defect
    multipliers and dH/du as their sign estimates (`pmp_shoot.direct.costates`: no sign flip).
    ShootingError if the guess cannot be integrated."""
    T = float(tf) if flow.problem.tf_free else float(flow.tf_fixed)
    x0 = np.where(np.isfinite(flow.x0), flow.x0, 0.0) if state0 is None else np.asarray(state0, float)
    y0 = np.concatenate([x0, np.asarray(costate0, float)])
    nodal = controls == "nodal"
    t = np.linspace(0.0, T, int(grid) + 1)
    mid = 0.5 * (t[:-1] + t[1:])
    times = np.sort(np.concatenate([t, mid]))
    r = flow(y0, 0.0, T, t_eval=times)
    if not r.converged:
        raise ShootingError(f"the guess cannot be integrated: {r.reason}")
    Y = r.y_eval
    grid_rows, mid_rows = Y[0::2], Y[1::2]
    at = grid_rows if nodal else mid_rows
    pts = flow.grid(at)
    return InitialGuess(T, grid_rows[:, :flow.n].copy(), pts["u"], multipliers=grid_rows[1:, flow.n:].copy(),
                        switching=pts["phi"])


#: the grid of the transcription route's first NLP (`warm_start_from_guess`)
COARSE_GRID = 200


def warm_start_from_guess(flow: HamiltonianFlow, guess: Any, *, grid: int = 1000, coarse: int | None = COARSE_GRID,
                          tol: float = RESIDUAL_TOL, controls: str = DEFAULTS["controls"],
                          nodes: Sequence[int] = WARM_START_NODES,
                          **options: Any) -> Extremal:
    """The transcription route of a globalized solve: the Heun NLP from the guess's own trajectory
    (`guess_transcription_start`; ``guess`` has ``costate0``, ``tf`` and optionally ``state0``),
    then the warm start (`warm_start`) from that transcription.

    The first NLP is on the modest grid ``coarse`` (an infeasible start such as a rough guess's
    trajectory makes IPOPT slow on a fine grid: the vehicle at +-5 %, 9 s on N = 200 against
    minutes on N = 1000; the switching-time shooting of the detected structure needs no finer
    grid); only if its warm start does not converge, the NLP on ``grid`` cells from the coarse
    solution (interpolated), and its warm start.  ``coarse=None`` (or >= ``grid``): ``grid`` only.
    The better extremal is returned; ``extra["warm_start"]["grids"]`` records each attempt.
    ``options`` go to `pmp_shoot.direct.transcription.solve`."""
    grids = [int(grid)] if coarse is None or int(coarse) >= int(grid) else [int(coarse), int(grid)]
    start: Any = guess_transcription_start(flow, guess.costate0, guess.tf, grids[0], controls,
                                           getattr(guess, "state0", None))
    best: Extremal | None = None
    attempts: list[dict] = []
    for N in grids:
        tr = transcribe(flow.problem, flow.values, grids=[N], guess=start, controls=controls, **options)
        ext = warm_start(flow.problem, flow.values, transcription=tr, flow=flow, nodes=nodes, tol=tol).extremal
        attempts.append({"grid": N, "transcription_tf": float(tr.tf), "transcription_cost": float(tr.cost),
                         "status": tr.status, "converged": bool(ext.converged), "reason": ext.reason})
        if best is None or (ext.converged, -ext.residual_norm) > (best.converged, -best.residual_norm):
            best = ext
        if ext.converged or not tr.feasible:
            break
        start = tr
    assert best is not None
    best.extra["warm_start"]["start"] = "the guess's trajectory"
    best.extra["warm_start"]["grids"] = attempts
    return best


def solve_from_transcription(problem: Problem, values: Mapping[str, float] | None = None, **options: Any
                             ) -> Extremal:
    """No guess at all: transcription -> structure -> costate estimates -> shooting (`warm_start`,
    whose options this takes) -> the Extremal (converged or not; ``extra["warm_start"]`` says
    which route was taken and how every route fared)."""
    ws = warm_start(problem, values, **options)
    return ws.extremal
