# ruff: noqa: F821
"""Template of the compiled state-costate integrator (numba), with events.

Not imported on its own: `pmp_shoot.flow.compiled` writes it, with the dense output
(`_dense_events.py`) and the arc sweep (`_arc_sweep.py`), into one generated module compiled once
per installation and shared by every problem.  A problem's kernels are reached through the
descriptor ``kd`` of `pmp_shoot.flow._kernels` (its sizes ``kd[_NY]`` ..., its event tables, and
the addresses of its generated ``aug_field``, ``events``, ``events_grad``, ``control_bounds`` and
``point``, `pmp_shoot.problem.kernel_calls`), called with data pointers by the small inlined
helpers below.

The integrator is Dormand-Prince 8(5,3) (Hairer's DOP853, coefficients from SciPy) with its 7th
order dense output, applied to the augmented system

    z = (y, Phi),   y' = F(y, u(y)),   Phi' = dF/dy . Phi      (variational equations)

with one error norm over y and Phi, so that the variational part has its own error control.
The controls are set by the problem's control law (in ``aug_field``) from y, the branch signs sigma (one per
event: the side of a bang control's switching function, or of a smooth control's saturation
functions) and the modes (standard, singular, regularized).  An event is a zero of an event
function e_k with a sign change against sigma_k; it is searched for on the dense output at
``nsamp`` points of every step and, where sigma_k e_k has a local minimum between samples that
stands out of their rounding noise, by golden-section minimization on the interpolant (so that
two zeros inside one step, a short arc, are not missed); it is bracketed, located by the
Illinois method on the interpolant, then hit by an RK step of the right length refined by
Newton on e_k(y(t_s)) = 0 (to 1e-14 relative).  A sign change of e_k within 1e-12 of its own
last event is that event's rounding noise.  At the event Phi jumps by the saltation matrix

    Phi+ = (Id + (F+ - F-) grad(e_k)^T / (grad(e_k) . F-)) Phi-

(no jump at a saturation event, where the control is continuous: F+ = F-).  Events closer
than ``sim_tol`` are one simultaneous event, applied in the order of their located times.  Too
many events, or events piling up in a vanishing interval, stop the integration with
STATUS_CHATTERING instead of looping.
"""
import numpy as _np
from numba import njit as _njit

from pmp_shoot.flow import _dop853 as _dc

_RK_A = _np.ascontiguousarray(_dc.A)
_RK_B = _np.ascontiguousarray(_dc.B)
_RK_C = _np.ascontiguousarray(_dc.C)
_RK_E3 = _np.ascontiguousarray(_dc.E3)
_RK_E5 = _np.ascontiguousarray(_dc.E5)
_RK_D = _np.ascontiguousarray(_dc.D)
_RK_NS = 12

STATUS_OK = 0
STATUS_CHATTERING = 1
STATUS_STEP_TOO_SMALL = 2
STATUS_MAX_STEPS = 3
STATUS_NONFINITE = 4

_MAX_STEPS = 200000
_PILEUP = 12          # this many consecutive events closer than 1e-9: chattering


# -- the problem's kernels, called through the descriptor kd ------------------------------------
# Each is inlined into its caller (numba IR), and the arrays cross the call as data pointers:
# an array argument of a call that is not inlined costs two atomic reference-count operations.

@_njit(cache=True, inline="always")
def aug_rhs(kd, z, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, out):
    """Right-hand side of the augmented system (y, Phi), Phi stored row-major NY x ncol, into the
    pointer out: the problem's ``aug_field`` (controls, field, variational equations in one call)."""
    _k.c_aug_field(kd[_S_AUG_FIELD], (_k.ptr(z), _k.ptr(p), _k.ptr(sigma), _k.ptr(mode), _k.ptr(lo), _k.ptr(hi),
                                     ncol, _k.ptr(u), _k.ptr(J), _k.ptr(Bu), _k.ptr(du), out))


@_njit(cache=True, inline="always")
def _controlled_field(kd, y, p, sigma, mode, lo, hi, u, out):
    """The maximizing controls u at y, then F(y, u) into the pointer out: ``aug_field`` without
    variations (one kernel compiled per problem, not two; J, Bu, du are not read)."""
    up = _k.ptr(u)
    _k.c_aug_field(kd[_S_AUG_FIELD], (_k.ptr(y), _k.ptr(p), _k.ptr(sigma), _k.ptr(mode), _k.ptr(lo), _k.ptr(hi), 0,
                                     up, up, up, up, out))


@_njit(cache=True, inline="always")
def _events(kd, y, p, out):
    _k.c_events(kd[_S_EVENTS], (_k.ptr(y), _k.ptr(p), _k.ptr(out)))


@_njit(cache=True, inline="always")
def _events_grad(kd, y, p, out):
    _k.c_events_grad(kd[_S_EVENTS_GRAD], (_k.ptr(y), _k.ptr(p), _k.ptr(out)))


@_njit(cache=True, inline="always")
def _control_bounds(kd, p, lo, hi):
    _k.c_control_bounds(kd[_S_CONTROL_BOUNDS], (_k.ptr(p), _k.ptr(lo), _k.ptr(hi)))


@_njit(cache=True, inline="always")       # in the callers' IR: the step's hot loop pays no call
def _stage_state(z, h, K, s, n, tmp):
    """The argument of DOP853's stage s: tmp[:n] = z[:n] + h sum_q a_sq K[q, :n] (the steps' 12
    stages and the dense output's 3 extra ones)."""
    for j in range(n):
        tmp[j] = z[j]
    for q in range(s):
        a = _RK_A[s, q] * h
        if a != 0.0:
            for j in range(n):
                tmp[j] += a * K[q, j]


@_njit(cache=True)
def _rk_step(kd, z, f0, h, nz, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, K, tmp, znew):
    """One DOP853 step from z (with derivative f0): znew and stages K[0..12]."""
    for j in range(nz):
        K[0, j] = f0[j]
    for s in range(1, _RK_NS):
        _stage_state(z, h, K, s, nz, tmp)
        if ncol == 0:   # calling the field directly is ~3x faster than through aug_rhs
            _controlled_field(kd, tmp, p, sigma, mode, lo, hi, u, _k.row(K, s))
        else:
            aug_rhs(kd, tmp, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, _k.row(K, s))
    for j in range(nz):
        znew[j] = z[j]
    for q in range(_RK_NS):
        b = _RK_B[q] * h
        if b != 0.0:
            for j in range(nz):
                znew[j] += b * K[q, j]
    if ncol == 0:
        _controlled_field(kd, znew, p, sigma, mode, lo, hi, u, _k.row(K, _RK_NS))
    else:
        aug_rhs(kd, znew, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, _k.row(K, _RK_NS))


@_njit(cache=True)
def _error_norm(z, znew, K, h, nz, rtol, atol):
    """DOP853's combined 5th/3rd order error estimate in the RMS norm over all of z."""
    return _error_norm_buf(z, znew, K, h, nz, rtol, atol, _np.empty(nz), _np.empty(nz))


@_njit(cache=True, inline="always")
def _error_norm_buf(z, znew, K, h, nz, rtol, atol, e5v, e3v):
    """`_error_norm` with work arrays supplied (the integrator's hot path)."""
    for j in range(nz):
        e5v[j] = 0.0
        e3v[j] = 0.0
    for q in range(_RK_NS + 1):
        c5 = _RK_E5[q]
        c3 = _RK_E3[q]
        for j in range(nz):
            e5v[j] += c5 * K[q, j]
            e3v[j] += c3 * K[q, j]
    e5 = 0.0
    e3 = 0.0
    for j in range(nz):
        sc = atol + rtol * max(abs(z[j]), abs(znew[j]))
        a5 = e5v[j] / sc
        a3 = e3v[j] / sc
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / np.sqrt((e5 + 0.01 * e3) * nz)


@_njit(cache=True)
def _initial_step(kd, z, f0, nz, t0, t1, hmax, rtol, atol, p, sigma, mode, lo, hi, ncol, u, J, Bu, du,
                  tmp, f1):
    """Hairer's starting step size (as in scipy.integrate._ivp.common.select_initial_step)."""
    d0 = 0.0
    d1 = 0.0
    for j in range(nz):
        sc = atol + rtol * abs(z[j])
        d0 += (z[j] / sc) ** 2
        d1 += (f0[j] / sc) ** 2
    d0 = np.sqrt(d0 / nz)
    d1 = np.sqrt(d1 / nz)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, t1 - t0, hmax)
    for j in range(nz):
        tmp[j] = z[j] + h0 * f0[j]
    aug_rhs(kd, tmp, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, _k.ptr(f1))
    d2 = 0.0
    for j in range(nz):
        sc = atol + rtol * abs(z[j])
        d2 += ((f1[j] - f0[j]) / sc) ** 2
    d2 = np.sqrt(d2 / nz) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, t1 - t0, hmax)


@_njit(cache=True)
def _event_order(roots, order):
    """The indices of ``roots`` in increasing order, into ``order``: an insertion sort, stable,
    NaN last -- what numpy's argsort gives for the few events of a step (numba's quicksort sorts
    by insertion below 16 items), without compiling a general sort (1.3 s of every first compile)."""
    n = roots.shape[0]
    for i in range(n):
        order[i] = i
    for i in range(1, n):
        k = order[i]
        v = roots[k]
        j = i
        while j > 0 and (v < roots[order[j - 1]] or (_np.isnan(roots[order[j - 1]]) and not _np.isnan(v))):
            order[j] = order[j - 1]
            j -= 1
        order[j] = k


@_njit(cache=True, inline="always")
def _watched(kd, e, mode, detect):
    """Is event e located (its control in standard mode and detected)?"""
    c = kd[_TABLES + e]
    return mode[c] == 0 and detect[c]


@_njit(cache=True)
def flow(kd, z0, ncol, t0, t1, p, sigma0, mode, detect, rtol, atol, hmax, max_events, sim_tol, nsamp,
         t_eval, eval_full):
    """Integrate the augmented state-costate system from t0 to t1 with events.

    Arguments: z0 = (y0, Phi0 row-major NY x ncol); sigma0 the initial branch signs, one per
    event (0: the sign of e_k(y0)); mode and detect per control (locate that control's events);
    t_eval sorted times at which to record y (and Phi too if eval_full).

    Returns (status, t_end, z_end, nsteps, nreject, nev, ev_t, ev_i, ev_slope, ev_group, sigma_end,
    y_eval, n_eval_filled, sigma_start).
    """
    NY = kd[_NY]
    NU = kd[_NU]
    NE = kd[_NE]
    nz = NY + NY * ncol
    nd = nz if eval_full else NY
    z = z0.copy()
    znew = _np.empty(nz)
    tmp = _np.empty(nz)
    e5v = _np.empty(nz)
    e3v = _np.empty(nz)
    f0 = _np.empty(nz)
    f1 = _np.empty(nz)
    K = _np.empty((16, nz))
    Fd = _np.empty((7, nz))
    u = _np.empty(NU)
    J = _np.empty((NY, NY))
    Bu = _np.empty((NY, NU))
    du = _np.empty(NY)
    lo = _np.empty(NU)
    hi = _np.empty(NU)
    ev = _np.empty(NE)
    evs = _np.empty((nsamp + 1, NE))
    esamp = _np.empty(NE)
    gradev = _np.empty((NE, NY))
    ytmp = _np.empty(nz)
    for j in range(NY):
        ytmp[j] = z0[j]
    etmp = _np.empty(NE)
    fm = _np.empty(NY)
    fp = _np.empty(NY)
    roots = _np.empty(NE)
    order = _np.empty(NE, _np.int64)
    last_ev = _np.full(NE, -_np.inf)
    ev_t = _np.empty(max_events)
    ev_i = _np.empty(max_events, dtype=_np.int64)
    ev_slope = _np.empty(max_events)
    ev_group = _np.empty(max_events, dtype=_np.int64)
    n_eval = t_eval.shape[0]
    y_eval = _np.full((n_eval, nd), _np.nan)
    k_eval = 0
    while k_eval < n_eval and t_eval[k_eval] < t0:
        k_eval += 1
    _control_bounds(kd, p, lo, hi)
    sigma = sigma0.copy()
    _events(kd, z, p, ev)
    for i in range(NE):
        if sigma[i] == 0:
            sigma[i] = 1 if ev[i] >= 0.0 else -1
    sigma_start = sigma.copy()
    nev = 0
    ngroup = 0
    pileup = 0
    status = STATUS_OK
    t = t0
    if k_eval < n_eval and t_eval[k_eval] == t0:
        for j in range(nd):
            y_eval[k_eval, j] = z[j]
        k_eval += 1
    aug_rhs(kd, z, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, _k.ptr(f0))
    if t1 <= t0:
        return (status, t, z, 0, 0, nev, ev_t[:0], ev_i[:0], ev_slope[:0], ev_group[:0], sigma,
                y_eval, k_eval, sigma_start)
    h = _initial_step(kd, z, f0, nz, t0, t1, hmax, rtol, atol, p, sigma, mode, lo, hi, ncol, u, J, Bu,
                      du, tmp, f1)
    nsteps = 0
    nreject = 0
    rejected = False
    while t < t1:
        if nsteps + nreject > _MAX_STEPS:
            status = STATUS_MAX_STEPS
            break
        hmin = 1e-14 * max(1.0, abs(t))
        if h < hmin:
            status = STATUS_STEP_TOO_SMALL
            break
        last = False
        if h >= hmax:
            h = hmax
        if t + h >= t1 or t + 1.000001 * h >= t1:
            h = t1 - t
            last = True
        _rk_step(kd, z, f0, h, nz, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, K, tmp, znew)
        err = _error_norm_buf(z, znew, K, h, nz, rtol, atol, e5v, e3v)
        if not (err == err) or not _np.isfinite(znew[0]):
            # non-finite: shrink, and give up if that does not help
            h *= 0.2
            nreject += 1
            rejected = True
            if h < hmin:
                status = STATUS_NONFINITE
                break
            continue
        if err > 1.0:
            h *= max(0.2, 0.9 * err ** (-1.0 / 8.0))
            nreject += 1
            rejected = True
            continue
        # accepted candidate: look for events on the dense output
        if k_eval < n_eval and t_eval[k_eval] <= t + h:
            _dense_coefficients(kd, z, znew, f0, h, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, K, tmp, Fd, nd)
        else:
            _dense_coefficients_events(kd, z, znew, f0, h, p, sigma, mode, lo, hi, u, K, tmp, Fd)
        xstar = 2.0
        any_event = False
        # (the samples go through the 1-d buffer esamp: a row view evs[k] costs two atomic
        # reference-count operations per sample)
        _events(kd, z, p, esamp)
        for i in range(NE):
            evs[0, i] = esamp[i]
        for k in range(1, nsamp + 1):
            if k == nsamp:
                _events(kd, znew, p, esamp)
            else:
                _dense_eval_events(kd, z, Fd, k / nsamp, ytmp)
                _events(kd, ytmp, p, esamp)
            for i in range(NE):
                evs[k, i] = esamp[i]
        for i in range(NE):
            roots[i] = 2.0
            if not _watched(kd, i, mode, detect):
                continue
            for k in range(1, nsamp + 1):
                if sigma[i] * evs[k, i] < 0.0:
                    xa = (k - 1) / nsamp
                    ga = evs[k - 1, i]
                    if sigma[i] * ga < 0.0:
                        ga = 0.0   # only at the step's start, just after an event: noise
                    x = _locate(kd, z, Fd, xa, ga, k / nsamp, evs[k, i], p, i, ytmp, etmp)
                    if t + x * h - last_ev[i] <= 1e-12 * max(1.0, abs(t)):
                        continue   # the rounding noise of e_i at its own event: not an event
                    roots[i] = x
                    any_event = True
                    break
            if roots[i] > 1.0 and _may_dip(evs, sigma[i], nsamp, i):
                # no sign change at the samples: a dip of sigma*e between samples can still
                # hide two zeros (a short arc); minimize it on the interpolant where it dips
                roots[i] = _hidden_pair(kd, z, znew, Fd, f0, K, evs, sigma[i], nsamp, p, i, gradev,
                                        ytmp, etmp)
                if roots[i] <= 1.0:
                    any_event = True
            if roots[i] < xstar:
                xstar = roots[i]
        if any_event and (t + xstar * h) >= t1 - 1e-13 * max(1.0, abs(t1)):
            any_event = False      # an event at the final time changes nothing
        if not any_event:
            # plain accepted step
            while k_eval < n_eval and t_eval[k_eval] <= t + h:
                _dense_eval(z, Fd, (t_eval[k_eval] - t) / h, ytmp, nd)
                for j in range(nd):
                    y_eval[k_eval, j] = ytmp[j]
                k_eval += 1
            t = t1 if last else t + h
            for j in range(nz):
                z[j] = znew[j]
                f0[j] = K[_RK_NS, j]
            nsteps += 1
            if err == 0.0:
                fac = 10.0
            else:
                fac = min(10.0, 0.9 * err ** (-1.0 / 8.0))
            if rejected:
                fac = min(1.0, fac)
            rejected = False
            h *= fac
            continue
        # --- an event inside the step: hit it exactly ---------------------------------------
        first = 0
        for i in range(NE):
            if roots[i] == xstar:
                first = i
                break
        hs = xstar * h
        for _ in range(6):
            if hs > 0.0:
                _rk_step(kd, z, f0, hs, nz, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, K, tmp, znew)
            else:
                for j in range(nz):
                    znew[j] = z[j]
                    K[_RK_NS, j] = f0[j]
            _events(kd, znew, p, ev)
            _events_grad(kd, znew, p, gradev)
            slope = 0.0
            for j in range(NY):
                slope += gradev[first, j] * K[_RK_NS, j]
            if slope == 0.0:
                break
            delta = -ev[first] / slope
            if abs(delta) <= 1e-14 * max(1.0, abs(t + hs)) or hs + delta < 0.0 or hs + delta > h:
                break
            hs += delta
        if hs > 0.0:
            _dense_coefficients(kd, z, znew, f0, hs, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, K, tmp, Fd,
                                nd)
            while k_eval < n_eval and t_eval[k_eval] <= t + hs:
                _dense_eval(z, Fd, (t_eval[k_eval] - t) / hs, ytmp, nd)
                for j in range(nd):
                    y_eval[k_eval, j] = ytmp[j]
                k_eval += 1
        ts = t + hs
        for j in range(nz):
            z[j] = znew[j]
        nsteps += 1
        # other events about to happen within sim_tol (e ~ 0, moving to the wrong side):
        # part of the same, simultaneous, event
        _events(kd, z, p, ev)
        for j in range(NE):
            if not _watched(kd, j, mode, detect) or roots[j] == xstar:
                continue
            sl = 0.0
            for q in range(NY):
                sl += gradev[j, q] * K[_RK_NS, q]
            if sigma[j] * sl < 0.0:
                tau = -ev[j] / sl
                if -sim_tol * max(1.0, abs(ts)) <= tau <= sim_tol * max(1.0, abs(ts)):
                    roots[j] = xstar
        # group of simultaneous events, in the order of their located times
        _event_order(roots, order)
        ngroup += 1
        _events_grad(kd, z, p, gradev)
        for oi in range(NE):
            i = order[oi]
            if roots[i] > 1.0 or (roots[i] - xstar) * h > sim_tol * max(1.0, abs(ts)):
                continue
            _controlled_field(kd, z, p, sigma, mode, lo, hi, u, _k.ptr(fm))
            slope = 0.0
            for j in range(NY):
                slope += gradev[i, j] * fm[j]
            sigma[i] = -sigma[i]
            _controlled_field(kd, z, p, sigma, mode, lo, hi, u, _k.ptr(fp))
            if ncol > 0 and slope != 0.0:
                for c in range(ncol):
                    gp = 0.0
                    for j in range(NY):
                        gp += gradev[i, j] * z[NY + j * ncol + c]
                    fac = gp / slope
                    for r in range(NY):
                        z[NY + r * ncol + c] += (fp[r] - fm[r]) * fac
            last_ev[i] = ts
            if nev < max_events:
                if nev > 0 and ev_group[nev - 1] != ngroup:
                    if ts - ev_t[nev - 1] < 1e-9 * max(1.0, abs(ts)):
                        pileup += 1
                    else:
                        pileup = 0
                ev_t[nev] = ts
                ev_i[nev] = i
                ev_slope[nev] = slope
                ev_group[nev] = ngroup
            nev += 1
        t = ts
        if nev >= max_events or pileup >= _PILEUP:
            status = STATUS_CHATTERING
            nev = min(nev, max_events)
            break
        aug_rhs(kd, z, p, sigma, mode, lo, hi, ncol, u, J, Bu, du, _k.ptr(f0))
        rejected = False
    return (status, t, z, nsteps, nreject, nev, ev_t[:nev], ev_i[:nev], ev_slope[:nev],
            ev_group[:nev], sigma, y_eval, k_eval, sigma_start)


@_njit(cache=True)
def events_at(kd, y, p, out):
    """The event functions at y into out (for the Python side: the flow's kernel, no other compile)."""
    _events(kd, y, p, out)


@_njit(cache=True)
def events_grad_at(kd, y, p, out):
    """Their gradients at y into out (NE x NY)."""
    _events_grad(kd, y, p, out)


@_njit(cache=True)
def eval_point(kd, y, p, sigma, mode, u, f, ev, sw):
    """At y: the controls u, the field f, the events ev, the switching functions sw; returns
    (H, L), both with the regularization penalty (H - eps psi, L + eps psi) where it applies."""
    NU = kd[_NU]
    lo = _np.empty(NU)
    hi = _np.empty(NU)
    hl = _np.empty(2)
    _control_bounds(kd, p, lo, hi)
    _controlled_field(kd, y, p, sigma, mode, lo, hi, u, _k.ptr(f))
    _k.c_point(kd[_S_POINT], (_k.ptr(y), _k.ptr(p), _k.ptr(mode), _k.ptr(u), _k.ptr(f), _k.ptr(ev), _k.ptr(sw),
                              _k.ptr(hl)))
    return hl[0], hl[1]


@_njit(cache=True)
def eval_grid(kd, Y, p, S, mode, U, H, L, EV, SW):
    """`eval_point` at every row of Y with the branch signs S (one row each)."""
    NY = kd[_NY]
    f = _np.empty(NY)
    for k in range(Y.shape[0]):
        h, l = eval_point(kd, Y[k], p, S[k], mode, U[k], f, EV[k], SW[k])
        H[k] = h
        L[k] = l
