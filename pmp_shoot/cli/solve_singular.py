"""The bang-singular branch of ``pmp-shoot solve`` (``--singular CONTROL``): the regularization
homotopy eps -> 0 on THE continuation engine, the limit t_f*, the chattering report.

Not a subcommand of its own: `pmp_shoot.cli.solve` adds the options (`add_options`) and
calls `run` when ``--singular`` is given.  `from_transcription` is the no-guess route for a
structure with singular arcs (`pmp_shoot.singular.pipeline.singular_from_transcription` with the
engine wired in).  The logic lives in `pmp_shoot.singular`; this module reads options, prints and
writes.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping
from typing import Any, TextIO

from ..errors import InputError
from ..flow import HamiltonianFlow
from ..io import remove_stale, shipped, shipped_member, write_json
from ..singular.eps_path import eps_continuation
from ..singular.pipeline import SingularSolution, singular_from_transcription, solve_singular
from ..singular.records import member_parameters, member_shooting, read_member
from ..singular.regularization import control_index
from .exits import EXIT_NOT_CONVERGED, EXIT_OK
from .options import positive_float, problem_values


def add_options(p: argparse.ArgumentParser) -> None:
    """--singular CONTROL, --eps-min, --jsonl, --bang-singular (the bang-singular case)."""
    g = p.add_argument_group("bang-singular extremals (regularization homotopy)")
    g.add_argument("--singular", metavar="CONTROL", default=None,
                   help="treat CONTROL (e.g. u3) as singular: solve the problem regularized in it "
                        "(+ eps psi(u)) by multiple shooting, continue eps -> 0, extrapolate t_f")
    g.add_argument("--eps-min", type=positive_float, default=1e-6, metavar="EPS",
                   help="smallest regularization eps of the homotopy (default 1e-6)")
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
    return EXIT_OK if sol.converged else EXIT_NOT_CONVERGED


def run(args: argparse.Namespace) -> int:
    """``pmp-shoot solve --singular CONTROL``."""
    problem, values = problem_values(args)
    i = control_index(problem, args.singular)
    flow = HamiltonianFlow(problem, values)
    if flow.law_kinds[i] != "bang" or flow.singular_order(i) == 0:
        raise InputError(f"--singular {args.singular}: not a bang control with a singular arc of order <= 4")
    for path in (args.json, getattr(args, "plot", None)):
        if path:
            remove_stale(path)
    member, source = _start(args, problem, values)
    t0 = time.perf_counter()

    def say(s: str) -> None:
        if not args.quiet:
            print(f"[{time.perf_counter() - t0:7.1f} s] {s}", file=sys.stderr, flush=True)

    if member is None:
        print(f"no regularized start for {problem.name} at these parameters: starting from a transcription "
              f"(N = {max(int(getattr(args, 'grid', 2000) or 2000), 2000)})")
        return run_transcription(args, problem, values, control=i, log=say)
    given = member_parameters(member)
    differ = {k: v for k, v in given.items() if abs(values[problem.canonical(k)] - v) > 1e-12 * max(1.0, abs(v))}
    if differ:
        raise InputError("the regularized start is for " + ", ".join(f"{k} = {v:g}" for k, v in differ.items())
                         + "; other parameters need a start of their own (--guess FILE)")
    shoot, z = member_shooting(flow, i, member)
    if args.eps_min >= shoot.eps:
        raise InputError(f"--eps-min must be < the start's eps = {shoot.eps:g}")
    sol = solve_singular(flow, i, shoot, z, args.eps_min, continuation=eps_continuation(), jsonl=args.jsonl,
                         bang_singular=bool(getattr(args, "bang_singular", False)),
                         reference_tf=problem.data.reference(problem, values), log=say,
                         start={"source": str(source), "eps": shoot.eps})
    return report(sol, args, problem)


def from_transcription(problem, values: Mapping[str, float] | None = None, control: int | str | None = None,
                       **options: Any) -> SingularSolution:
    """`singular_from_transcription` with THE engine: a bang-singular report from no guess
    (``options``: grid, transcription, eps, eps_min, jsonl, bang_singular, log, ...)."""
    return singular_from_transcription(problem, values, control, continuation=eps_continuation(), **options)


def run_transcription(args: argparse.Namespace, problem, values: Mapping[str, float], *, transcription: Any = None,
                      control: int | str | None = None, log=None) -> int:
    """The no-guess route of ``pmp-shoot solve`` for a structure with singular arcs: `from_transcription`
    with the options of ``args`` (``--grid`` (at least 2000), ``--controls``, ``--eps-min``, ``--jsonl``,
    ``--bang-singular``), an already solved ``transcription`` if the caller has one, then the report
    (printed, ``--json``, ``--plot``); the exit code."""
    grid = max(int(getattr(args, "grid", 2000) or 2000), 2000)
    sol = from_transcription(problem, values, control, grid=grid, transcription=transcription,
                             eps_min=getattr(args, "eps_min", None) or 1e-6, jsonl=getattr(args, "jsonl", None),
                             transcription_options={"controls": getattr(args, "controls", None) or "cell"},
                             bang_singular=bool(getattr(args, "bang_singular", False)), log=log)
    return report(sol, args, problem)
