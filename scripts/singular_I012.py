"""The I = 0.12 bang-singular extremal by the regularization homotopy eps -> 0 (issue 5).

    python scripts/singular_I012.py [--eps-min 3.1e-8] [--out results/singular_I012] [--no-figures]

From the shipped eps = 1e-2 member (data/underwater_I012_regularized.json), the eps homotopy on THE
continuation engine (`pmp_shoot.singular.pipeline.solve_singular`, 4 members a decade) down to
--eps-min, every member appended to ``members.jsonl`` as soon as it is solved (a rerun resumes
from the last one); then ``summary.json`` (t_f(eps), the extrapolated limit and its error
estimate, the per-member conditions, singular arcs, GLC, u3 vs u3_sing), an independent
re-integration of two members by scipy (the equations lambdified from the sympy derivation, not
the numba kernels), and the figures fig5.png, fig5_five_arcs.png and junction.png.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.io import shipped, write_json
from pmp_shoot.models import load_problem
from pmp_shoot.problem import derive
from pmp_shoot.singular.eps_path import eps_continuation
from pmp_shoot.singular.pipeline import solve_singular
from pmp_shoot.singular.records import member_parameters, member_shooting, read_member

PAPER_TF = 9.254699


def scipy_check(problem, member: dict) -> dict:
    """A member re-integrated by scipy segment by segment from its nodes: the field lambdified
    from the sympy derivation, u1, u2 bang by the signs of their switching functions (events,
    restarted), u3 = v / sqrt(1 + v^2), v = phi3 / (2 eps); DOP853 at 1e-12.  The largest
    continuity defect and |w(t_f) - w_f| (an admissible control reaching w_f: t_f* <= t_f)."""
    d = derive(problem)
    vals = member_parameters(member)
    values = problem.parameter_values(vals)
    subs = {s: values[str(s)] for s in problem.parameters}
    y, u = sp.Matrix(d.y), sp.Matrix(d.u)
    F = sp.lambdify((y, u), sp.Matrix(d.field).xreplace(subs), "numpy")
    phi = sp.lambdify((y,), sp.Matrix(d.switching_functions).xreplace(subs), "numpy")
    eps = member["eps"]

    def rhs(_t, yy, sig):
        ph = np.ravel(phi(yy))
        v = ph[2] / (2 * eps)
        return np.ravel(F(yy, (float(sig[0]), float(sig[1]), v / np.sqrt(1 + v * v))))

    def segment(y0, T):
        sig = np.where(np.ravel(phi(y0))[:2] >= 0, 1.0, -1.0)
        t, yy = 0.0, np.asarray(y0, float)
        for _ in range(50):
            evs = []
            for i in (0, 1):
                def ev(_t, z, *_a, i=i, s0=sig[i]):
                    return float(np.ravel(phi(z))[i]) * s0
                ev.terminal, ev.direction = True, -1
                evs.append(ev)
            sol = solve_ivp(rhs, (t, T), yy, method="DOP853", rtol=1e-12, atol=1e-12, args=(sig,), events=evs)
            yy, t = sol.y[:, -1], sol.t[-1]
            if sol.status != 1:
                return yy
            for i in (0, 1):
                if len(sol.t_events[i]):
                    sig[i] = -sig[i]
        return yy

    fr, tf = np.asarray(member["node_fractions"]), member["tf"]
    ys = [np.r_[member["state0"], member["costate0"]]] + [np.asarray(v) for v in member["node_values"]]
    defect = 0.0
    for k in range(len(fr) - 1):
        end = segment(ys[k], (fr[k + 1] - fr[k]) * tf)
        if k + 1 < len(ys):
            defect = max(defect, float(np.max(np.abs(end - ys[k + 1]))))
    wf = problem.numeric(values).xf
    return {"eps": eps, "nodes": len(fr) - 1, "max_continuity_defect_scipy": defect,
            "terminal_error_scipy": float(np.linalg.norm(end[:problem.n] - wf))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--eps-min", type=float, default=3.1e-8)
    ap.add_argument("--out", default="results/singular_I012")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    problem = load_problem("underwater_vehicle")
    start = read_member(shipped("underwater_I012_regularized.json"), problem.n)
    flow = HamiltonianFlow(problem, member_parameters(start))
    shoot, z = member_shooting(flow, "u3", start)
    t0 = time.perf_counter()
    sol = solve_singular(flow, "u3", shoot, z, args.eps_min, continuation=eps_continuation(),
                         jsonl=out / "members.jsonl", reference_tf=PAPER_TF,
                         log=lambda s: print(f"[{time.perf_counter() - t0:7.1f} s] {s}", flush=True))
    members = sol.members
    summary = sol.to_dict()
    mid = min(members, key=lambda m: abs(np.log(m["eps"] / 1e-5)))
    summary["scipy_check"] = [scipy_check(problem, mid), scipy_check(problem, members[-1])]
    write_json(out / "summary.json", summary, indent=1)
    ex = sol.extrapolation
    print(f"limit t_f* = {ex['limit']:.10f} +- {ex['error_estimate']:.1e} (rate {ex['rate']}); paper {PAPER_TF}; "
          f"difference {ex['limit'] - PAPER_TF:.3e}")
    for c in summary["scipy_check"]:
        print(f"independent scipy re-integration at eps = {c['eps']:.2e}: node defects "
              f"{c['max_continuity_defect_scipy']:.1e}, |w(t_f) - wf| = {c['terminal_error_scipy']:.1e}")
    if not args.no_figures:
        from pmp_shoot.plots.singular import FIG5_PANELS, plot_junction, plot_member

        plot_member(problem, members[-1], out / "fig5.png", FIG5_PANELS)
        five = [m for m in members if len(m["singular_arcs"]) == 5]
        if five:
            plot_member(problem, five[-1], out / "fig5_five_arcs.png", FIG5_PANELS)
        pick = [min(members, key=lambda m, e=e: abs(np.log(m["eps"] / e))) for e in (1e-4, 1e-6, 1e-7)]
        arc = members[-1]["singular_arcs"][0]
        plot_junction(problem, pick + [members[-1]], arc["t0"] - 0.2, arc["t0"] + 0.12, out / "junction.png")
    return 0 if sol.converged else 1


if __name__ == "__main__":
    sys.exit(main())
