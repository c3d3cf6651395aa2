"""Minimum-fuel planar transfer with a Euclidean-ball thrust: thrust-coast-thrust.

r'' = u in R^2, ||u|| <= gamma; r(0) = (0, 0), r'(0) = (0, vy0), to rest at (1, 0) at the fixed
time T; min int_0^T ||u|| dt.  H = lambda_r . v + lambda_v . u - ||u|| is maximized by
u = gamma lambda_v/||lambda_v|| where ||lambda_v|| > 1 (thrust) and u = 0 where ||lambda_v|| < 1
(coast); the switching function is ||lambda_v|| - 1.  The cost is written as it reads,
``sqrt(u1**2 + u2**2)``.  Defaults (gamma = 1, T = 3, vy0 = 0.5): cost 1.11821037421.
"""

import sympy as sp

from pmp_shoot import Ball, Problem

rx, ry, vx, vy = sp.symbols("rx ry vx vy", real=True)
u1, u2 = sp.symbols("u1 u2", real=True)
gamma, T, vy0 = sp.symbols("gamma T vy0", real=True)

PROBLEM = Problem(
    name="fuel_transfer",
    description="minimum-fuel planar transfer, thrust in a disc (thrust-coast-thrust)",
    reference="J.-P. Marec, Optimal Space Trajectories (1979), ch. 2 (primer vector)",
    states=(rx, ry, vx, vy),
    controls=(Ball((u1, u2), gamma),),
    dynamics=(vx, vy, u1, u2),
    lagrange=sp.sqrt(u1**2 + u2**2),
    final_time=T,
    initial=(0, 0, 0, vy0),
    final=(1, 0, 0, 0),
    parameters={gamma: 1.0, T: 3.0, vy0: 0.5},
    conditions=[(gamma > 0, "the thrust bound gamma must be > 0"), (T > 0, "T must be > 0")],
)
