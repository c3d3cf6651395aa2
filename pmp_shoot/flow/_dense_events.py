# ruff: noqa: F821
"""Template of the integrator's dense output and event location (numba), written after the
integrator template (`_integrator.py`) into the one generated integrator module: the 7th order DOP853
interpolant of the last step (of the whole augmented state, or of the event functions' entries
only), the event functions on it, the Illinois bracketing of a sign change (`_locate`), and the
search for two zeros inside one step -- a short arc -- where sigma_k e_k dips between samples
(`_may_dip`, `_golden_min`, `_hidden_pair`).  `pmp_shoot.flow._integrator`'s docstring describes
the method."""
from numba import njit as _njit


@_njit(cache=True)
def _dense_coefficients(kd, z, znew, f0, h, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, K, tmp, Fd, nd):
    """Coefficients of the 7th order interpolant of z[:nd] over the last step (nd = NY, or
    the whole augmented z with the variations)."""
    NY = kd[_NY]
    if nd == NY:
        _dense_stages(kd, z, h, p, sigma, mode, lo, hi, u, K, tmp)
        for j in range(NY):
            _dense_row(z, znew, f0, h, K, Fd, j)
        return
    _dense_stages_full(kd, z, h, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, K, tmp, nd)
    for j in range(nd):
        _dense_row(z, znew, f0, h, K, Fd, j)


@_njit(cache=True, inline="always")
def _dense_coefficients_events(kd, z, znew, f0, h, p, sigma, mode, lo, hi, u, K, tmp, Fd):
    """The interpolant's coefficients only for the entries the event functions read."""
    NE = kd[_NE]
    _dense_stages(kd, z, h, p, sigma, mode, lo, hi, u, K, tmp)
    for jj in range(kd[_NDEP]):
        _dense_row(z, znew, f0, h, K, Fd, kd[_TABLES + NE + jj])


@_njit(cache=True, inline="always")
def _dense_stages(kd, z, h, p, sigma, mode, lo, hi, u, K, tmp):
    """The three extra stages of DOP853's dense output (the y part)."""
    NY = kd[_NY]
    for s in range(_RK_NS + 1, 16):
        _stage_state(z, h, K, s, NY, tmp)
        _controlled_field(kd, tmp, p, sigma, mode, lo, hi, u, _k.row(K, s))


@_njit(cache=True)
def _dense_stages_full(kd, z, h, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, K, tmp, nd):
    """The three extra stages of DOP853's dense output of the whole augmented z."""
    for s in range(_RK_NS + 1, 16):
        _stage_state(z, h, K, s, nd, tmp)
        aug_rhs(kd, tmp, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, _k.row(K, s))


@_njit(cache=True, inline="always")
def _dense_row(z, znew, f0, h, K, Fd, j):
    dy = znew[j] - z[j]
    Fd[0, j] = dy
    Fd[1, j] = h * f0[j] - dy
    Fd[2, j] = 2.0 * dy - h * (K[_RK_NS, j] + f0[j])
    for r in range(4):
        acc = 0.0
        for q in range(16):
            acc += _RK_D[r, q] * K[q, j]
        Fd[3 + r, j] = h * acc


@_njit(cache=True, inline="always")
def _dense_entry(z, Fd, x, j):
    """Entry j of z at the fraction x of the last step, from the interpolant."""
    acc = 0.0
    for i in range(7):
        acc += Fd[6 - i, j]
        if i % 2 == 0:
            acc *= x
        else:
            acc *= 1.0 - x
    return z[j] + acc


@_njit(cache=True)
def _dense_eval(z, Fd, x, out, nd):
    """z[:nd] at the fraction x of the last step, from the interpolant."""
    for j in range(nd):
        out[j] = _dense_entry(z, Fd, x, j)


@_njit(cache=True, inline="always")
def _dense_eval_events(kd, z, Fd, x, out):
    """Like _dense_eval, but only the entries of y that the event functions read."""
    NE = kd[_NE]
    for jj in range(kd[_NDEP]):
        j = kd[_TABLES + NE + jj]
        out[j] = _dense_entry(z, Fd, x, j)


@_njit(cache=True)
def _event_at(kd, z, Fd, x, p, idx, ytmp, etmp):
    _dense_eval_events(kd, z, Fd, x, ytmp)
    _events(kd, ytmp, p, etmp)
    return etmp[idx]


@_njit(cache=True)
def _locate(kd, z, Fd, xa, ga, xb, gb, p, idx, ytmp, etmp):
    """Zero of event idx on the interpolant in [xa, xb] (Illinois regula falsi)."""
    if ga == 0.0:
        return xa
    if ga * gb > 0.0:
        return xa
    side = 0
    x = xa
    for _ in range(100):
        x = (xa * gb - xb * ga) / (gb - ga)
        if not (xa < x < xb):
            x = 0.5 * (xa + xb)
        g = _event_at(kd, z, Fd, x, p, idx, ytmp, etmp)
        if g == 0.0 or (xb - xa) < 1e-16:
            return x
        if g * gb > 0.0:
            xb, gb = x, g
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            xa, ga = x, g
            if side == 1:
                gb *= 0.5
            side = 1
        if xb - xa < 4e-16 * max(1.0, abs(xa)):
            break
    return x


@_njit(cache=True)
def _golden_min(kd, z, Fd, xa, xb, sg, p, idx, ytmp, etmp):
    """Minimizer and minimum of sg * e_idx on the interpolant over [xa, xb] (golden section)."""
    gr = 0.6180339887498949
    c = xb - gr * (xb - xa)
    d = xa + gr * (xb - xa)
    fc = sg * _event_at(kd, z, Fd, c, p, idx, ytmp, etmp)
    fd = sg * _event_at(kd, z, Fd, d, p, idx, ytmp, etmp)
    for _ in range(80):
        if fc < 0.0 or fd < 0.0 or (xb - xa) < 1e-10:
            break
        if fc < fd:
            xb, d, fd = d, c, fc
            c = xb - gr * (xb - xa)
            fc = sg * _event_at(kd, z, Fd, c, p, idx, ytmp, etmp)
        else:
            xa, c, fc = c, d, fd
            d = xa + gr * (xb - xa)
            fd = sg * _event_at(kd, z, Fd, d, p, idx, ytmp, etmp)
    if fc < fd:
        return c, fc
    return d, fd


@_njit(cache=True, inline="always")
def _sample_noise(evs, idx, nsamp):
    """The rounding-noise level of e_idx at the samples of a step: a dip must stand out of it."""
    scale = 0.0
    for k in range(nsamp + 1):
        scale = max(scale, abs(evs[k, idx]))
    return 1e-13 * scale


@_njit(cache=True, inline="always")
def _may_dip(evs, sg, nsamp, idx):
    """Can sg * e_idx hide a pair of zeros between the samples of this step?  (A local minimum
    among the samples, or a rise at the first sample.)  The cheap test that decides whether
    `_hidden_pair` runs: called for every event at every step, it takes one array only, since
    each array argument of a compiled call costs an atomic reference-count increment and
    decrement -- `_hidden_pair`'s thirteen arguments, called unconditionally, made up a quarter
    of the integrator's reference-count operations."""
    noise = _sample_noise(evs, idx, nsamp)
    for k in range(1, nsamp):
        v = sg * evs[k, idx]
        if v < sg * evs[k - 1, idx] - noise and v < sg * evs[k + 1, idx] - noise:
            return True
    return sg * evs[1, idx] > sg * evs[0, idx] + noise


@_njit(cache=True)
def _hidden_pair(kd, z, znew, Fd, f0, K, evs, sg, nsamp, p, idx, gradev, ytmp, etmp):
    """First zero of a pair of zeros of e_idx hidden between two samples (2.0 if none).

    Candidates are the samples where sg * e has a local minimum, and the step's start if it
    decreases there but has risen again at the first sample (slopes from the stage derivatives).
    """
    NY = kd[_NY]
    if not _may_dip(evs, sg, nsamp, idx):
        return 2.0
    noise = _sample_noise(evs, idx, nsamp)
    _events_grad(kd, z, p, gradev)
    d0 = 0.0
    for j in range(NY):
        d0 += gradev[idx, j] * f0[j]
    _events_grad(kd, znew, p, gradev)
    d1 = 0.0
    for j in range(NY):
        d1 += gradev[idx, j] * K[_RK_NS, j]
    for k in range(0, nsamp):
        v = sg * evs[k, idx]
        if k == 0:
            cand = sg * d0 < 0.0 and sg * evs[1, idx] > v + noise
        else:
            cand = v < sg * evs[k - 1, idx] - noise and v < sg * evs[k + 1, idx] - noise
        if k == nsamp - 1 and sg * d1 < 0.0:
            cand = False      # still decreasing at the step's end: the next step sees the dip
        if not cand:
            continue
        xa = max(k - 1, 0) / nsamp
        xb = min(k + 1, nsamp) / nsamp
        xm, fm = _golden_min(kd, z, Fd, xa, xb, sg, p, idx, ytmp, etmp)
        if fm < 0.0:
            ga = evs[max(k - 1, 0), idx]
            if sg * ga < 0.0:
                ga = 0.0
            return _locate(kd, z, Fd, xa, ga, xm, sg * fm, p, idx, ytmp, etmp)
    return 2.0
