"""The option helpers the subcommands share: argparse types, the problem options, the output checks."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import InputError, ProblemError
from ..flow.compiled import compiled_module
from ..io import check_distinct, check_output
from ..models import DEFAULT as DEFAULT_MODEL
from ..models import load_problem
from ..problem import Problem
from ..shooting.newton import MAX_TOL
from ..solver import SolveOptions


def number(text: str, ok: Callable[[float], bool] = math.isfinite, message: str = "expected a finite number") -> float:
    """argparse type body: ``float(text)``, finite and ``ok(value)``, else ``message, got 'text'``."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not (math.isfinite(v) and ok(v)):
        raise argparse.ArgumentTypeError(f"{message}, got '{text}'")
    return v


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return number(text, lambda v: v > 0, "expected a number > 0")


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    return number(text)


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got '{text}'")
    return v


#: shooting segments a run may ask for (each adds 2n unknowns)
MAX_SEGMENTS = 200


def _short(x: float) -> str:
    """1e-3, not 0.001 or 1e-03."""
    return f"{x:.0e}".replace("e-0", "e-").replace("e+0", "e")


def tolerance(text: str) -> float:
    """argparse type: a residual tolerance in (0, MAX_TOL]."""
    return number(text, lambda v: 0 < v <= MAX_TOL, f"a residual tolerance must lie in (0, {_short(MAX_TOL)}]")


def capped_int(text: str, cap: int, what: str) -> int:
    """argparse type body: a whole number in [1, cap], else ``at most {cap} {what}, got N``."""
    v = positive_int(text)
    if v > cap:
        raise argparse.ArgumentTypeError(f"at most {cap} {what}, got {v}")
    return v


def segments(text: str) -> int:
    """argparse type: a number of shooting segments in [1, MAX_SEGMENTS]."""
    return capped_int(text, MAX_SEGMENTS, "shooting segments")


#: continuation steps a run may ask for (the largest step is the range over this number)
MAX_STEPS = 100_000


def step_count(text: str) -> int:
    """argparse type: a number of continuation steps in [1, MAX_STEPS]."""
    return capped_int(text, MAX_STEPS, "steps")


def grid_size(text: str) -> int:
    """argparse type: a whole number of grid cells in [10, 1000000]."""
    v = positive_int(text)
    if not 10 <= v <= 1_000_000:
        raise argparse.ArgumentTypeError(f"a grid needs 10 to 1000000 cells, got {v}")
    return v


# ----------------------------------------------------------------------------------------------
# Problem options (problems as objects) and output checks (before any computation)
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ParameterFlag:
    """A command-line flag a model declares for one of its parameters (``ModelData.options``):
    ``--FLAG VALUE`` is ``--param PARAMETER=VALUE`` for that model."""

    flag: str
    parameter: str
    help: str
    metavar: str
    model: str
    title: str

    @property
    def dest(self) -> str:
        return "model_flag_" + self.flag.replace("-", "_")

    @property
    def option(self) -> str:
        return "--" + self.flag


@dataclass(frozen=True)
class CommandModel:
    """What the parser knows of the model before parsing: the problem named by ``--model`` (None
    when it does not load: the run says why) and the parameter flags to register -- that problem's,
    then those of the default model it does not declare (so that they are refused with a reason)."""

    problem: Problem | None
    flags: tuple[ParameterFlag, ...]

    @property
    def help_problem(self) -> Problem | None:
        """The problem the help texts describe (the named one, else the default)."""
        return self.problem if self.problem is not None else _default_problem()


def _flags(problem: Problem) -> list[ParameterFlag]:
    title = problem.data.title or problem.name
    return [ParameterFlag(flag, parameter, help_, metavar, problem.name, title)
            for flag, (parameter, help_, metavar) in problem.data.options.items()]


def _try_load(spec: str) -> Problem | None:
    try:
        return load_problem(spec)
    except (InputError, ProblemError):
        return None


def _default_problem() -> Problem | None:
    return _try_load(DEFAULT_MODEL)


def _model_spec(argv: Sequence[str]) -> str | None:
    """The value of the last ``--model`` in ``argv`` (as argparse reads it), else None."""
    spec = None
    for i, a in enumerate(argv):
        if a == "--":
            break
        if a == "--model" and i + 1 < len(argv):
            spec = argv[i + 1]
        elif a.startswith("--model="):
            spec = a.split("=", 1)[1]
    return spec


def command_model(argv: Sequence[str] | None = None) -> CommandModel:
    """The first stage of the command line's parse: the model ``argv`` names with ``--model`` (else
    the default model), loaded to learn the parameter flags it declares."""
    spec = _model_spec(list(argv or ()))
    problem = _try_load(spec if spec is not None else DEFAULT_MODEL)
    default = _default_problem()
    flags = _flags(problem) if problem is not None else []
    if default is not None and default is not problem:
        flags += [f for f in _flags(default) if f.flag not in {g.flag for g in flags}]
    return CommandModel(problem, tuple(flags))


def add_problem_options(p: argparse.ArgumentParser, model: CommandModel | None = None) -> None:
    """--model SPEC, --param NAME=VALUE (repeatable) and the parameter flags the model declares
    (`command_model`: ``ModelData.options``)."""
    model = model if model is not None else command_model()
    p.add_argument("--model", default=DEFAULT_MODEL, metavar="MODEL",
                   help="a shipped problem's name, a file defining PROBLEM, or package.module:NAME "
                        "(default: %(default)s)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter of the problem, e.g. --param I=0.12 (repeatable)")
    for f in model.flags:
        help_ = f"{f.title}: {f.help} " if f.help else f"{f.title}: "
        try:
            p.add_argument(f.option, dest=f.dest, type=finite_float, default=None, metavar=f.metavar,
                           help=f"{help_}(same as --param {f.parameter}=...)")
        except argparse.ArgumentError:
            raise InputError(f"model {f.model} declares the flag {f.option}, which is already an option of "
                             f"pmp-shoot {p.prog.split()[-1]}") from None
    p.set_defaults(model_flags=model.flags)


def check_model_flags(p: argparse.ArgumentParser) -> None:
    """InputError if a later option of the command took over a model's flag (a parser whose conflict
    handler is 'resolve')."""
    for f in p.get_default("model_flags") or ():
        action = p._option_string_actions.get(f.option)
        if action is None or action.dest != f.dest:
            raise InputError(f"model {f.model} declares the flag {f.option}, which is already an option of "
                             f"pmp-shoot {p.prog.split()[-1]}")


def _flag_items(args: argparse.Namespace, problem: Problem) -> list[tuple[str, str, float]]:
    """(option, parameter, value) of the model flags given; InputError for a flag ``problem`` does not
    declare (a flag of the default model given with another model)."""
    out = []
    for f in getattr(args, "model_flags", ()) or ():
        value = getattr(args, f.dest, None)
        if value is None:
            continue
        declared = problem.data.options.get(f.flag)
        if declared is None:
            raise InputError(f"{f.option} is an option of the {f.title}; for {problem.name} use "
                             f"--param NAME=VALUE (parameters: {', '.join(problem.parameter_names) or 'none'})")
        out.append((f.option, problem.canonical(declared[0]), value))
    return out


def flag_values(args: argparse.Namespace, problem: Problem) -> dict[str, float]:
    """{parameter: value} of the model flags given (``--inertia 0.12``: ``{"I": 0.12}``)."""
    return {name: value for _, name, value in _flag_items(args, problem)}


def given_parameters(args: argparse.Namespace, problem: Problem, attr: str = "param") -> set[str]:
    """The parameters the command line sets: the NAME=VALUE items of ``--param`` (or ``attr``) and the
    model flags given."""
    out = {problem.canonical(item.split("=", 1)[0].strip()) for item in getattr(args, attr, []) or []
           if "=" in item}
    return out | set(flag_values(args, problem))


def problem_values(args: argparse.Namespace, attr: str = "param"):
    """(problem, validated parameter values) from the options of `add_problem_options`; the statement is
    checked too (its derivation, or its cached compiled module), so a bad one is refused before any computation."""
    problem = load_problem(args.model)
    items = _flag_items(args, problem)
    flag = "--" + attr.replace("_", "-")
    for item in getattr(args, attr, []) or []:
        if "=" not in item:
            raise InputError(f"{flag} expects NAME=VALUE, got '{item}'")
        k, v = (s.strip() for s in item.split("=", 1))
        try:
            value = float(v)
        except ValueError:
            raise InputError(f"{flag} {k}: expected a number, got '{v}'") from None
        name = problem.canonical(k)
        for other, known, given in items:
            if known == name and given != value:
                raise InputError(f"{name} given twice with different values ({other} = {given:g}, {k} = {value:g})")
        items.append((k, name, value))
    overrides = {name: value for _, name, value in items}
    values = problem.parameter_values(overrides)
    compiled_module(problem)      # the statement derived (ProblemError, exit 2) before any computation; cached
    return problem, values


class Once(argparse.Action):
    """Store an option's value, refusing a second occurrence (the last one would silently win)."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        seen = namespace.__dict__.setdefault("_given_once", set())
        if self.dest in seen:
            raise argparse.ArgumentError(self, "given twice (one value only)")
        seen.add(self.dest)
        setattr(namespace, self.dest, values)


def check_outputs(**outputs):
    """Check output options before any computation: ``json="x.json"``, ``plot="x.png"``,
    ``out_dir=...`` (the keyword's suffix _dir: a directory; plot: a figure)."""
    named = {}
    for key, path in outputs.items():
        if path is None:
            continue
        flag = "--" + key.replace("_dir", "").replace("_", "-")
        kind = "directory" if key.endswith("_dir") else "figure" if key.startswith("plot") else "json"
        check_output(path, flag, kind=kind)
        if kind != "directory":
            named[flag] = path
    check_distinct(named)


def solve_options(args: argparse.Namespace, **changes) -> SolveOptions:
    """The `pmp_shoot.solver.SolveOptions` of ``pmp-shoot solve``'s options (``--strategy``,
    ``--tol``, ``--multiple-shooting`` N: N segments and no second count, ``--grid``,
    ``--controls``, ``--from-transcription``: no shipped start, ``--eps-min``, ``--bang-singular``,
    ``--jsonl``); an option not given keeps the default of `SolveOptions`; ``changes`` on top."""
    d = SolveOptions()
    m = getattr(args, "multiple_shooting", None)
    given = {"strategy": getattr(args, "strategy", None), "tol": getattr(args, "tol", None),
             "grid": getattr(args, "grid", None), "controls": getattr(args, "controls", None),
             "eps_min": getattr(args, "eps_min", None), "jsonl": getattr(args, "jsonl", None)}
    opts = {k: v for k, v in given.items() if v is not None}
    if m:
        opts.update(nodes=m, fallback_nodes=None, warm_start_nodes=(m,))
    opts["shipped"] = not getattr(args, "from_transcription", False)
    opts["bang_singular"] = bool(getattr(args, "bang_singular", False))
    opts.update(changes)
    return d.replace(**opts)
