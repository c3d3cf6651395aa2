"""The bang-singular branch of ``pmp-shoot solve`` (``--singular CONTROL``): the regularization
homotopy eps -> 0 on THE continuation engine, the limit t_f*, the chattering report.

Not a subcommand of its own: `pmp_shoot.cli.solve` adds the options (`add_options`) and
calls `run` when ``--singular`` is given.  The routes (from a member, from a transcription) are the
orchestrator's (`pmp_shoot.solver.regularize_member`, `regularize_transcription`), the logic
`pmp_shoot.singular`'s; this module reads options, prints and writes.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping
from typing import TextIO

from ..errors import InputError
from ..flow import HamiltonianFlow
from ..io import remove_stale, shipped, shipped_member, write_json
from ..singular.pipeline import SingularSolution
from ..singular.records import read_member
from ..singular.regularization import control_index
from ..solver import EPS_MIN, regularize_member, regularize_transcription
from .exits import EXIT_FAILED, EXIT_NOT_CONVERGED, EXIT_OK
from .options import positive_float, problem_values, solve_options


def add_options(p: argparse.ArgumentParser) -> None:
    """--singular CONTROL, --eps-min, --jsonl, --bang-singular (the bang-singular case)."""
    g = p.add_argument_group("bang-singular extremals (regularization homotopy)")
    g.add_argument("--singular", metavar="CONTROL", default=None,
                   help="treat CONTROL (e.g. u3) as singular: solve the problem regularized in it "
                        "(+ eps psi(u)) by multiple shooting, continue eps -> 0, extrapolate t_f")
    g.add_argument("--eps-min", type=positive_float, default=EPS_MIN, metavar="EPS",
                   help=f"smallest regularization eps of the homotopy (default {EPS_MIN:g})".replace("e-0", "e-"))
    g.add_argument("--jsonl", metavar="FILE", default=None,
                   help="append every member as a JSON line; an existing file is resumed")
    g.add_argument("--bang-singular", action="store_true",
                   help="also shoot the finite bang-singular structure of the last member (u = u_sing on its "
                        "singular arcs, junction conditions at the entries; least squares when over-determined) "
                        "and report it under 'bang_singular'")


def _start(args: argparse.Namespace, problem, values: Mapping[str, float]) -> tuple[dict | None, str]:
    """The regularized start: --guess, or the member shipped for these parameters, or (None)
    none: then the start is built from a transcription."""
    if args.guess:
        return read_member(args.guess, problem.n), args.guess
    member = shipped_member(problem, values)
    return (read_member(shipped(member[0]), problem.n), member[0]) if member else (None, "transcription")


def print_solution(sol: SingularSolution, out: TextIO | None = None) -> None:
    """The sequence table, the last member's singular arcs, the limit (to ``out``, default the
    current ``sys.stdout``)."""
    out = out or sys.stdout
    print(f"{'eps':>10} {'t_f':>14} {'cost':>14} {'max|H|':>9} {'|x-xf|':>9} {'arcs':>4} {'nodes':>5}", file=out)
    for r in sol.sequence:
        print(f"{r['eps']:10.3e} {r['tf']:14.10f} {r['cost']:14.10f} {r['hamiltonian_drift']:9.1e} "
              f"{r['terminal_error']:9.1e} {r['singular_arcs']:4d} {r['nodes']:5d}", file=out)
    order = sol.arcs[0]["order"] if sol.arcs else "-"
    print(f"{sol.control}-singular arcs (order {order}) at eps = {sol.eps:.2e}: "
          + ", ".join(f"[{a['t0']:.4f}, {a['t1']:.4f}]" for a in sol.arcs), file=out)


def report(sol: SingularSolution, args: argparse.Namespace, problem) -> int:
    if not args.quiet:
        print_solution(sol)
    ex = sol.extrapolation
    if ex and ex.get("limit") is not None:
        what = "t_f" if ex.get("quantity", "tf") == "tf" else "cost"
        print(f"{what} limit (eps -> 0) = {ex['limit']:.10f} +- {ex['error_estimate']:.1e}")
    if sol.bang_singular is not None and not args.quiet:
        b = sol.bang_singular
        print(f"bang-singular candidate (structure of eps = {b['eps_of_structure']:.2e}): {b['reason']}; "
              f"{b['equations']} equations, {b['unknowns']} unknowns, rank {b['rank']}, t_f = {b['tf']:.8f}")
    print(sol.reason if sol.converged else sol.reason.replace("not converged", "NOT converged", 1))
    if args.json:
        write_json(args.json, sol.to_dict(), indent=1)
    if getattr(args, "plot", None):
        from ..plots.singular import plot_member  # the plots layer (matplotlib) only when a figure is asked

        plot_member(problem, sol.members[-1], args.plot)
    if not sol.converged and getattr(sol, "limit", ""):
        return EXIT_FAILED                  # a limit met during the run: the members so far are written
    return EXIT_OK if sol.converged else EXIT_NOT_CONVERGED


def progress(args: argparse.Namespace):
    """The progress lines of a run (``[   12.3 s] ...`` on stderr), None with --quiet."""
    if getattr(args, "quiet", False):
        return None
    t0 = time.perf_counter()

    def say(s: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f} s] {s}", file=sys.stderr, flush=True)

    return say


def run(args: argparse.Namespace) -> int:
    """``pmp-shoot solve --singular CONTROL``: the regularization route asked for by name (the
    orchestrator's `pmp_shoot.solver.regularize_member` / `regularize_transcription`)."""
    problem, values = problem_values(args)
    i = control_index(problem, args.singular)
    options = solve_options(args)
    flow = HamiltonianFlow(problem, values)
    if flow.law_kinds[i] != "bang" or flow.singular_order(i) == 0:
        raise InputError(f"--singular {args.singular}: not a bang control with a singular arc of order <= 4")
    for path in (args.json, getattr(args, "plot", None)):
        if path:
            remove_stale(path)
    member, source = _start(args, problem, values)
    say = progress(args)
    if member is None:
        print(f"no regularized start for {problem.name} at these parameters: starting from a transcription "
              f"(N = {max(int(options.grid), options.singular_grid)})")
        return report(regularize_transcription(problem, values, i, options, log=say), args, problem)
    return report(regularize_member(flow, i, member, source, options, log=say), args, problem)
