"""Benchmark: a 100-step homotopy in I on a bang-bang branch (I = 2 -> 1.6, no structure change),
pmp_shoot.continuation against a plain SciPy implementation in the same run.

pmp_shoot: `Homotopy.follow` on 5-segment multiple shooting (compiled DOP853 flow with switch
events and variational equations), tangent predictor (exact Jacobian, dS/dI by a central
difference), Newton corrector, every point measured (structure, monitors, |H - 1|) and kept as an
Extremal.  Timed after compilation (a warm-up run first).

Plain SciPy: the same homotopy with the costate equations lambdified by sympy, integrated by
scipy.integrate.solve_ivp (DOP853, rtol = atol = 1e-12) with the switching functions as terminal
events (restart and flip the control at each), simple shooting on (lambda(0), t_f) solved by
scipy.optimize.root (MINPACK hybrd, finite-difference Jacobian) from the secant predictor.  It is
slow, so only the first ``--scipy-steps`` steps are run and its time per step is compared; its t_f
at those steps cross-checks ours.

    python scripts/bench_continuation.py [--steps 100] [--scipy-steps 5]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import scipy.integrate
import scipy.optimize
import sympy as sp

from pmp_shoot.continuation import Homotopy
from pmp_shoot.guess import load_guess, shipped
from pmp_shoot.hamiltonian import derive
from pmp_shoot.integrate import HamiltonianFlow
from pmp_shoot.models import get_model
from pmp_shoot.shooting import ShootingFunction, solve


class PlainScipyShooting:
    """Simple shooting S(lambda0, t_f) with solve_ivp and terminal switch events."""

    def __init__(self, model, values):
        system = derive(model)
        subs = {sp.Symbol(k, real=True): v for k, v in values.items()}
        y, u = list(system.y), list(system.u)
        self.F = sp.lambdify((y, u), [sp.sympify(e).subs(subs) for e in system.field], "numpy")
        self.phi = sp.lambdify((y,), [sp.sympify(e).subs(subs) for e in system.switching_functions],
                               "numpy")
        self.H = sp.lambdify((y, u), sp.sympify(system.hamiltonian).subs(subs), "numpy")
        w0, wf = model.boundary_states(values)
        lo, hi = model.bounds(values)
        self.w0, self.wf = np.array(w0, float), np.array(wf, float)
        self.lo, self.hi = np.array(lo, float), np.array(hi, float)
        self.n, self.m = model.n, model.m

    def controls(self, sigma):
        return np.where(np.asarray(sigma) > 0, self.hi, self.lo)

    def endpoint(self, lam0, tf):
        y = np.concatenate([self.w0, lam0])
        sigma = np.where(np.array(self.phi(y)) >= 0, 1, -1)
        t = 0.0
        for _ in range(200):
            u = self.controls(sigma)
            events = []
            for i in range(self.m):
                def ev(t_, y_, i=i, s=sigma[i]):
                    return s * self.phi(y_)[i]
                ev.terminal, ev.direction = True, -1
                events.append(ev)
            sol = scipy.integrate.solve_ivp(lambda t_, y_, u=u: self.F(y_, u), (t, tf), y, method="DOP853",
                                            rtol=1e-12, atol=1e-12, events=events)
            y, t = sol.y[:, -1], sol.t[-1]
            if sol.status == 1 and t < tf:
                fired = [i for i in range(self.m) if sol.t_events[i].size]
                for i in fired:
                    sigma[i] = -sigma[i]
                continue
            break
        return y

    def __call__(self, x):
        lam0, tf = x[:self.n], x[self.n]
        y = self.endpoint(lam0, tf)
        y0 = np.concatenate([self.w0, lam0])
        sigma0 = np.where(np.array(self.phi(y0)) >= 0, 1, -1)
        return np.concatenate([y[:self.n] - self.wf, [self.H(y0, self.controls(sigma0)) - 1.0]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--scipy-steps", type=int, default=5)
    ap.add_argument("--json", help="write the figures as JSON")
    args = ap.parse_args()
    model = get_model("underwater_vehicle")
    g = load_guess(shipped("underwater_I2_paper.json"), model.n)
    I0, I1 = 2.0, 1.6
    h = (I1 - I0) / args.steps
    t0 = time.perf_counter()
    flow = HamiltonianFlow(model, {"I": I0})
    ext = solve(model, g.costate0, g.tf, flow=flow, nodes=5)
    shoot = ShootingFunction(flow, np.linspace(0, 1, 6))
    z0 = shoot.initial_vector(ext.costate0, ext.tf)
    Homotopy(shoot, "I").follow(z0, I0, I0 + 3 * h, h0=abs(h), hmax=abs(h))   # warm-up
    warm = time.perf_counter() - t0
    out = {"machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, 2 cores",
           "date": time.strftime("%Y-%m-%d"), "steps": args.steps, "path": f"I = {I0} -> {I1}",
           "warmup_seconds": warm, "pmp_shoot": {}}
    print(f"start and warm-up (compilation cached or not): {warm:.2f} s")
    ref = None
    for predictor in ("tangent", "secant"):
        hom = Homotopy(shoot, "I", predictor=predictor)
        t = time.perf_counter()
        res = hom.follow(z0, I0, I1, h0=abs(h), hmax=abs(h))
        dt = time.perf_counter() - t
        n = len(res.points) - 1
        iters = sum(p.iterations for p in res.points[1:])
        print(f"pmp_shoot ({predictor:7s}): {n} steps in {dt:.3f} s ({1e3 * dt / max(n, 1):.1f} ms/step, "
              f"{iters / max(n, 1):.2f} Newton iterations/step), {len(res.changes)} structure changes, "
              f"status {res.status}, t_f({I1}) = {res.points[-1].extremal.tf:.10f}")
        out["pmp_shoot"][predictor] = {"seconds": dt, "steps": n, "newton_per_step": iters / max(n, 1),
                                       "changes": len(res.changes), "status": res.status,
                                       "tf_end": res.points[-1].extremal.tf}
        if predictor == "tangent":
            ref = res
    # plain SciPy, first steps
    plain = PlainScipyShooting(model, flow.with_parameters({"I": I0}).values)
    x_prev = None
    x = np.r_[ext.costate0, ext.tf]
    xs = [x]
    t = time.perf_counter()
    devs = []
    nfev = 0
    for k in range(1, args.scipy_steps + 1):
        I = I0 + k * h
        plain = PlainScipyShooting(model, flow.with_parameters({"I": I}).values)
        guess = xs[-1] + (xs[-1] - xs[-2]) if len(xs) > 1 else xs[-1]
        sol = scipy.optimize.root(plain, guess, method="hybr", options={"xtol": 1e-13})
        nfev += sol.nfev
        xs.append(sol.x)
        ours = next(p for p in ref.points if abs(p.value - I) < 1e-12)
        devs.append(abs(sol.x[-1] - ours.extremal.tf))
        print(f"  scipy step {k}: I = {I:.4f}  t_f = {sol.x[-1]:.10f}  |S| = "
              f"{np.linalg.norm(sol.fun):.1e}  |t_f - ours| = {devs[-1]:.1e}  nfev = {sol.nfev}")
    dts = time.perf_counter() - t
    del x_prev
    per = dts / args.scipy_steps
    ours_per = out["pmp_shoot"]["tangent"]["seconds"] / max(out["pmp_shoot"]["tangent"]["steps"], 1)
    print(f"plain scipy: {args.scipy_steps} steps in {dts:.2f} s ({per:.2f} s/step, "
          f"{nfev / args.scipy_steps:.0f} S evaluations/step); {args.steps} steps would take "
          f"~{per * args.steps:.0f} s")
    print(f"speed-up per step: {per / ours_per:.0f}x; max |t_f(scipy) - t_f(pmp_shoot)| = {max(devs):.1e}")
    out["scipy"] = {"steps": args.scipy_steps, "seconds": dts, "seconds_per_step": per,
                    "max_tf_deviation": max(devs), "speedup_per_step": per / ours_per}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
