"""Monitors of a continuation path: what changes between two accepted points.

A monitor observes every accepted point (`PathPoint`) and returns a JSON-able observation;
``changes(a, b)`` lists the keys whose observation differs between two consecutive points,
``side(obs, key)`` the value compared during the bisection of one key (a midpoint with the side
of the first point moves the lower end of the bracket), and ``event(key, lo, hi)`` describes the
change once bracketed.  ``locate`` says how the engine brackets a change: ``"bisect"`` (bisection
in arclength, every midpoint a converged point) or ``"fold"`` (the secant method on the
tangent's parameter component).

- `StructureMonitor`: the family's ``signature`` (for a bang-bang family: the sign of every
  control on the first arc and the switching instants of THE Structure, `Structure.instants`);
  a change is classified as a birth (switch pairs of a control appear), a death (an arc shrinks to
  zero length), a collision (switching times of different controls meet or cross) or an end (a
  switch enters or leaves [0, t_f]) -- `classify_change`;
- `FlagMonitor`: the family's ``flags`` (e.g. a regularized member has interior intervals,
  singular intervals, singular pieces), every change bisected;
- `MeasureMonitor`: the family's ``measures``, a change of sign bisected (a singular onset);
- `FoldMonitor`: the sign of dq/ds (a turning point);
- `DeterminantMonitor`: the sign of det [dS/dz dS/dq; t^T], the augmented Jacobian bordered by
  the tangent: it keeps its sign through a fold and changes it at a simple bifurcation point.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


class Monitor:
    """Base of the monitors (see the module docstring)."""

    name = "monitor"
    locate = "bisect"

    def observe(self, point: Any) -> Any:  # pragma: no cover - interface
        raise NotImplementedError

    def changes(self, a: Any, b: Any) -> list[str]:
        """Keys whose observation differs between a and b ([] when either is unknown)."""
        if a is None or b is None:
            return []
        return [self.name] if _canonical(a) != _canonical(b) else []

    def side(self, obs: Any, key: str) -> str:
        return _canonical(obs)

    def event(self, key: str, lo: Any, hi: Any) -> dict[str, Any]:
        return {"kind": key, "description": f"{key} changed", "before": lo, "after": hi}


# ----------------------------------------------------------------------------------------------
# structure

def signature_counts(sig: Mapping[str, Any]) -> list[int]:
    """The number of switches of each control in a bang-bang signature."""
    names = sig.get("names") or []
    return [sum(list(inst).count(i) for inst in sig.get("instants", [])) for i in range(len(names))]


def signature_label(sig: Mapping[str, Any] | None) -> str | None:
    """``+ + - | u2 u3 u3 u2 u1+u3 u2 u3 u3 u2``: the signs on the first arc, then the controls
    switching at each instant (a constrained-arc sequence: its arcs and touch points in order)."""
    if not sig:
        return None
    if "constrained" in sig:            # a constrained-arc sequence (`pmp_shoot.paths.constrained`)
        return " ".join(sig["constrained"])
    names = sig.get("names") or []
    signs = " ".join("+" if s > 0 else "-" for s in sig.get("sigma_start", []))
    seq = " ".join("+".join(names[i] for i in inst) for inst in sig.get("instants", []))
    return f"{signs} | {seq}" if seq else f"{signs} |"


def classify_change(a: Mapping[str, Any] | None, b: Mapping[str, Any] | None) -> tuple[str, list[str], str]:
    """(kind, controls, description) of the change from signature a to signature b."""
    if not a or not b or "instants" not in a or "instants" not in b:
        return "structure", [], "the structure changed"
    names = list(a.get("names") or [])
    kinds, ctl, parts = [], [], []
    for i, (x, y) in enumerate(zip(signature_counts(a), signature_counts(b))):
        d = y - x
        if d == 0:
            continue
        ctl.append(names[i])
        if d > 0 and d % 2 == 0:
            kinds.append("birth")
            parts.append(f"{d // 2} pair(s) of {names[i]} switches born")
        elif d < 0 and d % 2 == 0:
            kinds.append("death")
            parts.append(f"{-d // 2} arc(s) of {names[i]} shrink to zero length")
        else:
            kinds.append("end")
            parts.append(f"a {names[i]} switch {'enters' if d > 0 else 'leaves'} at t = 0 or t_f")
    sa, sb = a.get("sequences") or {}, b.get("sequences") or {}
    if not kinds and sa != sb:          # smooth and saturated arcs (no switch changed)
        ctl = [n for n in names if sa.get(n) != sb.get(n)]
        parts = []
        for n in ctl:
            x, y = sa.get(n, ""), sb.get(n, "")
            more = sum(c in "^_" for c in y) - sum(c in "^_" for c in x)
            what = ("a saturated arc appears" if more > 0 else "a saturated arc vanishes" if more < 0
                    else "its arcs change")
            parts.append(f"{n}: {what} ({x} -> {y})")
        return "saturation", ctl, "; ".join(parts)
    if not kinds:
        if list(a.get("sigma_start", [])) != list(b.get("sigma_start", [])):
            return "end", [], "the initial control signs changed"
        ia, ib = [tuple(x) for x in a["instants"]], [tuple(x) for x in b["instants"]]
        diff = [(x, y) for x, y in zip(ia, ib) if x != y]
        involved = sorted({names[i] for x, y in diff for i in set(x) | set(y)})
        if len(ia) != len(ib):
            what = "simultaneous" if len(ib) < len(ia) else "separate"
            return "collision", involved, f"switches of {', '.join(involved)} become {what}"
        return "collision", involved, f"switching times of {', '.join(involved)} meet and cross"
    kind = kinds[0] if len(set(kinds)) == 1 else "+".join(sorted(set(kinds)))
    return kind, ctl, "; ".join(parts)


class StructureMonitor(Monitor):
    """Changes of the family's ``signature`` (THE Structure's instants for bang-bang families)."""

    name = "structure"

    def observe(self, point: Any) -> Any:
        return point.record.get("signature")

    def event(self, key: str, lo: Any, hi: Any) -> dict[str, Any]:
        kind, controls, text = classify_change(lo, hi)
        return {"kind": kind, "controls": controls, "description": text,
                "before": signature_label(lo) if isinstance(lo, Mapping) else lo,
                "after": signature_label(hi) if isinstance(hi, Mapping) else hi}


class FlagMonitor(Monitor):
    """Changes of the family's boolean ``flags`` (each flag bisected on its own)."""

    name = "flags"

    def __init__(self, only: Sequence[str] | None = None) -> None:
        self.only = tuple(only) if only is not None else None

    def observe(self, point: Any) -> Any:
        flags = point.record.get("flags")
        if flags is None:
            return None
        return {k: bool(v) for k, v in flags.items() if self.only is None or k in self.only}

    def changes(self, a: Any, b: Any) -> list[str]:
        if a is None or b is None:
            return []
        return [k for k in a if k in b and a[k] != b[k]]

    def side(self, obs: Any, key: str) -> str:
        return str(bool(obs.get(key))) if obs else "None"

    def event(self, key: str, lo: Any, hi: Any) -> dict[str, Any]:
        before = bool(lo.get(key))
        return {"kind": "flag", "flag": key, "description": f"{key} {'ends' if before else 'begins'}",
                "before": before, "after": bool(hi.get(key))}


class MeasureMonitor(Monitor):
    """Sign changes of the family's ``measures`` (e.g. a singular onset measure)."""

    name = "measures"

    def observe(self, point: Any) -> Any:
        m = point.record.get("measures")
        return None if m is None else {k: float(v) for k, v in m.items() if v is not None}

    def changes(self, a: Any, b: Any) -> list[str]:
        if a is None or b is None:
            return []
        return [k for k in a if k in b and (a[k] > 0) != (b[k] > 0)]

    def side(self, obs: Any, key: str) -> str:
        return str(obs[key] > 0) if obs and key in obs else "None"

    def event(self, key: str, lo: Any, hi: Any) -> dict[str, Any]:
        return {"kind": "sign", "measure": key, "description": f"{key} changes sign",
                "before": lo.get(key), "after": hi.get(key)}


class FoldMonitor(Monitor):
    """A turning point: the tangent's parameter component dq/ds changes sign."""

    name = "fold"
    locate = "fold"

    def observe(self, point: Any) -> Any:
        dq = point.dq
        return None if dq != dq or dq == 0 else (1 if dq > 0 else -1)

    def event(self, key: str, lo: Any, hi: Any) -> dict[str, Any]:
        return {"kind": "fold", "description": "turning point: the parameter reverses along the path"}


class DeterminantMonitor(Monitor):
    """A simple bifurcation point: the augmented determinant changes sign (not at a fold)."""

    name = "bifurcation"

    def observe(self, point: Any) -> Any:
        return point.det_sign

    def event(self, key: str, lo: Any, hi: Any) -> dict[str, Any]:
        return {"kind": "bifurcation", "description": "the augmented Jacobian [dS/dz dS/dq; t] is "
                "singular in between: a branch point (another solution branch crosses the path)"}


def default_monitors() -> list[Monitor]:
    """Structure, flags, measures, folds and bifurcations."""
    return [StructureMonitor(), FlagMonitor(), MeasureMonitor(), FoldMonitor(), DeterminantMonitor()]
