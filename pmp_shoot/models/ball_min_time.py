"""Minimum time of a planar double integrator with a Euclidean-ball control.

r'' = u in R^2, ||u|| <= gamma; r(0) = (0, 0), r'(0) = (0, 1), to rest at (1, 0).  H is affine in
u, so the maximizer is u = gamma lambda_v/||lambda_v|| (the point lambda_v = 0 is detected, never
divided by).  For gamma = 1: t_f = 2.752748182618.
"""

import sympy as sp

from pmp_shoot import Ball, Problem, free

rx, ry, vx, vy = sp.symbols("rx ry vx vy", real=True)
u1, u2 = sp.symbols("u1 u2", real=True)
gamma = sp.Symbol("gamma", real=True)

PROBLEM = Problem(
    name="ball_min_time",
    description="minimum-time planar double integrator, thrust in a disc",
    reference="A. E. Bryson, Y.-C. Ho, Applied Optimal Control (1975), sec. 3.6",
    states=(rx, ry, vx, vy),
    controls=(Ball((u1, u2), gamma),),
    dynamics=(vx, vy, u1, u2),
    lagrange=1,
    final_time=free(guess=3.0),
    initial=(0, 0, 0, 1),
    final=(1, 0, 0, 0),
    parameters={gamma: 1.0},
    conditions=[(gamma > 0, "the thrust bound gamma must be > 0")],
)
