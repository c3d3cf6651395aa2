"""The problem statement and what is derived from it: the paper's equations, the convention,
the control laws, the transversality conditions, and one-line errors for bad statements."""

from __future__ import annotations

import pytest
import sympy as sp

from pmp_shoot import Control, Problem, free
from pmp_shoot.errors import ProblemError
from pmp_shoot.flow.compiled import cache_key
from pmp_shoot.models import double_integrator_energy, lq_terminal, lunar_landing, underwater_vehicle
from pmp_shoot.problem import derive
from pmp_shoot.problem.singular import analyze

x1, x2, u, v = sp.symbols("x1 x2 u v", real=True)


def test_vehicle_costates_are_the_papers_equations():
    """(1)-(6) of the paper with its m2 -> m3 typo corrected; the printed m2 does not match."""
    from pmp_shoot.models.underwater_vehicle import I, Omega, m1, m3, theta, v1, v3

    d = derive(underwater_vehicle.PROBLEM)
    l1, l2, l3, l4, l5, l6 = d.lam
    alpha = (m3 - m1) / I
    paper = [0, 0,
             l1 * (v1 * sp.sin(theta) - v3 * sp.cos(theta)) + l2 * (v1 * sp.cos(theta) + v3 * sp.sin(theta)),
             -l1 * sp.cos(theta) + l2 * sp.sin(theta) - l5 * Omega * m1 / m3 - l6 * v3 * alpha,
             -l1 * sp.sin(theta) - l2 * sp.cos(theta) + l4 * Omega * m3 / m1 - l6 * v1 * alpha,
             -l3 + l4 * v3 * m3 / m1 - l5 * v1 * m1 / m3]
    assert all(sp.simplify(a - b) == 0 for a, b in zip(d.costate_equations, paper))
    m2 = sp.Symbol("m2")
    assert sp.simplify(d.costate_equations[5] - (-l3 + l4 * v3 * m3 / m1 - l5 * v1 * m1 / m2)) != 0
    assert [sp.simplify(a - b) for a, b in zip(d.switching_functions, [l4 / m1, l5 / m3, l6 / I])] == [0, 0, 0]
    assert [law.kind for law in d.laws] == ["bang"] * 3
    # lambda_0 = -1 with L = 1: H = lambda . F - 1, so H = 0 is the paper's lambda . F = 1
    assert sp.simplify(d.hamiltonian + 1 - sum(li * fi for li, fi in zip(d.lam, d.state_equations))) == 0


def test_vehicle_u3_singular_arc_has_order_two_and_proposition_41():
    d = derive(underwater_vehicle.PROBLEM)
    arc = analyze(d, "u3")
    assert arc.order == 2
    l4, l5 = d.lam[3], d.lam[4]
    from pmp_shoot.models.underwater_vehicle import I, m1, m3, u1, u2

    # d2 phi3/dt2 holds (lambda4 u2 / m1 - lambda5 u1 / m3) / I: Proposition 4.1
    coeff = sp.expand(arc.derivatives[2]).coeff(u2) * I * m1
    assert sp.simplify(coeff - l4) == 0
    assert sp.simplify(sp.expand(arc.derivatives[2]).coeff(u1) * I * m3 + l5) == 0


def test_convention_and_smooth_law():
    d = derive(double_integrator_energy.PROBLEM)
    l1, l2 = d.lam
    assert sp.simplify(d.hamiltonian - (l1 * x2 + l2 * u - u ** 2 / 2)) == 0
    law = d.laws[0]
    assert law.kind == "smooth" and sp.simplify(law.unconstrained - l2) == 0
    assert d.events == ()


def test_bang_law_with_a_cost_term_and_a_mayer_transversality():
    from pmp_shoot.models.lunar_landing import k, m

    d = derive(lunar_landing.PROBLEM)
    lh, lv, lm = d.lam
    assert d.laws[0].kind == "bang"
    assert sp.simplify(d.laws[0].switching - (lv / m - k * lm)) == 0
    kinds = [c.kind for c in d.terminal]
    assert kinds == ["fixed", "fixed", "transversality"]
    # g = -m: lambda_m(t_f) = -dg/dm = 1
    assert sp.simplify(d.terminal[2].expr - (lm - 1)) == 0
    assert d.unknown_labels == ["lambda1(0)", "lambda2(0)", "lambda3(0)", "t_f"]


def test_free_final_state_with_terminal_penalty():
    from pmp_shoot.models.lq_terminal import w, x1T

    d = derive(lq_terminal.PROBLEM)
    l1 = d.lam[0]
    assert sp.simplify(d.terminal[0].expr - (l1 + w * (x1 - x1T))) == 0


def test_terminal_manifold_adds_multipliers():
    p = Problem(name="manifold", states=(x1, x2), controls=(u,), dynamics=(x2, u), lagrange=u ** 2 / 2,
                final_time=1, initial=(0, 0), final=(free, free), terminal_manifold=[x1 + x2 - 1])
    d = derive(p)
    assert len(d.nu) == 1
    assert [c.kind for c in d.terminal] == ["transversality", "transversality", "manifold"]
    assert sp.simplify(d.terminal[0].expr - (d.lam[0] - d.nu[0])) == 0


def test_fingerprint_includes_boundary_values_the_cache_key_only_the_structure():
    a = Problem(name="p", states=(x1,), controls=(Control(u, -1, 1),), dynamics=(u,), lagrange=1,
                final_time=free, initial=(0,), final=(1,))
    b = Problem(name="p", states=(x1,), controls=(Control(u, -1, 1),), dynamics=(u,), lagrange=1,
                final_time=free, initial=(0,), final=(2,))
    c = Problem(name="p", states=(x1,), controls=(Control(u, -1, 1),), dynamics=(u,), lagrange=1,
                final_time=free, initial=(0,), final=(free,))
    assert a.fingerprint() != b.fingerprint()            # a run's identity (stores, resume)
    assert cache_key(a) == cache_key(b) != cache_key(c)   # the compiled kernels (values at run time)


def _problem(**kw):
    base = dict(name="bad", states=(x1, x2), controls=(Control(u, -1, 1),), dynamics=(x2, u), lagrange=1,
                final_time=free, initial=(0, 0), final=(1, 0))
    base.update(kw)
    return Problem(**base)


@pytest.mark.parametrize("kw, message", [
    ({"controls": (Control(u, -1, 1, law="bang"),), "lagrange": 1 + u ** 2}, "declared bang, but the cost L"),
    ({"controls": (Control(u, 1, -1),)}, "lower < upper"),
    ({"controls": (Control(u),)}, "unbounded"),
    ({"lagrange": 0}, "the cost is zero"),
    ({"final_time": 2}, "nothing to optimize"),
    ({"final": (free, free)}, "nothing to reach"),
    ({"controls": (Control(u, law="smooth"),), "lagrange": -u ** 2}, "strictly concave"),
    ({"dynamics": (x2, u * v)}, "not a state, control or parameter"),
    ({"initial": (free, 0), "final": (free, 0), "dynamics": (u, u), "lagrange": 1 + u ** 2,
      "controls": (Control(u),)}, "underdetermined"),
    ({"final": (free, 0), "terminal_manifold": [x2 - 1]}, "whose final value is fixed"),
    ({"states": (x1, x1)}, "used twice"),
])
def test_bad_statements_get_one_line(kw, message):
    with pytest.raises(ProblemError, match=message) as info:
        derive(_problem(**kw))
    assert "\n" not in str(info.value)


def test_bad_parameters_get_one_line():
    pr = underwater_vehicle.PROBLEM
    for overrides, message in [({"nope": 1}, "unknown parameter 'nope'"), ({"I": -1}, "inertia I must be > 0"),
                               ({"m1": 1e-300}, "divides by it"), ({"I": 1, "inertia": 2}, "given twice"),
                               ({"m1": 25.6}, "m1 = m3"), ({"b3": float("nan")}, "must be finite"),
                               ({"I": "abc"}, "must be a number")]:
        with pytest.raises(ProblemError, match=message):
            pr.parameter_values(overrides)
    assert pr.parameter_values({"inertia": 0.12, "I": 0.12})["I"] == 0.12


@pytest.mark.parametrize("tf", [0, -1.0, float("nan"), sp.Symbol("T", real=True)])
def test_a_fixed_final_time_must_be_positive(tf):
    """Issue 20: a fixed t_f <= 0 (or nan) was computed instead of refused; a parameter t_f is
    checked at the parameter's values."""
    from pmp_shoot.errors import ProblemError

    x, u = sp.symbols("x u", real=True)
    params = {tf: -2.0} if isinstance(tf, sp.Symbol) else {}
    pr = Problem(name="p", states=[x], controls=[u], dynamics=[u], lagrange=u**2 / 2, final_time=tf,
                 initial=[0], final=[1], parameters=params)
    with pytest.raises(ProblemError, match="the final time t_f"):
        pr.parameter_values()
