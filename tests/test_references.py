"""Checks of the independent references (tests/references.py) themselves, each two ways.

One way integrates the problem's own state-costate equations with scipy from the reference
lambda(0) and checks the terminal conditions, transversality, H constant and the maximum
condition on every arc; the other solves the boundary-value problem afresh (solve_bvp, an fsolve
shooting from a perturbed guess, or a change of independent variable) and compares.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad, solve_bvp, solve_ivp
from scipy.optimize import fsolve as _fsolve

from tests import references as R

OPTS = dict(method="DOP853", rtol=1e-12, atol=1e-12)


def ivp(rhs, span, y0, **kw):
    sol = solve_ivp(rhs, span, np.asarray(y0, float), **OPTS, **kw)
    assert sol.success, sol.message
    return sol


def fsolve(S, guess):
    """fsolve at xtol = 1e-14 (its 'no further improvement' warning at that tolerance is expected)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _fsolve(S, guess, xtol=1e-14)


def interior(t0, t1, n=41):
    """Sample points strictly inside (t0, t1)."""
    return np.linspace(t0, t1, n + 2)[1:-1]


# --------------------------------------------------------------------------------------------
# 1. double_integrator_energy
# --------------------------------------------------------------------------------------------

ENERGY_CASES = [{}, dict(x10=0.3, x20=-1.0, x1f=2.0, x2f=0.5, tf=1.7)]


def energy_rhs(t, y):
    x1, x2, l1, l2, _ = y
    u = l2
    return [x2, u, 0.0, -l1, 0.5 * u * u]


def test_energy_expected_values():
    r = R.double_integrator_energy()
    assert r["cost"] == pytest.approx(6.0, abs=1e-14)
    assert r["costate0"] == pytest.approx([12.0, 6.0], abs=1e-13)


@pytest.mark.parametrize("p", ENERGY_CASES)
def test_energy_integration(p):
    r = R.double_integrator_energy(**p)
    T = r["tf"]
    sol = ivp(energy_rhs, (0, T), [*r["initial_state"], *r["costate0"], 0.0], dense_output=True)
    assert np.abs(sol.y[:2, -1] - r["final_state"]).max() < 1e-10
    assert abs(sol.y[4, -1] - r["cost"]) < 1e-10
    ts = np.linspace(0, T, 51)
    Y = sol.sol(ts)
    H = Y[2] * Y[1] + Y[3] * Y[3] - 0.5 * Y[3] ** 2  # u = l2 maximizes (d2H/du2 = -1)
    assert np.abs(H - r["hamiltonian"]).max() < 1e-10
    for t, y in zip(ts[::10], Y.T[::10]):
        assert np.allclose(y[:2], r["state"](t), atol=1e-10)
        assert np.allclose(y[2:4], r["costate"](t), atol=1e-10)


@pytest.mark.parametrize("p", ENERGY_CASES)
def test_energy_solve_bvp(p):
    r = R.double_integrator_energy(**p)
    x0, xf, T = r["initial_state"], r["final_state"], r["tf"]

    def f(t, y):
        return np.vstack([y[1], y[3], np.zeros_like(t), -y[2]])

    def bc(ya, yb):
        return np.array([ya[0] - x0[0], ya[1] - x0[1], yb[0] - xf[0], yb[1] - xf[1]])

    t = np.linspace(0, T, 41)
    sol = solve_bvp(f, bc, t, np.zeros((4, t.size)), tol=1e-10, max_nodes=10000)
    assert sol.success
    assert np.abs(sol.y[2:, 0] - r["costate0"]).max() < 1e-9
    cost = quad(lambda s: 0.5 * sol.sol(s)[3] ** 2, 0, T, epsabs=1e-13, epsrel=1e-13)[0]
    assert abs(cost - r["cost"]) < 1e-9


# --------------------------------------------------------------------------------------------
# 2. double_integrator_free_speed
# --------------------------------------------------------------------------------------------

FREE_SPEED_CASES = [{}, dict(b=2.0, x10=-3.0, x20=0.7)]


def free_speed_flow(l0, b, x0, t_end=None):
    """Bang flow u = b sign(l2); stops at x1 = 0 (or at t_end)."""

    def rhs(t, y):
        return [y[1], b * np.sign(y[3]), 0.0, -y[2]]

    def hit(t, y):
        return y[0]
    hit.terminal, hit.direction = True, 1
    return ivp(rhs, (0, t_end or 100.0), [*x0, *l0], events=None if t_end else hit, dense_output=True)


def test_free_speed_expected_values():
    r = R.double_integrator_free_speed()
    assert r["tf"] == pytest.approx(math.sqrt(2), abs=1e-15)
    assert r["costate0"] == pytest.approx([1 / math.sqrt(2), 1.0], abs=1e-15)


@pytest.mark.parametrize("p", FREE_SPEED_CASES)
def test_free_speed_integration(p):
    r = R.double_integrator_free_speed(**p)
    b = p.get("b", 1.0)
    sol = free_speed_flow(r["costate0"], b, r["initial_state"], t_end=r["tf"])
    y = sol.y[:, -1]
    assert abs(y[0]) < 1e-10                      # x1(tf) = 0
    assert abs(y[3]) < 1e-10                      # transversality: lambda2(tf) = 0 (x2 free)
    assert abs(y[2] * y[1] + y[3] * b - 1) < 1e-10   # H(tf) = 0 (free tf)
    ts = interior(0, r["tf"])
    Y = sol.sol(ts)
    assert (Y[3] > 0).all()                       # phi = lambda2 > 0: u = +b, no switch
    assert np.abs(Y[2] * Y[1] + Y[3] * b - 1).max() < 1e-10


@pytest.mark.parametrize("p", FREE_SPEED_CASES)
def test_free_speed_shooting(p):
    """fsolve on (lambda(0), tf) from a perturbed guess: x1(tf) = 0, lambda2(tf) = 0, H(tf) = 0."""
    r = R.double_integrator_free_speed(**p)
    b = p.get("b", 1.0)

    def S(z):
        y = free_speed_flow(z[:2], b, r["initial_state"], t_end=z[2]).y[:, -1]
        return [y[0], y[3], y[2] * y[1] + y[3] * b * np.sign(z[1]) - 1]

    z = fsolve(S, [1.1 * r["costate0"][0], 0.9 * r["costate0"][1], 1.05 * r["tf"]])
    assert np.abs(np.array(S(z))).max() < 1e-11
    assert np.abs(z - [*r["costate0"], r["tf"]]).max() < 1e-9


# --------------------------------------------------------------------------------------------
# 3. turnpike
# --------------------------------------------------------------------------------------------

TURNPIKE_CASES = [{}, dict(x0=0.7, xf=1.1, tf=3.0, b=1.5)]


@pytest.mark.parametrize("p", TURNPIKE_CASES)
def test_turnpike_integration(p):
    r = R.turnpike(**p)
    b = p.get("b", 1.0)
    t1, t2 = r["switching_times"]
    T = r["tf"]

    def rhs(u):
        return lambda t, y: [u, 2 * y[0], y[0] ** 2]

    y = np.array([r["initial_state"][0], r["costate0"][0], 0.0])
    for (ta, tb), u in zip([(0, t1), (t1, t2), (t2, T)], [-b, 0.0, b]):
        sol = ivp(rhs(u), (ta, tb), y, dense_output=True)
        Y = sol.sol(interior(ta, tb))
        phi = Y[1]
        if u < 0:
            assert (phi < 0).all()
        elif u > 0:
            assert (phi > 0).all()
        else:   # singular: phi = phi' = 0 (lambda = x = 0), u_sing = 0 admissible
            assert np.abs(Y[:2]).max() < 1e-10
        H = Y[1] * u - Y[0] ** 2
        assert np.abs(H).max() < 1e-10
        for t, yy in zip(interior(ta, tb, 5), sol.sol(interior(ta, tb, 5)).T):
            assert abs(yy[0] - r["state"](t)[0]) < 1e-10 and abs(yy[1] - r["costate"](t)[0]) < 1e-10
        y = sol.y[:, -1]
    assert abs(y[0] - r["final_state"][0]) < 1e-10
    assert abs(y[1] - r["costate_final"][0]) < 1e-10
    assert abs(y[2] - r["cost"]) < 1e-10


@pytest.mark.parametrize("p", TURNPIKE_CASES)
def test_turnpike_lower_bound(p):
    """|x'| <= b gives x(t) >= max(x0 - b t, xf - b (tf - t), 0); the reference attains it."""
    r = R.turnpike(**p)
    x0, xf, T, b = r["initial_state"][0], r["final_state"][0], r["tf"], p.get("b", 1.0)

    def env(t):
        return max(x0 - b * t, xf - b * (T - t), 0.0)

    bound = quad(lambda t: env(t) ** 2, 0, T, points=r["switching_times"], epsabs=1e-14)[0]
    assert abs(bound - r["cost"]) < 1e-12
    ts = np.linspace(0, T, 101)
    assert max(abs(r["state"](t)[0] - env(t)) for t in ts) < 1e-14
    if not p:
        assert r["cost"] == pytest.approx(3 / 8, abs=1e-15)
        assert r["switching_times"] == pytest.approx([1.0, 1.5], abs=1e-15)


# --------------------------------------------------------------------------------------------
# 4. lunar_landing
# --------------------------------------------------------------------------------------------

LUNAR_CASES = [{}, dict(g=1.0, k=1.0, u_max=3.0, h0=1.0, v0=0.0, m0=1.0),
               dict(g=1.6, k=0.2, u_max=2.5, h0=2.0, v0=-1.0, m0=1.2)]


def lunar_rhs(p, u):
    g, k = p.get("g", 1.0), p.get("k", 0.5)

    def rhs(t, y):
        h, v, m, lh, lv, lm = y
        return [v, -g + u / m, -k * u, 0.0, -lh, lv * u / m**2]
    return rhs


def lunar_H_phi(p, y, u):
    g, k = p.get("g", 1.0), p.get("k", 0.5)
    h, v, m, lh, lv, lm = y
    phi = lv / m - k * lm
    return lh * v - g * lv + u * phi, phi


@pytest.mark.parametrize("p", LUNAR_CASES)
def test_lunar_forward_integration(p):
    """From x(0), lambda(0): free fall until phi = 0, full thrust until v = 0, land at h = 0."""
    r = R.lunar_landing(**p)
    umax, k = p.get("u_max", 2.0), p.get("k", 0.5)

    def phi_ev(t, y):
        return y[4] / y[2] - k * y[5]
    phi_ev.terminal, phi_ev.direction = True, 1

    def stop(t, y):
        return y[1]
    stop.terminal, stop.direction = True, 1

    y0 = [*r["initial_state"], *r["costate0"]]
    a1 = ivp(lunar_rhs(p, 0.0), (0, 50), y0, events=phi_ev, dense_output=True)
    ts = a1.t_events[0][0]
    assert abs(ts - r["ts"]) < 1e-10
    a2 = ivp(lunar_rhs(p, umax), (ts, 50), a1.y_events[0][0], events=stop, dense_output=True)
    tf = a2.t_events[0][0]
    yf = a2.y_events[0][0]
    assert abs(tf - r["tf"]) < 1e-10
    assert abs(yf[0]) < 1e-10 and abs(yf[1]) < 1e-12            # soft landing
    assert abs(yf[2] - r["final_mass"]) < 1e-10
    assert abs(yf[5] - 1.0) < 1e-10                             # l_m(tf) = -dg/dm = 1
    assert abs(lunar_H_phi(p, yf, umax)[0]) < 1e-10             # H(tf) = 0 (free tf)
    for sol, u, (ta, tb) in [(a1, 0.0, (0, ts)), (a2, umax, (ts, tf))]:
        for y in sol.sol(interior(ta, tb)).T:
            H, phi = lunar_H_phi(p, y, u)
            assert abs(H) < 1e-10
            assert (phi < 0) if u == 0 else (phi > 0)          # maximum condition
        for t in interior(ta, tb, 5):
            assert np.allclose(sol.sol(t)[:3], r["state"](t), atol=1e-10, rtol=0)
            assert np.allclose(sol.sol(t)[3:], r["costate"](t), atol=1e-10, rtol=0)
            assert abs(sol.sol(t)[4] / sol.sol(t)[2] - k * sol.sol(t)[5] - r["switching_function"](t)) < 1e-10


@pytest.mark.parametrize("p", LUNAR_CASES)
def test_lunar_backward_costate(p):
    """lambda integrated backwards from the transversality conditions along the reference state."""
    r = R.lunar_landing(**p)
    umax, k, g = p.get("u_max", 2.0), p.get("k", 0.5), p.get("g", 1.0)
    mf, A = r["final_mass"], r["costate0"][0]
    lvf = k * umax * mf / (umax - g * mf)       # from H(tf) = 0, v(tf) = 0, l_m(tf) = 1
    yf = [0.0, 0.0, mf, A, lvf, 1.0]
    b2 = ivp(lunar_rhs(p, umax), (r["tf"], r["ts"]), yf)
    ys = b2.y[:, -1]
    assert abs(ys[4] / ys[2] - k * ys[5]) < 1e-12               # phi(ts) = 0
    assert np.allclose(ys[:3], r["switch_state"], atol=1e-10, rtol=0)
    b1 = ivp(lunar_rhs(p, 0.0), (r["ts"], 0.0), ys)
    assert np.allclose(b1.y[:3, -1], r["initial_state"], atol=1e-10, rtol=0)
    assert np.allclose(b1.y[3:, -1], r["costate0"], atol=1e-10, rtol=0)


@pytest.mark.parametrize("p", LUNAR_CASES[:2])
def test_lunar_shooting(p):
    """fsolve on (lambda(0), tf) with the switching driven by the sign of phi (no closed form)."""
    r = R.lunar_landing(**p)
    umax, k = p.get("u_max", 2.0), p.get("k", 0.5)

    def phi_ev(t, y):
        return y[4] / y[2] - k * y[5]
    phi_ev.terminal = True

    def flow(z):
        l0, tf = z[:3], z[3]
        y0 = np.array([*r["initial_state"], *l0])
        u = umax if phi_ev(0, y0) > 0 else 0.0
        a = ivp(lunar_rhs(p, u), (0, tf), y0, events=phi_ev)
        if a.status == 1:   # switched
            a = ivp(lunar_rhs(p, umax if u == 0 else 0.0), (a.t_events[0][0], tf), a.y_events[0][0])
            u = umax if u == 0 else 0.0
        return a.y[:, -1], u

    def S(z):
        y, u = flow(z)
        return [y[0], y[1], y[5] - 1.0, lunar_H_phi(p, y, u)[0]]

    guess = np.array([*r["costate0"], r["tf"]]) * np.array([1.05, 0.95, 1.03, 1.01])
    z = fsolve(S, guess)
    assert np.abs(np.array(S(z))).max() < 1e-11
    assert np.abs(z - [*r["costate0"], r["tf"]]).max() < 1e-9


def test_lunar_closed_form_consistency():
    r = R.lunar_landing()
    assert abs(r["costate_final"][2] - 1.0) < 1e-14
    assert r["cost"] == -r["final_mass"]
    assert 0 < r["ts"] < r["tf"]
    with pytest.raises(ValueError):
        R.lunar_landing(u_max=0.9)          # thrust below the weight


# --------------------------------------------------------------------------------------------
# 5. lq_terminal
# --------------------------------------------------------------------------------------------

LQ_CASES = [{}, dict(w=10.0, tf=1.5, x1T=-1.0, x2T=0.5, x10=1.0, x20=-0.3)]


def lq_rhs(t, y):
    x1, x2, l1, l2, _ = y
    u = l2
    return [x2, -x2 + u, 0.0, -l1 + l2, 0.5 * u * u]


@pytest.mark.parametrize("p", LQ_CASES)
def test_lq_integration(p):
    r = R.lq_terminal(**p)
    w = p.get("w", 1.0)
    xT = np.array([p.get("x1T", 5.0), p.get("x2T", 2.0)])
    sol = ivp(lq_rhs, (0, r["tf"]), [*r["initial_state"], *r["costate0"], 0.0], dense_output=True)
    xf, lf = sol.y[:2, -1], sol.y[2:4, -1]
    assert np.abs(lf + w * (xf - xT)).max() < 1e-10            # lambda(tf) = -grad g
    assert np.abs(xf - r["final_state"]).max() < 1e-10
    cost = sol.y[4, -1] + 0.5 * w * (xf - xT) @ (xf - xT)
    assert abs(cost - r["cost"]) < 1e-10
    Y = sol.sol(np.linspace(0, r["tf"], 51))
    H = Y[2] * Y[1] + Y[3] * (-Y[1] + Y[3]) - 0.5 * Y[3] ** 2
    assert np.abs(H - r["hamiltonian"]).max() < 1e-10


@pytest.mark.parametrize("p", LQ_CASES)
def test_lq_solve_bvp(p):
    r = R.lq_terminal(**p)
    w = p.get("w", 1.0)
    xT = np.array([p.get("x1T", 5.0), p.get("x2T", 2.0)])
    x0 = r["initial_state"]

    def f(t, y):
        return np.vstack([y[1], -y[1] + y[3], np.zeros_like(t), -y[2] + y[3]])

    def bc(ya, yb):
        return np.array([ya[0] - x0[0], ya[1] - x0[1],
                         yb[2] + w * (yb[0] - xT[0]), yb[3] + w * (yb[1] - xT[1])])

    t = np.linspace(0, r["tf"], 201)
    sol = solve_bvp(f, bc, t, np.zeros((4, t.size)), tol=1e-11, max_nodes=20000)
    assert sol.success
    assert np.abs(sol.y[2:, 0] - r["costate0"]).max() < 1e-9
    assert np.abs(sol.y[:2, -1] - r["final_state"]).max() < 1e-9
    xf = sol.y[:2, -1]
    integral = quad(lambda s: 0.5 * sol.sol(s)[3] ** 2, 0, r["tf"], epsabs=1e-13, epsrel=1e-13)[0]
    assert abs(integral + 0.5 * w * (xf - xT) @ (xf - xT) - r["cost"]) < 1e-9


# --------------------------------------------------------------------------------------------
# 6. harmonic_lq
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("T", [4.0, 2.0])
def test_harmonic_integration(T):
    r = R.harmonic_lq(T=T)
    assert r["cost"] == pytest.approx(0.5 / math.tan(T), abs=1e-15)

    def rhs(t, y):
        x, l, _ = y
        return [l, -x, 0.5 * (l * l - x * x)]

    sol = ivp(rhs, (0, T), [0.0, r["costate0"][0], 0.0], dense_output=True)
    assert abs(sol.y[0, -1] - 1.0) < 1e-10
    assert abs(sol.y[2, -1] - r["cost"]) < 1e-10
    Y = sol.sol(np.linspace(0, T, 51))
    H = Y[1] ** 2 - 0.5 * (Y[1] ** 2 - Y[0] ** 2)
    assert np.abs(H - r["hamiltonian"]).max() < 1e-10


@pytest.mark.parametrize("T", [4.0, 2.0])
def test_harmonic_jacobi_field(T):
    """dx = dx(t)/dlambda(0) from the variational equations dx' = dl, dl' = -dx; first zero pi."""
    r = R.harmonic_lq(T=T)

    def zero(t, y):
        return y[0]
    zero.direction = -1

    sol = ivp(lambda t, y: [y[1], -y[0]], (0, 10.0), [0.0, 1.0], events=zero)
    tc = sol.t_events[0][0]
    assert abs(tc - math.pi) < 1e-10 and abs(tc - r["conjugate_time"]) < 1e-10
    assert r["local_minimum"] == (tc > T)
    # and the same field by a finite difference of the flow in lambda(0)
    flow = [ivp(lambda t, y: [y[1], -y[0]], (0, 3.0), [0.0, l0]).y[0, -1]
            for l0 in (r["costate0"][0] - 1e-3, r["costate0"][0] + 1e-3)]
    assert abs((flow[1] - flow[0]) / 2e-3 - math.sin(3.0)) < 1e-9


@pytest.mark.parametrize("T", [4.0, 2.0])
def test_harmonic_solve_bvp(T):
    r = R.harmonic_lq(T=T)
    t = np.linspace(0, T, 201)
    sol = solve_bvp(lambda t, y: np.vstack([y[1], -y[0]]), lambda a, b: np.array([a[0], b[0] - 1.0]),
                    t, np.zeros((2, t.size)), tol=1e-11, max_nodes=20000)
    assert sol.success
    assert abs(sol.y[1, 0] - r["costate0"][0]) < 1e-9


# --------------------------------------------------------------------------------------------
# 7. double_integrator
# --------------------------------------------------------------------------------------------

DI_CASES = [{}, dict(b=0.5, x10=2.0)]


def di_bang_flow(l0, b, x0, tf):
    def rhs(u):
        return lambda t, y: [y[1], u, 0.0, -y[2]]

    def sw(t, y):
        return y[3]
    sw.terminal = True
    y0 = np.array([*x0, *l0])
    u = b * np.sign(l0[1])
    a = ivp(rhs(u), (0, tf), y0, events=sw, dense_output=True)
    arcs = [(a, u, 0.0, a.t[-1])]
    if a.status == 1:
        t1 = a.t_events[0][0]
        a2 = ivp(rhs(-u), (t1, tf), a.y_events[0][0], dense_output=True)
        arcs.append((a2, -u, t1, tf))
    return arcs


@pytest.mark.parametrize("p", DI_CASES)
def test_di_integration(p):
    r = R.double_integrator(**p)
    b = p.get("b", 1.0)
    arcs = di_bang_flow(r["costate0"], b, r["initial_state"], r["tf"])
    assert len(arcs) == 2
    assert abs(arcs[1][2] - r["switching_times"][0]) < 1e-10
    y = arcs[-1][0].y[:, -1]
    assert np.abs(y[:2]).max() < 1e-10
    for sol, u, ta, tb in arcs:
        Y = sol.sol(interior(ta, tb))
        assert (np.sign(Y[3]) == np.sign(u)).all()             # maximum condition
        assert np.abs(Y[2] * Y[1] + Y[3] * u - 1.0).max() < 1e-10   # H = 0
    if not p:
        assert r["tf"] == 2.0 and r["switching_times"] == [1.0] and r["costate0"] == [1.0, 1.0]


@pytest.mark.parametrize("p", DI_CASES)
def test_di_shooting(p):
    r = R.double_integrator(**p)
    b = p.get("b", 1.0)

    def S(z):
        arcs = di_bang_flow(z[:2], b, r["initial_state"], z[2])
        y = arcs[-1][0].y[:, -1]
        u = arcs[-1][1]
        return [y[0], y[1], y[2] * y[1] + y[3] * u - 1.0]

    guess = np.array([*r["costate0"], r["tf"]]) * np.array([1.04, 0.97, 1.02])
    z = fsolve(S, guess)
    assert np.abs(np.array(S(z))).max() < 1e-11
    assert np.abs(z - [*r["costate0"], r["tf"]]).max() < 1e-9


# --------------------------------------------------------------------------------------------
# 8. singular_tracking
# --------------------------------------------------------------------------------------------

TRACK_CASES = [{}, dict(a=0.3, b=0.8, L=2.0, e0=0.4, ef=-0.3)]


@pytest.mark.parametrize("p", TRACK_CASES)
def test_tracking_forward_integration(p):
    r = R.singular_tracking(**p)
    a, b = p.get("a", 0.5), p.get("b", 1.0)
    t1, t2 = r["switching_times"]
    tf = r["tf"]
    u1 = -b * np.sign(r["initial_state"][1])
    u3 = b * np.sign(r["final_state"][1] - a * math.sin(r["final_state"][0]))

    def H_phi(y, u):
        e = y[1] - a * math.sin(y[0])
        return y[2] * (1 - e * e) + y[3] * u - 1.0, y[3]

    # arc 1 from (x(0), lambda(0)): reaches e = 0 with lambda = (1, 0) at t1
    s1 = ivp(lambda t, y: R.singular_tracking_rhs(y, u1, a), (0, t1),
             [*r["initial_state"], *r["costate0"]], dense_output=True)
    y1 = s1.y[:, -1]
    assert abs(y1[1] - a * math.sin(y1[0])) < 1e-10                  # e(t1) = 0
    assert np.abs(y1[2:] - [1.0, 0.0]).max() < 1e-10                 # phi(t1) = 0, H = 0
    # singular arc: x1' = 1, u = a cos x1 admissible; phi = phi' = 0 (phi' = 2 l1 e)
    x1s = y1[0] + np.linspace(0, t2 - t1, 21)
    assert (np.abs(a * np.cos(x1s)) <= b).all()
    assert abs(x1s[-1] - r["junction_states"][1][0]) < 1e-10
    # arc 3 from x(t2) with lambda = (1, 0) reaches the target at tf
    s3 = ivp(lambda t, y: R.singular_tracking_rhs(y, u3, a), (t2, tf),
             [x1s[-1], a * math.sin(x1s[-1]), 1.0, 0.0], dense_output=True)
    assert np.abs(s3.y[:2, -1] - r["final_state"]).max() < 1e-10
    assert np.abs(s3.y[2:, -1] - r["costate_final"]).max() < 1e-10
    for sol, u, (ta, tb) in [(s1, u1, (0, t1)), (s3, u3, (t2, tf))]:
        for y in sol.sol(interior(ta, tb)).T:
            H, phi = H_phi(y, u)
            assert abs(H) < 1e-10
            assert np.sign(phi) == np.sign(u)                       # maximum condition
            assert y[2] > 0                                          # GLC coefficient -2 l1 < 0


@pytest.mark.parametrize("p", TRACK_CASES)
def test_tracking_e_as_independent_variable(p):
    """The bang arcs integrated in e (dx1/de, dt/de) instead of t, and tf = L + int e^2 dt."""
    r = R.singular_tracking(**p)
    a, b, L = p.get("a", 0.5), p.get("b", 1.0), p.get("L", 3.0)
    e0 = r["initial_state"][1]
    ef = r["final_state"][1] - a * math.sin(L)

    def rhs(u):
        def f(e, y):
            x1 = y[0]
            de = u - a * math.cos(x1) * (1 - e * e)
            return [(1 - e * e) / de, 1.0 / de, e * e / de]
        return f

    arc1 = ivp(rhs(-b * np.sign(e0)), (e0, 0.0), [0.0, 0.0, 0.0]).y[:, -1]
    arc3 = ivp(rhs(b * np.sign(ef)), (ef, 0.0), [L, 0.0, 0.0]).y[:, -1]
    t1, x1a = arc1[1], arc1[0]
    tau3, x1b = -arc3[1], arc3[0]
    tf = t1 + (x1b - x1a) + tau3
    assert abs(t1 - r["switching_times"][0]) < 1e-10
    assert abs(tf - tau3 - r["switching_times"][1]) < 1e-10
    assert abs(tf - r["tf"]) < 1e-10
    assert abs(L + arc1[2] - arc3[2] - r["tf"]) < 1e-10    # x1(tf) = tf - int e^2 dt


# --------------------------------------------------------------------------------------------
# all
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(R.ALL))
def test_reference_dicts(name):
    r = R.ALL[name]()
    for key in ("tf", "cost", "costate0", "costate_final", "initial_state", "final_state",
                "switching_times", "structure", "hamiltonian"):
        assert key in r, key
    assert len(r["structure"]) == len(r["switching_times"]) + 1
    assert np.allclose(r["state"](0.0), r["initial_state"], atol=1e-10, rtol=0)
    assert np.allclose(r["state"](r["tf"]), r["final_state"], atol=1e-10, rtol=0)
    assert np.allclose(r["costate"](0.0), r["costate0"], atol=1e-10, rtol=0)
    assert np.allclose(r["costate"](r["tf"]), r["costate_final"], atol=1e-10, rtol=0)


# --------------------------------------------------------------------------------------------
# 11-14. the L1, ball and explicit-time problems: shared helpers
# --------------------------------------------------------------------------------------------

def _intervals_where_positive(a, b, c, T):
    """The sub-intervals of [0, T] where a s^2 + b s + c > 0 (a >= 0)."""
    cuts = [0.0, T]
    if a > 0:
        disc = b * b - 4 * a * c
        if disc > 0:
            q = math.sqrt(disc)
            cuts += [s for s in ((-b - q) / (2 * a), (-b + q) / (2 * a)) if 0 < s < T]
    elif b != 0 and 0 < -c / b < T:
        cuts.append(-c / b)
    cuts = sorted(cuts)
    return [(s0, s1) for s0, s1 in zip(cuts[:-1], cuts[1:]) if a * ((s0 + s1) / 2) ** 2 + b * (s0 + s1) / 2 + c > 0]


def _quad(f, s0, s1):
    return quad(f, s0, s1, epsabs=1e-14, epsrel=1e-14, limit=200)[0]


def planar_dual(p, d, T, gamma):
    """The Lagrange dual of min int_0^T ||u|| dt, ||u|| <= gamma, int_0^T M(t) u dt = d for the
    planar double integrator (M(t) = [(T - t) I; I]): D(p) = p.d - gamma int (||w|| - 1)^+ with
    w = (T - t) p_r + p_v (= lambda_v(t) when p = lambda(T)); returns (D, grad D).  Weak duality:
    D(p) <= J(u) for every p and every admissible u, with equality at the optimum."""
    pr, pv = np.asarray(p[:2], float), np.asarray(p[2:], float)
    w = lambda s: s * pr + pv  # noqa: E731  (s = T - t)
    val, g = float(np.dot(p, d)), np.array(d, float)
    for s0, s1 in _intervals_where_positive(pr @ pr, 2 * pr @ pv, pv @ pv - 1, T):
        val -= gamma * _quad(lambda s: np.linalg.norm(w(s)) - 1.0, s0, s1)
        for k in range(2):
            g[k] -= gamma * _quad(lambda s, k=k: s * w(s)[k] / np.linalg.norm(w(s)), s0, s1)
            g[2 + k] -= gamma * _quad(lambda s, k=k: w(s)[k] / np.linalg.norm(w(s)), s0, s1)
    return val, g


def maximize(D, p0):
    from scipy.optimize import minimize

    res = minimize(lambda p: tuple(-v for v in D(p)), p0, jac=True, method="BFGS", options=dict(gtol=1e-12))
    return res.x, -res.fun


# --------------------------------------------------------------------------------------------
# 11. l1_double_integrator
# --------------------------------------------------------------------------------------------

L1_CASES = [{}, dict(x1f=2.0, tf=4.0)]


def l1_flow(l0, x0, tf):
    """The state-costate flow with the L1 maximizer (u = +1 for l2 > 1, 0 for |l2| < 1, -1 for
    l2 < -1) and the cost int |u|, restarted at each event l2 = +-1; returns the arcs."""
    def mode(l2):
        return 1.0 if l2 > 1 else (-1.0 if l2 < -1 else 0.0)

    def rhs(u):
        return lambda t, y: [y[1], u, 0.0, -y[2], abs(u)]

    evs = []
    for level in (1.0, -1.0):
        def ev(t, y, level=level):
            return y[3] - level
        ev.terminal = True
        evs.append(ev)
    y, t, arcs = np.array([*x0, *l0, 0.0]), 0.0, []
    u = mode(y[3])
    # l2 is affine (l2' = -l1, l1 constant): each level is crossed at most once, so the level just
    # crossed is left out of the next arc's events (restarted on the level, its root would be
    # found again an instant later, forever); at most three arcs
    while t < tf and evs and len(arcs) < 3:
        sol = ivp(rhs(u), (t, tf), y, events=evs, dense_output=True)
        arcs.append((sol, u, t, sol.t[-1]))
        y, t = sol.y[:, -1], sol.t[-1]
        if sol.status != 1:
            break
        fired = next(k for k, te in enumerate(sol.t_events) if len(te))
        evs = evs[:fired] + evs[fired + 1:]
        # leave the level just crossed in the direction of l2' = -l1
        u = mode(y[3] - 1e-9 * np.sign(y[2]))
    if t < tf and not evs:      # both levels crossed: the last arc runs to tf with no event
        sol = ivp(rhs(u), (t, tf), y, dense_output=True)
        arcs.append((sol, u, t, sol.t[-1]))
    return arcs


def test_l1_expected_values():
    r = R.l1_double_integrator()
    s5 = math.sqrt(5)
    assert r["cost"] == pytest.approx(3 - s5, abs=1e-15)
    assert r["costate0"] == pytest.approx([2 / s5, 3 / s5], abs=1e-15)
    assert r["switching_times"] == pytest.approx([(3 - s5) / 2, (3 + s5) / 2], abs=1e-15)


@pytest.mark.parametrize("p", L1_CASES)
def test_l1_integration(p):
    r = R.l1_double_integrator(**p)
    arcs = l1_flow(r["costate0"], r["initial_state"], r["tf"])
    assert [u for *_, u, _, _ in [(a[0], a[1], a[2], a[3]) for a in arcs]] == [1.0, 0.0, -1.0]
    assert np.abs(np.array([a[2] for a in arcs[1:]]) - r["switching_times"]).max() < 1e-10
    y = arcs[-1][0].y[:, -1]
    assert np.abs(y[:2] - r["final_state"]).max() < 1e-10
    assert abs(y[4] - r["cost"]) < 1e-10
    grid = np.linspace(-1, 1, 201)
    for sol, u, ta, tb in arcs:
        for yy in sol.sol(interior(ta, tb, 15)).T:
            H = yy[2] * yy[1] + yy[3] * u - abs(u)
            assert abs(H - r["hamiltonian"]) < 1e-10                     # H constant
            Hs = yy[2] * yy[1] + yy[3] * grid - np.abs(grid)
            assert H >= Hs.max() - 1e-12                                 # maximum condition
            assert abs(abs(yy[3]) - 1) > 1e-6                            # no singular (|l2| = 1) arc


@pytest.mark.parametrize("p", L1_CASES)
def test_l1_duality(p):
    """The dual max_p p.d - int (|w| - 1)^+ (w = (tf - t) p1 + p2 = lambda2) maximized afresh by
    BFGS from a crude start: its value is the reference cost (strong duality of this convex
    problem) and its maximizer lambda(tf); at the reference lambda(tf) the gap is zero, which
    certifies global optimality."""
    r = R.l1_double_integrator(**p)
    T, d = r["tf"], np.array(r["final_state"])

    def D(q):
        val, g = float(q @ d), d.astype(float).copy()
        for s0, s1 in _intervals_where_positive(q[0] ** 2, 2 * q[0] * q[1], q[1] ** 2 - 1, T):
            val -= _quad(lambda s: abs(s * q[0] + q[1]) - 1.0, s0, s1)
            g[0] -= _quad(lambda s: s * np.sign(s * q[0] + q[1]), s0, s1)
            g[1] -= _quad(lambda s: np.sign(s * q[0] + q[1]), s0, s1)
        return val, g

    assert abs(D(np.array(r["costate_final"]))[0] - r["cost"]) < 1e-12
    q, val = maximize(D, np.array([0.3, 0.1]))
    assert abs(val - r["cost"]) < 1e-10
    assert np.abs(q - r["costate_final"]).max() < 1e-6


# --------------------------------------------------------------------------------------------
# 12. ball_min_time
# --------------------------------------------------------------------------------------------

BALL_CASES = [{}, dict(gamma=2.0)]


def planar_rhs(gamma, thrust=True):
    """Full state-costate field y = (r, v, l_r, l_v, int ||u||) of r'' = u with the ball maximizer
    (thrust) or u = 0 (coast); costates by l' = -dH/dx."""
    def rhs(t, y):
        lv = y[6:8]
        u = gamma * lv / np.linalg.norm(lv) if thrust else np.zeros(2)
        return [y[2], y[3], u[0], u[1], 0.0, 0.0, -y[4], -y[5], float(np.linalg.norm(u))]
    return rhs


def planar_H(y, u, L):
    return y[4] * y[2] + y[5] * y[3] + y[6] * u[0] + y[7] * u[1] - L


def ball_max_check(y, gamma, H, lagrange):
    """H at the reference control is the maximum over the ball (sampled on its boundary and inside)."""
    ang = np.linspace(0, 2 * np.pi, 73)
    for rad in (0.0, 0.5 * gamma, gamma):
        for a in ang:
            uu = rad * np.array([math.cos(a), math.sin(a)])
            assert planar_H(y, uu, lagrange(uu)) <= H + 1e-12


def test_ball_expected_values():
    """The issue's values (12 digits)."""
    r = R.ball_min_time()
    assert r["tf"] == pytest.approx(2.752748182618, abs=2e-12)
    assert r["costate0"] == pytest.approx([0.537507710984, -0.907393608077, 0.907393608077, -1.677732760649],
                                          abs=2e-12)


@pytest.mark.parametrize("p", BALL_CASES)
def test_ball_integration(p):
    r = R.ball_min_time(**p)
    gamma = p.get("gamma", 1.0)
    sol = ivp(planar_rhs(gamma), (0, r["tf"]), [*r["initial_state"], *r["costate0"], 0.0], dense_output=True)
    y = sol.y[:, -1]
    assert np.abs(y[:4] - r["final_state"]).max() < 1e-10
    assert np.abs(y[4:8] - r["costate_final"]).max() < 1e-10
    assert abs(gamma * np.linalg.norm(y[6:8]) - 1) < 1e-10           # H(tf) = 0 with v(tf) = 0
    for t, yy in zip(interior(0, r["tf"], 30), sol.sol(interior(0, r["tf"], 30)).T):
        u = gamma * yy[6:8] / np.linalg.norm(yy[6:8])
        H = planar_H(yy, u, 1.0)
        assert abs(H) < 1e-10                                          # H == 0
        ball_max_check(yy, gamma, H, lambda uu: 1.0)
        assert np.allclose(yy[:4], r["state"](t), atol=1e-10)
        assert np.allclose(u, r["control"](t), atol=1e-10)
    assert gamma * r["min_norm_lambda_v"] > 0.05                     # lambda scales as 1/gamma


@pytest.mark.parametrize("p", BALL_CASES)
def test_ball_support_function(p):
    """Minimum time from the reachable set alone, no costate equations: the target is reachable at
    T iff p.d(T) <= gamma int_0^T ||(T - t) p_r + p_v|| dt for all p (the support function of the
    reachable set), i.e. iff f(T) = min_{p.d(T) = 1} gamma int ||...|| >= 1.  brentq on f(T) = 1
    gives tf; the minimizing p, scaled by H(tf) = 0 (gamma ||l_v(tf)|| = 1), is lambda(tf)."""
    from scipy.linalg import null_space
    from scipy.optimize import brentq, minimize

    r = R.ball_min_time(**p)
    gamma = p.get("gamma", 1.0)
    x0, xT = np.array(r["initial_state"]), np.array(r["final_state"])

    def d_of(T):
        return np.concatenate([xT[:2] - x0[:2] - x0[2:] * T, xT[2:] - x0[2:]])

    def f(T, full=False):
        d = d_of(T)
        base, N = d / (d @ d), null_space(d[None, :])

        def sigma(q):
            pp = base + N @ q
            pr, pv = pp[:2], pp[2:]
            w = lambda s: s * pr + pv  # noqa: E731
            val = gamma * _quad(lambda s: np.linalg.norm(w(s)), 0, T)
            g = np.array([gamma * _quad(lambda s, k=k: (s if k < 2 else 1.0) * w(s)[k % 2] / np.linalg.norm(w(s)),
                                        0, T) for k in range(4)])
            return val, N.T @ g

        res = minimize(sigma, np.zeros(3), jac=True, method="BFGS", options=dict(gtol=1e-13))
        return (res.fun, base + N @ res.x) if full else res.fun - 1.0

    T = brentq(f, 0.8 * r["tf"], 1.25 * r["tf"], xtol=1e-13)
    assert abs(T - r["tf"]) < 1e-9
    _, pp = f(T, full=True)
    lam_f = pp / (gamma * np.linalg.norm(pp[2:]))
    assert np.abs(lam_f - r["costate_final"]).max() < 1e-6


@pytest.mark.parametrize("guess", [[0.3, -0.5, 0.5, -1.0, 2.5], [1.0, 0.0, 0.0, -1.0, 3.5],
                                   [0.5, -1.0, 1.0, -2.0, 2.0]])
def test_ball_guess_independence(guess):
    r, g = R.ball_min_time(), R.ball_min_time(guess=guess)
    assert abs(g["tf"] - r["tf"]) < 1e-10
    assert np.abs(np.array(g["costate0"]) - r["costate0"]).max() < 1e-10


# --------------------------------------------------------------------------------------------
# 13. time_varying_gain
# --------------------------------------------------------------------------------------------

TVG_CASES = [{}, dict(xf=-0.7, tf=1.6)]


@pytest.mark.parametrize("p", TVG_CASES)
def test_tvg_integration(p):
    r = R.time_varying_gain(**p)
    T = r["tf"]

    def rhs(t, y):  # y = (x, l, J); u = l t maximizes H = l t u - u^2/2; l' = -dH/dx = 0
        u = y[1] * t
        return [t * u, 0.0, 0.5 * u * u]

    sol = ivp(rhs, (0, T), [0.0, *r["costate0"], 0.0], dense_output=True)
    assert abs(sol.y[0, -1] - r["final_state"][0]) < 1e-12
    assert abs(sol.y[2, -1] - r["cost"]) < 1e-12
    for t in interior(0, T, 11):
        x, lam, _ = sol.sol(t)
        u = lam * t
        H = lam * t * u - u * u / 2
        assert abs(H - r["hamiltonian_at"](t)) < 1e-12
        assert abs(x - r["state"](t)[0]) < 1e-12 and abs(u - r["control"](t)) < 1e-12
    if not p:
        assert r["cost"] == 1.5 and r["costate0"] == [3.0]


@pytest.mark.parametrize("p", TVG_CASES)
def test_tvg_solve_bvp_and_lower_bound(p):
    """solve_bvp on the non-autonomous Hamiltonian BVP, and the Cauchy-Schwarz bound: admissible
    controls u = u* + delta (int t delta = 0) cost more."""
    r = R.time_varying_gain(**p)
    T, xf = r["tf"], r["final_state"][0]
    ts = np.linspace(0, T, 21)
    sol = solve_bvp(lambda t, y: np.vstack([t * t * y[1], 0 * t]), lambda a, b: [a[0], b[0] - xf], ts,
                    np.zeros((2, ts.size)), tol=1e-10)
    assert sol.success
    assert abs(sol.sol(0.0)[1] - r["costate0"][0]) < 1e-9
    for k in (1, 2, 3):
        c = _quad(lambda s, k=k: s * math.cos(k * s), 0, T) * 3 / T**3

        def delta(t, k=k, c=c):
            return math.cos(k * t) - c * t

        assert abs(_quad(lambda t, d=delta: t * d(t), 0, T)) < 1e-12
        J = _quad(lambda t, d=delta: 0.5 * (r["control"](t) + d(t)) ** 2, 0, T)
        assert J > r["cost"] + 1e-6


# --------------------------------------------------------------------------------------------
# 14. fuel_transfer
# --------------------------------------------------------------------------------------------

FUEL_CASES = [{}, dict(gamma=1.5, tf=2.5, vy0=0.3)]


def fuel_flow(l0, x0, gamma, tf):
    """The full state-costate flow from (x0, lambda(0)) alone: thrust where ||l_v|| > 1, coast where
    < 1, switched at the events ||l_v|| = 1 (found by solve_ivp); returns the arcs."""
    def ev(t, y):
        return np.linalg.norm(y[6:8]) - 1.0
    ev.terminal = True
    y, t, arcs = np.array([*x0, *l0, 0.0]), 0.0, []
    thrust = np.linalg.norm(y[6:8]) > 1
    # a thrust arc ends where ||l_v|| falls through 1, a coast arc where it rises through 1: the
    # direction keeps the restart on the level from finding the crossing just made again (and
    # toggling forever); ||l_v||^2 is a quadratic in t, so at most three arcs
    while t < tf and len(arcs) < 3:
        ev.direction = -1.0 if thrust else 1.0
        sol = ivp(planar_rhs(gamma, thrust), (t, tf), y, events=ev, dense_output=True)
        arcs.append((sol, thrust, t, sol.t[-1]))
        y, t = sol.y[:, -1], sol.t[-1]
        if sol.status != 1:
            break
        thrust = not thrust
    return arcs


def test_fuel_expected_values():
    r = R.fuel_transfer()
    assert r["cost"] == pytest.approx(1.11821037421, abs=1e-10)
    assert r["switching_times"] == pytest.approx([0.704146767639, 2.585936393424], abs=1e-10)
    assert r["residual"] < 1e-12


@pytest.mark.parametrize("p", FUEL_CASES)
def test_fuel_integration_with_events(p):
    r = R.fuel_transfer(**p)
    gamma = p.get("gamma", 1.0)
    arcs = fuel_flow(r["costate0"], r["initial_state"], gamma, r["tf"])
    assert [a[1] for a in arcs] == [True, False, True]                 # thrust-coast-thrust, two switches
    assert np.abs(np.array([a[2] for a in arcs[1:]]) - r["switching_times"]).max() < 1e-10
    y = arcs[-1][0].y[:, -1]
    assert np.abs(y[:4] - r["final_state"]).max() < 1e-10
    assert np.abs(y[4:8] - r["costate_final"]).max() < 1e-10
    assert abs(y[8] - r["cost"]) < 1e-10
    lag = lambda uu: float(np.linalg.norm(uu))  # noqa: E731
    angles = []
    for sol, thrust, ta, tb in arcs:
        for t, yy in zip(interior(ta, tb, 15), sol.sol(interior(ta, tb, 15)).T):
            n = np.linalg.norm(yy[6:8])
            assert bool(n > 1) == bool(thrust)                          # the sign of ||l_v|| - 1
            u = gamma * yy[6:8] / n if thrust else np.zeros(2)
            H = planar_H(yy, u, lag(u))
            assert abs(H - r["hamiltonian"]) < 1e-10
            ball_max_check(yy, gamma, H, lag)
            assert np.allclose(yy[:4], r["state"](t), atol=1e-10)
            if thrust:
                angles.append(math.atan2(u[1], u[0]))
    # not collinear: the thrust direction turns on each thrust arc, by more than a degree (4.5 to 11
    # degrees in these cases; a collinear transfer would keep it to rounding)
    assert np.ptp(angles[:15]) > 0.0175 and np.ptp(angles[15:]) > 0.0175
    assert r["min_norm_lambda_v"] > 0.3


@pytest.mark.parametrize("p", FUEL_CASES)
def test_fuel_duality(p):
    """The Lagrange dual maximized afresh by BFGS from a crude start (no ODE): its value is the
    reference cost and its maximizer lambda(tf); at the reference lambda(tf) the duality gap is
    zero (the reference control, admissible by the integration test, is the global minimum)."""
    r = R.fuel_transfer(**p)
    gamma, T = p.get("gamma", 1.0), r["tf"]
    x0, xT = np.array(r["initial_state"]), np.array(r["final_state"])
    d = np.concatenate([xT[:2] - x0[:2] - x0[2:] * T, xT[2:] - x0[2:]])
    D = lambda q: planar_dual(q, d, T, gamma)  # noqa: E731
    assert abs(D(np.array(r["costate_final"]))[0] - r["cost"]) < 1e-12
    q, val = maximize(D, np.array([0.5, 0.0, 0.0, 0.5]))
    assert abs(val - r["cost"]) < 1e-10
    assert np.abs(q - r["costate_final"]).max() < 1e-6


@pytest.mark.parametrize("guess", [[0.4, -0.7, -1.4, -1.5, 2.4, 2.7], [0.3, 0.7, 0.1, 1.3, 0.01, 2.45],
                                   [-0.5, -1.0, -0.2, 0.9, 0.2, 0.7], [2.0, 0.0, 2.0, 0.0, 1.0, 2.0]])
def test_fuel_guess_independence(guess):
    r, g = R.fuel_transfer(), R.fuel_transfer(guess=guess)
    assert np.abs(np.array(g["costate0"]) - r["costate0"]).max() < 1e-10
    assert np.abs(np.array(g["switching_times"]) - r["switching_times"]).max() < 1e-10


# --------------------------------------------------------------------------------------------
# 15-18. path constraints
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("l", [0.1, 0.14, 1.0 / 6.0, 0.2, 0.23])
def test_bryson_by_integration(l):
    """The closed-form control, integrated by solve_ivp: the end point, the cost by quadrature,
    the bound reached and never exceeded; lambda(0) = (-u'(0), u(0)) (lambda2 = u, lambda1' = 0
    on a free arc)."""
    r = R.bryson(l)
    u = r["control"]
    cuts = [0.0, *r["switching_times"], 1.0]
    y = np.array([0.0, 1.0])
    peak = -np.inf
    for a, b in zip(cuts[:-1], cuts[1:]):
        sol = ivp(lambda t, w: [w[1], u(t)], (a, b), y, dense_output=True)
        peak = max(peak, max(sol.sol(t)[0] for t in np.linspace(a, b, 201)))
        y = sol.y[:, -1]
        for t in interior(a, b, 5):
            assert np.allclose(sol.sol(t), r["state"](t), atol=1e-10)
    assert np.allclose(y, [0.0, -1.0], atol=1e-10)
    cost = sum(quad(lambda t: u(t) ** 2 / 2, a, b, epsabs=1e-13)[0] for a, b in zip(cuts[:-1], cuts[1:]))
    assert abs(cost - r["cost"]) < 1e-10
    assert peak <= l + 1e-10 and peak >= l - 1e-10
    h = 1e-6
    assert abs(-(u(h) - u(0.0)) / h - r["costate0"][0]) < 1e-4 * max(1.0, abs(r["costate0"][0]))
    assert abs(u(0.0) - r["costate0"][1]) < 1e-12


@pytest.mark.parametrize("v_max", [0.5, 0.8])
def test_velocity_limited_by_integration(v_max):
    r = R.velocity_limited(v_max)
    t1, t2 = r["switching_times"]
    lam1, lam20 = r["costate0"]
    y = np.array([0.0, 0.0])
    for (a, b), uu in zip([(0, t1), (t1, t2), (t2, r["tf"])], (1.0, 0.0, -1.0)):
        y = ivp(lambda t, w, uu=uu: [w[1], uu], (a, b), y).y[:, -1]
    assert np.allclose(y, [2.0, 0.0], atol=1e-10)
    lam2 = lambda t: lam20 - lam1 * t if t <= t1 else (0.0 if t <= t2 else -lam1 * (t - t2))  # noqa: E731
    for t in interior(0, r["tf"], 31):          # H = lambda1 x2 + lambda2 u - 1 = 0 on every arc
        x2 = min(t, v_max) if t <= t2 else v_max - (t - t2)
        uu = 1.0 if t < t1 else (0.0 if t < t2 else -1.0)
        assert abs(lam1 * x2 + lam2(t) * uu - 1.0) < 1e-12
    assert abs(r["mu"] - lam1) < 1e-15


@pytest.mark.parametrize("T", [2.0, 3.0])
def test_mixed_constraint_regulator_by_integration(T):
    """The state-costate ODEs integrated from lambda(0): on the boundary the closed-loop
    Hamiltonian's (x' = -x/2, lambda' = lambda/2 + 5x/4), then the free ones (x' = lambda,
    lambda' = x): lambda(T) = 0, u continuous at t1, nu >= 0, the cost by quadrature."""
    r = R.mixed_constraint_regulator(T)
    t1 = r["switching_times"][0]
    a = ivp(lambda t, w: [-w[0] / 2, w[1] / 2 + 1.25 * w[0], (w[0] ** 2 + w[0] ** 2 / 4) / 2],
            (0, t1), [1.0, r["costate0"][0], 0.0])
    x1, l1, c1 = a.y[:, -1]
    assert abs(l1 - (-x1 / 2)) < 1e-11            # u = lambda after the exit equals -x/2
    b = ivp(lambda t, w: [w[1], w[0], (w[0] ** 2 + w[1] ** 2) / 2], (t1, T), [x1, l1, 0.0])
    assert abs(b.y[1, -1]) < 1e-10
    assert abs(c1 + b.y[2, -1] - r["cost"]) < 1e-11
    for t in interior(0, t1, 11):
        assert r["nu"](t) >= 0
        assert np.allclose(r["costate"](t), ivp(lambda s, w: [-w[0] / 2, w[1] / 2 + 1.25 * w[0]], (0, t),
                                                  [1.0, r["costate0"][0]]).y[1, -1], atol=1e-11)
