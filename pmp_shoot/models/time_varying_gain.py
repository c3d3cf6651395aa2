"""A time-dependent problem: x' = t u, min 1/2 int_0^1 u^2 dt, x(0) = 0, x(1) = xf.

The time ``t`` is used as it reads in the dynamics; pmp_shoot adds the clock and derives the
non-autonomous conditions (H is not constant: H(t) = lambda^2 t^2 / 2).  Closed form: u = 3 xf t,
lambda = 3 xf, cost 3 xf^2 / 2.
"""

import sympy as sp

from pmp_shoot import Control, Problem, t

x, u = sp.symbols("x u", real=True)
xf = sp.Symbol("xf", real=True)

PROBLEM = Problem(
    name="time_varying_gain",
    description="energy-optimal control through a gain growing with time",
    reference="closed form (Cauchy-Schwarz)",
    states=(x,),
    controls=(Control(u),),
    dynamics=(t * u,),
    lagrange=u**2 / 2,
    final_time=1,
    initial=(0,),
    final=(xf,),
    parameters={xf: 1.0},
)
