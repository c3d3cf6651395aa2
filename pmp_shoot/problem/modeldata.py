"""What a model declares about itself besides its mathematics: its data.

A problem's statement (`pmp_shoot.problem.statement.Problem`) says what is optimized; its
`ModelData` (``Problem(..., data=ModelData(...))``) says what the package knows and ships for it:

- ``title``: a short name for help texts and messages (``"underwater vehicle"``; default: the
  problem's name);
- ``options``: command-line flags for parameters, ``{"u3-bound": ("b3", "the bound |u3| <= B", "B")}``
  (flag -> (parameter, help[, metavar])): ``--u3-bound 0.5`` is ``--param b3=0.5``;
- ``start``: the shipped start (an Extremal or guess JSON: costates, t_f, arcs) a command uses when
  none is given;
- ``members``: shipped regularized members (the eps homotopy's starts),
  ``{file: (control, {parameter: value})}`` with the parameters that differ from the defaults;
- ``known_extremals``: the catalogue of verified extremals, ``{file: label}``
  (`pmp_shoot.analysis.branches.identify`);
- ``sensitivity``: the parameters ``verify`` differentiates by default (None: all of them);
- ``marks``, ``points``: what an atlas figure marks by default, ``(parameter, value, label)`` lines
  and ``({parameter: value}, label)`` points;
- ``reference_tf``: published final times, ``(({parameter: value}, t_f), ...)`` at the parameters
  that differ from the defaults, shown next to a computed limit.

A file is a name in the package's ``data/`` (`pmp_shoot.io.shipped`) or an absolute path.  No
generic module names a model: they read what the model declares here.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import ProblemError

_FLAG = re.compile(r"[a-z][a-z0-9]*(-[a-z0-9]+)*")


def _values(given: Any, what: str) -> dict[str, float]:
    if not isinstance(given, Mapping):
        raise ProblemError(f"model data: {what} must be a mapping parameter -> value, got {given!r}")
    out = {}
    for k, v in given.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise ProblemError(f"model data: {what}: {k} must be a finite number, got {v!r}")
        out[str(k)] = float(v)
    return out


def _text(given: Any, what: str) -> str:
    if not isinstance(given, str):
        raise ProblemError(f"model data: {what} must be a string, got {given!r}")
    return given


@dataclass(frozen=True)
class ModelData:
    """The data a model declares (see the module docstring); every field is optional."""

    title: str = ""
    options: Mapping[str, Any] = field(default_factory=dict)
    start: str | None = None
    members: Mapping[str, Any] = field(default_factory=dict)
    known_extremals: Mapping[str, str] = field(default_factory=dict)
    sensitivity: Sequence[str] | None = None
    marks: Sequence[Any] = ()
    points: Sequence[Any] = ()
    reference_tf: Sequence[Any] = ()

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        put("title", _text(self.title, "title"))
        if not isinstance(self.options, Mapping):
            raise ProblemError(f"model data: options must be a mapping flag -> (parameter, help[, metavar]), "
                               f"got {self.options!r}")
        options = {}
        for flag, spec in self.options.items():
            if not isinstance(flag, str) or not _FLAG.fullmatch(flag):
                raise ProblemError(f"model data: option {flag!r} must be a flag name such as 'max-speed' "
                                   "(lower case, digits, hyphens; without the leading --)")
            spec = (spec,) if isinstance(spec, str) else tuple(spec) if isinstance(spec, Sequence) else None
            if not spec or len(spec) > 3 or not all(isinstance(s, str) for s in spec):
                raise ProblemError(f"model data: option --{flag} must be (parameter, help[, metavar]) strings")
            parameter, help_, metavar = (*spec, "", "")[:3]
            options[flag] = (parameter, help_, metavar or parameter)
        put("options", options)
        if self.start is not None:
            put("start", _text(self.start, "start"))
        if not isinstance(self.members, Mapping):
            raise ProblemError("model data: members must be a mapping file -> (control, {parameter: value})")
        members = {}
        for file, spec in self.members.items():
            if not (isinstance(spec, Sequence) and len(spec) == 2 and isinstance(spec[0], str)):
                raise ProblemError(f"model data: member {file!r} must be (control, {{parameter: value}})")
            members[_text(file, "a member's file")] = (spec[0], _values(spec[1], f"member {file}"))
        put("members", members)
        if not isinstance(self.known_extremals, Mapping):
            raise ProblemError("model data: known_extremals must be a mapping file -> label")
        put("known_extremals", {_text(f, "a known extremal's file"): _text(label, f"the label of {f}")
                                for f, label in self.known_extremals.items()})
        if self.sensitivity is not None:
            if isinstance(self.sensitivity, str):
                raise ProblemError("model data: sensitivity must be a sequence of parameter names, not a string")
            put("sensitivity", tuple(_text(s, "a sensitivity parameter") for s in self.sensitivity))
        marks = []
        for m in self.marks:
            if not (isinstance(m, Sequence) and len(m) == 3 and isinstance(m[0], str) and isinstance(m[2], str)):
                raise ProblemError(f"model data: a mark is (parameter, value, label), got {m!r}")
            marks.append((m[0], _values({m[0]: m[1]}, "a mark")[m[0]], m[2]))
        put("marks", tuple(marks))
        points = []
        for pt in self.points:
            if not (isinstance(pt, Sequence) and len(pt) == 2 and isinstance(pt[1], str)):
                raise ProblemError(f"model data: a point is ({{parameter: value}}, label), got {pt!r}")
            points.append((_values(pt[0], "a point"), pt[1]))
        put("points", tuple(points))
        refs = []
        for r in self.reference_tf:
            if not (isinstance(r, Sequence) and len(r) == 2):
                raise ProblemError(f"model data: a reference t_f is ({{parameter: value}}, t_f), got {r!r}")
            refs.append((_values(r[0], "a reference t_f"), _values({"t_f": r[1]}, "a reference t_f")["t_f"]))
        put("reference_tf", tuple(refs))

    def check(self, problem) -> None:
        """ProblemError (one line) unless every parameter named here is one of ``problem``'s (aliases allowed)."""
        names: list[tuple[str, str]] = [(p, f"option --{f}") for f, (p, _, _) in self.options.items()]
        names += [(p, f"member {f}") for f, (_, vals) in self.members.items() for p in vals]
        names += [(p, "sensitivity") for p in self.sensitivity or ()]
        names += [(m[0], "mark") for m in self.marks]
        names += [(p, "point") for vals, _ in self.points for p in vals]
        names += [(p, "reference_tf") for vals, _ in self.reference_tf for p in vals]
        for p, where in names:
            if problem.aliases.get(p, p) not in problem.defaults:
                raise ProblemError(f"{problem.name}: model data ({where}) names '{p}', which is not a parameter")
        for f, (control, _) in self.members.items():
            if control not in problem.control_names:
                raise ProblemError(f"{problem.name}: model data (member {f}) names control '{control}', "
                                   "which is not a control")

    def changed(self, problem, values: Mapping[str, float]) -> dict[str, float]:
        """The parameters of ``values`` that differ from ``problem``'s defaults (the key of members and
        references)."""
        return {k: float(v) for k, v in values.items() if v != problem.defaults.get(k)}

    def member(self, problem, values: Mapping[str, float] | None = None) -> tuple[str, str] | None:
        """(file, control) of the member declared at ``values`` (every parameter; None: the first
        member declared), else None."""
        if values is None:
            return next(((f, c) for f, (c, _) in self.members.items()), None)
        changed = self.changed(problem, values)
        for f, (c, vals) in self.members.items():
            if {problem.canonical(k): v for k, v in vals.items()} == changed:
                return f, c
        return None

    def reference(self, problem, values: Mapping[str, float]) -> float | None:
        """The reference t_f declared at ``values`` (every parameter), else None."""
        changed = self.changed(problem, values)
        for vals, tf in self.reference_tf:
            if {problem.canonical(k): v for k, v in vals.items()} == changed:
                return tf
        return None
