"""``pmp-shoot transcribe``: the direct method (Heun + IPOPT) for any problem, and the structure it finds.

Also home of `run_from_transcription`, the branch of ``pmp-shoot solve --from-transcription``
(and of ``solve`` without a guess).  Output paths are checked before any computation; the JSON
is written atomically (`pmp_shoot.io`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from typing import TextIO

from ..direct.detection import detect_structure
from ..direct.junctions import constrained_structure
from ..direct.transcription import DEFAULTS, Transcription
from ..direct.transcription import solve as transcribe
from ..errors import InputError
from ..flow import HamiltonianFlow
from ..io import remove_stale, write_json
from ..problem.statement import Problem
from ..singular.pipeline import SingularSolution
from ..solution.structure import Structure
from ..solver import Outcome, orchestrate
from . import COMMAND_HELP
from .exits import EXIT_NOT_CONVERGED, EXIT_OK
from .options import (
    CommandModel,
    add_problem_options,
    check_outputs,
    number,
    positive_float,
    positive_int,
    problem_values,
    solve_options,
)
from .output import report
from .solve_singular import report as report_singular

MIN_GRID, MAX_GRID = 10, 1_000_000


def grid_size(text: str) -> int:
    """argparse type: a whole number of grid cells in [10, 1000000]."""
    v = positive_int(text)
    if not MIN_GRID <= v <= MAX_GRID:
        raise argparse.ArgumentTypeError(f"grid must be >= {MIN_GRID} and <= {MAX_GRID} cells, got {v}")
    return v


def grid_list(text: str) -> list[int]:
    """argparse type: comma-separated increasing grid sizes, e.g. 100,1000,10000."""
    try:
        vals = [grid_size(t.strip()) for t in text.split(",") if t.strip()]
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"--grids: {exc}") from None
    if not vals or any(b <= a for a, b in zip(vals, vals[1:])):
        raise argparse.ArgumentTypeError(f"--grids must be increasing sizes >= {MIN_GRID}, got '{text}'")
    return vals


def smoothing_value(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return number(text, lambda v: v >= 0, "--smoothing must be a finite number >= 0")


def add_controls_option(p: argparse.ArgumentParser, default: str = DEFAULTS["controls"]) -> None:
    p.add_argument("--controls", choices=("cell", "nodal"), default=default,
                   help="Heun's controls: N+1 values at the grid points, u_k and u_{k+1} in the two stages (nodal), "
                        "or one value per cell (cell); default %(default)s")


def add_transcription_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--grid", type=grid_size, default=None, metavar="N",
                   help=f"cells of the finest grid (>= {MIN_GRID}; default {DEFAULTS['grid']})")
    p.add_argument("--grids", type=grid_list, default=None, metavar="N1,N2,..",
                   help="the mesh-refinement sequence (default: 100, then 1000, 2000, 5000, 10000, ... below --grid, "
                        "then --grid)")
    p.add_argument("--starts", type=positive_int, default=DEFAULTS["starts"], metavar="K",
                   help="generic starts on the coarsest grid, the lowest cost kept (default %(default)s)")
    p.add_argument("--seed", type=int, default=DEFAULTS["seed"], help="seed of the first generic start (default 0)")
    p.add_argument("--smoothing", type=smoothing_value, default=DEFAULTS["smoothing"], metavar="EPS",
                   help="add EPS * sum ((u_{k+1} - u_k)/(hi - lo))^2 to the cost (default %(default)g; 0: none); "
                        "regularizes singular arcs")
    p.add_argument("--max-iter", type=positive_int, default=DEFAULTS["max_iter"], metavar="K",
                   help="IPOPT iterations per grid (default %(default)s)")
    p.add_argument("--tf-max", type=positive_float, default=None, metavar="T",
                   help="upper bound on a free t_f (a request can be infeasible)")
    add_controls_option(p)
    p.add_argument("--progress", type=positive_int, default=None, metavar="K",
                   help="a progress line every K IPOPT iterations (default: 25 when the finest grid has >= 5000 "
                        "cells, else none)")


def add_parser(sub, model: CommandModel | None = None) -> None:
    p = sub.add_parser("transcribe", help=COMMAND_HELP["transcribe"],
                       description="Solve the Heun transcription of a problem by IPOPT (mesh refinement coarse to "
                                   "fine), detect the structure of every control (bang, singular, smooth, saturated "
                                   "arcs) and estimate lambda(0).")
    add_problem_options(p, model)
    add_transcription_options(p)
    p.add_argument("--json", metavar="OUT", help="write the result as JSON")
    p.add_argument("--arrays", action="store_true",
                   help="include the grid arrays (controls, states, costates, switching) in --json")
    p.add_argument("--plot", metavar="OUT.png", help="plot the controls, two states and H (the paper's Fig. 5)")
    p.add_argument("--quiet", action="store_true", help="print only the summary line")
    p.set_defaults(run=run)


def transcription_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of `pmp_shoot.direct.transcription.solve` from the options."""
    grids = args.grids
    if grids is not None and args.grid is not None and args.grid != grids[-1]:
        raise InputError(f"--grid {args.grid} and --grids {','.join(map(str, grids))} disagree on the finest grid")
    return dict(grid=args.grid or DEFAULTS["grid"], grids=grids, starts=args.starts, seed=args.seed,
                smoothing=args.smoothing, max_iter=args.max_iter, tf_max=args.tf_max, progress=args.progress,
                controls=args.controls)


def print_transcription(tr: Transcription, st: Structure | None, out: TextIO | None = None) -> None:
    """t_f (and the cost), IPOPT's status, lambda(0), the range of the discrete H, the structure."""
    out = out or sys.stdout
    cost = "" if tr.problem.minimum_time else f"   cost = {tr.cost:.10g}"
    print(f"t_f = {tr.tf:.8f}{'' if tr.tf_free else ' (fixed)'}{cost}   IPOPT: {tr.status} ({tr.iterations} "
          f"iterations on N = {tr.grid}, {tr.seconds:.2f} s)   max defect {tr.constraint_violation:.1e}", file=out)
    print("lambda(0) estimate = [" + ", ".join(f"{v:.6g}" for v in tr.costate0) + "]", file=out)
    if tr.hamiltonian.size:
        print(f"discrete H in [{tr.hamiltonian.min():.6f}, {tr.hamiltonian.max():.6f}]"
              + (" (0 for a free t_f)" if tr.tf_free else " (constant)"), file=out)
    if st is not None:
        print(st.table(), file=out)
    else:
        for c in constrained_structure(tr):
            print(c.describe(), file=out)


def _verified(st: Structure | None) -> str:
    """", k of n singular arcs follow u_sing" when the feedback was tested."""
    tested = [c for c in (st.controls if st else []) if c.feedback_tol is not None]
    if not tested:
        return ""
    n = sum(len(c.singular_arcs) for c in tested)
    k = sum(len(c.verified_singular_arcs) for c in tested)
    return f" ({k} of {n} singular arcs follow u_sing(x, lambda))"


def summary_line(tr: Transcription, st: Structure | None) -> str:
    word = {"Solve_Succeeded": "optimal", "Solved_To_Acceptable_Level": "acceptable (not optimal)"}
    nodal = " (nodal controls)" if tr.nodal else ""
    cost = "" if tr.problem.minimum_time else f", cost = {tr.cost:.10g}"
    return (f"transcription N = {tr.grid}{nodal}: {word.get(tr.status, 'FAILED')}: IPOPT {tr.status}, "
            f"t_f = {tr.tf:.8f}{cost}" + (f", {st.label}" if st else "") + _verified(st))


def run(args: argparse.Namespace) -> int:
    check_outputs(json=args.json, plot=args.plot)
    problem, values = problem_values(args)
    options = transcription_options(args)
    for path in (args.json, args.plot):
        if path:
            remove_stale(path)      # a failed run never leaves an earlier run's result looking current
    tr = transcribe(problem, values, verbose=True, stream=sys.stderr, **options)
    st = detect_structure(tr, flow=lambda: HamiltonianFlow(problem, values)) if tr.feasible else None
    if st is not None and not args.quiet:
        print_transcription(tr, st)
    print(summary_line(tr, st))
    if args.json:
        d = tr.to_dict(st.to_dict() if st else None, arrays=args.arrays)
        d["bang_bang"] = st.bang_bang if st else None
        d["switching_times"] = st.switching_times() if st else None
        write_json(args.json, d)
    if args.plot and tr.feasible:
        from ..plots.transcription import plot_transcription  # matplotlib: imported only when a figure is asked for

        plot_transcription(tr, st, args.plot)
    return EXIT_OK if tr.success else EXIT_NOT_CONVERGED


def run_from_transcription(args: argparse.Namespace, problem: Problem, values: Mapping[str, float]) -> int:
    """``pmp-shoot solve --from-transcription``: no guess; transcription -> structure -> shooting
    (and the regularization where the transcription calls for it), by the one orchestrator
    (`pmp_shoot.solver.orchestrate`, the shipped starts left aside).

    ``args``: the options of ``pmp-shoot solve`` (`pmp_shoot.cli.options.solve_options`: ``grid``,
    ``controls``, ``multiple_shooting``, ``tol``, ...; ``json``, ``plot``, ``quiet``); ``problem``
    and validated ``values`` as `problem_values` gives them.  Prints what `report_transcription`
    prints; the exit code."""
    check_outputs(json=getattr(args, "json", None), plot=getattr(args, "plot", None))
    flow = HamiltonianFlow(problem, dict(values))
    out = orchestrate(problem, None, options=solve_options(args, shipped=False), flow=flow, notify=print,
                      stream=sys.stderr)
    if isinstance(out.solution, SingularSolution):
        return report_singular(out.solution, args, problem)
    return report_transcription(out, args, flow)


def report_transcription(out: Outcome, args: argparse.Namespace, flow: HamiltonianFlow) -> int:
    """The no-guess transcription route's report: the transcription and its structure, the warm
    start's routes on one line, then the extremal (`pmp_shoot.cli.output.report`)."""
    ws = out.warm_start
    tr = ws.transcription
    if not args.quiet:
        print_transcription(tr, ws.structure)
    print(summary_line(tr, ws.structure))
    routes = "; ".join(f"{r['route']}: {'converged' if r['converged'] else 'failed'}" for r in ws.routes)
    print(f"warm start from the transcription on N = {tr.grid} (t_f = {tr.tf:.8f}): {routes or 'no route'}")
    ext = out.solution              # the warm start's extremal, or a cheaper one met around it
    return report(ext, args, flow if ext.arcs else None)
