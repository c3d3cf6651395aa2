"""The paper's Fig. 6: the bang-bang homotopy in the inertia I from I = 2 downwards, one command.

Runs ``pmp-shoot continue --param I --from 2 --to TO`` (THE continuation engine from the paper's
I = 2 costates, 5-segment multiple shooting, `pmp_shoot.paths`) into OUT (resumable), draws t_f and
the switching times against I (OUT/fig6_homotopy_inertia.png) and writes OUT/onset.json: where
and why the totally bang-bang branch ends -- the estimate of I*, the onset of u3-singular arcs
(the paper does not give it) -- with every structure change and its bracket.

    python scripts/homotopy_inertia.py [--to 0.12] [--steps 100] [--out out/homotopy_inertia] [--resume]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pmp_shoot.cli import main as cli
from pmp_shoot.io import write_json
from pmp_shoot.paths.store import points, read_path
from pmp_shoot.plots.paths import plot_path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--to", type=float, default=0.12)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--out", default="out/homotopy_inertia")
    ap.add_argument("--resume", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    code = cli(["continue", "--param", "I", "--from", "2", "--to", str(args.to), "--steps", str(args.steps),
                "--out", str(out), "--quiet"] + (["--resume"] if args.resume else []))
    if code not in (0, 1):
        return code
    lines = read_path(out / "path.jsonl")
    summary = json.loads((out / "summary.json").read_text())
    png = plot_path(lines, out / "fig6_homotopy_inertia.png",
                    title="Homotopy in $I$ ($|u_i| \\leq 1$): $t_f$ and switching times (dashed: structure changes)")
    last = points(lines)[-1]
    onset = {"param": "I", "branch_followed_down_to": last["value"], "tf_there": last["tf"],
             "structure_there": last.get("structure_label"), "end_status": summary["status"],
             "end_reason": summary["reason"], "events": summary["events"], "uncrossed": summary["uncrossed"],
             "bracket": [args.to, last["value"]] if not summary["completed"] else None}
    write_json(out / "onset.json", onset)
    print(f"figure: {png}")
    if onset["bracket"]:
        print(f"I* (onset of u3-singular arcs) in [{args.to:g}, {last['value']:.6f}]: the totally bang-bang branch "
              f"ends at I = {last['value']:.6f} ({summary['status']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
