"""Fuller's problem: min int x1^2 dt, x1' = x2, x2' = u, |u| <= 1, x(0) = (0, 1) to the origin,
t_f free -- the classical example whose optimal control chatters.

The optimal feedback is u = -sign(x1 + C x2 |x2|) with C = 0.444623560186 (A. T. Fuller, "Study of
an optimum non-linear control system", J. Electronics and Control 15 (1963); M. I. Zelikin and
V. F. Borisov, "Theory of Chattering Control", Birkhauser 1994): infinitely many switches whose
intervals shrink by the factor 4.13016 and accumulate at T* = 2.9199324628, with the optimal cost
J* = 0.268393830569.  The singular arc x = 0 has order 2, so no extremal with finitely many
switches is optimal.  pmp_shoot finds finite-switch extremals of it and reports them NOT
converged, status chattering, with the accumulation time, the ratio of the intervals and the
cost of the finite approximation (`pmp_shoot.analysis.chattering`); `pmp-shoot verify` says
that the strict bang-bang property fails at t_f (phi(t_f) = 0).
"""

import sympy as sp

from pmp_shoot import Control, Problem, free

x1, x2, u = sp.symbols("x1 x2 u", real=True)

PROBLEM = Problem(
    name="fuller",
    description="Fuller's problem: the optimal control chatters (infinitely many switches)",
    reference="A. T. Fuller (1963); M. I. Zelikin, V. F. Borisov, Theory of Chattering Control (1994)",
    states=(x1, x2),
    controls=(Control(u, -1, 1),),
    dynamics=(x2, u),
    lagrange=x1 ** 2,
    final_time=free(guess=3.0),
    initial=(0.0, 1.0),
    final=(0.0, 0.0),
)
