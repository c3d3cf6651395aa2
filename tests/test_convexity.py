"""Mangasarian's condition (`pmp_shoot.analysis.convexity`): applies exactly where the problem is
convex, from the statement (each refusal names the hypothesis that fails)."""

from __future__ import annotations

import pytest
import sympy as sp

from pmp_shoot import Ball, Control, Problem, free, t
from pmp_shoot.analysis.convexity import mangasarian
from pmp_shoot.models import load_problem

x, y, u, v = sp.symbols("x y u v", real=True)


def _p(**kw) -> Problem:
    base = dict(name="c", states=(x,), controls=(Control(u, -1, 1),), dynamics=(u,), lagrange=u ** 2 / 2,
                final_time=1, initial=(0,), final=(1,))
    base.update(kw)
    return Problem(**base)


@pytest.mark.parametrize("name", ["lq_terminal", "double_integrator_energy", "l1_double_integrator", "fuel_transfer",
                                  "time_varying_gain"])
def test_applies_to_the_convex_gallery_problems(name):
    assert mangasarian(load_problem(name)).applies


@pytest.mark.parametrize("name, why", [("underwater_vehicle", "t_f is free"), ("ball_min_time", "t_f is free"),
                                       ("harmonic_lq", "not convex")])
def test_refused_where_a_hypothesis_fails(name, why):
    c = mangasarian(load_problem(name))
    assert not c.applies and why in c.reason


@pytest.mark.parametrize("kw, why", [
    (dict(dynamics=(x * u,)), "not affine"),
    (dict(dynamics=(sp.sin(x) + u,)), "not affine"),
    (dict(lagrange=u ** 2 / 2 - x ** 2), "not convex"),
    (dict(lagrange=u ** 2 / 2 + x ** 4), "not quadratic"),
    (dict(lagrange=sp.Abs(u) - x ** 2 / 2, dynamics=(u,)), "not convex"),
    (dict(final_time=free(guess=1.0), lagrange=1 + u ** 2), "t_f is free"),
])
def test_each_hypothesis_can_fail(kw, why):
    c = mangasarian(_p(**kw))
    assert not c.applies and why in c.reason, c.reason


def test_time_may_enter_and_a_ball_is_convex():
    assert mangasarian(_p(dynamics=(t * u,), controls=(Control(u),))).applies
    ball = Problem(name="b", states=(x, y), controls=(Ball((u, v), 1),), dynamics=(u, v),
                   lagrange=(u ** 2 + v ** 2) / 2, final_time=1, initial=(0, 0), final=(0.5, 0.2))
    assert mangasarian(ball).applies
