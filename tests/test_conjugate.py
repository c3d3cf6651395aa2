"""Conjugate and focal times from the Jacobi fields, against closed forms.

- harmonic_lq (tests/references.py): x = sin t / sin T, the Jacobi field delta x = sin t, the
  conjugate time pi: T = 4 is not a local minimum, T = 2 is;
- the same Lagrangian with x(0) = 1, x(T) free and a terminal cost k x^2 / 2 (written here): the
  focal row delta lambda + k delta x = cos t + k sin t vanishes first at t = pi - atan(1/k)
  (3 pi / 4 for k = 1); the second variation restricted to Jacobi fields, sin T (cos T + k sin T),
  changes sign there;
- geodesics of the round sphere in free time (written here): min int (1 + |u|^2/2) dt along
  the equator at speed sqrt(2) (H = 0), conjugate at arclength pi: t_c = pi / sqrt(2) (the
  normalized test of a free t_f).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from pmp_shoot import Problem, free
from pmp_shoot.analysis import conjugate_points, segments_of
from pmp_shoot.analysis.conjugate import initial_directions, jacobi_fields
from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.models import harmonic_lq, turnpike
from pmp_shoot.shooting.assembly import ArcMode
from pmp_shoot.shooting.formulations import Segment
from pmp_shoot.shooting.solve import shoot
from tests import references as R

_x, _u, _T, _k = sp.symbols("x u T k", real=True)
FOCAL = Problem(name="harmonic_focal_test", states=(_x,), controls=(_u,), dynamics=(_u,),
                lagrange=(_u ** 2 - _x ** 2) / 2, mayer=_k * _x ** 2 / 2, final_time=_T, initial=(1,), final=(free,),
                parameters={_T: 2.0, _k: 1.0}, conditions=[_T > 0])

_th, _ph, _u1, _u2, _Phi = sp.symbols("theta phi u1 u2 Phi", real=True)
SPHERE = Problem(name="sphere_geodesic_test", states=(_th, _ph), controls=(_u1, _u2),
                 dynamics=(_u1, _u2 / sp.sin(_th)), lagrange=1 + (_u1 ** 2 + _u2 ** 2) / 2,
                 final_time=free(guess=2.0), initial=(sp.pi / 2, 0), final=(sp.pi / 2, _Phi), parameters={_Phi: 4.0})


@pytest.fixture(scope="module")
def harmonic():
    return HamiltonianFlow(harmonic_lq.PROBLEM)


def _solve(flow, costate0, tf=None):
    ext = shoot(flow, costate0, tf, nodes=4, fallback_nodes=None)
    assert ext.converged, ext.reason
    return ext


@pytest.mark.parametrize("T", [4.0, 2.0])
def test_harmonic_conjugate_time(harmonic, T):
    ref = R.harmonic_lq(T=T)
    fl = harmonic.with_parameters({"T": T})
    ext = _solve(fl, [0.0])
    assert ext.costate0[0] == pytest.approx(ref["costate0"][0], abs=1e-10)
    rep = conjugate_points(fl, segments_of(fl, ext))
    assert rep.converged and rep.test == "conjugate"
    assert rep.legendre["d2H_du2_max_eigenvalue"] == pytest.approx(-1.0)
    if ref["local_minimum"]:
        assert rep.conjugate_times == [] and rep.verdict == "local minimum"
    else:
        assert rep.verdict == "not a local minimum"
        assert abs(rep.conjugate_times[0] - ref["conjugate_time"]) < 1e-8


def test_harmonic_jacobi_field_is_sin_t(harmonic):
    """The Jacobi field of delta lambda(0) = 1 is (sin t, cos t), through the multiple-shooting nodes."""
    ext = _solve(harmonic, [0.0])
    f = jacobi_fields(harmonic, segments_of(harmonic, ext), initial_directions(harmonic), points=50)
    assert f.converged and len(set(f.segment.tolist())) == 4
    assert np.max(np.abs(f.fields[:, 0, 0] - np.sin(f.t))) < 1e-10
    assert np.max(np.abs(f.fields[:, 1, 0] - np.cos(f.t))) < 1e-10


@pytest.mark.parametrize("T", [2.0, 2.5])
def test_focal_time_with_a_terminal_cost(T):
    fl = HamiltonianFlow(FOCAL, {"T": T})
    ext = _solve(fl, [0.0])
    # the extremal: x = cos t + B sin t with lambda(T) = -k x(T) (x' = lambda): B = (sin T - cos T)/(cos T + sin T)
    B = (math.sin(T) - math.cos(T)) / (math.cos(T) + math.sin(T))
    assert ext.costate0[0] == pytest.approx(B, abs=1e-10)
    rep = conjugate_points(fl, segments_of(fl, ext))
    assert rep.test == "focal"
    tc = math.pi - math.atan(1.0)
    if T < tc:
        assert rep.verdict == "local minimum" and rep.conjugate_times == []
    else:
        assert rep.verdict == "not a local minimum"
        assert abs(rep.conjugate_times[0] - tc) < 1e-8
        assert math.sin(T) * (math.cos(T) + math.sin(T)) < 0      # the second variation is negative


@pytest.mark.parametrize("Phi", [4.0, 2.0])
def test_sphere_geodesic_normalized_test(Phi):
    fl = HamiltonianFlow(SPHERE, {"Phi": Phi})
    ext = _solve(fl, [0.0, 1.3], Phi / 1.3)
    assert ext.tf == pytest.approx(Phi / math.sqrt(2), abs=1e-10)
    assert np.allclose(ext.costate0, [0.0, math.sqrt(2)], atol=1e-10)
    rep = conjugate_points(fl, segments_of(fl, ext))
    assert rep.test.endswith("normalized (free t_f)")
    tc = math.pi / math.sqrt(2)
    if ext.tf < tc:
        assert rep.verdict == "local minimum" and rep.conjugate_times == []
    else:
        assert rep.verdict == "not a local minimum"
        assert abs(rep.conjugate_times[0] - tc) < 1e-8


def test_bang_singular_extremal_is_undecided():
    """turnpike (tests/references.py): bang, singular (u = 0, x = lambda = 0), bang.  The singular
    control does not depend on lambda, so no Jacobi field moves the state: the test matrix is
    singular everywhere, said so (verdict undecided); the generalized Legendre-Clebsch coefficient
    on the singular arc is -2 (the reference's (-1)^1 d(phi'')/du)."""
    ref = R.turnpike()
    fl = HamiltonianFlow(turnpike.PROBLEM)
    t1, t2 = ref["switching_times"]

    def y(t):
        return np.r_[ref["state"](t), ref["costate"](t)]
    segs = [Segment(0.0, t1, y(0.0), ArcMode(mode=(0,))), Segment(t1, t2, y(t1), ArcMode(mode=(1,))),
            Segment(t2, ref["tf"], y(t2), ArcMode(mode=(0,)))]
    rep = conjugate_points(fl, segs, points=120)
    assert rep.converged and rep.verdict == "undecided" and rep.degenerate
    assert rep.legendre["controls"]["u"]["singular"]["glc_max"] == pytest.approx(-2.0, abs=1e-9)
    assert len(rep.pieces) == 1 and rep.pieces[0]["degenerate"] and rep.pieces[0]["conjugate_times"] == []


def _verify(*args):
    return subprocess.run([sys.executable, "-m", "pmp_shoot.cli", "verify", *args], capture_output=True, text=True,
                          timeout=900)


@pytest.mark.parametrize("T, code", [(None, 1), ("2", 0)])
def test_verify_command_harmonic(tmp_path, T, code):
    """pmp-shoot verify --model harmonic_lq (T = 4): t_c = pi, not a local minimum, exit 1;
    --param T=2: no conjugate time in (0, 2], local minimum, exit 0."""
    out = tmp_path / "h.json"
    args = ["--model", "harmonic_lq", "--json", str(out), "--quiet"] + (["--param", f"T={T}"] if T else [])
    r = _verify(*args)
    assert r.returncode == code, r.stderr
    d = json.loads(out.read_text())
    assert d["schema"] == "pmp_shoot.verify/1" and d["ok"] is (code == 0)
    c = d["conjugate_points"]
    ref = R.harmonic_lq(T=float(T or 4))
    if ref["local_minimum"]:
        assert c["verdict"] == "local minimum" and c["conjugate_times"] == []
    else:
        assert c["verdict"] == "not a local minimum"
        assert abs(c["conjugate_times"][0] - math.pi) < 1e-8
    assert d["ssc"] is None and d["arc_optimization"] is None


def test_saturated_arcs_are_not_conjugate_times():
    """min 1/2 int u^2, x1' = x2, x2' = u, |u| <= 5, (-1, 0) -> (0, 0), t_f = 1 (written here).
    By symmetry u = 5 on [0, tau], 5 (1 - 2t) / (1 - 2 tau) on [tau, 1 - tau], -5 after; the
    displacement 1 gives (1/2 - tau)^2 = 3/20, lambda1 = 5 / (1/2 - tau), lambda2(0) = lambda1 / 2.
    On the initial saturated arc the Jacobi fields' state part is 0 (det M = 0 there: no conjugate
    time), and convexity makes the extremal the global minimum: never "not a local minimum"."""
    x1, x2, u = sp.symbols("x1 x2 u", real=True)
    from pmp_shoot import Control, solve
    from pmp_shoot.solution.guess import Guess

    problem = Problem(name="saturated_energy_test", states=(x1, x2), controls=(Control(u, -5, 5),),
                      dynamics=(x2, u), lagrange=u ** 2 / 2, final_time=1.0, initial=(-1.0, 0.0), final=(0.0, 0.0))
    L = math.sqrt(3 / 20)
    ext = solve(problem, Guess(costate0=[12.0, 6.0], tf=1.0))
    assert ext.converged
    np.testing.assert_allclose(ext.costate0, [5 / L, 2.5 / L], rtol=1e-9)
    fl = HamiltonianFlow(problem)
    rep = conjugate_points(fl, segments_of(fl, ext))
    assert rep.verdict == "local minimum", rep.reason
    assert rep.conjugate_times == []
    (a0, a1), (b0, b1) = rep.saturated_arcs
    spacing = 1.0 / (rep.grid - 1) + 1e-12
    assert a0 <= spacing and abs(a1 - (0.5 - L)) <= 2 * spacing
    assert abs(b0 - (0.5 + L)) <= 2 * spacing and b1 == pytest.approx(1.0)
