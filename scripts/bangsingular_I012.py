"""Bang-singular shooting at I = 0.12 with the structure of a regularized member (issue 5).

    python scripts/bangsingular_I012.py [--member FILE.jsonl] [--eps 1e-5] [--out results/bangsingular_I012]
        [--write-start]

Takes the regularized member at ``--eps`` (the last line of ``--member`` with that eps, or the eps
homotopy from the shipped eps = 1e-2 start down to it on THE engine), reads off THE Structure of
its controls (`pmp_shoot.singular.members.member_structure`: five u3-singular arcs at eps = 1e-5,
the central one cut at the u1 / u2 switches it contains), builds the bang-singular shooting
function (u3 = u3_sing on singular arcs, phi3 = phi3' = phi3'' = phi3''' = 0 at every entry) and
minimizes |S|^2 by THE Newton.  Writes ``summary.json`` (counts, rank, the residual floor by group,
``stationarity`` = |J^T S| / (|S| |J|_2) (small at a stationary floor), the ``shortest_arc`` (an arc
that the least squares shrinks to zero: two switches that want to cross), t_f against the
regularized limit 9.2545950935) and, with ``--write-start``, the tests' start file
``data/underwater_I012_bangsingular_start.json``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.io import shipped, write_json
from pmp_shoot.models import load_problem
from pmp_shoot.shooting.arcspec import specs_from_structure
from pmp_shoot.singular.bangsingular import BangSingularShooting, solve_structure
from pmp_shoot.singular.eps_path import eps_continuation
from pmp_shoot.singular.members import member_structure
from pmp_shoot.singular.pipeline import solve_singular
from pmp_shoot.singular.records import load_members, member_parameters, member_shooting, read_member

TF_LIMIT = 9.2545950935        # the regularized limit (pmp-shoot solve --inertia 0.12 --singular u3 --eps-min 3.1e-8)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--member", help="JSON lines of a regularization run (pmp-shoot solve --singular u3 --jsonl)")
    ap.add_argument("--eps", type=float, default=1e-5)
    ap.add_argument("--max-nfev", type=int, default=200)
    ap.add_argument("--out", default="results/bangsingular_I012")
    ap.add_argument("--write-start", action="store_true", help="also write the tests' start file into data/")
    args = ap.parse_args(argv)
    problem = load_problem("underwater_vehicle")
    t0 = time.perf_counter()
    start = read_member(shipped("underwater_I012_regularized.json"), problem.n)
    flow = HamiltonianFlow(problem, member_parameters(start))
    mem = None
    if args.member:
        cands = [m for m in load_members(args.member) if m.get("converged") and abs(m["eps"] / args.eps - 1) < 1e-6]
        mem = cands[-1] if cands else None
    if mem is None:
        sh, z = member_shooting(flow, "u3", start)
        sol = solve_singular(flow, "u3", sh, z, args.eps * (1 - 1e-9), continuation=eps_continuation(),
                             log=lambda s: print(f"[{time.perf_counter() - t0:6.1f} s] {s}", file=sys.stderr))
        if not sol.converged:
            print(f"the regularization did not reach eps = {args.eps}: {sol.reason}")
            return 1
        mem = sol.members[-1]
    rs, rz = member_shooting(flow, "u3", mem)
    st = member_structure(rs, rz)
    specs, times = specs_from_structure(st, rs.control, flow.law_kinds)
    shoot = BangSingularShooting(flow, specs)
    y0 = rs.initial_point(rz)
    z0 = shoot.guess_from_states(y0[problem.n:], times, lambda ts: rs.states_at(rz, ts))
    print(f"structure: {shoot.K} arcs, {shoot.counts}", file=sys.stderr)
    res = solve_structure(shoot, z0, max_nfev=args.max_nfev)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = res.to_dict(shoot)
    r0 = shoot(z0)
    durations = np.diff(np.concatenate([[0.0], shoot.times(res.z)]))
    k_min = int(np.argmin(durations))
    doc.update({"stationarity": res.gradient_norm / max(res.residual_norm * res.singular_values[0], 1e-300),
                "shortest_arc": {"arc": k_min + 1, "duration": float(durations[k_min]),
                                 "controls": dict(zip(shoot.names, shoot.arcs[k_min].kinds))},
                "eps_of_structure": float(rs.eps), "tf_regularized": float(rs.tf(rz)), "tf_limit_regularized": TF_LIMIT,
                "tf_minus_limit": res.tf - TF_LIMIT, "initial_residual": float(np.linalg.norm(r0)),
                "initial_groups": shoot.groups(r0)})
    doc.pop("history", None)
    write_json(out / "summary.json", doc, indent=1)
    sing = [a for a in doc["arcs"] if a["kind"] == "singular"]
    print(res.reason)
    print(f"equations {res.equations}, unknowns {res.unknowns}, rank {res.rank}, |S| floor {res.residual_norm:.3e}, "
          f"|J^T S| {res.gradient_norm:.2e} (/ |S| |J| = {doc['stationarity']:.1e}), smallest singular value "
          f"{res.singular_values[-1]:.2e}; shortest arc {k_min + 1}: {durations[k_min]:.1e}")
    print("groups: " + ", ".join(f"{k} {v:.2e}" for k, v in res.groups.items()))
    print(f"t_f = {res.tf:.10f} (regularized limit {TF_LIMIT}, difference {res.tf - TF_LIMIT:+.2e}); "
          f"{len(sing)} singular (sub)arcs; {time.perf_counter() - t0:.1f} s")
    if args.write_start:
        start_doc = {"model": problem.name, "parameters": {"I": 0.12},
                     "source": f"scripts/bangsingular_I012.py: structure and node values of the regularized member "
                               f"eps = {rs.eps:.3g}",
                     "structure": doc["structure"], "costate0": [float(v) for v in y0[problem.n:]],
                     "times": [float(t) for t in shoot.times(z0)],
                     "node_values": [[float(x) for x in y] for y in shoot.node_values(z0)]}
        path = Path(__file__).resolve().parents[1] / "data" / "underwater_I012_bangsingular_start.json"
        write_json(path, start_doc, indent=None)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
