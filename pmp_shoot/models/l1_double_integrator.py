"""Minimum-fuel (L1) double integrator: x1' = x2, x2' = u, |u| <= 1, min int_0^tf |u| dt.

Rest to rest, (0, 0) -> (x1f, 0), t_f fixed.  H = l1 x2 + l2 u - |u| is maximized by u = 1 where
l2 > 1, u = 0 where |l2| < 1 and u = -1 where l2 < -1: bang-off-bang.  Closed form (x1f = 1,
t_f = 3): cost 3 - sqrt 5, switches at (3 -+ sqrt 5)/2, lambda(0) = (2/sqrt 5, 3/sqrt 5).  The
cost is written as it reads, ``Abs(u)``: pmp_shoot derives the dead-zone law from it.
"""

import sympy as sp

from pmp_shoot import Control, Problem

x1, x2, u = sp.symbols("x1 x2 u", real=True)
x1f, T = sp.symbols("x1f T", real=True)

PROBLEM = Problem(
    name="l1_double_integrator",
    description="minimum-fuel (L1) double integrator, rest to rest",
    reference="E. Trelat, Controle optimal: theorie et applications (2005), ch. 7",
    states=(x1, x2),
    controls=(Control(u, -1, 1),),
    dynamics=(x2, u),
    lagrange=sp.Abs(u),
    final_time=T,
    initial=(0, 0),
    final=(x1f, 0),
    parameters={x1f: 1.0, T: 3.0},
    conditions=[(x1f > 0, "x1f must be > 0"),
                (T**2 > 4 * x1f, "T must exceed the minimum time 2 sqrt(x1f)")],
)
