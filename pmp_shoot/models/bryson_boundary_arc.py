"""Bryson and Ho's constrained double integrator, with a boundary arc (l = 0.1).

min 1/2 int_0^1 u^2 dt, x1' = x2, x2' = u, x(0) = (0, 1), x(1) = (0, -1), subject to the state
constraint x1 <= l (of order 2: u appears in x1'').  For l <= 1/6 the optimal x1 rides the
constraint on a boundary arc [3 l, 1 - 3 l] (u = 0 there); cost 4 / (9 l), lambda(0) =
(-2 / (9 l^2), -2 / (3 l)) (Bryson and Ho, Applied Optimal Control, 1975, section 3.11).
For 1/6 <= l <= 1/4 the arc shrinks to a touch point at t = 1/2 (`bryson_touch_point`).
"""

import sympy as sp

from pmp_shoot import Control, Problem

x1, x2, u = sp.symbols("x1 x2 u", real=True)
l = sp.Symbol("l", real=True)  # noqa: E741 - the bound's name in Bryson and Ho


def statement(name: str, bound: float, what: str) -> Problem:
    """Bryson and Ho's constrained double integrator with the default bound ``bound``."""
    return Problem(
        name=name,
        description=f"double integrator with the position bounded: {what} (Bryson and Ho)",
        reference="Bryson and Ho, Applied Optimal Control (1975), section 3.11: closed form",
        states=(x1, x2),
        controls=(Control(u),),
        dynamics=(x2, u),
        lagrange=u**2 / 2,
        final_time=1,
        initial=(0, 1),
        final=(0, -1),
        parameters={l: bound},
        conditions=[(l > 0, "the bound l must be positive (x1(0) = 0 lies on or outside it otherwise)")],
        state_constraints=[(x1 <= l, "the position bound")],
    )


PROBLEM = statement("bryson_boundary_arc", 0.1, "a boundary arc")
