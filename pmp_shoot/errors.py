"""The one exception base of pmp_shoot, and its few kinds.

Every error pmp_shoot raises on purpose derives from `PmpError` and carries a one-line message
meant for a user.  The command line maps the kinds to exit codes (`pmp_shoot.cli`):

- `InputError` (and `ProblemError`, `GuessError`, `ResumeError`): the input is wrong -> exit 2;
- any other `PmpError`: pmp_shoot could not do what was asked (an internal limit, a failed
  write) -> exit 3.

A Newton method that does not converge is *not* an error: it is a result with ``converged =
False`` and a ``reason`` (`pmp_shoot.solution.result.Result`).
"""

from __future__ import annotations

from typing import Any

import numpy as np


class PmpError(Exception):
    """Base of every error pmp_shoot raises on purpose (a one-line message)."""


class InputError(PmpError, ValueError):
    """Bad input from the user: options, arguments, files (a one-line reason)."""


class ProblemError(InputError):
    """A problem statement or its parameter values are not admissible (a one-line reason)."""


class GuessError(InputError):
    """A guess or extremal file is missing or malformed (a one-line reason)."""


class ResumeError(InputError):
    """An output directory cannot be resumed or reused (a one-line reason)."""


class ShootingError(PmpError, RuntimeError):
    """A shooting function cannot be evaluated at the given unknowns (the flow failed)."""


class StructureError(InputError):
    """A prescribed arc structure is not admissible (a one-line reason)."""


class OutputError(PmpError, OSError):
    """A result could not be written where it was asked to go (a one-line reason)."""


def float_vector(value: Any, size: int, what: str, context: str = "") -> np.ndarray:
    """``value`` as a float array of shape ``(size,)``, else an InputError that names ``what``
    (and ``context``, e.g. " for problem vehicle") and the shape it got: the one check of a vector
    argument (a state-costate vector, a shooting function's unknowns), never cutting or padding."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be {size} numbers{context}, got {type(value).__name__}") from None
    if arr.shape != (size,):
        raise InputError(f"{what} must have shape ({size},){context}, got shape {arr.shape}")
    return arr
