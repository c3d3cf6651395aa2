"""The compiled flow: against scipy's solve_ivp on the paper's equations typed in here, exact
Jacobians against finite differences, H constant, saturation events, argument checks, and the
compiled-module cache (a second process does not recompile; damaged or unusable caches)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pmp_shoot.errors import InputError
from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.models import saturated_energy, underwater_vehicle

from . import references as R

M1, M3 = 13.2, 25.6
LAM0 = np.array([2.292734512, 0.0, 0.05051852406, 10.5257053, 2.229258619, -0.2310353376])


def paper_rhs(I: float):
    """The vehicle's state equations and the paper's costate equations (1)-(6) (m3 in (6)),
    controls u_i = sign(phi_i), phi = (lambda4/m1, lambda5/m3, lambda6/I), with signs s."""
    a = (M3 - M1) / I

    def rhs(t, y, s):
        x, z, th, v1, v3, om, l1, l2, l3, l4, l5, l6 = y
        u1, u2, u3 = s
        c, sn = math.cos(th), math.sin(th)
        return [c * v1 + sn * v3, c * v3 - sn * v1, om,
                -v3 * om * M3 / M1 + u1 / M1, v1 * om * M1 / M3 + u2 / M3, a * v1 * v3 + u3 / I,
                0.0, 0.0, l1 * (v1 * sn - v3 * c) + l2 * (v1 * c + v3 * sn),
                -l1 * c + l2 * sn - l5 * om * M1 / M3 - l6 * v3 * a,
                -l1 * sn - l2 * c + l4 * om * M3 / M1 - l6 * v1 * a,
                -l3 + l4 * v3 * M3 / M1 - l5 * v1 * M1 / M3]
    return rhs, (lambda y: y[9] / M1, lambda y: y[10] / M3, lambda y: y[11] / I)


def scipy_flow(y0, t1, I=2.0):
    """solve_ivp (DOP853, rtol 1e-13) of the paper's equations with the switches as terminal events."""
    rhs, phis = paper_rhs(I)
    return R.bang_flow(rhs, phis, y0, t1, tol=1e-13)


@pytest.fixture(scope="module")
def vehicle_flow():
    return HamiltonianFlow(underwater_vehicle.PROBLEM)


def test_flow_against_solve_ivp_on_the_papers_equations(vehicle_flow):
    fl = vehicle_flow
    y0 = np.r_[fl.x0, LAM0]
    r = fl(y0, 0.0, 4.0)
    ref, sw = scipy_flow(y0, 4.0)
    assert r.converged and len(r.switches) == len(sw) == 4
    assert np.max(np.abs(np.array([s.t for s in r.switches]) - [t for t, _ in sw])) < 1e-9
    assert [s.control for s in r.switches] == [i for _, i in sw]
    assert np.max(np.abs(r.y - ref)) < 1e-8


def test_exact_jacobian_against_central_differences(vehicle_flow):
    fl = vehicle_flow
    y0 = np.r_[fl.x0, LAM0]
    phi0 = np.vstack([np.zeros((6, 6)), np.eye(6)])
    r = fl(y0, 0.0, 4.0, jacobian=phi0)
    h = 1e-6
    fd = np.column_stack([(fl(y0 + h * phi0[:, j], 0.0, 4.0).y - fl(y0 - h * phi0[:, j], 0.0, 4.0).y) / (2 * h)
                          for j in range(6)])
    assert np.max(np.abs(r.jacobian - fd)) / np.max(np.abs(fd)) < 1e-5


def test_hamiltonian_constant_along_a_bang_bang_trajectory(vehicle_flow):
    fl = vehicle_flow
    y0 = np.r_[fl.x0, LAM0]
    t = np.linspace(0, 9.0, 301)
    r = fl(y0, 0.0, 9.0, t_eval=t)
    H = fl.grid(r.y_eval)["H"]
    assert np.max(np.abs(H - H[0])) < 1e-10


def test_saturation_events_of_a_smooth_control():
    """u = clip(lambda, 0, 1) with lambda = 3 e^(t-2): the saturation event at t = 2 - ln 3."""
    fl = HamiltonianFlow(saturated_energy.PROBLEM)
    lam0 = 3.0 * math.exp(-2.0)
    t = np.linspace(0, 2, 201)
    phi0 = np.vstack([np.zeros((1, 1)), np.eye(1)])
    r = fl([0.0, lam0], 0.0, 2.0, t_eval=t, jacobian=phi0)
    assert r.converged and len(r.switches) == 1 and r.switches[0].kind == "upper"
    assert abs(r.switches[0].t - (2 - math.log(3))) < 1e-12
    # against solve_ivp of x' = -x + clip(lambda, 0, 1), lambda' = lambda
    sol = solve_ivp(lambda tt, y: [-y[0] + min(max(y[1], 0.0), 1.0), y[1]], (0, 2), [0.0, lam0],
                    method="DOP853", rtol=1e-13, atol=1e-13, t_eval=t)
    assert np.max(np.abs(r.y_eval - sol.y.T)) < 1e-10
    h = 1e-6
    fd = (fl([0.0, lam0 + h], 0, 2).y - fl([0.0, lam0 - h], 0, 2).y) / (2 * h)
    assert np.max(np.abs(r.jacobian[:, 0] - fd)) < 1e-7


@pytest.mark.parametrize("call, message", [
    (lambda fl, y: fl(y, 0.0, -5.0), "forward in time"),
    (lambda fl, y: fl(y, 3.0, 1.0), "forward in time"),
    (lambda fl, y: fl(y, 0.0, float("nan")), "must be finite"),
    (lambda fl, y: fl(y, 0.0, 1.0, t_eval=[0.5, 2.0]), "lie in"),
    (lambda fl, y: fl(y[:5], 0.0, 1.0), r"shape \(12,\).*got shape \(5,\)"),
    (lambda fl, y: fl(y, 0.0, 1.0, jacobian=np.eye(3)), "got shape"),
    (lambda fl, y: fl(y, 0.0, 1.0, sigma0=[1, 1]), "branch signs"),
    (lambda fl, y: fl(y, 0.0, 1.0, mode=["regularized"] * 3), "eps > 0"),
    (lambda fl, y: fl(y, 0.0, 1.0, detect=[True]), "one flag per control"),
])
def test_flow_arguments_are_checked(vehicle_flow, call, message):
    y0 = np.r_[vehicle_flow.x0, LAM0]
    with pytest.raises(InputError, match=message):
        call(vehicle_flow, y0)


def test_non_finite_state_is_not_ok(vehicle_flow):
    y0 = np.r_[vehicle_flow.x0, LAM0]
    y0[7] = np.nan
    r = vehicle_flow(y0, 0.0, 1.0)
    assert not r.converged and "non-finite" in r.reason


_SCRIPT = textwrap.dedent("""
    import numpy as np
    from pmp_shoot.flow import HamiltonianFlow
    from pmp_shoot.models import double_integrator
    fl = HamiltonianFlow(double_integrator.PROBLEM)
    r = fl([-1.0, 0.0, 1.0, 1.0], 0.0, 2.0)
    print("T", r.switches[0].t)
""")


def _run(env_cache: str, extra_env: dict | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PMP_SHOOT_CACHE=env_cache, NUMBA_DEBUG_CACHE="1", **(extra_env or {}))
    return subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, env=env, timeout=600)


def test_second_process_loads_compiled_kernels_from_disk(tmp_path):
    cache = str(tmp_path / "cache")
    first = _run(cache)
    assert first.returncode == 0, first.stderr
    assert "T 1.0" in first.stdout
    second = _run(cache)
    assert second.returncode == 0 and "data saved" not in second.stdout and "data loaded" in second.stdout


@pytest.mark.slow        # the same ground, lighter, in test_hostile.py (cache cases)
def test_unusable_or_damaged_caches_fall_back_with_one_warning(tmp_path):
    afile = tmp_path / "a_file"
    afile.write_text("not a folder")
    r = _run(str(afile))
    assert r.returncode == 0 and "T 1.0" in r.stdout
    assert r.stderr.count("warning: cache folder unusable") == 1 and "Traceback" not in r.stderr
    cache = tmp_path / "cache"
    assert _run(str(cache)).returncode == 0
    module = next(cache.glob("pmp_shoot_gen_*.py"))
    module.write_text(module.read_text()[:5000])            # a truncated module
    index = next((cache / "__pycache__").glob("*.aug_field_ptr-*.nbi"))
    index.write_bytes(index.read_bytes()[:10])               # a truncated numba index
    r = _run(str(cache))
    assert r.returncode == 0 and "T 1.0" in r.stdout and "Traceback" not in r.stderr
    assert "regenerated" in r.stderr


def _triple_integrator_flow(**options) -> HamiltonianFlow:
    """x1' = x2, x2' = x3, x3' = u, |u| <= 1, minimum time: lambda3 is a quadratic in t."""
    import sympy as sp

    from pmp_shoot import Control, Problem, free

    x1, x2, x3, u = sp.symbols("x1 x2 x3 u", real=True)
    pr = Problem(name="triple_integrator_test", states=(x1, x2, x3), controls=(Control(u, -1, 1),),
                 dynamics=(x2, x3, u), lagrange=1, final_time=free, initial=(0, 0, 0), final=(1, 0, 0))
    return HamiltonianFlow(pr, **options)


def _dip_costate(t1=1.0, width=0.07, depth=1e-5):
    """lambda(0) making phi = lambda3(t) = c (t - t1)(t - t1 - width), |phi| = depth at the dip."""
    c = depth / (width / 2) ** 2
    return np.array([0.0, 0.0, 0.0, 2 * c, c * (2 * t1 + width), c * t1 * (t1 + width)])


@pytest.mark.parametrize("hmax, nsamp", [(0.25, 16), (100.0, 16), (100.0, 4)])
def test_short_arc_inside_one_step_is_found(hmax, nsamp):
    """Two zeros 0.07 apart with phi ~ 1e-5 between them, whatever the step size."""
    r = _triple_integrator_flow(hmax=hmax, nsamp=nsamp)(_dip_costate(), 0.0, 3.0)
    ts = [s.t for s in r.switches]
    assert r.converged and len(ts) == 2, ts
    tol = 1e-12 if hmax <= 0.25 else 1e-8       # as accurate as phi: atol over |phi'| = 5.7e-4
    assert abs(ts[0] - 1.0) < tol and abs(ts[1] - 1.07) < tol


def test_touch_zero_is_not_a_switch():
    c = 1e-2
    r = _triple_integrator_flow(hmax=100.0)(np.array([0.0, 0.0, 0.0, 2 * c, 2 * c, c + 1e-12]), 0.0, 3.0)
    assert r.converged and not r.switches


def test_chattering_is_reported_not_looped():
    y0 = _dip_costate()
    r = _triple_integrator_flow(max_events=1, hmax=100.0)(y0, 0.0, 3.0)
    assert r.status == 1 and "chattering" in r.reason and len(r.switches) == 1
    assert len(_triple_integrator_flow(max_events=30, hmax=100.0)(y0, 0.0, 3.0).switches) == 2


def test_double_integrator_single_switch():
    from pmp_shoot.models import double_integrator

    fl = HamiltonianFlow(double_integrator.PROBLEM, hmax=10.0)
    r = fl(np.array([-1.0, 0.0, 1.0, 1.0]), 0.0, 2.0)
    assert len(r.switches) == 1 and abs(r.switches[0].t - 1.0) < 1e-13 and np.max(np.abs(r.y[:2])) < 1e-13
    assert not fl(np.array([-1.0, 0.0, 0.07, -1.0]), 0.0, 0.2).switches
