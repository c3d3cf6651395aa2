"""The arc-duration problem, its KKT point and sensitivities, on problems with independent answers.

References: sympy derivatives of composed rotations (a harmonic oscillator whose arcs are exact
rotations); the double integrator solved by hand (durations, multipliers, Hessian, dt_f/dq);
a fixed-time double integrator with a linear state cost solved by hand (Bolza cost with a cost
state, the sum xi = T constraint, mu = H); lunar_landing (Meditch's closed form in
tests/references.py: Mayer cost, free final mass, free t_f); the KKT multipliers against the
shooting costates at t_f; a KKT point that is a maximizer (SSC must fail), checked by the
costate integrated with scipy's expm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from pmp_shoot import Control, Problem, free
from pmp_shoot.analysis import ArcProblem, kkt_sensitivities, second_order_test
from pmp_shoot.analysis.sensitivity import finite_difference_check
from pmp_shoot.errors import StructureError
from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.models import double_integrator, double_integrator_free_speed, harmonic_lq, lunar_landing
from pmp_shoot.shooting.solve import shoot
from tests import references as R

# -- a small problem with closed-form arcs: x1' = x2, x2' = -x1 + u (rotations about (u, 0)) ----
_x1, _x2, _u = sp.symbols("x1 x2 u", real=True)
_b, _a1, _a2 = sp.symbols("b a1 a2", real=True)
OSCILLATOR = Problem(name="oscillator_test", states=(_x1, _x2), controls=(Control(_u, -_b, _b),),
                     dynamics=(_x2, -_x1 + _u), lagrange=1, final_time=free(guess=5.0), initial=(_a1, _a2),
                     final=(0, 0), parameters={_b: 1.0, _a1: 3.0, _a2: 0.0})

# -- fixed t_f, running cost -x1 (a cost state), x1(T) free, x2(T) = 0 ---------------------------
_T = sp.Symbol("T", real=True)
LINEAR_COST = Problem(name="linear_cost_test", states=(_x1, _x2), controls=(Control(_u, -1, 1),),
                      dynamics=(_x2, _u), lagrange=-_x1, final_time=_T, initial=(0, 0), final=(free, 0),
                      parameters={_T: 2.0}, conditions=[_T > 0])


# -- the double integrator's target stated as a terminal manifold psi = (x1, x2) on a free final state
MANIFOLD = Problem(name="di_manifold_test", states=(_x1, _x2), controls=(Control(_u, -_b, _b),), dynamics=(_x2, _u),
                   lagrange=1, final_time=free(guess=2.0), initial=(-1, 0), final=(free, free),
                   terminal_manifold=(_x1, _x2), parameters={_b: 1.0}, conditions=[_b > 0])


def _rotate(w, s, T):
    """Exact flow of the oscillator with u = s for time T (sympy or numpy values)."""
    cos, sin = (sp.cos, sp.sin) if isinstance(T, sp.Basic) else (np.cos, np.sin)
    d0, d1 = w[0] - s, w[1]
    return [s + cos(T) * d0 + sin(T) * d1, -sin(T) * d0 + cos(T) * d1]


def _oscillator_start(signs, xi):
    w = [0.0, 0.0]
    for s, T in zip(signs[::-1], xi[::-1]):
        w = _rotate(w, s, -T)
    return w


@pytest.fixture(scope="module")
def oscillator():
    return HamiltonianFlow(OSCILLATOR)


def test_first_and_second_derivatives_against_closed_form(oscillator):
    """S and T against sympy derivatives of the composed rotations."""
    signs = [1.0, -1.0, 1.0]
    xi_num = np.array([0.7, np.pi, 1.3])
    a1, a2 = _oscillator_start(signs, xi_num)
    xs = sp.symbols("xi1:4", real=True)
    w = [sp.Float(a1), sp.Float(a2)]
    for s, T in zip(signs, xs):
        w = _rotate(w, s, T)
    subs = dict(zip(xs, xi_num))
    S_ref = np.array([[float(sp.diff(wa, x).subs(subs)) for x in xs] for wa in w])
    T_ref = np.array([[[float(sp.diff(wa, x, y).subs(subs)) for y in xs] for x in xs] for wa in w])
    P = ArcProblem(oscillator.with_parameters({"a1": a1, "a2": a2}), np.array(signs)[:, None])
    ev = P.evaluate(xi_num, order=2)
    assert ev.ok
    assert np.max(np.abs(ev.w_end)) < 1e-11
    assert np.max(np.abs(ev.S - S_ref)) < 1e-11
    assert np.max(np.abs(ev.T - T_ref)) < 1e-10


def test_ssc_fail_at_a_maximizer(oscillator):
    """Structure (+, -, +), durations (0.5, pi, 3.5): a KKT point whose last arc is longer than
    pi (phi changes sign inside it, so the maximum condition fails there): a local maximizer of
    the arc problem, the projected Hessian must be negative.  The same structure with a last
    arc of 0.5 is a strict minimizer and satisfies the sign test."""
    signs = np.array([[1.0], [-1.0], [1.0]])
    results = {}
    for last in (0.5, 3.5):
        xi = np.array([0.5, np.pi, last])
        a1, a2 = _oscillator_start(signs[:, 0], xi)
        P = ArcProblem(oscillator.with_parameters({"a1": a1, "a2": a2}), signs)
        sol = P.solve(xi + np.array([0.01, -0.02, 0.01]))
        assert sol.converged, sol.reason
        assert np.max(np.abs(sol.xi - xi)) < 1e-9
        rep = second_order_test(sol)
        # the costate from lambda(t_f) backwards, independently (lambda' = -A^T lambda): phi = lambda_2
        # must keep the sign of u inside every arc
        A = np.array([[0.0, 1.0], [-1.0, 0.0]])
        t_end = np.cumsum(sol.xi)
        wrong = 0
        for k in range(3):
            for tau in np.linspace(0.0, sol.xi[k], 200)[1:-1]:
                lam = scipy.linalg.expm(A.T * (t_end[-1] - (t_end[k] - tau))) @ sol.costate_tf
                wrong += int(signs[k, 0] * lam[1] <= 0)
        results[last] = (rep, wrong)
    ok_rep, ok_wrong = results[0.5]
    bad_rep, bad_wrong = results[3.5]
    assert ok_rep.positive_definite and ok_wrong == 0
    assert not bad_rep.positive_definite and bad_rep.eigenvalues_durations[0] < -0.1
    assert bad_wrong > 0


def test_double_integrator_closed_form():
    """By hand, from (x10, 0) = (-1, 0) with u = +1 for xi1, -1 for xi2 (b = 1):
    x1(t_f) = -1 + xi1^2/2 + xi1 xi2 - xi2^2/2, x2(t_f) = xi1 - xi2, so S = [[xi1 + xi2, xi1 - xi2],
    [1, -1]] and the Hessian of L = xi1 + xi2 + nu . x(t_f) is nu1 [[1, 1], [1, -1]]; the KKT point
    xi = (1, 1), lambda(t_f) = -nu = (1, -1) (tests/references.py); t_f = 2 sqrt(-x10/b)."""
    flow = HamiltonianFlow(double_integrator.PROBLEM)
    P = ArcProblem(flow, np.array([[1.0], [-1.0]]), sensitivity=("b", "x10"))
    sol = P.solve([0.8, 1.3])
    ref = R.double_integrator()
    assert sol.converged, sol.reason
    assert np.allclose(sol.xi, [1.0, 1.0], atol=1e-12)
    assert np.allclose(sol.costate_tf, ref["costate_final"], atol=1e-12)
    assert np.allclose(-sol.nu, ref["costate_final"], atol=1e-12)
    ev = P.evaluate(sol.xi, order=2)
    assert np.allclose(ev.S, [[2.0, 0.0], [1.0, -1.0]], atol=1e-12)
    assert np.allclose(sol.hessian, sol.nu[0] * np.array([[1.0, 1.0], [1.0, -1.0]]), atol=1e-11)
    rep = second_order_test(sol)
    assert rep.kernel_dimension == 0 and rep.positive_definite
    sens = kkt_sensitivities(P, sol)
    # d/db 2 sqrt(-x10/b) = -sqrt(-x10) b^{-3/2} = -1;  d/dx10 = -1 / (b sqrt(-x10/b)) = -1
    assert np.allclose(sens.dtf, [-1.0, -1.0], atol=1e-10)
    assert np.allclose(sens.dt[0], [-0.5, -0.5], atol=1e-10)
    assert np.allclose(sens.envelope, sens.dtf, atol=1e-10)
    assert sens.to_dict()["b"]["envelope_dtf"] == pytest.approx(-1.0, abs=1e-10)


def test_fixed_time_bolza_closed_form():
    """x1' = x2, x2' = u, |u| <= 1, x(0) = 0, x2(T) = 0, x1(T) free, min -int x1 dt, T fixed.
    By hand: lambda1 = T - t, lambda2 = -(T t - t^2/2 - 3 T^2/8): one switch (+1 to -1) at T/2,
    J = -T^3/8, lambda(T) = (0, -T^2/8) (so nu = T^2/8), H = mu = 3 T^2/8; dJ/dT = -3 T^2/8,
    dt_s/dT = 1/2, dmu/dT = 3 T/4.  The KKT costates also equal the shooting costates at T."""
    T = 2.0
    flow = HamiltonianFlow(LINEAR_COST, {"T": T})
    P = ArcProblem(flow, np.array([[1.0], [-1.0]]), sensitivity=("T",))
    assert P.cost_state and P.rows == 1
    sol = P.solve([0.7, 1.3])
    assert sol.converged, sol.reason
    assert np.allclose(sol.xi, [T / 2, T / 2], atol=1e-12)
    assert sol.cost == pytest.approx(-T ** 3 / 8, abs=1e-12)
    assert np.allclose(sol.costate_tf, [0.0, -T ** 2 / 8], atol=1e-12)
    assert sol.mu == pytest.approx(3 * T ** 2 / 8, abs=1e-12)
    sens = kkt_sensitivities(P, sol)
    assert sens.dcost[0] == pytest.approx(-3 * T ** 2 / 8, abs=1e-10)
    assert sens.envelope[0] == pytest.approx(-3 * T ** 2 / 8, abs=1e-10)
    assert sens.dt[0, 0] == pytest.approx(0.5, abs=1e-10) and sens.dtf[0] == pytest.approx(1.0, abs=1e-12)
    assert sens.dmu[0] == pytest.approx(3 * T / 4, abs=1e-10)
    fd = finite_difference_check(P, sol, sens)
    assert fd["T"]["max_abs_error_dt"] < 1e-8
    assert fd["T"]["dcost_fd"] == pytest.approx(-3 * T ** 2 / 8, abs=1e-7)
    # cross-check: shooting (event-driven, fixed t_f) reaches the same costates at T and H = mu
    ext = shoot(flow, [1.0, 0.5], None)
    assert ext.converged, ext.reason
    y = flow(np.r_[flow.x0, ext.costate0], 0.0, T).y
    assert np.max(np.abs(y[2:] - sol.costate_tf)) < 1e-9
    assert abs(flow.hamiltonian(np.r_[flow.x0, ext.costate0]) - sol.mu) < 1e-9
    assert second_order_test(sol).jacobian_shape == (2, 2)


def test_lunar_landing_mayer_cost_free_final_mass():
    """Meditch's soft landing (tests/references.py): free fall then full thrust, t_f free,
    J = -m(t_f) with m(t_f) free (multipliers for h, v only); lambda(t_f) = -(dg/dx + dC/dx^T nu)
    has lambda_m(t_f) = 1 and equals the reference costate and the shooting costate at t_f;
    dt_f/dh0 against central differences of the closed form."""
    ref = R.lunar_landing()
    flow = HamiltonianFlow(lunar_landing.PROBLEM)
    P = ArcProblem(flow, np.array([[-1.0], [1.0]]), sensitivity=("h0",))
    assert P.rows == 2 and not P.cost_state and P.L0 == 0.0
    sol = P.solve([ref["ts"] * 1.05, ref["thrust_duration"] * 0.95])
    assert sol.converged, sol.reason
    assert sol.switching_times[0] == pytest.approx(ref["ts"], abs=1e-10)
    assert sol.tf == pytest.approx(ref["tf"], abs=1e-10)
    assert sol.cost == pytest.approx(ref["cost"], abs=1e-11)
    assert np.max(np.abs(sol.costate_tf - ref["costate_final"])) < 1e-9
    assert sol.costate_tf[2] == pytest.approx(1.0, abs=1e-12)
    ext = shoot(flow, ref["costate0"], ref["tf"])
    assert ext.converged, ext.reason
    r = flow(np.r_[flow.x0, ext.costate0], 0.0, ext.tf)
    assert np.max(np.abs(r.y[3:] - sol.costate_tf)) < 1e-9
    sens = kkt_sensitivities(P, sol)
    h = 1e-5
    dtf = (R.lunar_landing(h0=1 + h)["tf"] - R.lunar_landing(h0=1 - h)["tf"]) / (2 * h)
    dcost = (R.lunar_landing(h0=1 + h)["cost"] - R.lunar_landing(h0=1 - h)["cost"]) / (2 * h)
    assert sens.dtf[0] == pytest.approx(dtf, abs=1e-7)
    assert sens.dcost[0] == pytest.approx(dcost, abs=1e-7)
    assert sens.envelope[0] == pytest.approx(sens.dcost[0], abs=1e-9)


def test_free_final_component_and_terminal_manifold():
    """double_integrator_free_speed (x2(t_f) free: one row, lambda2(t_f) = 0) and the double
    integrator's target written as psi = (x1, x2) = 0 on a free final state (two manifold rows):
    the KKT costates are the references' lambda(t_f)."""
    ref = R.double_integrator_free_speed()
    P = ArcProblem(HamiltonianFlow(double_integrator_free_speed.PROBLEM), np.array([[1.0]]))
    assert P.rows == 1
    sol = P.solve([1.2])
    assert sol.converged, sol.reason
    assert sol.tf == pytest.approx(ref["tf"], abs=1e-12)
    assert np.allclose(sol.costate_tf, ref["costate_final"], atol=1e-12)
    ref = R.double_integrator()
    P = ArcProblem(HamiltonianFlow(MANIFOLD), np.array([[1.0], [-1.0]]))
    assert P.rows == 2 and P.boundary.labels[0].startswith("psi1")
    sol = P.solve([0.8, 1.3])
    assert sol.converged, sol.reason
    assert np.allclose(sol.xi, [1.0, 1.0], atol=1e-12)
    assert np.allclose(sol.costate_tf, ref["costate_final"], atol=1e-12)


def test_refusals():
    with pytest.raises(StructureError, match="bang controls only"):
        ArcProblem(HamiltonianFlow(harmonic_lq.PROBLEM), np.array([[1.0]]))
    flow = HamiltonianFlow(double_integrator.PROBLEM)
    with pytest.raises(StructureError, match="N x 1"):
        ArcProblem(flow, np.ones((2, 2)))
    with pytest.raises(StructureError, match=r"\+1 or -1"):
        ArcProblem(flow, np.array([[1.0], [0.5]]))
    P = ArcProblem(flow, np.array([[1.0], [-1.0]]))
    assert not P.evaluate([1.0, -1.0], order=1).ok        # a negative duration is reported, not integrated
    assert math.isfinite(P.evaluate([1.0, 1.0], order=0).w_end[0])


def test_elimination_bases_against_hand_computed_reduced_hessians():
    """H = diag(1, 2, 3) on w0 + w1 + w2 = 0: eliminating w0, w1 or w2 gives the reduced Hessians
    [[3, 1], [1, 4]], [[3, 2], [2, 5]], [[4, 3], [3, 5]] (by hand), smallest eigenvalues
    (7 - sqrt 5)/2, 4 - sqrt 5, (9 - sqrt 37)/2: all positive (the inertia does not depend on
    the basis), all different (the value does); a singular A_B is skipped."""
    from pmp_shoot.analysis.ssc import elimination_eigenvalues, projected_hessian

    H, A = np.diag([1.0, 2.0, 3.0]), np.array([[1.0, 1.0, 1.0]])
    got = dict(elimination_eigenvalues(H, A))
    want = {(0,): (7 - math.sqrt(5)) / 2, (1,): 4 - math.sqrt(5), (2,): (9 - math.sqrt(37)) / 2}
    assert set(got) == set(want) and all(abs(got[k] - want[k]) < 1e-12 for k in want)
    orth = np.linalg.eigvalsh(projected_hessian(H, A)[0])[0]
    assert all(abs(orth - v) > 0.03 for v in want.values())      # orthonormal: 1.4226 (closest 1.4586)
    indefinite = elimination_eigenvalues(np.diag([1.0, -5.0, 1.0]), A)
    assert len(indefinite) == 3 and all(e < 0 for _, e in indefinite)
    assert [b for b, _ in elimination_eigenvalues(H, np.array([[1.0, 0.0, 0.0]]))] == [(0,)]
