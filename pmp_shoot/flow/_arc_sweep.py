# ruff: noqa: F821
"""Template of the compiled arc sweep: the state and its first and second variations along a
sequence of bang arcs (the arc-duration problem of Kaya and Noakes; `pmp_shoot.analysis.arcs`).

Written after the integrator template into the one generated integrator module (it uses the
integrator's DOP853 coefficients and error norm); a bang-bang problem's generated ``arc_field``,
``arc_field_z``, ``arc_field_zz`` are reached through the descriptor ``ka``
(`pmp_shoot.flow._kernels.arc_descriptor`: the sizes NA -- the arc state: the states, and the
running cost when L is not constant -- and NPA, the parameters, then the kernels' addresses).

With v = (xi_1..xi_N, q_1..q_r) -- the arc durations and selected parameters q -- it integrates
w, S = dw/dv and T = d2w/dv2 by the variational and second-order variational equations along
each arc,

    S' = F_z Z,    T'_ij = F_w T_ij + F_zz[Z_i, Z_j],    Z = (S; dq/dv),  z = (w, q),

with the jumps at the end of arc k that come from d/dxi_k.
"""
from numba import njit as _njit


@_njit(cache=True, inline="always")
def _arc_field(ka, z, s, p, out):
    _k.c_arc_field(ka[_S_ARC_FIELD], (_k.ptr(z), _k.ptr(s), _k.ptr(p), _k.ptr(out)))


@_njit(cache=True, inline="always")
def _arc_field_z(ka, z, s, p, out):
    _k.c_arc_field_z(ka[_S_ARC_FIELD_Z], (_k.ptr(z), _k.ptr(s), _k.ptr(p), _k.ptr(out)))


@_njit(cache=True, inline="always")
def _arc_field_zz(ka, z, s, p, out):
    _k.c_arc_field_zz(ka[_S_ARC_FIELD_ZZ], (_k.ptr(z), _k.ptr(s), _k.ptr(p), _k.ptr(out)))


@_njit(cache=True)
def arc_fill_z(ka, z, nq, M, Zx):
    """Z = (S; E): the state sensitivities S (from z) over the unit rows E of the parameters."""
    NA = ka[_NA]
    for e in range(NA + nq):
        for j in range(M):
            Zx[e, j] = 0.0
    for a in range(NA):
        for j in range(M):
            Zx[a, j] = z[NA + a * M + j]
    for r in range(nq):
        Zx[NA + r, M - nq + r] = 1.0


@_njit(cache=True)
def arc_rhs(ka, z, s, p, qidx, M, order, F, Fz, Fzz, Zx, Pm, out):
    """Augmented arc system: w' = F, S' = F_z Z, T'_ij = F_w T_ij + F_zz[Z_i, Z_j].

    z = (w, S row-major NA x M, T as [a, i, j]); Z = (S; E) with E the unit rows of the selected
    parameters q (columns M - nq .. M - 1 of v)."""
    NA = ka[_NA]
    nq = qidx.shape[0]
    NZE = NA + nq
    _arc_field(ka, z, s, p, F)
    for a in range(NA):
        out[a] = F[a]
    if order == 0:
        return
    _arc_field_z(ka, z, s, p, Fz)
    arc_fill_z(ka, z, nq, M, Zx)
    for a in range(NA):
        for j in range(M):
            acc = 0.0
            for e in range(NZE):
                ze = Zx[e, j]
                if ze != 0.0:
                    col = e if e < NA else NA + qidx[e - NA]
                    acc += Fz[a, col] * ze
            out[NA + a * M + j] = acc
    if order == 1:
        return
    _arc_field_zz(ka, z, s, p, Fzz)
    base = NA + NA * M
    MM = M * M
    for a in range(NA):
        for e in range(NZE):
            ce = e if e < NA else NA + qidx[e - NA]
            for j in range(M):
                acc = 0.0
                for f in range(NZE):
                    cf = f if f < NA else NA + qidx[f - NA]
                    h = Fzz[a, ce, cf]
                    if h != 0.0:
                        acc += h * Zx[f, j]
                Pm[e, j] = acc
        for i in range(M):
            for j in range(M):
                acc = 0.0
                for e in range(NZE):
                    acc += Zx[e, i] * Pm[e, j]
                for b in range(NA):
                    fab = Fz[a, b]
                    if fab != 0.0:
                        acc += fab * z[base + b * MM + i * M + j]
                out[base + a * MM + i * M + j] = acc


@_njit(cache=True)
def _arc_rk_step(ka, z, f0, h, nz, s, p, qidx, M, order, F, Fz, Fzz, Zx, Pm, K, tmp, znew):
    """One DOP853 step of the augmented arc system."""
    for j in range(nz):
        K[0, j] = f0[j]
    for st in range(1, _RK_NS):
        for j in range(nz):
            acc = 0.0
            for q in range(st):
                acc += _RK_A[st, q] * K[q, j]
            tmp[j] = z[j] + h * acc
        arc_rhs(ka, tmp, s, p, qidx, M, order, F, Fz, Fzz, Zx, Pm, K[st])
    for j in range(nz):
        acc = 0.0
        for q in range(_RK_NS):
            acc += _RK_B[q] * K[q, j]
        znew[j] = z[j] + h * acc
    arc_rhs(ka, znew, s, p, qidx, M, order, F, Fz, Fzz, Zx, Pm, K[_RK_NS])


@_njit(cache=True)
def arc_sweep(ka, w0, S0, T0, xi, signs, p, qidx, order, rtol, atol, hmax, wnodes):
    """Integrate w (and S, T if order >= 1, 2) over the arcs of durations xi.

    At the end of arc k the derivative with respect to xi_k enters:
        S[:, k] += F_k(w_k),
        T[:, k, j] += Ft_j,  T[:, i, k] += Ft_i  (all i, j),  T[:, k, k] += F_w F_k(w_k),
    with Ft_j = F_z (S_j; E_j) before the S update.  Returns (status, z, nsteps)."""
    NA = ka[_NA]
    NPA = ka[_NPA]
    N = xi.shape[0]
    nq = qidx.shape[0]
    M = N + nq
    NZE = NA + nq
    nS = NA * M
    nT = NA * M * M
    nz = NA
    if order >= 1:
        nz += nS
    if order >= 2:
        nz += nT
    z = np.zeros(nz)
    for a in range(NA):
        z[a] = w0[a]
        wnodes[0, a] = w0[a]
    if order >= 1:
        for a in range(NA):
            for j in range(M):
                z[NA + a * M + j] = S0[a, j]
    if order >= 2:
        for a in range(NA):
            for i in range(M):
                for j in range(M):
                    z[NA + nS + a * M * M + i * M + j] = T0[a, i, j]
    F = np.empty(NA)
    Fz = np.empty((NA, NA + NPA))
    Fzz = np.empty((NA, NA + NPA, NA + NPA))
    Zx = np.zeros((NZE, M))
    Pm = np.empty((NZE, M))
    K = np.empty((_RK_NS + 1, nz))
    tmp = np.empty(nz)
    znew = np.empty(nz)
    f0 = np.empty(nz)
    Gt = np.empty((NA, M))
    FwF = np.empty(NA)
    status = 0
    nsteps = 0
    for k in range(N):
        s = signs[k]
        T_end = xi[k]
        if not (T_end >= 0.0):
            status = 5
            break
        t = 0.0
        if T_end > 0.0:
            arc_rhs(ka, z, s, p, qidx, M, order, F, Fz, Fzz, Zx, Pm, f0)
            h = min(hmax, T_end, 0.05)
            rejected = False
            while t < T_end:
                if nsteps > 200000:
                    status = 3
                    break
                if h < 1e-14 * max(1.0, T_end):
                    status = 2
                    break
                last = False
                if t + 1.000001 * h >= T_end:
                    h = T_end - t
                    last = True
                _arc_rk_step(ka, z, f0, h, nz, s, p, qidx, M, order, F, Fz, Fzz, Zx, Pm, K, tmp, znew)
                err = _error_norm(z, znew, K, h, nz, rtol, atol)
                if not (err == err):
                    h *= 0.2
                    rejected = True
                    continue
                if err > 1.0:
                    h *= max(0.2, 0.9 * err ** (-1.0 / 8.0))
                    rejected = True
                    continue
                t = T_end if last else t + h
                for j in range(nz):
                    z[j] = znew[j]
                    f0[j] = K[_RK_NS, j]
                nsteps += 1
                fac = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** (-1.0 / 8.0))
                if rejected:
                    fac = min(1.0, fac)
                rejected = False
                h = min(h * fac, hmax)
            if status != 0:
                break
            for a in range(NA):
                if not np.isfinite(z[a]):
                    status = 4
            if status != 0:
                break
        if order >= 1:
            _arc_field(ka, z, s, p, F)
            if order >= 2:
                _arc_field_z(ka, z, s, p, Fz)
                arc_fill_z(ka, z, nq, M, Zx)
                for a in range(NA):
                    acc = 0.0
                    for b in range(NA):
                        acc += Fz[a, b] * F[b]
                    FwF[a] = acc
                    for j in range(M):
                        acc = 0.0
                        for e in range(NZE):
                            col = e if e < NA else NA + qidx[e - NA]
                            acc += Fz[a, col] * Zx[e, j]
                        Gt[a, j] = acc
                base = NA + nS
                for a in range(NA):
                    for j in range(M):
                        z[base + a * M * M + k * M + j] += Gt[a, j]
                        z[base + a * M * M + j * M + k] += Gt[a, j]
                    z[base + a * M * M + k * M + k] += FwF[a]
            for a in range(NA):
                z[NA + a * M + k] += F[a]
        for a in range(NA):
            wnodes[k + 1, a] = z[a]
    return status, z, nsteps
