"""The minimum-time double integrator: x1' = x2, x2' = u, |u| <= 1, (-1, 0) -> (0, 0).

Its solution is known in closed form (t_f = 2, one switch at t = 1, u = +1 then -1), so it
checks the whole code path on a problem the core knows nothing special about.
"""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from ..model import ControlAffineModel

x1, x2 = sp.symbols("x1 x2", real=True)
b, x10 = sp.symbols("b x10", real=True)


def _validate(p: Mapping[str, float]) -> str | None:
    if p["b"] <= 0:
        return f"control bound b must be > 0, got {p['b']}"
    return None


MODEL = ControlAffineModel(
    name="double_integrator",
    description="minimum-time double integrator",
    states=(x1, x2),
    controls=("u",),
    drift=(x2, sp.Integer(0)),
    control_fields=((0, 1),),
    lower=(-b,),
    upper=(b,),
    parameters=(b, x10),
    defaults={"b": 1.0, "x10": -1.0},
    initial_state=(x10, 0),
    final_state=(0, 0),
    validate=_validate,
)
