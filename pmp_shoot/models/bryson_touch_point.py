"""Bryson and Ho's constrained double integrator, with a touch point (l = 0.2).

min 1/2 int_0^1 u^2 dt, x1' = x2, x2' = u, x(0) = (0, 1), x(1) = (0, -1), subject to the state
constraint x1 <= l (of order 2: u appears in x1'').  For l <= 1/6 the optimal x1 rides the
constraint on a boundary arc [3 l, 1 - 3 l] (u = 0 there); cost 4 / (9 l), lambda(0) =
(-2 / (9 l^2), -2 / (3 l)) (Bryson and Ho, Applied Optimal Control, 1975, section 3.11).
For 1/6 <= l <= 1/4 the arc shrinks to a touch point at t = 1/2: u = -8 + 24 l + 24 (1 - 4 l) t
on [0, 1/2] (mirrored after it), cost int_0^{1/2} u^2 dt, lambda(0) = (-24 (1 - 4 l), -8 + 24 l)
and lambda1 jumps by 48 (1 - 4 l) at t = 1/2: at l = 0.2 cost 2.24, lambda(0) = (-4.8, -3.2), jump
9.6.  At l = 1/6 the touch point becomes a boundary arc (u(1/2) = 4 - 24 l reaches 0); for
l >= 1/4 the constraint is inactive (x1 = t - t^2 peaks at 1/4).
"""

from pmp_shoot.models.bryson_boundary_arc import statement

PROBLEM = statement("bryson_touch_point", 0.2, "a touch point")
