"""``pmp-shoot continue``: a homotopy in one model parameter, written as it goes, resumable."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from . import finite_float, parameter_overrides, positive_int


def add_parser(sub) -> None:
    p = sub.add_parser("continue", help="follow extremals along a parameter (homotopy)",
                       description="Continuation of extremals in one model parameter (e.g. the "
                                   "inertia I or the u3 bound b3), with structure changes detected "
                                   "and bracketed.  Every point is appended to DIR/path.jsonl as "
                                   "it is computed; --resume continues an interrupted run.")
    p.add_argument("--param", required=True, metavar="NAME",
                   help="the continuation parameter (a model parameter or alias: inertia, u3_bound, xf)")
    p.add_argument("--from", dest="start", required=True, type=finite_float, metavar="A",
                   help="start value (the start extremal is solved there)")
    p.add_argument("--to", dest="target", required=True, type=finite_float, metavar="B",
                   help="target value")
    p.add_argument("--steps", type=positive_int, default=50, metavar="N",
                   help="nominal number of steps: the largest step is |B - A|/N (default 50)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--resume", action="store_true", help="continue the run in DIR from its last point")
    p.add_argument("--plot", action="store_true", help="write DIR/homotopy.png (t_f, switching times)")
    p.add_argument("--model", default="underwater_vehicle", help="model name (default: %(default)s)")
    p.add_argument("--inertia", type=float, default=None, metavar="I", help="fixed inertia I")
    p.add_argument("--u3-bound", type=float, default=None, metavar="B", help="fixed bound |u3| <= B")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="any other fixed model parameter (repeatable)")
    p.add_argument("--guess", metavar="FILE",
                   help="JSON with costate0 and tf for the start (default: the shipped I = 2 guess)")
    p.add_argument("--nodes", type=positive_int, default=5, metavar="N",
                   help="multiple-shooting segments (default 5)")
    p.add_argument("--predictor", choices=("tangent", "secant"), default="tangent",
                   help="predictor (default: tangent, from the exact Jacobian)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..cli import EXIT_NOT_CONVERGED, EXIT_OK, InputError
    from ..continuation import ResumeError, load_run, plot_path, read_path, run_homotopy
    from ..guess import load_guess, shipped
    from ..integrate import HamiltonianFlow
    from ..models import get_model
    from ..shooting import ShootingFunction, solve

    model = get_model(args.model)
    name = model.canonical(args.param)
    if name not in model.parameter_names:
        raise InputError(f"model {model.name} has no parameter '{args.param}' "
                         f"(parameters: {', '.join(model.parameter_names)})")
    if args.start == args.target:
        raise InputError("--from and --to are equal: nothing to continue")
    overrides = {model.canonical(k): v for k, v in parameter_overrides(args, "set").items()}
    if name in overrides:
        raise InputError(f"'{args.param}' is the continuation parameter: do not also fix it")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    if args.guess:
        guess = load_guess(args.guess, model.n)
    elif model.name == "underwater_vehicle":
        guess = load_guess(shipped("underwater_I2_paper.json"), model.n)
    else:
        raise InputError(f"model {model.name} has no shipped guess: give --guess FILE")
    params = {model.canonical(k): v for k, v in guess.parameters.items()}
    params.update(overrides)
    params[name] = args.start
    model.parameter_values(params)                      # validates (ModelError: exit 2)
    model.parameter_values({**params, name: args.target})
    flow = HamiltonianFlow(model, params)
    shoot = ShootingFunction(flow, np.linspace(0.0, 1.0, args.nodes + 1))
    resuming = args.resume and bool(read_path(out / "path.jsonl"))
    z0 = None
    if not resuming:
        ext = solve(model, guess.costate0, guess.tf, flow=flow, nodes=args.nodes)
        if not ext.converged:
            print(f"start not converged at {name} = {args.start:g}: {ext.reason}")
            return EXIT_NOT_CONVERGED
        z0 = shoot.initial_vector(ext.costate0, ext.tf)
    try:
        res = run_homotopy(shoot, name, z0, args.start, args.target, out, steps=args.steps,
                           resume=args.resume, progress=not args.quiet, predictor=args.predictor)
    except ResumeError as exc:
        raise InputError(str(exc)) from None
    records, summary = load_run(out)
    for note in res.notes:
        print(f"note: {note}")
    changes = [c for r in records for c in (r["continuation"].get("changes") or [])]
    print(f"{len(records)} points in {out / 'path.jsonl'}; {len(changes)} structure change(s):")
    for c in changes:
        lo, hi = c["bracket"]
        flag = " (transient)" if c.get("transient") else ""
        print(f"  {name} = {c['value']:.10g}  [{lo:.10g}, {hi:.10g}]  {c['kind']}{flag}: "
              f"{c['description']}")
    if records:
        last = records[-1]
        tf = last["tf"]
        print(f"last point: {name} = {last['continuation']['value']:.10g}, t_f = "
              f"{tf:.10f}" + ("" if math.isfinite(tf) else "") + f", structure "
              f"{last['continuation']['structure']}")
    print(f"{res.status}: {res.reason} ({res.seconds:.1f} s)")
    if args.plot and records:
        png = plot_path(records, out / "homotopy.png",
                        title=f"{model.name}: homotopy in {name}", changes=changes)
        print(f"figure: {png}")
    return EXIT_OK if res.completed else EXIT_NOT_CONVERGED
