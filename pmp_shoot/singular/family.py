"""Regularized extremals as a one-parameter family for THE continuation engine (`pmp_shoot.paths`).

`RegularizedFamily` implements the engine's `Family` protocol (documented in
`pmp_shoot.paths.engine`; structural, nothing is imported from the layer above) for the problem
regularized in one bang control:

- ``parameter = "eps"``: the eps homotopy eps -> 0 (best followed in log eps), every point a
  `RegularizedMember` (`members.measure_member`: the conditions, the singular arcs, the chattering,
  the checks); ``adapt`` adds nodes as eps decreases (`regularization.default_nodes`: the segments
  shrink like eps^(1/(2q))) and gathers them on the interior arcs;
- ``parameter`` = a problem parameter (I, b3, ...) at a fixed eps: every point a sweep record
  (`members.sweep_record`) with the flags ``interior``, ``singular``, ``singular_pieces`` whose
  changes the engine bisects; ``adapt`` re-gathers the nodes on the interior arcs.

The formulation is THE multiple shooting with the regularized mode (`RegularizedShooting`) on the
node fractions of ``spec`` (``describe``), its Jacobian sparse for many nodes.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..flow.flow import HamiltonianFlow
from ..shooting.formulations import MAX_SEGMENTS
from ..shooting.newton import NewtonOptions
from .members import MemberOptions, flags, measure_member, sweep_record
from .regularization import (
    RegularizedShooting,
    adapted_fractions,
    control_index,
    default_nodes,
    stiffness_exponent,
)

#: a node count grows only when the target count exceeds the current one by this factor
GROWTH = 1.15


class RegularizedFamily:
    """Members of the problem regularized in ``control`` along ``parameter`` (module docstring).

    Args:
        flow: the flow at the fixed values (and, for a parameter homotopy, the fixed eps).
        control: the regularized bang control (name or index).
        parameter: ``"eps"`` or the name (or alias) of a problem parameter.
        fractions: the default node fractions (those of the start member).
        nodes: for the eps homotopy, the node count at eps (default: `default_nodes` scaled to
            the start member's count at ``eps_ref``, exponent 1/(2q)).
        eps_ref: the eps of the start member (default: the flow's).
        options: the member tests (`MemberOptions`).
        tol: THE Newton's tolerance for the corrector.
        lookahead: the eps homotopy's node count is the one of eps * lookahead (the next
            quarter decade: the nodes are ready before the step that needs them).
    """

    def __init__(self, flow: HamiltonianFlow, control: int | str, parameter: str = "eps", *,
                 fractions: Any = (0.0, 1.0), nodes: Callable[[float], int] | None = None, eps_ref: float | None = None,
                 options: MemberOptions | None = None, tol: float = 2e-9,
                 lookahead: float = 10.0 ** -0.25) -> None:
        self.flow = flow
        self.control = control_index(flow.problem, control)
        self.control_name = flow.problem.control_names[self.control]
        self.parameter = "eps" if parameter == "eps" else flow.problem.canonical(parameter)
        self.fractions = np.asarray(fractions, float)
        base = len(self.fractions) - 1
        ref = float(eps_ref if eps_ref is not None else flow.eps)
        exponent = stiffness_exponent(flow, self.control)
        self.nodes_for = nodes or (lambda eps: default_nodes(eps, base=base, eps_ref=ref, exponent=exponent))
        self.options = options or MemberOptions()
        self.lookahead = float(lookahead)
        self.newton = NewtonOptions(tol=tol, sparse=True, max_halvings=8)
        self._flows: dict[float, HamiltonianFlow] = {}
        #: the first eps at which the nodes wanted exceeded MAX_SEGMENTS (then capped), else None
        self.capped: float | None = None

    @property
    def eps_family(self) -> bool:
        return self.parameter == "eps"

    def flow_at(self, value: float) -> HamiltonianFlow:
        """The flow at p = value (cached: the engine asks at p and p +- h)."""
        value = float(value)
        fl = self._flows.get(value)
        if fl is None:
            fl = self.flow.with_eps(value) if self.eps_family else self.flow.with_parameters({self.parameter: value})
            if len(self._flows) > 64:
                self._flows.clear()
            self._flows[value] = fl
        return fl

    # -- the protocol --------------------------------------------------------------------------
    def formulation(self, value: float, spec: Mapping[str, Any] | None = None) -> RegularizedShooting:
        """THE regularized multiple shooting at p = value on the nodes of ``spec`` (default: the
        family's)."""
        fr = self.fractions if not spec or spec.get("fractions") is None else np.asarray(spec["fractions"], float)
        return RegularizedShooting(self.flow_at(value), self.control, fr)

    def describe(self, shoot: RegularizedShooting) -> dict:
        return {"control": self.control_name, "fractions": [float(v) for v in shoot.fractions]}

    def measure(self, value: float, shoot: RegularizedShooting, z: np.ndarray) -> dict[str, Any]:
        """The member's record: a `RegularizedMember` (eps homotopy) or a sweep record with its
        flags (parameter homotopy); ``converged`` False when the re-integration fails."""
        z = np.asarray(z, float)
        try:
            res = float(np.linalg.norm(shoot(z)))
        except Exception:  # noqa: BLE001 - a point the engine accepted but the residual cannot be re-evaluated
            res = float("inf")
        if self.eps_family:
            rec = measure_member(shoot, z, None, options=self.options).to_dict()
            rec.pop("schema", None)
            rec["residual_norm"] = res
            return rec
        rec = sweep_record(shoot, z, self.options)
        interior, singular, pieces = flags(rec)
        rec.update({"param": self.parameter, self.parameter: float(value), "residual_norm": res,
                    "converged": bool(np.isfinite(rec["hamiltonian_drift"])),
                    "flags": {"interior": interior, "singular": singular, "singular_pieces": pieces},
                    "parameters": {**dict(shoot.flow.values), "eps": shoot.eps}})
        return rec

    def adapt(self, value: float, shoot: RegularizedShooting, z: np.ndarray
              ) -> tuple[RegularizedShooting, np.ndarray] | None:
        """The same point on nodes gathered on the interior arcs; for the eps homotopy with more
        nodes when `nodes_for` asks for 15 % more, at most MAX_SEGMENTS (the first eps where more
        were wanted is kept in ``capped``: the homotopy goes on with the cap and, if it then stops,
        says that a limit was met); None: nothing to change."""
        count = shoot.nodes
        if self.eps_family:
            want = int(self.nodes_for(float(value) * self.lookahead))
            if want > MAX_SEGMENTS:             # a limit of the dense multiple shooting: met as a result
                if self.capped is None:
                    self.capped = float(value)
                want = MAX_SEGMENTS
            if want <= GROWTH * count:
                return None
            count = want
        fr = adapted_fractions(shoot, z, count, eps=shoot.eps)
        return shoot.refined(z, fr)
