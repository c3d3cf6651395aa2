"""The grid of an atlas: one or two parameter axes, their cells, cell keys and chains.

An axis is ``NAME=FROM:TO:N`` (N equally spaced values from FROM to TO, both included, in that
order; ``N = 1`` is the single value FROM) or ``NAME=V1,V2,...`` (the values as listed).  The
first axis is the *chain* axis: the cells with the same value of the second parameter form one
chain, computed in the order of the first axis (each cell seeded by the one before it), and
the chains are independent tasks.  A cell is identified by its key ``i<k>-j<l>`` (``i<k>`` on a
one-axis grid): its indices on the axes, so that the key does not depend on how a value prints.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import InputError

#: the most cells an atlas may have
MAX_CELLS = 100_000


@dataclass(frozen=True)
class Axis:
    """One parameter of the grid and its values (in chain order)."""

    name: str
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if not self.values:
            raise InputError(f"the grid of {self.name} has no value")
        if len(set(self.values)) != len(self.values):
            raise InputError(f"the grid of {self.name} repeats a value")

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "values": list(self.values)}


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{what}: expected a number, got '{text}'") from None
    if not math.isfinite(v):
        raise InputError(f"{what}: expected a finite number, got '{text}'")
    return v


def parse_axis(text: str) -> Axis:
    """``NAME=FROM:TO:N`` or ``NAME=V1,V2,...`` -> `Axis` (one-line InputError otherwise)."""
    what = f"--grid {text}"
    if "=" not in text:
        raise InputError(f"{what}: expected NAME=FROM:TO:N or NAME=V1,V2,...")
    name, _, spec = (s.strip() for s in text.partition("="))
    if not name:
        raise InputError(f"{what}: no parameter name")
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise InputError(f"{what}: expected FROM:TO:N")
        a, b = _number(parts[0], what), _number(parts[1], what)
        try:
            n = int(parts[2])
        except ValueError:
            raise InputError(f"{what}: N must be a whole number, got '{parts[2]}'") from None
        if n < 1:
            raise InputError(f"{what}: N must be >= 1, got {n}")
        if n > 1 and a == b:
            raise InputError(f"{what}: FROM and TO are equal; give N = 1 for a single value")
        if n == 1 and a != b:
            raise InputError(f"{what}: N = 1 takes one value, but FROM and TO differ (give N >= 2, or FROM:FROM:1)")
        if not math.isfinite(b - a):
            raise InputError(f"{what}: TO - FROM overflows")
        values = tuple(a + (b - a) * k / (n - 1) for k in range(n)) if n > 1 else (a,)
        values = values[:-1] + (b,) if n > 1 else values      # TO exactly, whatever the rounding
    else:
        items = [v.strip() for v in spec.split(",")]
        if any(not v for v in items):
            raise InputError(f"{what}: an empty value in the list")
        values = tuple(_number(v, what) for v in items)
    return Axis(name, values)


@dataclass(frozen=True)
class Cell:
    """One point of the grid: its key, its indices and its parameter values."""

    key: str
    index: tuple[int, ...]
    parameters: dict[str, float]

    @property
    def chain(self) -> int:
        """The index of the cell's chain (its index on the second axis; 0 on a one-axis grid)."""
        return self.index[1] if len(self.index) > 1 else 0

    @property
    def position(self) -> int:
        """The cell's index on the first (chain) axis."""
        return self.index[0]


def cell_key(index: Sequence[int]) -> str:
    """``i3-j1`` (``i3`` on a one-axis grid)."""
    return "-".join(f"{c}{k}" for c, k in zip("ij", index))


@dataclass(frozen=True)
class Grid:
    """One or two axes; the first is the chain axis (module docstring).  ``split`` cuts every
    chain into that many contiguous chains, each started on its own (more tasks in parallel,
    e.g. for a one-parameter atlas; every piece's first cell starts from the transcription)."""

    axes: tuple[Axis, ...]
    split: int = 1

    def __post_init__(self) -> None:
        if not 1 <= len(self.axes) <= 2:
            raise InputError(f"an atlas has one or two --grid parameters, got {len(self.axes)}")
        if len(self.axes) == 2 and self.axes[0].name == self.axes[1].name:
            raise InputError(f"--grid {self.axes[0].name} is given twice")
        if self.size > MAX_CELLS:
            raise InputError(f"the grid has {self.size} cells; at most {MAX_CELLS}")
        if not 1 <= int(self.split) <= self.shape[0]:
            raise InputError(f"--split must lie in [1, {self.shape[0]}] (the values of {self.axes[0].name}), "
                             f"got {self.split}")

    @classmethod
    def parse(cls, texts: Sequence[str], split: int = 1) -> Grid:
        return cls(tuple(parse_axis(t) for t in texts), split)

    @classmethod
    def from_dict(cls, d: Sequence[Mapping[str, Any]]) -> Grid:
        return cls(tuple(Axis(str(a["name"]), tuple(float(v) for v in a["values"])) for a in d))

    def to_dict(self) -> list[dict[str, Any]]:
        return [a.to_dict() for a in self.axes]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def chain_parameter(self) -> str:
        return self.axes[0].name

    def cell(self, index: Sequence[int]) -> Cell:
        idx = tuple(int(k) for k in index)
        return Cell(cell_key(idx), idx, {a.name: a.values[k] for a, k in zip(self.axes, idx)})

    def cells(self) -> Iterator[Cell]:
        """Every cell, chain by chain, each chain in its order."""
        for chain in self.chains():
            yield from chain

    def chains(self) -> list[list[Cell]]:
        """The chains: for each value of the second parameter, the cells along the first (cut
        into ``split`` contiguous pieces)."""
        n0 = self.shape[0]
        rows = [[(i,) for i in range(n0)]] if len(self.axes) == 1 else \
            [[(i, j) for i in range(n0)] for j in range(self.shape[1])]
        k = int(self.split)
        cuts = [n0 * q // k for q in range(k + 1)]
        return [[self.cell(idx) for idx in row[a:b]] for row in rows for a, b in zip(cuts[:-1], cuts[1:])]

    def neighbours(self) -> Iterator[tuple[Cell, Cell, int]]:
        """Pairs of cells next to each other on an axis: (a, b, axis) with b one step after a."""
        for cell in self.cells():
            for ax in range(len(self.axes)):
                idx = list(cell.index)
                idx[ax] += 1
                if idx[ax] < self.shape[ax]:
                    yield cell, self.cell(idx), ax
