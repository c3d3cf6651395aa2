"""Reading shooting guesses: lambda(0), t_f and what else a start may carry.

A guess file is a JSON object with at least ``costate0`` (n numbers) and, when the final time is
free, ``tf`` (> 0); optionally ``state0`` (the free initial components), ``multipliers`` (nu, for
a terminal manifold), ``model``, ``parameters`` and ``arcs`` (a bang-bang structure, refined
first by switching-time shooting).  Every Extremal JSON written by pmp_shoot is a valid guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import GuessError
from ..io import read_json_object
from ..problem import Problem
from .extremal import Extremal


@dataclass
class Guess:
    """A start for shooting (see the module docstring)."""

    costate0: list[float]
    tf: float | None
    state0: list[float] | None = None
    multipliers: list[float] | None = None
    model: str | None = None
    parameters: dict[str, float] = field(default_factory=dict)
    arcs: list[dict] = field(default_factory=list)
    source: str = ""
    record: dict[str, Any] = field(default_factory=dict)


def _number(v: Any) -> bool:
    """A finite JSON number (an integer too large for a float, e.g. 401 digits, is not one)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _numbers(d: dict, key: str, n: int | None, where: str) -> list[float] | None:
    v = d.get(key)
    if v is None:
        return None
    if not isinstance(v, list) or not all(_number(x) for x in v):
        raise GuessError(f"{where}: '{key}' must be a list of finite numbers")
    if n is not None and len(v) != n:
        raise GuessError(f"{where}: '{key}' has {len(v)} components, the problem needs {n}")
    return [float(x) for x in v]


def guess_from_dict(d: dict[str, Any], problem: Problem, where: str = "guess") -> Guess:
    """Validate a guess record for ``problem`` (one-line GuessError otherwise): a plain guess, or
    a record pmp_shoot wrote (an extremal of a schema version this one reads)."""
    schema = d.get("schema")
    if schema is not None:
        kind, current = Extremal.schema_kind()
        k, _, v = str(schema).rpartition("/")
        if k == kind and (not v.isdigit() or int(v) > current):
            raise GuessError(f"{where}: {schema} was written by a newer pmp_shoot (this one reads up to "
                             f"{kind}/{current})")
    lam = _numbers(d, "costate0", problem.n, where)
    if lam is None:
        raise GuessError(f"{where} has no 'costate0'")
    tf = d.get("tf")
    if tf is not None and not _number(tf):
        raise GuessError(f"{where}: 'tf' must be a finite number")
    if problem.tf_free:
        if tf is None:
            raise GuessError(f"{where} has no 'tf' (the final time of {problem.name} is free)")
        if tf <= 0:
            raise GuessError(f"{where}: 'tf' must be > 0, got {tf}")
    state0 = _numbers(d, "state0", problem.n, where)
    nu = _numbers(d, "multipliers", len(problem.terminal_manifold), where)
    if nu is None and isinstance(d.get("extra"), dict):
        nu = _numbers(d["extra"], "multipliers", len(problem.terminal_manifold), where)
    params = d.get("parameters") or {}
    if not isinstance(params, dict) or not all(_number(v) for v in params.values()):
        raise GuessError(f"{where}: 'parameters' must be an object of numbers")
    model = d.get("model")
    if model is not None and not isinstance(model, str):
        raise GuessError(f"{where}: 'model' must be a string")
    arcs = d.get("arcs") or []
    if not isinstance(arcs, list) or not all(
            isinstance(a, dict) and {"t0", "t1", "u"} <= set(a) and isinstance(a["u"], list)
            and len(a["u"]) == problem.m and all(_number(v) or v is None for v in a["u"])
            and _number(a["t0"]) and _number(a["t1"]) for a in arcs):
        raise GuessError(f"{where}: 'arcs' must be a list of {{t0, t1, u: [{problem.m} numbers]}}")
    return Guess(lam, None if tf is None else float(tf), state0, nu, model, {k: float(v) for k, v in params.items()},
                 arcs, where, d)


def load_guess(path: str | Path, problem: Problem) -> Guess:
    """Read and validate a guess file for ``problem``."""
    d = read_json_object(path, "guess file")
    g = guess_from_dict(d, problem, f"guess file {path}")
    g.source = str(path)
    return g
