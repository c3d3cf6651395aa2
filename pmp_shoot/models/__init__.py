"""The problems pmp_shoot ships, and the one place that finds a problem by name.

Each file here states one problem (``PROBLEM``) with the public API only, the way a user writes
one, so they double as examples.  `load_problem` takes what ``--model`` takes: a shipped name, a
path to a file defining ``PROBLEM``, or ``package.module:NAME``.  Nothing below the command line
and the atlas looks a problem up by name: solvers take `Problem` objects.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path

from ..errors import InputError, ProblemError
from ..problem import Problem

#: the shipped problems, by name
SHIPPED = ("underwater_vehicle", "double_integrator", "double_integrator_energy", "double_integrator_free_speed",
           "turnpike", "lunar_landing", "lq_terminal", "saturated_energy", "harmonic_lq", "singular_tracking",
           "bratu", "l1_double_integrator", "ball_min_time", "time_varying_gain", "fuel_transfer",
           "bryson_boundary_arc", "bryson_touch_point", "velocity_limited_min_time",
           "mixed_constraint_regulator", "goddard_max_speed", "fuller")
#: the problem a command states without --model (its declared flags are the command line's defaults)
DEFAULT = "underwater_vehicle"
_LOADED: dict[str, Problem] = {}


def _from_module(module, name: str, where: str) -> Problem:
    if not hasattr(module, name):
        raise InputError(f"{where} does not define {name}")
    obj = getattr(module, name)
    if not isinstance(obj, Problem):
        raise InputError(f"{where}: {name} is a {type(obj).__name__}, not a pmp_shoot.Problem")
    return obj


def _import_file(path: Path):
    key = hashlib.sha256(str(path).encode()).hexdigest()[:12]
    modname = f"pmp_shoot_user_{path.stem}_{key}"
    spec = importlib.util.spec_from_file_location(modname, path)
    if spec is None or spec.loader is None:
        raise InputError(f"--model {path}: not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[modname] = module
    spec.loader.exec_module(module)
    return module


def load_problem(spec: str) -> Problem:
    """The problem named by ``spec``: a shipped name, ``path/to/file.py`` (defining PROBLEM) or
    ``package.module:NAME``; InputError / ProblemError (one line) otherwise."""
    spec = str(spec).strip()
    if spec in _LOADED:
        return _LOADED[spec]
    try:
        if spec.endswith(".py") or "/" in spec or Path(spec).is_file():
            path = Path(spec).expanduser().resolve()
            if not path.is_file():
                raise InputError(f"--model {spec}: no such file")
            problem = _from_module(_import_file(path), "PROBLEM", f"model file {spec}")
        elif ":" in spec:
            modname, _, name = spec.partition(":")
            problem = _from_module(importlib.import_module(modname), name or "PROBLEM", f"module {modname}")
        elif spec in SHIPPED:
            problem = importlib.import_module(f"{__name__}.{spec}").PROBLEM
        else:
            raise InputError(f"unknown model '{spec}' (shipped: {', '.join(SHIPPED)}; or give a file "
                             "path or package.module:NAME)")
    except (InputError, ProblemError):
        raise
    except ModuleNotFoundError as exc:
        raise InputError(f"--model {spec}: cannot import {exc.name}") from None
    except SyntaxError as exc:
        raise InputError(f"--model {spec}: syntax error at line {exc.lineno}: {exc.msg}") from None
    except SystemExit as exc:       # not an Exception: it would end pmp-shoot with the file's code
        raise InputError(f"--model {spec}: the file called sys.exit({exc.code!r}) while it was loaded") from None
    except Exception as exc:  # noqa: BLE001 - a user's file may raise anything: one line, no traceback
        raise InputError(f"--model {spec}: {type(exc).__name__}: {exc}") from None
    _LOADED[spec] = problem
    return problem
