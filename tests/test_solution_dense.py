"""The solution a user can use: ``ext.state(t)``, ``costate(t)``, ``control(t)``,
``switching_functions(t)`` (dense, vectorized), ``ext.plot()``, the status code, against the
closed forms of tests/references.py and a plain solve_ivp of the problem's own equations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pmp_shoot
from pmp_shoot.errors import InputError
from pmp_shoot.models import load_problem
from pmp_shoot.solution.extremal import Extremal, Status, status_of
from tests import references as R

#: rough guesses from which each problem converges (tests/test_cli.py's)
GUESSES = {
    "double_integrator": {"costate0": [1.2, 0.9], "tf": 2.3},
    "double_integrator_energy": {"costate0": [10.0, 5.0]},
    "lq_terminal": {"costate0": [2.0, 2.0]},
    "harmonic_lq": {"costate0": [-1.0]},
    "lunar_landing": {"costate0": [-0.1, 0.1, 0.3], "tf": 1.2},
}


def _times(ref, k=23):
    """Interior times away from the reference's switching times (where u jumps)."""
    ts = np.linspace(0.0, ref["tf"], k)
    for s in ref["switching_times"]:
        ts = ts[np.abs(ts - s) > 1e-6]
    return ts


@pytest.fixture(scope="module")
def extremals():
    return {name: pmp_shoot.solve(load_problem(name), g, nodes=3) for name, g in GUESSES.items()}


@pytest.mark.parametrize("name", sorted(GUESSES))
def test_dense_trajectory_against_the_closed_form(name, extremals):
    ext, ref = extremals[name], R.ALL[name]()
    assert ext.converged, ext.reason
    ts = _times(ref)
    X, L, U = ext.state(ts), ext.costate(ts), ext.control(ts)
    n, m = len(ref["initial_state"]), len(ext.problem.control_names)
    assert X.shape == (ts.size, n) and L.shape == (ts.size, n) and U.shape == (ts.size, m)
    for k, t in enumerate(ts):
        assert np.max(np.abs(X[k] - ref["state"](t))) < 1e-8, t
        assert np.max(np.abs(L[k] - ref["costate"](t))) < 1e-8, t
        assert np.max(np.abs(U[k] - np.atleast_1d(ref["control"](t)))) < 1e-8, t
    # scalar and two-dimensional times
    assert ext.state(float(ts[3])).shape == (n,)
    assert ext.control(ts[:6].reshape(2, 3)).shape == (2, 3, m)
    assert np.array_equal(ext.state(ts[:6].reshape(2, 3)).reshape(6, n), X[:6])


def test_switching_function_of_the_double_integrator(extremals):
    """phi = dH/du = lambda_2 = 1 - t (lambda(0) = (1, 1)): zero at the switch t = 1."""
    ext = extremals["double_integrator"]
    ts = np.linspace(0.0, 2.0, 17)
    assert np.max(np.abs(ext.switching_functions(ts)[:, 0] - (1.0 - ts))) < 1e-8


def test_double_integrator_state_by_solve_ivp(extremals):
    """x1' = x2, x2' = u with u = ext.control(t) piecewise: solve_ivp on each arc from the dense
    state at its start reaches the dense state at its end to 1e-10."""
    ext = extremals["double_integrator"]
    edges = [0.0, *ext.all_switching_times(), ext.tf]
    for a, b in zip(edges[:-1], edges[1:]):
        u = float(ext.control(0.5 * (a + b))[0])
        sol = solve_ivp(lambda t, x, u=u: [x[1], u], (a, b), ext.state(a), rtol=1e-12, atol=1e-13, method="DOP853")
        assert np.max(np.abs(sol.y[:, -1] - ext.state(b))) < 1e-10


def test_times_outside_and_no_problem(extremals):
    ext = extremals["lq_terminal"]
    with pytest.raises(InputError, match="outside"):
        ext.state(ext.tf * 1.01)
    with pytest.raises(InputError, match="outside"):
        ext.control([-0.1, 0.5])
    with pytest.raises(InputError, match="numbers"):
        ext.state("a")
    bare = Extremal.from_dict(ext.to_dict())
    with pytest.raises(InputError, match="does not carry its problem"):
        bare.state(0.5)
    again = Extremal.from_dict(ext.to_dict(), load_problem("lq_terminal"))
    ts = np.linspace(0, ext.tf, 9)
    assert np.max(np.abs(again.state(ts) - ext.state(ts))) < 1e-12


def test_plot_writes_a_figure(extremals, tmp_path):
    ext = extremals["double_integrator"]
    out = tmp_path / "e.png"
    fig = ext.plot(out, npoints=301)
    assert out.stat().st_size > 10000 and fig.axes


def test_status_codes(extremals):
    assert extremals["lq_terminal"].status is Status.CONVERGED
    assert status_of(False, "converged to another extremal: cost 1 against 2") is Status.OTHER_EXTREMAL
    assert status_of(False, "transcription failed: IPOPT status Maximum_Iterations_Exceeded") \
        is Status.TRANSCRIPTION_FAILED
    assert status_of(False, "the Legendre condition fails along the extremal") is Status.LEGENDRE_FAILED
    assert status_of(False, "Newton: residual 1e-3 after 50 iterations") is Status.NOT_CONVERGED


def test_the_public_api_exports_what_it_returns():
    for name in ("Extremal", "Status", "PmpError", "Ball", "t", "ControlLaw", "register_law", "Structure"):
        assert hasattr(pmp_shoot, name), name
        assert name in pmp_shoot.__all__
    assert issubclass(InputError, pmp_shoot.PmpError)
