"""The task of one atlas cell: the extremals met at one parameter point, the best marked.

`compute_cell(task)` is a plain top-level function of a JSON-able task (so that the same function
runs on a local process pool and on a Dask cluster): it loads the problem by its spec string
(`pmp_shoot.models.load_problem`, never a pickled problem), computes the cell and returns its
record (`CellRecord.to_dict`); it never raises -- a cell that cannot be computed is a record with
``converged`` False and its reason.  The task holds ``model`` (the spec), ``key``, ``index``,
``parameters`` (the grid's), ``values`` (every parameter), ``chain`` (the chain parameter and
the previous cell's key and value), ``seeds`` (the previous cell's converged shooting branches),
``start`` (a guess, for the first cell of a chain), ``transcribe`` (run the transcription route
whatever the seeds give), ``options`` (`CellOptions`) and ``executor``.

The routes, in order:

1. **continuation** of every seed branch from the previous cell (THE engine,
   `pmp_shoot.paths.engine.follow`, on `pmp_shoot.paths.family.ProblemFamily` in the chain
   parameter, from the formulation and unknowns the seed's cell ended with);
2. **the globalized solve** from the start guess (`pmp_shoot.solver.solve`, routes newton, then
   structure), at the first cell of a chain when a guess is given;
3. **the transcription route**, when asked (``transcribe``: the first cell of a chain, every
   ``explore``-th cell, or after a cell whose best extremal was not a shooting one) or when no
   route above converged: the Heun transcription (`pmp_shoot.direct.transcription.solve`) and its
   structure (`pmp_shoot.direct.detection.detect_structure`, with the singular-feedback test);
   then the transcription warm start (by the orchestrator, `pmp_shoot.solver.orchestrate` on this
   transcription, its regularization left to the cell: `pmp_shoot.direct.warmstart.warm_start`: switching-time,
   multiple, or for an order-1 singular control arc-structure shooting -- a finite
   bang-singular structure exists) unless the transcription has singular arcs that follow the
   singular feedback of an order >= 2 control (it chatters at its junctions, McDanell and
   Powers: no finite structure); then, where the transcription shows singular arcs (verified or
   not: a fast switching looks the same on a grid) and the warm start did not converge or was
   not tried, the regularized homotopy eps -> ``eps_min`` and its limit
   (`pmp_shoot.singular.singular_from_transcription`; its start tried at `choose_eps`'s eps, then
   at `RETRY_EPS`), whose members say whether the arcs follow the singular feedback; a limit
   with no interior arc left (totally bang-bang) is then shot as an exact bang-bang extremal
   from its switches.  (Where the warm start converged on a transcription whose singular arcs
   do not follow the singular feedback, the homotopy is not run: on the vehicle it only ever
   confirmed the bang-bang extremal, at 30 to 500 s a cell.)

Every shooting extremal a route meets is finished by the solve of ``pmp-shoot solve``
(`pmp_shoot.shooting.solve.solve_guess` from its lambda(0) and t_f at the cell): the branch's
``seed`` is that guess, so that ``pmp-shoot solve --guess`` of the seed reproduces the cell (its
first route, plain Newton: ``--strategy newton``; the later routes may reach more); where
the solve does not reach the same extremal (an arc pair just born, shorter than the event-driven
re-integration from lambda(0) resolves), the route's extremal is kept and ``solve_check`` says so.

``budget`` (seconds per cell) is checked between routes and between the members of the eps
homotopy: a route not started for lack of time is recorded as such (a cell computed with a
budget may differ between runs that are not equally fast).
"""

from __future__ import annotations

import math
import os
import socket
import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from ..direct.detection import detect_structure
from ..direct.transcription import solve as transcribe
from ..errors import InputError, PmpError
from ..flow.flow import HamiltonianFlow
from ..models import load_problem
from ..paths.engine import STATUS_ACCUMULATION, STATUS_COMPLETED, PathOptions, follow
from ..paths.family import ProblemFamily
from ..problem.statement import Problem
from ..results import route_record
from ..shooting.newton import RESIDUAL_TOL
from ..shooting.solve import solve_guess
from ..singular import singular_from_transcription
from ..singular.eps_path import Continuation, eps_continuation
from ..singular.pipeline import choose_eps
from ..solution.extremal import Extremal
from ..solution.guess import guess_from_dict
from ..solution.structure import Structure
from ..solver import SolveOptions, orchestrate
from ..solver import solve as globalized_solve
from .records import SAME_COST, CellRecord, branch_from_extremal, branch_from_singular, failed_branch, structure_class


@dataclass(frozen=True)
class CellOptions:
    """How a cell is computed (every option is part of the atlas's fingerprint)."""

    nodes: int = 5                       # segments of event-driven multiple shooting on the paths
    tol: float = RESIDUAL_TOL            # the shooting residual tolerance
    steps: int = 10                      # continuation steps per grid step (its largest step)
    max_points: int = 200                # points of one continuation from cell to cell
    branches: int = 2                    # branches continued from cell to cell (the best ones)
    transcription_grid: int = 1000       # cells of the transcription
    transcription_starts: int = 4        # generic starts of the transcription's coarse grid
    eps_min: float = 1e-5                # smallest eps of the regularized homotopy
    singular: bool = True                # regularized homotopies at cells with singular arcs
    singular_control: str | None = None  # the control to regularize (default: the one whose
                                         # verified singular arcs are longest)
    budget: float | None = None          # seconds per cell (checked between routes)

    def __post_init__(self) -> None:
        for name in ("nodes", "steps", "max_points", "branches", "transcription_grid", "transcription_starts"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        for name in ("tol", "eps_min"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name.replace('_', '-')} must be > 0, got {v}")
        if self.budget is not None and not (math.isfinite(self.budget) and self.budget > 0):
            raise InputError(f"the cell budget must be > 0 seconds, got {self.budget}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> CellOptions:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in (d or {}).items() if k in names})


# ---------------------------------------------------------------------------------------------
# the worker's caches (one process computes many cells of one problem)

_FLOWS: dict[str, HamiltonianFlow] = {}


def _flow(spec: str, problem: Problem, values: Mapping[str, float]) -> HamiltonianFlow:
    """The problem's flow at ``values`` (its compiled module loaded once per process)."""
    base = _FLOWS.get(spec)
    if base is None or base.problem is not problem:
        base = _FLOWS[spec] = HamiltonianFlow(problem)
    return base.with_parameters(dict(values))


def worker_name(executor: str | None = None) -> str:
    """Who computes: ``dask:<worker address>`` on a Dask worker, else ``<host>:<pid>``."""
    if executor == "dask":
        try:
            from distributed import get_worker  # dask: an optional extra, imported on Dask workers only

            return f"dask:{get_worker().address}"
        except (ImportError, ValueError):
            pass
    return f"{socket.gethostname()}:{os.getpid()}"


class _Clock:
    """The cell's time budget."""

    def __init__(self, budget: float | None) -> None:
        self.start = time.monotonic()
        self.deadline = math.inf if budget is None else self.start + float(budget)

    @property
    def spent(self) -> bool:
        return time.monotonic() > self.deadline

    def elapsed(self) -> float:
        return time.monotonic() - self.start


# ---------------------------------------------------------------------------------------------
# the routes

def _seed_ref(seed: Mapping[str, Any], problem: Problem) -> dict[str, Any]:
    """What a branch was computed from, as a guess file reads it (`pmp_shoot.solution.guess`)."""
    return {"from": seed.get("cell"), "branch": seed.get("id"), "model": problem.name,
            "parameters": dict(seed.get("values") or {}), "costate0": list(seed["costate0"]), "tf": seed.get("tf"),
            "state0": list(seed.get("state0") or []) or None, "multipliers": list(seed.get("multipliers") or [])}


def shooting_branch(problem: Problem, flow: HamiltonianFlow, ext: Extremal, *, route: str, branch_id: str,
                    origin: Mapping[str, Any], options: CellOptions, continuation: Mapping[str, Any] | None = None
                    ) -> dict[str, Any]:
    """The branch of a shooting extremal met by a route, finished by the solve of ``pmp-shoot
    solve`` (`pmp_shoot.shooting.solve.solve_guess`: multiple shooting, 3 then 5 segments) from its
    lambda(0) and t_f at this cell -- the branch's ``seed``, a guess file that reproduces it.  The
    route's own t_f and cost are kept in ``solve_check`` with the solve's; when the solve does not
    reach the same extremal (cost within `SAME_COST`), the route's extremal is kept and
    ``solve_check["same"]`` is False."""
    seed = {"origin": dict(origin), "model": problem.name, "parameters": dict(flow.values),
            "costate0": [float(v) for v in ext.costate0], "tf": float(ext.tf) if problem.tf_free else None}
    final = ext
    check: dict[str, Any] = {"tf_route": ext.tf, "cost_route": ext.cost}
    if ext.converged:
        try:
            fin = solve_guess(flow, ext.costate0, ext.tf if problem.tf_free else None, nodes=3, fallback_nodes=5,
                              tol=options.tol)
        except PmpError as exc:
            fin = None
            check.update({"same": False, "reason": str(exc)})
        if fin is not None:
            same = bool(fin.converged and abs(fin.cost - ext.cost) <= SAME_COST * max(1.0, abs(ext.cost)))
            check.update({"same": same, "tf_solve": fin.tf, "cost_solve": fin.cost,
                          "tf_difference": fin.tf - ext.tf, "solve_reason": fin.reason})
            if same:
                final = fin
    b = branch_from_extremal(final, route=route, branch_id=branch_id, seed=seed, continuation=continuation)
    b["solve_check"] = check
    return b


def continue_branch(problem: Problem, flow: HamiltonianFlow, parameter: str, start: float, target: float,
                    seed: Mapping[str, Any], options: CellOptions) -> tuple[dict[str, Any], dict[str, Any]]:
    """The seed branch followed by THE engine from ``parameter`` = start (the previous cell) to
    target (this cell): (branch, route record)."""
    t0 = time.perf_counter()
    ref = _seed_ref(seed, problem)
    family = ProblemFamily(flow, parameter, nodes=options.nodes, tol=options.tol)
    cont = seed.get("continuation") or {}
    spec = cont.get("spec")
    z = cont.get("z")
    try:
        if z is not None and cont.get("parameter") == parameter and cont.get("value") == start:
            z0 = np.asarray(z, float)
        else:
            spec = None
            z0 = family.start(start, seed["costate0"], seed.get("tf"), seed.get("state0") or None,
                              seed.get("multipliers") or None)
        res = follow(family, z0, start, target, PathOptions(steps=options.steps, adapt_on="minimum",
                                                            max_points=options.max_points, tol=options.tol),
                     spec=spec)
    except PmpError as exc:
        b = failed_branch(route="continuation", branch_id=seed["id"], reason=str(exc), seed=ref)
        return b, {"route": "continuation", "branch": seed["id"], "converged": False, "reason": str(exc),
                   "seconds": time.perf_counter() - t0}
    pts = [p for p in res.points if p.phase == "path"]
    last = pts[-1] if pts else None
    events = [{k: e.get(k) for k in ("kind", "value", "bracket", "description", "controls") if k in e}
              for e in res.events if not e.get("transient")]
    landed = (res.status == STATUS_COMPLETED and last is not None and last.record.get("converged", True)
              and abs(last.value - target) <= 1e-12 * max(1.0, abs(target)) and "extremal" in last.record)
    samples = [[float(p.value), float(p.record["cost"])] for p in pts
               if p.record.get("converged", True) and p.record.get("cost") is not None
               and math.isfinite(p.record["cost"])]
    route = {"route": "continuation", "branch": seed["id"], "converged": bool(landed), "status": res.status,
             "reason": res.reason, "points": len(pts), "events": events, "samples": samples,
             "seconds": time.perf_counter() - t0}
    if not landed:
        b = failed_branch(route="continuation", branch_id=seed["id"], reason=f"{res.status}: {res.reason}", seed=ref,
                          accumulating=res.status == STATUS_ACCUMULATION)
        return b, route
    ext = Extremal.from_dict(last.record["extremal"])
    ext.problem = problem
    continuation = {"parameter": parameter, "value": float(target), "spec": last.spec,
                    "z": [float(v) for v in last.z]}
    b = shooting_branch(problem, flow, ext, route="continuation", branch_id=seed["id"], options=options,
                        origin={"from": "continuation", "cell": seed.get("cell"), "branch": seed["id"]},
                        continuation=continuation)
    b["events"] = events
    return b, route


def solve_start(problem: Problem, flow: HamiltonianFlow, start: Mapping[str, Any], key: str, options: CellOptions
                ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The globalized solve from the start guess: route newton, then (if it did not converge)
    route structure (`pmp_shoot.solver`)."""
    branches, routes = [], []
    guess = guess_from_dict(dict(start), problem, "the atlas's start")
    ref = {"from": "start", "source": start.get("source", ""), "model": problem.name,
           "parameters": dict(guess.parameters), "costate0": guess.costate0, "tf": guess.tf,
           "state0": guess.state0, "multipliers": guess.multipliers or []}
    for strategy in ("newton", "structure"):
        t0 = time.perf_counter()
        try:
            ext = globalized_solve(problem, guess, options=SolveOptions(strategy=strategy, tol=options.tol), flow=flow)
        except PmpError as exc:
            routes.append(route_record(f"solve ({strategy})", None, time.perf_counter() - t0, str(exc)))
            continue
        routes.append(route_record(f"solve ({strategy})", ext, time.perf_counter() - t0))
        routes[-1]["kept"] = bool(ext.converged)
        if ext.converged:
            branches.append(shooting_branch(problem, flow, ext, route=f"solve ({strategy})", branch_id=f"{key}/start",
                                            origin=ref, options=options))
        else:
            branches.append(branch_from_extremal(ext, route=f"solve ({strategy})", branch_id=f"{key}/start", seed=ref))
        if ext.converged:
            break
    return branches, routes


def _eps_continuation(clock: _Clock, tol: float | None = None) -> Continuation:
    """THE eps continuation (`pmp_shoot.singular.eps_path.eps_continuation`, as ``pmp-shoot solve --singular``
    uses it), stopped once the cell's budget is spent (the homotopy then ends with that reason and
    keeps its members)."""
    return eps_continuation(tol, stop=lambda: "the cell's time budget is spent" if clock.spent else None)


def _singular_control(problem: Problem, flow: HamiltonianFlow, st: Any, options: CellOptions
                      ) -> tuple[int | None, bool]:
    """The control to regularize and whether its singular arcs follow the singular feedback:
    ``singular_control``, else the bang control with a singular law whose verified singular arcs
    are longest, else the one whose singular arcs (not verified: perhaps a fast switching the
    grid smears) are longest; (None, False) if the transcription shows no singular arc."""
    verified, unverified = {}, {}
    for j, c in enumerate(st.controls):
        if flow.law_kinds[j] != "bang" or flow.singular_order(j) <= 0 or not c.singular_arcs:
            continue
        unverified[j] = sum(a.duration for a in c.singular_arcs)
        if c.verified_singular_arcs:
            verified[j] = sum(a.duration for a in c.verified_singular_arcs)
    if options.singular_control is not None:
        j = problem.control_names.index(options.singular_control)
        return (j, j in verified) if j in unverified else (None, False)
    for lengths, ok in ((verified, True), (unverified, False)):
        if lengths:
            return max(lengths, key=lambda j: (lengths[j], -j)), ok
    return None, False


#: the regularizations a failed start is tried again with (after `choose_eps`'s)
RETRY_EPS = (3e-5, 1e-4)


def start_eps(flow: HamiltonianFlow, control: int, tr: Any, st: Any) -> list[float]:
    """The eps of the regularized start from a transcription: `choose_eps`'s (from the singular
    arcs' time scale), then the `RETRY_EPS` not within a factor 2 of it (a start that does not
    converge at one eps often does at another)."""
    try:
        e0 = choose_eps(flow, control, tr, st)
    except PmpError:
        return list(RETRY_EPS)
    return [e0] + [e for e in RETRY_EPS if not 0.5 < e / e0 < 2.0]


def transcription_route(problem: Problem, flow: HamiltonianFlow, key: str, options: CellOptions, clock: _Clock
                        ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[str, Any] | None]:
    """The transcription and what it calls for (module docstring): (branches, routes, estimate),
    the estimate being the transcription's own t_f, cost and structure."""
    values = dict(flow.values)
    branches: list[dict[str, Any]] = []
    routes: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    tr = transcribe(problem, values, grid=options.transcription_grid, starts=options.transcription_starts)
    routes.append({"route": "transcription", "converged": bool(tr.feasible), "reason": tr.status, "grid": int(tr.grid),
                   "tf": float(tr.tf), "cost": float(tr.cost), "seconds": time.perf_counter() - t0})
    if not tr.feasible:
        return branches, routes, None
    st = detect_structure(tr, flow=flow)
    estimate = {"source": f"transcription (N = {tr.grid})", "tf": float(tr.tf), "cost": float(tr.cost),
                "structure": st.to_dict(), "signature_text": st.signature_text()}
    estimate.update(structure_class(st))
    ref = {"from": "transcription", "grid": int(tr.grid), "model": problem.name, "parameters": values,
           "costate0": [float(v) for v in tr.costate0], "tf": float(tr.tf)}
    control, verified = _singular_control(problem, flow, st, options)
    # the warm start (switching-time, multiple or, for order-1 singular arcs, arc-structure
    # shooting) unless the singular arcs are verified and of order >= 2 (no finite structure)
    if not (verified and flow.singular_order(control) >= 2):
        if clock.spent:
            routes.append({"route": "transcription warm start", "converged": False,
                           "reason": "not started: the cell's time budget is spent", "seconds": 0.0})
            return branches, routes, estimate
        t1 = time.perf_counter()
        ws = orchestrate(problem, None, options=SolveOptions(tol=options.tol, shipped=False, regularize=False),
                         flow=flow, transcription=tr).warm_start
        ext = ws.extremal
        routes.append({"route": "transcription warm start", "converged": bool(ws.converged), "reason": ws.reason,
                       "methods": [r.get("route") for r in ws.routes], "seconds": time.perf_counter() - t1})
        if ext is not None:
            branches.append(shooting_branch(problem, flow, ext, route="transcription warm start", options=options,
                                            branch_id=f"{key}/transcription", origin=ref))
        if control is None or ws.converged:
            return branches, routes, estimate
    if not options.singular:
        return branches, routes, estimate
    if clock.spent:
        routes.append({"route": "singular", "converged": False,
                       "reason": "not started: the cell's time budget is spent", "seconds": 0.0})
        return branches, routes, estimate
    name = problem.control_names[control]
    sol = None
    for eps in start_eps(flow, control, tr, st):
        if clock.spent:
            routes.append({"route": "singular", "control": name, "converged": False, "eps_start": eps,
                           "reason": "not started: the cell's time budget is spent", "seconds": 0.0})
            break
        t2 = time.perf_counter()
        try:
            sol = singular_from_transcription(problem, values, name, continuation=_eps_continuation(clock),
                                              transcription=tr, eps=eps, eps_min=options.eps_min,
                                              bang_singular=False)
            break
        except PmpError as exc:
            routes.append({"route": "singular", "control": name, "converged": False, "eps_start": eps,
                           "reason": str(exc), "seconds": time.perf_counter() - t2})
    if sol is None:
        why = "; ".join(r["reason"] for r in routes if r["route"] == "singular") or "not started"
        branches.append(failed_branch(route="singular", branch_id=f"{key}/singular", reason=why, seed=ref))
        return branches, routes, estimate
    b = branch_from_singular(sol, route="singular", branch_id=f"{key}/singular", seed=ref)
    routes.append({"route": "singular", "control": name, "converged": bool(b["converged"]), "reason": sol.reason,
                   "eps_start": eps, "eps": sol.eps, "tf": b["tf"], "seconds": time.perf_counter() - t2})
    branches.append(b)
    if b["converged"] and b["class"] == "bang-bang" and not clock.spent:
        got = bang_bang_of_member(problem, flow, sol, b, key, options)
        if got is not None:
            if got[0] is not None:
                branches.append(got[0])
            routes.append(got[1])
    return branches, routes, estimate


def bang_bang_of_member(problem: Problem, flow: HamiltonianFlow, sol: Any, member: Mapping[str, Any], key: str,
                        options: CellOptions) -> tuple[dict[str, Any] | None, dict[str, Any]] | None:
    """The exact bang-bang extremal of a regularized member that has no interior arc: its arcs
    refined by switching-time shooting, then event-driven multiple shooting
    (`pmp_shoot.shooting.solve.solve_guess`, what ``pmp-shoot solve`` does with a guess that
    carries arcs), from the member's lambda(0) and t_f: (branch or None, route record); None when
    a control is not bang."""
    if any(k != "bang" for k in flow.law_kinds) or not member.get("structure"):
        return None
    st = Structure.from_dict(member["structure"], tf=sol.tf)
    bounds = {n: (float(lo), float(hi)) for n, lo, hi in zip(problem.control_names, flow.lo, flow.hi)}
    arcs = [{"t0": a, "t1": b, "u": u} for a, b, u in st.bang_arcs(bounds)]
    t0 = time.perf_counter()
    try:
        ext = solve_guess(flow, sol.costate0, sol.tf if problem.tf_free else None, arcs=arcs, nodes=3,
                          fallback_nodes=5, tol=options.tol)
    except PmpError as exc:
        return None, {"route": "bang-bang shooting of the member", "converged": False, "reason": str(exc),
                      "seconds": time.perf_counter() - t0}
    route = {"route": "bang-bang shooting of the member", "converged": bool(ext.converged), "reason": ext.reason,
             "tf": ext.tf, "seconds": time.perf_counter() - t0}
    origin = {"from": "regularized member", "eps": sol.eps, "tf": sol.tf, "branch": member["id"]}
    b = shooting_branch(problem, flow, ext, route="bang-bang shooting of the member", branch_id=f"{key}/member",
                        origin=origin, options=options)
    return b, route


# ---------------------------------------------------------------------------------------------
# the task

def _run(task: Mapping[str, Any], clock: _Clock) -> CellRecord:
    spec = str(task["model"])
    key = str(task["key"])
    common = {"key": key, "index": list(task["index"]), "parameters": dict(task["parameters"])}
    problem = load_problem(spec)
    try:
        values = problem.parameter_values(task["values"])
    except PmpError as exc:
        return CellRecord(converged=False, reason=f"inadmissible parameters: {exc}", values=dict(task["values"]),
                          **common)
    options = CellOptions.from_dict(task.get("options"))
    flow = _flow(spec, problem, values)
    chain = task.get("chain") or {}
    parameter, previous = chain.get("parameter"), chain.get("previous")
    branches: list[dict[str, Any]] = []
    routes: list[dict[str, Any]] = []
    notes: list[str] = []
    for seed in list(task.get("seeds") or [])[:options.branches]:
        if clock.spent:
            notes.append(f"branch {seed['id']} not continued: the cell's time budget is spent")
            continue
        b, r = continue_branch(problem, flow, problem.canonical(parameter), float(previous["value"]),
                               float(values[problem.canonical(parameter)]), seed, options)
        branches.append(b)
        routes.append(r)
    if task.get("start") and not clock.spent:
        b, r = solve_start(problem, flow, task["start"], key, options)
        branches += b
        routes += r
    estimate = None
    if task.get("transcribe") or not any(b["converged"] for b in branches):
        if clock.spent:
            notes.append("the transcription route was not started: the cell's time budget is spent")
        else:
            b, r, estimate = transcription_route(problem, flow, key, options, clock)
            branches += b
            routes += r
    return CellRecord.of(values=values, branches=branches, routes=routes, estimate=estimate, notes=notes, **common)


def compute_cell(task: Mapping[str, Any]) -> dict[str, Any]:
    """The record of one cell (module docstring); never raises for a cell that cannot be computed."""
    clock = _Clock((task.get("options") or {}).get("budget"))
    worker = worker_name(task.get("executor"))
    try:
        rec = _run(task, clock)
    except PmpError as exc:
        rec = CellRecord(converged=False, reason=str(exc), key=str(task["key"]), index=list(task["index"]),
                         parameters=dict(task["parameters"]), values=dict(task.get("values") or {}))
    except Exception as exc:  # noqa: BLE001 - a cell never stops the atlas: a bug is its record's reason
        where = traceback.extract_tb(exc.__traceback__)[-1]
        rec = CellRecord(converged=False, reason=f"internal error: {type(exc).__name__}: {exc} "
                                                 f"(at {where.filename.rsplit('/', 1)[-1]}:{where.lineno})",
                         key=str(task["key"]), index=list(task["index"]), parameters=dict(task["parameters"]),
                         values=dict(task.get("values") or {}))
    rec.seconds = clock.elapsed()
    rec.worker = worker
    rec.attempt = int(task.get("attempt", 1))
    return rec.to_dict()


def seeds_of(record: Mapping[str, Any], limit: int, cell_values: Mapping[str, float] | None = None
             ) -> list[dict[str, Any]]:
    """The branches of a finished cell that the next cell of its chain continues: its converged
    shooting branches, the best first, at most ``limit``."""
    out = []
    for b in sorted((b for b in record.get("branches") or [] if b.get("converged") and b.get("kind") == "shooting"),
                    key=lambda b: (not b.get("best"), b.get("cost") if b.get("cost") is not None else math.inf)):
        out.append({"id": b["id"], "cell": record.get("key"), "values": dict(cell_values or record.get("values") or {}),
                    "costate0": b["costate0"], "tf": b.get("tf"), "state0": b.get("state0") or [],
                    "multipliers": b.get("multipliers") or [], "cost": b.get("cost"),
                    "continuation": b.get("continuation")})
    return out[:limit]


def needs_transcription(position: int, record: Mapping[str, Any] | None, explore: int) -> bool:
    """Whether the cell at ``position`` of its chain runs the transcription route whatever its
    seeds give: the chain's first cell, every ``explore``-th cell (0: never), and after a cell
    whose best extremal was not a shooting one (a regularized limit, or none)."""
    if position == 0 or record is None or (explore and position % explore == 0):
        return True
    best = next((b for b in record.get("branches") or [] if b.get("best")), None)
    return best is None or best.get("kind") != "shooting"


__all__: Sequence[str] = ("CellOptions", "compute_cell", "continue_branch", "needs_transcription", "seeds_of",
                          "solve_start", "transcription_route", "worker_name")
