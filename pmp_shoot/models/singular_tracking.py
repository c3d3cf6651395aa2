"""A minimum-time problem with an order-1 singular arc and a bang-singular-bang solution.

    x1' = 1 - (x2 - a sin x1)^2,   x2' = u,   |u| <= b,
    (x1, x2)(0) = (0, e0),   (x1, x2)(t_f) = (L, a sin L + ef).

With e = x2 - a sin x1 (the distance to the curve x2 = a sin x1), x1(t_f) = t_f - int e^2 dt, so
t_f = L + int e^2 dt: the fastest way is to reach the curve as fast as possible (u = -b while
e > 0), follow it (e = 0: x1' = 1, u = u_sing = a cos x1, admissible while |a cos x1| <= b) and
leave it as late as possible (u = +b up to e = ef).

Derived (not typed in; see `pmp_shoot.singular`): phi = lambda2, phi' = 2 lambda1 e,
phi'' = 2 lambda1 u + ..., so the arc has order q = 1, the junction conditions at its entry are
phi = phi' = 0, and the generalized Legendre-Clebsch coefficient is -2 lambda1 (< 0: lambda1 = 1 on
the arc, by H = 1).  An order-1 arc can be entered with a jump of the control (McDanell-Powers),
so a finite bang-singular extremal exists: its three arc times are fixed by the dynamics alone
(reach e = 0 from the start with u = -b, from the end backwards with u = +b, x1' = 1 between),
an independent reference for the bang-singular shooting (`pmp_shoot.bangsingular`).
"""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from ..model import ControlAffineModel

x1, x2 = sp.symbols("x1 x2", real=True)
a, b, L, e0, ef = sp.symbols("a b L e0 ef", real=True)


def _validate(p: Mapping[str, float]) -> str | None:
    if p["b"] <= 0:
        return f"control bound b must be > 0, got {p['b']}"
    if p["L"] <= 0:
        return f"distance L must be > 0, got {p['L']}"
    if abs(p["e0"]) >= 1 or abs(p["ef"]) >= 1:
        return f"e0 and ef must lie in (-1, 1) (x1' = 1 - e^2 > 0), got {p['e0']}, {p['ef']}"
    return None


MODEL = ControlAffineModel(
    name="singular_tracking",
    description="minimum time to x1 = L along x2 = a sin x1 (order-1 singular arc)",
    states=(x1, x2),
    controls=("u",),
    drift=(1 - (x2 - a * sp.sin(x1)) ** 2, sp.Integer(0)),
    control_fields=((0, 1),),
    lower=(-b,),
    upper=(b,),
    parameters=(a, b, L, e0, ef),
    defaults={"a": 0.5, "b": 1.0, "L": 3.0, "e0": 0.5, "ef": 0.5},
    initial_state=(0, e0),
    final_state=(L, a * sp.sin(L) + ef),
    validate=_validate,
)
