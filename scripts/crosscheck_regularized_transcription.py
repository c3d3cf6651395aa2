"""Direct-method cross-check of regularized members: the Heun transcription warm-started from each.

    python scripts/crosscheck_regularized_transcription.py
        [--members results/regularized_u3_bound/member_*.json] [--grid 4000] [--controls nodal]
        [--out results/regularized_u3_bound/transcription_crosscheck.jsonl]

For every kept member of `scripts/regularized_sweep.py` (its parameters, eps and shooting unknowns
are in the file) the regularized extremal is re-solved and sampled on the grid (states, controls, costates as
the multipliers of the Heun equations, switching functions as the bound multipliers); IPOPT then
solves the minimum-time Heun transcription (eps = 0, the true problem) on that grid from this
primal-dual point.  Reported per member, one JSON line each (appended as computed): the parameters, eps,
t_f of the member and of the transcription and their difference, the IPOPT status and time, the
u3 structure found by `pmp_shoot.structure.detect_structure` (singular arcs: at least six cells,
median distance to the nearer bound above 0.1 half-widths) -- count, intervals, mean u3 and, with
nodal or cell controls, rms |u3 - u3_sing(w, lambda)| in half-widths (b3)
on each arc's central half from the transcription's own states and costate estimates
(`detect_structure_checked`: small on a singular arc, O(1) on a discretized fast switching that
the depth test cannot tell from one) -- and
lambda(0) of the transcription's multipliers against the member's costate0 (max abs difference).

This is an independent method on the same question as the sweep's singular-piece test: does the
optimal control have u3-singular arcs at this parameter value?
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
import time
from pathlib import Path

import numpy as np

from pmp_shoot.models import get_model
from pmp_shoot.regularization import RegularizedFlow, sparse_newton, start_from
from pmp_shoot.structure import detect_structure_checked
from pmp_shoot.transcription import InitialGuess, solve_grid

SCHEMA = "pmp_shoot.regularized_transcription_crosscheck/1"


def member_guess(model, member: dict, grid: int, controls: str) -> tuple[float, np.ndarray, InitialGuess]:
    """The re-solved regularized member as a primal-dual initial point on the grid: states and
    controls sampled from it, multipliers mu_k = lambda(t_{k+1}) and switching-function values
    (the transcription's costate mapping, `pmp_shoot.transcription`).  Returns (t_f, lambda(0),
    guess)."""
    params = dict(member["parameters"])
    flow = RegularizedFlow(model, "u3", params)
    sh, z = start_from(flow, member)
    rep = sparse_newton(sh, z, tol=2e-9)
    if not rep.converged:
        raise RuntimeError(f"member at {params} does not re-solve: {rep.reason}")
    lam0, tf, _ = sh.unpack(rep.z)
    n = model.n
    t = np.linspace(0.0, tf, grid + 1)
    Y = sh.states_at(rep.z, t)
    at = t if controls == "nodal" else 0.5 * (t[:-1] + t[1:])
    Yu = Y if controls == "nodal" else sh.states_at(rep.z, at)
    U = np.array([sh.flow.controls(y) for y in Yu])
    phi = np.array([sh.flow.flow.switching(y) for y in Yu])
    guess = InitialGuess(float(tf), Y[:, :n].copy(), U, multipliers=Y[1:, n:2 * n].copy(),
                         switching=phi)
    return float(tf), np.asarray(lam0, float), guess


def crosscheck(model, path: Path, grid: int, controls: str, max_iter: int) -> dict:
    member = json.loads(path.read_text())
    params = model.parameter_values({k: v for k, v in member["parameters"].items() if k != "eps"})
    t0 = time.perf_counter()
    tf, lam0, guess = member_guess(model, member, grid, controls)
    tr = solve_grid(model, params, grid, guess, max_iter=max_iter, controls=controls)
    st = detect_structure_checked(tr)
    u3 = st["u3"]
    return {"schema": SCHEMA, "member": path.name, "parameters": params,
            "eps": member["parameters"].get("eps", member.get("eps")), "grid": grid,
            "controls": controls, "status": tr.status, "feasible": bool(tr.feasible),
            "tf_member": tf, "tf_transcription": float(tr.tf),
            "tf_transcription_minus_member": float(tr.tf) - tf,
            "u3_sequence": u3.sequence, "u3_switches": len(u3.switching_times),
            "u3_singular_count": len(u3.singular_arcs),
            "u3_singular": [[a.t0, a.t1, a.value] for a in u3.singular_arcs],
            "u3_singular_using_rms": [a.feedback_rms for a in u3.singular_arcs],
            "u3_verified_singular_count": len(u3.verified_singular_arcs),
            "costate0_transcription": [float(v) for v in tr.costate0],
            "costate0_max_abs_difference": float(np.max(np.abs(np.asarray(tr.costate0) - lam0))),
            "seconds": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", nargs="+",
                    default=sorted(glob.glob("results/regularized_u3_bound/member_eps*.json")))
    ap.add_argument("--grid", type=int, default=4000)
    ap.add_argument("--controls", choices=("cell", "nodal"), default="nodal")
    ap.add_argument("--max-iter", type=int, default=1500)
    ap.add_argument("--out", default="results/regularized_u3_bound/transcription_crosscheck.jsonl")
    a = ap.parse_args(argv)
    if a.grid < 10 or not a.members:
        print("error: --grid must be >= 10 and at least one member file is needed", file=sys.stderr)
        return 2
    model = get_model("underwater_vehicle")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    status = 0
    for f in a.members:
        try:
            row = crosscheck(model, Path(f), a.grid, a.controls, a.max_iter)
        except (RuntimeError, OSError, KeyError, json.JSONDecodeError) as exc:
            print(f"{f}: {exc}", file=sys.stderr)
            status = 1
            continue
        with open(out, "a") as fh:
            fh.write(json.dumps(row) + "\n")
        p = ", ".join(f"{k} = {row['parameters'][k]:g}" for k in ("I", "b3"))
        print(f"{p} (eps {row['eps']:.0e}): member t_f {row['tf_member']:.8f}, transcription "
              f"N = {a.grid} {row['tf_transcription']:.8f} ({row['status']}), u3 {row['u3_sequence']} "
              f"({row['u3_singular_count']} singular: "
              f"{[[round(x, 4) for x in s] for s in row['u3_singular']]}, rms|u3 - u3_sing| / b3 "
              f"{[round(x, 3) for x in row['u3_singular_using_rms']]}), "
              f"|lambda(0) diff| {row['costate0_max_abs_difference']:.2e}, {row['seconds']:.1f} s",
              flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
