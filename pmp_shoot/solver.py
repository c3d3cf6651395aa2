"""From a rough guess to the best extremal: the globalized solve, its documented chain of routes.

`solve(problem, guess)` tries, in order, until a route gives a converged extremal (strategy
``"auto"``), or only the route the user picks:

1. ``newton`` -- the guess as it is: its structure first when it carries one (switching-time
   shooting), then event-driven multiple shooting (`pmp_shoot.shooting.solve.solve_guess`);
2. ``structure`` -- the structure the guess itself produces: the guess is integrated with every
   event located, its arcs (when every control is bang) refined by switching-time shooting,
   the result verified by event-driven shooting (a far better conditioned system on the
   vehicle: condition 7e3 against 9e6);
3. ``transcription`` -- a direct transcription (Heun, IPOPT) warm-started from the guess's own
   trajectory (its states and controls on the grid), on a modest grid first (200 cells), then
   the transcription warm start (structure, costate estimates, shooting:
   `pmp_shoot.direct.warmstart.warm_start_from_guess`); the full ``grid`` only if that fails;
4. ``multistart`` -- the guess left aside: a transcription from generic starts (the smallest of
   their local minima, refined to ``grid``) and its warm start, as ``pmp-shoot solve
   --from-transcription`` (`pmp_shoot.direct.warmstart.warm_start`): the last resort when the
   guess's own neighbourhood holds no extremal, or only one slower than a known one.

The chain stops at the first converged route, unless the extremal it gives is not in the branch
catalogue (`pmp_shoot.analysis.branches`) while a faster one is known for the same parameters:
then the next routes are tried as well (a rough guess met by Newton on some far extremal).
Every route's outcome is recorded in ``extra["routes"]`` (route, converged, reason, t_f, cost,
seconds, kept) and the route of the extremal returned in ``extra["route"]``; among the
converged extremals met, the best (lowest cost) is returned, and the branch catalogue says
when a faster extremal is known for the same parameters.  A guess is a
`pmp_shoot.solution.guess.Guess` (costate0, t_f, optional structure).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .analysis.branches import identify
from .errors import InputError, PmpError
from .flow.flow import HamiltonianFlow
from .problem.statement import Problem
from .shooting.assembly import ArcMode
from .shooting.formulations import Segment, segment_count
from .shooting.newton import NewtonOptions
from .shooting.solve import refine_structure, shoot, solve_guess
from .solution.extremal import Extremal
from .solution.guess import Guess
from .solution.measure import measure

ROUTES = ("newton", "structure", "transcription", "multistart")
STRATEGIES = ("auto", *ROUTES)


def guess_structure(flow: HamiltonianFlow, costate0: Sequence[float], tf: float) -> list[dict]:
    """The arcs ``[{t0, t1, u}]`` that the guess (lambda(0), t_f) itself produces (every event
    located); [] if the integration fails or a control is not bang."""
    y0 = np.concatenate([np.where(np.isfinite(flow.x0), flow.x0, 0.0), np.asarray(costate0, float)])
    try:
        nc = measure(flow, [Segment(0.0, float(tf), y0, ArcMode())], npoints=201)
    except PmpError:
        return []
    if not nc["trajectory"].converged:
        return []
    arcs = nc["arcs"]
    if any(v is None for a in arcs for v in a.u):
        return []
    return [{"t0": a.t0, "t1": a.t1, "u": list(a.u)} for a in arcs]


def _route_newton(flow: HamiltonianFlow, guess: Guess, options: Mapping[str, Any]) -> Extremal:
    return solve_guess(flow, guess.costate0, guess.tf, arcs=guess.arcs or None, nodes=options.get("nodes", 3),
                       fallback_nodes=options.get("fallback_nodes", 5), tol=options.get("tol", 1e-10))


def _route_structure(flow: HamiltonianFlow, guess: Guess, options: Mapping[str, Any]) -> Extremal:
    if any(k != "bang" for k in flow.law_kinds):
        raise InputError("the structure route needs bang controls only")
    tf = guess.tf if flow.problem.tf_free else flow.tf_fixed
    arcs = guess_structure(flow, guess.costate0, tf)
    if not arcs:
        raise InputError("the guess's own trajectory has no usable bang-bang structure")
    ref, rep = refine_structure(flow, guess.costate0, guess.tf, arcs)
    if not rep.converged:
        return ref
    opts = NewtonOptions(tol=options.get("tol", 1e-10), globalization="trust-region", trust_method="dogbox",
                         max_nfev=300, polish=6)          # as solve_guess's: the caller's tolerance holds here too
    return shoot(flow, ref.costate0, ref.tf if flow.problem.tf_free else None, nodes=options.get("nodes", 3),
                 fallback_nodes=options.get("fallback_nodes", 5), options=opts)


def _route_transcription(flow: HamiltonianFlow, guess: Guess, options: Mapping[str, Any]) -> Extremal:
    from .direct.warmstart import warm_start_from_guess  # the direct layer: casadi, imported when used

    return warm_start_from_guess(flow, guess, grid=options.get("grid", 1000), coarse=options.get("coarse_grid", 200),
                                 tol=options.get("tol", 1e-10))


def _route_multistart(flow: HamiltonianFlow, guess: Guess, options: Mapping[str, Any]) -> Extremal:
    from .direct.warmstart import warm_start  # the direct layer: casadi, imported when used

    ext = warm_start(flow.problem, flow.values, flow=flow, grid=options.get("grid", 1000),
                     tol=options.get("tol", 1e-10)).extremal
    ext.extra["warm_start"]["start"] = "generic starts (the guess left aside)"
    return ext


_ROUTE_FUNCTIONS: dict[str, Callable[[HamiltonianFlow, Guess, Mapping[str, Any]], Extremal]] = {
    "newton": _route_newton, "structure": _route_structure, "transcription": _route_transcription,
    "multistart": _route_multistart}


def _better(a: Extremal, b: Extremal | None) -> bool:
    if b is None:
        return True
    if a.converged != b.converged:
        return a.converged
    if a.converged:
        return a.cost < b.cost - 1e-12 * max(1.0, abs(b.cost))
    return a.residual_norm < b.residual_norm


def faster_known(ext: Extremal, problem: Problem | None = None) -> float | None:
    """The t_f of a faster extremal the problem's catalogue (the known extremals its model declares,
    ``problem.data.known_extremals``; ``problem`` defaults to ``ext.problem``) knows for ``ext``'s
    parameters, when ``ext`` (converged, bang-bang) is not itself a known extremal; else None."""
    if not (ext.converged and ext.arcs and getattr(ext, "bang_bang", True)):
        return None
    try:
        ident = identify(ext, problem)
    except (PmpError, ValueError, KeyError):
        return None
    if ident.match is None and ident.best_tf is not None and ident.best_tf < ext.tf - 1e-9 * max(1.0, ext.tf):
        return float(ident.best_tf)
    return None


def solve(problem: Problem, guess: Guess, *, parameters: Mapping[str, float] | None = None,
          flow: HamiltonianFlow | None = None, strategy: str = "auto", tol: float = 1e-10,
          nodes: int = 3, fallback_nodes: int | None = 5, grid: int = 1000, coarse_grid: int | None = 200,
          all_routes: bool = False, log: Callable[[str], None] | None = None) -> Extremal:
    """The globalized solve (see the module docstring): the best extremal the routes meet.

    ``strategy``: "auto" (the chain, stopping at the first converged route unless
    ``all_routes`` or the catalogue knows a faster extremal than an unknown one met), or one
    route's name.  ``grid``, ``coarse_grid``: the transcription route's grids.  Returns the best
    Extremal (converged if any route converged) with ``extra["route"]`` the route that gave it
    and ``extra["routes"]`` the record of every route tried.
    """
    if strategy not in STRATEGIES:
        raise InputError(f"strategy must be one of {', '.join(STRATEGIES)}, got {strategy!r}")
    segment_count(nodes, "nodes")
    if fallback_nodes is not None:
        segment_count(fallback_nodes, "fallback_nodes")
    fl = flow if flow is not None else HamiltonianFlow(problem, parameters)
    routes = list(ROUTES) if strategy == "auto" else [strategy]
    options = {"tol": tol, "nodes": nodes, "fallback_nodes": fallback_nodes, "grid": grid, "coarse_grid": coarse_grid}
    best: Extremal | None = None
    best_route: dict | None = None
    record: list[dict] = []
    for name in routes:
        start = time.perf_counter()
        try:
            ext = _ROUTE_FUNCTIONS[name](fl, guess, options)
        except PmpError as exc:
            record.append({"route": name, "converged": False, "reason": str(exc),
                           "seconds": time.perf_counter() - start})
            if log:
                log(f"route {name}: {exc}")
            continue
        rec = {"route": name, "converged": bool(ext.converged), "reason": ext.reason, "tf": float(ext.tf),
               "cost": float(ext.cost) if math.isfinite(ext.cost) else None, "seconds": time.perf_counter() - start}
        record.append(rec)
        if log:
            log(f"route {name}: {ext.reason}" + (f" (t_f = {ext.tf:.10f})" if ext.converged else ""))
        if _better(ext, best):
            best, best_route = ext, rec
        if ext.converged and not all_routes:
            faster = faster_known(ext, problem)
            if faster is None:
                break
            rec["faster_known_tf"] = faster
            if log:
                log(f"route {name}: an extremal not in the catalogue; a faster one is known (t_f = {faster:.10f}): "
                    "trying the next routes")
    if best is None or best_route is None:
        raise PmpError("no route could be set up: " + "; ".join(f"{r['route']}: {r['reason']}" for r in record))
    best_route["kept"] = True
    best.extra["route"] = best_route["route"]
    best.extra["routes"] = record
    best.solve_seconds = sum(r["seconds"] for r in record)
    return best
