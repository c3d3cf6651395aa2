"""The compiled code's reuse (issue 21): one integrator for every problem, one kernel module per
problem *structure* (values are run-time data), a light command line.

The answers are checked against the closed form of the minimum-energy double integrator written with
literal boundary values: min 1/2 int u^2, x1' = x2, x2' = u, t_f = 1, (a, 0) -> (b, 0) gives
u = 6 (b - a)(1 - 2 t), lambda(0) = (12 (b - a), 6 (b - a)) and the cost 6 (b - a)^2.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import sympy as sp

from pmp_shoot import Control, Problem, free, solve
from pmp_shoot.flow import HamiltonianFlow
from pmp_shoot.flow.compiled import cache_key, compiled_core, compiled_module
from pmp_shoot.solution.guess import Guess

x1, x2, u, k = sp.symbols("x1 x2 u k", real=True)


def _energy(name: str = "energy_literal", a: float = -1.0, b: float = 0.0, **changes) -> Problem:
    statement = dict(name=name, states=(x1, x2), controls=(u,), dynamics=(x2, u), lagrange=u ** 2 / 2,
                     final_time=1.0, initial=(a, 0.0), final=(b, 0.0))
    statement.update(changes)
    return Problem(**statement)


def test_the_structure_key_ignores_values_and_names_only():
    base = cache_key(_energy())
    assert cache_key(_energy(name="renamed", a=-2.5, b=0.75)) == base
    assert cache_key(_energy(final_time=2.0)) == base                        # a fixed t_f: run-time data
    assert compiled_module(_energy(name="n" * 300)) is compiled_module(_energy())   # no name in the cache's files
    # what changes the derived system changes the key
    assert cache_key(_energy(final=(0.0, free()))) != base                   # a final component freed
    assert cache_key(_energy(initial=(free(), 0.0))) != base
    assert cache_key(_energy(dynamics=(x2, u - x1))) != base
    assert cache_key(_energy(controls=(Control(u, -5, 5),))) != base               # bounds shape the control law
    assert cache_key(_energy(final_time=free(guess=1.0))) != base


@pytest.mark.parametrize("a, b", [(-1.0, 0.0), (-2.0, 0.5), (3.0, 1.0)])
def test_problems_of_one_structure_share_one_module_and_keep_their_own_values(a, b):
    problem = _energy(name=f"energy_{a}_{b}".replace(".", "p").replace("-", "m"), a=a, b=b)
    assert compiled_module(problem) is compiled_module(_energy())
    flow = HamiltonianFlow(problem)
    assert flow.terminal_labels[0] == f"x1(t_f) = {sp.sympify(b)}"
    ext = solve(problem, Guess(costate0=[1.0, 1.0], tf=1.0))
    assert ext.converged
    np.testing.assert_allclose(ext.costate0, [12 * (b - a), 6 * (b - a)], rtol=1e-9, atol=1e-9)
    assert ext.cost == pytest.approx(6 * (b - a) ** 2, rel=1e-9, abs=1e-12)
    # the terminal conditions read this problem's final value: zero at its extremal, not at another's
    r, _, _ = flow.terminal(flow(np.r_[a, 0.0, ext.costate0], 0.0, 1.0).y, gradients=False)
    assert np.max(np.abs(r)) < 1e-9


def test_one_integrator_for_every_problem():
    kernels = compiled_module(_energy())
    other = compiled_module(_energy(dynamics=(x2, -k * x1 + u), parameters={k: 0.5}))
    assert kernels is not other
    assert HamiltonianFlow(_energy())._core is compiled_core()
    assert not hasattr(kernels, "flow") and hasattr(compiled_core(), "flow")


def _python(code: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env=dict(os.environ, **env), timeout=600)


def test_help_and_import_load_neither_sympy_scipy_nor_numba():
    r = _python("""
        import sys
        from pmp_shoot.cli import main
        code = main(["--help"])
        import pmp_shoot
        print("HEAVY", sorted(m for m in ("sympy", "scipy", "numba") if m in sys.modules), code)
    """)
    assert r.returncode == 0, r.stderr
    assert "HEAVY [] 0" in r.stdout and "{solve,transcribe,verify,continue,atlas}" in r.stdout


def test_the_light_help_is_the_full_parsers_help():
    from pmp_shoot.cli import _top_help, build_parser

    assert _top_help() == build_parser(["solve"]).format_help()


def test_a_cold_start_says_what_it_compiles_once(tmp_path):
    model = tmp_path / "spring.py"
    model.write_text(textwrap.dedent('''
        import sympy as sp
        from pmp_shoot import Problem
        x1, x2, u, k = sp.symbols("x1 x2 u k", real=True)
        PROBLEM = Problem(name="spring_announce", states=(x1, x2), controls=(u,),
                          dynamics=(x2, -k * x1 + u), lagrange=u ** 2 / 2, final_time=1.0,
                          initial=(-1.0, 0.0), final=(0.0, 0.0), parameters={k: 0.25})
    '''))
    guess = tmp_path / "g.json"
    guess.write_text('{"costate0": [12.0, 6.0], "tf": 1.0}')
    cmd = [sys.executable, "-m", "pmp_shoot.cli", "solve", "--quiet", "--model", str(model), "--guess", str(guess)]
    env = dict(os.environ, PMP_SHOOT_CACHE=str(tmp_path / "cache"))
    first = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count("compiling the kernels of spring_announce") == 1, first.stderr
    second = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert second.returncode == 0 and "compiling" not in second.stderr, second.stderr
    timing = re.compile(r", [0-9.]+ s")
    assert timing.sub("", first.stdout) == timing.sub("", second.stdout)
