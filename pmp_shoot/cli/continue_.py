"""``pmp-shoot continue``: a path of extremals in one parameter of any problem, written as it goes.

    pmp-shoot continue --model M --param NAME --from A --to B --out DIR [--resume | --overwrite]
        [--steps N] [--nodes N] [--guess FILE] [--set NAME=VALUE ...] [--method arclength|natural]
        [--plot] [--quiet]
    pmp-shoot continue ... --regularized CONTROL [--eps E] [--profiles V ...]

THE continuation engine (`pmp_shoot.paths`) follows the extremals of the problem in NAME from A
towards B in arclength: folds are passed and reported, structure changes bracketed, a path that
cannot go on ends with its reason.  DIR gets run.json (the run's fingerprint: ``--resume``
continues exactly, another run is refused), path.jsonl (one line per point, appended as
computed), summary.json and, with --plot, homotopy.png.  ``--regularized CONTROL`` follows the
problem regularized in CONTROL instead (`pmp_shoot.singular.family.RegularizedFamily`), from a
regularized member file (``--guess``; the vehicle ships one at I = 0.12), optionally first down to
a smaller ``--eps``; it also writes last_member.json (the next run's --guess) and the members at
``--profiles`` (the regularized start: a member file's parameters fix --from; a smaller --eps is reached
first by the singular layer's eps homotopy; every change of the flags "interior", "singular",
"singular_pieces" is bisected).  Exit 0 when the path reached B (or came back to A after a fold), 1 when it
ended early or the start did not converge, 2 on bad input.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..flow.flow import HamiltonianFlow
from ..io import shipped, shipped_guess, shipped_member, write_json
from ..paths.engine import PathOptions, follow
from ..paths.family import ProblemFamily
from ..paths.store import RunStore
from ..problem.constraints import require_no_path_constraints
from ..shooting.newton import RESIDUAL_TOL
from ..shooting.solve import solve_guess
from ..singular.eps_path import eps_continuation
from ..singular.family import RegularizedFamily
from ..singular.pipeline import eps_homotopy
from ..singular.records import member_eps, member_parameters, member_shooting, read_member, summarize_sweep
from ..singular.regularization import control_index, eps_sequence, solve_member
from ..solution.guess import load_guess
from . import COMMAND_HELP
from .exits import EXIT_NOT_CONVERGED, EXIT_OK
from .options import (
    MAX_SEGMENTS,
    CommandModel,
    Once,
    add_problem_options,
    check_outputs,
    finite_float,
    flag_values,
    given_parameters,
    positive_float,
    problem_values,
    segments,
    step_count,
)
from .solve import tolerance

LAST_MEMBER = "last_member.json"
FIGURE = "homotopy.png"


def _param_help(model: CommandModel | None) -> str:
    problem = model.help_problem if model is not None else None
    aliases = [k for k in problem.aliases if k.isidentifier()] if problem is not None else []
    return "the continuation parameter (a parameter of the problem" + (
        f", or an alias: {', '.join(aliases)})" if aliases else ")")


def add_parser(sub, model: CommandModel | None = None) -> None:
    p = sub.add_parser("continue", help=COMMAND_HELP["continue"],
                       conflict_handler="resolve",
                       description="Follow the extremals of a problem along one of its parameters in arclength: "
                                   "folds passed and reported, structure changes bracketed by bisection.  Every "
                                   "point is appended to DIR/path.jsonl as it is computed; --resume continues "
                                   "an interrupted run exactly.")
    add_problem_options(p, model)
    p.add_argument("--param", required=True, metavar="NAME", action=Once, help=_param_help(model))
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="another parameter of the problem, fixed (repeatable)")
    p.add_argument("--from", dest="start", required=True, type=finite_float, metavar="A", action=Once,
                   help="start value (the start extremal is solved there)")
    p.add_argument("--to", dest="target", required=True, type=finite_float, metavar="B", action=Once,
                   help="target value")
    p.add_argument("--steps", type=step_count, default=50, metavar="N",
                   help="nominal number of steps: the largest step is |B - A|/N (default 50)")
    p.add_argument("--out", required=True, metavar="DIR", action=Once, help="output directory")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", help="continue the run in DIR from its last point")
    g.add_argument("--overwrite", action="store_true", help="replace the run in DIR (its files only)")
    p.add_argument("--plot", action="store_true", help=f"write DIR/{FIGURE}")
    p.add_argument("--guess", metavar="FILE", help="JSON with costate0 (and tf if free) for the start, any "
                                                   "Extremal JSON (default: the shipped start, else lambda(0) = 0)")
    p.add_argument("--nodes", type=segments, default=5, metavar="N",
                   help=f"multiple-shooting segments (default 5, at most {MAX_SEGMENTS})")
    p.add_argument("--tol", type=tolerance, default=RESIDUAL_TOL,
                   help=f"the corrector's residual tolerance (default {RESIDUAL_TOL:g})")
    p.add_argument("--method", choices=("arclength", "natural"), default="arclength",
                   help="arclength (folds passed; default) or natural-parameter steps")
    p.add_argument("--predictor", choices=("tangent", "secant"), default="tangent", help="predictor (default tangent)")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    r = p.add_argument_group("regularized homotopy (where singular arcs appear and vanish)")
    r.add_argument("--regularized", metavar="CONTROL",
                   help="follow regularized extremals (CONTROL = sat(phi / (2 eps)), the other controls bang); "
                        "--guess is then a regularized member file (default: the shipped one)")
    r.add_argument("--eps", type=positive_float, default=None, metavar="E",
                   help="the regularization (default: the member's); a smaller one is reached first by an eps "
                        "continuation at the start")
    r.add_argument("--profiles", type=finite_float, nargs="+", default=[], metavar="V",
                   help="parameter values at which the whole member is kept in DIR")
    p.set_defaults(run=run)


class Progress:
    """One progress line on stderr: the parameter, the way done, the point, the step."""

    def __init__(self, name: str, a: float, b: float, enabled: bool) -> None:
        self.name, self.a, self.b, self.enabled = name, a, b, enabled
        self.tty = enabled and sys.stderr.isatty()
        self.last = 0.0

    def __call__(self, point, step: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.last < (0.1 if self.tty else 2.0):
            return
        self.last = now
        frac = min(1.0, max(0.0, (point.value - self.a) / (self.b - self.a)))
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        line = f"{self.name} = {point.value:.8g} [{bar}] {100 * frac:5.1f}%  point {point.index}  step {step:.2e}"
        sys.stderr.write(("\r" + line) if self.tty else (line + "\n"))
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")


def _digest(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def _setup(args: argparse.Namespace):
    """(problem, the fixed values, the parameter's name), every input checked."""
    check_outputs(out_dir=args.out)
    if args.start == args.target:
        raise InputError("--from and --to are equal: nothing to continue")
    problem, values = problem_values(args, attr="set")
    if problem.path_constraints and args.regularized:
        require_no_path_constraints(problem, "pmp-shoot continue --regularized")
    name = problem.canonical(args.param)
    fixed = given_parameters(args, problem, attr="set")
    if name in fixed:
        raise InputError(f"'{args.param}' is the continuation parameter: do not also fix it")
    problem.parameter_values({**values, name: args.start})
    problem.parameter_values({**values, name: args.target})
    return problem, values, name


def _start(args: argparse.Namespace, problem, values: dict, name: str):
    """(costate0, tf, state0, nu, arcs, source) of the start guess."""
    if args.guess:
        g = load_guess(args.guess, problem)
        if g.model and g.model != problem.name:
            raise InputError(f"guess is for model '{g.model}', not '{problem.name}'")
        return g.costate0, g.tf, g.state0, g.multipliers, g.arcs, f"--guess {args.guess} ({_digest(args.guess)})"
    file = shipped_guess(problem)
    if file:
        g = load_guess(shipped(file), problem)
        return g.costate0, g.tf, g.state0, g.multipliers, g.arcs, f"shipped {file}"
    tf = getattr(problem, "tf_guess", None) if problem.tf_free else None
    if problem.tf_free and tf is None:
        raise InputError(f"{problem.name} has a free final time and no shipped start: give --guess FILE")
    return [0.0] * problem.n, tf, None, None, [], "lambda(0) = 0"


def run(args: argparse.Namespace) -> int:
    problem, values, name = _setup(args)
    if args.regularized:
        return run_regularized(args, problem, values, name)
    if args.eps is not None or args.profiles:
        raise InputError("--eps and --profiles need --regularized CONTROL")
    if problem.path_constraints:
        return run_constrained(args, problem, values, name)
    costate0, tf, state0, nu, arcs, source = _start(args, problem, values, name)
    fixed = {k: v for k, v in values.items() if k != name}
    opts = PathOptions(method=args.method, predictor=args.predictor, steps=args.steps, tol=args.tol,
                       adapt_on="minimum")
    fp = {"command": "continue", "model": problem.name, "problem": problem.fingerprint(), "param": name,
          "from": args.start, "to": args.target, "steps": args.steps, "nodes": args.nodes, "fixed": fixed,
          "method": args.method, "predictor": args.predictor, "tol": args.tol, "start": source}
    store = RunStore(args.out, fp, resume=args.resume, overwrite=args.overwrite, files=(FIGURE,))
    lines = store.prepare()
    family = ProblemFamily(problem, name, {**values, name: args.start}, nodes=args.nodes, tol=args.tol)
    z0 = None
    if not lines:
        ext = solve_guess(family.flow(args.start), costate0, tf, arcs=arcs or None, nodes=args.nodes,
                          fallback_nodes=None, tol=args.tol)
        if not ext.converged:
            print(f"start not converged at {name} = {args.start:g} (from {source}): {ext.reason}")
            return EXIT_NOT_CONVERGED
        z0 = family.start(args.start, ext.costate0, ext.tf, ext.state0, ext.extra.get("multipliers"))
    return follow_and_report(args, problem, family, z0, opts, store, lines, name)


def follow_and_report(args: argparse.Namespace, problem, family, z0, opts: PathOptions, store, lines: list,
                      name: str) -> int:
    """THE engine on ``family`` from z0 (or resumed from ``lines``), with progress, the summary, the
    report and, with --plot, the figure; the exit code."""
    progress = Progress(name, args.start, args.target, not args.quiet)
    res = follow(family, z0, args.start, args.target, opts, on_line=store.append, resume=lines or None,
                 progress=progress)
    progress.close()
    if lines:
        res.notes.insert(0, f"resumed after {len(lines)} lines at {name} = {lines[-1]['value']:.10g}")
    summ = store.write_summary(res)
    report(store, res, summ, name)
    if args.plot:
        from ..plots.paths import plot_path  # matplotlib: imported only when a figure is asked for

        png = plot_path(store.lines(), store.run.path(FIGURE), title=f"{problem.name}: path in {name}")
        print(f"figure: {png}")
    return EXIT_OK if res.completed else EXIT_NOT_CONVERGED


def run_constrained(args: argparse.Namespace, problem, values: dict, name: str) -> int:
    """A path of a problem with path constraints (`pmp_shoot.paths.constrained.ConstrainedFamily`):
    the start solved by the orchestrator (from --guess, or from no guess through the transcription),
    its boundary arcs and touch points followed, their changes crossed and reported."""
    from ..paths.constrained import ConstrainedFamily
    from ..solver import SolveOptions, orchestrate

    guess = load_guess(args.guess, problem) if args.guess else None
    source = f"--guess {args.guess} ({_digest(args.guess)})" if args.guess else "solved from no guess"
    fixed = {k: v for k, v in values.items() if k != name}
    opts = PathOptions(method=args.method, predictor=args.predictor, steps=args.steps, tol=args.tol)
    fp = {"command": "continue", "model": problem.name, "problem": problem.fingerprint(), "param": name,
          "from": args.start, "to": args.target, "steps": args.steps, "fixed": fixed, "method": args.method,
          "predictor": args.predictor, "tol": args.tol, "start": source, "family": "constrained"}
    store = RunStore(args.out, fp, resume=args.resume, overwrite=args.overwrite, files=(FIGURE,))
    lines = store.prepare()
    z0 = None
    if lines:
        plan = (lines[-1].get("formulation") or {}).get("plan")
    else:
        out = orchestrate(problem, guess, options=SolveOptions(tol=args.tol), parameters={**values, name: args.start})
        ext = out.solution
        rec = (getattr(ext, "extra", None) or {}).get("constrained_arcs") or {}
        if not out.converged:
            print(f"start not converged at {name} = {args.start:g} ({source}): {out.reason}")
            return EXIT_NOT_CONVERGED
        if "plan" not in rec:
            print(f"the start extremal at {name} = {args.start:g} has no boundary arc or touch point: the "
                  "continuation of constrained problems follows constrained-arc extremals only")
            return EXIT_NOT_CONVERGED
        plan, z0 = rec["plan"], np.asarray(rec["unknowns"], float)
    family = ConstrainedFamily(problem, name, {**values, name: args.start}, plan, tol=args.tol)
    return follow_and_report(args, problem, family, z0, opts, store, lines, name)


def report(store, res, summ: dict, name: str) -> None:
    """The notes, the events, the last point, the status (one line each)."""
    for note in res.notes:
        print(f"note: {note}")
    events = summ["events"]
    print(f"{summ['points']} points ({summ['lines']} lines) in {store.path_file}; {len(events)} event(s):")
    for e in events:
        lo, hi = e.get("bracket") or (math.nan, math.nan)
        flag = " (transient)" if e.get("transient") else ""
        print(f"  {name} = {e['value']:.10g}  [{lo:.10g}, {hi:.10g}]  {e['kind']}{flag}: {e.get('description', '')}")
    pts = [ln for ln in store.lines() if ln.get("phase") == "path"]
    if pts:
        last = pts[-1]
        tf = last.get("tf")
        text = f"last point: {name} = {last['value']:.10g}"
        if tf is not None and (last.get("extremal") or {}).get("tf_free", True):
            text += f", t_f = {tf:.10f}"
        if last.get("cost") is not None and not (tf is not None and abs(last["cost"] - tf) < 1e-9):
            text += f", cost = {last['cost']:.10g}"
        if last.get("structure_label"):
            text += f", structure {last['structure_label']}"
        print(text)
    print(f"{res.status}: {res.reason} ({res.seconds:.1f} s)")


# ----------------------------------------------------------------------------------------------
# --regularized CONTROL: a path of regularized extremals
# ----------------------------------------------------------------------------------------------


def member_record(shoot, z: np.ndarray, parameters: dict) -> dict:
    """A whole member (`pmp_shoot.singular.records.read_member` reads it back)."""
    return {"eps": shoot.eps, "tf": shoot.tf(z), "costate0": [float(v) for v in shoot.costate0(z)],
            "node_fractions": [float(v) for v in shoot.fractions],
            "node_values": [[float(x) for x in v] for v in shoot.node_values(z)],
            "parameters": {**parameters, "eps": shoot.eps}}


def reach_eps(flow: HamiltonianFlow, control: int, shoot, z: np.ndarray, eps: float, say) -> tuple:
    """The solved member (shoot, z) continued down to ``eps`` by the singular layer's eps homotopy
    on THE engine (`pmp_shoot.singular.pipeline.eps_homotopy`: a quarter decade at a time, natural
    steps in log eps, nodes added as eps decreases); the member itself if eps is not below its own;
    RuntimeError (one line) if the homotopy stops."""
    eps0 = shoot.eps
    if not eps < eps0 * (1 - 1e-12):
        return shoot, z
    fam = RegularizedFamily(flow.with_eps(eps0), control, "eps", fractions=shoot.fractions, eps_ref=eps0)
    values = [e for e in eps_sequence(eps0, eps) if e > eps * (1 + 1e-9)] + [float(eps)]
    hom = eps_homotopy(fam, shoot, z, values, continuation=eps_continuation(), log=say, solve_start=False)
    if hom.failed:
        raise RuntimeError(hom.failed)
    return hom.shoot, hom.z


def run_regularized(args: argparse.Namespace, problem, values: dict, name: str) -> int:
    """``continue --regularized CONTROL``: the path of regularized members from the member file."""
    if args.predictor != "tangent" or args.nodes != 5 or args.method != "arclength":
        raise InputError("--predictor, --nodes and --method are for bang-bang continuation; the regularized "
                         "homotopy uses natural steps, a secant predictor and the member's nodes")
    control = control_index(problem, args.regularized)
    if args.guess:
        path = args.guess
    elif shipped_member(problem) is not None:
        path = shipped(shipped_member(problem)[0])
    else:
        raise InputError(f"{problem.name} has no shipped regularized member: give --guess FILE")
    member = read_member(path, problem.n)
    params = problem.parameter_values(member_parameters(member))
    given = {problem.canonical(k.split("=", 1)[0].strip()): values[problem.canonical(k.split("=", 1)[0].strip())]
             for k in args.set}
    given.update(flag_values(args, problem))
    for k, v in given.items():
        if abs(params[k] - v) > 1e-12 * max(1.0, abs(v)):
            raise InputError(f"the start member is at {k} = {params[k]:g}, not {v:g}: a regularized run starts at "
                             "the member's parameters")
    if abs(params[name] - args.start) > 1e-12 * max(1.0, abs(args.start)):
        raise InputError(f"the start member is at {name} = {params[name]:g}: use --from {params[name]:g} "
                         f"(or a member at {args.start:g} as --guess)")
    problem.parameter_values({**params, name: args.target})
    eps0 = member_eps(member)
    eps = eps0 if args.eps is None else args.eps
    if eps > eps0 * (1 + 1e-12):
        raise InputError(f"--eps {eps:g} is larger than the member's {eps0:g}")
    fixed = {k: v for k, v in params.items() if k != name}
    profiles = [float(v) for v in args.profiles]
    files = [FIGURE, LAST_MEMBER] + [f"member_eps{eps:.0e}_{name}{v:g}.json" for v in profiles]
    fp = {"command": "continue", "mode": "regularized", "model": problem.name, "problem": problem.fingerprint(),
          "control": problem.control_names[control], "param": name, "from": args.start, "to": args.target,
          "eps": eps, "steps": args.steps, "fixed": fixed, "profiles": profiles,
          "start": f"{path} ({_digest(path)})"}
    store = RunStore(args.out, fp, resume=args.resume, overwrite=args.overwrite, files=files)
    lines = store.prepare()
    t0 = time.perf_counter()

    def say(text: str) -> None:
        if not args.quiet:
            print(f"[{time.perf_counter() - t0:7.1f} s] {text}", file=sys.stderr, flush=True)

    flow = HamiltonianFlow(problem, params)
    z = None
    fractions = np.asarray(member["node_fractions"], float)
    if not lines:
        shoot, z0 = member_shooting(flow, control, member)
        rep = solve_member(shoot, z0)
        if not rep.converged:
            print(f"not converged at the start: the member does not converge: {rep.reason}")
            return EXIT_NOT_CONVERGED
        try:
            shoot, z = reach_eps(flow, control, shoot, rep.z, eps, say)
        except RuntimeError as exc:
            print(f"not converged at the start: {exc}")
            return EXIT_NOT_CONVERGED
        fractions = shoot.fractions
    else:
        first = next(ln for ln in lines if ln.get("phase") == "path")
        fractions = np.asarray(first["path"]["spec"]["fractions"], float)
    fam = RegularizedFamily(flow.with_eps(eps), control, name, fractions=fractions)
    span = abs(args.target - args.start)
    h = span / args.steps
    opts = PathOptions(method="natural", predictor="secant", hmax=h, hmin=min(1e-4, h / 100), adapt_every=4,
                       tol=fam.newton.tol, stops=tuple(profiles), accumulation=0, steps=args.steps)
    progress = Progress(name, args.start, args.target, not args.quiet)
    written = set()

    def on_line(line: dict) -> None:
        store.append(line)
        v = line["value"]
        if line.get("phase") == "path" and any(abs(v - p) < 1e-12 for p in profiles) and v not in written:
            written.add(v)
            sh = fam.formulation(v, line["path"]["spec"])
            write_json(store.run.path(f"member_eps{eps:.0e}_{name}{v:g}.json"),
                       member_record(sh, np.array(line["path"]["z"]), {**fixed, name: v}))

    res = follow(fam, z, args.start, args.target, opts, on_line=on_line, resume=lines or None, progress=progress)
    progress.close()
    last = res.points[-1] if res.points else None
    if last is not None:
        write_json(store.run.path(LAST_MEMBER), member_record(last.shoot, last.z, {**fixed, name: last.value}))
    rows = [ln for ln in store.lines() if ln.get("phase") == "path"]
    toward = 1.0 if args.target > args.start else -1.0
    summ = store.write_summary(res, mode="regularized", control=problem.control_names[control], eps=eps,
                               **summarize_sweep(rows, toward))
    report(store, res, summ, name)
    print(f"last member with interior {args.regularized} intervals / beyond: {summ['bracket']}; with singular "
          f"pieces / beyond: {summ['singular_pieces_bracket']}")
    if args.plot:
        from ..plots.paths import plot_flags  # matplotlib: imported only when a figure is asked for

        print(f"figure: {plot_flags(store.lines(), Path(store.run.path(FIGURE)), args.regularized, eps)}")
    return EXIT_OK if res.completed else EXIT_NOT_CONVERGED
