"""Goddard's rocket with a speed limit: bang, boundary arc, singular arc, coast.

Maximize the final altitude r(t_f) (t_f free) of a rocket rising vertically against drag and an
inverse-square gravity, normalized as in Seywald and Cliff (1993) and the OptimalControl.jl
tutorial: r' = v, v' = (T_max u - D(r, v)) / m - 1 / r^2, m' = -b T_max u, D = A v^2 e^{-k (r - 1)},
0 <= u <= 1, (r, v, m)(0) = (1, 0, 1), m(t_f) = 0.6, and the state constraint v <= v_max (order 1:
u appears in v').  The optimal thrust is full (u = 1) until the speed limit, rides it on a boundary
arc (u = (D + m / r^2) / T_max), leaves it on a singular arc (u of order 1, the drag balance), and
coasts (u = 0) once the fuel is spent: bang, boundary, singular, coast.  Reference: a fine-grid
direct transcription written in tests/test_constrained_shooting.py (plain casadi/IPOPT).
"""

import sympy as sp

from pmp_shoot import Control, Problem, free

r, v, m, u = sp.symbols("r v m u", real=True)
Tmax, A, k, b, v_max = sp.symbols("Tmax A k b v_max", real=True)

drag = A * v**2 * sp.exp(-k * (r - 1))

PROBLEM = Problem(
    name="goddard_max_speed",
    description="Goddard's rocket with a speed limit: bang, boundary arc, singular arc, coast",
    reference="Seywald and Cliff (1993); the OptimalControl.jl Goddard tutorial's normalization",
    states=(r, v, m),
    controls=(Control(u, 0, 1),),
    dynamics=(v, (Tmax * u - drag) / m - 1 / r**2, -b * Tmax * u),
    mayer=-r,
    final_time=free(guess=0.2),
    initial=(1, 0, 1),
    final=(free, free, 0.6),
    parameters={Tmax: 3.5, A: 310.0, k: 500.0, b: 2.0, v_max: 0.1},
    conditions=[(v_max > 0, "the speed limit must be positive"), (Tmax > 0, "the thrust must be positive")],
    state_constraints=[(v <= v_max, "the speed limit")],
)
