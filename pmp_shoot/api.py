"""The few entry points a user needs, with problems and results as objects.

    from pmp_shoot import Problem, Control, free, solve, transcribe, verify, continuation

- `solve(problem, guess, options=SolveOptions(...))`: the one orchestrator (`pmp_shoot.solver`)
  from a guess (a `Guess`, a guess record ``{"costate0": ..., "tf": ...}``, an Extremal or a JSON
  file), or with no guess from the start the model ships, else a transcription -- the routes of
  ``pmp-shoot solve``; an `Extremal` (a `SingularSolution` where the regularization is the route);
- `transcribe(problem)`: the direct transcription (Heun, IPOPT); a `Transcription`;
- `verify(extremal)`: second-order conditions (SSC for bang-bang extremals, conjugate points
  otherwise); a `VerifyReport`;
- `continuation(problem, parameter, extremal, target)`: the extremals along a parameter (the one
  continuation engine, folds passed); a `PathResult` and, with ``out``, a resumable run store.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .analysis.verify import VerifyReport
from .analysis.verify import verify as _verify
from .direct.data import Transcription
from .direct.transcription import solve as _transcribe
from .errors import InputError
from .flow.flow import HamiltonianFlow
from .paths import PathOptions, PathResult, ProblemFamily, follow
from .paths.store import RunStore, run_path
from .problem.statement import Problem
from .singular.pipeline import SingularSolution
from .solution.extremal import Extremal
from .solution.guess import Guess, guess_from_dict, load_guess
from .solver import SolveOptions
from .solver import solve as _solve


def _guess(problem: Problem, guess: Any) -> Guess:
    if isinstance(guess, Guess):
        return guess
    if isinstance(guess, Extremal):
        return guess_from_dict(guess.to_dict(), problem, "extremal")
    if isinstance(guess, Mapping):
        return guess_from_dict(dict(guess), problem)
    if isinstance(guess, (str, Path)):
        return load_guess(guess, problem)
    raise InputError(f"a guess is a Guess, a mapping, an Extremal or a JSON file, got {type(guess).__name__}")


def solve(problem: Problem, guess: Any = None, *, options: SolveOptions | None = None,
          parameters: Mapping[str, float] | None = None, **changes: Any) -> Extremal | SingularSolution:
    """The best extremal reachable from ``guess`` (module docstring), by the routes
    `pmp_shoot.solver.solve` decides; ``changes``: options by name (``tol``, ``strategy``,
    ``grid``, ``controls``, ...: `SolveOptions`) on top of ``options``."""
    _problem(problem, "solve")
    start = None if guess is None else _guess(problem, guess)
    return _solve(problem, start, options=options, parameters=parameters, **changes)


def _problem(problem: Any, what: str) -> Problem:
    """``problem`` if it is a `Problem`; a one-line InputError otherwise."""
    if not isinstance(problem, Problem):
        raise InputError(f"{what}: expected a pmp_shoot.Problem, got {type(problem).__name__}")
    return problem


def transcribe(problem: Problem, parameters: Mapping[str, float] | None = None, **options: Any) -> Transcription:
    """The Heun transcription of ``problem`` solved by IPOPT (mesh refinement coarse to fine)."""
    _problem(problem, "transcribe")
    return _transcribe(problem, problem.parameter_values(parameters), **options)


def verify(extremal: Extremal, problem: Problem | None = None, **options: Any) -> VerifyReport:
    """Second-order conditions of ``extremal`` (its own problem unless ``problem`` is given)."""
    if not isinstance(extremal, Extremal):
        raise InputError(f"verify: expected an Extremal, got {type(extremal).__name__}")
    pr = problem if problem is not None else extremal.problem
    if pr is None:
        raise InputError("verify: the extremal does not carry its problem; pass problem=...")
    _problem(pr, "verify")
    return _verify(HamiltonianFlow(pr, extremal.parameters), extremal, **options)


def continuation(problem: Problem, parameter: str, extremal: Extremal, target: float, *,
                 options: PathOptions | None = None, out: str | Path | None = None, resume: bool = False,
                 nodes: int = 5) -> PathResult:
    """Follow ``extremal`` (a converged Extremal of ``problem``) in ``parameter`` up to ``target``
    by the continuation engine; with ``out`` every point is written to a resumable run store."""
    _problem(problem, "continuation")
    if not isinstance(extremal, Extremal):
        raise InputError(f"continuation: expected an Extremal, got {type(extremal).__name__}")
    if not isinstance(parameter, str):
        raise InputError(f"continuation: the parameter is a name, got {type(parameter).__name__}")
    name = problem.canonical(parameter)
    if extremal.model and extremal.model != problem.name:
        raise InputError(f"continuation: the extremal is of {extremal.model!r}, not of {problem.name!r}")
    if name not in (extremal.parameters or {}):
        raise InputError(f"continuation: the extremal records no value of {name}")
    start = float(extremal.parameters[name])
    family = ProblemFamily(problem, name, extremal.parameters, nodes=nodes)
    shoot = family.formulation(start)
    y0 = np.concatenate([extremal.state0, extremal.costate0])
    z0 = shoot.initial_vector(y0, extremal.tf if problem.tf_free else None, extremal.extra.get("multipliers"))
    if out is None:
        return follow(family, z0, start, float(target), options)
    fingerprint = {"problem": problem.fingerprint(), "parameter": name, "from": start, "to": float(target),
                   "values": dict(extremal.parameters), "nodes": nodes}
    store = RunStore(out, fingerprint, resume=resume)
    return run_path(family, z0, start, float(target), store, options)
