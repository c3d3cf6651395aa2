"""What the continuation engine takes and gives: the `Family` protocol, `PathOptions`, `PathResult`
and the statuses of a path's end (`pmp_shoot.paths.engine` describes the method and re-exports them)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..results import Result
from ..shooting.newton import RESIDUAL_TOL
from .lines import PathPoint

#: why a path ended (``PathResult.status``)
STATUS_COMPLETED = "completed"            # the target value was reached
STATUS_RANGE = "left the range"           # after a fold, the path came back to the start side
STATUS_MIN_STEP = "minimum step"          # the corrector failed below the smallest step
STATUS_START_FAILED = "start not converged"
STATUS_MAX_POINTS = "maximum number of points"
STATUS_ACCUMULATION = "accumulating structure changes"
STATUS_STALLED = "stalled"                # the parameter no longer advances (the path escapes in z)
STATUS_STOPPED = "stopped"                # the caller stopped it (a time budget spent)
SUCCESS = (STATUS_COMPLETED, STATUS_RANGE)


@runtime_checkable
class Family(Protocol):
    """A one-parameter family of shooting problems (see the module docstring)."""

    parameter: str

    def formulation(self, value: float, spec: Mapping[str, Any] | None = None) -> Any:
        """The shooting function at p = value (the default one, or the one ``spec`` describes)."""
        ...

    def measure(self, value: float, shoot: Any, z: np.ndarray) -> dict[str, Any]:
        """The JSON-ready record of the converged point z of ``shoot`` at p = value."""
        ...


@dataclass(frozen=True)
class PathOptions:
    """Options of `follow`.

    Steps (``h0``, ``hmax``, ``hmin``) are arclength steps in the scaled coordinates, i.e. about
    the parameter step while dz/dq keeps its start size (in q: p, or log p with ``scale="log"``);
    ``max_dq`` also bounds the step in q (None: ``hmax``).  ``steps`` sets ``hmax`` = |q1 - q0| /
    steps and ``h0`` = ``hmax`` when they are not given.
    """

    method: str = "arclength"             # "arclength" or "natural"
    scale: str = "linear"                 # "linear" (q = p) or "log" (q = log p)
    predictor: str = "tangent"            # "tangent" or "secant"
    steps: int = 50
    h0: float | None = None
    hmax: float | None = None
    hmin: float | None = None
    max_dq: float | None = None
    max_points: int = 100000
    tol: float = RESIDUAL_TOL             # corrector tolerance on |S|
    max_newton: int = 8
    contraction: float = 0.9
    easy: int = 3                         # iterations <= easy: the step grows
    hard: int = 6                         # iterations >= hard: the step shrinks
    grow: float = 1.5
    shrink: float = 0.7
    fd_step: float = 1e-6                 # relative step of the central difference dS/dq
    bracket_tol: float | None = None      # events bracketed to this width in p (default 1e-8 |span|)
    max_bisections: int = 60
    fold_tol: float = 1e-10               # the fold's |dq/ds| (secant iterations stop below it)
    accumulation: int = 8                 # that many changes within 2 % of the span: the path ends
    adapt_every: int = 0                  # family.adapt every that many points (0: only on failure)
    adapt_on: str = "failure"             # family.adapt after a failed step: "failure" (at once) or
                                          # "minimum" (only when the step reaches hmin)
    corrector: str = "none"               # THE Newton's globalization for the corrector
    exact_end: bool = True                # land exactly on the target (and on the range's ends)
    chord: bool = False                   # the corrector keeps the step start's dS/dq column
    stops: tuple[float, ...] = ()         # parameter values the path lands on exactly (profiles)

    def __post_init__(self) -> None:
        for name, allowed in (("method", ("arclength", "natural")), ("scale", ("linear", "log")),
                              ("predictor", ("tangent", "secant")),
                              ("corrector", ("none", "line-search", "trust-region")),
                              ("adapt_on", ("failure", "minimum"))):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        if int(self.steps) < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")


@dataclass(kw_only=True)
class PathResult(Result):
    """The outcome of `follow`: the points, the events, why the path ended."""

    SCHEMA = "pmp_shoot.path/1"

    parameter: str
    start: float
    target: float
    status: str
    reached: float | None = None
    points: list[PathPoint] = field(default_factory=list, metadata={"json": False})
    events: list[dict] = field(default_factory=list)
    folds: int = 0
    seconds: float = 0.0
    evaluations: int = 0
    notes: list[str] = field(default_factory=list)
    uncrossed: list[dict] = field(default_factory=list)   # structure changes predicted, not crossed

    @property
    def completed(self) -> bool:
        return self.status in SUCCESS


LineSink = Callable[[dict[str, Any]], None]
