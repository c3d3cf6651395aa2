"""The solution object: an extremal of the maximum principle, and its JSON form.

An `Extremal` records what a solve produced and what was verified about it: the parameters,
converged flag and reason, t_f, lambda(0), the arcs and switching times, the Newton residual and its
history, and the necessary conditions measured along the trajectory (max |H - 1|, terminal error,
the maximum condition on every arc).  JSON keys are stable and documented in the README.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .integrate import HamiltonianFlow

SCHEMA = "pmp_shoot.extremal/1"


@dataclass
class Arc:
    """A maximal interval on which every control is constant (bang)."""

    t0: float
    t1: float
    u: list[float]

    @property
    def duration(self) -> float:
        return self.t1 - self.t0


@dataclass
class Extremal:
    """A (candidate) extremal and the record of how it was obtained and checked."""

    model: str
    parameters: dict[str, float]
    converged: bool
    reason: str
    tf: float
    costate0: list[float]
    state0: list[float]
    switching_times: dict[str, list[float]]
    arcs: list[Arc]
    switches: list[dict]
    residual_norm: float
    residual_history: list[float]
    hamiltonian_drift: float
    terminal_error: float
    maximum_condition: float
    method: str = "simple"
    nodes: int = 1
    iterations: int = 0
    condition_number: float = float("nan")
    solve_seconds: float = float("nan")
    attempts: list = field(default_factory=list)
    symmetry: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    # -- views -------------------------------------------------------------------------------
    @property
    def switching_table(self) -> list[tuple[int, float, float, list[float]]]:
        """Rows (k, xi_k, t_k, u on arc k) as in the paper's Table 1."""
        return [(k + 1, a.duration, a.t1, a.u) for k, a in enumerate(self.arcs)]

    def all_switching_times(self) -> list[float]:
        return [a.t1 for a in self.arcs[:-1]]

    # -- JSON ----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["schema"] = SCHEMA
        d["arcs"] = [{"t0": a.t0, "t1": a.t1, "u": list(a.u)} for a in self.arcs]
        return _jsonable(d)

    def to_json(self, path: str | Path | None = None) -> str:
        text = json.dumps(self.to_dict(), indent=2)
        if path is not None:
            Path(path).write_text(text + "\n")
        return text

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Extremal:
        names = set(cls.__dataclass_fields__)
        kwargs = {k: v for k, v in d.items() if k in names}
        kwargs["arcs"] = [Arc(float(a["t0"]), float(a["t1"]), list(a["u"])) for a in d.get("arcs", [])]
        return cls(**kwargs)

    @classmethod
    def from_json(cls, path: str | Path) -> Extremal:
        return cls.from_dict(json.loads(Path(path).read_text()))


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


# ----------------------------------------------------------------------------------------------

@dataclass
class Trajectory:
    """An extremal integrated segment by segment from its shooting nodes."""

    ok: bool
    message: str
    t: np.ndarray
    y: np.ndarray
    switches: list
    sigma_start: np.ndarray
    end: np.ndarray
    continuity_defect: float


def trajectory(flow: HamiltonianFlow, costate0, tf: float, npoints: int = 2001,
               nodes: list | None = None, fractions=None) -> Trajectory:
    """Integrate the extremal on [0, t_f], from lambda0 or, for multiple shooting, from each node.

    ``nodes`` are the state-costate vectors y_k at t = s_k t_f (k = 1..N-1), ``fractions`` the s_k
    (including 0 and 1).
    """
    from .integrate import Switch

    y_start = np.concatenate([flow.w0, np.asarray(costate0, float)])
    fr = np.array([0.0, 1.0]) if fractions is None else np.asarray(fractions, float)
    starts = [y_start] + [np.asarray(v, float) for v in (nodes or [])]
    t = np.linspace(0.0, tf, npoints)
    Y = np.full((npoints, flow.ny), np.nan)
    switches: list = []
    sigma_start = None
    defect = 0.0
    ok, msg = True, "ok"
    end = y_start
    group_offset = 0
    sigma_prev = None
    for k in range(len(fr) - 1):
        ta, tb = fr[k] * tf, fr[k + 1] * tf
        mask = (t >= ta) & ((t < tb) | (k == len(fr) - 2))
        res = flow(starts[k], 0.0, tb - ta, t_eval=t[mask] - ta)
        Y[mask] = res.y_eval
        if sigma_start is None:
            sigma_start = res.sigma_start
        elif not np.array_equal(res.sigma_start, sigma_prev):
            # a switch exactly at the node: record it
            changed = np.flatnonzero(res.sigma_start != sigma_prev)
            group_offset += 1
            for i in changed:
                switches.append(Switch(ta, int(i), flow.model.controls[i], float("nan"),
                                       group_offset, len(changed) > 1))
        for sw in res.switches:
            switches.append(Switch(sw.t + ta, sw.control, sw.name, sw.slope,
                                   sw.group + group_offset, sw.simultaneous))
        group_offset = max([s.group for s in switches], default=group_offset)
        sigma_prev = res.sigma_end
        if not res.ok:
            ok, msg = False, f"segment {k + 1}: {res.message}"
            break
        end = res.y
        if k + 1 < len(starts):
            defect = max(defect, float(np.max(np.abs(res.y - starts[k + 1]))))
    return Trajectory(ok, msg, t, Y, merge_simultaneous(switches, tf), np.asarray(sigma_start),
                      end, defect)


#: switches of different controls closer than this (relative to max(1, t_f)) are reported as one
#: simultaneous switch: the converged switching times themselves are only this accurate where
#: the shooting problem is ill conditioned (the integrator groups only below 1e-11)
MERGE_TOL = 1e-8


def merge_simultaneous(switches: list, tf: float, tol: float = MERGE_TOL) -> list:
    """Switches within ``tol * max(1, t_f)`` of each other made one instant.

    In a cluster of switches closer than that, a control that switches an even number of times
    does not switch at all (a flicker of phi_i ~ 0 at a shooting node, for example) and one that
    switches an odd number of times switches once; the survivors form one group, marked
    simultaneous when there are several.
    """
    out: list = []
    k = 0
    while k < len(switches):
        j = k
        while j + 1 < len(switches) and switches[j + 1].t - switches[k].t <= tol * max(1.0, tf):
            j += 1
        cluster = switches[k:j + 1]
        first: dict[int, object] = {}
        count: dict[int, int] = {}
        for sw in cluster:
            first.setdefault(sw.control, sw)
            count[sw.control] = count.get(sw.control, 0) + 1
        keep = [first[c] for c in first if count[c] % 2 == 1]
        group = cluster[0].group
        for sw in keep:
            out.append(sw._replace(group=group, simultaneous=len(keep) > 1))
        k = j + 1
    return out


def arcs_from_switches(flow: HamiltonianFlow, sigma_start, switches, tf: float) -> list[Arc]:
    """Arcs between consecutive switching instants (simultaneous switches make one instant)."""
    sigma = np.array(sigma_start, dtype=int)
    arcs: list[Arc] = []
    t_prev = 0.0
    k = 0
    while k < len(switches):
        group = switches[k].group
        t_s = switches[k].t
        u = np.where(sigma > 0, flow.hi, flow.lo)
        arcs.append(Arc(t_prev, t_s, [float(v) for v in u]))
        while k < len(switches) and switches[k].group == group:
            sigma[switches[k].control] *= -1
            k += 1
        t_prev = t_s
    u = np.where(sigma > 0, flow.hi, flow.lo)
    arcs.append(Arc(t_prev, tf, [float(v) for v in u]))
    return arcs


def necessary_conditions(flow: HamiltonianFlow, costate0, tf: float, npoints: int = 2001,
                         nodes: list | None = None, fractions=None) -> dict:
    """Measured necessary conditions along the extremal.

    - hamiltonian_drift: max |H - 1| on a grid of ``npoints`` times;
    - terminal_error: |w(t_f) - wf| (integrating from the last shooting node);
    - continuity_defect: max |y(s_k t_f) - y_k| at the multiple-shooting nodes;
    - maximum_condition: the worst violation of the maximum condition on the grid, i.e. the
      largest phi_i where u_i = lo_i or -phi_i where u_i = hi_i (<= 0 up to noise).
    """
    tr = trajectory(flow, costate0, tf, npoints, nodes, fractions)
    arcs = arcs_from_switches(flow, tr.sigma_start, tr.switches, tf)
    ok = np.all(np.isfinite(tr.y), axis=1)
    t, Y = tr.t[ok], tr.y[ok]
    U = np.empty((len(t), flow.m))
    ends = np.array([a.t1 for a in arcs])
    idx = np.minimum(np.searchsorted(ends, t, side="left"), len(arcs) - 1)
    for k, a in enumerate(arcs):
        U[idx == k] = a.u
    S = np.where(U == flow.hi, 1, -1)
    H, PHI = flow.grid_values(Y, S)
    viol = np.where(U == flow.hi, -PHI, PHI)
    worst = float(np.max(viol)) if len(viol) else float("inf")
    drift = float(np.max(np.abs(H - 1.0))) if len(H) else float("inf")
    term = float(np.linalg.norm(tr.end[:flow.n] - flow.wf)) if tr.ok else float("inf")
    return {"trajectory": tr, "arcs": arcs, "hamiltonian_drift": drift, "terminal_error": term,
            "continuity_defect": tr.continuity_defect, "maximum_condition": worst}


def symmetry_report(arcs: list[Arc], tf: float) -> dict:
    """Time-reversal symmetry about t_f/2: xi_k vs xi_{N+1-k} and the controls' parity."""
    xi = np.array([a.duration for a in arcs])
    if len(xi) == 0:
        return {}
    dev = float(np.max(np.abs(xi - xi[::-1])))
    U = np.array([a.u for a in arcs])
    parity = []
    for i in range(U.shape[1]):
        same = bool(np.all(U[:, i] == U[::-1, i]))
        flip = bool(np.all(U[:, i] == -U[::-1, i]))
        parity.append("even" if same else ("odd" if flip else "none"))
    return {"max_duration_asymmetry": dev, "control_parity": parity,
            "midpoint_switch": bool(np.any(np.isclose([a.t1 for a in arcs[:-1]], tf / 2, atol=1e-8)))}


def build_extremal(flow: HamiltonianFlow, costate0, tf: float, report, *, method: str,
                   nodes: int, node_values: list | None = None, fractions=None,
                   attempts=None) -> Extremal:
    """Assemble the Extremal of a Newton report, measuring the necessary conditions."""
    nc = necessary_conditions(flow, costate0, tf, nodes=node_values, fractions=fractions)
    tr = nc["trajectory"]
    arcs = nc["arcs"]
    names = flow.model.controls
    st = {name: [float(s.t) for s in tr.switches if s.name == name] for name in names}
    reason = report.reason
    converged = bool(report.converged and tr.ok)
    if report.converged and not tr.ok:
        reason = f"integration of the converged extremal failed: {tr.message}"
    extra = {"continuity_defect": nc["continuity_defect"]}
    if node_values:
        extra["node_fractions"] = [float(v) for v in fractions]
        extra["node_values"] = [[float(x) for x in v] for v in node_values]
    return Extremal(
        model=flow.model.name,
        parameters=dict(flow.values),
        converged=converged,
        reason=reason,
        tf=float(tf),
        costate0=[float(v) for v in costate0],
        state0=[float(v) for v in flow.w0],
        switching_times=st,
        arcs=arcs,
        switches=[s.to_dict() for s in tr.switches],
        residual_norm=float(report.residual_norm),
        residual_history=[float(h) for h in report.history],
        hamiltonian_drift=nc["hamiltonian_drift"],
        terminal_error=nc["terminal_error"],
        maximum_condition=nc["maximum_condition"],
        method=method,
        nodes=int(nodes),
        iterations=int(report.iterations),
        condition_number=float(report.condition_number),
        solve_seconds=float(report.seconds),
        attempts=[{"nodes": a, "reason": r} for a, r in (attempts or [])],
        symmetry=symmetry_report(arcs, tf),
        extra=extra,
    )
