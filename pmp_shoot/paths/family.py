"""The extremals of a problem along one of its parameters: the engine's family for any Problem.

`ProblemFamily(problem, parameter, values)` implements the `pmp_shoot.paths.engine.Family`
protocol for a parameter of any stated problem (bang, smooth or saturated controls; fixed or free
t_f; Bolza costs):

- formulations (``spec``): ``{"kind": "multiple", "fractions": [...]}`` -- THE event-driven
  multiple shooting (`pmp_shoot.shooting.formulations.MultipleShooting`, the structure free to
  change), the default; ``{"kind": "switching-time", "sigma0", "events", "clusters"}`` -- the
  switching-time shooting of a fixed structure with divided-difference clusters
  (`pmp_shoot.paths.crossing.PairedSwitchingTimeShooting`), used where the event-driven corrector
  stalls (``adapt``) and to cross births and deaths (``cross``);
- ``measure``: THE Extremal of the point (`pmp_shoot.shooting.solve.extremal_of`, its necessary
  conditions re-measured on ``npoints`` times) and THE Structure (`Structure.from_extremal`) with
  its instants as the ``signature``; the degeneracies of the structure (`crossing.degeneracies`);
  a switching-time point that violates the maximum condition (a degeneracy < 0, a cluster arc of
  length <= 0) is rejected (``converged`` False): a structure change was stepped over.

The record of a point: ``tf``, ``cost``, ``costate0``, ``state0``, ``multipliers``,
``switching_times``, ``residual_norm``, ``hamiltonian_drift``, ``terminal_error``,
``maximum_condition``, ``structure`` (THE Structure's JSON), ``signature``, ``structure_label``,
``switch_counts``, ``sigma_start``, ``switch_events``, ``degeneracies``, ``monitors`` (touch,
shortest_arc, closest_pair: the old continuation's summary of the degeneracies), ``formulation``
and ``extremal`` (the Extremal's JSON, its old keys).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import InputError
from ..flow.flow import HamiltonianFlow
from ..problem.constraints import require_no_path_constraints
from ..problem.statement import Problem
from ..shooting.formulations import MultipleShooting
from ..shooting.newton import RESIDUAL_TOL, NewtonOptions, NewtonReport
from ..shooting.solve import extremal_of
from ..solution.measure import measure
from ..solution.structure import Structure
from .crossing import VIOLATION, PairedSwitchingTimeShooting, crossing_candidates, degeneracies, switching_time_spec
from .monitors import signature_counts, signature_label


class ParameterFlows:
    """The flows of a family at the values of its parameter: ``base.with_parameters`` (the compiled
    kernels shared), cached by value.  Subclasses set ``base`` and ``parameter``."""

    base: HamiltonianFlow
    parameter: str
    _flows: dict[float, HamiltonianFlow]

    def _set_base(self, problem: Problem | HamiltonianFlow, values: Mapping[str, float] | None) -> None:
        """``base`` (the flow at the other parameters ``values``; a given flow keeps its options)
        and ``problem``."""
        if isinstance(problem, HamiltonianFlow):
            self.base = problem.with_parameters(dict(values or {})) if values else problem
        else:
            self.base = HamiltonianFlow(problem, values)
        self.problem = self.base.problem

    def flow(self, value: float) -> HamiltonianFlow:
        """The flow at p = value (cached; ProblemError if the value is not admissible)."""
        value = float(value)
        cache = self.__dict__.setdefault("_flows", {})
        fl = cache.get(value)
        if fl is None:
            fl = self.base.with_parameters({self.parameter: value})
            if len(cache) > 64:
                cache.clear()
            cache[value] = fl
        return fl


class ProblemFamily(ParameterFlows):
    """The extremals of ``problem`` along ``parameter`` (module docstring).

    Args:
        problem: the statement (or a `HamiltonianFlow` of it, whose options are kept).
        parameter: the continuation parameter (a name or alias of the problem's parameters).
        values: the other parameters (overrides of the defaults).
        fractions: the node fractions of the event-driven formulation (default: ``nodes`` equal
            segments).
        npoints: the grid on which each point is re-measured.
        merge_tol: switches closer than this (relative to t_f) are one instant of the signature.
        tol: the corrector's tolerance on |S|.
    """

    def __init__(self, problem: Problem | HamiltonianFlow, parameter: str, values: Mapping[str, float] | None = None,
                 *, nodes: int = 5, fractions: Sequence[float] | None = None, npoints: int = 401,
                 merge_tol: float = 1e-7, tol: float = RESIDUAL_TOL) -> None:
        self._set_base(problem, values)
        require_no_path_constraints(self.problem, "continuation")
        self.parameter = self.problem.canonical(parameter)
        self.fractions = (np.linspace(0.0, 1.0, int(nodes) + 1) if fractions is None
                          else np.asarray(fractions, float))
        self.npoints, self.merge_tol = int(npoints), float(merge_tol)
        self.newton = NewtonOptions(tol=tol)
        self._flows: dict[float, HamiltonianFlow] = {}

    @property
    def default_spec(self) -> dict[str, Any]:
        return {"kind": "multiple", "fractions": [float(v) for v in self.fractions]}

    # -- the protocol ----------------------------------------------------------------------------
    def formulation(self, value: float, spec: Mapping[str, Any] | None = None):
        """The shooting function at p = value (event-driven by default; module docstring)."""
        spec = spec or self.default_spec
        fl = self.flow(value)
        if spec.get("kind") == "switching-time":
            return PairedSwitchingTimeShooting(fl, spec["sigma0"], spec["events"], spec.get("clusters", ()))
        if spec.get("kind", "multiple") != "multiple":
            raise InputError(f"unknown formulation {spec.get('kind')!r}")
        return MultipleShooting(fl, spec.get("fractions", self.fractions))

    def describe(self, shoot: Any) -> dict[str, Any]:
        if isinstance(shoot, PairedSwitchingTimeShooting):
            return shoot.spec()
        return {"kind": "multiple", "fractions": [float(v) for v in shoot.fractions]}

    def start(self, value: float, costate0: Sequence[float], tf: float | None = None,
              state0: Sequence[float] | None = None, nu: Sequence[float] | None = None) -> np.ndarray:
        """The unknowns of the default formulation at p = value from lambda(0), t_f (nodes by
        integrating the guess)."""
        shoot = self.formulation(value)
        fl = shoot.flow
        x0 = np.where(np.isnan(fl.x0), 0.0, fl.x0) if state0 is None else np.asarray(state0, float)
        return shoot.initial_vector(np.concatenate([x0, np.asarray(costate0, float)]),
                                    tf if fl.problem.tf_free else None, nu)

    def measure(self, value: float, shoot: Any, z: np.ndarray) -> dict[str, Any]:
        """The record of a converged point (module docstring)."""
        fl = shoot.flow
        z = np.asarray(z, float)
        res = float(np.linalg.norm(shoot(z)))
        segments = shoot.segments(z)
        nc = measure(fl, segments, shoot.nu(z), npoints=self.npoints)
        report = NewtonReport(converged=True, reason=f"converged on the continuation path: |S| = {res:.1e}", z=z,
                              residual_norm=res)
        switching = isinstance(shoot, PairedSwitchingTimeShooting)
        ext = extremal_of(shoot, z, report, method="switching-time" if switching else
                          ("simple" if shoot.nodes == 1 else "multiple"), measured=nc)
        ext.extra["continuation_param"] = {self.parameter: float(value)}
        tr = nc["trajectory"]
        rec: dict[str, Any] = {"converged": bool(ext.converged), "reason": ext.reason, "tf": ext.tf,
                               "cost": ext.cost, "costate0": ext.costate0, "state0": ext.state0,
                               "multipliers": [float(v) for v in shoot.nu(z)],
                               "switching_times": ext.switching_times, "residual_norm": res,
                               "hamiltonian_drift": ext.hamiltonian_drift, "terminal_error": ext.terminal_error,
                               "maximum_condition": ext.maximum_condition, "formulation": self.describe(shoot)}
        if ext.converged:
            st = Structure.from_extremal(ext)
            sigma_start, instants = st.instants(self.merge_tol)
            if switching:      # the formulation's own switches: a newborn pair is never merged away
                instants = _instants(fl, shoot.events, shoot.times(z), ext.tf, self.merge_tol)
            sig = {"sigma_start": list(sigma_start), "instants": [list(x) for x in instants],
                   "names": list(st.names)}
            if any(k != "bang" for k in fl.law_kinds):     # smooth arcs appear and vanish too
                sig["sequences"] = st.signature()
            degs = degeneracies(fl, tr, segments)
            label = signature_label(sig) if "bang" in fl.law_kinds else st.signature_text()
            rec.update({"structure": st.to_dict(), "signature": sig, "structure_label": label,
                        "switch_counts": dict(zip(st.names, signature_counts(sig))),
                        "sigma_start": [int(v) for v in tr.sigma_start],
                        "switch_events": [[float(s.t), int(s.event)] for s in tr.switches],
                        "degeneracies": degs, "monitors": _summary(degs, tr, fl, self.merge_tol)})
            if switching:
                bad = [d for d in degs if d["kind"] != "arc" and d["value"] < VIOLATION]
                lengths = shoot.lengths(z)
                if bad:
                    rec["converged"] = False
                    rec["reason"] = (f"the maximum condition is violated ({bad[0]['kind']} of {bad[0]['control']} "
                                     f"at t = {bad[0]['t']:.6f}: {bad[0]['value']:.1e}): a structure change "
                                     f"was stepped over")
                elif lengths and min(lengths) <= 0:
                    rec["converged"], rec["reason"] = False, "a newborn arc has non-positive length"
                if shoot.clusters:
                    rec["crossing"] = {"new_arc_lengths": lengths}
        rec["extremal"] = ext.to_dict()
        return rec

    def adapt(self, value: float, shoot: Any, z: np.ndarray):
        """An event-driven point in switching-time form (its structure fixed), for a corrector
        that stalls; None for a switching-time point or a problem whose controls are not all bang."""
        if isinstance(shoot, PairedSwitchingTimeShooting):
            return None
        fl = shoot.flow
        if not fl.ne or any(k != "bang" for k in fl.law_kinds):
            return None
        rec = self.measure(value, shoot, z)
        if not rec["converged"] or "switch_events" not in rec:
            return None
        spec, zs = switching_time_spec(fl, rec)
        return self.formulation(value, spec), zs

    def cross(self, point: Any, degeneracy: Mapping[str, Any], value: float):
        """Switching-time formulations beyond ``degeneracy`` (`crossing.crossing_candidates`)."""
        fl = point.shoot.flow
        if not fl.ne or any(k != "bang" for k in fl.law_kinds) or "switch_events" not in point.record:
            return None
        return crossing_candidates(self.flow(point.value), point.record, degeneracy)


def _instants(flow: HamiltonianFlow, events: Sequence[int], times: Sequence[float], tf: float, merge_tol: float
              ) -> list[list[int]]:
    """The switching instants of a switching-time formulation: its switches in time order,
    switches of different controls closer than ``merge_tol`` t_f grouped (no switch dropped)."""
    groups: list[list[int]] = []
    last = -math.inf
    for t, e in sorted(zip(times, events)):
        c = int(flow.event_control[int(e)])
        if groups and t - last <= merge_tol * max(1.0, tf) and c not in groups[-1]:
            groups[-1].append(c)
        else:
            groups.append([c])
            last = t
    return [sorted(g) for g in groups]


def _summary(degs: list[dict], tr: Any, flow: HamiltonianFlow, merge_tol: float) -> dict[str, Any]:
    """touch (smallest touch value), shortest_arc, closest_pair (of switches of different controls
    that are not simultaneous)."""
    touches = [d for d in degs if d["kind"] == "touch"]
    touch = ({"value": touches[0]["value"], "t": touches[0]["t"], "control": touches[0]["control"]}
             if touches else {"value": math.inf, "t": None, "control": None})
    tf = float(tr.t[-1]) if len(tr.t) else 1.0
    shortest = {"duration": math.inf, "control": None, "t": None}
    for e in range(flow.ne):
        te = [s.t for s in tr.switches if s.event == e]
        for a, b in zip(te[:-1], te[1:]):
            if b - a < shortest["duration"]:
                shortest = {"duration": float(b - a), "control": flow.problem.control_names[flow.event_control[e]],
                            "t": float(0.5 * (a + b))}
    closest = {"gap": math.inf, "controls": None, "t": None}
    sw = sorted(tr.switches, key=lambda s: s.t)
    for a, b in zip(sw[:-1], sw[1:]):
        gap = b.t - a.t
        if a.control != b.control and gap > merge_tol * max(1.0, tf) and gap < closest["gap"]:
            closest = {"gap": float(gap), "controls": [a.name, b.name], "t": float(a.t)}
    return {"touch": touch, "shortest_arc": shortest, "closest_pair": closest}
