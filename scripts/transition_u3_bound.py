"""Remark 4.2 of the paper: at I = 0.12, the bound b3 (|u3| <= b3) where u3-singular arcs set in.

One command, two independent estimates:

1. direct (`pmp_shoot.direct.sweep`): Heun transcriptions (IPOPT, N = --grid) swept over b3,
   forward and backward (each warm-started from its neighbour) and from the generic cold starts at
   every value, the best t_f kept; the structure of u3 (singular arcs of at least 6 grid cells)
   bisected to --width between the last totally bang-bang and the first bang-singular value; both
   ends re-solved on 2N; the singular length extrapolated linearly to zero from the first
   singular values;
2. indirect: the bang-bang extremal at the smallest b3 shot from its transcription, then followed
   upwards in b3 until the bang-bang branch ends (scripts/_transition_common.py).

OUT is a run directory (run.json, sweep.jsonl, transcriptions.jsonl: --resume continues it,
--overwrite replaces it), with start_extremal.json, homotopy/path.jsonl, summary.json and
u3_bound_transition.png.

    python scripts/transition_u3_bound.py [--out out/transition_u3_bound] [--grid 1000] [--resume]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _transition_common import (
    START_FILE,
    add_sweep_arguments,
    continue_from_transcription,
    print_direct,
    sweep_from_arguments,
)

from pmp_shoot.direct.sweep import direct_phase, finite
from pmp_shoot.io import write_json
from pmp_shoot.models import load_problem
from pmp_shoot.plots.transcription import plot_sweep

PAPER = 0.107
VALUES = (0.08, 0.09, 0.1, 0.105, 0.11, 0.115, 0.12, 0.13, 0.14, 0.15, 0.17, 0.2)
FIGURE = "u3_bound_transition.png"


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_sweep_arguments(ap, out="out/transition_u3_bound", values=VALUES, width=0.0025, steps=60)
    ap.add_argument("--inertia", type=float, default=0.12)
    ap.add_argument("--to", type=float, default=0.2, help="the continuation raises b3 up to this")
    args = ap.parse_args()
    out = Path(args.out)
    values = [float(v) for v in args.values.split(",")]
    t0 = time.perf_counter()
    sw = sweep_from_arguments(load_problem("underwater_vehicle"), "b3", {"I": args.inertia}, args,
                              files=("summary.json", START_FILE, FIGURE))
    print(f"sweep of transcriptions in b3 at I = {args.inertia:g}, N = {args.grid} ({args.controls})")
    br, best_all, direct = direct_phase(sw, values, args.width)
    print_direct(sw, best_all, br, direct["grid_check"], "b3", paper=PAPER)
    ext = onset_extrapolation(best_all)
    if ext:
        print(f"  singular length -> 0 (linear, {len(ext['points'])} points): b3 = {ext['onset']:.5f}")
    direct["within_0.005_of_paper"] = (abs(br["estimate"] - PAPER) <= 0.005) if br else None
    direct["singular_length_extrapolation"] = ext
    hom = None
    if not args.no_homotopy:
        hom = continue_from_transcription(sw, out, values[0], args.to, args.steps, args.resume)
    summary = finite({"schema": "pmp_shoot.transition_u3_bound/2", "inertia": args.inertia, "grid": args.grid,
                      "controls": args.controls, "paper_transition": PAPER, "small_bound": values[0],
                      "small_bound_record": sw.best(values[0])[0], "direct": direct, "indirect": hom})
    write_json(out / "summary.json", summary)
    png = plot_sweep([r for r in sw.records if r["grid"] == args.grid], out / FIGURE,
                     param_label="$b_3$ ($|u_3| \\leq b_3$)",
                     bracket=br["bracket"] if br else None, reference=PAPER,
                     path_points=(hom or {}).get("path") or (), title=f"$I$ = {args.inertia:g}: structure against "
                                                                       "the bound $b_3$ on $u_3$")
    print(f"summary: {out / 'summary.json'}; figure: {png}; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
