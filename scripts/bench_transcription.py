"""Benchmark of the Heun transcription (IPOPT via casadi) with mesh refinement.

Runs the refinement sequence ``--grids`` (each grid warm-started from the previous one), prints
and appends one JSON line per grid to ``--out`` (t_f, IPOPT status, iterations, wall times, the
structure found), and optionally saves the finest transcription with its grid arrays (--save).
For comparison it solves the same Heun NLP on a small grid with scipy's SLSQP (plain numpy
residuals, finite-difference Jacobians) in the same run (--scipy-grid, 0 to skip).

    python scripts/bench_transcription.py --inertia 0.12 --grids 100,1000,2000,5000,10000 \
        --smoothing 1e-5 --out out/bench_transcription.jsonl --save data/transcription_I0.12_N10000.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from pmp_shoot.models import get_model
from pmp_shoot.structure import detect_structure
from pmp_shoot.transcription import interpolate_guess, solve, solve_grid, to_dict


def scipy_heun(model, values, N: int, tf0: float, seed: int = 0) -> dict:
    """The same Heun NLP solved by scipy.optimize.minimize(method="SLSQP")."""
    import scipy.optimize
    import sympy as sp

    n, m = model.n, model.m
    us = sp.symbols(f"_u0:{m}")
    subs = {s: float(values[str(s)]) for s in model.parameters}
    F = [(sp.sympify(model.drift[k]) + sum(sp.sympify(model.control_fields[i][k]) * us[i]
                                           for i in range(m))).subs(subs) for k in range(n)]
    f = sp.lambdify([*model.states, *us], F, "numpy")
    w0, wf = (np.array(v) for v in model.boundary_states(values))
    lo, hi = (np.array(v) for v in model.bounds(values))

    def field(W, U):
        return np.array(f(*W.T, *U.T), dtype=float).reshape(n, -1).T

    def unpack(x):
        tf = x[0]
        W = np.vstack([w0, x[1:1 + n * (N - 1)].reshape(N - 1, n), wf])
        U = x[1 + n * (N - 1):].reshape(N, m)
        return tf, W, U

    def defects(x):
        tf, W, U = unpack(x)
        h = tf / N
        k1 = field(W[:-1], U)
        k2 = field(W[:-1] + h * k1, U)
        return (W[1:] - W[:-1] - h / 2 * (k1 + k2)).ravel()

    rng = np.random.default_rng(seed)
    s = np.linspace(0, 1, N + 1)[1:-1, None]
    x0 = np.concatenate([[tf0], ((1 - s) * w0 + s * wf).ravel(),
                         (0.25 * rng.uniform(-1, 1, (N, m)) * hi).ravel()])
    bounds = [(1e-3, None)] + [(None, None)] * (n * (N - 1)) + [(lo[i], hi[i]) for _ in range(N)
                                                                 for i in range(m)]
    t0 = time.perf_counter()
    res = scipy.optimize.minimize(lambda x: x[0], x0, jac=lambda x: np.r_[1.0, np.zeros(x.size - 1)],
                                  method="SLSQP", bounds=bounds,
                                  constraints=[{"type": "eq", "fun": defects}],
                                  options={"maxiter": 300, "ftol": 1e-10})
    return {"solver": "scipy SLSQP", "grid": N, "tf": float(res.x[0]), "success": bool(res.success),
            "message": str(res.message), "iterations": int(res.nit),
            "seconds": time.perf_counter() - t0,
            "max_defect": float(np.max(np.abs(defects(res.x))))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inertia", type=float, default=0.12)
    ap.add_argument("--u3-bound", type=float, default=1.0)
    ap.add_argument("--grids", default="100,1000,2000,5000,10000")
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--smoothing", type=float, default=0.0)
    ap.add_argument("--max-iter", type=int, default=3000)
    ap.add_argument("--out", default="out/bench_transcription.jsonl")
    ap.add_argument("--save", default=None, help="write the finest transcription (with arrays) here")
    ap.add_argument("--scipy-grid", type=int, default=40)
    ap.add_argument("--progress", type=int, default=25)
    ap.add_argument("--controls", choices=("cell", "nodal"), default="cell",
                    help="Heun's controls: per cell (default) or at the grid points")
    a = ap.parse_args(argv)
    model = get_model("underwater_vehicle")
    values = model.parameter_values({"I": a.inertia, "b3": a.u3_bound})
    grids = [int(g) for g in a.grids.split(",")]
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    machine = {"machine": platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version(),
               "date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg()[0]}

    def emit(rec: dict) -> None:
        rec = {**rec, **machine, "I": a.inertia, "b3": a.u3_bound, "smoothing": a.smoothing,
               "controls": a.controls}
        print(json.dumps(rec), flush=True)
        with out.open("a") as fh:
            fh.write(json.dumps(rec) + "\n")

    tr = solve(model, values, grids=grids[:1], starts=a.starts, smoothing=a.smoothing,
               max_iter=a.max_iter, progress=a.progress, verbose=True, controls=a.controls)
    for N in grids:
        if N != tr.grid:
            t0 = time.perf_counter()
            tr = solve_grid(model, values, N, interpolate_guess(tr, N, controls=a.controls),
                            smoothing=a.smoothing, max_iter=a.max_iter, progress=a.progress,
                            controls=a.controls)
            wall = time.perf_counter() - t0
        else:
            wall = sum(h.get("total_seconds", h["seconds"]) for h in tr.history)
        st = detect_structure(tr) if tr.feasible else None
        emit({"solver": "ipopt", "grid": N, "tf": tr.tf, "status": tr.status,
              "iterations": tr.iterations, "ipopt_seconds": tr.seconds, "wall_seconds": wall,
              "load_average_after": os.getloadavg()[0],
              "structure": {c.name: c.sequence for c in st.controls} if st else None,
              "singular_arcs": {c.name: len(c.singular_arcs) for c in st.controls} if st else None,
              "u1_switches": st.controls[0].switching_times if st else None})
        if not tr.feasible:
            break
    if a.save and tr.feasible:
        st = detect_structure(tr)
        d = to_dict(tr, st.to_dict(), arrays=True, digits=9)
        Path(a.save).write_text(json.dumps(d, separators=(",", ":")) + "\n")
        print(f"saved {a.save} ({Path(a.save).stat().st_size / 1e6:.2f} MB)", file=sys.stderr)
    if a.scipy_grid:
        emit(scipy_heun(model, values, a.scipy_grid, tr.tf))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
