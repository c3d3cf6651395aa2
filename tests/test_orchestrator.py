"""The one orchestrator (`pmp_shoot.solver.solve`): typed options with every default in one place,
one record format for every route, and ``pmp-shoot solve --model NAME`` = ``pmp_shoot.solve(PROBLEM)``
for every shipped model."""

from __future__ import annotations

import dataclasses
import inspect
import json
import re
from pathlib import Path

import numpy as np
import pytest

from pmp_shoot.errors import InputError
from pmp_shoot.shooting.newton import RESIDUAL_TOL, NewtonOptions
from pmp_shoot.solver import EPS_MIN, SolveOptions

PACKAGE = Path(__file__).resolve().parents[1] / "pmp_shoot"
#: the one record format of a route (`pmp_shoot.results.route_record`)
ROUTE_KEYS = {"route", "converged", "reason", "tf", "cost", "seconds", "kept"}


# ---------------------------------------------------------------------------------------------
# SolveOptions: defaults in one place, invalid values refused in one line

def test_the_defaults_are_the_documented_ones():
    d = SolveOptions()
    assert d.tol == RESIDUAL_TOL == 1e-10 and NewtonOptions().tol == RESIDUAL_TOL
    assert (d.strategy, d.nodes, d.fallback_nodes, d.grid, d.coarse_grid) == (None, 3, 5, 1000, 200)
    assert (d.controls, d.guess_controls, d.warm_start_nodes) == ("cell", "nodal", (10, 20))
    assert (d.all_routes, d.shipped, d.regularize, d.eps_min, d.singular_grid) == (False, True, True, EPS_MIN, 2000)


def test_the_layers_below_take_their_defaults_from_the_same_constants():
    """The warm start, the guess's transcription route, solve_guess and the command line's options
    default to what SolveOptions says (no default repeated as a literal)."""
    from pmp_shoot.cli import build_parser
    from pmp_shoot.direct.warmstart import warm_start, warm_start_from_guess
    from pmp_shoot.shooting.solve import solve_guess

    d = SolveOptions()
    for fn in (warm_start, warm_start_from_guess, solve_guess):
        assert inspect.signature(fn).parameters["tol"].default == d.tol, fn.__name__
    for fn in (warm_start, warm_start_from_guess):
        assert tuple(inspect.signature(fn).parameters["nodes"].default) == d.warm_start_nodes, fn.__name__
    assert inspect.signature(warm_start_from_guess).parameters["coarse"].default == d.coarse_grid
    from pmp_shoot.singular.pipeline import singular_from_transcription

    sig = inspect.signature(singular_from_transcription).parameters
    assert (sig["eps_min"].default, sig["grid"].default) == (d.eps_min, d.singular_grid)
    solve = next(a for a in build_parser()._actions if a.dest == "command").choices["solve"]
    got = {a.dest: a.default for a in solve._actions}
    assert (got["tol"], got["grid"], got["controls"], got["eps_min"]) == (d.tol, d.grid, d.controls, d.eps_min)


def test_no_tolerance_default_is_written_as_a_literal():
    """The default residual tolerance is one constant (RESIDUAL_TOL): no ``tol... = 1e-10`` default
    left in the package."""
    pattern = re.compile(r"\btol\b[^=\n]*=\s*1e-10\b")
    hits = [f"{p.relative_to(PACKAGE)}:{i}" for p in PACKAGE.rglob("*.py")
            for i, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert hits == []


@pytest.mark.parametrize("change, message", [
    ({"strategy": "fastest"}, "strategy must be one of auto, newton"),
    ({"tol": 0.0}, "tol must be a finite number > 0"),
    ({"tol": float("nan")}, "tol must be a finite number > 0"),
    ({"tol": "1e-10"}, "tol must be a finite number > 0"),
    ({"eps_min": -1.0}, "eps_min must be a finite number > 0"),
    ({"nodes": 0}, "nodes"),
    ({"nodes": 2.5}, "nodes must be a whole number"),
    ({"nodes": 10000}, "at most 1000 shooting segments"),
    ({"fallback_nodes": True}, "fallback_nodes must be a whole number"),
    ({"grid": 5}, "grid must be a whole number of grid cells >= 10"),
    ({"coarse_grid": 3}, "coarse_grid must be a whole number"),
    ({"warm_start_nodes": ()}, "warm_start_nodes must be a non-empty sequence"),
    ({"warm_start_nodes": "10"}, "warm_start_nodes must be a non-empty sequence"),
    ({"controls": "spline"}, "controls must be one of cell, nodal"),
    ({"shipped": "yes"}, "shipped must be True or False"),
])
def test_invalid_options_are_one_line_input_errors(change, message):
    with pytest.raises(InputError) as exc:
        SolveOptions(**change)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_options_are_frozen_and_replace_checks_names():
    d = SolveOptions()
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.tol = 1e-12  # type: ignore[misc]
    assert d.replace(tol=1e-12).tol == 1e-12 and d.tol == 1e-10
    assert SolveOptions(warm_start_nodes=[5]).warm_start_nodes == (5,)
    with pytest.raises(InputError, match="unknown solve option toll"):
        d.replace(toll=1e-12)
    with pytest.raises(InputError, match="unknown solve option"):
        import pmp_shoot
        from pmp_shoot.models import double_integrator

        pmp_shoot.solve(double_integrator.PROBLEM, {"costate0": [1.0, 1.0], "tf": 2.0}, starts=3)


# ---------------------------------------------------------------------------------------------
# the command line and the API: one solve, for every shipped model

def _shipped() -> tuple[str, ...]:
    from pmp_shoot.models import SHIPPED

    return SHIPPED


@pytest.mark.parametrize("name", _shipped())
def test_the_command_line_and_the_api_give_the_same_extremal(name, tmp_path, capsys):
    """``pmp-shoot solve --model NAME --json OUT`` and ``pmp_shoot.solve(PROBLEM)`` (no guess
    either way): converged both, lambda(0) and t_f to 1e-10, the same route; every route recorded
    in the one format.  harmonic_lq (T = 4 > pi: no minimum, its transcription diverges) fails
    both ways, for the same reason, and so does fuller (its optimal control chatters: a finite-switch
    extremal is not called converged)."""
    import pmp_shoot
    from pmp_shoot.cli import main
    from pmp_shoot.models import load_problem

    out = tmp_path / "e.json"
    code = main(["solve", "--model", name, "--json", str(out), "--quiet"])
    capsys.readouterr()
    d = json.loads(out.read_text())
    ext = pmp_shoot.solve(load_problem(name))
    assert ext.converged == d["converged"], (ext.reason, d["reason"])
    assert ext.extra.get("route") == d["extra"].get("route")
    for r in d["extra"]["routes"]:
        assert ROUTE_KEYS <= set(r), r
    for r in (d["extra"].get("warm_start") or {}).get("routes", []):
        assert ROUTE_KEYS <= set(r), r
    if name in ("harmonic_lq", "fuller"):
        assert code == 1 and not d["converged"] and ext.reason == d["reason"]
        if name == "fuller":
            assert "chattering" in d["reason"] and d["extra"]["chattering"]
        return
    assert code == 0 and d["converged"], d["reason"]
    assert np.max(np.abs(np.array(ext.costate0) - np.array(d["costate0"]))) < 1e-10
    assert abs(ext.tf - d["tf"]) < 1e-10
    assert sum(r["kept"] for r in d["extra"]["routes"]) == 1
