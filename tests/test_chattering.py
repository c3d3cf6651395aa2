"""Chattering is found and said (issue 20): Fuller's problem, stated here from the public API.

min int x1^2 dt, x1' = x2, x2' = u, |u| <= 1, x(0) = (0, 1) to the origin, t_f free.  The optimal
control chatters: u = -sign(x1 + C x2 |x2|) with C = 0.444623560186 (Fuller 1963; Zelikin and
Borisov 1994), infinitely many switches accumulating at T* = 2.9199324628, the successive
intervals shrinking by 4.13016, the optimal cost J* = 0.268393830569.  The reference below is a
plain scipy integration of that feedback written in the test; pmp_shoot's finite-switch extremals
are approximations of it: their cost lies above J*, and they must not be called converged.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from pmp_shoot import Control, Problem, free, solve
from pmp_shoot.solution.extremal import Status
from pmp_shoot.solution.guess import Guess

C = 0.444623560186
x1, x2, u = sp.symbols("x1 x2 u", real=True)
FULLER = Problem(name="fuller_test", states=(x1, x2), controls=(Control(u, -1, 1),), dynamics=(x2, u),
                 lagrange=x1 ** 2, final_time=free(guess=3.0), initial=(0.0, 1.0), final=(0.0, 0.0))


def chattering_optimum(switches: int = 10) -> tuple[float, float, list[float]]:
    """(J*, T*, switching times) of the feedback u = -sign(x1 + C x2 |x2|) from (0, 1): solve_ivp
    (cost as a third state) from switch to switch, the tail after the last one by its geometric sum."""
    y, t, cost, times = np.array([0.0, 1.0]), 0.0, 0.0, []
    sgn = -1.0                                      # x1 + C x2|x2| > 0 at the start: u = -1

    def surface(tt, z):
        return z[0] + C * z[1] * abs(z[1])
    surface.terminal = True
    for _ in range(switches):
        surface.direction = sgn          # u = -1 drives s down through 0, u = +1 up: the start's own zero is not one
        step = 0.05 * (times[-1] - (times[-2] if len(times) > 1 else 0.0)) if times else 0.05
        r = solve_ivp(lambda tt, z, s=sgn: [z[1], s, z[0] ** 2], (t, t + 10.0), [*y, cost], events=surface,
                      rtol=1e-12, atol=1e-16, method="DOP853", max_step=step)     # no zero pair inside a step
        t, (y0, y1, cost) = float(r.t_events[0][0]), r.y_events[0][0]
        y, sgn = np.array([y0, y1]), -sgn
        times.append(t)
    d = np.diff(times)
    q = d[-1] / d[-2]
    tail_t = d[-1] * q / (1 - q)     # the remaining intervals, geometric (their cost, ~ q^5 a cycle, is below 1e-15)
    return cost, t + tail_t, times


def test_the_chattering_reference():
    J, T, times = chattering_optimum()
    d = np.diff(times)
    assert d[-2] / d[-1] == pytest.approx(4.13015995, rel=1e-6)
    assert T == pytest.approx(2.9199324628, abs=1e-8)
    assert J == pytest.approx(0.268393830569, abs=1e-10)


@pytest.mark.parametrize("start", [None, Guess(costate0=[-1.2, -1.5], tf=3.2)])
def test_a_finite_switch_extremal_of_fuller_is_not_called_converged(start):
    ext = solve(FULLER, start)
    assert not ext.converged and ext.status is Status.CHATTERING, ext.reason
    assert "chattering" in ext.reason
    (c,) = ext.extra["chattering"]
    assert c["control"] == "u" and c["end"] == "t_f" and c["switches"] >= 1
    J, T, _ = chattering_optimum()
    assert J - 1e-9 <= ext.cost < J + 2e-3          # a finite approximation: above the chattering cost
    assert ext.tf < T


def test_verify_says_the_end_point_is_not_strictly_bang_bang(tmp_path):
    ext = solve(FULLER, None)
    path = tmp_path / "fuller.json"
    ext.to_json(path)
    model = tmp_path / "fuller_model.py"
    model.write_text(
        "import sympy as sp\nfrom pmp_shoot import Control, Problem, free\n"
        "x1, x2, u = sp.symbols('x1 x2 u', real=True)\n"
        "PROBLEM = Problem(name='fuller_test', states=(x1, x2), controls=(Control(u, -1, 1),), dynamics=(x2, u),\n"
        "                  lagrange=x1 ** 2, final_time=free(guess=3.0), initial=(0.0, 1.0), final=(0.0, 0.0))\n")
    r = subprocess.run([sys.executable, "-m", "pmp_shoot.cli", "verify", "--model", str(model), "--extremal",
                        str(path), "--json", str(tmp_path / "v.json")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 1, r.stdout + r.stderr
    report = json.loads((tmp_path / "v.json").read_text())
    sbb = report["strict_bang_bang"]
    assert not sbb["holds"] and abs(sbb["endpoints"]["u"]["tf"]["phi"]) < 1e-9
    assert any("t_f" in line for line in sbb["chattering"])
    assert math.isfinite(sbb["endpoints"]["u"]["t0"]["phi"]) and abs(sbb["endpoints"]["u"]["t0"]["phi"]) > 1e-3


def test_an_order_1_end_point_is_a_junction_not_chattering():
    """x' = u, |u| <= 1, min int x^2, x(0) = 1 to x(t_f) = 0, t_f free (written here): u = -1,
    t_f = 1, cost 1/3, lambda(t) = -(1 - t)^2, so phi = lambda vanishes at t_f (H(t_f) = 0) -- but
    phi'' = 2u: the singular arc x = 0 has order 1, the end point is a junction with it (staying at
    0 costs nothing), no chattering, and the extremal is converged."""
    x, w = sp.symbols("x w", real=True)
    problem = Problem(name="order_one_end_test", states=(x,), controls=(Control(w, -1, 1),), dynamics=(w,),
                      lagrange=x ** 2, final_time=free(guess=1.2), initial=(1.0,), final=(0.0,))
    ext = solve(problem, Guess(costate0=[-0.8], tf=1.2))
    assert ext.converged, ext.reason
    assert "chattering" not in ext.extra and "chattering" not in ext.reason
    assert ext.tf == pytest.approx(1.0, abs=1e-9) and ext.cost == pytest.approx(1 / 3, abs=1e-9)
    assert ext.costate0[0] == pytest.approx(-1.0, abs=1e-8)
