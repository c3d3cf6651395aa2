"""Remark 4.2 of the paper: at I = 0.12, the bound b3 (|u3| <= b3) where u3-singular arcs set in.

One command, two independent estimates:

1. direct: Heun transcriptions (IPOPT, N = --grid) swept over b3, forward and backward (each
   warm-started from its neighbour) and from the generic cold starts at every value, the best t_f
   kept; the structure of u3 (singular arcs of at least 6 grid cells) bisected to --width between
   the last totally bang-bang and the first bang-singular value; both ends re-solved on 2N (a
   singular arc keeps its length, a grid artefact shrinks); the singular length extrapolated
   linearly to zero from the first singular values;
2. indirect: the bang-bang extremal at the smallest b3 shot from its transcription
   (`pmp_shoot.warmstart`), then followed upwards in b3 by `pmp_shoot.continuation` until the
   bang-bang branch ends (u3 switches born and piling up, chattering, an uncrossable degeneracy).

Writes OUT/sweep.jsonl (+ OUT/transcriptions/, resumable), OUT/start_extremal.json,
OUT/homotopy/path.jsonl (resumable), OUT/summary.json and OUT/u3_bound_transition.png.

    python scripts/transition_u3_bound.py [--out out/transition_u3_bound] [--grid 1000] [--resume]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from pmp_shoot.continuation import load_run, read_path, run_homotopy
from pmp_shoot.integrate import HamiltonianFlow
from pmp_shoot.models import get_model
from pmp_shoot.shooting import ShootingFunction
from pmp_shoot.transition import StructureSweep, artefact_verdict, finite, plot_sweep
from pmp_shoot.warmstart import shoot_from_transcription

PAPER = 0.107
VALUES = (0.08, 0.09, 0.1, 0.105, 0.11, 0.115, 0.12, 0.13, 0.14, 0.15, 0.17, 0.2)


def onset_extrapolation(best: list[dict]) -> dict | None:
    """Zero of the straight line through (b3, total u3-singular length) of the first three
    bang-singular values above the last totally bang-bang one."""
    pts = sorted((r["value"], r["singular_length"]) for r in best)
    last_bb = max((v for v, L in pts if L == 0.0), default=None)
    sing = [(v, L) for v, L in pts if L > 0 and (last_bb is None or v > last_bb)][:3]
    if len(sing) < 2:
        return None
    a, b = np.polyfit([v for v, _ in sing], [L for _, L in sing], 1)
    return {"onset": float(-b / a), "slope": float(a), "points": sing}


def indirect(sw: StructureSweep, out: Path, b0: float, b1: float, steps: int, resume: bool,
             inertia: float) -> dict:
    model = get_model("underwater_vehicle")
    rec, tr = sw.best(b0)
    sfile = out / "start_extremal.json"
    t0 = time.perf_counter()
    if resume and sfile.is_file():
        start = json.loads(sfile.read_text())
    else:
        ext = shoot_from_transcription(tr, model, nodes=10)
        start = ext.to_dict()
        sfile.write_text(json.dumps(start, indent=1) + "\n")
    shoot_s = time.perf_counter() - t0
    print(f"start extremal at b3 = {b0:g}: converged {start['converged']}, t_f = {start['tf']:.10f}, "
          f"|S| = {start['residual_norm']:.1e}, max|H-1| = {start['hamiltonian_drift']:.1e}, "
          f"|w(tf)-wf| = {start['terminal_error']:.1e}, {shoot_s:.1f} s")
    if not start["converged"]:
        return {"start": start, "status": "start not converged"}
    flow = HamiltonianFlow(model, {"I": inertia, "b3": b0})
    fr = np.array(start["extra"]["node_fractions"])
    shoot = ShootingFunction(flow, fr)
    z0 = np.concatenate([start["costate0"], [start["tf"]],
                         *[np.array(v) for v in start["extra"]["node_values"]]])
    hdir = out / "homotopy"
    if resume and read_path(hdir / "path.jsonl"):
        z0 = None
    run_homotopy(shoot, "b3", z0, b0, b1, hdir, steps=steps, resume=resume)
    recs, summ = load_run(hdir)
    changes = [c for r in recs for c in (r["continuation"].get("changes") or [])]
    u3 = [c for c in changes if "u3" in (c.get("controls") or []) and not c.get("transient")]
    res = {"start": {k: start[k] for k in ("tf", "costate0", "residual_norm", "hamiltonian_drift",
                                           "terminal_error", "switching_times")},
           "start_structure": recs[0]["continuation"]["structure"] if recs else None,
           "status": summ["status"] if summ else None, "reason": summ["reason"] if summ else None,
           "reached": recs[-1]["continuation"]["value"] if recs else None,
           "tf_reached": recs[-1]["tf"] if recs else None, "points": len(recs),
           "u3_changes": [{k: c[k] for k in ("value", "bracket", "kind", "description")} for c in u3],
           "other_changes": len(changes) - len(u3),
           "path": [(r["continuation"]["value"], r["tf"]) for r in recs]}
    print(f"indirect: {len(recs)} points, b3 {b0:g} -> {res['reached']:.6f}: {res['status']}: "
          f"{res['reason']}")
    for c in res["u3_changes"]:
        print(f"  b3 = {c['value']:.8f} {c['kind']}: {c['description']}")
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/transition_u3_bound")
    ap.add_argument("--inertia", type=float, default=0.12)
    ap.add_argument("--grid", type=int, default=1000)
    ap.add_argument("--controls", choices=("cell", "nodal"), default="cell")
    ap.add_argument("--values", default=",".join(f"{v:g}" for v in VALUES))
    ap.add_argument("--width", type=float, default=0.0025, help="bracket width of the bisection")
    ap.add_argument("--to", type=float, default=0.2, help="the continuation raises b3 up to this")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--no-homotopy", action="store_true")
    ap.add_argument("--resume", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    values = [float(v) for v in args.values.split(",")]
    t0 = time.perf_counter()
    sw = StructureSweep(get_model("underwater_vehicle"), "b3", {"I": args.inertia}, out,
                        grid=args.grid, controls=args.controls, min_cells=6, resume=args.resume)
    print(f"sweep of transcriptions in b3 at I = {args.inertia:g}, N = {args.grid} ({args.controls})")
    sw.sweep(values, cold=True)
    br = sw.bracket(values, args.width)
    checks = sw.grid_check([br["bang_bang_side"], br["singular_side"]]) if br else []
    for c in checks:
        c["verdict"] = artefact_verdict(c["coarse"], c["fine"])
    direct_s = time.perf_counter() - t0
    best_all = [sw.best(v)[0] for v in sorted({r["value"] for r in sw.records if r["grid"] == args.grid})
                if sw.best(v)]
    ext = onset_extrapolation(best_all)
    print("b3        t_f (best)     u3 structure")
    for r in best_all:
        kind = ("bang-bang" if r["bang_bang"] else
                f"{r['singular_arcs']} singular, length {r['singular_length']:.4f}")
        print(f"{r['value']:<9.5g} {r['tf']:.8f}  {r['sequences']['u3']:<16} {kind}  ({r['start']})")
    if br:
        print(f"direct: transition b3 in [{br['bracket'][0]:.5f}, {br['bracket'][1]:.5f}] "
              f"(N = {args.grid}); paper {PAPER}")
    for c in checks:
        li = c["fine"]["longest_interior"]
        print(f"  grid check b3 = {c['value']:.5f}: N = {c['fine']['grid']} t_f = {c['fine']['tf']:.8f}, "
              f"u3 singular arcs {c['fine']['singular_arcs']} (length {c['fine']['singular_length']:.4f}), "
              f"longest interior run {li['cells'] if li else 0} cells: {c['verdict']}")
    if ext:
        print(f"  singular length -> 0 (linear, {len(ext['points'])} points): b3 = {ext['onset']:.5f}")
    hom = None
    if not args.no_homotopy:
        hom = indirect(sw, out, values[0], args.to, args.steps, args.resume, args.inertia)
    summary = finite({
        "schema": "pmp_shoot.transition_u3_bound/1", "inertia": args.inertia, "grid": args.grid,
        "controls": args.controls, "paper_transition": PAPER,
        "small_bound": values[0], "small_bound_record": sw.best(values[0])[0],
        "direct": {"bracket": br["bracket"] if br else None, "estimate": br["estimate"] if br else None,
                   "within_0.005_of_paper": (abs(br["estimate"] - PAPER) <= 0.005) if br else None,
                   "bang_bang_side": br["bang_bang_record"] if br else None,
                   "singular_side": br["singular_record"] if br else None,
                   "grid_check": checks, "singular_length_extrapolation": ext,
                   "best": [{k: r[k] for k in ("value", "tf", "start", "bang_bang", "singular_arcs",
                                               "singular_length", "sequences")} for r in best_all],
                   "seconds": direct_s},
        "indirect": hom})
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    png = plot_sweep([r for r in sw.records if r["grid"] == args.grid], out / "u3_bound_transition.png",
                     param_label="b3 (|u3| <= b3)", bracket=br["bracket"] if br else None,
                     reference=PAPER, path_points=(hom or {}).get("path") or (),
                     title=f"I = {args.inertia:g}: structure against the u3 bound")
    print(f"summary: {out / 'summary.json'}; figure: {png}; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
