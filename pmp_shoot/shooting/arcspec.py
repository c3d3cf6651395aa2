"""Prescribed arc sequences: of bang-singular shooting (one kind per control on each arc) and of
constrained-arc shooting (free arcs, boundary arcs and touch points: `parse_constrained`).

An arc sequence says, on each arc k = 1..K, what every control does: ``bang+`` / ``bang-`` (at
its upper / lower bound), ``free`` (its standard law, events located) or ``singular`` (u_i =
u_i_sing, at most one control per arc), with a number of shooting segments.  `parse_structure`
reads and checks one (mappings, ``"u1=free,u2=bang+,u3=singular"`` strings, one character a
control); `specs_from_structure` reads one off THE Structure of a regularized member or of a
transcription.  The shooting itself is `pmp_shoot.singular.bangsingular`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import StructureError
from ..flow.flow import HamiltonianFlow
from ..runs import runs
from ..solution.structure import Structure

KINDS = ("bang+", "bang-", "singular", "free")
_SHORT = {"+": "bang+", "-": "bang-", "s": "singular", "f": "free"}


@dataclass(frozen=True)
class ArcSpec:
    """One prescribed arc: the kind of every control (problem order) and its shooting segments."""

    kinds: tuple[str, ...]
    nodes: int = 1

    @property
    def singular(self) -> int | None:
        """The index of the singular control on this arc (None: none)."""
        s = [i for i, k in enumerate(self.kinds) if k == "singular"]
        return s[0] if s else None


def parse_arc(problem, spec: Any) -> ArcSpec:
    """An `ArcSpec` from a mapping {control: kind} (missing controls: free; key ``nodes``), a
    string ``"u1=free,u2=bang+,u3=singular"``, one character a control (``"ffs"``: + - s f), or for a
    one-control problem just the kind (``"bang-"``)."""
    names = problem.control_names
    m = len(names)
    if isinstance(spec, ArcSpec):
        kinds, nodes = list(spec.kinds), spec.nodes
    elif isinstance(spec, str):
        text = spec.strip()
        nodes = 1
        if m == 1 and text in KINDS:
            kinds = [text]
        elif "=" not in text and len(text) == m and all(c in _SHORT for c in text):
            kinds = [_SHORT[c] for c in text]
        else:
            d: dict[str, str] = {}
            for part in text.replace(";", ",").split(","):
                if not part.strip():
                    continue
                if "=" not in part:
                    raise StructureError(f"arc '{spec}': expected CONTROL=KIND, got '{part}'")
                key, val = (s.strip() for s in part.split("=", 1))
                d[key] = val
            return parse_arc(problem, d)
    elif isinstance(spec, Mapping):
        d = dict(spec)
        try:
            nodes = int(d.pop("nodes", 1))
        except (TypeError, ValueError):
            raise StructureError(f"arc {spec}: nodes must be a whole number") from None
        unknown = [k for k in d if k not in names]
        if unknown:
            raise StructureError(f"arc {spec}: unknown control(s) {unknown} (problem {problem.name}: "
                                 f"{', '.join(names)})")
        kinds = [str(d.get(c, "free")) for c in names]
    else:
        raise StructureError(f"cannot read an arc from {spec!r}")
    kinds = [_SHORT.get(k, k) for k in kinds]
    bad = [k for k in kinds if k not in KINDS]
    if bad:
        raise StructureError(f"unknown arc kind(s) {bad} (known: {', '.join(KINDS)})")
    if sum(k == "singular" for k in kinds) > 1:
        raise StructureError("at most one singular control per arc")
    if nodes < 1:
        raise StructureError(f"an arc needs >= 1 shooting segment, got {nodes}")
    return ArcSpec(tuple(kinds), int(nodes))


def parse_structure(problem, arcs: Sequence[Any], flow: HamiltonianFlow | None = None) -> list[ArcSpec]:
    """A validated arc sequence: kinds known, consecutive arcs different, a control leaving a
    singular arc prescribed bang+/bang- (its switching function is 0 there: no sign to read);
    with ``flow``, smooth controls only ``free`` and ``singular`` only for controls that have a
    derived singular arc."""
    out = [parse_arc(problem, a) for a in arcs]
    names = problem.control_names
    if not out:
        raise StructureError("empty arc sequence")
    for k in range(1, len(out)):
        if out[k].kinds == out[k - 1].kinds:
            raise StructureError(f"arcs {k} and {k + 1} prescribe the same controls: merge them "
                                 "(use 'nodes' for more shooting segments)")
        for i, (a, b) in enumerate(zip(out[k - 1].kinds, out[k].kinds)):
            if a == "singular" and b == "free":
                raise StructureError(f"arc {k + 1}: {names[i]} leaves a singular arc and must be "
                                     "prescribed bang+ or bang- (phi = 0 at the exit)")
    if flow is not None:
        for k, a in enumerate(out):
            for j, kind in enumerate(a.kinds):
                if flow.law_kinds[j] == "smooth" and kind != "free":
                    raise StructureError(f"arc {k + 1}: {names[j]} is a smooth control: it can only be free")
                if kind == "singular" and flow.singular_order(j) == 0:
                    raise StructureError(f"arc {k + 1}: {names[j]} has no singular control of order <= 4")
    return out


@dataclass(frozen=True)
class Equation:
    """One boundary equation at the end of arc ``boundary`` (1-based)."""

    boundary: int
    kind: str            # "switch" | "junction"
    control: int
    derivative: int      # junction: k in phi^(k); switch: 0

    def label(self, names: Sequence[str]) -> str:
        c = names[self.control]
        if self.kind == "switch":
            return f"t{self.boundary}: phi_{c} = 0 (switch)"
        return f"t{self.boundary}: d^{self.derivative} phi_{c} = 0 (junction)"


# ---------------------------------------------------------------------------------------------
# an arc sequence from a structure (a regularized member's, a transcription's)
# ---------------------------------------------------------------------------------------------

def specs_from_structure(structure: Structure, control: int, law_kinds: Sequence[str], *, min_bang: float = 0.0,
                         nodes_per_unit: float = 1.0) -> tuple[list[ArcSpec], np.ndarray]:
    """The arc sequence and arc end times of THE Structure with singular arcs of ``control``:
    ``control`` singular on its singular arcs and prescribed bang+/bang- elsewhere (bang pieces
    shorter than ``min_bang`` merged into their neighbours); on its singular arcs the other bang
    controls prescribed by their kind there (the arc split at their switches, so that the junction
    functions they enter are imposed again there), elsewhere free; smooth controls free.  Each arc
    gets max(1, round(nodes_per_unit * length)) shooting segments."""
    cs = structure.controls[control]
    pieces = [[a.t0, a.t1, a.kind] for a in cs.arcs if a.kind in ("bang+", "bang-", "singular")]
    changed = min_bang > 0
    while changed:
        changed = False
        for q, p in enumerate(pieces):
            if p[2] != "singular" and p[1] - p[0] < min_bang and len(pieces) > 1:
                if q > 0:
                    pieces[q - 1][1] = p[1]
                else:
                    pieces[1][0] = p[0]
                del pieces[q]
                changed = True
                break
    merged = [[pieces[k][0], pieces[j - 1][1], kind] for kind, k, j in runs(pieces, key=lambda p: p[2])]
    arcs: list[ArcSpec] = []
    times: list[float] = []
    for a, b, kind in merged:
        cuts = [a, b]
        if kind == "singular":
            cuts += [t for j, c in enumerate(structure.controls) if j != control for t in c.switching_times
                     if a < t < b]
        cuts = sorted(set(cuts))
        for c0, c1 in zip(cuts[:-1], cuts[1:]):
            mid = 0.5 * (c0 + c1)
            kinds = []
            for j, c in enumerate(structure.controls):
                if j == control:
                    kinds.append(kind)
                elif kind == "singular" and law_kinds[j] == "bang":
                    arc = next((x for x in c.arcs if x.t0 <= mid <= x.t1), c.arcs[-1])
                    kinds.append(arc.kind if arc.kind in ("bang+", "bang-") else "free")
                else:
                    kinds.append("free")
            spec = ArcSpec(tuple(kinds), max(1, int(round(nodes_per_unit * (c1 - c0)))))
            if arcs and arcs[-1].kinds == spec.kinds:
                times[-1] = c1
                arcs[-1] = ArcSpec(spec.kinds, arcs[-1].nodes + spec.nodes)
                continue
            arcs.append(spec)
            times.append(c1)
    return arcs, np.array(times)


# ---------------------------------------------------------------------------------------------
# constrained-arc sequences (free arcs, boundary arcs, touch points: `pmp_shoot.shooting.constrained`)
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PrescribedArc:
    """One prescribed arc: the kinds of the controls (problem order; on a boundary arc the
    determined control's entry is ignored), the boundary's path-constraint index (None: a free
    arc), the touch point's path-constraint index at its *start* (None: none), its segments."""

    kinds: tuple[str, ...]
    boundary: int | None = None
    touch: int | None = None
    nodes: int = 1


def _constraint_index(problem: Any, ref: Any) -> int:
    cons = problem.path_constraints
    if isinstance(ref, (int, np.integer)) and not isinstance(ref, bool):
        if 0 <= int(ref) < len(cons):
            return int(ref)
    elif isinstance(ref, str):
        for k, c in enumerate(cons):
            if ref.replace(" ", "") in (c.text.replace(" ", ""), str(k + 1)):
                return k
    raise StructureError(f"no path constraint {ref!r} in {problem.name} (its constraints: "
                         f"{', '.join(c.text for c in cons) or 'none'})")


def parse_constrained(problem: Any, items: Sequence[Any]) -> list[PrescribedArc]:
    """A validated arc sequence from items: an arc spec of `pmp_shoot.shooting.arcspec.parse_arc`
    (a free arc), ``{"boundary": c, ...}`` (a boundary arc of constraint c: its index or its text,
    the other controls' kinds optional), or ``{"touch": c}`` between two free arcs."""
    out: list[PrescribedArc] = []
    touch: int | None = None
    for item in items:
        if isinstance(item, PrescribedArc):
            out.append(item)
            continue
        d = dict(item) if isinstance(item, Mapping) else None
        if d is not None and "touch" in d:
            if touch is not None or not out or out[-1].boundary is not None:
                raise StructureError("a touch point stands between two free arcs")
            touch = _constraint_index(problem, d["touch"])
            c = problem.path_constraints[touch]
            if c.kind != "state" or c.order < 2:
                raise StructureError(f"a touch point needs a state constraint of order >= 2 ({c.text} is "
                                     f"{'mixed' if c.kind != 'state' else 'of order 1'}: it enters and leaves by arcs)")
            continue
        boundary = None
        if d is not None and "boundary" in d:
            boundary = _constraint_index(problem, d.pop("boundary"))
            if touch is not None:
                raise StructureError("a touch point stands between two free arcs")
        spec = parse_arc(problem, d if d is not None else item)
        out.append(PrescribedArc(spec.kinds, boundary, touch, spec.nodes))
        touch = None
    if touch is not None:
        raise StructureError("a touch point stands between two free arcs")
    if not out:
        raise StructureError("empty arc sequence")
    for k in range(1, len(out)):
        a, b = out[k - 1], out[k]
        if a.boundary is not None and b.boundary is not None:
            raise StructureError(f"arcs {k} and {k + 1}: two boundary arcs in a row are not supported")
        if a.boundary is None and b.boundary is None and b.touch is None and a.kinds == b.kinds:
            raise StructureError(f"arcs {k} and {k + 1} prescribe the same controls: merge them")
    return out
