"""``pmp-shoot solve``: from a costate guess (or none) to a verified extremal, for any problem.

The route is decided by the one orchestrator (`pmp_shoot.solver.orchestrate`, the same as
``pmp_shoot.solve``); this module turns the options into `pmp_shoot.solver.SolveOptions`
(`pmp_shoot.cli.options.solve_options`), prints and writes.  The start is ``--guess FILE``, else
the start the package ships for the problem at these parameters (the paper's I = 2 costates with
Table 1's structure for the underwater vehicle; a regularized member where one is shipped), else
a transcription (said so on the first line).  A guess with a bang-bang structure is refined by
switching-time shooting first, then event-driven multiple shooting verifies it.

A ``--guess`` goes through the globalized chain (``--strategy``; auto: newton, then the structure
the guess produces, then a transcription from the guess's own trajectory, then one from generic
starts, until a route converges); the routes tried are printed on one line (``route: ...``) and
recorded in the JSON (``extra.route``: the route of the extremal kept, ``extra.routes``: every
route's record).  The shipped start (no ``--guess``, no ``--strategy``) is solved as it is.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import InputError
from ..flow import HamiltonianFlow
from ..io import remove_stale
from ..singular.pipeline import SingularSolution
from ..solution.extremal import Extremal
from ..solution.guess import load_guess
from ..solver import STRATEGIES, SolveOptions, orchestrate
from . import COMMAND_HELP
from .options import (
    MAX_SEGMENTS,
    CommandModel,
    add_problem_options,
    check_outputs,
    grid_size,
    problem_values,
    segments,
    solve_options,
    tolerance,
)
from .output import annotate_branch, report
from .solve_singular import add_options as add_singular_options
from .solve_singular import progress
from .solve_singular import report as report_singular
from .solve_singular import run as run_singular
from .transcribe import report_transcription

#: the defaults of the options (one place: `pmp_shoot.solver.SolveOptions`)
_D = SolveOptions()


def add_parser(sub, model: CommandModel | None = None) -> None:
    p = sub.add_parser("solve", help=COMMAND_HELP["solve"],
                       description="Solve the shooting equations of a problem from a guess (or from a "
                                   "transcription) and print the extremal: its arcs as in the paper's Table 1, "
                                   "t_f, the cost, lambda(0) and the measured necessary conditions.")
    add_problem_options(p, model)
    p.add_argument("--guess", metavar="FILE", help="JSON with costate0 (and tf if free); any Extremal JSON "
                                                   "(default: the shipped start, else a transcription)")
    p.add_argument("--multiple-shooting", type=segments, default=None, metavar="N",
                   help=f"shooting segments (1 = simple shooting, at most {MAX_SEGMENTS}; default 3, then 5 "
                        "if needed)")
    p.add_argument("--tol", type=tolerance, default=_D.tol, help=f"residual tolerance (default {_D.tol:g})")
    p.add_argument("--strategy", choices=STRATEGIES, default=None,
                   help="from the start to an extremal: auto (the default with --guess) tries newton, then "
                        "structure (switching-time shooting on the structure the guess produces), then "
                        "transcription (warm-started from the guess's trajectory), then multistart (a "
                        "transcription from generic starts) until one converges to a known or new extremal; or "
                        "only the route named (default without --guess: the shipped start as it is)")
    p.add_argument("--json", metavar="OUT", help="write the Extremal as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="plot the extremal (controls, switching functions, states)")
    p.add_argument("--quiet", action="store_true", help="print only the summary line")
    g = p.add_argument_group("start from a transcription (no guess)")
    g.add_argument("--from-transcription", action="store_true",
                   help="solve the Heun transcription (IPOPT), detect the structure and shoot from its "
                        "costate estimates")
    g.add_argument("--grid", type=grid_size, default=_D.grid, metavar="N",
                   help="grid of the transcription (>= 10 cells; default %(default)s)")
    g.add_argument("--controls", choices=("cell", "nodal"), default=_D.controls,
                   help="Heun's controls: one value per cell (default) or at the grid points")
    add_singular_options(p)
    p.set_defaults(run=run)


def _given(args: argparse.Namespace, problem):
    """The --guess, checked against the problem (None without --guess)."""
    if not args.guess:
        return None
    g = load_guess(args.guess, problem)
    if g.model and g.model != problem.name:
        raise InputError(f"guess is for model '{g.model}', not '{problem.name}'")
    return g


def run(args: argparse.Namespace) -> int:
    """``pmp-shoot solve``: the exit code (`pmp_shoot.cli.exits`).  The route is decided by the
    one orchestrator (`pmp_shoot.solver.orchestrate`); this prints and writes what it did."""
    check_outputs(json=args.json, plot=args.plot, jsonl=getattr(args, "jsonl", None))
    if not getattr(args, "singular", None):
        alone = [flag for flag, on in (("--jsonl", getattr(args, "jsonl", None)),
                                       ("--bang-singular", getattr(args, "bang_singular", False))) if on]
        if alone:
            raise InputError(f"{' and '.join(alone)} {'needs' if len(alone) == 1 else 'need'} --singular CONTROL "
                             "(they belong to the regularization homotopy)")
    problem, values = problem_values(args)
    if getattr(args, "singular", None):
        return run_singular(args)
    if args.from_transcription and args.guess:
        raise InputError("--from-transcription and --guess exclude each other")
    start = _given(args, problem)
    options = solve_options(args)
    for path in (args.json, args.plot):
        if path:
            remove_stale(path)      # a failed run never leaves an earlier run's result looking current
    flow = HamiltonianFlow(problem, dict(values))
    out = orchestrate(problem, start, options=options, flow=flow, notify=print, log=progress(args),
                      stream=sys.stderr)
    if isinstance(out.solution, SingularSolution):
        return report_singular(out.solution, args, problem)
    if out.start == "transcription":
        return report_transcription(out, args, flow)
    ext = out.solution
    if args.guess or args.strategy:
        if ext.converged:
            annotate_branch(ext)
        print(route_line(ext))
    return report(ext, args, flow)


def route_line(ext: Extremal) -> str:
    """One line: every route the globalized solve tried, its outcome, the one kept, and a faster
    known extremal if the catalogue has one (``route: newton: failed (|S| = 1.6e+00), 0.4 s;
    transcription: t_f = 9.6362182028, 12.1 s (kept); a faster extremal is known: t_f = 9.6275238968``)."""
    pr = ext.problem
    label = "t_f" if pr is None or pr.minimum_time else "cost"
    parts = []
    for r in ext.extra.get("routes", []):
        value = r.get("tf") if label == "t_f" else r.get("cost")
        if r["converged"]:
            what = f"{label} = {value:.10f}" if value is not None else "converged"
        else:
            reason = str(r.get("reason", "")).removeprefix("not converged: ").split(" (")[0]
            what = f"failed ({reason[:60]})" if reason else "failed"
        parts.append(f"{r['route']}: {what}, {r.get('seconds', 0.0):.1f} s" + (" (kept)" if r.get("kept") else ""))
    line = "route: " + ("; ".join(parts) or "none")
    b = ext.extra.get("branch") or {}
    if b.get("best_known_tf") is not None and b["best_known_tf"] < ext.tf - 1e-9:
        line += f"; a faster extremal is known: t_f = {b['best_known_tf']:.10f}"
    return line
