"""pmp_shoot: indirect shooting for Pontryagin boundary-value problems.

The path of the data: a `Problem` (stated once, `pmp_shoot.problem`) -> its derivation and one
compiled module (`pmp_shoot.flow`) -> shooting on one assembly, solved by one Newton
(`pmp_shoot.shooting`) -> an `Extremal` (`pmp_shoot.solution`); around it the direct method
(`pmp_shoot.direct`), singular extremals (`pmp_shoot.singular`), second-order conditions
(`pmp_shoot.analysis`), the continuation engine (`pmp_shoot.paths`) and the atlas.  See
docs/architecture.md.
"""

from .errors import PmpError
from .problem import TIME, Ball, Branch, Control, ControlLaw, Event, ModelData, Problem, free, register_law

#: the time symbol: usable in dynamics, costs and bounds (the problem becomes non-autonomous)
t = TIME

__version__ = "0.2.0"

_API = ("solve", "transcribe", "verify", "continuation")
_OBJECTS = {"Extremal": ".solution.extremal", "Status": ".solution.extremal", "HamiltonianFlow": ".flow.flow",
            "Guess": ".solution.guess", "Structure": ".solution.structure", "SolveOptions": ".solver"}


def __getattr__(name: str):
    """The entry points load the solver layers on first use (a problem file imports only the
    statement: `Problem`, `Control`, `free`)."""
    import importlib

    if name in _API:
        return getattr(importlib.import_module(".api", __name__), name)
    if name in _OBJECTS:
        return getattr(importlib.import_module(_OBJECTS[name], __name__), name)
    raise AttributeError(f"module 'pmp_shoot' has no attribute {name!r}")


__all__ = ["Ball", "Branch", "Control", "ControlLaw", "Event", "Extremal", "Guess", "HamiltonianFlow", "ModelData",
           "PmpError", "Problem", "SolveOptions", "Status", "Structure", "continuation", "free", "register_law",
           "solve", "t", "transcribe", "verify"]
