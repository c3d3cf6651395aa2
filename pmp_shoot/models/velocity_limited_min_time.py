"""Minimum time of a double integrator with a speed limit: bang, boundary arc, bang.

min t_f, x1' = x2, x2' = u, |u| <= 1, x(0) = (0, 0), x(t_f) = (2, 0), subject to x2 <= v_max
(v_max = 0.5, a state constraint of order 1).  Without the limit the answer is bang-bang
(t_f = 2 sqrt 2 = 2.83, top speed sqrt 2); with it: accelerate to v_max (u = 1 on [0, 0.5]),
cruise on the boundary (u = 0 on [0.5, 4]), brake (u = -1 on [4, 4.5]): t_f = d / v_max + v_max
= 4.5, mu = 2 on the arc (Hartl, Sethi and Vickson 1995, example of a first-order constraint).
"""

import sympy as sp

from pmp_shoot import Control, Problem, free

x1, x2, u = sp.symbols("x1 x2 u", real=True)
v_max = sp.Symbol("v_max", real=True)

PROBLEM = Problem(
    name="velocity_limited_min_time",
    description="minimum-time double integrator with a speed limit: bang, boundary arc, bang",
    reference="closed form: t_f = d / v_max + v_max (d = 2, v_max = 0.5)",
    states=(x1, x2),
    controls=(Control(u, -1, 1),),
    dynamics=(x2, u),
    lagrange=1,
    final_time=free(guess=4.0),
    initial=(0, 0),
    final=(2, 0),
    parameters={v_max: 0.5},
    conditions=[(v_max > 0, "the speed limit must be positive")],
    state_constraints=[(x2 <= v_max, "the speed limit")],
)
