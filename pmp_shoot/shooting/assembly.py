"""The one multiple-shooting assembly: residual and exact Jacobian of a piecewise flow.

Every shooting formulation of pmp_shoot (plain, multiple, switching-time, regularized,
bang-singular) is a list of **pieces** integrated one after the other on [0, t_f]:

- a piece runs the flow in one configuration (`ArcMode`: control modes, branch signs, which
  controls' events are located) for a duration that is linear in the **time unknowns** tau
  (t_f, switching or junction times): ``duration = offset + coeffs . tau``;
- a piece starts either at a **node** (its state-costate vector is an unknown, tied to the end of
  the previous piece by a continuity row) or continues the previous piece (a chain, no node);
  the first piece starts at y(0), built from the initial unknowns (lambda_i(0) where x_i(0) is
  fixed, x_i(0) where it is free, lambda_i(0) = 0 then);
- at the end of a piece, **conditions** may be imposed (a switching function vanishing at a
  switching time, junction conditions of a singular arc): rows g(y) = 0;
- at the end of the last piece the **terminal conditions** (fixed values, transversality with the
  multipliers nu, the terminal manifold) and, for a free t_f, **H(y(0)) = 0**.

Unknowns z = (initial n, tau T, nu r, node values ny each); equations in the order: for each
piece its end conditions, then the continuity rows if a node follows, and at the end the
terminal rows and the H row.  The Jacobian is exact: the flow's variational equations (with the
saltation jumps at events) give d y_end / d y_start; a duration's derivative is F(y_end) (the
problem is autonomous), carried along a chain as extra columns of the variation matrix.
With ``sparse`` the Jacobian is assembled as a scipy.sparse CSR matrix (block-sparse: the
systems of many-node multiple shooting, e.g. the regularized problems at small eps).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse

from ..errors import ShootingError
from ..flow.flow import FlowResult, HamiltonianFlow
from ..problem.codegen import MODE_SINGULAR


@dataclass(frozen=True)
class ArcMode:
    """How the flow runs on a piece: modes per control, initial branch signs per event (None:
    from the state), event location per control (None: all)."""

    mode: tuple[int, ...] | None = None
    sigma0: tuple[int, ...] | None = None
    detect: tuple[bool, ...] | None = None
    #: the path constraint whose boundary arc the piece runs on (its closed-loop flow,
    #: `HamiltonianFlow.for_arc`); None: the problem's own flow
    boundary: int | None = None


#: a condition at the end of a piece: (y, arc mode before, arc mode after) -> (values, gradients)
ConditionFn = Callable[[np.ndarray, ArcMode, ArcMode | None], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Condition:
    """Rows g(y(t)) = 0 at the end of a piece (labels one per row)."""

    function: ConditionFn
    labels: tuple[str, ...]


#: a jump at the start of a piece: (node value, multipliers) -> (y, dy/dnode, dy/dmultipliers)
JumpFn = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Jump:
    """y(t+) = function(y(t-), pi) at the start of a piece that starts at a node: the costate jump
    at a junction, ``pi`` the unknowns ``columns`` of the jump block (`Layout.jump_slice`)."""

    function: JumpFn
    start: int
    count: int


@dataclass
class Piece:
    """One integration of the flow (see the module docstring)."""

    arc: ArcMode
    coeffs: np.ndarray                 # duration = offset + coeffs . tau
    offset: float = 0.0
    node: int | None = None            # index of the node unknown starting it (None: chained)
    conditions: tuple[Condition, ...] = ()
    jump: Jump | None = None           # applied to the node value (a piece with a node only)


@dataclass(frozen=True)
class Layout:
    """Sizes of the unknown blocks: initial (n), times (T), multipliers (r), nodes (K of ny), then
    the junctions' jump multipliers (J)."""

    n: int
    times: int
    multipliers: int
    nodes: int
    ny: int
    jumps: int = 0

    @property
    def size(self) -> int:
        return self.n + self.times + self.multipliers + self.nodes * self.ny + self.jumps

    def jump_slice(self, start: int = 0, count: int | None = None) -> slice:
        """Columns of the jump multipliers start .. start + count (all by default)."""
        c = self.n + self.times + self.multipliers + self.nodes * self.ny + start
        return slice(c, c + (self.jumps - start if count is None else count))

    @property
    def times_slice(self) -> slice:
        return slice(self.n, self.n + self.times)

    @property
    def nu_slice(self) -> slice:
        return slice(self.n + self.times, self.n + self.times + self.multipliers)

    def node_slice(self, k: int) -> slice:
        """Columns of node k (k = 1..nodes)."""
        c = self.n + self.times + self.multipliers + (k - 1) * self.ny
        return slice(c, c + self.ny)


@dataclass
class Evaluation:
    """The residual, its Jacobian (or None), and the flow's results per piece."""

    residual: np.ndarray
    jacobian: np.ndarray | None
    results: list[FlowResult] = field(default_factory=list)
    starts: list[np.ndarray] = field(default_factory=list)
    durations: list[float] = field(default_factory=list)


class Assembly:
    """Residual and Jacobian of a list of pieces for the flow of a problem (module docstring)."""

    def __init__(self, flow: HamiltonianFlow, layout: Layout) -> None:
        self.flow = flow
        self.layout = layout
        n = flow.n
        pr = flow.problem
        self.free0 = np.array(pr.initial_free, dtype=bool)
        # y0 = base + E z_init: the initial unknown i is x_i(0) where free, lambda_i(0) where fixed
        self.E = np.zeros((2 * n, n))
        for i in range(n):
            self.E[i if self.free0[i] else n + i, i] = 1.0
        self.tf_free = bool(pr.tf_free)
        # the same map as positions: y0 = base, then y0[slots] = z_init (no matrix product per call)
        self._slots = np.array([i if self.free0[i] else n + i for i in range(n)], dtype=np.intp)
        self._base = np.concatenate([np.where(self.free0, 0.0, flow.x0), np.zeros(n)])

    # -- y(0) --------------------------------------------------------------------------------
    def initial_point(self, z_init: np.ndarray) -> np.ndarray:
        """y(0) = (x(0), lambda(0)) from the initial unknowns."""
        y0 = self._base.copy()
        y0[self._slots] = np.asarray(z_init, float)
        return y0

    def initial_unknowns(self, y0: np.ndarray) -> np.ndarray:
        """The initial unknowns of a given y(0)."""
        return self.E.T @ np.asarray(y0, float)

    # -- the system --------------------------------------------------------------------------
    def rows(self, pieces: Sequence[Piece]) -> int:
        fl, L = self.flow, self.layout
        nrows = sum(sum(len(c.labels) for c in pc.conditions) for pc in pieces)
        nrows += L.nodes * L.ny + len(fl.terminal_kinds) + (1 if self.tf_free else 0)
        return nrows

    def evaluate(self, z: np.ndarray, pieces: Sequence[Piece], jacobian: bool = True,
                 keep: bool = False, sparse: bool = False) -> Evaluation:
        """S(z) (and dS/dz, a CSR matrix with ``sparse``) for ``pieces``; ShootingError where
        the flow fails."""
        fl, L = self.flow, self.layout
        n, ny = fl.n, fl.ny
        z = np.asarray(z, float)
        if z.shape != (L.size,) or not np.isfinite(z).all():
            raise ShootingError(f"unknowns must be {L.size} finite numbers, got shape {z.shape}")
        tau = z[L.times_slice]
        nu = z[L.nu_slice]
        nrows = self.rows(pieces)
        res = np.empty(nrows)
        J = None if not jacobian else (scipy.sparse.lil_matrix((nrows, L.size)) if sparse
                                       else np.zeros((nrows, L.size)))
        ev = Evaluation(res, J)
        row = 0
        y = y_start = self.initial_point(z[:n])
        cols = slice(0, n)                       # the local columns of the current chain
        phi = self.E if jacobian else None       # d y / d (local columns)
        Ytau = np.zeros((ny, L.times)) if jacobian else None   # d y / d tau
        tau_live = False
        node_seen = 0
        for k, pc in enumerate(pieces):
            if pc.node is not None:
                node_seen += 1
                if pc.node != node_seen:
                    raise ShootingError(f"piece {k + 1} starts node {pc.node}, expected {node_seen}")
                sl = L.node_slice(pc.node)
                y = z[sl].copy()
                cols = sl
                if pc.jump is not None:
                    js = L.jump_slice(pc.jump.start, pc.jump.count)
                    y, dy_node, dy_pi = pc.jump.function(y, z[js])
                    cols = np.r_[np.arange(sl.start, sl.stop), np.arange(js.start, js.stop)]
                if jacobian:
                    phi = np.eye(ny) if pc.jump is None else np.hstack([dy_node, dy_pi])
                    Ytau = np.zeros((ny, L.times))
                    tau_live = False
            duration = float(pc.offset + (pc.coeffs @ tau if L.times else 0.0))
            if not duration >= 0.0:
                raise ShootingError(f"piece {k + 1} has a negative duration ({duration:.3g})")
            a = pc.arc
            pf = fl.for_arc(a.boundary)
            if jacobian:
                nl = phi.shape[1]
                phi0 = np.hstack([phi, Ytau]) if tau_live else phi
                r = pf(y, 0.0, duration, jacobian=phi0, sigma0=a.sigma0, mode=a.mode, detect=a.detect)
            else:
                r = pf(y, 0.0, duration, sigma0=a.sigma0, mode=a.mode, detect=a.detect)
            if not r.converged:
                raise ShootingError(f"integration of piece {k + 1}/{len(pieces)} failed: {r.reason}")
            if k == 0:
                first_sigma = r.sigma_start
            if keep:
                ev.results.append(r)
                ev.starts.append(y)
                ev.durations.append(duration)
            y = r.y
            if jacobian:
                phi = r.jacobian[:, :nl]
                Ytau = r.jacobian[:, nl:] if tau_live else np.zeros((ny, L.times))
                if L.times and pc.coeffs.any():
                    F_end = pf.field(y, sigma=r.sigma_end, mode=a.mode)
                    Ytau = Ytau + np.outer(F_end, pc.coeffs)
                    tau_live = True
            nxt = pieces[k + 1] if k + 1 < len(pieces) else None
            for cond in pc.conditions:
                g, G = cond.function(y, a, nxt.arc if nxt is not None else None)
                m = len(g)
                res[row:row + m] = g
                if jacobian:
                    J[row:row + m, cols] = G @ phi
                    if L.times:
                        J[row:row + m, L.times_slice] += G @ Ytau
                row += m
            if nxt is not None and nxt.node is not None:
                sl = L.node_slice(nxt.node)
                res[row:row + ny] = y - z[sl]
                if jacobian:
                    J[row:row + ny, cols] = phi
                    if L.times:
                        J[row:row + ny, L.times_slice] += Ytau
                    J[row:row + ny, sl] -= np.eye(ny)
                row += ny
        # terminal conditions and H = 0
        g, gy, gn = fl.terminal(y, nu, gradients=jacobian)
        m = len(g)
        res[row:row + m] = g
        if jacobian:
            J[row:row + m, cols] = gy @ phi
            if L.times:
                J[row:row + m, L.times_slice] += gy @ Ytau
            if L.multipliers:
                J[row:row + m, L.nu_slice] = gn
        row += m
        if self.tf_free:
            y0 = y_start
            a = pieces[0].arc
            pt = fl.for_arc(a.boundary).point(y0, sigma=first_sigma, mode=a.mode)
            res[row] = pt["H"]
            if jacobian:
                f = pt["f"]
                grad = np.concatenate([-f[n:], f[:n]])     # dH/dy at the maximizing u
                # a singular control is not the maximizer off the arc: + phi_i du_i_sing/dy
                if a.mode is not None:
                    for i in np.flatnonzero(np.asarray(a.mode, int) == MODE_SINGULAR):
                        grad = grad + pt["phi"][i] * fl.singular(int(i), "control_grad", y0, pt["u"])
                J[row, :n] = grad[self._slots]             # = grad @ E
            row += 1
        if row != nrows:
            raise ShootingError(f"internal: {row} rows filled of {nrows}")
        if sparse and J is not None:
            ev.jacobian = J.tocsr()
        return ev
