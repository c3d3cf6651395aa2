"""A limit met during a run is a result, never "bad input" after the work (issue 20, item 6).

The regularization homotopy adds shooting segments as eps decreases (like eps^(-1/(2q))); past the
dense multiple shooting's cap it used to raise the segment check's InputError (exit 2) after
minutes of work, with nothing written.  Now the nodes are capped, the homotopy goes on, and if it
stops afterwards the solution says which limit was met and the command line exits 3 with the
members written.  And --eps-min is honoured when the start's eps is already below it.
"""

from __future__ import annotations

import argparse
import json
from types import SimpleNamespace

import numpy as np

from pmp_shoot.cli.exits import EXIT_FAILED, EXIT_NOT_CONVERGED
from pmp_shoot.cli.solve_singular import report
from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.models import load_problem
from pmp_shoot.singular import family as family_module
from pmp_shoot.singular import pipeline
from pmp_shoot.singular.eps_path import eps_continuation
from pmp_shoot.singular.pipeline import solve_singular
from pmp_shoot.singular.regularization import RegularizedShooting
from tests import references as R

CAP = 12


def _lunar_start():
    ref = R.lunar_landing()
    pr = load_problem("lunar_landing")
    fl = HamiltonianFlow(pr).with_eps(1e-2)
    sh = RegularizedShooting(fl, "u", np.linspace(0, 1, 5))
    return ref, pr, fl, sh, sh.initial_vector(np.r_[fl.x0, ref["costate0"]], ref["tf"])


def _more_than_the_cap(eps: float) -> int:
    return 8 if eps > 5e-3 else 40


def test_the_segment_cap_is_met_as_a_result(monkeypatch):
    monkeypatch.setattr(family_module, "MAX_SEGMENTS", CAP)
    monkeypatch.setattr(pipeline, "MAX_SEGMENTS", CAP)
    ref, _, fl, sh, z = _lunar_start()
    sol = solve_singular(fl, "u", sh, z, 1e-3, continuation=eps_continuation(), nodes=_more_than_the_cap)
    assert sol.converged, sol.reason
    assert f"capped at {CAP}" in sol.reason and not sol.limit
    assert max(m["nodes"] for m in sol.members) <= CAP
    assert abs(sol.members[-1]["tf"] - ref["tf"]) < 1e-2          # still the lunar landing's extremal


def test_a_run_stopped_after_the_cap_exits_3_with_its_members_written(monkeypatch, tmp_path):
    monkeypatch.setattr(family_module, "MAX_SEGMENTS", CAP)
    monkeypatch.setattr(pipeline, "MAX_SEGMENTS", CAP)
    _, pr, fl, sh, z = _lunar_start()
    real = eps_continuation()
    calls = []

    def stops_on_the_second_step(*args):
        calls.append(args)
        return real(*args) if len(calls) == 1 else SimpleNamespace(points=[], reason="corrector failed (test)")

    jsonl = tmp_path / "members.jsonl"
    sol = solve_singular(fl, "u", sh, z, 1e-4, continuation=stops_on_the_second_step, nodes=_more_than_the_cap,
                         jsonl=jsonl)
    assert not sol.converged and f"capped at {CAP}" in sol.limit and "corrector failed (test)" in sol.reason
    lines = [json.loads(s) for s in jsonl.read_text().splitlines() if s.strip()]
    assert len(lines) == len(sol.members) == 2 and all(m["converged"] for m in lines)
    args = argparse.Namespace(quiet=True, json=str(tmp_path / "sol.json"), plot=None)
    assert report(sol, args, pr) == EXIT_FAILED
    assert json.loads((tmp_path / "sol.json").read_text())["limit"] == sol.limit
    sol.limit = ""                                               # the same stop without a limit: exit 1
    assert report(sol, args, pr) == EXIT_NOT_CONVERGED


def test_eps_min_above_the_start_gives_the_start_member_only():
    _, _, fl, sh, z = _lunar_start()
    sol = solve_singular(fl, "u", sh, z, 5e-2, continuation=eps_continuation(), nodes=lambda eps: 8)
    assert sol.converged and len(sol.members) == 1 and sol.eps == sh.eps


def test_a_large_multiple_shooting_system_takes_sparse_newton_steps():
    """solve(nodes=999) of a 2-state problem (4000 unknowns) used to run dense trust-region steps
    (O(n^3) each: no answer in 300 s); above LARGE_SYSTEM unknowns Newton solves its steps with a
    sparse LU of the block-bidiagonal Jacobian.  The answer is the closed form lambda(0) = (12, 6)."""
    from pmp_shoot import solve
    from pmp_shoot.models.double_integrator_energy import PROBLEM as DI
    from pmp_shoot.shooting.newton import LARGE_SYSTEM, NewtonOptions, newton

    ext = solve(DI, {"costate0": [11.0, 5.0], "tf": 1.0}, nodes=999, strategy="newton")
    assert ext.converged and ext.nodes == 999
    np.testing.assert_allclose(ext.costate0, [12.0, 6.0], rtol=1e-10)
    n = LARGE_SYSTEM + 10                          # x_k - x_{k-1} = 1, x_0 = 0: x_k = k (bidiagonal)

    def fun(z):
        J = np.eye(n) - np.eye(n, k=-1)
        return J @ z - 1.0, J

    rep = newton(fun, np.zeros(n), NewtonOptions(globalization="trust-region"))
    assert rep.converged and "sparse LU" in rep.method
    np.testing.assert_allclose(rep.z, np.arange(1, n + 1), rtol=1e-12)
