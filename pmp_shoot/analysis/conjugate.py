"""Conjugate and focal times from the Jacobi fields: the second-order test of smooth extremals.

An extremal with smooth controls (H strictly concave in them) is a strict local minimum when the
strengthened Legendre condition d2H/du2 < 0 holds and there is no conjugate (focal) time in
(0, t_f]; it is not a local minimum when there is one in (0, t_f) (the Jacobi condition, e.g.
Bonnard, Caillau and Trelat, ESAIM COCV 13 (2007), for the normalized test of a free t_f; the
harmonic oscillator's t_c = pi is the classical example).

**Jacobi fields.**  The variations of the initial unknowns compatible with the initial
conditions -- delta lambda_i(0) where x_i(0) is fixed, delta x_i(0) where it is free (with
delta lambda_i(0) = 0 there) -- are carried by the flow's variational equations (saltation jumps
included at saturation and switching events): dy(t)/dy0 E on a grid, E the 2n x n matrix of
those directions (`pmp_shoot.shooting.assembly.Assembly.E`).

**The test matrix at t** is the Jacobian of the terminal conditions, as if the horizon ended at
t, with respect to the initial unknowns and the multipliers nu:

    M(t) = [ dR/dy(y(t), nu) Phi(t) E ,  dR/dnu ],

R the terminal conditions (`HamiltonianFlow.terminal`): a row delta x_i for a fixed final
component; for a free one the focal row delta lambda_i + sum_j (d2g/dx_i dx_j -
nu . d2psi/dx_i dx_j) delta x_j (- dpsi/dx_i . delta nu); a manifold row dpsi/dx delta x.  With
a fixed final state this is the state block d x(t) / d lambda(0) (conjugate times); with free
components the focal-point version (the second variation with the terminal form of g at t:
positive on (0, t] as long as M does not become singular).  **For a free t_f** the normalized
test: the columns are restricted to the directions tangent to the level set H = H(y0) (a basis
of ker(dH/dy0 E)), and the column dR/dy(y(t)) F(y(t)) -- the derivative in the final time --
is appended.

A conjugate time is where M(t) loses rank: det of M with unit columns and rows changes sign (located
by brentq, each evaluation integrating from the grid point before it), or its smallest singular
value dips to zero without a sign change (refined by a bounded minimization; an even
multiplicity).  Searched in (0, t_f].

**Limits.**  The verdict "local minimum" needs every control smooth (standard law, saturated
arcs allowed with strict complementarity, which is reported but assumed by the theory) or
regularized (H - eps psi strictly concave by construction), and the strengthened Legendre
condition; a conjugate time in (0, t_f) gives "not a local minimum".  Singular arcs (Legendre
degenerate: d2H/du2 = 0; the generalized Legendre-Clebsch coefficient is reported) and bang arcs
are outside this test: there the verdict is "undecided" and the Jacobi fields are a diagnostic.
For bang-singular extremals each singular piece is also tested on its own with its endpoints
fixed (``pieces``: conjugate times inside a piece mean the piece itself is not
optimal between its endpoints, provided its second variation is the classical one).  Bang-bang
extremals are tested by the arc problem (`pmp_shoot.analysis.ssc`), not here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from ..flow.flow import HamiltonianFlow
from ..problem.codegen import MODE_REGULARIZED, MODE_SINGULAR, MODE_STANDARD
from ..results import Result
from ..shooting.assembly import ArcMode, Assembly, Layout
from ..shooting.formulations import Segment
from ..solution.extremal import Extremal

VERDICTS = ("local minimum", "not a local minimum", "undecided")
#: |normalized det M| below this on both sides of a sign change is noise, and everywhere: degenerate
NOISE = 1e-14


def segments_of(flow: HamiltonianFlow, ext: Extremal) -> list[Segment]:
    """The segments of an Extremal for re-integration: its recorded segments (with control
    modes), else its multiple-shooting nodes, else one segment from (x(0), lambda(0))."""
    extra = ext.extra or {}
    y0 = np.concatenate([np.asarray(ext.state0 if ext.state0 else flow.x0, float), np.asarray(ext.costate0, float)])
    if extra.get("segments"):
        return [Segment(float(s["t0"]), float(s["t1"]), np.asarray(s["y0"], float),
                        ArcMode(mode=tuple(int(v) for v in s["mode"]) if s.get("mode") is not None else None))
                for s in extra["segments"]]
    fr, nodes = extra.get("node_fractions"), extra.get("node_values")
    tf = float(ext.tf)
    if fr and nodes and len(nodes) == len(fr) - 2:
        starts = [y0] + [np.asarray(v, float) for v in nodes]
        return [Segment(a * tf, b * tf, y) for a, b, y in zip(fr[:-1], fr[1:], starts)]
    return [Segment(0.0, tf, y0)]


def initial_directions(flow: HamiltonianFlow) -> np.ndarray:
    """E (2n x n): delta lambda_i(0) where x_i(0) is fixed, delta x_i(0) where it is free."""
    return Assembly(flow, Layout(n=flow.n, times=0, multipliers=0, nodes=0, ny=flow.ny)).E


@dataclass
class JacobiFields:
    """y(t) and dy(t)/dy0 . E0 on a grid, with the branch signs and the segment of each time."""

    t: np.ndarray
    y: np.ndarray            # K x 2n
    fields: np.ndarray       # K x 2n x k
    sigma: np.ndarray        # K x ne
    segment: np.ndarray      # K
    converged: bool
    reason: str


def jacobi_fields(flow: HamiltonianFlow, segments: Sequence[Segment], E0: np.ndarray, points: int = 400,
                  start: float | None = None) -> JacobiFields:
    """Integrate the segments from ``start`` (default t = 0; a later start begins at that
    segment's y0) with the initial variation E0 (2n x k), recording y and dy/dy0 E0 on a grid
    of about ``points`` times in (start, t_f] (segment ends included)."""
    t_begin = float(segments[0].t0) if start is None else float(start)
    tf = float(segments[-1].t1)
    T, Y, P, S, G = [], [], [], [], []
    phi = np.asarray(E0, float)
    ok, why = True, "ok"
    for k, sg in enumerate(segments):
        a, b = float(sg.t0), float(sg.t1)
        if b <= t_begin or b <= a:
            continue
        if a < t_begin:
            raise ValueError("a piece test starts at a segment boundary")
        m = max(2, int(math.ceil(points * (b - a) / max(tf - t_begin, 1e-300))))
        te = np.linspace(a, b, m + 1)[1:]
        arc = sg.arc
        r = flow(sg.y0, 0.0, b - a, jacobian=phi, sigma0=arc.sigma0, mode=arc.mode, detect=arc.detect,
                 t_eval=te - a, eval_jacobian=True)
        if not r.converged:
            ok, why = False, f"segment {k + 1}: {r.reason}"
            break
        T.append(te)
        Y.append(r.y_eval)
        P.append(r.jacobian_eval)
        S.append(r.branches_at(te - a))
        G.append(np.full(len(te), k))
        phi = r.jacobian
    if not T:
        z = np.empty(0)
        return JacobiFields(z, np.empty((0, flow.ny)), np.empty((0, flow.ny, phi.shape[1])),
                            np.empty((0, flow.ne), np.int64), z.astype(np.int64), ok, why)
    return JacobiFields(np.concatenate(T), np.vstack(Y), np.concatenate(P), np.vstack(S).astype(np.int64),
                        np.concatenate(G), ok, why)


@dataclass(kw_only=True)
class ConjugateReport(Result):
    """Conjugate (focal) times of an extremal and the verdict of the second-order test.

    ``converged``: the Jacobi fields were integrated over the whole horizon; ``reason``: one
    line with the verdict."""

    verdict: str
    conjugate_times: list[float]
    degenerate: bool                  # det M ~ 0 on the whole horizon: the test does not apply
    test: str                         # "conjugate" (fixed final state), "focal", and "normalized (free t_f)"
    tf: float
    legendre: dict
    grid: int
    min_singular_value: float         # smallest normalized singular value of M over [t_f/10, t_f] off saturated arcs
    singular_value_tf: float          # the same at t_f
    determinant: list[float] = field(default_factory=list)   # normalized det M on the grid (JSON: kept short)
    times: list[float] = field(default_factory=list)
    pieces: list[dict] = field(default_factory=list)
    limits: str = ""
    #: the arcs where a smooth control is saturated ([t0, t1]): the test restarts at the end of an
    #: initial one and disregards the zeros of det M inside them (the control's variations vanish
    #: there: its Riccati equation is linear, no conjugate time lies on a saturated arc)
    saturated_arcs: list[list[float]] = field(default_factory=list)
    on_saturated_arcs: list[float] = field(default_factory=list)   # the zeros of det M disregarded


def _columns(flow: HamiltonianFlow, E: np.ndarray, y0: np.ndarray, sigma0, mode, free_tf: bool) -> np.ndarray:
    """The initial directions of the test: E, restricted to the tangent of H = const for a free t_f."""
    if not free_tf:
        return E
    f = flow.point(y0, sigma=sigma0, mode=mode)["f"]
    n = flow.n
    grad = np.concatenate([-f[n:], f[:n]])
    B = scipy.linalg.null_space((grad @ E)[None, :])
    return E @ B


class _TestMatrix:
    """M(t) from y(t), the Jacobi fields and the branch (see the module docstring)."""

    def __init__(self, flow: HamiltonianFlow, nu: np.ndarray, free_tf: bool, rows: str = "terminal") -> None:
        self.flow, self.nu, self.free_tf, self.rows = flow, nu, free_tf, rows

    def __call__(self, y: np.ndarray, J: np.ndarray, sigma: np.ndarray, mode) -> tuple[float, float]:
        """(normalized det, normalized smallest singular value) of M at one time."""
        fl = self.flow
        if self.rows == "state":
            cols = [J[:fl.n]]
            norms = [np.linalg.norm(J, axis=0)]
        else:
            _, gy, gn = fl.terminal(y, self.nu)
            cols = [gy @ J, gn]
            norms = [np.linalg.norm(J, axis=0), np.linalg.norm(gn, axis=0)]
            if self.free_tf:
                F = fl.point(y, sigma=sigma, mode=mode)["f"]
                cols.append((gy @ F)[:, None])
                norms.append(np.array([np.linalg.norm(F)]))
        M = np.hstack(cols)
        full = np.concatenate(norms)
        # columns, then rows, scaled to unit norm (the sign of det and the rank do not change); a
        # column below 1e-14 of its Jacobi field's norm counts as zero
        Mn = M / np.maximum(np.linalg.norm(M, axis=0), np.where(full > 0, 1e-14 * full, 1e-300))
        Mn = Mn / np.maximum(np.linalg.norm(Mn, axis=1), 1e-14)[:, None]
        if Mn.shape[0] != Mn.shape[1]:
            raise ValueError(f"test matrix is {Mn.shape[0]}x{Mn.shape[1]}, not square")
        s = scipy.linalg.svdvals(Mn)
        return float(np.linalg.det(Mn)), float(s[-1]) if s.size else 1.0


def _locate(flow, fields: JacobiFields, segments, mat: _TestMatrix, values: np.ndarray, smin: np.ndarray,
            t_lo: float, tol: float) -> list[float]:
    """Zeros of det M (sign changes, brentq) and touching zeros of sigma_min (minimization)."""
    t = fields.t

    def at(i: int, tt: float, what: int) -> float:
        """det (what = 0) or sigma_min (1) at time tt, integrating from grid point i."""
        k = int(fields.segment[i + 1])
        sg = segments[k]
        if fields.segment[i] != k:      # the grid point before tt is in the previous segment
            y, J, ta = sg.y0, fields.fields[i], float(sg.t0)
            sigma = sg.arc.sigma0
        else:
            y, J, ta, sigma = fields.y[i], fields.fields[i], t[i], fields.sigma[i]
        if tt <= ta:
            return mat(y, J, np.asarray(sigma if sigma is not None else fields.sigma[i]), sg.arc.mode)[what]
        r = flow(y, 0.0, tt - ta, jacobian=J, sigma0=sigma, mode=sg.arc.mode, detect=sg.arc.detect)
        return mat(r.y, r.jacobian, r.sigma_end, sg.arc.mode)[what]

    roots: list[float] = []
    for i in range(len(t) - 1):
        if t[i + 1] <= t_lo or max(abs(values[i]), abs(values[i + 1])) < NOISE:
            continue
        if values[i] == 0.0:
            roots.append(float(t[i]))
        elif values[i] * values[i + 1] < 0:
            fa, fb = at(i, float(t[i]), 0), at(i, float(t[i + 1]), 0)
            if fa * fb < 0:
                roots.append(float(scipy.optimize.brentq(lambda s, i=i: at(i, s, 0), t[i], t[i + 1], xtol=1e-14,
                                                         rtol=1e-15, maxiter=200)))
            elif fa == 0.0 or fb == 0.0:
                roots.append(float(t[i] if fa == 0.0 else t[i + 1]))
    if values.size and values[-1] == 0.0:
        roots.append(float(t[-1]))
    # touching zeros: interior local minima of sigma_min not next to a sign change
    for i in range(1, len(t) - 1):
        if not (smin[i] <= smin[i - 1] and smin[i] <= smin[i + 1] and smin[i] < 1e-2) or t[i - 1] <= t_lo:
            continue
        if any(t[i - 1] <= r <= t[i + 1] for r in roots):
            continue
        res = scipy.optimize.minimize_scalar(lambda s, i=i: at(i - 1, s, 1), bounds=(t[i - 1], t[i + 1]),
                                             method="bounded", options={"xatol": 1e-12})
        if res.fun < tol:
            roots.append(float(res.x))
    return sorted(roots)


def _saturated(flow: HamiltonianFlow, fields: JacobiFields, segments: Sequence[Segment]) -> np.ndarray:
    """Per grid point: is some smooth control, in its standard law, at one of its bounds?"""
    out = np.zeros(len(fields.t), dtype=bool)
    smooth = [i for i, kind in enumerate(flow.law_kinds) if kind == "smooth"]
    if not smooth or not len(fields.t):
        return out
    for k in np.unique(fields.segment):
        rows = np.flatnonzero(fields.segment == k)
        mode = segments[int(k)].arc.mode
        mode = [MODE_STANDARD] * flow.m if mode is None else list(mode)
        u = flow.grid(fields.y[rows], fields.sigma[rows], mode)["u"]
        for i in smooth:
            if mode[i] == MODE_STANDARD:
                out[rows] |= (u[:, i] >= flow.hi[i]) | (u[:, i] <= flow.lo[i])
    return out


def _stretches(t: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    """The [t0, t1] stretches of the grid where ``mask`` holds."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if start is not None and (not m or i == len(mask) - 1):
            end = i if m else i - 1
            out.append([float(t[start]), float(t[end])])
            start = None
    return out


def legendre_condition(flow: HamiltonianFlow, fields: JacobiFields, segments: Sequence[Segment]) -> dict:
    """The strengthened Legendre condition, per control: smooth controls d2H/du2 (its largest
    eigenvalue, < 0 required; y-free by the derivation, compiled as ``smooth_hessian``), with
    the saturated samples and their smallest |dH/du| (strict complementarity); regularized controls (strictly concave by
    construction); singular controls the generalized Legendre-Clebsch coefficient on the grid
    (< 0 required, strengthened form); bang controls: not applicable."""
    out: dict = {}
    smooth = tuple(flow.kernels.SMOOTH_CONTROLS)
    leg = flow.legendre(fields.y) if len(fields.y) else None
    if leg is not None:                     # d2H/du2 depends on y: its largest value along the extremal
        out["d2H_du2_max_eigenvalue"] = float(np.max(leg))
    elif smooth:
        hess = np.empty((len(smooth), len(smooth)))
        flow.kernels.smooth_hessian(flow.p, hess)
        out["d2H_du2_max_eigenvalue"] = float(np.linalg.eigvalsh(0.5 * (hess + hess.T)).max())
    modes = [np.asarray(segments[int(k)].arc.mode if segments[int(k)].arc.mode is not None
                        else [MODE_STANDARD] * flow.m) for k in fields.segment]
    controls = {}
    for i, (name, kind) in enumerate(zip(flow.problem.control_names, flow.law_kinds)):
        md = np.array([m[i] for m in modes]) if modes else np.empty(0, int)
        entry: dict = {}
        if np.any(md == MODE_SINGULAR):
            rows = np.flatnonzero(md == MODE_SINGULAR)
            glc = []
            for r in rows:
                pt = flow.point(fields.y[r], sigma=fields.sigma[r], mode=modes[r])
                glc.append(flow.singular(i, "glc", fields.y[r], pt["u"]))
            entry["singular"] = {"samples": int(len(rows)), "glc_max": float(np.max(glc))}
        if np.any(md == MODE_REGULARIZED):
            entry["regularized"] = {"samples": int(np.count_nonzero(md == MODE_REGULARIZED)),
                                    "concave": "by construction (H - eps psi, psi strictly convex)"}
        std = np.flatnonzero(md == MODE_STANDARD)
        if kind == "smooth" and std.size:
            g = flow.grid(fields.y[std], fields.sigma[std], [MODE_STANDARD] * flow.m)
            u, phi = g["u"][:, i], g["phi"][:, i]
            sat = (u >= flow.hi[i]) | (u <= flow.lo[i])
            entry["smooth"] = {"samples": int(std.size), "saturated_samples": int(np.count_nonzero(sat)),
                               "min_abs_dH_du_saturated": float(np.min(np.abs(phi[sat]))) if sat.any() else None}
        if kind == "bang" and std.size:
            entry["bang"] = {"samples": int(std.size)}
        controls[name] = entry
    out["controls"] = controls
    return out


def conjugate_points(flow: HamiltonianFlow, segments: Sequence[Segment], nu: Sequence[float] | None = None, *,
                     points: int = 400, tol: float = 1e-8) -> ConjugateReport:
    """Conjugate (focal) times in (0, t_f] and the verdict (see the module docstring).

    ``nu``: the terminal manifold's multipliers (from the Extremal's ``extra["multipliers"]``);
    ``points``: grid size of the sign search; ``tol``: a touching zero counts when the refined
    smallest normalized singular value is below it."""
    pr = flow.problem
    nu = np.zeros(flow.nnu) if nu is None else np.asarray(nu, float)
    seg0 = segments[0]
    E = initial_directions(flow)
    free_tf = bool(pr.tf_free)
    y0 = np.asarray(seg0.y0, float)
    C = _columns(flow, E, y0, seg0.arc.sigma0, seg0.arc.mode, free_tf)
    fields = jacobi_fields(flow, segments, C, points)
    tf = float(segments[-1].t1)
    test = "conjugate" if not any(pr.final_free) and not pr.terminal_manifold else "focal"
    if free_tf:
        test += ", normalized (free t_f)"
    mat = _TestMatrix(flow, nu, free_tf)
    vals = np.empty(len(fields.t))
    smin = np.empty(len(fields.t))
    for k in range(len(fields.t)):
        mode = segments[int(fields.segment[k])].arc.mode
        vals[k], smin[k] = mat(fields.y[k], fields.fields[k], fields.sigma[k], mode)
    late = fields.t >= float(seg0.t0) + 0.1 * (tf - float(seg0.t0))
    sat = _saturated(flow, fields, segments)
    arcs = _stretches(fields.t, sat)
    # an initial saturated arc: the fields' state part stays 0 on it (det M = 0): restart at its end
    t_lo = arcs[0][1] if arcs and arcs[0][0] <= float(fields.t[0]) else float(seg0.t0)
    tested = late & ~sat & (fields.t > t_lo)
    degenerate = bool(tested.any() and np.max(np.abs(vals[tested])) < NOISE) or not tested.any() and bool(arcs)
    roots = (_locate(flow, fields, segments, mat, vals, smin, t_lo, tol)
             if fields.converged and not degenerate else [])
    ignored = [r for r in roots if any(a <= r <= b for a, b in arcs)]
    roots = [r for r in roots if r not in ignored]
    leg = legendre_condition(flow, fields, segments)
    pieces = piece_tests(flow, segments, points=points, tol=tol)
    kinds = _kinds(flow, segments)
    interior = [r for r in roots if r < tf * (1 - 1e-9)]
    if not fields.converged:
        verdict, why = "undecided", f"the Jacobi fields could not be integrated: {fields.reason}"
    elif degenerate:
        verdict, why = "undecided", ("the test matrix is singular on the whole horizon (a degenerate second variation)"
                                     if not arcs else "the test matrix is singular wherever the controls are not "
                                     "saturated (a degenerate second variation)")
    elif kinds - {"smooth", "regularized"}:
        verdict = "undecided"
        why = (f"the extremal has {' and '.join(sorted(kinds - {'smooth', 'regularized'}))} arcs: the Jacobi-field "
               "test is a diagnostic there" + (f" (first zero of det M at t = {roots[0]:.10g})" if roots else ""))
    elif leg.get("d2H_du2_max_eigenvalue", -1.0) >= 0:
        verdict, why = "undecided", "the strengthened Legendre condition fails (d2H/du2 not negative definite)"
    elif arcs and not _strictly_complementary(leg):
        verdict = "undecided"
        why = ("a saturated control has dH/du = 0 at its bound (strict complementarity fails): the test on "
               "saturated arcs does not apply")
    elif interior:
        verdict = "not a local minimum"
        why = f"conjugate time t_c = {interior[0]:.10g} in (0, t_f = {tf:.10g})"
    elif roots:
        verdict = "undecided"
        why = f"conjugate time at t_f = {roots[0]:.10g}: the second variation is only semi-definite"
    else:
        verdict = "local minimum"
        why = f"no conjugate time in (0, {tf:.10g}] and the strengthened Legendre condition holds"
        if arcs:
            why += (f" (saturated arcs {', '.join(f'[{a:.6g}, {b:.6g}]' for a, b in arcs)} with strict "
                    f"complementarity; the test restarted at t = {t_lo:.6g}"
                    + (f", {len(ignored)} zero(s) of det M on them disregarded" if ignored else "") + ")")
    step = max(1, len(vals) // 100)
    return ConjugateReport(converged=bool(fields.converged), reason=f"{verdict}: {why}", verdict=verdict,
                           conjugate_times=roots, degenerate=degenerate, test=test, tf=tf, legendre=leg,
                           grid=int(len(fields.t)),
                           min_singular_value=float(np.min(smin[tested])) if tested.any() else math.nan,
                           singular_value_tf=float(smin[-1]) if smin.size else math.nan,
                           determinant=[float(v) for v in vals[::step]],
                           times=[float(v) for v in fields.t[::step]], pieces=pieces,
                           saturated_arcs=arcs, on_saturated_arcs=ignored,
                           limits="sufficient for smooth (and regularized) controls with the strengthened Legendre "
                                  "condition and strict complementarity on saturated arcs; singular and bang arcs: "
                                  "diagnostic only")


#: strict complementarity on a saturated arc: |dH/du| at the bound at least this (relative to 1)
COMPLEMENTARITY_TOL = 1e-8


def _strictly_complementary(leg: dict) -> bool:
    """|dH/du| > 0 at every saturated sample of every smooth control (the smallest one reported)."""
    for entry in leg.get("controls", {}).values():
        smooth = entry.get("smooth") or {}
        m = smooth.get("min_abs_dH_du_saturated")
        if m is not None and not m > COMPLEMENTARITY_TOL:
            return False
    return True


def _kinds(flow: HamiltonianFlow, segments: Sequence[Segment]) -> set[str]:
    """The kinds of control laws in use: smooth, regularized, singular, or the law's own kind for
    the others (bang, l1, ball, a user's law)."""
    out = set()
    for sg in segments:
        mode = sg.arc.mode if sg.arc.mode is not None else [MODE_STANDARD] * flow.m
        for kind, md in zip(flow.law_kinds, mode):
            if md == MODE_SINGULAR:
                out.add("singular")
            elif md == MODE_REGULARIZED:
                out.add("regularized")
            else:
                out.add(kind)
    return out


def piece_tests(flow: HamiltonianFlow, segments: Sequence[Segment], *, points: int = 200, tol: float = 1e-8
                ) -> list[dict]:
    """For an extremal with bang controls: each singular piece (a segment in singular mode: an
    arc of a bang-singular structure) tested on its own with its endpoints fixed (Jacobi fields
    from (0, delta lambda) at the piece's start; rows delta x): the conjugate times inside it."""
    if "bang" not in flow.law_kinds:
        return []
    out = []
    n = flow.n
    E = np.zeros((flow.ny, n))
    E[n:] = np.eye(n)
    for k, sg in enumerate(segments):
        mode = sg.arc.mode
        if mode is None or MODE_SINGULAR not in mode:
            continue
        piece = [sg]
        fields = jacobi_fields(flow, piece, E, points)
        mat = _TestMatrix(flow, np.zeros(0), False, rows="state")
        vals = np.empty(len(fields.t))
        smin = np.empty(len(fields.t))
        for i in range(len(fields.t)):
            vals[i], smin[i] = mat(fields.y[i], fields.fields[i], fields.sigma[i], mode)
        late = fields.t >= float(sg.t0) + 0.1 * (float(sg.t1) - float(sg.t0))
        degenerate = bool(late.any() and np.max(np.abs(vals[late])) < NOISE)
        roots = (_locate(flow, fields, piece, mat, vals, smin, float(sg.t0), tol)
                 if fields.converged and not degenerate else [])
        out.append({"segment": k + 1, "t0": float(sg.t0), "t1": float(sg.t1),
                    "modes": [int(m) for m in mode], "converged": bool(fields.converged), "degenerate": degenerate,
                    "conjugate_times": [r for r in roots if r < float(sg.t1) * (1 - 1e-12)],
                    "min_singular_value": float(np.min(smin[1:])) if smin.size > 1 else math.nan})
    return out
