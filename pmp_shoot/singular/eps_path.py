"""The eps homotopy's continuation: THE engine (`pmp_shoot.paths.engine.follow`) from one
regularization eps to the next, in natural steps of log eps.

The default continuation of `pmp_shoot.singular.pipeline`; a caller passes its own only to stop
it early (an atlas cell's time budget: ``stop``) or to change the corrector's tolerance.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ..paths.engine import STATUS_STOPPED, PathOptions, PathResult, follow
from .family import RegularizedFamily

Continuation = Callable[[RegularizedFamily, Any, float, float, "Mapping[str, Any] | None"], PathResult]


def eps_continuation(tol: float | None = None, max_newton: int = 40,
                     stop: Callable[[], str | None] | None = None) -> Continuation:
    """``continuation(family, z0, start, target, spec)`` for `pmp_shoot.singular.pipeline.eps_homotopy`:
    `follow` from eps = start to eps = target in natural steps of log eps, the nodes adapted after
    every point, a line-search corrector; ``tol`` defaults to the family's Newton tolerance.
    ``stop()`` returning a reason (e.g. a spent time budget) ends the homotopy before the step,
    with that reason and status `STATUS_STOPPED`."""
    def run(family: RegularizedFamily, z0: Any, start: float, target: float,
            spec: Mapping[str, Any] | None) -> PathResult:
        reason = stop() if stop is not None else None
        if reason:
            return PathResult(converged=False, reason=reason, parameter=family.parameter, start=start, target=target,
                              status=STATUS_STOPPED)
        opts = PathOptions(method="natural", scale="log", steps=1, adapt_every=1, max_newton=max_newton,
                           corrector="line-search", tol=tol if tol is not None else family.newton.tol)
        return follow(family, z0, start, target, opts, spec=spec)
    return run
