"""A control law added from outside the package: one class in this file, named in the statement,
and the problem solved with it -- no module of pmp_shoot touched.

The law: H = a(y) u - cosh(u) (a cost cosh u - 1, which the shipped laws refuse: H is not
quadratic in u) is maximized by u = asinh(a).  The problem x' = u, min int_0^1 (cosh u - 1) dt,
x(0) = 0, x(1) = 1 has the closed form u = 1, lambda = sinh(1) (dH/du = lambda - sinh u = 0),
cost cosh(1) - 1.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import pytest
import sympy as sp

import pmp_shoot
from pmp_shoot import Branch, Control, ControlLaw, Problem
from pmp_shoot.errors import ProblemError


class CoshCost(ControlLaw):
    """H = a(y) u - cosh(u): u = asinh(a), a = dH/du at u = 0 (the toy law)."""

    kind: ClassVar[str] = "cosh"
    arc_kinds: ClassVar[tuple[str, ...]] = ("smooth",)

    @classmethod
    def derive(cls, d, index: int) -> ControlLaw:
        u = d.u[index]
        H = d.smooth_hamiltonian
        a = sp.simplify(sp.diff(H, u) + sp.sinh(u))
        if a.has(u) or sp.simplify(sp.diff(H, u, 2) + sp.cosh(u)) != 0:
            raise ProblemError(f"the cosh law needs H = a(y) {u} - cosh({u}), got dH/du = {sp.diff(H, u)}")
        return cls(index, str(u), sp.diff(H, u), -sp.oo, sp.oo, unconstrained=sp.asinh(a), y=d.y)

    def branches(self) -> tuple[Branch, ...]:
        return (Branch((), self.unconstrained, "smooth"),)

    def violation(self, u: sp.Symbol) -> sp.Expr:
        # H(w) - H(u) >= 0, zero at the maximizer (H = a u - cosh u, a = sinh w)
        w = self.unconstrained
        a = sp.sinh(w)
        return (a * w - sp.cosh(w)) - (a * u - sp.cosh(u))


x, u = sp.symbols("x u", real=True)


def _problem(law) -> Problem:
    return Problem(name="cosh_cost", description="x' = u, min int (cosh u - 1)", states=(x,),
                   controls=(Control(u, law=law),), dynamics=(u,), lagrange=sp.cosh(u) - 1,
                   final_time=1, initial=(0,), final=(1,))


def test_the_shipped_laws_refuse_it():
    with pytest.raises(ProblemError, match="not quadratic"):
        pmp_shoot.solve(_problem("auto"), {"costate0": [1.0]})


@pytest.mark.parametrize("guess", [[0.3], [3.0]])
def test_a_toy_law_from_a_test_file_solves(guess):
    ext = pmp_shoot.solve(_problem(CoshCost), {"costate0": guess})
    assert ext.converged, ext.reason
    assert abs(ext.costate0[0] - math.sinh(1.0)) < 1e-10
    assert abs(ext.cost - (math.cosh(1.0) - 1.0)) < 1e-10
    ts = np.linspace(0.0, 1.0, 7)
    assert np.max(np.abs(ext.control(ts)[:, 0] - 1.0)) < 1e-10
    assert np.max(np.abs(ext.state(ts)[:, 0] - ts)) < 1e-10
    assert [a.kinds["u"] for a in ext.arcs] == ["smooth"]
    assert ext.maximum_condition < 1e-12


def test_a_registered_toy_law_by_name():
    pmp_shoot.register_law(CoshCost)
    ext = pmp_shoot.solve(_problem("cosh"), {"costate0": [1.0]})
    assert ext.converged and abs(ext.costate0[0] - math.sinh(1.0)) < 1e-10


def test_a_law_that_does_not_apply_is_refused_at_statement():
    with pytest.raises(ProblemError, match="cosh law needs"):
        pmp_shoot.solve(Problem(name="quad", states=(x,), controls=(Control(u, law=CoshCost),), dynamics=(u,),
                                lagrange=u ** 2, final_time=1, initial=(0,), final=(1,)), {"costate0": [1.0]})
