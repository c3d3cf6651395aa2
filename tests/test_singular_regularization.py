"""The regularized problem (pmp_shoot.singular.regularization, members): the law is the maximizer
(symmetric and asymmetric bounds), the flow against solve_ivp on equations typed in here, the
exact shooting Jacobian against central differences, the shipped vehicle member, the
extrapolation and the chattering report on synthetic data, and the asymmetric-bound regularization
of the lunar landing and the turnpike converging to their references as eps -> 0 (every member
re-integrated independently)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.io import shipped
from pmp_shoot.models import load_problem
from pmp_shoot.singular.eps_path import eps_continuation
from pmp_shoot.singular.members import chattering_report, measure_member
from pmp_shoot.singular.pipeline import solve_singular
from pmp_shoot.singular.records import member_parameters, member_shooting, read_member
from pmp_shoot.singular.regularization import RegularizedShooting, extrapolate, solve_member
from tests import references as R

M1, M3, I012 = 13.2, 25.6, 0.12


def psi(u, lo, hi):
    """The penalty typed in: 2 b^2 (1 - sqrt(1 - ((u - c)/b)^2))."""
    c, b = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return 2 * b * b * (1 - np.sqrt(np.clip(1 - ((u - c) / b) ** 2, 0.0, None)))


@pytest.fixture(scope="module")
def vehicle_member():
    pr = load_problem("underwater_vehicle")
    m = read_member(shipped("underwater_I012_regularized.json"), pr.n)
    fl = HamiltonianFlow(pr, member_parameters(m))
    sh, z = member_shooting(fl, "u3", m)
    return m, sh, z


@pytest.mark.parametrize("name,control,params", [("underwater_vehicle", 2, {"I": 0.12}), ("lunar_landing", 0, {})])
def test_regularized_law_is_the_maximizer(name, control, params):
    """u_i = argmax over [lo, hi] of phi_i u - eps psi(u) (grid search with psi typed in), for the
    vehicle's |u3| <= 1 and the lunar landing's thrust in [0, 2]; H_eps = H - eps psi(u_i)."""
    pr = load_problem(name)
    eps = 1e-2
    fl = HamiltonianFlow(pr, params).with_eps(eps)
    mode = ["standard"] * pr.m
    mode[control] = "regularized"
    lo, hi = float(fl.lo[control]), float(fl.hi[control])
    grid = np.linspace(lo, hi, 400001)
    rng = np.random.default_rng(1)
    for _ in range(6):
        y = np.r_[rng.uniform(0.5, 1.5, pr.n), rng.normal(scale=0.05, size=pr.n)]
        reg = fl.point(y, mode=mode)
        std = fl.point(y)
        phi = reg["phi"][control]
        best = grid[np.argmax(phi * grid - eps * psi(grid, lo, hi))]
        assert abs(reg["u"][control] - best) < 2e-5 * (hi - lo)
        assert lo < reg["u"][control] < hi
        # H_eps = lambda . f(x, u) - L - eps psi(u): H is affine in the control
        u_std = std["u"][control]
        H_lin = std["H"] + phi * (reg["u"][control] - u_std)
        assert abs(reg["H"] - (H_lin - eps * psi(reg["u"][control], lo, hi))) < 1e-12 * max(1.0, abs(reg["H"]))


def vehicle_regularized_rhs(eps, I=I012):
    """The vehicle's state and costate equations (the paper's (1)-(6), m3 in (6)) with u1, u2 bang
    by the signs s and u3 = v / sqrt(1 + v^2), v = lambda6 / (2 eps I) (b = 1), typed in."""
    a = (M3 - M1) / I

    def rhs(t, y, s):
        x, z, th, v1, v3, om, l1, l2, l3, l4, l5, l6 = y
        u1, u2 = s
        v = l6 / I / (2 * eps)
        u3 = v / math.sqrt(1 + v * v)
        c, sn = math.cos(th), math.sin(th)
        return [c * v1 + sn * v3, c * v3 - sn * v1, om,
                -v3 * om * M3 / M1 + u1 / M1, v1 * om * M1 / M3 + u2 / M3, a * v1 * v3 + u3 / I,
                0.0, 0.0, l1 * (v1 * sn - v3 * c) + l2 * (v1 * c + v3 * sn),
                -l1 * c + l2 * sn - l5 * om * M1 / M3 - l6 * v3 * a,
                -l1 * sn - l2 * c + l4 * om * M3 / M1 - l6 * v1 * a,
                -l3 + l4 * v3 * M3 / M1 - l5 * v1 * M1 / M3]
    return rhs


def test_regularized_flow_against_solve_ivp(vehicle_member):
    """The compiled regularized flow (u3 by the smooth law, u1 and u2 bang with events) against
    solve_ivp on the typed-in equations, from lambda(0) of the shipped eps = 1e-2 member, on
    [0, 2] (one u2 switch): the flow is strongly unstable (the reason for the member's 20 nodes)."""
    m, sh, z = vehicle_member
    fl = sh.flow
    y0 = sh.initial_point(z)
    r = fl(y0, 0.0, 2.0, mode=sh.arc.mode, detect=sh.arc.detect)
    phis = [lambda y: y[9] / M1, lambda y: y[10] / M3]
    ref, sw = R.bang_flow(vehicle_regularized_rhs(m["eps"]), phis, y0, 2.0)
    assert r.converged and [s.control for s in r.switches] == [i for _, i in sw] == [1]
    assert abs(r.switches[0].t - sw[0][0]) < 1e-9
    assert np.max(np.abs(r.y - ref)) < 2e-8


def test_regularized_shooting_jacobian_against_central_differences(vehicle_member):
    """The exact Jacobian (variational equations through the law, saltations at the u1 / u2
    switches), dense and sparse alike, against central differences (1e-5 relative), the t_f
    column on the segment ending at t_f/2 excluded (u1 switches exactly at that node: one-sided)."""
    m, sh, z = vehicle_member
    S, J = sh(z, jacobian=True)
    sp = RegularizedShooting(sh.flow, "u3", sh.fractions, sparse=True)
    Ss, Js = sp(z, jacobian=True)
    assert hasattr(Js, "toarray") and np.array_equal(S, Ss) and np.allclose(Js.toarray(), J, rtol=0, atol=1e-14)
    rng = np.random.default_rng(3)
    for j in sorted({0, 3, 5, 6, *rng.choice(len(z), 10, replace=False)}):
        h = 1e-6 * max(1.0, abs(z[j]))
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        d = np.abs((sh(zp) - sh(zm)) / (2 * h) - J[:, j])
        if j == sh.flow.n:
            k = int(np.flatnonzero(np.isclose(sh.fractions[1:], 0.5))[0])
            d[k * sh.flow.ny:(k + 1) * sh.flow.ny] = 0.0
        assert np.max(d) <= 1e-5 * max(1.0, np.max(np.abs(J[:, j]))), j


def test_the_shipped_vehicle_member(vehicle_member):
    """Newton from a perturbed shipped member converges back; H_eps = 0 and x(t_f) = x_f to 1e-9;
    the sandwich t_f* <= t_f(eps) <= J_eps <= t_f* (1 + 2 eps b^2) around the paper's t_f
    (9.254699 with its 1e-4)."""
    m, sh, z = vehicle_member
    z0 = z.copy()
    z0[:6] *= 1.001
    z0[6] += 1e-3
    rep = solve_member(sh, z0, tol=1e-10)
    assert rep.converged, rep.reason
    mem = measure_member(sh, rep.z, rep)
    assert mem.hamiltonian_drift < 1e-9 and mem.terminal_error < 1e-9 and mem.continuity_defect < 1e-9
    assert 9.254699 - 1e-4 <= mem.tf <= mem.cost <= (9.254699 + 1e-4) * (1 + 2 * m["eps"])
    assert mem.bounds_ok and all(c["glc_strict"] for c in mem.singular_checks)


def test_extrapolation_recovers_a_power_law():
    eps = 1e-2 * 10.0 ** (-np.arange(6) / 2)
    ex = extrapolate(eps, 9.25 + 0.7 * eps ** 0.8)
    assert abs(ex["limit"] - 9.25) < 1e-10 and abs(ex["rate"] - 0.8) < 1e-8
    eps = np.array([1e-2, 4e-3, 1.1e-3, 5e-4, 1e-4])                  # not geometric
    ex = extrapolate(eps, 2.0 - 0.3 * eps ** 1.2)
    assert abs(ex["limit"] - 2.0) < 1e-9 and abs(ex["rate"] - 1.2) < 1e-6


def test_chattering_report_counts_pieces():
    t = np.linspace(0, 3, 30001)
    s = np.where(t < 1.0, 2.0 * np.sign(np.sin(1.0 / np.maximum(1.0 - t, 1e-9) ** 0.5 * 3)), 0.3)
    s[t < 0.2] = 2.0
    arcs, rep = chattering_report(t, s, -1.0, 1.0, min_singular=0.5, window=0.8)
    assert len(arcs) == 1 and abs(arcs[0][0] - 1.0) < 1e-3
    assert rep["junctions"][0]["side"] == "entry" and rep["junctions"][0]["excursions"] == 0
    assert len(rep["junctions"][0]["bang_pieces"]) == 0 and rep["junctions"][1]["side"] == "exit"


def _lunar_reintegrate(member, g=1.0, k=0.5, u_max=2.0):
    """The lunar landing re-integrated from x(0), lambda(0) of a member with its regularized law
    typed in (u = c + v/sqrt(1 + (v/b)^2), v = phi/(2 eps), c = b = u_max/2): the final state
    and the largest and smallest thrust."""
    eps, c = member["eps"], 0.5 * u_max

    def law(y):
        v = (y[4] / y[2] - k * y[5]) / (2 * eps)
        return c + v / math.sqrt(1 + (v / c) ** 2)

    def rhs(t, y):
        h, v, m, lh, lv, lm = y
        u = law(y)
        return [v, -g + u / m, -k * u, 0.0, -lh, lv * u / m ** 2]
    y0 = np.r_[member["state0"], member["costate0"]]
    sol = solve_ivp(rhs, (0, member["tf"]), y0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    us = [law(sol.sol(t)) for t in np.linspace(0, member["tf"], 2001)]
    return sol.y[:, -1], min(us), max(us)


def test_asymmetric_bound_lunar_landing_converges_to_the_reference():
    """Thrust u in [0, 2] regularized (centre 1, half-width 1), eps = 1e-2 ... 1e-4 on THE engine:
    every member admissible (re-integrated by scipy with the law typed in: thrust in [0, 2],
    h(t_f) = v(t_f) = 0), |cost(eps) - cost*| decreasing, and the extrapolated t_f and cost within
    1e-6 of Meditch's reference (tests/references.lunar_landing): no singular arc, a bang-bang limit
    (8 nodes suffice: the law's interior is the short transition at the switch)."""
    ref = R.lunar_landing()
    pr = load_problem("lunar_landing")
    fl = HamiltonianFlow(pr).with_eps(1e-2)
    sh = RegularizedShooting(fl, "u", np.linspace(0, 1, 5))
    z = sh.initial_vector(np.r_[fl.x0, ref["costate0"]], ref["tf"])
    sol = solve_singular(fl, "u", sh, z, 1e-4, continuation=eps_continuation(), nodes=lambda eps: 8)
    assert sol.converged, sol.reason
    errs = []
    for m in sol.members:
        assert m["hamiltonian_drift"] < 1e-9 and m["terminal_error"] < 1e-9
        end, umin, umax = _lunar_reintegrate(m)
        assert abs(end[0]) < 1e-7 and abs(end[1]) < 1e-7 and 0.0 <= umin and umax <= 2.0
        errs.append(abs(m["cost"] - ref["cost"]))
    assert len(errs) == 9 and all(b < a for a, b in zip(errs, errs[1:]))
    assert abs(sol.tf_limit - ref["tf"]) < 1e-6 and abs(sol.cost_limit - ref["cost"]) < 1e-6
    assert errs[-1] < 1e-4 and abs(sol.cost_limit - ref["cost"]) < 0.05 * errs[-1]


def test_turnpike_regularization_converges_to_three_eighths():
    """The turnpike (order-1 singular arc, fixed t_f) regularized, eps = 1e-2 ... 1e-4: cost(eps)
    decreases to 3/8 (tests/references.turnpike), a singular arc around [1, 1.5] in every member."""
    ref = R.turnpike()
    pr = load_problem("turnpike")
    fl = HamiltonianFlow(pr).with_eps(1e-2)
    sh = RegularizedShooting(fl, "u", np.linspace(0, 1, 9))
    z = sh.initial_vector(np.r_[fl.x0, ref["costate0"]])
    sol = solve_singular(fl, "u", sh, z, 1e-4, continuation=eps_continuation())
    assert sol.converged, sol.reason
    costs = [m["cost"] for m in sol.members]
    assert all(b < a for a, b in zip(costs, costs[1:])) and costs[-1] > ref["cost"]
    assert abs(sol.extrapolation["limit"] - ref["cost"]) < 1e-5 and sol.extrapolation["quantity"] == "cost"
    for m in sol.members:
        (a, b), = [(s["t0"], s["t1"]) for s in m["singular_arcs"]]
        assert a < 1.0 + 0.2 and b > 1.5 - 0.2 and m["terminal_error"] < 1e-9
