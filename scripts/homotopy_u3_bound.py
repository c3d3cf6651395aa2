"""Remark 4.2 of the paper: at I = 0.12, the bang-bang homotopy in the u3 bound b3, one command.

Starts from the shipped totally bang-bang extremal at I = 0.12, |u3| <= 0.08 (t_f 9.7413931252,
data/underwater_I012_b008_best.json) and raises b3 with ``pmp-shoot continue`` (THE continuation
engine, 20 segments, |S| <= 1e-9: at I = 0.12 the residual of 5 segments does not get below 1e-10)
into OUT (resumable).  The path keeps 5 u3 switches up to the central split, where the slope of
phi_3 at t_f/2 vanishes (a symmetric pitchfork the crossing does not pass): the engine predicts it
at b3 = 0.1049 (paper's transition value 0.107).  Draws t_f and the switching times against b3
(OUT/u3_bound_transition.png) and writes OUT/transition.json.

    python scripts/homotopy_u3_bound.py [--out out/homotopy_u3_bound] [--to 0.11] [--steps 12] [--resume]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pmp_shoot.cli import main as cli
from pmp_shoot.io import shipped, write_json
from pmp_shoot.paths.store import points, read_path
from pmp_shoot.plots.paths import plot_path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/homotopy_u3_bound")
    ap.add_argument("--to", type=float, default=0.11, help="raise b3 up to this value")
    ap.add_argument("--inertia", type=float, default=0.12)
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--resume", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    code = cli(["continue", "--param", "u3_bound", "--inertia", str(args.inertia), "--from", "0.08",
                "--to", str(args.to), "--steps", str(args.steps), "--nodes", str(args.nodes), "--tol", "1e-9",
                "--guess", str(shipped("underwater_I012_b008_best.json")), "--out", str(out), "--quiet"]
               + (["--resume"] if args.resume else []))
    if code not in (0, 1):
        return code
    lines = read_path(out / "path.jsonl")
    summary = json.loads((out / "summary.json").read_text())
    pts = points(lines)
    png = plot_path(lines, out / "u3_bound_transition.png",
                    title=f"$I$ = {args.inertia:g}: homotopy in the bound $b_3$ on $u_3$ (dashed: structure changes)")
    split = [u for u in summary["uncrossed"] if u.get("degeneracy") == "slope" and u.get("control") == "u3"]
    result = {"inertia": args.inertia, "small_bound": 0.08, "small_bound_tf": pts[0]["tf"],
              "small_bound_structure": pts[0].get("structure_label"), "bang_bang_followed_up_to": pts[-1]["value"],
              "u3_switches": pts[-1]["switch_counts"]["u3"], "central_split_predicted": split[-1]["value"] if split
              else None, "end_status": summary["status"], "end_reason": summary["reason"],
              "events": summary["events"], "paper_transition": 0.107, "points": len(pts)}
    write_json(out / "transition.json", result)
    print(f"figure: {png}")
    print(f"at I = {args.inertia:g}, |u3| <= 0.08: t_f = {result['small_bound_tf']:.10f}; the bang-bang branch "
          f"(5 u3 switches) followed up to b3 = {pts[-1]['value']:.6f}, central split predicted at "
          f"b3 = {result['central_split_predicted']}; paper: 0.107")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
