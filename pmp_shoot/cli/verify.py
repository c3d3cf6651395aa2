"""``pmp-shoot verify``: second-order conditions of an extremal, for any problem.

For a bang-bang extremal: switching-time shooting refines it, the arc-duration problem
(Kaya-Noakes) is solved to its KKT point, the projected Hessian is tested in durations and
switching times, the strict bang-bang property is checked, simultaneous switches are flagged (and
split), and the sensitivities of the switching times, t_f and the cost with respect to parameters
are computed from the KKT system and checked against finite differences of re-solves.  For an
extremal with smooth (regularized, singular) controls: the conjugate (focal) times from the
Jacobi fields, and the verdict "local minimum" / "not a local minimum" (`pmp_shoot.analysis`).

The extremal is ``--extremal FILE`` (any Extremal JSON, or a guess with costate0 and tf), else
the start the problem's model declares (``ModelData.start``: for the underwater vehicle the
paper's I = 2 costates), else lambda(0) = 0 with the problem's t_f guess.  Exit 0: everything
converged and the sufficient conditions hold; 1: something did not converge or a sufficient
condition fails (e.g. a conjugate time in (0, t_f)); 2: bad input; 3: pmp_shoot could not do it.
"""

from __future__ import annotations

import argparse
import sys
from typing import TextIO

from ..analysis.verify import verify
from ..errors import GuessError, InputError
from ..flow import HamiltonianFlow
from ..io import read_json_object, remove_stale, shipped, shipped_guess, write_json
from ..problem.codegen import MODE_REGULARIZED, MODE_STANDARD
from ..shooting.solve import shoot, solve_guess
from ..solution.extremal import Extremal
from ..solution.guess import guess_from_dict, load_guess
from . import COMMAND_HELP
from .exits import EXIT_NOT_CONVERGED, EXIT_OK
from .options import CommandModel, add_problem_options, check_outputs, given_parameters, problem_values

SCHEMA = "pmp_shoot.verify/1"


def _sensitivity_help(model: CommandModel | None) -> str:
    problem = model.help_problem if model is not None else None
    names = problem.data.sensitivity if problem is not None else None
    default = (f"{','.join(names)} for the {problem.data.title or problem.name}, else all parameters" if names
               else "all parameters")
    return f"comma-separated parameters for the sensitivities of a bang-bang extremal (default: {default})"


def add_parser(sub, model: CommandModel | None = None) -> None:
    p = sub.add_parser("verify", help=COMMAND_HELP["verify"],
                       description="Verify an extremal: for a bang-bang one the arc-duration KKT point, the "
                                   "projected Hessian (SSC), the strict bang-bang property and the parametric "
                                   "sensitivities of the switching times; for a smooth one its conjugate times.")
    add_problem_options(p, model)
    p.add_argument("--extremal", metavar="FILE",
                   help="Extremal JSON (or a guess: costate0, tf); default: the shipped start of the problem, "
                        "else lambda(0) = 0")
    p.add_argument("--sensitivity", metavar="NAMES", default=None, help=_sensitivity_help(model))
    p.add_argument("--no-fd", action="store_true", help="skip the finite-difference check of the sensitivities")
    p.add_argument("--json", metavar="OUT", help="write the report as JSON (schema pmp_shoot.verify/1)")
    p.add_argument("--quiet", action="store_true", help="print only the summary line")
    p.set_defaults(run=run)


def _regularization(d: dict) -> tuple[str, float] | None:
    """(control, eps) of a regularized member's record (pmp_shoot.singular), else None."""
    reg = d.get("regularization") if isinstance(d.get("regularization"), dict) else d
    control, eps = reg.get("control"), reg.get("eps", d.get("eps"))
    if isinstance(control, str) and isinstance(eps, (int, float)) and not isinstance(eps, bool):
        return control, float(eps)
    return None


def _load_extremal(path: str, problem):
    """(Extremal, eps) from a file: an Extremal record, a guess (costate0, tf, optionally arcs), or a
    regularized member (its nodes become segments with the control regularized; eps returned)."""
    d = read_json_object(path, "extremal file")
    g = guess_from_dict(d, problem, f"extremal file {path}")
    if g.model and g.model != problem.name:
        raise InputError(f"extremal is for model '{g.model}', not '{problem.name}'")
    reg = _regularization(d)
    params = {k: v for k, v in g.parameters.items() if not (reg and k == "eps" and k not in problem.defaults)}
    rec = {"model": problem.name, "converged": True, "reason": "", "state0": g.state0 or [], "switching_times": {},
           "switches": [], "residual_norm": float("nan"), "residual_history": [], "hamiltonian_drift": float("nan"),
           "terminal_error": float("nan"), "maximum_condition": float("nan"),
           **{k: v for k, v in d.items() if v is not None and k in Extremal.__dataclass_fields__}}
    rec["parameters"] = params
    if rec.get("tf") is None:
        rec["tf"] = g.tf
    rec["arcs"] = g.arcs or rec.get("arcs") or []
    try:
        ext = Extremal.from_dict(rec)
    except (TypeError, ValueError) as exc:
        raise GuessError(f"extremal file {path} is not an Extremal: {exc}") from None
    if ext.tf is None and problem.tf_free:
        raise GuessError(f"extremal file {path} has no 'tf'")
    if not problem.tf_free:
        ext.tf = float(problem.numeric(problem.parameter_values(params)).tf)
    ext.problem = problem
    if reg is None:
        return ext, None
    control, eps = reg
    if control not in problem.control_names:
        raise GuessError(f"extremal file {path}: regularized control '{control}' is not a control of {problem.name}")
    fr = d.get("node_fractions") or [0.0, 1.0]
    nodes = d.get("node_values") or []
    if len(nodes) != len(fr) - 2:
        raise GuessError(f"extremal file {path}: {len(nodes)} node values for {len(fr)} node fractions")
    mode = [MODE_REGULARIZED if name == control else MODE_STANDARD for name in problem.control_names]
    x0 = g.state0 or [float(v) for v in problem.numeric(problem.parameter_values(params)).x0]
    starts = [list(x0) + list(g.costate0)] + [list(v) for v in nodes]
    ext.extra["segments"] = [{"t0": a * ext.tf, "t1": b * ext.tf, "y0": y, "mode": mode}
                             for a, b, y in zip(fr[:-1], fr[1:], starts)]
    return ext, eps


def _default_start(problem, values):
    """(Extremal to verify, where it came from): the shipped start solved, else lambda(0) = 0."""
    flow = HamiltonianFlow(problem, values)
    name = shipped_guess(problem)
    if name:
        g = load_guess(shipped(name), problem)
        ext = solve_guess(flow, g.costate0, g.tf, arcs=g.arcs)
        return ext, f"solved by pmp_shoot.shooting.solve.solve_guess from the shipped data/{name}"
    if problem.tf_free and problem.tf_guess is None:
        raise InputError(f"{problem.name} has no shipped start and no t_f guess: give --extremal FILE")
    ext = shoot(flow, [0.0] * problem.n, problem.tf_guess, nodes=3, fallback_nodes=5)
    return ext, "solved by pmp_shoot.shooting.solve.shoot from lambda(0) = 0" + (
        f", t_f = {problem.tf_guess:g} (the problem's guess)" if problem.tf_free else "")


def _explicit(args: argparse.Namespace, problem) -> set[str]:
    """The parameters given on the command line (they override an extremal file's)."""
    return given_parameters(args, problem)


def run(args: argparse.Namespace) -> int:
    """``pmp-shoot verify``: the exit code (`pmp_shoot.cli.exits`)."""
    check_outputs(json=args.json)
    problem, values = problem_values(args)
    if args.sensitivity is not None:
        names = [s.strip() for s in args.sensitivity.split(",")]
        if not args.sensitivity.strip() or any(not s for s in names):
            raise InputError(f"--sensitivity {args.sensitivity!r}: give parameter names separated by commas "
                             "(an empty name is not one)")
    else:
        names = list(problem.data.sensitivity or problem.parameter_names)     # what the model declares
    names = [problem.canonical(k) for k in names]      # ProblemError (exit 2) for an unknown name
    if len(set(names)) != len(names):
        raise InputError(f"--sensitivity {args.sensitivity!r}: a parameter is named twice")
    if args.json:
        remove_stale(args.json)      # a failed run never leaves an earlier report looking current
    given = {k: values[k] for k in _explicit(args, problem)}
    eps = None
    if args.extremal:
        ext, eps = _load_extremal(args.extremal, problem)
        params = problem.parameter_values({**ext.parameters, **given})
        source = str(args.extremal) + (f" (regularized, eps = {eps:g})" if eps is not None else "")
    else:
        ext, source = _default_start(problem, values)
        params = values
        if not ext.converged:
            print(f"NOT converged: shooting from the default start ({source}): {ext.reason}; give a start with "
                  f"--extremal FILE (costate0, tf: a guess, or the JSON of pmp-shoot solve --model {problem.name})")
            return EXIT_NOT_CONVERGED
    flow = HamiltonianFlow(problem, params, eps=eps)
    flow.warm_up()
    if args.extremal and not ext.arcs and not ext.extra.get("segments"):
        ext = solve_guess(flow, ext.costate0, ext.tf)
        source = f"solved by pmp_shoot.shooting.solve.solve_guess from the guess {args.extremal}"
        if not ext.converged:
            print(f"NOT converged: shooting from the guess {args.extremal}: {ext.reason}")
            return EXIT_NOT_CONVERGED
    rep = verify(flow, ext, sensitivity=names, fd_check=not args.no_fd, progress=None if args.quiet else sys.stderr)
    rep.source = source
    d = rep.to_dict()
    if not args.quiet:
        print_report(d)
    print(d["summary"])
    if args.json:
        write_json(args.json, d)
    return EXIT_OK if d["ok"] else EXIT_NOT_CONVERGED


def print_report(r: dict, out: TextIO | None = None) -> None:
    """The report: each hypothesis with pass/fail and its number, and the sensitivity table
    (to ``out``, default the current ``sys.stdout``, looked up at the call)."""
    out = out or sys.stdout
    shot = (r.get("path_constraints") or {}).get("shooting")
    if shot is not None:
        _print_constrained(r, shot, out)
    elif r.get("conjugate_points") is not None:
        _print_conjugate(r, out)
    else:
        _print_ssc(r, out)


def _print_constrained(r: dict, shot: dict, out: TextIO) -> None:
    print(f"constrained-arc system: |S| = {shot['residual_norm']:.2e} at the recorded unknowns ({shot['convention']})",
          file=out)
    for a in shot["arcs"]:
        what = f"boundary of {a['constraint']}" if a["kind"] == "boundary" else "free arc"
        print(f"  [{a['t0']:.10f}, {a['t1']:.10f}]  {what}  "
              + ", ".join(f"{k}: {v}" for k, v in a["controls"].items()), file=out)
    for jc in shot["junctions"]:
        jumps = jc.get("jump_multipliers")
        print(f"junction {jc['label']} at t = {jc['t']:.10f}: residuals "
              + " ".join(f"{v:.1e}" for v in jc["residuals"])
              + (f"; jump multipliers pi = {', '.join(f'{v:.10g}' for v in jumps)}" if jumps else ""), file=out)
    for c in shot["checks"]:
        print(f"{_ok(c['ok'])}  {c['check']}  ({c['value']:.4g})", file=out)
    cv = r.get("convexity") or {}
    print(f"{cv.get('test', 'test')}: {'applies' if cv.get('applies') else 'does not apply'} ({cv.get('reason', '')})",
          file=out)
    print(f"verdict: {cv.get('verdict', 'undecided')}", file=out)


def _ok(flag: bool) -> str:
    return "pass" if flag else "FAIL"


def _print_conjugate(r: dict, out: TextIO) -> None:
    c = r["conjugate_points"]
    sol = r["event_shooting"]["solve"]
    if "reason" in sol:
        print(f"shooting ({sol['method']}): {sol['reason']}; t_f = {sol['tf']:.10f}, cost = {sol['cost']:.10g}",
              file=out)
    print(f"test: {c['test']} on {c['grid']} grid points of (0, t_f]", file=out)
    times = ", ".join(f"{t:.10f}" for t in c["conjugate_times"][:10]) or "none"
    if len(c["conjugate_times"]) > 10:
        times += f", ... ({len(c['conjugate_times'])} in all)"
    print(f"conjugate times in (0, t_f]: {times}", file=out)
    print(f"smallest normalized singular value over [t_f/10, t_f] (off saturated arcs): {c['min_singular_value']:.3g} "
          f"(at t_f: {c['singular_value_tf']:.3g})", file=out)
    leg = c["legendre"]
    if "d2H_du2_max_eigenvalue" in leg:
        print(f"strengthened Legendre: d2H/du2 max eigenvalue {leg['d2H_du2_max_eigenvalue']:.4g} "
              f"({_ok(leg['d2H_du2_max_eigenvalue'] < 0)})", file=out)
    for p in c["pieces"]:
        print(f"piece {p['segment']} [{p['t0']:.6f}, {p['t1']:.6f}] (endpoints fixed): conjugate times "
              f"{', '.join(f'{t:.8f}' for t in p['conjugate_times']) or 'none'}", file=out)
    if c.get("degenerate"):
        print("the test matrix is singular on the whole horizon (degenerate)", file=out)
    cv = r.get("convexity")
    if cv is None:
        print(f"verdict: {c['reason']}", file=out)
        return
    print(f"Jacobi fields: {c['reason']}", file=out)
    print(f"{cv['test']}: {'applies' if cv['applies'] else 'does not apply'} ({cv['reason']}); maximum "
          f"condition residual {cv['maximum_condition']:.2g} (<= 1e-8 needed)", file=out)
    print(f"verdict: {cv['verdict']}", file=out)


def _print_ssc(r: dict, out: TextIO) -> None:
    a, st, ag = r["arc_optimization"], r["switching_time_shooting"], r["agreement"]
    print(f"structure: {r['structure']['arcs']} arcs, {r['structure']['switches']} switches "
          f"({', '.join(f'{k}: {v}' for k, v in r['structure']['switches_per_control'].items())})", file=out)
    cond = st["condition_number"]
    print(f"switching-time shooting: {st['reason']}; {st['iterations']} Newton steps"
          + (f", cond(J) = {cond:.2e}" if cond is not None else ""), file=out)
    minimum_time = a["sign_convention"].startswith("L = sum(xi) + nu")
    print(f"arc optimization (KKT Newton): {a['reason']}; {a['iterations']} steps, t_f = {a['tf']:.10f}"
          + ("" if minimum_time else f", cost = {a['cost']:.10g}"), file=out)
    print(f"agreement: max|t_k(arcs) - t_k(event shooting)| = {ag['switching_times_vs_event_shooting']:.1e}, "
          f"vs switching-time shooting = {_num(ag['switching_times_vs_switching_time_shooting'])}, "
          f"|t_f diff| = {ag['tf_vs_event_shooting']:.1e}", file=out)
    print(f"multipliers: max|lambda(t_f) - lambda_KKT(t_f)| = {ag['multipliers_lambda_tf_plus_nu']:.1e} "
          f"(lambda(t_f) {ag['lambda_tf_source']})", file=out)
    if "mu_minus_hamiltonian" in ag:
        print(f"fixed t_f: |mu - H| = {ag['mu_minus_hamiltonian']:.1e}", file=out)
    s = r["ssc"]
    print(f"SSC: Hessian {s['hessian_shape'][0]}x{s['hessian_shape'][1]}, Jacobian "
          f"{s['jacobian_shape'][0]}x{s['jacobian_shape'][1]} (rank {s['jacobian_rank']}), "
          f"projected Hessian {s['kernel_dimension']}x{s['kernel_dimension']}", file=out)
    for label, key in (("durations xi_k", "eigenvalues_durations"),
                       ("switching times t_k", "eigenvalues_switching_times")):
        print(f"  eigenvalues ({label}): ".ljust(38) + " ".join(f"{v:.6g}" for v in s[key]), file=out)
    print(f"  positive definite: {_ok(s['positive_definite'])}   (basis: orthonormal, SVD)", file=out)
    sb = r["strict_bang_bang"]
    print(f"strict bang-bang: {_ok(sb['holds'])}   min D^k(H) = {_num(sb['min_D_H'], '.4g')}", file=out)
    for name, c in sb["controls"].items():
        print(f"  {name}: {c['switches']} switches, wrong-sign samples {c['wrong_sign_samples']}, "
              f"min interior sigma*phi/min(1,dist) = {c['min_interior_ratio']:.4g}", file=out)
    for sim in r["simultaneous_switches"]:
        print(f"simultaneous switch: {' and '.join(sim['controls'])} at t = {sim['t']:.10f} "
              "(the theorem assumes distinct switching times)", file=out)
    for sp in s["split_switches"]:
        k = len(sp["eigenvalues_durations"])
        print(f"  split ({sp['first']} first, zero-length arc inserted): projected Hessian {k}x{k}, min eig "
              f"{min(sp['eigenvalues_durations'], default=float('nan')):.4g} (durations), "
              f"{min(sp['eigenvalues_switching_times'], default=float('nan')):.4g} (times): "
              f"{_ok(sp['positive_definite'])}", file=out)
    _print_sensitivities(r, out)


def _num(v, fmt: str = ".1e") -> str:
    return "n/a" if v is None else format(v, fmt)


def _print_sensitivities(r: dict, out: TextIO) -> None:
    sens = r["sensitivities"]
    names = [k for k in sens if k != "finite_difference"]
    if not names:
        return
    fd = sens.get("finite_difference")
    print("sensitivities (KKT system)" + ("; fd = max error vs finite differences of re-solves" if fd else ""),
          file=out)
    if not r["ssc"]["positive_definite"]:
        print("  (SSC fail: these are derivatives of a KKT point that is not a strict local minimum)", file=out)
    print(f"{'':>6}" + "".join(f"{'d/d' + n:>14}" for n in names), file=out)
    for k in range(len(sens[names[0]]["dt"])):
        print(f"{'t_' + str(k + 1):>6}" + "".join(f"{sens[n]['dt'][k]:14.8f}" for n in names), file=out)
    print(f"{'t_f':>6}" + "".join(f"{sens[n]['dtf']:14.8f}" for n in names), file=out)
    print(f"{'cost':>6}" + "".join(f"{sens[n]['dcost']:14.8f}" for n in names), file=out)
    if fd and "error" in fd:
        print(f"  finite-difference check failed: {fd['error']}", file=out)
    elif fd:
        print(f"{'fd':>6}" + "".join(f"{fd[n]['max_abs_error_dt']:14.1e}" for n in names), file=out)
