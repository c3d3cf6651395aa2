"""From a regularized start (a member file, or a transcription) to the bang-singular report.

The path of ``pmp-shoot solve --singular CONTROL`` and of `singular_from_transcription`:

1. a start member: a stored one (`records.member_shooting`), or one built from a transcription
   (`start_from_transcription`: its states and costate estimates at the nodes, the nodes gathered
   on its singular arcs, eps chosen from the arcs by `choose_eps`), solved by THE Newton;
2. the eps homotopy (`eps_homotopy`): the `RegularizedFamily` followed by THE continuation
   engine from one eps of the geometric sequence (`eps_sequence`, 4 a decade) to the next, each
   landing a member (measured: conditions, singular arcs, chattering, checks), appended to a
   JSON-lines file as soon as it is solved (`pmp_shoot.io.JsonlStore`); a rerun with the same
   file resumes from its last member;
3. the extrapolated limit t_f* (the cost for a fixed t_f) of the members (`records.summarize`);
4. optionally the finite bang-singular structure of the last member (`bangsingular`): square and
   exact for order-1 arcs, least squares (its residual floor reported) for order 2.

The continuation is THE engine (`pmp_shoot.paths`, the layer below) in natural steps of log eps
(`pmp_shoot.singular.eps_path.eps_continuation`); a caller passes its own
``continuation(family, z0, start, target, spec) -> PathResult`` only to stop early or to change
the corrector's tolerance.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..direct.detection import detect_structure
from ..direct.transcription import solve as transcribe
from ..errors import InputError
from ..flow.flow import HamiltonianFlow
from ..io import JsonlStore
from ..results import Result
from ..shooting.arcspec import specs_from_structure
from ..shooting.formulations import MAX_SEGMENTS
from ..shooting.solve import extremal_of
from ..solution.structure import Structure
from .bangsingular import BangSingularShooting, solve_structure
from .eps_path import Continuation, eps_continuation
from .family import RegularizedFamily
from .members import MemberOptions, member_structure
from .records import load_members, member_shooting, summarize
from .regularization import (
    RegularizedShooting,
    adapted_fractions,
    control_index,
    default_nodes,
    eps_sequence,
    extrapolate,
    node_fractions,
    solve_member,
    stiffness_exponent,
)

Log = Callable[[str], None]
#: the smallest eps of the regularization homotopy by default (``pmp-shoot solve --eps-min``)
EPS_MIN = 1e-6
#: the transcription grid the regularization from a transcription uses (at least) by default
SINGULAR_GRID = 2000


@dataclass
class Homotopy:
    """The members of an eps homotopy, the formulation of the last one, and why it stopped."""

    members: list[dict]
    shoot: RegularizedShooting | None
    z: np.ndarray | None
    failed: str = ""
    limit: str = ""


def _quiet(_: str) -> None:
    return None


def eps_homotopy(family: RegularizedFamily, shoot: RegularizedShooting, z: np.ndarray, eps_values: list[float], *,
                 continuation: Continuation | None = None, store: JsonlStore | None = None, log: Log | None = None,
                 solve_start: bool = True) -> Homotopy:
    """The members at ``eps_values`` (decreasing; the first is the start's eps): the start solved
    and measured (unless ``solve_start`` is False: it is the stored last member of a resumed run),
    then THE engine from each eps to the next.  Each member goes to ``store`` as soon as it is
    solved.  Stops at the first eps the engine does not reach (``failed`` says why)."""
    say = log or _quiet
    members: list[dict] = []
    if solve_start:
        t0 = time.perf_counter()
        rep = solve_member(shoot, z, tol=family.newton.tol)
        if not rep.converged:
            return Homotopy([], shoot, z, f"the start member does not converge at eps = {shoot.eps:.3g}: {rep.reason}")
        z = rep.z
        rec = family.measure(shoot.eps, shoot, z)
        rec.update({"iterations": int(rep.iterations), "seconds": time.perf_counter() - t0})
        members.append(rec)
        if store is not None:
            store.append(rec)
        say(_line(rec))
    for a, b in zip(eps_values[:-1], eps_values[1:]):
        t0 = time.perf_counter()
        res = (continuation or eps_continuation())(family, z, a, b, family.describe(shoot))
        pts = [p for p in getattr(res, "points", []) if getattr(p, "phase", "path") == "path"]
        last = pts[-1] if pts else None
        if last is None or not abs(last.value / b - 1.0) <= 1e-9 or not bool(last.record.get("converged", True)):
            why = getattr(res, "reason", "") or getattr(res, "status", "no point")
            limit = "" if family.capped is None else (
                f"the shooting segments were capped at {MAX_SEGMENTS} from eps = {family.capped:.3g} on (the "
                "nodes the regularized arcs need grow like eps^(-1/(2q)))")
            return Homotopy(members, shoot, z, f"the eps continuation stopped before eps = {b:.3g}: {why}"
                            + (f"; {limit}" if limit else ""), limit)
        shoot, z = last.shoot, np.asarray(last.z, float)
        rec = dict(last.record)
        # the nodes for the next quarter decade (the engine adapts on its way, not at the landing)
        ad = family.adapt(b, shoot, z)
        if ad is not None:
            rep = solve_member(ad[0], ad[1], tol=family.newton.tol)
            if rep.converged:
                shoot, z = ad[0], rep.z
                rec = family.measure(b, shoot, z)
        rec.update({"iterations": int(last.iterations), "seconds": time.perf_counter() - t0,
                    "residual_norm": float(rec.get("residual_norm", last.residual_norm))})
        members.append(rec)
        if store is not None:
            store.append(rec)
        say(_line(rec))
    return Homotopy(members, shoot, z)


def _line(m: Mapping) -> str:
    return (f"eps = {m['eps']:.3g}: t_f = {m['tf']:.10f}, cost = {m['cost']:.10g}, |S| = {m['residual_norm']:.1e}, "
            f"max|H| = {m['hamiltonian_drift']:.1e}, singular arcs = {len(m['singular_arcs'])}, nodes = {m['nodes']}")


# ---------------------------------------------------------------------------------------------
# a start from a transcription
# ---------------------------------------------------------------------------------------------

def singular_control_of(structure: Structure, flow: HamiltonianFlow) -> int | None:
    """The first bang control with singular arcs in ``structure`` that has a singular law."""
    for j, c in enumerate(structure.controls):
        if flow.law_kinds[j] == "bang" and c.singular_arcs and flow.singular_order(j) > 0:
            return j
    return None


def choose_eps(flow: HamiltonianFlow, control: int, tr: Any, structure: Structure, fraction: float = 0.125,
               bounds: tuple[float, float] = (1e-6, 3e-4)) -> float:
    """eps from the transcription's singular arcs: the regularized singular arc relaxes to u_sing
    on the time scale tau = (2 eps / |B|)^(1/(2q)) (phi^(2q) = A + B u), so eps = |B| tau^(2q) / 2
    with tau = ``fraction`` of the shortest singular arc and |B| the median of the GLC coefficient
    on the arcs (from the transcription's own states and costates); clipped to ``bounds`` (above
    about 1e-3 the vehicle's family at I = 0.3 has a fold in eps: starting below it, the homotopy
    eps -> 0 is monotone)."""
    q = flow.singular_order(control) or 2
    arcs = structure.controls[control].singular_arcs
    if not arcs:
        raise InputError(f"the transcription has no singular arc of {flow.problem.control_names[control]}")
    Y = np.hstack([tr.states, tr.costates])
    U = np.asarray(tr.controls, float)
    tu = tr.control_times
    B = []
    for a in arcs:
        for t in np.linspace(a.t0, a.t1, 9)[1:-1]:
            y = np.array([np.interp(t, tr.t, Y[:, j]) for j in range(Y.shape[1])])
            u = np.array([np.interp(t, tu, U[:, j]) for j in range(U.shape[1])])
            B.append(abs(flow.singular(control, "glc", y, u)))
    tau = fraction * min(a.duration for a in arcs)
    eps = 0.5 * float(np.median(B)) * tau ** (2 * q)
    return float(min(max(eps, bounds[0]), bounds[1]))


def start_from_transcription(flow: HamiltonianFlow, control: int, tr: Any, structure: Structure, eps: float,
                             nodes: int | None = None) -> tuple[RegularizedShooting, np.ndarray]:
    """The regularized multiple shooting at ``eps`` with its unknowns from a transcription: nodes
    gathered on the singular arcs (density 1 + 0.3 eps^(-1/(2q)) there, `default_nodes` of them),
    node values the transcription's states and costate estimates, lambda(0) and t_f its own."""
    fl = flow.with_eps(eps)
    exponent = stiffness_exponent(fl, control)
    count = min(nodes or default_nodes(eps, exponent=exponent), MAX_SEGMENTS)
    s = np.linspace(0.0, 1.0, 4001)
    dens = np.ones_like(s)
    for a in structure.controls[control].singular_arcs:
        dens[(s * tr.tf >= a.t0) & (s * tr.tf <= a.t1)] += 0.3 * eps ** -exponent
    fr = node_fractions(count, np.convolve(dens, np.ones(41) / 41.0, mode="same"))
    sh = RegularizedShooting(fl, control, fr)
    Y = np.hstack([tr.states, tr.costates])
    nodes_y = [np.array([np.interp(f * tr.tf, tr.t, Y[:, j]) for j in range(Y.shape[1])]) for f in fr[1:-1]]
    nu = getattr(tr, "nu", None)
    z = sh.vector(Y[0], tr.tf if fl.problem.tf_free else None, nu if nu is not None and len(nu) else None, nodes_y)
    return sh, z


# ---------------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------------

@dataclass(kw_only=True)
class SingularSolution(Result):
    """The bang-singular report: the last member, the sequence and its limit, the structure and,
    optionally, the finite bang-singular candidate (the JSON of ``pmp-shoot solve --singular``)."""

    SCHEMA = "pmp_shoot.bang_singular/1"

    model: str
    parameters: dict
    control: str
    tf: float
    tf_limit: float | None
    tf_limit_error: float | None
    cost: float
    cost_limit: float | None = None
    cost_limit_error: float | None = None
    costate0: list[float]
    arcs: list[dict]
    switching_times: dict
    regularization: dict
    chattering: dict
    singular_checks: list[dict]
    hamiltonian_drift: float
    terminal_error: float
    sequence: list[dict]
    extrapolation: dict
    node_fractions: list[float]
    node_values: list[list[float]]
    eps: float
    structure: dict = field(default_factory=dict)
    bang_singular: dict | None = None
    start: dict = field(default_factory=dict)
    stopped: str = ""
    #: the limit met when the homotopy stopped (the segment cap), else empty: the CLI exits 3
    limit: str = ""
    routes: list[dict] = field(default_factory=list)   # the routes tried (`pmp_shoot.results.route_record`)
    members: list[dict] = field(default_factory=list, metadata={"json": False})
    extremal: Any = field(default=None, metadata={"json": False})

    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        if d.get("bang_singular") is None:
            d.pop("bang_singular", None)
        return d


def bang_singular_candidate(shoot: RegularizedShooting, z: np.ndarray, *, min_singular: float = 0.05,
                            max_nfev: int = 100, limit: float | None = None) -> tuple[dict, Any]:
    """The finite bang-singular structure of a member (`member_structure` -> `specs_from_structure`),
    shot by `solve_structure` from the member's trajectory: its JSON record and its `Extremal`."""
    st = member_structure(shoot, z, min_singular=min_singular)
    specs, times = specs_from_structure(st, shoot.control, shoot.flow.law_kinds)
    bs = BangSingularShooting(shoot.flow, specs)
    y0 = shoot.initial_point(z)
    z0 = bs.guess_from_states(y0[shoot.flow.n:], times, lambda ts: shoot.states_at(z, ts), state0=y0[:shoot.flow.n],
                              nu=shoot.nu(z))
    res = solve_structure(bs, z0, max_nfev=max_nfev)
    doc = res.to_dict(bs)
    doc.pop("history", None)
    doc["eps_of_structure"] = shoot.eps
    if limit is not None:
        doc["tf_minus_regularized_limit"] = res.tf - limit
    ext = extremal_of(bs, res.z, res.report, method="bang-singular") if res.report is not None else None
    return doc, ext


def solve_singular(flow: HamiltonianFlow, control: int | str, shoot: RegularizedShooting, z: np.ndarray,
                   eps_min: float, *, continuation: Continuation | None = None, jsonl: str | Path | None = None,
                   bang_singular: bool = False, reference_tf: float | None = None, per_decade: int = 4,
                   options: MemberOptions | None = None, tol: float = 2e-9, log: Log | None = None,
                   start: Mapping[str, Any] | None = None, nodes: Callable[[float], int] | None = None
                   ) -> SingularSolution:
    """The eps homotopy from (``shoot``, z) down to ``eps_min`` (resumed from the last member of
    ``jsonl`` if it has one), the summary and the limit, optionally the bang-singular candidate.
    ``nodes``: the node count at eps (default `RegularizedFamily`'s: growing like eps^(-1/(2q)))."""
    say = log or _quiet
    i = control_index(flow.problem, control)
    eps0 = shoot.eps
    family = RegularizedFamily(shoot.flow, i, "eps", fractions=shoot.fractions, options=options, tol=tol, nodes=nodes)
    # eps_min honoured: a start already at or below it is the only member (no homotopy)
    eps_all = eps_sequence(eps0, eps_min, per_decade) if eps_min < eps0 else [eps0]
    store = JsonlStore(jsonl) if jsonl else None
    done: list[dict] = []
    solve_start = True
    if store is not None:
        done = [m for m in load_members(jsonl, repair=True) if m.get("converged")]
        if done:
            last = done[-1]
            shoot, z = member_shooting(flow, i, last)
            eps_all = [last["eps"]] + [e for e in eps_all if e < last["eps"] * (1 - 1e-9)]
            solve_start = False
            say(f"resuming from eps = {last['eps']:.3g} ({len(done)} members in {jsonl})")
    hom = eps_homotopy(family, shoot, z, eps_all, continuation=continuation, store=store, log=say,
                       solve_start=solve_start) if len(eps_all) > 1 or solve_start else Homotopy([], shoot, z)
    members = done + hom.members
    if not members:
        raise InputError(hom.failed or "no regularized member")
    final = members[-1]
    summary = summarize(members, reference_tf)
    ex = summary["extrapolation"]
    cost_ex = extrapolate([m["eps"] for m in members], [m["cost"] for m in members])
    sh_last, z_last = (hom.shoot, hom.z) if hom.members else member_shooting(flow, i, final)
    st = member_structure(sh_last, z_last, min_singular=(options or MemberOptions()).min_singular)
    candidate, ext = None, None
    if bang_singular:
        limit = ex.get("limit") if ex.get("quantity") == "tf" else None
        candidate, ext = bang_singular_candidate(sh_last, z_last, limit=limit)
    ok = not hom.failed
    tf_limit = ex.get("limit") if ex.get("quantity", "tf") == "tf" else final["tf"]
    capped = "" if hom.failed or family.capped is None else (
        f"; the shooting segments were capped at {MAX_SEGMENTS} from eps = {family.capped:.3g} on")
    reason = (f"{len(members)} regularized extremals, smallest eps = {final['eps']:.2e}"
              + (f"; stopped: {hom.failed}" if hom.failed else "") + capped)
    return SingularSolution(
        converged=ok, reason=("converged: " if ok else "not converged: ") + reason, model=flow.problem.name,
        parameters=final["parameters"], control=flow.problem.control_names[i], tf=final["tf"], tf_limit=tf_limit,
        tf_limit_error=ex.get("error_estimate") if ex.get("quantity", "tf") == "tf" else 0.0, cost=final["cost"],
        cost_limit=cost_ex.get("limit"), cost_limit_error=cost_ex.get("error_estimate"),
        costate0=final["costate0"], arcs=final["singular_arcs"], switching_times=final["switching_times"],
        regularization=final["regularization"], chattering=final["chattering"],
        singular_checks=final["singular_checks"], hamiltonian_drift=final["hamiltonian_drift"],
        terminal_error=final["terminal_error"], sequence=summary["sequence"], extrapolation=ex,
        node_fractions=final["node_fractions"], node_values=final["node_values"], eps=final["eps"],
        structure=st.to_dict(), bang_singular=candidate, start=dict(start or {}), stopped=hom.failed, limit=hom.limit,
        members=members, extremal=ext)


def singular_from_transcription(problem, values: Mapping[str, float] | None = None, control: int | str | None = None,
                                *, continuation: Continuation | None = None, grid: int = SINGULAR_GRID,
                                transcription: Any = None,
                                eps: float | None = None, eps_min: float = EPS_MIN, jsonl: str | Path | None = None,
                                bang_singular: bool = True, transcription_options: Mapping[str, Any] | None = None,
                                log: Log | None = None, **options: Any) -> SingularSolution:
    """A bang-singular extremal from no guess: the Heun transcription (`pmp_shoot.direct`, or the
    given ``transcription``) -> THE Structure with singular arcs (`detect_structure` with the
    singular-feedback test) -> a regularized start built from the transcription itself
    (`start_from_transcription` at `choose_eps`) -> the eps homotopy down to ``eps_min`` on THE
    engine -> the limit t_f* and the bang-singular candidate of the last member.  ``control``
    (default: the first bang control with singular arcs in the transcription) is the regularized
    one.  InputError when the transcription shows no singular arc with a singular law."""
    say = log or _quiet
    values = problem.parameter_values(values)
    flow = HamiltonianFlow(problem, values)
    tr = transcription
    if tr is None:
        t0 = time.perf_counter()
        tr = transcribe(problem, values, grid=grid, **dict(transcription_options or {}))
        say(f"transcription N = {tr.grid}: {tr.status}, t_f = {tr.tf:.8f}, cost = {tr.cost:.10g}, "
            f"{time.perf_counter() - t0:.1f} s")
    if not tr.feasible:
        raise InputError(f"the transcription did not succeed ({tr.status}): no regularized start")
    st = detect_structure(tr, flow=flow)
    i = singular_control_of(st, flow) if control is None else control_index(problem, control)
    if i is None or not st.controls[i].singular_arcs:
        raise InputError("the transcription shows no singular arc of a control with a singular law "
                         f"(structure {st.signature_text()})")
    e0 = float(eps) if eps is not None else choose_eps(flow, i, tr, st)
    if not eps_min < e0:
        say(f"the smallest eps asked ({eps_min:.3g}) is not below the start's eps = {e0:.3g} chosen from the "
            "transcription: the regularized start is the only member")
    sh, z = start_from_transcription(flow, i, tr, st, e0)
    say(f"regularized start at eps = {e0:.3g} ({sh.nodes} nodes) from the transcription's "
        f"{len(st.controls[i].singular_arcs)} singular arcs of {problem.control_names[i]}")
    rep = solve_member(sh, z, tol=options.get("tol", 2e-9))
    if not rep.converged:
        # one re-gathering of the nodes on the member's own interior arcs, then again
        sh, z = sh.refined(rep.z, adapted_fractions(sh, rep.z, sh.nodes))
        rep = solve_member(sh, z, tol=options.get("tol", 2e-9))
        if not rep.converged:
            raise InputError(f"the regularized start at eps = {e0:.3g} built from the transcription does not "
                             f"converge: {rep.reason}")
    start = {"source": "transcription", "grid": int(tr.grid), "status": tr.status, "tf": float(tr.tf),
             "cost": float(tr.cost), "eps": e0, "structure": st.to_dict(), "signature": st.signature_text()}
    sol = solve_singular(flow, i, sh, rep.z, eps_min, continuation=continuation, jsonl=jsonl,
                         bang_singular=bang_singular, log=say, start=start,
                         **{k: v for k, v in options.items() if k in ("per_decade", "options", "tol", "reference_tf")})
    if math.isfinite(sol.tf_limit or math.nan) and problem.tf_free:
        sol.start["tf_limit_minus_transcription"] = float(sol.tf_limit - tr.tf)
    return sol
