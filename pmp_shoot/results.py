"""The one result contract: every outcome pmp_shoot reports derives from `Result`.

A result says whether it reached what was asked (``converged``) and why or why not (``reason``,
one line); a solver that does not converge returns such a result instead of raising.  Results
that are written to files have a versioned JSON form: ``to_dict`` adds ``"schema":
"pmp_shoot.<kind>/<version>"`` and ``from_dict`` reads every earlier version of the same kind
(`Result.upgrade` brings an old dictionary to the current keys).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

from .errors import GuessError
from .io import jsonable

R = TypeVar("R", bound="Result")


@dataclass(kw_only=True)
class Result:
    """Base of every result: ``converged`` (reached what was asked) and a one-line ``reason``."""

    converged: bool
    reason: str

    #: "pmp_shoot.<kind>/<version>" for results with a JSON form ("" for in-memory results)
    SCHEMA: ClassVar[str] = ""

    @classmethod
    def schema_kind(cls) -> tuple[str, int]:
        kind, _, version = cls.SCHEMA.rpartition("/")
        return kind, int(version)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready record: every field, with the schema first."""
        d: dict[str, Any] = {"schema": self.SCHEMA} if self.SCHEMA else {}
        for f in dataclasses.fields(self):
            if f.metadata.get("json", True):
                d[f.name] = getattr(self, f.name)
        return jsonable(d)

    @classmethod
    def upgrade(cls, d: dict[str, Any], version: int) -> dict[str, Any]:
        """Bring a dictionary written with schema ``version`` to the current keys (override)."""
        return d

    @classmethod
    def from_dict(cls: type[R], d: Mapping[str, Any]) -> R:
        """Read a dictionary of this kind (any version up to the current one)."""
        d = dict(d)
        schema = d.pop("schema", None)
        if cls.SCHEMA:
            kind, current = cls.schema_kind()
            if schema is not None:
                k, _, v = str(schema).rpartition("/")
                if k != kind or not v.isdigit():
                    raise GuessError(f"expected a {kind} record, got schema {schema!r}")
                if int(v) > current:
                    raise GuessError(f"{schema} was written by a newer pmp_shoot (this one reads up to "
                                     f"{kind}/{current})")
                d = cls.upgrade(d, int(v))
        names = {f.name for f in dataclasses.fields(cls) if f.init}
        return cls(**{k: v for k, v in d.items() if k in names})


def route_record(route: str, ext: Any = None, seconds: float = 0.0, reason: str | None = None
                 ) -> dict[str, Any]:
    """One route's record, the one format every route is recorded in (the orchestrator's, the
    warm start's, the atlas's): {route, converged, reason, tf, cost, seconds, kept}
    (``ext`` None: a route that could not be set up, ``reason`` why)."""
    tf = cost = None
    if ext is not None:
        tf = float(ext.tf) if math.isfinite(float(getattr(ext, "tf", math.nan))) else None
        c = float(getattr(ext, "cost", math.nan))
        cost = c if math.isfinite(c) else None
    return {"route": route, "converged": bool(ext.converged) if ext is not None else False,
            "reason": reason if reason is not None else (ext.reason if ext is not None else ""),
            "tf": tf, "cost": cost, "seconds": float(seconds), "kept": False}
