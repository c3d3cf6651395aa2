"""The paper's Fig. 6 / Remark 4.2: I*, the inertia below which u3-singular arcs appear (|u_i| <= 1).

One command, two estimates (the paper gives no value):

1. direct (`pmp_shoot.direct.sweep`): Heun transcriptions (IPOPT, N = --grid) swept over I from 2
   down to 0.12, forward and backward (warm-started from the neighbour) and from the generic cold
   starts at every value, the best t_f kept; the structure of u3 (singular arcs of at least 6 grid
   cells) bisected to --width between the smallest totally bang-bang I and the largest
   bang-singular I; both ends re-solved on 2N (a singular arc keeps its length, a grid artefact
   shrinks);
2. indirect: the bang-bang extremal at the bang-bang end of the bracket shot from its
   transcription, then followed downwards in I until the bang-bang branch ends
   (scripts/_transition_common.py).

OUT is a run directory (run.json, sweep.jsonl, transcriptions.jsonl: --resume continues it,
--overwrite replaces it), with start_extremal.json, homotopy/path.jsonl, summary.json and
inertia_transition.png.

    python scripts/transition_inertia.py [--out out/transition_inertia] [--grid 1000] [--resume]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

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

VALUES = (2.0, 1.5, 1.0, 0.8, 0.6, 0.5, 0.4, 0.3, 0.25, 0.2, 0.15, 0.12)
FIGURE = "inertia_transition.png"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_sweep_arguments(ap, out="out/transition_inertia", values=VALUES, width=0.01, steps=40)
    args = ap.parse_args()
    out = Path(args.out)
    values = [float(v) for v in args.values.split(",")]
    t0 = time.perf_counter()
    sw = sweep_from_arguments(load_problem("underwater_vehicle"), "I", {"b3": 1.0}, args,
                              files=("summary.json", START_FILE, FIGURE))
    print(f"sweep of transcriptions in I (|u_i| <= 1), N = {args.grid} ({args.controls})")
    br, best, direct = direct_phase(sw, values, args.width)
    print_direct(sw, sorted(best, key=lambda r: -r["value"]), br, direct["grid_check"], "I")
    hom = None
    if br and not args.no_homotopy:
        hom = continue_from_transcription(sw, out, br["bang_bang_side"], min(values), args.steps, args.resume)
    summary = finite({"schema": "pmp_shoot.transition_inertia/2", "b3": 1.0, "grid": args.grid,
                      "controls": args.controls, "direct": direct, "indirect": hom})
    write_json(out / "summary.json", summary)
    png = plot_sweep([r for r in sw.records if r["grid"] == args.grid], out / FIGURE, param_label="$I$",
                     bracket=br["bracket"] if br else None, path_points=(hom or {}).get("path") or (),
                     title="$|u_i| \\leq 1$: structure against the inertia $I$ (Fig. 6)")
    print(f"summary: {out / 'summary.json'}; figure: {png}; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
