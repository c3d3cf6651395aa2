"""``pmp-shoot transcribe``: the direct method (Heun + IPOPT) and the structure it finds.

Also home of `run_from_transcription`, the branch of ``pmp-shoot solve --from-transcription``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import add_model_options, parameter_overrides, positive_float, positive_int

MIN_GRID = 10


def grid_size(text: str) -> int:
    """argparse type: a whole number of grid cells >= 10."""
    v = positive_int(text)
    if v < MIN_GRID:
        raise argparse.ArgumentTypeError(f"grid must be >= {MIN_GRID} cells, got {v}")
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


def add_controls_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controls", choices=("cell", "nodal"), default="cell",
                   help="Heun's controls: one value per cell (cell, the default) or N+1 values at "
                        "the grid points, u_k and u_{k+1} in the two stages (nodal)")


def add_transcription_options(p: argparse.ArgumentParser, grid_default: int = 1000) -> None:
    p.add_argument("--grid", type=grid_size, default=grid_default, metavar="N",
                   help=f"number of grid cells of the finest grid (>= {MIN_GRID}; default %(default)s)")
    p.add_argument("--grids", type=grid_list, default=None, metavar="N1,N2,..",
                   help="the mesh-refinement sequence (default: 100, then factors of about 5 up to "
                        "--grid)")
    p.add_argument("--starts", type=positive_int, default=4, metavar="K",
                   help="generic starts on the coarsest grid, the lowest t_f kept (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first generic start (default 0)")
    p.add_argument("--smoothing", type=float, default=0.0, metavar="EPS",
                   help="add EPS * sum (u_{k+1} - u_k)^2 / (hi - lo)^2 to t_f (default 0: none); "
                        "regularizes singular arcs")
    p.add_argument("--max-iter", type=positive_int, default=3000, metavar="K",
                   help="IPOPT iterations per grid (default 3000)")
    p.add_argument("--tf-max", type=positive_float, default=None, metavar="T",
                   help="upper bound on t_f (a request can be infeasible)")
    add_controls_option(p)
    p.add_argument("--progress", type=positive_int, default=None, metavar="K",
                   help="print a progress line every K IPOPT iterations (default: 25 when the "
                        "finest grid has >= 5000 cells, else none)")


def add_parser(sub) -> None:
    p = sub.add_parser("transcribe", help="direct transcription (Heun + IPOPT) and its structure",
                       description="Solve the Heun transcription of the minimum-time problem by "
                                   "IPOPT (mesh refinement coarse to fine), detect the bang / "
                                   "singular structure of every control and estimate lambda(0).")
    add_model_options(p)
    add_transcription_options(p)
    p.add_argument("--json", metavar="OUT", help="write the result as JSON")
    p.add_argument("--arrays", action="store_true",
                   help="include the grid arrays (controls, states, costates, switching) in --json")
    p.add_argument("--plot", metavar="OUT.png", help="plot controls, theta and Omega (the paper's Fig. 5)")
    p.add_argument("--quiet", action="store_true", help="print only the summary line")
    p.set_defaults(run=run)


def _check_output(path: str | None, option: str) -> None:
    from ..cli import InputError

    if path and not Path(path).resolve().parent.is_dir():
        raise InputError(f"{option}: directory of '{path}' does not exist")


def _transcribe(args: argparse.Namespace, model, overrides: dict, stream):
    from ..cli import InputError
    from ..transcription import solve

    if not (args.smoothing >= 0 and args.smoothing < float("inf")):
        raise InputError(f"--smoothing must be a number >= 0, got {args.smoothing}")
    values = model.parameter_values(overrides)
    grids = args.grids
    if grids is not None and args.grid not in (1000, grids[-1]):
        raise InputError(f"--grid {args.grid} and --grids {grids} disagree on the finest grid")
    finest = grids[-1] if grids else args.grid
    progress = args.progress if args.progress is not None else (25 if finest >= 5000 else 0)
    return solve(model, values, grid=args.grid, grids=grids, starts=args.starts, seed=args.seed,
                 smoothing=args.smoothing, max_iter=args.max_iter, tf_max=args.tf_max,
                 progress=progress, stream=stream, verbose=True,
                 controls=getattr(args, "controls", "cell"))


def print_transcription(tr, st, out=None) -> None:
    out = out or sys.stdout
    print(f"t_f = {tr.tf:.8f}   IPOPT: {tr.status} ({tr.iterations} iterations on N = {tr.grid}, "
          f"{tr.seconds:.2f} s)   max defect {tr.constraint_violation:.1e}", file=out)
    print("lambda(0) estimate = [" + ", ".join(f"{v:.6g}" for v in tr.costate0) + "]", file=out)
    if tr.hamiltonian.size:
        print(f"discrete H in [{tr.hamiltonian.min():.6f}, {tr.hamiltonian.max():.6f}]", file=out)
    print(st.table(), file=out)


def _verified(st) -> str:
    """", k of n singular arcs follow the singular feedback" when the feedback was tested."""
    tested = [c for c in (st.controls if st else []) if c.feedback_tol is not None]
    if not tested:
        return ""
    n = sum(len(c.singular_arcs) for c in tested)
    k = sum(len(c.verified_singular_arcs) for c in tested)
    return f" ({k} of {n} singular arcs follow u_sing(w, lambda))"


def run(args: argparse.Namespace) -> int:
    from ..cli import EXIT_NOT_CONVERGED, EXIT_OK
    from ..models import get_model
    from ..structure import detect_structure_checked
    from ..transcription import to_dict

    model = get_model(args.model)
    overrides = parameter_overrides(args)
    _check_output(args.json, "--json")
    _check_output(args.plot, "--plot")
    tr = _transcribe(args, model, overrides, sys.stderr)
    st = detect_structure_checked(tr) if tr.feasible else None
    if st is not None and not args.quiet:
        print_transcription(tr, st)
    word = {"Solve_Succeeded": "optimal", "Solved_To_Acceptable_Level": "acceptable (not optimal)"}
    nodal = " (nodal controls)" if getattr(tr, "control_scheme", "cell") == "nodal" else ""
    print(f"transcription N = {tr.grid}{nodal}: {word.get(tr.status, 'FAILED')}: IPOPT {tr.status}, "
          f"t_f = {tr.tf:.8f}" + (f", {st.label}" if st else "") + _verified(st))
    if args.json:
        d = to_dict(tr, st.to_dict() if st else None, arrays=args.arrays)
        d["bang_bang"] = st.bang_bang if st else None
        d["switching_times"] = st.switching_times() if st else None
        Path(args.json).write_text(json.dumps(d, indent=1) + "\n")
    if args.plot and tr.feasible:
        from ..transcription_plots import plot_transcription

        plot_transcription(tr, st, args.plot)
    return EXIT_OK if tr.success else EXIT_NOT_CONVERGED


def run_from_transcription(args: argparse.Namespace, model, overrides: dict) -> int:
    """``pmp-shoot solve --from-transcription``: no guess; transcription -> structure -> shooting."""
    from ..cli import EXIT_NOT_CONVERGED, EXIT_OK
    from ..integrate import HamiltonianFlow
    from ..warmstart import solve_from_transcription
    from .solve import annotate_branch, print_extremal

    ns = argparse.Namespace(grid=args.grid, grids=None, starts=4, seed=0, smoothing=0.0,
                            max_iter=3000, tf_max=None, progress=None,
                            controls=getattr(args, "controls", "cell"))
    _check_output(args.json, "--json")
    _check_output(args.plot, "--plot")
    tr = _transcribe(ns, model, overrides, sys.stderr)
    nodes = (args.multiple_shooting,) if args.multiple_shooting else (10, 20)
    ws = solve_from_transcription(model, tr.parameters, transcription=tr, nodes=nodes, tol=args.tol)
    if not args.quiet:
        print_transcription(tr, ws.structure)
    ext = ws.extremal
    if ext is not None:
        annotate_branch(ext)
    if ext is not None and not args.quiet:
        print_extremal(ext)
    print(("converged: " if ws.converged else "NOT converged: ") + ws.reason.replace("converged: ", "")
          + f" (from the transcription on N = {tr.grid}, t_f = {tr.tf:.8f})")
    if ext is not None and args.json:
        ext.to_json(args.json)
    if ext is not None and args.plot:
        from ..plotting import plot_extremal

        plot_extremal(ext, HamiltonianFlow(model, tr.parameters), args.plot)
    return EXIT_OK if ws.converged else EXIT_NOT_CONVERGED
