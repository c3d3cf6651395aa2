"""``pmp-shoot solve``: shoot from a costate guess to a verified extremal."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from . import add_model_options, parameter_overrides, positive_int, start_file


def add_parser(sub) -> None:
    p = sub.add_parser("solve", help="solve the shooting equations from a guess (default command)",
                       description="Solve the shooting equations (unknowns lambda(0), t_f) from a "
                                   "guess and print the extremal as the paper's Table 1.")
    add_model_options(p)
    p.add_argument("--guess", metavar="FILE",
                   help="JSON with costate0 and tf (default: the paper's I = 2 costates, shipped)")
    p.add_argument("--multiple-shooting", type=positive_int, default=None, metavar="N",
                   help="number of shooting segments (1 = simple shooting; default 3, then 5 if "
                        "needed: simple shooting amplifies integration errors ~1e7 here)")
    p.add_argument("--tol", type=float, default=1e-10, help="residual tolerance (default 1e-10)")
    p.add_argument("--json", metavar="OUT", help="write the Extremal as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="plot controls, switching functions, velocities")
    p.add_argument("--quiet", action="store_true", help="print only the summary line")
    from .solve_singular import add_options as _add_singular_options

    _add_singular_options(p)
    p.add_argument("--from-transcription", action="store_true",
                   help="no guess: solve the Heun transcription (IPOPT), detect the structure and "
                        "shoot from its costate estimates (pmp_shoot.warmstart)")
    p.add_argument("--grid", type=_grid_size, default=1000, metavar="N",
                   help="grid of --from-transcription (>= 10 cells; default %(default)s)")
    from .transcribe import add_controls_option

    add_controls_option(p)
    p.set_defaults(run=run)


def _grid_size(text: str) -> int:
    from .transcribe import grid_size

    return grid_size(text)


def annotate_branch(ext) -> None:
    """Record in ``ext.extra["branch"]`` which known extremal this is (`pmp_shoot.branches`)."""
    from ..branches import identify

    if ext.converged and ext.arcs:
        ext.extra["branch"] = identify(ext).to_dict()


def print_branch(ext, out=sys.stdout) -> None:
    """One or two lines: the signature, the known extremal matched, a faster known one."""
    from ..branches import signature_text

    b = ext.extra.get("branch")
    if not b:
        return
    what = f"known extremal: {b['match']}" if b["match"] else "not in the catalogue of known extremals"
    print(f"branch: {signature_text(b['signature'])}   ({what})", file=out)
    if b["best_known_tf"] is not None and b["best_known_tf"] < ext.tf - 1e-9:
        from ..guess import shipped

        print(f"note: a faster extremal is known for these parameters: {b['best_known']}, "
              f"t_f = {b['best_known_tf']:.10f} (--guess {shipped(b['best_known_file'])})", file=out)


def print_extremal(ext, out=sys.stdout) -> None:
    """The paper's Table 1 layout, then t_f, lambda(0) and the checks."""
    names = list(ext.switching_times)
    head = f"{'k':>3} {'xi_k':>14} {'t_k':>14}  " + " ".join(f"{n:>5}" for n in names)
    print(head, file=out)
    for k, xi, tk, u in ext.switching_table:
        print(f"{k:>3} {xi:14.8f} {tk:14.8f}  " + " ".join(f"{v:5.3g}" for v in u), file=out)
    print(f"t_f = {ext.tf:.10f}", file=out)
    print("lambda(0) = [" + ", ".join(f"{v:.10g}" for v in ext.costate0) + "]", file=out)
    print(f"residual |S| = {ext.residual_norm:.2e}   max |H - 1| = {ext.hamiltonian_drift:.2e}   "
          f"|w(t_f) - w_f| = {ext.terminal_error:.2e}   max-condition violation = "
          f"{max(ext.maximum_condition, 0.0):.1e}", file=out)
    sim = [s for s in ext.switches if s.get("simultaneous")]
    if sim:
        print("simultaneous switches: " + ", ".join(f"{s['control']} at {s['t']:.10f}" for s in sim),
              file=out)
    ref = ext.extra.get("refinement")
    if ref:
        print(f"refinement: {ref['method']}: {ref['reason']}"
              + (f", condition number {ref['condition_number']:.1e}" if ref.get("converged") else ""),
              file=out)
    print_branch(ext, out)
    print(f"method: {ext.method} shooting ({ext.nodes} segment{'s' if ext.nodes > 1 else ''}), "
          f"{ext.iterations} iterations, {ext.solve_seconds * 1e3:.1f} ms in all", file=out)


def run(args: argparse.Namespace) -> int:
    from ..cli import EXIT_NOT_CONVERGED, EXIT_OK, InputError
    from ..guess import load_guess
    from ..integrate import HamiltonianFlow
    from ..models import get_model
    from ..pipeline import solve_from_guess

    if getattr(args, "singular", None):
        from .solve_singular import run as run_singular

        return run_singular(args)
    model = get_model(args.model)
    overrides = parameter_overrides(args)
    if not (args.tol > 0 and np.isfinite(args.tol)):
        raise InputError(f"--tol must be a number > 0, got {args.tol}")
    if getattr(args, "from_transcription", False):
        if args.guess:
            raise InputError("--from-transcription and --guess exclude each other")
        from .transcribe import run_from_transcription

        return run_from_transcription(args, model, overrides)
    guess = load_guess(start_file(args, model, "underwater_I2_paper.json"), model.n)
    if guess.model and guess.model != model.name:
        raise InputError(f"guess is for model '{guess.model}', not '{model.name}'")
    params = dict(guess.parameters)
    params.update(overrides)
    flow = HamiltonianFlow(model, params)
    nodes = args.multiple_shooting or 3
    ext = solve_from_guess(model, guess.costate0, guess.tf, arcs=guess.arcs, flow=flow,
                           nodes=nodes, tol=args.tol,
                           fallback_nodes=None if args.multiple_shooting else 5)
    annotate_branch(ext)
    if not args.quiet:
        print_extremal(ext)
    reason = ext.reason if ext.reason.startswith(("converged", "not converged")) else (
        ("converged: " if ext.converged else "not converged: ") + ext.reason)
    print(reason if ext.converged else reason.replace("not converged", "NOT converged", 1))
    if args.json:
        ext.to_json(args.json)
    if args.plot:
        from ..plotting import plot_extremal

        plot_extremal(ext, flow, args.plot)
    return EXIT_OK if ext.converged else EXIT_NOT_CONVERGED
