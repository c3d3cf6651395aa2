"""The planar underwater vehicle of Chyba, Haberkorn, Smith and Maurer (the paper's Section II).

State w = (x, z, theta, v1, v3, Omega): position, orientation, body-frame velocities and angular
rate.  Controls: u1, u2 forces along the body axes, u3 a torque, |u_i| <= b_i.  Minimum time,
rest to rest.  This file states the problem and its data (the starts and verified extremals shipped
in ``data/``, the command-line flags --inertia and --u3-bound, the paper's reference values); the
costate equations (1)-(6), the switching functions and the singular controls are derived by pmp_shoot.
"""

import sympy as sp

from pmp_shoot import Control, ModelData, Problem, free

x, z, theta, v1, v3, Omega = sp.symbols("x z theta v1 v3 Omega", real=True)
u1, u2, u3 = sp.symbols("u1 u2 u3", real=True)
m1, m3, I, b1, b2, b3, xf, zf = sp.symbols("m1 m3 I b1 b2 b3 xf zf", real=True)

PROBLEM = Problem(
    name="underwater_vehicle",
    description="planar underwater vehicle, minimum time, rest to rest",
    reference="M. Chyba, T. Haberkorn, R. N. Smith, H. Maurer, Underwater vehicles: the minimum time problem",
    states=(x, z, theta, v1, v3, Omega),
    controls=(Control(u1, -b1, b1), Control(u2, -b2, b2), Control(u3, -b3, b3)),
    dynamics=(
        sp.cos(theta) * v1 + sp.sin(theta) * v3,
        sp.cos(theta) * v3 - sp.sin(theta) * v1,
        Omega,
        -v3 * Omega * m3 / m1 + u1 / m1,
        v1 * Omega * m1 / m3 + u2 / m3,
        v1 * v3 * (m3 - m1) / I + u3 / I,
    ),
    lagrange=1,
    final_time=free(guess=9.6),
    initial=(0, 1, 0, 0, 0, 0),
    final=(xf, zf, 0, 0, 0, 0),
    parameters={m1: 13.2, m3: 25.6, I: 2.0, b1: 1.0, b2: 1.0, b3: 1.0, xf: 2.0, zf: 1.0},
    conditions=[
        (I > 0, "inertia I must be > 0"),
        (m1 > 0, "masses must be > 0"),
        (m3 > 0, "masses must be > 0"),
        (sp.Ne(m1, m3), "m1 = m3 makes alpha = (m3 - m1)/I vanish: the drift loses its coupling v1 v3 alpha "
                        "and the problem degenerates; use m1 != m3"),
        (b1 > 0, "control bound b1 must be > 0"),
        (b2 > 0, "control bound b2 must be > 0"),
        (b3 > 0, "control bound u3-bound must be > 0"),
    ],
    aliases={"inertia": "I", "u3_bound": "b3", "u3-bound": "b3"},
    data=ModelData(
        title="underwater vehicle",
        options={"inertia": ("I", "the moment of inertia", "I"), "u3-bound": ("b3", "the bound |u3| <= B", "B")},
        # the paper's I = 2 costates with Table 1's structure
        start="underwater_I2_paper.json",
        # the regularized member at I = 0.12 (the eps homotopy's start of the bang-singular extremal)
        members={"underwater_I012_regularized.json": ("u3", {"I": 0.12})},
        known_extremals={
            "underwater_I2_table1.json": "Table 1 of the paper (10 arcs)",
            "underwater_I2_best.json": "faster 16-arc extremal (found by the transcription warm start)",
            "underwater_I012_b008_best.json": "I = 0.12, |u3| <= 0.08: the faster of two bang-bang extremals",
        },
        sensitivity=("I", "b3", "xf"),
        # the paper's slices of the (I, b3) plane and its transition value 0.107 at I = 0.12
        marks=(("b3", 1.0, "Fig. 6: I from 2 down, |u3| <= 1"), ("I", 0.12, "the u3 bound at I = 0.12")),
        points=(({"I": 0.12, "b3": 0.107}, "paper: 0.107"),),
        # the paper's t_f at I = 0.12 (the transcription with 10^4 points), shown next to the eps -> 0 limit
        reference_tf=(({"I": 0.12}, 9.254699),),
    ),
)
