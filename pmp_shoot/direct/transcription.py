"""Direct transcription of any problem: Heun's method, IPOPT through casadi, mesh refinement.

The discretization (`pmp_shoot.direct.heun`) is the paper's Section IV for the general problem
class: a uniform grid of N cells, Heun's method for the dynamics and for the running cost, the
boundary values where they are fixed, the terminal manifold, the control bounds (each side may be
absent), t_f fixed or free.  `solve` runs the mesh refinement: the coarsest grid from ``starts``
generic guesses (the smallest cost kept: Heun transcriptions of the underwater vehicle have
several local minima), every finer grid warm-started from the interpolated previous solution
(states, controls, multipliers).  The costate estimates (`pmp_shoot.direct.costates`) follow the
package's convention (lambda_0 = -1, H = lambda . f - L maximized): no sign flip, no scaling.

Defaults (``DEFAULTS``): controls at the grid points ("nodal"), the grid chain 100, 1000, 2000,
5000, 10^4, ... (`refinement_grids`), 4 starts (without the smoothing term), smoothing 1e-5 on the
refinement grids.  At I = 0.12 they take the
underwater vehicle to the symmetric branch (t_f = 9.254604-9.254606 at N = 10^4, 9.5e-5 below the
paper's value, five u3-singular arcs; the NLP has local minima a few 1e-6 apart there, and the
rounding along IPOPT's path picks one) in about 100 s on 2 cores (BENCHMARKS.md); the old
defaults (cell controls, grids 100, 400, 2000, 10^4, no smoothing) took it to an asymmetric
local minimum (9.25490361), about eight times slower.

This module is the public face of the direct method's data: `Transcription`, `InitialGuess`, the
guesses and the JSON functions are re-exported from `pmp_shoot.direct.data`.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any, TextIO

import numpy as np

from ..errors import InputError
from ..problem.statement import Problem
from .data import (
    FEASIBLE,
    InitialGuess,
    Transcription,
    controls_guess,
    default_tf_guess,
    from_dict,
    generic_guess,
    interpolate_guess,
)
from .heun import CONTROL_SCHEMES, heun_functions, scheme_offset
from .nlp import TF_MIN, solve_grid

__all__ = ["CONTROL_SCHEMES", "DEFAULTS", "FEASIBLE", "InitialGuess", "Transcription", "controls_guess",
           "default_tf_guess", "from_dict", "generic_guess", "interpolate_guess", "refinement_grids", "solve",
           "solve_grid", "to_dict"]

#: the defaults of `solve` and of ``pmp-shoot transcribe`` (module docstring)
DEFAULTS: dict[str, Any] = {"grid": 1000, "controls": "nodal", "starts": 4, "seed": 0, "spread": 0.25,
                            "smoothing": 1e-5, "tol": 1e-9, "max_iter": 3000}
#: the most generic starts one solve takes (each is a solve of the coarse grid)
MAX_STARTS = 1000
#: IPOPT's iteration counter is a C int
MAX_ITER = 2**31 - 1
#: the finest grid above which `solve` prints IPOPT's progress by default (every 25 iterations)
PROGRESS_GRID = 5000


def _whole(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def refinement_grids(grid: int, coarse: int = 100) -> list[int]:
    """Coarse-to-fine grids ending at ``grid``: ``coarse``, then the 1-2-5 sequence from 1000
    (1000, 2000, 5000, 10^4, 2 10^4, ...) below ``grid``, then ``grid`` (e.g. 100, 1000, 2000,
    5000, 10000; 100, 1000; 100, 400)."""
    grid = int(grid)
    if grid <= int(1.5 * coarse):
        return [grid]
    out = [coarse]
    step = 1000
    while step < grid:
        for f in (1, 2, 5):
            if f * step < grid and f * step > out[-1]:
                out.append(f * step)
        step *= 10
    return out + [grid]


def to_dict(tr: Transcription, structure: Mapping | None = None, arrays: bool = False, digits: int = 10,
            switching: bool = True) -> dict[str, Any]:
    """`Transcription.to_dict` (the JSON record; with ``arrays`` the grid data)."""
    return tr.to_dict(structure, arrays=arrays, digits=digits, switching=switching)


def _admissible(tr: Transcription, tf_free: bool) -> bool:
    """A solution to keep: feasible (Solve_Succeeded or Acceptable), a finite cost and, for a free
    t_f, t_f >= TF_MIN (an "Acceptable" stop at t_f ~ 0 is a degenerate point of the NLP, not a
    solution: its equality rows hold only to the acceptable tolerance)."""
    return tr.feasible and math.isfinite(tr.cost) and (not tf_free or tr.tf >= TF_MIN)


def _better(a: Transcription, b: Transcription | None, tf_free: bool = False) -> bool:
    """a is to be kept rather than b: admissible before not, Solve_Succeeded before Acceptable,
    then the smaller cost."""
    if b is None:
        return True

    def rank(tr: Transcription) -> tuple:
        return _admissible(tr, tf_free), tr.success, -tr.cost if math.isfinite(tr.cost) else -math.inf

    return rank(a) > rank(b)


def solve(problem: Problem, values: Mapping[str, float] | None = None, *, grid: int = DEFAULTS["grid"],
          grids: Sequence[int] | None = None, guess: InitialGuess | None = None, tf_guess: float | None = None,
          starts: int = DEFAULTS["starts"], seed: int = DEFAULTS["seed"], spread: float = DEFAULTS["spread"],
          tol: float = DEFAULTS["tol"], max_iter: int = DEFAULTS["max_iter"],
          smoothing: float = DEFAULTS["smoothing"], progress: int | None = None, stream: TextIO | None = None,
          verbose: bool = False, tf_max: float | None = None, controls: str = DEFAULTS["controls"],
          derivatives: str = "cells") -> Transcription:
    """Mesh refinement on ``grids`` (default `refinement_grids` of ``grid``), each grid from the
    interpolated solution of the previous one.

    The coarsest grid is solved from ``guess`` if given, else from ``starts`` generic guesses
    (seeds ``seed``, ``seed + 1``, ...; `generic_guess` with ``tf_guess``) and the best is kept
    (`_better`: an admissible solution -- feasible, finite cost, t_f >= TF_MIN -- over the others,
    Solve_Succeeded over Acceptable, then the smallest cost); every start is in ``history``.
    The ``smoothing`` term is left out of the generic starts (they
    explore the local minima of the discretized problem; the term regularizes singular arcs on
    the fine grids) and is in every solve warm-started from a previous one (with a single grid,
    the best start is re-solved with it).  The refinement stops at the first grid that is not feasible.
    ``values``: parameter overrides (validated).  ``progress``: IPOPT progress every that many
    iterations (default: 25 when the finest grid has >= 5000 cells, else none).  ``derivatives``:
    IPOPT's second-order data, "cells" or "casadi" (`solve_grid`).  Returns the last
    grid's `Transcription`; its ``history`` records every solve, the starts included.
    """
    values = problem.parameter_values(values)
    nodal = scheme_offset(controls)
    if not (_whole(starts) and 1 <= starts <= MAX_STARTS):
        raise InputError(f"starts must be a whole number in [1, {MAX_STARTS}], got {starts!r}")
    if not (_whole(seed) and 0 <= seed < 2**63):
        raise InputError(f"seed must be a whole number in [0, 2^63), got {seed!r}")
    if not (_whole(max_iter) and 1 <= max_iter <= MAX_ITER):
        raise InputError(f"max_iter must be a whole number in [1, {MAX_ITER}] (IPOPT's), got {max_iter!r}")
    if tf_max is not None and not (isinstance(tf_max, (int, float)) and math.isfinite(tf_max) and tf_max > TF_MIN):
        raise InputError(f"tf_max must be a finite number > {TF_MIN:g} (the smallest t_f the NLP admits), "
                         f"got {tf_max!r}")
    grids = [int(g) for g in (refinement_grids(grid) if grids is None else grids)]
    if not grids or any(g < 1 for g in grids):
        raise InputError(f"grids must be sizes >= 1, got {grids}")
    if progress is None:
        progress = 25 if grids[-1] >= PROGRESS_GRID else 0
    out = stream or sys.stderr
    fns = heun_functions(problem, values)
    common = dict(tol=tol, max_iter=max_iter, progress=progress, stream=stream, smoothing=smoothing, tf_max=tf_max,
                  controls=controls, functions=fns, derivatives=derivatives)
    history: list[dict] = []

    def say(tr: Transcription, label: str) -> None:
        if verbose:
            tf = f"t_f = {tr.tf:.8f}" if problem.tf_free else f"cost = {tr.cost:.10g}"
            out.write(f"{label}grid N = {tr.grid}: {tr.status}, {tr.iterations} iterations, {tf}, "
                      f"{tr.seconds:.2f} s\n")
            out.flush()

    N0 = grids[0]
    if guess is not None:
        same = guess.states.shape[0] == N0 + 1 and guess.controls.shape[0] == N0 + nodal
        tr = solve_grid(problem, values, N0, guess if same else interpolate_guess(guess, N0, controls=controls),
                        **common)
        say(tr, "")
        history.extend(tr.history)
    else:
        best = None
        for j in range(starts):
            init = generic_guess(problem, values, N0, tf_guess, seed=seed + j, spread=spread, controls=controls)
            cand = solve_grid(problem, values, N0, init, **{**common, "smoothing": 0.0})
            cand.history[0]["start"] = seed + j
            history.extend(cand.history)
            say(cand, f"start {seed + j}: ")
            if _better(cand, best, problem.tf_free):
                best = cand
        tr = best
        if len(grids) == 1 and smoothing > 0 and tr.feasible:
            tr = solve_grid(problem, values, N0, interpolate_guess(tr, N0, controls=controls), **common)
            say(tr, "smoothed: ")
            history.extend(tr.history)
    for N in grids[1:]:
        if not tr.feasible:
            break
        tr = solve_grid(problem, values, N, interpolate_guess(tr, N, controls=controls), **common)
        say(tr, "")
        history.extend(tr.history)
    tr.history = history
    return tr
