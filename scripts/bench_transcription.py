"""Benchmark of the Heun transcription (IPOPT via casadi) with mesh refinement, for any problem.

Runs the refinement sequence ``--grids`` (each grid warm-started from the previous one), prints
and appends one JSON line per grid to ``--out`` (t_f, cost, IPOPT status, iterations, wall times,
the structure found), and optionally saves the finest transcription with its grid arrays
(--save).  For comparison it solves the same Heun NLP on a small grid with scipy's SLSQP (plain
numpy residuals from the problem's own expressions, finite-difference Jacobians) in the same run
(--scipy-grid, 0 to skip; free-t_f problems with fixed boundary values only).

    python scripts/bench_transcription.py --inertia 0.12 --grids 100,1000,2000,5000,10000 \
        --out out/bench_transcription.jsonl --save data/transcription_I0.12_N10000.json
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from pmp_shoot.direct.detection import detect_structure
from pmp_shoot.direct.nlp import solve_grid
from pmp_shoot.direct.transcription import DEFAULTS, interpolate_guess, solve
from pmp_shoot.io import JsonlStore, write_json
from pmp_shoot.models import load_problem


def scipy_heun(problem, values, N: int, tf0: float, seed: int = 0) -> dict:
    """The same Heun NLP (cell controls, minimum time, fixed ends) solved by scipy's SLSQP."""
    import scipy.optimize
    import sympy as sp

    n, m = problem.n, problem.m
    subs = {s: float(values[str(s)]) for s in problem.parameters}
    us = [c.symbol for c in problem.controls]
    f = sp.lambdify([*problem.states, *us], [sp.sympify(e).subs(subs) for e in problem.dynamics], "numpy")
    data = problem.numeric(values)
    w0, wf, lo, hi = data.x0, data.xf, data.lo, data.hi

    def field(W, U):
        return np.array([np.broadcast_to(np.asarray(v, float), (len(W),)) for v in f(*W.T, *U.T)]).T

    def unpack(x):
        return x[0], np.vstack([w0, x[1:1 + n * (N - 1)].reshape(N - 1, n), wf]), x[1 + n * (N - 1):].reshape(N, m)

    def defects(x):
        tf, W, U = unpack(x)
        h = tf / N
        k1 = field(W[:-1], U)
        k2 = field(W[:-1] + h * k1, U)
        return (W[1:] - W[:-1] - h / 2 * (k1 + k2)).ravel()

    rng = np.random.default_rng(seed)
    s = np.linspace(0, 1, N + 1)[1:-1, None]
    x0 = np.concatenate([[tf0], ((1 - s) * w0 + s * wf).ravel(), (0.25 * rng.uniform(-1, 1, (N, m)) * hi).ravel()])
    bounds = [(1e-3, None)] + [(None, None)] * (n * (N - 1)) + [(lo[i], hi[i]) for _ in range(N) for i in range(m)]
    t0 = time.perf_counter()
    res = scipy.optimize.minimize(lambda x: x[0], x0, jac=lambda x: np.r_[1.0, np.zeros(x.size - 1)], method="SLSQP",
                                  bounds=bounds, constraints=[{"type": "eq", "fun": defects}],
                                  options={"maxiter": 300, "ftol": 1e-10})
    return {"solver": "scipy SLSQP", "grid": N, "tf": float(res.x[0]), "success": bool(res.success),
            "message": str(res.message), "iterations": int(res.nit), "seconds": time.perf_counter() - t0,
            "max_defect": float(np.max(np.abs(defects(res.x))))}


def kkt_timings(problem, values, N: int, controls: str, smoothing: float, repeat: int = 10) -> dict:
    """Seconds per evaluation of IPOPT's Hessian of the Lagrangian and constraint Jacobian on N
    cells, assembled cell by cell (`pmp_shoot.direct.kkt`) and by casadi's own derivatives of the
    same expressions, at one random point, best of ``repeat``; and their largest difference."""
    import casadi as ca

    from pmp_shoot.direct.heun import heun_functions
    from pmp_shoot.direct.nlp import heun_nlp

    nlp = heun_nlp(heun_functions(problem, values), problem.numeric(values), N, controls, smoothing)
    t0 = time.perf_counter()
    own_h, own_j = nlp.casadi_derivatives()
    setup_casadi = time.perf_counter() - t0
    t0 = time.perf_counter()
    cell_h, cell_j = nlp.hessian(), nlp.jacobian()
    setup_cells = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    x, lg = rng.normal(size=nlp.x.size1()), rng.normal(size=nlp.g.size1())

    def best(fn, *args) -> tuple[float, object]:
        times, out = [], None
        for _ in range(repeat):
            t = time.perf_counter()
            out = fn(*args)
            times.append(time.perf_counter() - t)
        return min(times), out

    th_c, H_c = best(cell_h, x, [], 0.7, lg)
    th_o, H_o = best(own_h, x, [], 0.7, lg)
    tj_c, (_, J_c) = best(cell_j, x, [])
    tj_o, (_, J_o) = best(own_j, x, [])
    return {"kind": "kkt", "grid": N, "hessian_cells_s": th_c, "hessian_casadi_s": th_o, "jacobian_cells_s": tj_c,
            "jacobian_casadi_s": tj_o, "setup_cells_s": setup_cells, "setup_casadi_s": setup_casadi,
            "hessian_max_difference": float(ca.mmax(ca.fabs(H_c - H_o))),
            "hessian_max_entry": float(ca.mmax(ca.fabs(H_o))),
            "jacobian_max_difference": float(ca.mmax(ca.fabs(J_c - J_o)))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="underwater_vehicle")
    ap.add_argument("--inertia", type=float, default=0.12, help="underwater vehicle: I")
    ap.add_argument("--u3-bound", type=float, default=1.0, help="underwater vehicle: b3")
    ap.add_argument("--grids", default="100,1000,2000,5000,10000")
    ap.add_argument("--starts", type=int, default=DEFAULTS["starts"])
    ap.add_argument("--smoothing", type=float, default=DEFAULTS["smoothing"])
    ap.add_argument("--max-iter", type=int, default=DEFAULTS["max_iter"])
    ap.add_argument("--out", default="out/bench_transcription.jsonl")
    ap.add_argument("--save", default=None, help="write the finest transcription (with arrays) here")
    ap.add_argument("--scipy-grid", type=int, default=40)
    ap.add_argument("--progress", type=int, default=25)
    ap.add_argument("--controls", choices=("cell", "nodal"), default=DEFAULTS["controls"])
    ap.add_argument("--derivatives", choices=("cells", "casadi", "both"), default="cells",
                    help="IPOPT's Hessian and Jacobian: assembled cell by cell, casadi's own, or both chains in turn "
                         "(the before/after of direct/kkt.py in one run)")
    ap.add_argument("--kkt-grid", type=int, default=0,
                    help="also time one evaluation of the Hessian and of the Jacobian, both ways, on this grid")
    a = ap.parse_args(argv)
    problem = load_problem(a.model)
    overrides = {"I": a.inertia, "b3": a.u3_bound} if problem.name == "underwater_vehicle" else {}
    values = problem.parameter_values(overrides)
    grids = [int(g) for g in a.grids.split(",")]
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    store = JsonlStore(out)
    machine = {"machine": platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version(),
               "date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg()[0]}

    def emit(rec: dict) -> None:
        rec = {**rec, **machine, "model": problem.name, "parameters": values, "smoothing": a.smoothing,
               "controls": a.controls}
        print(rec, flush=True)
        store.append(rec)

    if a.kkt_grid:
        emit(kkt_timings(problem, values, a.kkt_grid, a.controls, a.smoothing))
    for derivatives in (("casadi", "cells") if a.derivatives == "both" else (a.derivatives,)):
        chain_start = time.perf_counter()
        t0 = time.perf_counter()
        tr = solve(problem, values, grids=grids[:1], starts=a.starts, smoothing=a.smoothing, max_iter=a.max_iter,
                   progress=a.progress, verbose=True, controls=a.controls, derivatives=derivatives)
        wall = time.perf_counter() - t0
        for N in grids:
            if N != tr.grid:
                t0 = time.perf_counter()
                tr = solve_grid(problem, values, N, interpolate_guess(tr, N, controls=a.controls),
                                smoothing=a.smoothing, max_iter=a.max_iter, progress=a.progress, controls=a.controls,
                                derivatives=derivatives)
                wall = time.perf_counter() - t0
            st = detect_structure(tr) if tr.feasible else None
            emit({"solver": "ipopt", "derivatives": derivatives, "grid": N, "tf": tr.tf, "cost": tr.cost,
                  "status": tr.status, "iterations": tr.iterations, "ipopt_seconds": tr.seconds, "wall_seconds": wall,
                  "chain_seconds": time.perf_counter() - chain_start, "load_average_after": os.getloadavg()[0],
                  "structure": st.signature() if st else None,
                  "singular_arcs": {c.name: len(c.singular_arcs) for c in st.controls} if st else None,
                  "first_control_switches": st.controls[0].switching_times if st else None})
            if not tr.feasible:
                break
    if a.save and tr.feasible:
        st = detect_structure(tr)
        write_json(a.save, tr.to_dict(st.to_dict(), arrays=True, digits=9), indent=None)
        print(f"saved {a.save} ({Path(a.save).stat().st_size / 1e6:.2f} MB)", file=sys.stderr)
    if a.scipy_grid and problem.minimum_time and not (np.any(np.isnan(problem.numeric(values).xf))):
        emit(scipy_heun(problem, values, a.scipy_grid, tr.tf))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
