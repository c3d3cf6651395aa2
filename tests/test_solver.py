"""The globalized solve through the command line: a rough guess (the paper's I = 2 costates and t_f
perturbed by +-5 %, the draws of scripts/bench_basin.py) taken by ``pmp-shoot solve --guess`` to
one of the two known best extremals, checked against the paper's Table 1 and against an
independent scipy re-integration of the vehicle's equations under the extremal's controls."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pmp_shoot.cli import main

from .conftest import PAPER_COSTATE0, PAPER_TF
from .test_direct import WF, _vehicle_endpoint

#: Table 1's t_f to our 10 digits (the paper prints 9.63621866, 4.6e-7 above) and the faster 16-arc extremal
TABLE1_TF = 9.6362182028
FASTER_TF = 9.6275238968


def _perturbed(level: float, count: int, seed: int = 0) -> list[dict]:
    """The first ``count`` guesses of scripts/bench_basin.py at +-``level`` (each component of
    lambda(0), then t_f, multiplied by 1 + level U(-1, 1))."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        lam = np.array(PAPER_COSTATE0) * (1 + level * rng.uniform(-1, 1, 6))
        tf = PAPER_TF * (1 + level * rng.uniform(-1, 1))
        out.append({"costate0": [float(v) for v in lam], "tf": float(tf)})
    return out


@pytest.mark.slow
@pytest.mark.parametrize("index", [1, 2])
def test_a_rough_guess_reaches_a_known_best_extremal(index, tmp_path, capsys):
    """Guess 1 (Newton and the guess's structure fail; the transcription from its trajectory lands
    on Table 1) and guess 2 (the transcription from its trajectory lands on a slower extremal,
    t_f = 10.069, not in the catalogue: the generic starts find the faster 16-arc one)."""
    guess, out = tmp_path / "g.json", tmp_path / "e.json"
    guess.write_text(json.dumps(_perturbed(0.05, index + 1)[index]))
    code = main(["solve", "--guess", str(guess), "--json", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert code == 0
    d = json.loads(out.read_text())
    assert d["converged"] and d["residual_norm"] < 1e-10 and d["terminal_error"] < 1e-9
    assert d["hamiltonian_drift"] < 1e-9 and d["maximum_condition"] < 1e-12
    routes = d["extra"]["routes"]
    assert [r["route"] for r in routes][:2] == ["newton", "structure"]
    assert d["extra"]["route"] == next(r["route"] for r in routes if r.get("kept"))
    line = next(ln for ln in text.splitlines() if ln.startswith("route: "))
    assert "(kept)" in line and all(f"{r['route']}: " in line for r in routes)
    assert min(abs(d["tf"] - TABLE1_TF), abs(d["tf"] - FASTER_TF)) < 1e-8
    if abs(d["tf"] - TABLE1_TF) < 1e-8:
        assert abs(d["tf"] - PAPER_TF) < 1e-6          # the paper prints 8 digits, 4.6e-7 above ours
    # independent: the paper's equations typed in, integrated by scipy under the extremal's bang controls
    # (the arcs' ends are the located events, good to ~1e-9: 1.4e-8 in theta(t_f) on the 16-arc extremal;
    # test_direct checks that one to 1e-7 too; another extremal misses w_f by O(1))
    arcs = [(a["t0"], a["t1"], a["u"]) for a in d["arcs"]]
    assert abs(arcs[-1][1] - d["tf"]) < 1e-12 and all(abs(abs(u) - 1.0) < 1e-15 for _, _, us in arcs for u in us)
    assert np.max(np.abs(_vehicle_endpoint(arcs, 2.0) - WF)) < 1e-7


def test_the_api_refuses_what_is_not_a_problem_in_one_line():
    """Issue 20: solve('x', g), solve(None, g), verify(ext, problem='x') and continuation with a
    dict or None for the extremal ended in AttributeErrors."""
    import pmp_shoot
    from pmp_shoot.errors import InputError
    from pmp_shoot.models import double_integrator

    g = {"costate0": [1.0, 1.0], "tf": 2.0}
    for bad in ("x", None, 3):
        with pytest.raises(InputError, match="expected a pmp_shoot.Problem"):
            pmp_shoot.solve(bad, g)
        with pytest.raises(InputError, match="expected a pmp_shoot.Problem"):
            pmp_shoot.transcribe(bad)
    ext = pmp_shoot.Extremal.from_dict({"schema": "pmp_shoot.extremal/2", "converged": True, "reason": "",
                                        "model": "double_integrator", "parameters": {}, "tf": 2.0,
                                        "costate0": [1.0, 1.0], "state0": [-1.0, 0.0], "switching_times": {},
                                        "arcs": [], "switches": [], "residual_norm": 0.0, "residual_history": [],
                                        "hamiltonian_drift": 0.0, "terminal_error": 0.0, "maximum_condition": 0.0})
    with pytest.raises(InputError, match="expected a pmp_shoot.Problem"):
        pmp_shoot.verify(ext, problem="x")
    for bad in ({"tf": 1.0}, None):
        with pytest.raises(InputError, match="expected an Extremal"):
            pmp_shoot.continuation(double_integrator.PROBLEM, "b", bad, 2.0)
