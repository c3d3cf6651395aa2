"""Regularized members on disk: start files, JSON lines, and what a sequence of them says.

- `read_member` reads a member file (the shipped ``underwater_I012_regularized.json``, a JSON line
  of an earlier run, a member kept by a homotopy) and checks it (one-line `GuessError`);
  `member_shooting` rebuilds its shooting function and unknowns;
- `load_members` reads a JSON-lines file of members (`pmp_shoot.io.JsonlStore`: a torn last line
  dropped, a corrupt line refused);
- `summarize` is the eps sequence's report: t_f(eps) (or the cost for a fixed t_f), the
  extrapolated limit with its error estimate, and per member the conditions and checks;
- `edge` and `summarize_sweep` read a homotopy in a problem parameter: the last member with
  singular arcs (or pieces), bracketed, and where their length extrapolates to zero.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GuessError
from ..flow.flow import HamiltonianFlow
from ..io import JsonlStore, read_json_object
from .regularization import RegularizedShooting, extrapolate

MEMBER_KEYS = ("costate0", "tf", "node_fractions", "node_values", "parameters")


def member_eps(d: Mapping[str, Any]) -> float:
    """The eps of a member record (key ``eps``, or ``parameters.eps`` in older files)."""
    return float(d["eps"] if d.get("eps") is not None else (d.get("parameters") or {}).get("eps"))


def check_member(d: Mapping[str, Any], n: int, what: str = "regularized member") -> dict:
    """A member record checked for its keys and shapes (GuessError, one line, otherwise)."""
    for key in MEMBER_KEYS:
        if key not in d:
            raise GuessError(f"{what} has no '{key}'")
    try:
        eps = member_eps(d)
    except (TypeError, ValueError, KeyError):
        eps = math.nan
    if not (math.isfinite(eps) and eps > 0):
        raise GuessError(f"{what}: eps must be a number > 0")
    try:
        lam = np.asarray(d["costate0"], float)
        fr = np.asarray(d["node_fractions"], float)
        nv = np.asarray(d["node_values"], float).reshape(len(d["node_values"]), -1) if d["node_values"] \
            else np.empty((0, 2 * n))
        tf = float(d["tf"])
    except (TypeError, ValueError):
        raise GuessError(f"{what}: costate0, tf, node_fractions and node_values must be numbers") from None
    if lam.shape != (n,) or nv.ndim != 2 or nv.shape[1] != 2 * n or len(fr) != len(nv) + 2 \
            or not (np.all(np.isfinite(lam)) and np.all(np.isfinite(nv)) and math.isfinite(tf) and tf > 0
                    and np.all(np.diff(fr) > 0) and fr[0] == 0.0 and fr[-1] == 1.0):
        raise GuessError(f"{what}: inconsistent shapes or values (costate0 {lam.shape}, node_values "
                         f"{nv.shape}, node_fractions {fr.shape})")
    if not isinstance(d["parameters"], Mapping):
        raise GuessError(f"{what}: parameters must be an object")
    return {**d, "eps": eps}


def read_member(path: str | Path, n: int) -> dict:
    """A member file (one JSON object), checked (`check_member`)."""
    return check_member(read_json_object(path, "regularized member file"), n, f"regularized member file {path}")


def member_parameters(d: Mapping[str, Any]) -> dict[str, float]:
    """The problem parameters of a member record (without eps)."""
    return {k: float(v) for k, v in (d.get("parameters") or {}).items() if k != "eps"}


def member_shooting(flow: HamiltonianFlow, control: int | str, d: Mapping[str, Any]
                    ) -> tuple[RegularizedShooting, np.ndarray]:
    """The shooting function (at the member's eps, on its nodes) and the unknowns of a member;
    ``flow`` carries the parameters (those of the member, or others to continue from it)."""
    fl = flow.with_eps(member_eps(d))
    sh = RegularizedShooting(fl, control, np.asarray(d["node_fractions"], float))
    z = sh.member_vector(d["costate0"], float(d["tf"]), d["node_values"], state0=d.get("state0") or None,
                         nu=d.get("multipliers") or None)
    return sh, z


def load_members(path: str | Path, repair: bool = False) -> list[dict]:
    """The members of a JSON-lines file (`JsonlStore`: a torn last line dropped, and cut off
    with ``repair``; a corrupt line is a ResumeError).  A line of the continuation engine (the
    member under ``record``) is read as its member."""
    out = []
    for line in JsonlStore(path).read(repair=repair):
        rec = line.get("record") if isinstance(line.get("record"), Mapping) else line
        out.append(dict(rec))
    return out


def summarize(members: Sequence[Mapping], reference_tf: float | None = None) -> dict:
    """The sequence t_f(eps) (the cost for a fixed t_f), its extrapolated limit with error
    estimate (`extrapolate`), and per member the conditions (H, terminal), the singular arcs,
    the GLC and u_i - u_i_sing on the arcs' cores, the chattering count."""
    conv = [m for m in members if m.get("converged")]
    fixed = bool(conv) and conv[0].get("tf_free") is False
    key = "cost" if fixed else "tf"
    ex = extrapolate([m["eps"] for m in conv], [m[key] for m in conv]) if conv else {}
    if ex:
        ex["quantity"] = key
    rows = []
    for m in conv:
        checks = m.get("singular_checks") or []
        core = [c["max_abs_u_minus_using_core"] for c in checks if c.get("max_abs_u_minus_using_core") is not None]
        rows.append({
            "eps": m["eps"], "tf": m["tf"], "cost": m["cost"], "nodes": m["nodes"],
            "residual_norm": m["residual_norm"], "hamiltonian_drift": m["hamiltonian_drift"],
            "terminal_error": m["terminal_error"], "singular_arcs": len(m["singular_arcs"]),
            "max_u_minus_using_core": max(core, default=None),
            "glc_max": max([c["glc_range"][1] for c in checks if c.get("glc_range")], default=None),
            "glc_min": min([c["glc_range"][0] for c in checks if c.get("glc_range")], default=None),
            "chattering_excursions": (m.get("chattering") or {}).get("total_short_excursions", 0),
            "seconds": m.get("seconds", 0.0)})
    out: dict[str, Any] = {"sequence": rows, "extrapolation": ex}
    if reference_tf is not None and ex:
        out["paper_tf"] = reference_tf
        out["limit_minus_paper"] = ex["limit"] - reference_tf
    return out


def value_of(row: Mapping, parameter: str | None = None) -> float:
    """The continuation parameter of a homotopy row: its ``value``, else the parameter's own key (named
    by the row's ``param``, else by ``parameter``)."""
    if "value" in row:
        return float(row["value"])
    key = row.get("param", parameter)
    if key is None or key not in row:
        raise KeyError(f"a homotopy row without 'value' and without the parameter's key ({key})")
    return float(row[key])


def edge(rows: Sequence[Mapping], toward: float, count: str, length: str, parameter: str | None = None
         ) -> tuple[list[float | None], float | None]:
    """The last member with ``count`` > 0 walking in the direction ``toward`` (+1: increasing
    parameter) and the nearest member beyond it without; and where ``length`` extrapolates
    linearly to zero from the last three members with ``count`` > 0 (None without a decreasing
    trend or without a member beyond the edge).  ``parameter``: the key of rows without ``value``
    and ``param`` (`value_of`)."""

    def at(r: Mapping) -> float:
        return value_of(r, parameter)

    walk = sorted((r for r in rows if count in r), key=lambda r: toward * at(r))
    inner = [r for r in walk if r[count] > 0]
    if not inner:
        return [None, None], None
    lo = at(inner[-1])
    beyond = [at(r) for r in walk if r[count] == 0 and toward * at(r) > toward * lo]
    hi = beyond[0] if beyond else None
    zero = None
    if len(inner) >= 2 and hi is not None:
        x = np.array([at(r) for r in inner[-3:]])
        y = np.array([r[length] for r in inner[-3:]])
        c = np.polyfit(x, y, 1)
        if c[0] * toward < 0:
            zero = float(-c[1] / c[0])
    return [lo, hi], zero


def summarize_sweep(rows: Sequence[Mapping], toward: float, parameter: str | None = None) -> dict:
    """A homotopy in a problem parameter: the brackets of the last member with interior intervals
    and of the last with singular pieces walking toward ``toward``, all brackets of interior
    changes, and the lengths extrapolated to zero (`edge`; ``parameter`` as there)."""

    def at(r: Mapping) -> float:
        return value_of(r, parameter)

    ok = sorted((r for r in rows if r.get("converged", True)), key=at)
    changes = [[at(a), at(b)] for a, b in zip(ok, ok[1:])
               if (a["interior_count"] > 0) != (b["interior_count"] > 0)]
    bracket, zero = edge(ok, toward, "interior_count", "longest_interior", parameter)
    pieces, pieces_zero = edge(ok, toward, "singular_pieces_count", "singular_pieces_length", parameter)
    return {"param": ok[0].get("param") if ok else None, "bracket": bracket, "changes": changes,
            "longest_interior_zero_linear": zero, "singular_pieces_bracket": pieces,
            "singular_pieces_length_zero_linear": pieces_zero, "members": len(ok),
            "range": [at(ok[0]), at(ok[-1])] if ok else None,
            "max_residual": max((r.get("residual_norm", 0.0) for r in ok), default=None),
            "max_hamiltonian_drift": max((r["hamiltonian_drift"] for r in ok), default=None)}
