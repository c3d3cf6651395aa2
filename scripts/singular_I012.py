"""The I = 0.12 bang-singular extremal by the regularization homotopy eps -> 0 (issue 5).

    python scripts/singular_I012.py [--eps-min 1e-8] [--out results/singular_I012]

Starts from the shipped eps = 1e-2 regularized extremal (data/underwater_I012_regularized.json),
continues eps down to --eps-min (4 members a decade), writes every member as a JSON line as soon as
it is solved (``members.jsonl``; a rerun resumes from the last converged member), then the
summary (``summary.json``: t_f(eps), the extrapolated limit and its error estimate, per-member
conditions, singular arcs, GLC, u3 vs u3_sing), an independent admissibility check of the final
control (states only, scipy solve_ivp), and the figures fig5.png and junction.png.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from pmp_shoot.guess import shipped
from pmp_shoot.models import get_model
from pmp_shoot.regularization import (
    RegularizedFlow,
    continue_eps,
    default_nodes,
    eps_sequence,
    load_members,
    start_from,
    summarize,
)

PAPER_TF = 9.254699


def scipy_check(model, member) -> dict:
    """Independent re-integration of a member by scipy: the state-costate field lambdified with
    numpy from the sympy derivation (not the numba kernels), u1, u2 = bang by the sign of their
    switching functions (switches as solve_ivp events, restarted), u3 the regularized law;
    each shooting segment from its node (DOP853, rtol = atol = 1e-12).  Returns the largest
    continuity defect at the nodes and |w(t_f) - wf| (an admissible control that reaches wf
    from w0 bounds t_f* <= t_f)."""
    import sympy as sp
    from scipy.integrate import solve_ivp

    from pmp_shoot.hamiltonian import derive

    fl = RegularizedFlow(model, "u3", member["parameters"])
    sysm = derive(model)
    vals = fl.flow.values
    subs = {s: vals[str(s)] for s in model.parameters}
    y = sp.Matrix(sysm.y)
    F = sp.lambdify((y, sp.Matrix(sysm.u)), sp.Matrix(sysm.field).xreplace(subs), "numpy")
    phi = sp.lambdify((y,), sp.Matrix(sysm.switching_functions).xreplace(subs), "numpy")
    eps = member["eps"]

    def rhs(_t, yy, sig):
        ph = np.ravel(phi(yy))
        sv = ph[2] / (2 * eps)
        u = (float(sig[0]), float(sig[1]), sv / np.sqrt(1 + sv * sv))
        return np.ravel(F(yy, u))

    def segment(y0, T):
        sig = np.where(np.ravel(phi(y0))[:2] >= 0, 1.0, -1.0)
        t, yy = 0.0, np.asarray(y0, float)
        for _ in range(50):
            evs = []
            for i in (0, 1):
                def ev(_t, z, *_args, i=i, s0=sig[i]):
                    return float(np.ravel(phi(z))[i]) * s0
                ev.terminal, ev.direction = True, -1
                evs.append(ev)
            sol = solve_ivp(rhs, (t, T), yy, method="DOP853", rtol=1e-12, atol=1e-12, args=(sig,),
                            events=evs)
            yy, t = sol.y[:, -1], sol.t[-1]
            if sol.status != 1:
                return yy
            hit = [i for i in (0, 1) if len(sol.t_events[i])]
            for i in hit:
                sig[i] = -sig[i]
        return yy

    sh, z = start_from(fl, member)
    _, tf, ys = sh.unpack(z)
    defect = 0.0
    for k in range(sh.nodes):
        T = (sh.fractions[k + 1] - sh.fractions[k]) * tf
        end = segment(ys[k], T)
        if k < sh.nodes - 1:
            defect = max(defect, float(np.max(np.abs(end - ys[k + 1]))))
    return {"eps": eps, "nodes": sh.nodes, "max_continuity_defect_scipy": defect,
            "terminal_error_scipy": float(np.linalg.norm(end[:6] - fl.wf))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--eps-min", type=float, default=1e-8)
    ap.add_argument("--out", default="results/singular_I012")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jsonl = out / "members.jsonl"
    model = get_model("underwater_vehicle")
    start = json.loads(shipped("underwater_I012_regularized.json").read_text())
    params = {"I": start["parameters"]["I"], "eps": start["parameters"]["eps"]}
    flow = RegularizedFlow(model, "u3", params)
    done = [m for m in load_members(jsonl) if m.get("converged")]
    eps_all = eps_sequence(start["parameters"]["eps"], args.eps_min)
    if done:
        last = done[-1]
        todo = [e for e in eps_all if e < last["eps"] * (1 - 1e-9)]
        sh, z = start_from(flow, last)
        print(f"resuming from eps = {last['eps']:.3g} ({len(done)} members in {jsonl})", flush=True)
    else:
        todo = eps_all
        sh, z = start_from(flow, start)
    t0 = time.perf_counter()
    if todo:
        continue_eps(flow, z, sh.fractions, todo, nodes_for=default_nodes, jsonl=jsonl,
                     log=lambda s: print(f"[{time.perf_counter() - t0:7.1f} s] {s}", flush=True))
    members = [m for m in load_members(jsonl) if m.get("converged")]
    summary = summarize(members, PAPER_TF)
    final = members[-1]
    summary["final_member"] = {k: final[k] for k in ("eps", "tf", "costate0", "singular_arcs",
                                                      "switching_times", "singular_checks",
                                                      "chattering", "regularization")}
    mid = min(members, key=lambda m: abs(np.log(m["eps"] / 1e-5)))
    summary["scipy_check"] = [scipy_check(model, mid), scipy_check(model, final)]
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    ex = summary["extrapolation"]
    print(f"limit t_f* = {ex['limit']:.10f} +- {ex['error_estimate']:.1e} (rate {ex['rate']}); "
          f"paper {PAPER_TF}; difference {summary['limit_minus_paper']:.3e}")
    for c in summary["scipy_check"]:
        print(f"independent scipy re-integration at eps = {c['eps']:.2e}: node defects "
              f"{c['max_continuity_defect_scipy']:.1e}, |w(t_f) - wf| = {c['terminal_error_scipy']:.1e}")
    if not args.no_figures:
        from pmp_shoot.singular_plots import plot_fig5, plot_junction

        plot_fig5(model, final, out / "fig5.png")
        five = [m for m in members if len(m["singular_arcs"]) == 5]
        if five:
            plot_fig5(model, five[-1], out / "fig5_five_arcs.png")
        pick = [min(members, key=lambda m, e=e: abs(np.log(m["eps"] / e))) for e in (1e-4, 1e-6, 1e-7)]
        pick.append(final)
        arc = final["singular_arcs"][0]
        plot_junction(model, pick, arc["t0"] - 0.2, arc["t0"] + 0.12, out / "junction.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
