"""With no guess, the cheapest extremal met is returned and the others are listed (issue 20, item 4).

Pumping a pendulum (x1' = x2, x2' = -sin x1 + u, min 1/2 x2(T)^2 + 1/2 int u^2, T = 3, from
(0.5, 0) to the energy level x2^2/2 + 1 - cos x1 = 1) has several extremals: the issue measured
the cheapest at cost 0.2983 and the one the transcription's starts all reach at 1.0103.  The
answer is checked by a plain scipy integration of the state-costate system written here
(u = lambda2, lambda' = -dH/dx), its cost by quadrature, its end point on the manifold and the
transversality condition lambda(T) = -dg/dx + nu dpsi/dx with nu eliminated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from pmp_shoot import Problem, free, solve
from pmp_shoot.models.double_integrator_energy import PROBLEM as DI

x1, x2, u = sp.symbols("x1 x2 u", real=True)
PENDULUM = Problem(name="pendulum_pump", states=(x1, x2), controls=(u,), dynamics=(x2, -sp.sin(x1) + u),
                   lagrange=u ** 2 / 2, mayer=x2 ** 2 / 2, final_time=3.0, initial=(0.5, 0.0), final=(free, free),
                   terminal_manifold=[x2 ** 2 / 2 - sp.cos(x1)])


def _scipy_check(costate0):
    """(cost, manifold residual, transversality residual) of the extremal from lambda(0)."""
    def rhs(t, w):
        a, b, l1, l2, _ = w
        uu = l2                                   # max of l2 u - u^2/2
        return [b, -math.sin(a) + uu, l2 * math.cos(a), -l1, uu * uu / 2]

    sol = solve_ivp(rhs, (0.0, 3.0), [0.5, 0.0, *costate0, 0.0], method="DOP853", rtol=1e-12, atol=1e-12)
    a, b, l1, l2, running = sol.y[:, -1]
    return running + b * b / 2, b * b / 2 - math.cos(a), l1 * b - (l2 + b) * math.sin(a)


def test_the_cheapest_pendulum_extremal_is_returned_and_the_others_listed():
    ext = solve(PENDULUM)
    assert ext.converged, ext.reason
    cost, manifold, transversality = _scipy_check(ext.costate0)
    assert ext.cost == pytest.approx(cost, abs=1e-8)
    assert abs(manifold) < 1e-8 and abs(transversality) < 1e-8
    assert abs(ext.cost - 0.2983) < 1e-4                     # the cheapest, to its digits
    met = ext.extra["extremals_met"]
    assert [m["kept"] for m in met].count(True) == 1 and met[0]["kept"] and met[0]["cost"] == ext.cost
    assert all(a["cost"] <= b["cost"] for a, b in zip(met, met[1:]))
    assert any(abs(m["cost"] - 1.0103) < 1e-4 for m in met)      # the transcription's own, listed
    for m in met[1:]:                                             # every one listed is an extremal
        c, mf, tv = _scipy_check(m["costate0"])
        assert c == pytest.approx(m["cost"], abs=1e-7) and abs(mf) < 1e-7 and abs(tv) < 1e-7


def test_a_convex_problem_meets_one_extremal():
    ext = solve(DI, shipped=False)
    assert ext.converged
    np.testing.assert_allclose(ext.costate0, [12.0, 6.0], rtol=1e-8)
    assert len(ext.extra["extremals_met"]) == 1
