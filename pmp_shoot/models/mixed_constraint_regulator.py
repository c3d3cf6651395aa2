"""A regulator whose control may not brake harder than half the state: a mixed constraint.

min 1/2 int_0^T (x^2 + u^2) dt, x' = u, x(0) = 1, x(T) free, T = 2, subject to the mixed
constraint u >= -x / 2 (c(x, u) = -x/2 - u <= 0, regular: dc/du = -1).  Unconstrained, the
optimal feedback is close to u = -x, which the constraint forbids: the optimal control rides the
boundary u = -x/2 from t = 0 (x = exp(-t/2)) until t1 = T - atanh(1/2), then leaves it
(x = x(t1) cosh(T - t) / cosh(T - t1), lambda(T) = 0).  Closed form: cost
5/8 (1 - e^{-t1}) + e^{-t1} / 4, lambda(0) = 3/4 e^{-t1} - 5/4, the multiplier nu = -(lambda + x/2)
= 3/4 (e^{-t/2} - e^{t/2 - t1}) >= 0 on the arc (derived in the docstring of
tests/test_constrained_shooting.py).
"""

import sympy as sp

from pmp_shoot import Control, Problem, free

x, u = sp.symbols("x u", real=True)
T = sp.Symbol("T", real=True)

PROBLEM = Problem(
    name="mixed_constraint_regulator",
    description="a scalar regulator with the braking limited by the state: u >= -x/2 (a mixed constraint)",
    reference="closed form (a boundary arc from t = 0, exit at T - atanh(1/2))",
    states=(x,),
    controls=(Control(u),),
    dynamics=(u,),
    lagrange=(x**2 + u**2) / 2,
    final_time=T,
    initial=(1,),
    final=(free,),
    parameters={T: 2.0},
    conditions=[(T > sp.atanh(sp.Rational(1, 2)), "the horizon must exceed atanh(1/2) (the exit would lie before 0)")],
    mixed_constraints=[(u >= -x / 2, "the braking limit")],
)
