"""The convergence test is relative to the problem's scales (issue 20, item 3).

The minimum-energy double integrator from (a, 0) to the origin in t_f = 1 has the closed form
lambda(0) = (-12 a, -6 a), cost 6 a^2 (u = lambda2 = -6 a + 12 a t): for a = -1e6 the costates are
1.2e7 and the residual's rounding floor is ~1e-9 in absolute terms, above the absolute 1e-10.  The
scaled test |S| <= tol max(1, |y(0)|, |y at the nodes|) accepts the exact extremal there, says the
tolerance it used, and still refuses a point that is not an extremal; at unit scale it is the
absolute test it always was.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from pmp_shoot import solve
from pmp_shoot.models.double_integrator_energy import PROBLEM as DI
from pmp_shoot.shooting.explore import left_guess, left_guess_text
from pmp_shoot.shooting.newton import RESIDUAL_TOL, NewtonOptions, newton


@pytest.mark.parametrize("a", [-1e6, -3e4])
def test_large_scales_converge_to_the_closed_form(a):
    exact = np.array([-12 * a, -6 * a])
    ext = solve(DI, {"costate0": list(exact * (1 + 1e-3)), "tf": 1.0}, parameters={"x10": a})
    assert ext.converged, ext.reason
    np.testing.assert_allclose(ext.costate0, exact, rtol=1e-11)
    assert ext.cost == pytest.approx(6 * a * a, rel=1e-11)
    scale = ext.extra["tolerance"]["scale"]
    assert scale >= abs(a) and ext.extra["tolerance"]["tolerance"] == pytest.approx(RESIDUAL_TOL * scale)
    assert "scale" in ext.reason


def test_the_scale_is_the_largest_state_or_costate():
    """From (-1, 0): lambda(0) = (12, 6) is the largest value at t = 0 and at the nodes."""
    ext = solve(DI, {"costate0": [11.0, 5.0], "tf": 1.0})
    assert ext.converged
    np.testing.assert_allclose(ext.costate0, [12.0, 6.0], rtol=1e-12)
    assert ext.extra["tolerance"]["scale"] == pytest.approx(12.0, rel=1e-9)
    assert ext.residual_norm <= ext.extra["tolerance"]["tolerance"]


def test_the_scaled_test_refuses_what_is_not_a_solution():
    """S(z) = z - 1e6 (one unknown, scale 1e6): a point 1e-3 away is not accepted although the
    absolute error is tiny against the scale 1e6 x 1e-10 = 1e-4 ... it is 1e-3 > 1e-4."""
    def fun(z):
        return z - 1e6, np.eye(1)

    rep = newton(fun, np.array([1e6 + 1e-3]), NewtonOptions(max_iter=0, polish=0, scale=lambda z: abs(z[0])))
    assert not rep.converged and rep.tolerance == pytest.approx(1e-4, rel=1e-6)
    rep = newton(fun, np.array([1e6 + 1e-3]), NewtonOptions(max_iter=5, polish=0, scale=lambda z: abs(z[0])))
    assert rep.converged and rep.residual_norm <= 1e-4
    rep = newton(fun, np.array([1e6 + 1e-3]), NewtonOptions(max_iter=0, polish=0))      # no scale: absolute
    assert not rep.converged and rep.tolerance == RESIDUAL_TOL


def _stub(converged, costate0, tf, cost, residual, tolerance=1e-10):
    return SimpleNamespace(converged=converged, costate0=costate0, tf=tf, cost=cost, residual_norm=residual,
                           extra={"tolerance": {"tolerance": tolerance}})


def test_a_route_that_leaves_the_guess_extremal_says_so(monkeypatch):
    """Newton from the guess stalls at |S| = 1.7e-10 (above 1e-10) on one extremal; the chain's
    next route returns another: the result records both and the log says it."""
    import pmp_shoot.solver as solver
    from pmp_shoot.flow import HamiltonianFlow
    from pmp_shoot.solution.guess import Guess

    flow = HamiltonianFlow(DI)
    stalled = solve(DI, {"costate0": [11.0, 5.0], "tf": 1.0})
    stalled.converged, stalled.residual_norm = False, 1.7e-10
    other = solve(DI, {"costate0": [24.0, 12.0], "tf": 1.0}, parameters={"x10": -2.0})   # another answer
    monkeypatch.setattr(solver, "_ROUTE_FUNCTIONS", {
        "newton": lambda f, g, o: stalled, "structure": lambda f, g, o: stalled,
        "transcription": lambda f, g, o: stalled, "multistart": lambda f, g, o: other})
    lines = []
    ext = solver.solve_from_guess(DI, Guess(costate0=[11.0, 5.0], tf=1.0), flow, solver.SolveOptions(),
                                  log=lines.append)
    assert ext is other and ext.extra["route"] == "multistart"
    left = ext.extra["left_guess"]
    np.testing.assert_allclose(left["guess_newton"]["costate0"], [12.0, 6.0], rtol=1e-9)
    np.testing.assert_allclose(left["returned"]["costate0"], [24.0, 12.0], rtol=1e-9)
    assert any("returned another extremal than the one the guess leads to" in s for s in lines)


def test_no_word_when_the_guess_newton_was_far_or_the_same():
    near = _stub(False, [12.0, 6.0], 1.0, 6.0, 1.7e-10)
    assert left_guess(near, _stub(True, [12.0, 6.0 + 1e-9], 1.0, 6.0, 1e-13)) is None      # the same extremal
    assert left_guess(_stub(False, [3.0, 1.0], 1.0, 9.0, 1e-2), _stub(True, [12.0, 6.0], 1.0, 6.0, 1e-13)) is None
    left = left_guess(near, _stub(True, [24.0, 12.0], 1.0, 24.0, 1e-13))
    assert left is not None and "cost 24" in left_guess_text({**left, "route": "multistart"})


def test_a_tolerance_too_large_to_mean_anything_is_refused():
    """solve(DI, g, tol=1e10) used to return converged=True at the guess itself."""
    from pmp_shoot.errors import InputError
    from pmp_shoot.shooting.newton import MAX_TOL

    with pytest.raises(InputError, match="tol must lie in"):
        solve(DI, {"costate0": [1.0, 1.0], "tf": 1.0}, tol=1e10)
    assert solve(DI, {"costate0": [11.0, 5.0], "tf": 1.0}, tol=MAX_TOL).converged
