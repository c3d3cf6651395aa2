"""pmp_shoot: indirect shooting for Pontryagin boundary-value problems.

The path of the data: a `Problem` (stated once, `pmp_shoot.problem`) -> its derivation and one
compiled module (`pmp_shoot.flow`) -> shooting on one assembly, solved by one Newton
(`pmp_shoot.shooting`) -> an `Extremal` (`pmp_shoot.solution`); around it the direct method
(`pmp_shoot.direct`), singular extremals (`pmp_shoot.singular`), second-order conditions
(`pmp_shoot.analysis`), the continuation engine (`pmp_shoot.paths`) and the atlas.  See
docs/architecture.md.
"""

__version__ = "0.2.0"

_API = ("solve", "transcribe", "verify", "continuation")
#: public names -> the module that defines them, imported on first use: ``import pmp_shoot`` (and the
#: command line's help and argument errors) loads neither sympy, scipy nor numba
_OBJECTS = {"Extremal": ".solution.extremal", "Status": ".solution.extremal", "HamiltonianFlow": ".flow.flow",
            "Guess": ".solution.guess", "Structure": ".solution.structure", "SolveOptions": ".solver",
            "PmpError": ".errors", "Ball": ".problem", "Branch": ".problem", "Control": ".problem",
            "ControlLaw": ".problem", "Event": ".problem", "ModelData": ".problem", "Problem": ".problem",
            "free": ".problem", "register_law": ".problem"}


def __getattr__(name: str):
    """The public names load their layers on first use (a problem file that imports `Problem`
    loads the statement and sympy; `solve` loads the solver)."""
    import importlib

    if name in _API:
        return getattr(importlib.import_module(".api", __name__), name)
    if name in _OBJECTS:
        return getattr(importlib.import_module(_OBJECTS[name], __name__), name)
    if name == "t":           # the time symbol: usable in dynamics, costs and bounds (non-autonomous problems)
        return importlib.import_module(".problem", __name__).TIME
    raise AttributeError(f"module 'pmp_shoot' has no attribute {name!r}")


__all__ = ["Ball", "Branch", "Control", "ControlLaw", "Event", "Extremal", "Guess", "HamiltonianFlow", "ModelData",
           "PmpError", "Problem", "SolveOptions", "Status", "Structure", "continuation", "free", "register_law",
           "solve", "t", "transcribe", "verify"]
