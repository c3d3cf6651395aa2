"""The one structure type: the arcs of every control of a solution, whatever produced it.

A `Structure` holds, per control, its arcs (`ControlArc`) of the kinds

- ``bang+`` / ``bang-``: at the upper / lower bound of a bang control;
- ``singular``: a bang control's switching function vanishing on an interval (u = u_sing);
- ``smooth``: a smooth control at its interior maximizer (or a regularized control);
- ``saturated+`` / ``saturated-``: a smooth control clipped to its upper / lower bound;
- ``chattering``: switches accumulating (a detector's verdict, not an arc of a finite structure).

It is built from an `Extremal` (`Structure.from_extremal`), from a transcription
(`pmp_shoot.direct.detection`) or from a regularized member (`pmp_shoot.singular`), and gives the
views every consumer needs: switching and junction times, the joint arcs on which every control
keeps its kind, the switching instants (for comparing the structures of two points of a path),
signatures (``u1: +-  u2: +-+-+``) and a table.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

KINDS = ("bang+", "bang-", "singular", "smooth", "saturated+", "saturated-", "chattering", "off", "sphere",
         "boundary")
_SYMBOL = {"bang+": "+", "bang-": "-", "singular": "S", "smooth": "~", "saturated+": "^", "saturated-": "_",
           "chattering": "C", "off": "0", "sphere": "o", "boundary": "B"}


@dataclass
class ControlArc:
    """One arc of one control: kind, [t0, t1], and what the detector that found it measured."""

    kind: str
    t0: float
    t1: float
    value: float | None = None           # mean control value (singular, smooth arcs)
    zero: bool = False                   # singular arc with u = 0
    cells: int = 0                       # grid cells of the arc (transcriptions)
    interruptions: int = 0               # short bang runs merged into a singular arc
    t0_source: str = "grid"              # how the ends were located: "grid", "switching function",
    t1_source: str = "grid"              # "boundary", "event", ...
    feedback_rms: float | None = None    # singular arcs: rms |u - u_sing| / half-width

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown arc kind {self.kind!r} (known: {', '.join(KINDS)})")

    @property
    def duration(self) -> float:
        return self.t1 - self.t0

    @property
    def bang(self) -> bool:
        return self.kind in ("bang+", "bang-")

    def to_dict(self) -> dict[str, Any]:
        """The fields in their order, ``value`` and ``feedback_rms`` left out when None (every field
        is a plain number, string or flag: no deep copy needed, which `dataclasses.asdict` makes and
        which took 8 % of a continuation step)."""
        d = {name: getattr(self, name) for name in self.__dataclass_fields__}
        for key in ("value", "feedback_rms"):
            if d[key] is None:
                d.pop(key)
        return d


@dataclass
class ControlStructure:
    """The arcs of one control."""

    name: str
    arcs: list[ControlArc]
    shallow_runs: list[tuple[float, float]] = field(default_factory=list)
    feedback_tol: float | None = None    # the singular-feedback test's tolerance (None: untested)

    @property
    def switching_times(self) -> list[float]:
        """Times where the control jumps between its two bounds (bang to bang)."""
        return [a.t1 for a, b in zip(self.arcs[:-1], self.arcs[1:]) if a.bang and b.bang]

    @property
    def junction_times(self) -> list[float]:
        """Times where an arc that is not bang starts or ends."""
        return [a.t1 for a, b in zip(self.arcs[:-1], self.arcs[1:]) if not (a.bang and b.bang)]

    @property
    def bang_bang(self) -> bool:
        return all(a.bang for a in self.arcs)

    @property
    def singular_arcs(self) -> list[ControlArc]:
        return [a for a in self.arcs if a.kind == "singular"]

    @property
    def verified_singular_arcs(self) -> list[ControlArc]:
        """Singular arcs on which u follows the singular feedback (rms <= ``feedback_tol``);
        empty when the feedback was not tested."""
        if self.feedback_tol is None:
            return []
        return [a for a in self.singular_arcs if a.feedback_rms is not None and a.feedback_rms <= self.feedback_tol]

    @property
    def sequence(self) -> str:
        """Compact arc sequence: + - (bang), S (singular, 0 if u = 0), ~ (smooth), ^ _ (saturated),
        0 (off: an L1 dead zone, a coast), o (on a ball's sphere)."""
        return "".join("0" if a.kind == "singular" and a.zero else _SYMBOL[a.kind] for a in self.arcs)


@dataclass
class ConstrainedArc:
    """Where one path constraint is active: a boundary arc [t0, t1] (``kind`` "boundary") or a
    touch point t0 = t1 ("touch"), with the multiplier estimates of the direct-adjoining
    conditions: the costate jumps eta >= 0 at the entry and the exit (a touch point's jump is
    ``entry_jump``; None for a mixed constraint) and the mean of mu on the arc away from its
    junctions (None where the arc is too short to tell)."""

    kind: str
    t0: float
    t1: float
    entry_jump: float | None = None
    exit_jump: float | None = None
    mu_mean: float | None = None

    def to_dict(self) -> dict[str, Any]:
        if self.kind == "touch":
            return {"type": "touch", "t": self.t0, "jump": self.entry_jump}
        d: dict[str, Any] = {"type": "boundary", "t_entry": self.t0, "t_exit": self.t1, "mu_mean": self.mu_mean}
        if self.entry_jump is not None:
            d["entry_jump"], d["exit_jump"] = self.entry_jump, self.exit_jump
        return d

    def describe(self) -> str:
        if self.kind == "touch":
            return f"touch point at t = {self.t0:.6g} (jump {self.entry_jump:.6g})"
        jumps = "" if self.entry_jump is None else f", jumps {self.entry_jump:.6g} / {self.exit_jump:.6g}"
        mu = "" if self.mu_mean is None else f", mean multiplier {self.mu_mean:.4g}"
        return f"boundary arc [{self.t0:.6g}, {self.t1:.6g}]{jumps}{mu}"


@dataclass
class ConstraintStructure:
    """The active pieces of one path constraint (``text`` as stated, ``kind`` "state" or "mixed",
    ``order`` q of a state constraint), the smallest multiplier and whether every one has the
    sign the conditions require."""

    text: str
    kind: str
    order: int
    arcs: list[ConstrainedArc]
    multiplier_min: float = 0.0
    signs_ok: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {"text": self.text, "kind": self.kind, "order": self.order, "arcs": [a.to_dict() for a in self.arcs],
                "multiplier_min": self.multiplier_min, "signs_ok": self.signs_ok}

    def describe(self) -> str:
        head = f"{self.kind} constraint {self.text}" + (f" (order {self.order})" if self.kind == "state" else "")
        if not self.arcs:
            return f"{head}: inactive"
        signs = "" if self.signs_ok else f"; a multiplier has the wrong sign ({self.multiplier_min:.3g})"
        return f"{head}: " + "; ".join(a.describe() for a in self.arcs) + signs


@dataclass
class Structure:
    """The structure of all controls of a solution (see the module docstring), and where its
    path constraints are active (``constraints``, one `ConstraintStructure` each; empty for a
    problem without them)."""

    controls: list[ControlStructure]
    tf: float
    source: str = ""
    grid: int | None = None
    constraints: list[ConstraintStructure] = field(default_factory=list)

    @property
    def bang_bang(self) -> bool:
        """Totally bang-bang: every control bang on every arc."""
        return all(c.bang_bang for c in self.controls)

    @property
    def label(self) -> str:
        if self.bang_bang:
            return "totally bang-bang"
        kinds = {a.kind for c in self.controls for a in c.arcs}
        if "chattering" in kinds:
            return "chattering"
        if "singular" in kinds:
            return "bang-singular"
        if kinds <= {"bang+", "bang-", "off"}:
            return "bang-off-bang"
        if kinds <= {"sphere", "off"}:
            return "thrust-coast" if "off" in kinds else "on the ball's sphere"
        return "smooth" if kinds <= {"smooth"} else "smooth with saturated arcs" if kinds & {
            "saturated+", "saturated-"} else "mixed"

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.controls)

    def __getitem__(self, name: str) -> ControlStructure:
        for c in self.controls:
            if c.name == name:
                return c
        raise KeyError(name)

    def singular_count(self) -> int:
        return sum(len(c.singular_arcs) for c in self.controls)

    def switch_count(self) -> int:
        return sum(len(c.switching_times) for c in self.controls)

    # -- views --------------------------------------------------------------------------------
    def switching_times(self) -> dict[str, list[float]]:
        return {c.name: list(c.switching_times) for c in self.controls}

    def signature(self) -> dict[str, str]:
        """Per control its arc sequence (``+-+``): the branch of a bang-bang solution."""
        return {c.name: c.sequence for c in self.controls}

    def signature_text(self) -> str:
        """``u1: +-  u2: +-+-+  u3: -+-+-+``"""
        return "  ".join(f"{k}: {v}" for k, v in self.signature().items())

    def instants(self, merge_tol: float = 1e-7) -> tuple[tuple[int, ...], tuple[tuple[int, ...], ...]]:
        """(sign on the first arc per control, the switching instants): each instant the
        controls (indices) switching together, switches closer than ``merge_tol`` t_f merged,
        a control switching an even number of times within one instant dropped."""
        start = tuple(1 if c.arcs and c.arcs[0].kind in ("bang+", "saturated+") else -1 for c in self.controls)
        events = sorted((t, i) for i, c in enumerate(self.controls) for t in c.switching_times)
        groups: list[list[int]] = []
        last = -float("inf")
        for t, i in events:
            if groups and t - last <= merge_tol * max(1.0, self.tf):
                groups[-1].append(i)
            else:
                groups.append([i])
                last = t
        out = tuple(tuple(i for i in sorted(set(g)) if g.count(i) % 2) for g in groups)
        return start, tuple(g for g in out if g)

    def joint_arcs(self, merge_tol: float = 1e-12) -> list[tuple[float, float, dict[str, str]]]:
        """The intervals on which every control keeps its kind: (t0, t1, {control: kind})."""
        times = sorted({0.0, self.tf, *[a.t1 for c in self.controls for a in c.arcs[:-1]]})
        out = []
        for a, b in zip(times[:-1], times[1:]):
            if b - a <= merge_tol:
                continue
            tm = 0.5 * (a + b)
            kinds = {}
            for c in self.controls:
                arc = next((x for x in c.arcs if x.t0 <= tm <= x.t1), c.arcs[-1])
                kinds[c.name] = arc.kind
            out.append((a, b, kinds))
        return out

    def bang_arcs(self, bounds: Mapping[str, tuple[float, float]] | None = None
                  ) -> list[tuple[float, float, list[float]]]:
        """For a totally bang-bang structure: the arcs (t0, t1, u) on which every control is
        constant (u = the bound, or +-1 when ``bounds`` is not given)."""
        out = []
        for a, b, kinds in self.joint_arcs():
            u = []
            for name, kind in kinds.items():
                lo, hi = bounds[name] if bounds else (-1.0, 1.0)
                u.append(hi if kind == "bang+" else lo if kind == "bang-" else float("nan"))
            out.append((a, b, u))
        return out

    def table(self) -> str:
        """A plain-text table of the arcs of every control."""
        head = f"structure: {self.label}" + (f" (grid N = {self.grid}" if self.grid else " (")
        lines = [head + (", " if self.grid else "") + f"t_f = {self.tf:.8f})"]
        for c in self.controls:
            lines.append(f"  {c.name}: {c.sequence}  ({len(c.arcs)} arcs, {len(c.switching_times)} switches, "
                         f"{len(c.singular_arcs)} singular)")
            for a in c.arcs:
                extra = ""
                if a.kind == "singular":
                    extra = "  u = 0" if a.zero else (f"  mean u = {a.value:+.4f}" if a.value is not None else "")
                    if a.feedback_rms is not None:
                        ok = a.feedback_rms <= (c.feedback_tol or 0.0)
                        extra += (f"  rms|u - u_sing| = {a.feedback_rms:.3f} half-widths"
                                  f" ({'singular' if ok else 'NOT the singular feedback'})")
                lines.append(f"      {a.kind:<10} [{a.t0:11.6f}, {a.t1:11.6f}]  length {a.duration:9.6f}{extra}")
        lines += [f"  {c.describe()}" for c in self.constraints]
        return "\n".join(lines)

    # -- JSON ------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Per control a list of {"kind", "t0", "t1", ...} (the key ``structure`` of results)."""
        return {c.name: [a.to_dict() for a in c.arcs] for c in self.controls}

    @classmethod
    def from_dict(cls, d: Mapping[str, Sequence[Mapping[str, Any]]], tf: float | None = None,
                  source: str = "") -> Structure:
        controls = [ControlStructure(name, [ControlArc(**{k: v for k, v in a.items()
                                                          if k in ControlArc.__dataclass_fields__})
                                            for a in arcs]) for name, arcs in d.items()]
        t_end = tf if tf is not None else max((c.arcs[-1].t1 for c in controls if c.arcs), default=0.0)
        return cls(controls, float(t_end), source)

    @classmethod
    def from_extremal(cls, ext, bounds: Mapping[str, tuple[float, float]] | None = None) -> Structure:
        """The structure of an `Extremal` from its arcs' kinds and values.  ``bounds`` (per
        control (lower, upper)) tell the upper from the lower bound; by default they come from
        the extremal's problem and parameters."""
        names = list(ext.switching_times) or (list(ext.arcs[0].kinds) if ext.arcs else [])
        if bounds is None and ext.problem is not None:
            data = ext.problem.numeric(ext.problem.parameter_values(ext.parameters))
            bounds = {n: (float(lo), float(hi)) for n, lo, hi in zip(ext.problem.control_names, data.lo, data.hi)}
        controls = []
        for j, name in enumerate(names):
            vals = [a.u[j] for a in ext.arcs if a.u[j] is not None]
            if bounds is not None:
                hi = bounds[name][1]
            else:   # without bounds: the larger of two values, or the sign of a single one
                hi = max(vals) if len(set(vals)) > 1 else (vals[0] if vals and vals[0] > 0 else float("inf"))
            arcs: list[ControlArc] = []
            for a in ext.arcs:
                kind = (a.kinds or {}).get(name, "bang")
                v = a.u[j]
                if kind in ("bang", "saturated"):
                    k = kind + ("+" if v is not None and v >= hi else "-")
                else:
                    k = kind
                if arcs and arcs[-1].kind == k:
                    arcs[-1].t1 = a.t1
                else:
                    arcs.append(ControlArc(k, a.t0, a.t1, t0_source="event", t1_source="event"))
            controls.append(ControlStructure(name, arcs))
        return cls(controls, float(ext.tf), source=f"extremal ({ext.method})")
