"""The planar underwater vehicle of Chyba, Haberkorn, Smith and Maurer (the paper's Section II).

State w = (x, z, theta, v1, v3, Omega): position, orientation, body-frame velocities and
angular rate.  Controls: u1, u2 forces along the body axes, u3 a torque.  This file states the
model and nothing else: the costate equations (1)-(6), the switching functions and the singular
controls are derived by `pmp_shoot.hamiltonian` and `pmp_shoot.singular`.
"""

from __future__ import annotations

from collections.abc import Mapping

import sympy as sp

from ..model import ControlAffineModel, symmetric_bounds

x, z, theta, v1, v3, Omega = sp.symbols("x z theta v1 v3 Omega", real=True)
m1, m3, I, b1, b2, b3, xf, zf = sp.symbols("m1 m3 I b1 b2 b3 xf zf", real=True)


def _validate(p: Mapping[str, float]) -> str | None:
    if p["I"] <= 0:
        return f"inertia I must be > 0, got {p['I']}"
    if p["m1"] <= 0 or p["m3"] <= 0:
        return f"masses must be > 0, got m1={p['m1']}, m3={p['m3']}"
    if p["m1"] == p["m3"]:
        return ("m1 = m3 makes alpha = (m3 - m1)/I vanish: the drift loses its coupling "
                "v1 v3 alpha and the problem degenerates; use m1 != m3")
    for name in ("b1", "b2", "b3"):
        if p[name] <= 0:
            label = {"b3": "u3-bound"}.get(name, name)
            return f"control bound {label} must be > 0, got {p[name]}"
    return None


lower, upper = symmetric_bounds((b1, b2, b3))

MODEL = ControlAffineModel(
    name="underwater_vehicle",
    description="planar underwater vehicle, minimum time, rest to rest",
    states=(x, z, theta, v1, v3, Omega),
    controls=("u1", "u2", "u3"),
    drift=(
        sp.cos(theta) * v1 + sp.sin(theta) * v3,
        sp.cos(theta) * v3 - sp.sin(theta) * v1,
        Omega,
        -v3 * Omega * m3 / m1,
        v1 * Omega * m1 / m3,
        v1 * v3 * (m3 - m1) / I,
    ),
    control_fields=(
        (0, 0, 0, 1 / m1, 0, 0),
        (0, 0, 0, 0, 1 / m3, 0),
        (0, 0, 0, 0, 0, 1 / I),
    ),
    lower=lower,
    upper=upper,
    parameters=(m1, m3, I, b1, b2, b3, xf, zf),
    defaults={"m1": 13.2, "m3": 25.6, "I": 2.0, "b1": 1.0, "b2": 1.0, "b3": 1.0,
              "xf": 2.0, "zf": 1.0},
    initial_state=(0, 1, 0, 0, 0, 0),
    final_state=(xf, zf, 0, 0, 0, 0),
    validate=_validate,
    aliases={"inertia": "I", "u3_bound": "b3", "u3-bound": "b3"},
)
