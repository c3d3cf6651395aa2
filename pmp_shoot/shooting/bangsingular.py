"""Bang-singular shooting with a prescribed arc sequence, on THE assembly.

The user (or a transcription, or a regularized member) prescribes arcs k = 1..K on
[t_{k-1}, t_k] (t_0 = 0, t_K = t_f); on each arc every control is

- ``bang+`` / ``bang-``: at its upper / lower bound (a bang control; no events located);
- ``free``: its standard law, events located (a bang control switches at the zeros of its
  switching function, a smooth control saturates);
- ``singular`` (at most one control per arc): u_i = u_i_sing(x, lambda) = -A/B
  (`pmp_shoot.problem.singular`; the flow's mode "singular", the other controls read from their
  prescribed values).

Each arc is cut into ``nodes`` shooting segments of equal length; the pieces of THE assembly
(`pmp_shoot.shooting.assembly`) are these segments, every one but the first starting at a node.
Unknowns: the initial unknowns (lambda_i(0), or x_i(0) where free), the arc times t_1..t_K (t_K
= t_f only when it is free), nu, the node values.  Equations: continuity, the terminal conditions
(transversality included), H(y(0)) = 0 for a free t_f (the rows of THE assembly), then at the
boundary t_k between arcs k and k + 1, on the node value y_k that starts arc k + 1 (every arc
boundary is a node):

- a prescribed switch of u_j (bang+ <-> bang-): phi_j = 0;
- the entry of a singular arc of u_i (from an arc where u_i is not singular): the junction
  conditions phi_i = phi_i' = ... = phi_i^(2q-1) = 0;
- between two singular arcs of u_i on which other controls change: those junction functions that
  depend on the changed controls (for the vehicle phi3'' and phi3''': the jump is
  (lambda4 du2/m1 - lambda5 du1/m3)/I, the paper's Proposition 4.1).
  The exit of a singular arc imposes nothing (the arc stays on phi_i^(k) = 0; its exit time is free).

The arc sequence is read by `pmp_shoot.shooting.arcspec.parse_structure`; the system is solved by
`pmp_shoot.singular.bangsingular.solve_structure` (square, or least squares).

Counting (McDanell and Powers): each arc adds one unknown time; a switch adds one equation, an
entry 2q, an exit none.  Order q = 1: an entry-exit pair adds two times and two equations, the
system stays square (the turnpike, `singular_tracking`).  Order q = 2 (the vehicle's u3): each entry
adds four equations for two times: over-determined by 2 per singular arc -- a finite structure does
not exist (the optimal control chatters) -- and THE Newton solves it in the least-squares sense;
the residual floor is reported by group of equations, with the rank and |J^T S| (the floor depends
on the equations' scaling: they are unweighted).

The boundary rows are functions of the node unknowns alone (g(y_k), gradients in the node's
columns), not of the integrated end y(t_k^-) of arc k.  At a zero of S the two agree (continuity);
in the least-squares sense they do not: at the arc's end every junction row is G Phi_k (Phi_k the
transition matrix of arc k, G the junction gradient, ~1e2 for the vehicle's third derivative at
I = 0.12), the Gauss-Newton model is poor there, and the trust region, blocked by the arc order
(S is undefined unless t_{k-1} < t_k), stalled far from a stationary point (|S| = 3.6,
|J^T S| = 3e2 at I = 0.12).  On the nodes the floor is stationary (|S| ~ 6e-2, |J^T S| ~ 1e-2).

The Jacobian is exact: THE assembly's variational equations (the chain rule through u_sing on
singular arcs, saltations at free controls' events), the durations linear in the arc times, the
boundary rows differentiated by the generated gradients of phi_j and of the junction functions
(at fixed other controls: exact when they are bang on the arc after the boundary).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import InputError, ShootingError
from ..flow.flow import HamiltonianFlow
from ..problem.codegen import MODE_SINGULAR, MODE_STANDARD
from .arcspec import ArcSpec, Equation, parse_structure
from .assembly import ArcMode, Assembly, Condition, Layout, Piece
from .formulations import ArcSequence, Segment

__all__ = ["ArcSpec", "BangSingularShooting", "parse_structure"]


class BangSingularShooting(ArcSequence):
    """The shooting function of a prescribed bang-singular arc sequence (module docstring):
    ``shoot(z)`` -> S, ``shoot(z, jacobian=True)`` -> (S, exact dS/dz)."""

    def __init__(self, flow: HamiltonianFlow, arcs: Sequence[Any]) -> None:
        self.flow = flow
        pr = flow.problem
        self.names = pr.control_names
        self._set_arcs(flow, parse_structure(pr, arcs, flow))
        T = self.K if self.tf_free else self.K - 1
        self.assembly = Assembly(flow, Layout(n=flow.n, times=T, multipliers=flow.nnu, nodes=self.S - 1, ny=flow.ny))
        self.modes = [self._arc_mode(a) for a in self.arcs]
        self.equations = self._boundary_equations()
        self._pieces, self.row_kinds = self._build_pieces()

    # -- structure -----------------------------------------------------------------------------
    def _arc_mode(self, arc: ArcSpec) -> ArcMode:
        fl = self.flow
        sigma = np.zeros(fl.ne, dtype=np.int64)
        for j, kind in enumerate(arc.kinds):
            if fl.law_kinds[j] == "bang":
                sigma[fl.control_events(j)[0]] = {"bang+": 1, "bang-": -1, "singular": 1}.get(kind, 0)
        return ArcMode(mode=tuple(MODE_SINGULAR if k == "singular" else MODE_STANDARD for k in arc.kinds),
                       sigma0=tuple(int(s) for s in sigma), detect=tuple(k == "free" for k in arc.kinds))

    def _depends(self, i: int, derivative: int, j: int) -> bool:
        """Whether junction function phi_i^(derivative) depends on control u_j (numerically, at a
        generic point: the functions are polynomial in the other controls' values)."""
        fl = self.flow
        rng = np.random.default_rng(7)
        y = rng.normal(size=fl.ny) * 0.7 + 0.3
        u0 = np.where(np.isfinite(fl.lo), fl.lo, -1.0)
        u1 = u0.copy()
        u1[j] = fl.hi[j] if np.isfinite(fl.hi[j]) else 1.0
        a = fl.singular(i, "junction", y, u0)[derivative]
        b = fl.singular(i, "junction", y, u1)[derivative]
        return not (np.isfinite(a) and np.isfinite(b) and abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b)))

    def _boundary_equations(self) -> list[Equation]:
        eqs: list[Equation] = []
        fl = self.flow
        for k in range(self.K - 1):
            A, B = self.arcs[k].kinds, self.arcs[k + 1].kinds
            changed = [j for j in range(self.m) if A[j] != B[j]]
            for j in changed:
                if {A[j], B[j]} == {"bang+", "bang-"}:
                    eqs.append(Equation(k + 1, "switch", j, 0))
            i = self.arcs[k + 1].singular
            if i is None:
                continue
            q = fl.singular_order(i)
            if A[i] != "singular":          # entry: all 2q junction conditions
                eqs += [Equation(k + 1, "junction", i, d) for d in range(2 * q)]
            else:                           # stays singular while other controls change
                eqs += [Equation(k + 1, "junction", i, d) for d in range(2 * q)
                        if any(self._depends(i, d, j) for j in changed if j != i)]
        return eqs

    def _controls_after(self, y: np.ndarray, after: ArcMode) -> np.ndarray:
        fl = self.flow
        s = np.asarray(after.sigma0, dtype=np.int64)
        s = np.where(s == 0, np.where(fl.events(y) >= 0.0, 1, -1), s)
        return fl.point(y, sigma=s, mode=after.mode)["u"]

    def _condition(self, eqs: list[Equation]) -> Condition:
        fl = self.flow

        def g(y: np.ndarray, before: ArcMode, after: ArcMode | None) -> tuple[np.ndarray, np.ndarray]:
            vals, grads = np.empty(len(eqs)), np.empty((len(eqs), fl.ny))
            u = None
            for r, e in enumerate(eqs):
                if e.kind == "switch":
                    ev = fl.control_events(e.control)[0]
                    vals[r], grads[r] = fl.events(y)[ev], fl.event_gradient(y)[ev]
                else:
                    if u is None:
                        u = self._controls_after(y, after)
                    vals[r] = fl.singular(e.control, "junction", y, u)[e.derivative]
                    grads[r] = fl.singular(e.control, "junction_grad", y, u)[e.derivative]
            return vals, grads
        return Condition(g, tuple(e.label(self.names) for e in eqs))

    def _build_pieces(self) -> tuple[list[Piece], list[str]]:
        """THE assembly's pieces (one per segment, no end conditions) and the kind of every row:
        the assembly's (continuity, terminal, hamiltonian), then the boundary rows on the nodes."""
        pieces: list[Piece] = []
        kinds: list[str] = []
        for g, (k, fa, fb) in enumerate(self.segments_of):
            c, off = self.duration(k, fa, fb)
            pieces.append(Piece(self.modes[k], c, off, node=g if g > 0 else None))
            if g + 1 < self.S:
                kinds += ["continuity"] * self.ny
        kinds += ["terminal"] * len(self.flow.terminal_kinds) + (["hamiltonian"] if self.tf_free else [])
        self._boundary_rows: list[tuple[slice, Condition, int]] = []     # (node columns, rows, boundary)
        for b in range(1, self.K):
            eqs = [e for e in self.equations if e.boundary == b]
            if eqs:
                node = int(self.first_segment[b])       # the segment (and node) that starts arc b + 1
                self._boundary_rows.append((self.layout.node_slice(node), self._condition(eqs), b))
                kinds += ["switch" if e.kind == "switch" else f"junction_d{e.derivative}" for e in eqs]
        return pieces, kinds

    def __call__(self, z: np.ndarray, jacobian: bool = False):
        """S(z) (and the exact dS/dz with ``jacobian``): THE assembly's rows, then the boundary rows
        evaluated on the node values that start the arcs (module docstring)."""
        z = self.check_unknowns(z)
        ev = self.assembly.evaluate(z, self.pieces(z), jacobian=jacobian)
        nb = self.size - ev.residual.size
        rb = np.empty(nb)
        Jb = np.zeros((nb, self.unknowns)) if jacobian else None
        row = 0
        for sl, cond, b in self._boundary_rows:
            vals, grads = cond.function(z[sl], self.modes[b - 1], self.modes[b])
            m = len(vals)
            rb[row:row + m] = vals
            if jacobian:
                Jb[row:row + m, sl] = grads
            row += m
        res = np.concatenate([ev.residual, rb])
        return (res, np.vstack([ev.jacobian, Jb])) if jacobian else res

    @property
    def counts(self) -> dict:
        """Equations, unknowns and where they come from."""
        nj = sum(e.kind == "junction" for e in self.equations)
        ns = sum(e.kind == "switch" for e in self.equations)
        return {"equations": self.size, "unknowns": self.unknowns, "excess": self.size - self.unknowns,
                "arcs": self.K, "segments": self.S, "junction_equations": nj, "switch_equations": ns,
                "arc_times": self.layout.times, "node_unknowns": self.ny * (self.S - 1)}

    @property
    def size(self) -> int:
        return len(self.row_kinds)

    # -- unknowns ------------------------------------------------------------------------------
    def vector(self, y0: np.ndarray, times: Sequence[float], nu: Sequence[float] | None = None,
               node_values: Sequence[np.ndarray] = ()) -> np.ndarray:
        """z from y(0), the arc times t_1..t_K (t_K dropped for a fixed t_f), nu, node values."""
        t = np.asarray(times, float)[: self.layout.times]
        parts = [self.assembly.initial_unknowns(y0), t,
                 np.zeros(self.layout.multipliers) if nu is None else np.asarray(nu, float)]
        parts += [np.asarray(v, float) for v in node_values]
        z = np.concatenate([np.ravel(p) for p in parts])
        if z.size != self.unknowns:
            raise InputError(f"bang-singular unknowns: {z.size} given, {self.unknowns} needed "
                             f"({self.S - 1} node values)")
        return z

    def initial_y(self, costate0: Sequence[float], state0: Sequence[float] | None = None) -> np.ndarray:
        fl = self.flow
        x0 = np.where(np.isnan(fl.x0), 0.0, fl.x0) if state0 is None else np.asarray(state0, float)
        return np.concatenate([x0, np.asarray(costate0, float)])

    def segments(self, z: np.ndarray) -> list[Segment]:
        z = np.asarray(z, float)
        starts = [self.initial_point(z)] + self.node_values(z)
        return [Segment(float(a), float(b), y, self.modes[self.segments_of[g][0]])
                for g, ((a, b), y) in enumerate(zip(self.segment_times(self.times(z)), starts))]

    def integrate(self, g: int, y0: np.ndarray, duration: float, jacobian: np.ndarray | None = None,
                  t_eval: np.ndarray | None = None):
        """The flow on segment g from y0."""
        a = self.modes[self.segments_of[g][0]]
        return self.flow(y0, 0.0, duration, jacobian=jacobian, sigma0=a.sigma0, mode=a.mode, detect=a.detect,
                         t_eval=t_eval)

    def controls_at(self, k: int, y: np.ndarray) -> np.ndarray:
        """u on arc k at y: the prescribed bounds, free controls by their events' signs, u_sing."""
        return self._controls_after(np.asarray(y, float), self.modes[k])

    # -- guesses -------------------------------------------------------------------------------
    def guess_by_integration(self, costate0: Sequence[float], times: Sequence[float],
                             state0: Sequence[float] | None = None, nu: Sequence[float] | None = None) -> np.ndarray:
        """Unknowns from (lambda(0), arc times): node values by integrating the arcs in order."""
        times = np.asarray(times, float)
        if not self.tf_free:
            times = np.append(times[: self.K - 1], float(self.flow.tf_fixed))
        y0 = self.initial_y(costate0, state0)
        y, nodes = y0, []
        for g, (a, b) in enumerate(self.segment_times(times)):
            if g > 0:
                nodes.append(y.copy())
            r = self.integrate(g, y, b - a)
            if not r.converged:
                raise ShootingError(f"guess: integration of segment {g + 1} failed: {r.reason}")
            y = r.y
        return self.vector(y0, times, nu, nodes)

    def guess_from_states(self, costate0: Sequence[float], times: Sequence[float],
                          states_at: Callable[[np.ndarray], np.ndarray], state0: Sequence[float] | None = None,
                          nu: Sequence[float] | None = None) -> np.ndarray:
        """Unknowns from (lambda(0), arc times) and ``states_at(times) -> rows of y`` (a regularized
        member's `RegularizedShooting.states_at`, a transcription's interpolant)."""
        times = np.asarray(times, float)
        starts = np.array([a for a, _ in self.segment_times(times)[1:]])
        Y = states_at(starts) if len(starts) else np.empty((0, self.ny))
        return self.vector(self.initial_y(costate0, state0), times, nu, list(Y))

    # -- residual by group ---------------------------------------------------------------------
    def groups(self, res: np.ndarray) -> dict[str, float]:
        """Norms of the residual by kind of equation (continuity, terminal, hamiltonian, switch,
        junction_d<k>)."""
        out: dict[str, float] = {}
        kinds = np.array(self.row_kinds)
        for key in dict.fromkeys(self.row_kinds):
            out[key] = float(np.linalg.norm(np.asarray(res)[kinds == key]))
        return out

    def residual_table(self, res: np.ndarray) -> list[dict]:
        """Every boundary equation with its residual."""
        rows = [r for r, k in enumerate(self.row_kinds) if k == "switch" or k.startswith("junction")]
        return [{"equation": e.label(self.names), "boundary": e.boundary, "kind": e.kind,
                 "control": self.names[e.control], "derivative": e.derivative, "residual": float(res[r])}
                for e, r in zip(self._equations_in_row_order(), rows)]

    def _equations_in_row_order(self) -> list[Equation]:
        return sorted(self.equations, key=lambda e: e.boundary)     # stable: the order within a boundary kept

    # -- measurements --------------------------------------------------------------------------
    def inspect(self, z: np.ndarray, samples: int = 101) -> dict:
        """Along the solution: per arc its controls' kinds and times; on singular arcs the
        largest junction function (0 along the arc), u_sing against the bounds and the GLC
        coefficient (-1)^q B; per prescribed bang control the maximum-condition margin
        min sigma_j phi_j (< 0: violated); max |H - H_ref|; the free controls' switches; the
        terminal error and the continuity defect."""
        fl = self.flow
        z = np.asarray(z, float)
        segs = self.segments(z)
        bounds = np.concatenate([[0.0], self.times(z)])
        h_ref = 0.0 if self.tf_free else None
        arcs_out, violations, switches = [], [], []
        hmax, defect = 0.0, 0.0
        for k, arc in enumerate(self.arcs):
            i = arc.singular
            a_mode = self.modes[k]
            rec: dict[str, Any] = {"arc": k + 1, "t0": float(bounds[k]), "t1": float(bounds[k + 1]),
                                   "controls": dict(zip(self.names, arc.kinds))}
            jmax, umin, umax, glc = 0.0, np.inf, -np.inf, [np.inf, -np.inf]
            margin = {self.names[j]: np.inf for j in range(self.m) if arc.kinds[j] in ("bang+", "bang-")}
            worst = None
            for g in range(int(self.first_segment[k]), int(self.first_segment[k]) + arc.nodes):
                sg = segs[g]
                te = np.linspace(0.0, sg.t1 - sg.t0, samples)
                r = self.integrate(g, sg.y0, sg.t1 - sg.t0, t_eval=te)
                if g + 1 < len(segs) and r.converged:
                    defect = max(defect, float(np.max(np.abs(r.y - segs[g + 1].y0))))
                for s in r.switches:
                    switches.append({"t": float(sg.t0 + s.t), "control": s.name, "arc": k + 1})
                for tt, y in zip(te, r.y_eval):
                    if not np.all(np.isfinite(y)):
                        continue
                    pt = fl.point(y, sigma=np.where(np.asarray(a_mode.sigma0) == 0,
                                                    np.where(fl.events(y) >= 0, 1, -1), a_mode.sigma0),
                                  mode=a_mode.mode)
                    if h_ref is None:
                        h_ref = pt["H"]
                    hmax = max(hmax, abs(pt["H"] - h_ref))
                    for j in range(self.m):
                        if arc.kinds[j] in ("bang+", "bang-"):
                            sgn = 1.0 if arc.kinds[j] == "bang+" else -1.0
                            margin[self.names[j]] = min(margin[self.names[j]], float(sgn * pt["phi"][j]))
                    if i is not None:
                        u = pt["u"]
                        jmax = max(jmax, float(np.max(np.abs(fl.singular(i, "junction", y, u)))))
                        us = float(u[i])
                        umin, umax = min(umin, us), max(umax, us)
                        excess = max(us - fl.hi[i], fl.lo[i] - us)
                        if excess > 1e-9 and (worst is None or excess > worst[1]):
                            worst = (float(sg.t0 + tt), float(excess), us)
                        gl = fl.singular(i, "glc", y, u)
                        glc = [min(glc[0], gl), max(glc[1], gl)]
            if i is not None:
                rec.update({"kind": "singular", "control": self.names[i], "order": fl.singular_order(i),
                            "max_abs_junction": jmax, "u_sing_range": [float(umin), float(umax)],
                            "bounds": [float(fl.lo[i]), float(fl.hi[i])], "within_bounds": worst is None,
                            "glc_range": [float(glc[0]), float(glc[1])], "glc_strict": bool(glc[1] < 0)})
                if worst is not None:
                    violations.append({"arc": k + 1, "control": self.names[i], "t": worst[0], "u_sing": worst[2],
                                       "excess": worst[1], "bounds": [float(fl.lo[i]), float(fl.hi[i])]})
            else:
                rec["kind"] = "bang"
            rec["maximum_condition_margin"] = {c: float(v) for c, v in margin.items()}
            arcs_out.append(rec)
        last = segs[-1]
        end = self.integrate(self.S - 1, last.y0, last.t1 - last.t0)
        fixed = ~np.array(fl.problem.final_free)
        mc = [min(a["maximum_condition_margin"].values(), default=np.inf) for a in arcs_out]
        return {"arcs": arcs_out, "bounds_violations": violations, "bounds_ok": not violations,
                "hamiltonian_drift": float(hmax),
                "terminal_error": float(np.linalg.norm(end.y[:self.n][fixed] - fl.xf[fixed])) if end.converged
                else float("inf"),
                "continuity_defect": defect, "switches": switches,
                "maximum_condition_min_margin": float(min(mc)) if mc else None}
