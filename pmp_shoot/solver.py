"""The one orchestrator: `solve(problem, start, options=SolveOptions())` decides the route from
whatever start there is to the best extremal; the public API, ``pmp-shoot solve`` and the atlas's
globalized-solve step call it.

**A given guess** (a `pmp_shoot.solution.guess.Guess`: costate0, t_f, optional structure) goes
through the globalized chain, tried in order until a route converges (strategy ``"auto"``), or
only the route the options name:

1. ``newton`` -- the guess as it is: its structure first when it carries one (switching-time
   shooting), then event-driven multiple shooting (`pmp_shoot.shooting.solve.solve_guess`);
2. ``structure`` -- the structure the guess itself produces: the guess is integrated with every
   event located, its arcs (when every control is bang) refined by switching-time shooting,
   the result verified by event-driven shooting (a far better conditioned system on the
   vehicle: condition 7e3 against 9e6);
3. ``transcription`` -- a direct transcription (Heun, IPOPT) warm-started from the guess's own
   trajectory (its states and controls on the grid), on a modest grid first (``coarse_grid``),
   then the transcription warm start (structure, costate estimates, shooting:
   `pmp_shoot.direct.warmstart.warm_start_from_guess`); the full ``grid`` only if that fails;
4. ``multistart`` -- the guess left aside: a transcription from generic starts (the smallest of
   their local minima, refined to ``grid``) and its warm start
   (`pmp_shoot.direct.warmstart.warm_start`): the last resort when the guess's own neighbourhood
   holds no extremal, or only one slower than a known one.

The chain stops at the first converged route, unless the extremal it gives is not in the branch
catalogue (`pmp_shoot.analysis.branches`) while a faster one is known for the same parameters:
then the next routes are tried as well (a rough guess met by Newton on some far extremal).

**No guess**: the start the problem's model ships at these parameters (``ModelData.start``, a
costate guess; `shipped_start`), solved as it is (the route ``newton``; another ``strategy``
runs the chain from it); else the regularized member it ships at these parameters: the
regularization homotopy eps -> ``eps_min`` from it (`regularize_member`); else the transcription
warm start (`pmp_shoot.direct.warmstart.warm_start`: the Heun transcription on ``grid`` with
``controls``, its structure, shooting on ``warm_start_nodes``) and, when that does not converge
and the transcription shows singular arcs of order >= 2 (the control chatters at their
junctions: no finite bang-singular extremal), the regularization homotopy from the
transcription (`regularize_transcription`).  ``shipped=False`` skips the shipped starts.

Every route tried is recorded in one format, ``{route, converged, reason, tf, cost, seconds,
kept}`` (`route_record`): in ``extra["routes"]`` of an `Extremal` (the route of the extremal
returned in ``extra["route"]``), in ``routes`` of a
`pmp_shoot.singular.pipeline.SingularSolution`; the warm start records its own routes (inside
``extra["warm_start"]["routes"]``) in the same format.  `orchestrate` returns the `Outcome`
(the solution, the start used, the routes, the warm start's transcription and structure for a
caller that prints them); `solve` returns its solution.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np

from .analysis.branches import identify
from .analysis.chattering import chattering_reason, end_point_chattering
from .analysis.constraints import path_constraint_report, violation_reason
from .direct.data import Transcription
from .direct.junctions import constrained_structure
from .direct.transcription import CONTROL_SCHEMES, DEFAULTS
from .direct.warmstart import COARSE_GRID, WARM_START_NODES, WarmStart
from .errors import InputError, PmpError
from .flow.flow import HamiltonianFlow
from .io import shipped, shipped_guess, shipped_member
from .problem.statement import Problem
from .results import Result, route_record
from .shooting.assembly import ArcMode
from .shooting.explore import cheapest, left_guess, left_guess_text
from .shooting.formulations import Segment, segment_count
from .shooting.newton import MAX_TOL, RESIDUAL_TOL, NewtonOptions
from .shooting.solve import refine_structure, shoot, solve_guess
from .singular.pipeline import EPS_MIN, SINGULAR_GRID, SingularSolution
from .solution.extremal import Extremal, Status
from .solution.guess import Guess, load_guess
from .solution.measure import measure

ROUTES = ("newton", "structure", "transcription", "multistart")
STRATEGIES = ("auto", *ROUTES)


@dataclass(frozen=True)
class SolveOptions:
    """How `solve` goes from a start to an extremal: every default in one place (module docstring).

    ``strategy``: "auto" (the chain) or one route's name; None: "auto" from a given guess,
    "newton" (the start as it is) from a shipped start.  ``tol``: the shooting residual
    tolerance on every route.  ``nodes``, ``fallback_nodes``: segments of event-driven multiple
    shooting from a guess (the second count tried if the first fails; None: no second).
    ``grid``: the transcription's grid (the guess's transcription routes and the no-guess warm
    start); ``coarse_grid``: the first grid of the guess's transcription route (None: ``grid``
    only); ``controls``: the control scheme of the no-guess transcription; ``guess_controls``:
    that of the guess's transcription routes; ``warm_start_nodes``: the segment counts of the
    no-guess warm start's multiple shooting.  ``all_routes``: try every route of the chain.
    ``shipped``: use the start the model ships when none is given.  ``regularize``: the
    regularization homotopy where the transcription calls for it; ``eps_min``, ``singular_grid``
    (the least grid of its transcription), ``bang_singular`` (also shoot the last member's finite
    bang-singular structure) and ``jsonl`` (the members' resumable file) are its options.
    """

    strategy: str | None = None
    tol: float = RESIDUAL_TOL
    nodes: int = 3
    fallback_nodes: int | None = 5
    grid: int = DEFAULTS["grid"]
    coarse_grid: int | None = COARSE_GRID
    controls: str = "cell"
    guess_controls: str = DEFAULTS["controls"]
    warm_start_nodes: tuple[int, ...] = WARM_START_NODES
    all_routes: bool = False
    shipped: bool = True
    regularize: bool = True
    eps_min: float = EPS_MIN
    singular_grid: int = SINGULAR_GRID
    bang_singular: bool = False
    jsonl: str | None = None

    def __post_init__(self) -> None:
        if self.strategy is not None and self.strategy not in STRATEGIES:
            raise InputError(f"strategy must be one of {', '.join(STRATEGIES)}, got {self.strategy!r}")
        for name in ("tol", "eps_min"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a finite number > 0, got {v!r}")
        if self.tol > MAX_TOL:
            raise InputError(f"tol must lie in (0, {MAX_TOL:.0e}] (a larger residual is not an extremal), "
                             f"got {self.tol!r}")
        for name in ("grid", "coarse_grid", "singular_grid"):
            v = getattr(self, name)
            if v is None and name == "coarse_grid":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 10:
                raise InputError(f"{name} must be a whole number of grid cells >= 10, got {v!r}")
        if isinstance(self.nodes, bool) or not isinstance(self.nodes, (int, np.integer)):
            raise InputError(f"nodes must be a whole number of segments, got {self.nodes!r}")
        segment_count(self.nodes, "nodes")
        if self.fallback_nodes is not None:
            if isinstance(self.fallback_nodes, bool) or not isinstance(self.fallback_nodes, (int, np.integer)):
                raise InputError(f"fallback_nodes must be a whole number of segments or None, got "
                                 f"{self.fallback_nodes!r}")
            segment_count(self.fallback_nodes, "fallback_nodes")
        ws = self.warm_start_nodes
        if (isinstance(ws, (str, bytes)) or not isinstance(ws, Sequence) or not ws
                or any(isinstance(k, bool) or not isinstance(k, (int, np.integer)) for k in ws)):
            raise InputError(f"warm_start_nodes must be a non-empty sequence of segment counts, got {ws!r}")
        for k in ws:
            segment_count(k, "warm_start_nodes")
        object.__setattr__(self, "warm_start_nodes", tuple(int(k) for k in ws))
        for name in ("controls", "guess_controls"):
            if getattr(self, name) not in CONTROL_SCHEMES:
                raise InputError(f"{name} must be one of {', '.join(CONTROL_SCHEMES)}, got {getattr(self, name)!r}")
        for name in ("all_routes", "shipped", "regularize", "bang_singular"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name} must be True or False, got {getattr(self, name)!r}")

    def replace(self, **changes: Any) -> SolveOptions:
        """A copy with ``changes`` (InputError for a name that is not an option)."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise InputError(f"unknown solve option{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} "
                             f"(the options: {', '.join(sorted(names))})")
        return dataclasses.replace(self, **changes)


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


def _route_newton(flow: HamiltonianFlow, guess: Guess, options: SolveOptions) -> Extremal:
    return solve_guess(flow, guess.costate0, guess.tf, arcs=guess.arcs or None, nodes=options.nodes,
                       fallback_nodes=options.fallback_nodes, tol=options.tol)


def _route_structure(flow: HamiltonianFlow, guess: Guess, options: SolveOptions) -> Extremal:
    if any(k != "bang" for k in flow.law_kinds):
        raise InputError("the structure route needs bang controls only")
    tf = guess.tf if flow.problem.tf_free else flow.tf_fixed
    arcs = guess_structure(flow, guess.costate0, tf)
    if not arcs:
        raise InputError("the guess's own trajectory has no usable bang-bang structure")
    ref, rep = refine_structure(flow, guess.costate0, guess.tf, arcs)
    if not rep.converged:
        return ref
    opts = NewtonOptions(tol=options.tol, globalization="trust-region", trust_method="dogbox",
                         max_nfev=300, polish=6)          # as solve_guess's: the caller's tolerance holds here too
    return shoot(flow, ref.costate0, ref.tf if flow.problem.tf_free else None, nodes=options.nodes,
                 fallback_nodes=options.fallback_nodes, options=opts)


def _route_transcription(flow: HamiltonianFlow, guess: Guess, options: SolveOptions) -> Extremal:
    from .direct.warmstart import warm_start_from_guess

    return warm_start_from_guess(flow, guess, grid=options.grid, coarse=options.coarse_grid, tol=options.tol,
                                 controls=options.guess_controls, nodes=options.warm_start_nodes)


def _route_multistart(flow: HamiltonianFlow, guess: Guess, options: SolveOptions) -> Extremal:
    from .direct.warmstart import warm_start

    ext = warm_start(flow.problem, flow.values, flow=flow, grid=options.grid, controls=options.guess_controls,
                     nodes=options.warm_start_nodes, tol=options.tol).extremal
    ext.extra["warm_start"]["start"] = "generic starts (the guess left aside)"
    return ext


_ROUTE_FUNCTIONS: dict[str, Callable[[HamiltonianFlow, Guess, SolveOptions], Extremal]] = {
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


def solve_from_guess(problem: Problem, guess: Guess, flow: HamiltonianFlow, options: SolveOptions,
                     log: Callable[[str], None] | None = None) -> Extremal:
    """The globalized chain from ``guess`` (module docstring): the best extremal the routes meet,
    ``extra["route"]`` the route that gave it and ``extra["routes"]`` the record of every route."""
    strategy = options.strategy or "auto"
    routes = list(ROUTES) if strategy == "auto" else [strategy]
    best: Extremal | None = None
    best_route: dict | None = None
    record: list[dict] = []
    first: Extremal | None = None                 # what Newton from the guess reached (the first route)
    for name in routes:
        start = time.perf_counter()
        try:
            ext = _ROUTE_FUNCTIONS[name](flow, guess, options)
            if name == routes[0] == "newton":
                first = ext
        except PmpError as exc:
            record.append(route_record(name, None, time.perf_counter() - start, str(exc)))
            if log:
                log(f"route {name}: {exc}")
            continue
        rec = route_record(name, ext, time.perf_counter() - start)
        record.append(rec)
        if log:
            log(f"route {name}: {ext.reason}" + (f" (t_f = {ext.tf:.10f})" if ext.converged else ""))
        if _better(ext, best):
            best, best_route = ext, rec
        if ext.converged and not options.all_routes:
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
    left = left_guess(first, best) if first is not None and first is not best else None
    if left is not None:
        best.extra["left_guess"] = left
        if log:
            log(left_guess_text(left))
    return best


# ---------------------------------------------------------------------------------------------
# no guess: the shipped starts, the transcription warm start, the regularization

@dataclass(frozen=True)
class ShippedStart:
    """A start the problem's model ships at the parameters asked: a costate ``guess``, or a
    regularized ``member`` (its record) of the singular ``control``; ``source`` its file."""

    source: str
    guess: Guess | None = None
    member: dict | None = None
    control: str | None = None


def shipped_start(problem: Problem, values: Mapping[str, float]) -> ShippedStart | None:
    """The start the model ships for ``values`` (every parameter): its costate guess where the
    guess's parameters are these, else the regularized member it declares at these parameters,
    else None."""
    name = shipped_guess(problem)
    if name:
        g = load_guess(shipped(name), problem)
        start_values = problem.parameter_values(g.parameters)
        if all(abs(start_values[k] - values[k]) <= 1e-12 * max(1.0, abs(values[k])) for k in values):
            return ShippedStart(source=str(name), guess=g)
    member = shipped_member(problem, values)
    if member is not None:
        from .singular.records import read_member

        return ShippedStart(source=member[0], member=read_member(shipped(member[0]), problem.n), control=member[1])
    return None


def regularize_member(flow: HamiltonianFlow, control: int | str, member: Mapping[str, Any], source: str,
                      options: SolveOptions, log: Callable[[str], None] | None = None) -> SingularSolution:
    """The regularization homotopy eps -> ``options.eps_min`` from a regularized ``member`` (at
    ``flow``'s parameters: InputError otherwise), on THE continuation engine; its limit."""
    from .singular.pipeline import solve_singular
    from .singular.records import member_parameters, member_shooting

    problem, values = flow.problem, dict(flow.values)
    given = member_parameters(member)
    differ = {k: v for k, v in given.items() if abs(values[problem.canonical(k)] - v) > 1e-12 * max(1.0, abs(v))}
    if differ:
        raise InputError("the regularized start is for " + ", ".join(f"{k} = {v:g}" for k, v in differ.items())
                         + "; other parameters need a start of their own (--guess FILE)")
    sh, z = member_shooting(flow, control, member)
    if options.eps_min >= sh.eps:
        raise InputError(f"--eps-min must be < the start's eps = {sh.eps:g}")
    t0 = time.perf_counter()
    sol = solve_singular(flow, control, sh, z, options.eps_min, jsonl=options.jsonl,
                         bang_singular=options.bang_singular, reference_tf=problem.data.reference(problem, values),
                         log=log, start={"source": str(source), "eps": sh.eps})
    return _recorded(sol, "regularization (from a member)", t0)


def _recorded(sol: SingularSolution, route: str, t0: float) -> SingularSolution:
    rec = route_record(route, sol, time.perf_counter() - t0)
    rec["kept"] = True
    sol.routes = [*sol.routes, rec]
    return sol


def regularize_transcription(problem: Problem, values: Mapping[str, float], control: int | str | None,
                             options: SolveOptions, transcription: Transcription | None = None,
                             log: Callable[[str], None] | None = None) -> SingularSolution:
    """The regularization homotopy from a transcription (``transcription``, else one solved on
    max(``grid``, ``singular_grid``) cells with ``controls``): its singular arcs, a regularized
    start built from it, eps -> ``eps_min`` on THE engine, the limit."""
    from .singular.pipeline import singular_from_transcription

    grid = max(int(options.grid), int(options.singular_grid))
    t0 = time.perf_counter()
    sol = singular_from_transcription(problem, values, control, grid=grid,
                                      transcription=transcription, eps_min=options.eps_min, jsonl=options.jsonl,
                                      transcription_options={"controls": options.controls},
                                      bang_singular=options.bang_singular, log=log)
    return _recorded(sol, "regularization (from the transcription)", t0)


def high_order_singular(flow: HamiltonianFlow, ws: WarmStart) -> list[int]:
    """The controls with singular arcs of order >= 2 in the warm start's structure."""
    st = ws.structure
    if st is None:
        return []
    return [j for j, c in enumerate(st.controls) if c.singular_arcs and flow.singular_order(j) >= 2]


@dataclass(kw_only=True)
class Outcome(Result):
    """What `orchestrate` did: the ``solution`` (an `Extremal`, or a `SingularSolution` where the
    regularization was the route), the ``start`` it came from ("guess", "shipped start FILE",
    "shipped member FILE", "transcription"), every route tried (one format), the warm start (its
    transcription and structure) on the no-guess route, and the ``notice`` of a route switch."""

    solution: Extremal | SingularSolution
    start: str
    routes: list[dict] = field(default_factory=list)
    warm_start: WarmStart | None = None
    notice: str = ""


def _of(solution: Any, start: str, routes: list[dict], **kw: Any) -> Outcome:
    return Outcome(converged=bool(solution.converged), reason=solution.reason, solution=solution, start=start,
                   routes=routes, **kw)


def orchestrate(problem: Problem, start: Guess | None = None, *, options: SolveOptions | None = None,
                parameters: Mapping[str, float] | None = None, flow: HamiltonianFlow | None = None,
                log: Callable[[str], None] | None = None, stream: TextIO | None = None,
                notify: Callable[[str], None] | None = None, transcription: Transcription | None = None
                ) -> Outcome:
    """The route decision (`_route`) and its `Outcome`, with the problem's path constraints
    checked along a converged result (`check_path_constraints`)."""
    out = _route(problem, start, options=options, parameters=parameters, flow=flow, log=log, stream=stream,
                 notify=notify, transcription=transcription)
    check_chattering(problem, out, flow)
    if not problem.path_constraints:
        return out
    check_path_constraints(problem, out)
    opts = options if options is not None else SolveOptions()
    sol = out.solution
    if (out.warm_start is None and (opts.strategy or "auto") == "auto" and hasattr(sol, "status")
            and sol.status is Status.CONSTRAINT_VIOLATED):
        # the start's extremal crosses a constraint: its boundary arcs and touch points, from a transcription
        notice = (f"the extremal from the {out.start} violates a path constraint: solving from a transcription, "
                  "which takes the constraints as they are")
        (notify or (lambda _: None))(notice)
        alt = _route(problem, None, options=opts.replace(shipped=False), parameters=parameters, flow=flow, log=log,
                     stream=stream, notify=notify, transcription=transcription)
        check_path_constraints(problem, alt)
        alt.routes = out.routes + alt.routes
        alt.notice = notice
        if alt.converged:
            alt.solution.extra["routes"] = alt.routes
            alt.solution.extra["first_start"] = {"start": out.start, "reason": sol.reason}
            return alt
    return out


def check_chattering(problem: Problem, out: Outcome, flow: HamiltonianFlow | None = None) -> None:
    """A converged bang-bang extremal that reaches a fixed end point on the order-2 singular surface
    of a control (phi = phi' = 0 there) is a finite approximation of a chattering optimum: it is
    reported not converged, with the chattering said (`pmp_shoot.analysis.chattering`; the
    details in ``extra["chattering"]``)."""
    sol = out.solution
    if not (out.converged and isinstance(sol, Extremal) and sol.arcs):
        return
    fl = flow if flow is not None and dict(flow.values) == dict(sol.parameters) else HamiltonianFlow(
        problem, sol.parameters)
    found = end_point_chattering(fl, sol)
    if found:
        sol.extra["chattering"] = found
        sol.converged, sol.reason = False, chattering_reason(found)
        out.converged, out.reason = False, sol.reason


def check_path_constraints(problem: Problem, out: Outcome) -> None:
    """A converged solution of a problem with path constraints stays converged only if it
    satisfies them (then it is an extremal of the constrained problem with mu = 0:
    `pmp_shoot.analysis.constraints`); otherwise it is reported not converged, with the violation
    as its reason.  The report goes to ``extra["path_constraints"]``, with the transcription's
    answer (which takes the constraints as they are) under ``"transcription"`` when the route
    went through one; a result that is not converged names that answer in its reason."""
    sol = out.solution
    ws = out.warm_start
    tr = ws.transcription if ws is not None else None
    found = ([] if tr is None or not tr.feasible else        # the warm start's structure holds them
             ws.structure.constraints if ws.structure is not None else constrained_structure(tr))
    record = None if tr is None or not tr.feasible else {
        "grid": int(tr.grid), "status": tr.status, "cost": float(tr.cost), "tf": float(tr.tf),
        "constraint_violation": float(tr.constraint_violation),
        "structure": [c.to_dict() for c in found]}
    extra = getattr(sol, "extra", None)
    shot = out.converged or (hasattr(sol, "state") and sol.status is Status.OTHER_EXTREMAL)   # Newton converged
    if shot and not hasattr(sol, "state"):
        sol.converged, sol.reason = False, ("the path constraints are not checked on a regularized (bang-singular) "
                                            "solution yet")
    elif shot:
        if sol.problem is None:
            sol.problem = problem
        report = path_constraint_report(problem, sol)
        if record is not None:
            report["transcription"] = record
        sol.extra["path_constraints"] = report
        if not report["satisfied"]:     # the more telling reason, also for another extremal than the start's
            sol.converged, sol.reason = False, violation_reason(report)
    elif isinstance(extra, dict):
        extra["path_constraints"] = {"satisfied": None, "transcription": record}
    if not sol.converged and record is not None:
        active = "; ".join(c.describe() for c in found if c.arcs)
        sol.reason = (f"{sol.reason}; the transcription with the path constraints (N = {record['grid']}): "
                      f"cost {record['cost']:.10g}, t_f = {record['tf']:.10g}" + (f"; {active}" if active else ""))
    out.converged, out.reason = bool(sol.converged), sol.reason


def _route(problem: Problem, start: Guess | None = None, *, options: SolveOptions | None = None,
           parameters: Mapping[str, float] | None = None, flow: HamiltonianFlow | None = None,
           log: Callable[[str], None] | None = None, stream: TextIO | None = None,
           notify: Callable[[str], None] | None = None, transcription: Transcription | None = None) -> Outcome:
    """The route decision (module docstring) and its `Outcome`.  ``stream``: where the
    transcription's progress goes (None: nowhere); ``log``: the routes' progress lines;
    ``notify``: called with a one-line notice when no guess is given and the route is not the
    shipped start (the regularization from a shipped member, the transcription, the switch to the
    regularization), as the route is taken.  ``transcription``: an already solved one for the
    no-guess route (then ``grid`` and ``controls`` are its own).  From a guess (given or shipped) the kernels are
    compiled first (``extra["compile_seconds"]`` when that took over 0.5 s), so that the routes'
    ``seconds`` (and the extremal's ``solve_seconds``) are solving time."""
    say = notify or (lambda _: None)
    opts = options if options is not None else SolveOptions()
    if not isinstance(opts, SolveOptions):
        raise InputError(f"options must be a SolveOptions, got {type(opts).__name__}")
    fl = flow if flow is not None else HamiltonianFlow(problem, parameters)
    values = dict(fl.values)
    shipped_one = shipped_start(problem, values) if start is None and opts.shipped else None
    if start is not None or (shipped_one is not None and shipped_one.guess is not None):
        guess, strategy, what = ((start, "auto", "guess") if start is not None else
                                 (shipped_one.guess, "newton", f"shipped start {shipped_one.source}"))
        compile_s = fl.warm_up()
        ext = solve_from_guess(problem, guess, fl, opts.replace(strategy=opts.strategy or strategy), log)
        if compile_s > 0.5:
            ext.extra["compile_seconds"] = compile_s
        return _of(ext, what, ext.extra["routes"])
    if shipped_one is not None and shipped_one.member is not None:
        c = shipped_one.control
        notice = (f"a regularized member is shipped for these parameters ({shipped_one.source}): its "
                  f"{c}-singular arcs, eps -> 0 (the explicit form: --singular {c})")
        say(notice)
        sol = regularize_member(fl, shipped_one.control, shipped_one.member, shipped_one.source, opts, log)
        routes = sol.routes
        return _of(sol, f"shipped member {shipped_one.source}", routes, notice=notice)
    from .direct.warmstart import warm_start

    if opts.shipped and transcription is None:
        say(f"no guess for {problem.name} at these parameters: starting from a transcription "
            "(--from-transcription)")
    ws = warm_start(problem, values, transcription=transcription, flow=fl, grid=opts.grid, controls=opts.controls,
                    nodes=opts.warm_start_nodes, tol=opts.tol, verbose=stream is not None, stream=stream)
    routes = [dict(r) for r in ws.routes]
    tr = ws.transcription
    high = high_order_singular(fl, ws)
    if not ws.converged and high and tr.feasible and opts.regularize:
        # arcs of order >= 2 chatter at their junctions: the regularized problems, eps -> 0 (a failed
        # transcription's structure means nothing: its extremal is reported as not converged)
        name = problem.control_names[high[0]]
        notice = (f"the transcription shows {name}-singular arcs of order {fl.singular_order(high[0])}: no finite "
                  f"bang-singular extremal (chattering junctions); solving the regularized problems, eps -> 0 "
                  f"(the explicit form: --singular {name})")
        say(notice)
        sol = regularize_transcription(problem, values, high[0], opts,
                                       transcription=tr if tr.grid >= opts.singular_grid else None, log=log)
        sol.routes = routes = routes + sol.routes
        return _of(sol, "transcription", routes, warm_start=ws, notice=notice)
    ext = ws.extremal
    ext.extra["routes"] = routes
    kept = next((r for r in routes if r["kept"]), None)
    if kept is not None:
        ext.extra["route"] = kept["route"]
    ext = cheapest(fl, ext, "the transcription's", tol=opts.tol, log=log)   # others met listed, the cheapest kept
    return _of(ext, "transcription", routes, warm_start=ws)


def solve(problem: Problem, start: Guess | None = None, *, options: SolveOptions | None = None,
          parameters: Mapping[str, float] | None = None, flow: HamiltonianFlow | None = None,
          log: Callable[[str], None] | None = None, **changes: Any) -> Extremal | SingularSolution:
    """The one orchestrator (module docstring): the best solution from ``start`` (a `Guess`, or
    None).  ``changes``: options by name (``tol=1e-12``, ``strategy="newton"``, ...) on top of
    ``options``.  An `Extremal`; a `SingularSolution` where the route is the regularization
    (singular arcs of order >= 2: no finite extremal)."""
    opts = options if options is not None else SolveOptions()
    if changes:
        if not isinstance(opts, SolveOptions):
            raise InputError(f"options must be a SolveOptions, got {type(opts).__name__}")
        opts = opts.replace(**changes)
    return orchestrate(problem, start, options=opts, parameters=parameters, flow=flow, log=log).solution
