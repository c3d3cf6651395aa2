"""Bang-singular shooting at I = 0.12 with the structure of a regularized extremal (issue 5).

    python scripts/bangsingular_I012.py [--member FILE.jsonl] [--eps 1e-5] [--out results/bangsingular_I012]
        [--write-start]

Takes the regularized member at ``--eps`` (the last line of ``--member`` with that eps, or runs the
eps homotopy from the shipped eps = 1e-2 start down to it), reads off its arc sequence (five
u3-singular arcs at eps = 1e-5, the central one cut at the u1 / u2 switches it contains),
builds the bang-singular shooting function (u3 = u3_sing on singular arcs, junction conditions
phi3 = phi3' = phi3'' = phi3''' = 0 at every entry) and minimizes |S|^2.  Writes
``summary.json`` (equation / unknown counts, rank, residual floor by group, t_f against the
regularized limit 9.2545950935) and the start vector of the tests
(``data/underwater_I012_bangsingular_start.json`` with ``--write-start``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from pmp_shoot.bangsingular import from_regularized, solve_structure
from pmp_shoot.guess import shipped
from pmp_shoot.models import get_model
from pmp_shoot.regularization import (
    RegularizedFlow,
    continue_eps,
    default_nodes,
    eps_sequence,
    load_members,
    start_from,
)

TF_LIMIT = 9.2545950935        # regularized limit (results/singular_I012/summary.json)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--member", help="JSON lines of a regularization run (pmp-shoot solve --jsonl)")
    ap.add_argument("--eps", type=float, default=1e-5)
    ap.add_argument("--max-nfev", type=int, default=200)
    ap.add_argument("--out", default="results/bangsingular_I012")
    ap.add_argument("--write-start", action="store_true",
                    help="also write the tests' start file into data/")
    args = ap.parse_args(argv)
    model = get_model("underwater_vehicle")
    t0 = time.perf_counter()
    mem = None
    if args.member:
        cands = [m for m in load_members(args.member) if m.get("converged")
                 and abs(m["eps"] / args.eps - 1) < 1e-6]
        mem = cands[-1] if cands else None
    if mem is None:
        start = json.loads(shipped("underwater_I012_regularized.json").read_text())
        flow = RegularizedFlow(model, "u3", start["parameters"])
        sh, z = start_from(flow, start)
        steps = continue_eps(flow, z, sh.fractions, eps_sequence(0.01, args.eps), nodes_for=default_nodes,
                             log=lambda s: print(f"[{time.perf_counter() - t0:6.1f} s] {s}", file=sys.stderr))
        last = steps[-1]
        if not last.report.converged:
            print(f"regularization did not reach eps = {args.eps}: {last.report.reason}")
            return 1
        rs, rz = last.shoot, last.z
    else:
        flow = RegularizedFlow(model, "u3", mem.get("parameters", {"I": 0.12, "eps": mem["eps"]}))
        rs, rz = start_from(flow, mem)
    shoot, z0 = from_regularized(model, rs, rz, min_singular=0.05)
    print(f"structure: {shoot.K} arcs, {shoot.counts}", file=sys.stderr)
    res = solve_structure(shoot, z0, max_nfev=args.max_nfev)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = res.to_dict(shoot)
    doc.update({"eps_of_structure": float(rs.flow.eps), "tf_regularized": float(rz[model.n]),
                "tf_limit_regularized": TF_LIMIT, "tf_minus_limit": res.tf - TF_LIMIT,
                "initial_residual": float(np.linalg.norm(shoot(z0))),
                "initial_groups": shoot.groups(shoot(z0))})
    doc.pop("history", None)
    (out / "summary.json").write_text(json.dumps(doc, indent=1) + "\n")
    sing = [a for a in doc["arcs"] if a["kind"] == "singular"]
    print(f"{res.reason}")
    print(f"equations {res.equations}, unknowns {res.unknowns}, rank {res.rank}, "
          f"|S| floor {res.residual_norm:.3e}, |J^T S| {res.gradient_norm:.2e}, "
          f"smallest singular value {res.singular_values[-1]:.2e}")
    print("groups: " + ", ".join(f"{k} {v:.2e}" for k, v in res.groups.items()))
    print(f"t_f = {res.tf:.10f} (regularized limit {TF_LIMIT}, difference {res.tf - TF_LIMIT:+.2e}); "
          f"{len(sing)} singular (sub)arcs; {time.perf_counter() - t0:.1f} s")
    if args.write_start:
        lam0, times, ys = shoot.unpack(z0)
        start_doc = {"model": model.name, "parameters": {"I": 0.12},
                     "source": f"scripts/bangsingular_I012.py: structure and node values of the "
                               f"regularized member eps = {rs.flow.eps:.3g}",
                     "structure": doc["structure"], "costate0": list(map(float, lam0)),
                     "times": list(map(float, times)), "node_values": [list(map(float, y)) for y in ys[1:]]}
        path = Path(__file__).resolve().parents[1] / "data" / "underwater_I012_bangsingular_start.json"
        path.write_text(json.dumps(start_doc) + "\n")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
