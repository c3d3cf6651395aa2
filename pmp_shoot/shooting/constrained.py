"""Shooting a prescribed sequence of free arcs, boundary arcs and touch points, on THE assembly.

The sequence (`parse_constrained`) is arcs k = 1..K on [t_{k-1}, t_k] (t_0 = 0, t_K = t_f):

- a **free arc**: every control by its kind, as in bang-singular shooting (``bang+`` /
  ``bang-``: at a bound, no event located; ``free``: its law, events located);
- a **boundary arc** of path constraint c: the flow of its closed-loop problem
  (`pmp_shoot.problem.boundary`: the control it determines is u_b(x), the costate that of the
  indirect form), the other controls by their kinds;

and between two free arcs optionally a **touch point** of a state constraint of order >= 2.
Every junction time is a node (its value the state-costate *before* any jump); each arc may be
cut into more segments.

Unknowns: the initial ones, the junction times t_1..t_{K-1} (and t_f when free), nu, the node
values, then the jump multipliers pi (q at the entry of a boundary arc of order q, one at a touch
point; none for a mixed constraint).  Equations: THE assembly's rows (continuity, with the jump
y(t+) = y(t-) + (0, sum_k pi_k grad g^(k)) at the start of the piece after the junction;
terminal; H(0) = 0 for a free t_f), then on the junction nodes (`pmp_shoot.problem.boundary`):

- entry of a boundary arc: the tangency conditions g^(k)(x) = 0, k < q, and H continuous in its
  regular form: phi_j = 0 where the determined control u_j is a bang control, w_j(y) - u_b(x) = 0
  where it is smooth (w_j its unconstrained maximizer), evaluated before the jump;
- exit: H continuous in the same form, after the arc;
- touch point: g = g' = 0;
- a bang control changing between two free arcs: its switching function 0.

Counting: an entry adds a time, q jumps and q + 1 equations; an exit a time and an equation; a
touch point a time, a jump and two equations: the system stays square.  The Jacobian is exact:
the variational equations of both flows, the jumps' derivatives (the Hessians of g^(k) in the
node's state columns), the junction rows' generated gradients.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from ..errors import InputError, ShootingError, StructureError
from ..flow.flow import HamiltonianFlow
from ..problem.boundary import multiplier_series
from ..problem.codegen import MODE_SINGULAR, MODE_STANDARD
from .arcspec import PrescribedArc, parse_constrained
from .assembly import ArcMode, Assembly, Jump, Layout, Piece
from .formulations import ArcSequence, Segment

#: the multipliers' convention of the records (docs/method.md, "Path constraints in the shooting")
CONVENTION = ("direct adjoining (L = H - mu g, lambda(t+) = lambda(t-) + nu grad g at junctions, mu, nu >= 0) for "
              "the signs; the shooting integrates the indirect form: on a boundary arc the costate of H - eta g^(q), "
              "lambda(t+) = lambda(t-) + sum_k pi_k grad g^(k) at an entry (k < q) and a touch point (k = 0); the two "
              "agree off the boundary arcs")


@dataclass(frozen=True)
class Junction:
    """The equations at t_k (1-based ``time``) between arcs k and k + 1."""

    time: int
    kind: str                   # "entry" | "exit" | "touch" | "switch" | "singular"
    index: int                  # path constraint (entry, exit, touch) or control (switch)
    rows: int
    jumps: int

    def label(self, problem: Any) -> str:
        if self.kind == "singular":
            return f"t{self.time}: entry of a singular arc of {problem.control_names[self.index]}"
        if self.kind == "switch":
            return f"t{self.time}: phi_{problem.control_names[self.index]} = 0 (switch)"
        return f"t{self.time}: {self.kind} of {problem.path_constraints[self.index].text}"


class _Functions:
    """Numeric values and gradients (in y) of symbolic junction functions of (y, u, p)."""

    def __init__(self, exprs: Sequence[sp.Expr], flow: HamiltonianFlow, hessians: bool = False) -> None:
        """``flow``: a `HamiltonianFlow` (or anything with its ``derivation``, ``values``,
        ``problem`` and ``n``: no compiled kernel is used)."""
        d = flow.derivation
        y, u, p = list(d.y), list(d.u), list(d.p)
        E = sp.Matrix(list(exprs))
        G = E.jacobian(sp.Matrix(y)) if len(exprs) else sp.zeros(0, len(y))
        args = y + u + p
        self._f = sp.lambdify(args, list(E), modules="numpy")
        self._g = sp.lambdify(args, G.tolist(), modules="numpy")
        self._h = None
        if hessians:
            x = y[:flow.n]
            self._h = sp.lambdify(args, [sp.hessian(e, x).tolist() for e in exprs], modules="numpy")
        self.p = [float(flow.values[nm]) for nm in flow.problem.parameter_names]
        self.count, self.ny = len(exprs), len(y)

    def __call__(self, y: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = [*y, *u, *self.p]
        vals = np.asarray(self._f(*a), float).reshape(self.count)
        grads = np.asarray(self._g(*a), float).reshape(self.count, self.ny)
        return vals, grads

    def hessians(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        n = self.ny // 2
        return np.asarray(self._h(*y, *u, *self.p), float).reshape(self.count, n, n)


def costate_jump(fns: _Functions, n: int, m: int) -> Callable:
    """y(t+) = y(t-) + (0, sum_k pi_k grad g^(k)(x)) and its derivatives in y(t-) (the Hessians of
    the g^(k) in the state columns) and in pi, for the junction functions ``fns`` (g^(k), k < q)."""
    ny = 2 * n
    u0 = np.zeros(m)

    def jump(y: np.ndarray, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        _, G = fns(y, u0)
        grads = G[:, :n]                                    # (q, n): grad_x g^(k)
        out = y.copy()
        out[n:] += pi @ grads
        dy = np.eye(ny)
        dy[n:, :n] += np.tensordot(pi, fns.hessians(y, u0), axes=1)
        dpi = np.zeros((ny, len(pi)))
        dpi[n:, :] = grads.T
        return out, dy, dpi
    return jump


class ConstrainedShooting(ArcSequence):
    """The shooting function of a prescribed sequence of free and boundary arcs and touch points
    (module docstring): ``shoot(z)`` -> S, ``shoot(z, jacobian=True)`` -> (S, exact dS/dz)."""

    def __init__(self, flow: HamiltonianFlow, arcs: Sequence[Any]) -> None:
        self.flow = flow
        pr = flow.problem
        self.problem = pr
        self.names = pr.control_names
        self._set_arcs(flow, parse_constrained(pr, arcs))
        self.junctions = self._junctions()
        offsets = np.cumsum([0] + [jc.jumps for jc in self.junctions])
        self._jump_start = {jc.time: int(o) for jc, o in zip(self.junctions, offsets[:-1]) if jc.jumps}
        T = self.K if self.tf_free else self.K - 1
        self.assembly = Assembly(flow, Layout(n=flow.n, times=T, multipliers=flow.nnu, nodes=self.S - 1,
                                              ny=flow.ny, jumps=int(offsets[-1])))
        self.modes = [self._arc_mode(a) for a in self.arcs]
        self._rows = [None if jc.kind in ("switch", "singular") else self._row_functions(jc) for jc in self.junctions]
        self._jump_fns = {jc.time: self._jump_function(jc) for jc in self.junctions if jc.jumps}
        self._pieces, self.row_kinds = self._build_pieces()
        self._series_cache: dict[int, _Functions | None] = {}

    # -- structure -----------------------------------------------------------------------------
    def _singular_in(self, arc: PrescribedArc) -> int | None:
        s = [j for j, k in enumerate(arc.kinds) if k == "singular"
             and (arc.boundary is None or j != self.flow.boundary_arc(arc.boundary).control)]
        return s[0] if s else None

    def _junctions(self) -> list[Junction]:
        """The junction equations (module docstring).  A singular arc of u_i beside a boundary arc
        that determines u_i shares phi_i = 0 with it: the boundary's H-continuity row is dropped at
        a singular -> boundary entry, the singular entry's phi_i = 0 at a boundary -> singular one."""
        out: list[Junction] = []
        cons = self.problem.path_constraints
        fl = self.flow
        for k in range(1, self.K):
            a, b = self.arcs[k - 1], self.arcs[k]
            if b.boundary is not None:
                arc = fl.boundary_arc(b.boundary)
                shared = self._singular_in(a) == arc.control
                out.append(Junction(k, "entry", b.boundary, arc.jumps + (0 if shared else 1), arc.jumps))
            elif a.boundary is not None:
                out.append(Junction(k, "exit", a.boundary, 1, 0))
            elif b.touch is not None:
                out.append(Junction(k, "touch", b.touch, 2, 1))
                if cons[b.touch].order < 2:     # pragma: no cover - parse_constrained refuses it
                    raise StructureError("a touch point needs order >= 2")
            i = self._singular_in(b)
            if i is not None and self._singular_in(a) != i:
                q = fl.singular_order(i)
                if q == 0:
                    raise StructureError(f"arc {k + 1}: {self.names[i]} has no singular control of order <= 4")
                skip = a.boundary is not None and fl.boundary_arc(a.boundary).control == i
                out.append(Junction(k, "singular", i, 2 * q - (1 if skip else 0), 0))
            for j in range(self.m):
                if {a.kinds[j], b.kinds[j]} == {"bang+", "bang-"} and a.boundary is None and b.boundary is None:
                    out.append(Junction(k, "switch", j, 1, 0))
        return out

    def _arc_mode(self, arc: PrescribedArc) -> ArcMode:
        fl = self.flow
        determined = None if arc.boundary is None else fl.boundary_arc(arc.boundary).control
        sigma = np.zeros(fl.ne, dtype=np.int64)
        detect = []
        for j, kind in enumerate(arc.kinds):
            if j == determined:
                detect.append(True)
                continue
            if fl.law_kinds[j] == "bang":
                sigma[fl.control_events(j)[0]] = {"bang+": 1, "bang-": -1, "singular": 1}.get(kind, 0)
            detect.append(kind == "free")
        if arc.boundary is not None:
            sigma = sigma[fl.boundary_events(arc.boundary)]
        mode = tuple(MODE_SINGULAR if k == "singular" and j != determined else MODE_STANDARD
                     for j, k in enumerate(arc.kinds))
        return ArcMode(mode=mode, sigma0=tuple(int(s) for s in sigma), detect=tuple(detect), boundary=arc.boundary)

    def _continuity_form(self, index: int) -> sp.Expr:
        """H continuous at a junction of constraint ``index``, in its regular form (module docstring)."""
        fl = self.flow
        arc = fl.boundary_arc(index)
        law = fl.derivation.laws[arc.control]
        if law.kind == "bang":
            return law.switching
        if law.kind == "smooth" and law.unconstrained is not None:
            return law.unconstrained - arc.law
        raise StructureError(f"a junction of {arc.constraint.text}: the law '{law.kind}' of "
                             f"{self.names[arc.control]} is not supported at junctions yet")

    def _row_functions(self, jc: Junction) -> _Functions:
        fl = self.flow
        if jc.kind == "touch":
            c = self.problem.path_constraints[jc.index]
            return _Functions(list(c.derivatives[:2]), fl)
        arc = fl.boundary_arc(jc.index)
        exprs = list(arc.tangency) if jc.kind == "entry" else []
        if jc.rows > len(exprs):
            exprs.append(self._continuity_form(jc.index))
        return _Functions(exprs, fl)

    def _jump_function(self, jc: Junction) -> Callable:
        fl = self.flow
        c = self.problem.path_constraints[jc.index]
        exprs = list(c.derivatives[:1]) if jc.kind == "touch" else list(fl.boundary_arc(jc.index).tangency)
        return costate_jump(_Functions(exprs, fl, hessians=True), self.n, self.m)

    def _build_pieces(self) -> tuple[list[Piece], list[str]]:
        pieces: list[Piece] = []
        kinds: list[str] = []
        starts = {int(self.first_segment[k]): k for k in range(1, self.K)}
        for g, (k, fa, fb) in enumerate(self.segments_of):
            c, off = self.duration(k, fa, fb)
            jump = None
            if g in starts and starts[g] in self._jump_start:
                t = starts[g]
                jc = next(j for j in self.junctions if j.time == t and j.jumps)
                jump = Jump(self._jump_fns[t], self._jump_start[t], jc.jumps)
            pieces.append(Piece(self.modes[k], c, off, node=g if g > 0 else None, jump=jump))
            if g + 1 < self.S:
                kinds += ["continuity"] * self.ny
        kinds += ["terminal"] * len(self.flow.terminal_kinds) + (["hamiltonian"] if self.tf_free else [])
        for jc in self.junctions:
            kinds += [f"{jc.kind}"] * jc.rows
        return pieces, kinds

    # -- the system ----------------------------------------------------------------------------
    def _node_controls(self, y: np.ndarray, k: int) -> np.ndarray:
        """The controls of the free side at a junction node: arc k's (0-based) modes."""
        fl = self.flow
        mode = self.modes[k]
        if mode.boundary is not None:
            return np.zeros(self.m)
        s = np.asarray(mode.sigma0, dtype=np.int64)
        s = np.where(s == 0, np.where(fl.events(y) >= 0.0, 1, -1), s)
        return fl.point(y, sigma=s, mode=mode.mode)["u"]

    def __call__(self, z: np.ndarray, jacobian: bool = False):
        """S(z) (and the exact dS/dz with ``jacobian``): THE assembly's rows, then the junction rows
        on the junction nodes (module docstring)."""
        z = self.check_unknowns(z)
        ev = self.assembly.evaluate(z, self.pieces(z), jacobian=jacobian)
        nb = sum(jc.rows for jc in self.junctions)
        rb = np.empty(nb)
        Jb = np.zeros((nb, self.unknowns)) if jacobian else None
        row = 0
        for jc, fns in zip(self.junctions, self._rows):
            sl = self.layout.node_slice(int(self.first_segment[jc.time]))
            y = z[sl]
            if jc.kind == "singular":
                vals, grads = self._rows_singular(jc, y)
            elif fns is None:
                vals, grads = self._rows_switch(jc, y)
            else:                   # the controls of the free arc beside the node
                vals, grads = fns(y, self._node_controls(y, jc.time - 1 if jc.kind == "entry" else jc.time))
            rb[row:row + jc.rows] = vals
            if jacobian:
                Jb[row:row + jc.rows, sl] = grads
            row += jc.rows
        res = np.concatenate([ev.residual, rb])
        return (res, np.vstack([ev.jacobian, Jb])) if jacobian else res

    def _rows_singular(self, jc: Junction, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The junction functions phi_i^(d) at the entry of a singular arc of u_i (the controls of
        the arc after the node; d from 1 where phi_i = 0 is the boundary's row)."""
        fl = self.flow
        u = self._node_controls(y, jc.time)
        first = 2 * fl.singular_order(jc.index) - jc.rows
        vals = fl.singular(jc.index, "junction", y, u)[first:first + jc.rows]
        grads = fl.singular(jc.index, "junction_grad", y, u)[first:first + jc.rows]
        return np.asarray(vals, float), np.asarray(grads, float)

    def _rows_switch(self, jc: Junction, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fl = self.flow
        e = fl.control_events(jc.index)[0]
        return fl.events(y)[e:e + 1], fl.event_gradient(y)[e:e + 1]

    @property
    def size(self) -> int:
        return len(self.row_kinds)

    @property
    def plan(self) -> list[dict[str, Any]]:
        """The arc sequence as JSON items (`parse_constrained` reads them back)."""
        out: list[dict[str, Any]] = []
        for a in self.arcs:
            if a.touch is not None:
                out.append({"touch": a.touch})
            item: dict[str, Any] = dict(zip(self.names, a.kinds))
            if a.boundary is not None:
                item["boundary"] = a.boundary
            if a.nodes != 1:
                item["nodes"] = a.nodes
            out.append(item)
        return out

    def labels(self) -> list[str]:
        """One word per arc and touch point: free arcs by their controls' kinds, "boundary(g)",
        "touch(g)" (the constrained structure's signature)."""
        cons = self.problem.path_constraints
        out = []
        for a in self.arcs:
            if a.touch is not None:
                out.append(f"touch({cons[a.touch].text})")
            out.append(f"boundary({cons[a.boundary].text})" if a.boundary is not None
                       else "free(" + ",".join(a.kinds) + ")")
        return out

    @property
    def counts(self) -> dict:
        """Equations, unknowns and where they come from."""
        return {"equations": self.size, "unknowns": self.unknowns, "arcs": self.K, "segments": self.S,
                "junctions": [jc.label(self.problem) for jc in self.junctions],
                "junction_equations": sum(jc.rows for jc in self.junctions), "jump_unknowns": self.layout.jumps,
                "arc_times": self.layout.times}

    # -- unknowns ------------------------------------------------------------------------------
    def jumps(self, z: np.ndarray) -> np.ndarray:
        return np.asarray(z, float)[self.layout.jump_slice()]

    def vector(self, y0: np.ndarray, times: Sequence[float], nu: Sequence[float] | None = None,
               node_values: Sequence[np.ndarray] = (), jumps: Sequence[float] | None = None) -> np.ndarray:
        """z from y(0), the arc end times t_1..t_K (t_K dropped for a fixed t_f), nu, node values
        and the jump multipliers (zeros by default)."""
        t = np.asarray(times, float)[: self.layout.times]
        parts = [self.assembly.initial_unknowns(y0), t,
                 np.zeros(self.layout.multipliers) if nu is None else np.asarray(nu, float)]
        parts += [np.asarray(v, float) for v in node_values]
        parts.append(np.zeros(self.layout.jumps) if jumps is None else np.asarray(jumps, float))
        z = np.concatenate([np.ravel(p) for p in parts])
        if z.size != self.unknowns:
            raise InputError(f"constrained-arc unknowns: {z.size} given, {self.unknowns} needed "
                             f"({self.S - 1} node values, {self.layout.jumps} jumps)")
        return z

    def segments(self, z: np.ndarray) -> list[Segment]:
        """The segments with their start values after the junctions' jumps (``y_before``: before)."""
        z = np.asarray(z, float)
        starts = [self.initial_point(z)] + self.node_values(z)
        out = []
        for g, ((a, b), y) in enumerate(zip(self.segment_times(self.times(z)), starts)):
            pc = self._pieces[g]
            y_before = None
            if pc.jump is not None:
                js = self.layout.jump_slice(pc.jump.start, pc.jump.count)
                y_before, y = y, pc.jump.function(y, z[js])[0]
            seg = Segment(float(a), float(b), y, self.modes[self.segments_of[g][0]])
            seg.y_before = y_before
            out.append(seg)
        return out

    def guess_from_states(self, costate0: Sequence[float], times: Sequence[float],
                          states_at: Callable[[np.ndarray], np.ndarray], state0: Sequence[float] | None = None,
                          nu: Sequence[float] | None = None, jumps: Sequence[float] | None = None) -> np.ndarray:
        """Unknowns from (lambda(0), arc end times) and ``states_at(times) -> rows of y`` (a
        transcription's interpolant, the value before a junction's jump)."""
        fl = self.flow
        times = np.asarray(times, float)
        if not self.tf_free:
            times = np.append(times[: self.K - 1], float(fl.tf_fixed))
        starts = np.array([a for a, _ in self.segment_times(times)[1:]])
        Y = states_at(starts) if len(starts) else np.empty((0, self.ny))
        x0 = np.where(np.isnan(fl.x0), 0.0, fl.x0) if state0 is None else np.asarray(state0, float)
        return self.vector(np.concatenate([x0, np.asarray(costate0, float)]), times, nu, list(Y), jumps)

    # -- the record and the sign checks --------------------------------------------------------
    def record(self, z: np.ndarray, samples: int = 201, tol: float = 1e-9) -> dict[str, Any]:
        """The arcs, the junctions with their jump multipliers pi (lambda(t+) = lambda(t-) +
        sum_k pi_k grad g^(k)), and the sign checks of direct adjoining along the result
        (`pmp_shoot.problem.boundary.multiplier_series`): mu >= 0 on every boundary arc of a state
        constraint, the jumps nu >= 0 at its entry and exit and at touch points, nu >= 0 on a
        mixed constraint's arc; the boundary control within the control bounds.  ``tol``
        relative to the largest |multiplier|."""
        fl = self.flow
        z = np.asarray(z, float)
        b = np.concatenate([[0.0], self.times(z)])
        cons = self.problem.path_constraints
        arcs = []
        for k, a in enumerate(self.arcs):
            rec: dict[str, Any] = {"t0": float(b[k]), "t1": float(b[k + 1]),
                                   "kind": "boundary" if a.boundary is not None else "free",
                                   "controls": dict(zip(self.names, a.kinds))}
            if a.boundary is not None:
                rec["constraint"] = cons[a.boundary].text
                rec["controls"][self.names[fl.boundary_arc(a.boundary).control]] = "boundary"
            arcs.append(rec)
        pis = self.jumps(z)
        res = self(z)[-sum(jc.rows for jc in self.junctions):] if self.junctions else np.empty(0)
        junctions, row = [], 0
        checks: list[dict[str, Any]] = []
        for jc in self.junctions:
            rec = {"t": float(b[jc.time]), "kind": jc.kind, "label": jc.label(self.problem),
                   "residuals": [float(v) for v in res[row:row + jc.rows]]}
            row += jc.rows
            if jc.jumps:
                s = self._jump_start[jc.time]
                rec["jump_multipliers"] = [float(v) for v in pis[s:s + jc.jumps]]
                if jc.kind == "touch":
                    checks.append({"check": f"touch point of {cons[jc.index].text} at t = {b[jc.time]:.10g}: "
                                            "jump pi >= 0", "value": float(pis[s]), "ok": bool(pis[s] >= -tol)})
            junctions.append(rec)
        segs = self.segments(z)
        direct_ok = True
        for k, a in enumerate(self.arcs):
            i = self._singular_in(a)
            if a.boundary is None and i is not None:
                checks += self._singular_checks(segs, k, i, float(b[k]), float(b[k + 1]), samples, tol)
            if a.boundary is None:
                continue
            arc = fl.boundary_arc(a.boundary)
            where = f"boundary arc of {arc.constraint.text} on [{b[k]:.10g}, {b[k + 1]:.10g}]"
            first = int(self.first_segment[k])
            S = self._arc_samples(segs[first:first + a.nodes], a.boundary, samples)
            series = self._series(a.boundary)
            if series is None:
                direct_ok = False
                checks.append({"check": f"{where}: its multipliers depend on other controls: signs not derived",
                               "value": float("nan"), "ok": True})
                continue
            E = np.array([series(y, u)[0] for y, u in zip(S["y"], S["u"])])      # eta^(m) per sample
            eta = E[:, 0]
            scale = max(1.0, float(np.max(np.abs(E))))
            if arc.constraint.kind == "mixed":
                checks.append({"check": f"{where}: nu >= 0", "value": float(eta.min()),
                               "ok": bool(eta.min() >= -tol * scale)})
            else:
                q = arc.order
                mu = (-1) ** q * E[:, q]
                c0 = (-1) ** q * E[:, q - 1]          # c_0 = (-1)^q eta^(q-1)
                checks.append({"check": f"{where}: mu >= 0", "value": float(mu.min()),
                               "ok": bool(mu.min() >= -tol * scale)})
                entry = next((jc for jc in self.junctions if jc.kind == "entry" and jc.time == k), None)
                if entry is not None:
                    nu_in = float(pis[self._jump_start[k]] + c0[0])
                    checks.append({"check": f"{where}: entry jump nu = {nu_in:.10g} >= 0", "value": nu_in,
                                   "ok": bool(nu_in >= -tol * scale)})
                    junctions[self.junctions.index(entry)]["direct_jump"] = nu_in
                exit_ = next((jc for jc in self.junctions if jc.kind == "exit" and jc.time == k + 1), None)
                if exit_ is not None:
                    nu_out = float(-c0[-1])
                    checks.append({"check": f"{where}: exit jump nu = {nu_out:.10g} >= 0", "value": nu_out,
                                   "ok": bool(nu_out >= -tol * scale)})
                    junctions[self.junctions.index(exit_)]["direct_jump"] = nu_out
                arcs[k]["mu_range"] = [float(mu.min()), float(mu.max())]
            ub = S["u"][:, arc.control]
            lo, hi = float(fl.lo[arc.control]), float(fl.hi[arc.control])
            if not (np.isfinite(lo) or np.isfinite(hi)):
                continue
            excess = float(max(np.max(ub - hi), np.max(lo - ub)))
            ok = bool(excess <= tol * max(1.0, *(abs(v) for v in (lo, hi) if np.isfinite(v))))
            checks.append({"check": f"{where}: the boundary control {self.names[arc.control]} within "
                                    f"[{lo:g}, {hi:g}]", "value": excess, "ok": ok})
        return {"convention": CONVENTION, "arcs": arcs, "junctions": junctions, "checks": checks,
                "signs_ok": bool(all(c["ok"] for c in checks)), "direct_signs_checked": direct_ok,
                "counts": self.counts}

    def _singular_checks(self, segs: Sequence[Segment], k: int, i: int, t0: float, t1: float, samples: int,
                         tol: float) -> list[dict[str, Any]]:
        """On a singular arc of u_i: u_sing within the bounds, the generalized Legendre-Clebsch
        condition (-1)^q d phi^(2q)/du <= 0, and the junction functions 0 along it."""
        fl = self.flow
        first = int(self.first_segment[k])
        U, G, J = [], [], []
        for sg in segs[first:first + self.arcs[k].nodes]:
            te = np.linspace(0.0, sg.t1 - sg.t0, samples)
            r = fl(sg.y0, 0.0, sg.t1 - sg.t0, t_eval=te, sigma0=sg.arc.sigma0, mode=sg.arc.mode, detect=sg.arc.detect)
            if not r.converged:
                raise ShootingError(f"the singular arc on [{t0:.6g}, {t1:.6g}] cannot be integrated: {r.reason}")
            gr = fl.grid(r.y_eval, r.branches_at(te), sg.arc.mode)
            for y, u in zip(r.y_eval, gr["u"]):
                U.append(u[i])
                G.append(fl.singular(i, "glc", y, u))
                J.append(np.max(np.abs(fl.singular(i, "junction", y, u))))
        U, G = np.array(U), np.array(G)
        lo, hi = float(fl.lo[i]), float(fl.hi[i])
        where = f"singular arc of {self.names[i]} on [{t0:.10g}, {t1:.10g}]"
        excess = float(max(np.max(U - hi), np.max(lo - U)))
        scale = max(1.0, float(np.max(np.abs(G))))
        return [{"check": f"{where}: u_sing within [{lo:g}, {hi:g}]", "value": excess,
                 "ok": bool(excess <= tol * max(1.0, abs(lo), abs(hi)))},
                {"check": f"{where}: generalized Legendre-Clebsch (-1)^q B <= 0", "value": float(G.max()),
                 "ok": bool(G.max() <= tol * scale)},
                {"check": f"{where}: junction functions phi^(k) = 0 along it", "value": float(max(J)),
                 "ok": bool(max(J) <= 1e-6 * max(1.0, scale))}]

    def _arc_samples(self, segs: Sequence[Segment], boundary: int, samples: int) -> dict[str, np.ndarray]:
        """y and u at ``samples`` times of each segment of a boundary arc (its flow)."""
        cf = self.flow.boundary_flow(boundary)
        Ys, Us = [], []
        for sg in segs:
            te = np.linspace(0.0, sg.t1 - sg.t0, samples)
            r = cf(sg.y0, 0.0, sg.t1 - sg.t0, t_eval=te, sigma0=sg.arc.sigma0, mode=sg.arc.mode, detect=sg.arc.detect)
            if not r.converged:
                raise ShootingError(f"the boundary arc of {self.problem.path_constraints[boundary].text} cannot be "
                                    f"integrated: {r.reason}")
            Ys.append(r.y_eval)
            Us.append(cf.grid(r.y_eval, r.branches_at(te), sg.arc.mode)["u"])
        return {"y": np.vstack(Ys), "u": np.vstack(Us)}

    def _series(self, boundary: int) -> _Functions | None:
        """eta, ..., eta^(q) of a boundary arc as functions of (y, u) (`multiplier_series`)."""
        if boundary not in self._series_cache:
            ex = multiplier_series(self.flow.boundary_arc(boundary))
            self._series_cache[boundary] = None if ex is None else _Functions(list(ex), self.flow)
        return self._series_cache[boundary]
