"""The whole verification of one extremal: what ``pmp-shoot verify`` runs.

`verify(flow, ext)` chooses the test by the extremal's controls:

- **bang-bang** (`verify_extremal`): switching-time shooting refines the structure
  (`pmp_shoot.shooting.solve.refine_structure`), the arc-duration problem is solved to its KKT
  point (`pmp_shoot.analysis.arcs`), the projected Hessian is tested in durations and switching
  times, simultaneous switches are flagged and split, the strict bang-bang property is checked
  (restarted at the nodes of an 8-segment multiple-shooting solve, which also gives lambda(t_f)
  for the multipliers' cross-check), and the sensitivities with respect to parameters are
  computed from the KKT system and checked against finite differences of re-solves;
- **smooth, regularized or singular controls** (`verify_conjugate`): the extremal is re-solved by
  event-driven multiple shooting when it has no recorded control modes, then the Jacobi fields
  give its conjugate (focal) times and the verdict (`pmp_shoot.analysis.conjugate`);
- **L1 (dead-zone) or Euclidean-ball controls, or a user's law**: the Jacobi fields do not apply
  to their non-smooth arcs; on a convex problem (`pmp_shoot.analysis.convexity`: t_f fixed,
  dynamics affine in (x, u), convex costs and control set) Mangasarian's condition makes the
  re-solved extremal a global minimum; otherwise the verdict is "undecided" (the Jacobi fields
  are reported as a diagnostic).

With state or mixed constraints (`with_path_constraints`): a violated one ends the verification
(no test applies); satisfied ones keep a positive verdict, and a negative one only where every
constraint is strictly inactive along the extremal ("undecided" where one touches).

The report is a `VerifyReport` (schema ``pmp_shoot.verify/1``; the keys are documented in
README.md, "pmp-shoot verify"): ``ok`` is True when everything converged and the sufficient
conditions hold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np

from ..errors import InputError, PmpError, ShootingError, StructureError
from ..flow.flow import HamiltonianFlow
from ..problem.codegen import MODE_STANDARD
from ..results import Result
from ..shooting.solve import refine_structure, shoot
from ..solution.extremal import Extremal
from ..solution.structure import Structure
from .arcs import ArcProblem, structure_of
from .conjugate import conjugate_points, segments_of
from .constraints import path_constraint_report, violation_reason
from .convexity import TEST as CONVEX_TEST
from .convexity import Convexity, mangasarian
from .sensitivity import finite_difference_check, kkt_sensitivities
from .ssc import second_order_test, simultaneous_switches, split_switch_test, strict_bang_bang

SSC_TEST = "second-order sufficient conditions of a bang-bang extremal (arc problem)"
JACOBI_TEST = "conjugate points (Jacobi fields)"
CONSTRAINED_TEST = ("Mangasarian's sufficient condition with path constraints (a convex problem, the multipliers' "
                    "signs of direct adjoining checked: global minimum)")


@dataclass(kw_only=True)
class VerifyReport(Result):
    """What ``pmp-shoot verify`` found; sections that do not apply to the test are None."""

    SCHEMA = "pmp_shoot.verify/1"

    ok: bool
    summary: str
    model: str
    parameters: dict[str, float]
    test: str
    source: str = ""
    structure: dict | None = None
    event_shooting: dict | None = None
    switching_time_shooting: dict | None = None
    arc_optimization: dict | None = None
    agreement: dict | None = None
    ssc: dict | None = None
    strict_bang_bang: dict | None = None
    simultaneous_switches: list = field(default_factory=list)
    sensitivities: dict = field(default_factory=dict)
    conjugate_points: dict | None = None
    convexity: dict | None = None
    path_constraints: dict | None = None


def _say(progress: IO[str] | None, msg: str) -> None:
    if progress is not None:
        progress.write(msg + "\n")
        progress.flush()


def _boundary_times(signs: np.ndarray, event_times: Sequence[float]) -> np.ndarray:
    """Arc-boundary times from the per-event times of switching-time shooting (mean per boundary)."""
    out, j = [], 0
    for k in range(len(signs) - 1):
        c = int(np.count_nonzero(signs[k] != signs[k + 1]))
        out.append(float(np.mean(event_times[j:j + c])))
        j += c
    return np.array(out)


def is_bang_bang(flow: HamiltonianFlow, ext: Extremal) -> bool:
    """The arc problem applies: every control bang in the problem and no arc marked otherwise."""
    if any(kind != "bang" for kind in flow.law_kinds):
        return False
    if any(s.get("mode") is not None and any(m != MODE_STANDARD for m in s["mode"])
           for s in (ext.extra or {}).get("segments", [])):
        return False
    return all(all(k == "bang" for k in (a.kinds or {}).values()) for a in ext.arcs)


def verify(flow: HamiltonianFlow, ext: Extremal, *, sensitivity: Sequence[str] = (), fd_check: bool = True,
           progress: IO[str] | None = None) -> VerifyReport:
    """The SSC path for a bang-bang extremal, the conjugate-point path otherwise (module
    docstring); with path constraints, `with_path_constraints` says what carries over."""
    pr = flow.problem
    constraints = None
    if pr.path_constraints:
        if ext.problem is None:
            ext.problem = pr
        constraints = path_constraint_report(pr, ext)
        if not constraints["satisfied"]:
            return VerifyReport(converged=False, reason=violation_reason(constraints), ok=False,
                                summary=f"verify: {violation_reason(constraints)}; no second-order test "
                                "applies (it is not an extremal of the constrained problem)", model=pr.name,
                                parameters=dict(flow.values), test="none (a path constraint is violated)",
                                path_constraints=constraints)
    if constrained_record(ext) is not None:
        return verify_constrained(flow, ext, constraints)
    if is_bang_bang(flow, ext):
        rep = verify_extremal(flow, ext, sensitivity=sensitivity, fd_check=fd_check, progress=progress)
    else:
        smooth_laws = set(flow.law_kinds) <= {"smooth", "bang"}
        rep = verify_conjugate(flow, ext, progress=progress,
                               convexity=None if smooth_laws else mangasarian(pr, flow.values))
    return rep if constraints is None else with_path_constraints(rep, constraints)


def constrained_record(ext: Extremal) -> dict | None:
    """The constrained-arc shooting record of an extremal with boundary arcs or costate jumps at
    junctions (`pmp_shoot.shooting.constrained`), None for any other."""
    rec = (ext.extra or {}).get("constrained_arcs")
    if not isinstance(rec, dict) or "plan" not in rec or "unknowns" not in rec:
        return None
    return rec


def verify_constrained(flow: HamiltonianFlow, ext: Extremal, constraints: dict | None) -> VerifyReport:
    """An extremal with boundary arcs or touch points: the constrained-arc system re-evaluated at its
    recorded unknowns (junction conditions included), the multipliers' sign checks along it, and
    the one sufficient condition that applies to such extremals here: Mangasarian's with path
    constraints (Seierstad and Sydsaeter 1987, Thm. 5.2.1), on a convex problem whose
    direct-adjoining signs (mu >= 0 on the arcs, nu >= 0 at the junctions) are all checked.  Otherwise
    "undecided" with the reason; a failed sign check means the point is not an extremal of the
    constrained problem."""
    from ..shooting.constrained import ConstrainedShooting
    from ..shooting.newton import RESIDUAL_TOL

    pr = flow.problem
    rec = constrained_record(ext)
    try:
        sh = ConstrainedShooting(flow, rec["plan"])
        z = np.asarray(rec["unknowns"], float)
        residual = float(np.linalg.norm(sh(z)))
        record = sh.record(z)
    except (PmpError, ValueError, TypeError, KeyError) as exc:
        raise StructureError(f"the extremal's constrained-arc record cannot be re-evaluated: {exc}") from None
    scale = max(1.0, float(np.max(np.abs(z))))
    converged = residual <= 100 * RESIDUAL_TOL * scale
    signs_ok = bool(record["signs_ok"])
    convex = mangasarian(pr, flow.values, constraints=True)
    if not converged:
        verdict, why = "undecided", ("the constrained-arc system is not solved at the recorded point "
                                     f"(|S| = {residual:.2e})")
    elif not signs_ok:
        bad = next(c for c in record["checks"] if not c["ok"])
        verdict, why = "not an extremal", f"a sign condition fails: {bad['check']} ({bad['value']:.3g})"
    elif not convex.applies:
        verdict, why = "undecided", (f"Mangasarian's condition does not apply ({convex.reason}); no second-order test "
                                     "for extremals with boundary arcs or touch points is implemented")
    elif not record["direct_signs_checked"]:
        verdict, why = "undecided", ("the direct-adjoining multipliers of a boundary arc are not derived (other "
                                     "controls enter them): Mangasarian's condition needs their signs")
    else:
        verdict, why = "global minimum", convex.reason
    ok = verdict == "global minimum"
    summary = f"verify: t_f = {float(ext.tf):.10f}; {verdict}: {why}"
    return VerifyReport(converged=converged, reason=why, ok=ok, summary=summary, model=pr.name,
                        parameters=dict(flow.values), test=CONSTRAINED_TEST if ok else "none applies (undecided)"
                        if verdict == "undecided" else "necessary conditions (sign checks)",
                        convexity={"test": CONSTRAINED_TEST, "applies": bool(convex.applies), "reason": convex.reason,
                                   "verdict": verdict},
                        path_constraints={**(constraints or {}), "shooting": {
                            "residual_norm": residual, "junctions": record["junctions"], "checks": record["checks"],
                            "signs_ok": signs_ok, "convention": record["convention"], "arcs": record["arcs"]}})


def with_path_constraints(rep: VerifyReport, constraints: dict[str, Any]) -> VerifyReport:
    """The verdict of the test without path constraints, for the constrained problem.

    A minimum (local or global) of the problem without its path constraints that satisfies them
    is one of the problem with them (its feasible set is smaller).  Where every constraint is
    strictly inactive along the extremal, a negative verdict carries over as well (the nearby
    trajectories the test compares with are feasible); where one touches its boundary, it does
    not: the verdict is "undecided"."""
    rep.path_constraints = constraints
    worst = max(constraints["constraints"], key=lambda c: c["max"])
    where = f"{worst['text']}: largest value {worst['max']:.3g} at t = {worst['t_max']:.6g}"
    if constraints["inactive"]:
        rep.summary += f"; path constraints inactive along the extremal ({where}): the verdict holds with them"
    elif rep.ok:
        rep.summary += (f"; path constraints satisfied, one touches its boundary ({where}): a minimum without them "
                        "that satisfies them is one with them")
    else:
        rep.summary = (f"verify: undecided: a path constraint touches its boundary ({where}) and the test without "
                       f"the constraints ({rep.test}) established no minimum; what it found: {rep.summary}")
    return rep


def _event_section(ext: Extremal) -> dict[str, Any]:
    return {"tf": float(ext.tf), "switching_times": [float(a.t1) for a in ext.arcs[:-1]], "method": ext.method,
            "residual_norm": ext.residual_norm}


def verify_extremal(flow: HamiltonianFlow, ext: Extremal, *, sensitivity: Sequence[str] = (), fd_check: bool = True,
                    progress: IO[str] | None = None) -> VerifyReport:
    """Refine, optimize the arcs, test SSC and compute sensitivities for a bang-bang Extremal.

    StructureError (one line) if the extremal is not bang-bang."""
    pr = flow.problem
    names = pr.control_names
    n = flow.n
    signs, xi_ext = structure_of(ext, flow)
    t_event = np.cumsum(xi_ext)[:-1]
    arcs_in = [{"t0": float(a), "t1": float(b), "u": [float(flow.hi[j] if s[j] > 0 else flow.lo[j])
                                                      for j in range(flow.m)]}
               for a, b, s in zip(np.r_[0.0, np.cumsum(xi_ext)[:-1]], np.cumsum(xi_ext), signs)]
    _say(progress, f"[verify] structure: {len(signs)} arcs; switching-time shooting ...")
    rep = None
    try:
        ref, rep = refine_structure(flow, ext.costate0, float(ext.tf), arcs_in)
    except (InputError, ShootingError) as exc:
        st_section = {"converged": False, "reason": f"not usable: {exc}", "iterations": 0, "residual_norm": None,
                      "condition_number": None, "tf": None, "costate0": None, "switching_times": [], "seconds": 0.0}
    if rep is not None:
        if rep.converged:
            times = [u["t"] for u in ref.extra["switching_time_unknowns"]]
            t_st = _boundary_times(signs, times)
            xi0 = np.diff(np.concatenate([[0.0], t_st, [ref.tf]]))
            costate0 = np.asarray(ref.costate0, float)
        else:
            t_st = np.full(len(signs) - 1, np.nan)
            xi0, costate0 = xi_ext, np.asarray(ext.costate0, float)
        st_section = {"converged": bool(rep.converged), "reason": rep.reason, "iterations": int(rep.iterations),
                      "residual_norm": float(rep.residual_norm), "condition_number": float(rep.condition_number),
                      "tf": float(ref.tf), "costate0": [float(v) for v in costate0],
                      "switching_times": [float(v) for v in t_st], "seconds": float(rep.seconds)}
    else:
        t_st = np.full(len(signs) - 1, np.nan)
        xi0, costate0 = xi_ext, np.asarray(ext.costate0, float)
    _say(progress, "[verify] arc optimization (KKT Newton with second-order variational equations) ...")
    problem = ArcProblem(flow, signs, sensitivity=sensitivity)
    sol = problem.solve(xi0)
    t_arc = sol.switching_times
    # lambda(t_f) for the multiplier check, and the restart points of the strict bang-bang test:
    # the nodes of an 8-segment multiple shooting solution (integrating lambda(0) over [0, t_f]
    # amplifies its 1e-12 error ~1e5 times for the vehicle at I = 2, ~1e8 times at I = 0.12)
    lam_tf, lam_src, ms_nodes, ms_costate0, h_ref = None, "", [], costate0, None
    try:
        ms = shoot(flow, costate0, sol.tf, nodes=8, fallback_nodes=None)
    except ShootingError:
        ms = None
    if ms is not None and ms.converged and ms.extra.get("node_values"):
        fr = ms.extra["node_fractions"]
        ms_nodes = [(f * ms.tf, np.asarray(v, float)) for f, v in zip(fr[1:-1], ms.extra["node_values"])]
        ms_costate0 = np.asarray(ms.costate0, float)
        r = flow(np.asarray(ms.extra["node_values"][-1], float), fr[-2] * ms.tf, ms.tf)
        if r.converged:
            lam_tf = r.y[n:]
            lam_src = f"from the last node ({fr[-2]:g} t_f) of an 8-segment multiple shooting solve"
        h_ref = flow.hamiltonian(np.concatenate([flow.x0, ms_costate0]))
    if lam_tf is None:
        r = flow(np.concatenate([flow.x0, costate0]), 0.0, sol.tf)
        lam_tf = r.y[n:]
        lam_src = "integrated from lambda(0) over [0, t_f] (error amplified by the flow)"
        h_ref = flow.hamiltonian(np.concatenate([flow.x0, costate0]))
    _say(progress, "[verify] second-order test ...")
    ssc = second_order_test(sol)
    split = split_switch_test(problem, sol)
    sbb = strict_bang_bang(flow, ms_costate0, signs, sol.xi, nodes=ms_nodes)
    sbb["restarts"] = len(ms_nodes)
    sim = simultaneous_switches(signs, sol.xi, names)
    sens_out: dict = {}
    fd_ok = True
    if sensitivity:
        _say(progress, f"[verify] sensitivities w.r.t. {', '.join(problem.sensitivity)} ...")
        sens = kkt_sensitivities(problem, sol)
        sens_out = sens.to_dict()
        if fd_check:
            _say(progress, "[verify] finite-difference check (re-solves at q +- h) ...")
            try:
                sens_out["finite_difference"] = finite_difference_check(problem, sol, sens)
            except ShootingError as exc:
                sens_out["finite_difference"] = {"error": str(exc)}
                fd_ok = False
    per_control = {c: int(sum(1 for k in range(len(signs) - 1) if signs[k][i] != signs[k + 1][i]))
                   for i, c in enumerate(names)}
    tf_st = st_section["tf"]
    agreement = {
        "switching_times_vs_event_shooting": float(np.max(np.abs(t_arc - t_event))) if len(t_arc) else 0.0,
        "switching_times_vs_switching_time_shooting": float(np.max(np.abs(t_arc - t_st))) if len(t_arc) else 0.0,
        "tf_vs_event_shooting": abs(sol.tf - float(ext.tf)),
        "tf_vs_switching_time_shooting": abs(sol.tf - tf_st) if tf_st is not None else None,
        "multipliers_lambda_tf_plus_nu": float(np.max(np.abs(lam_tf - sol.costate_tf))),
        "lambda_tf_source": lam_src,
        "lambda_tf": [float(v) for v in lam_tf],
        "lambda_tf_kkt": [float(v) for v in sol.costate_tf],
        "costate0_switching_time_vs_event_shooting": float(np.max(np.abs(costate0 - np.asarray(ext.costate0, float)))),
    }
    if sol.mu is not None and h_ref is not None:
        agreement["mu_minus_hamiltonian"] = abs(sol.mu - h_ref)
    ssc_d = ssc.to_dict()
    ssc_d["split_switches"] = split
    # the verdict rests on the arc problem's KKT point and the second-order test; switching-time
    # shooting only supplies a start (its convergence and agreement are reported above)
    ok = bool(sol.converged and ssc.positive_definite and sbb["holds"] and fd_ok
              and all(s["positive_definite"] for s in split))
    cost = "" if pr.minimum_time else f", cost = {sol.cost:.10g}"
    eig = (f"min eig {min(ssc.eigenvalues_durations):.4g} durations, "
           f"{min(ssc.eigenvalues_switching_times):.4g} switching times" if ssc.kernel_dimension
           else "projected Hessian 0x0: vacuous")
    summary = (f"verify: t_f = {sol.tf:.10f}{cost}; SSC {'hold' if ssc.positive_definite else 'FAIL'} ({eig}); "
               f"strict bang-bang {'holds' if sbb['holds'] else 'FAILS'}"
               + (f" ({'; '.join(sbb['chattering'])})" if sbb["chattering"] else "")
               + (f"; {len(sim)} simultaneous switch(es)" if sim else "")
               + ("" if sol.converged else "; arc problem NOT converged"))
    return VerifyReport(
        converged=bool(sol.converged and fd_ok), reason=sol.reason, ok=ok, summary=summary, model=pr.name,
        parameters=dict(flow.values), test=SSC_TEST,
        structure={"arcs": int(len(signs)), "switches": int(sum(per_control.values())),
                   "switches_per_control": per_control, "signs": signs.astype(int).tolist(), "controls": list(names)},
        event_shooting=_event_section(ext), switching_time_shooting=st_section,
        arc_optimization={"converged": sol.converged, "reason": sol.reason, "kkt_residual": sol.kkt_residual,
                          "scaled_residual": sol.scaled_residual, "iterations": sol.iterations,
                          "history": sol.history, "seconds": sol.seconds, "xi": [float(v) for v in sol.xi],
                          "switching_times": [float(v) for v in t_arc], "tf": sol.tf, "cost": sol.cost,
                          "nu": [float(v) for v in sol.nu], "mu": sol.mu,
                          "constraints": list(problem.boundary.labels) + (["sum(xi) = T"] if sol.mu is not None
                                                                          else []),
                          "sign_convention": problem.sign_convention()},
        agreement=agreement, ssc=ssc_d, strict_bang_bang=sbb, simultaneous_switches=sim, sensitivities=sens_out)


def verify_conjugate(flow: HamiltonianFlow, ext: Extremal, *, progress: IO[str] | None = None,
                     convexity: Convexity | None = None) -> VerifyReport:
    """Conjugate points of an extremal with smooth, regularized or singular controls.

    Without recorded control modes the extremal is re-solved first by event-driven multiple
    shooting (8 segments) from its lambda(0) and t_f, so that the Jacobi fields run along a
    solution of these parameters.  ``convexity`` (for laws the Jacobi fields do not cover): where
    Mangasarian's condition applies and the re-solved extremal converged with the maximum
    condition met (violation <= 1e-8), the verdict is "global minimum"."""
    pr = flow.problem
    solved = ext
    shooting: dict[str, Any] = {"method": "as given (recorded control modes)"}
    if not (ext.extra or {}).get("segments"):
        _say(progress, "[verify] multiple shooting (8 segments) from the extremal's lambda(0), t_f ...")
        try:
            solved = shoot(flow, ext.costate0, float(ext.tf), nodes=8, fallback_nodes=None,
                           state0=ext.state0 or None, nu=(ext.extra or {}).get("multipliers"))
        except ShootingError as exc:
            raise StructureError(f"the extremal cannot be integrated: {exc}") from None
        shooting = {"method": "multiple shooting, 8 segments", "converged": bool(solved.converged),
                    "reason": solved.reason, "residual_norm": float(solved.residual_norm), "tf": float(solved.tf),
                    "costate0": [float(v) for v in solved.costate0], "cost": float(solved.cost),
                    "hamiltonian_drift": float(solved.hamiltonian_drift),
                    "terminal_error": float(solved.terminal_error)}
    _say(progress, "[verify] Jacobi fields and conjugate times ...")
    segments = segments_of(flow, solved)
    rep = conjugate_points(flow, segments, (solved.extra or {}).get("multipliers"))
    converged = bool(rep.converged and shooting.get("converged", True))
    ok = bool(converged and rep.verdict == "local minimum")
    convex = None
    if convexity is not None:
        met = bool(converged and solved.maximum_condition <= 1e-8)
        verdict = "global minimum" if convexity.applies and met else rep.verdict
        convex = {"test": CONVEX_TEST, "applies": bool(convexity.applies), "reason": convexity.reason,
                  "maximum_condition": float(solved.maximum_condition), "verdict": verdict}
        ok = ok or verdict == "global minimum"
    times = ", ".join(f"{t:.10g}" for t in rep.conjugate_times[:3]) or "none"
    if len(rep.conjugate_times) > 3:
        times += f", ... ({len(rep.conjugate_times)} in all)"
    summary = (f"verify: t_f = {rep.tf:.10f}; {rep.verdict} ({rep.test} test; conjugate times in (0, t_f]: {times})"
               + ("" if converged else "; NOT converged"))
    if convex is not None and convex["verdict"] == "global minimum":
        summary = (f"verify: t_f = {rep.tf:.10f}; global minimum (Mangasarian: a convex problem; the Jacobi fields "
                   "do not apply to its non-smooth arcs)")
    elif convex is not None:
        summary += f"; Mangasarian's condition does not apply: {convexity.reason}"
    structure = Structure.from_extremal(solved) if solved.arcs else None
    return VerifyReport(
        converged=converged, reason=rep.reason, ok=ok, summary=summary, model=pr.name, parameters=dict(flow.values),
        test=CONVEX_TEST if convex is not None and convex["verdict"] == "global minimum" else JACOBI_TEST,
        convexity=convex,
        structure={"arcs": len(solved.arcs), "signature": structure.signature() if structure else {},
                   "controls": list(pr.control_names)},
        event_shooting={**_event_section(ext), "solve": shooting}, conjugate_points=rep.to_dict())
