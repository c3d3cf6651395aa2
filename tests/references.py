"""Independent reference answers for the pmp_shoot gallery of test problems.

Nothing here imports pmp_shoot: every value comes from a closed form (the problem solved by hand
under the maximum principle) or from a plain scipy computation (``solve_ivp``, ``brentq``,
``scipy.linalg.expm``) written from the problem's own equations.  ``tests/test_references.py``
checks each reference a second, independent way; ``docs/gallery.md`` has the derivations.

Conventions (those of pmp_shoot): the cost J = g(x(t_f)) + int_0^t_f L(x, u) dt is minimized;
normal extremals, lambda0 = -1, H = lambda . f(x, u) - L(x, u) is maximized over the admissible u;
lambda' = -dH/dx; a free final component x_i(t_f) gives lambda_i(t_f) = -dg/dx_i; a free final
time gives H(t_f) = 0 (minimum time: L = 1, so lambda . f = 1); bang controls: u = upper where
phi = dH/du > 0, lower where phi < 0.

Every function takes the problem's parameters as keyword arguments (defaults = the gallery's
defaults) and returns a dict with (where they apply) the keys

    tf, cost, costate0, costate_final, initial_state, final_state, switching_times (junction
    times, increasing), structure (one label per arc), hamiltonian (its constant value),
    state(t), costate(t), control(t) (callables, vectorized over scalar t only),

plus a few problem-specific entries documented in each docstring.  Lists are plain floats.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import brentq

RTOL = 1e-12
ATOL = 1e-12
XTOL = 1e-14


def _floats(v):
    return [float(x) for x in np.ravel(v)]


# --------------------------------------------------------------------------------------------
# 1. double_integrator_energy
# --------------------------------------------------------------------------------------------

def double_integrator_energy(x10: float = -1.0, x20: float = 0.0, x1f: float = 0.0, x2f: float = 0.0,
                             tf: float = 1.0) -> dict:
    """Minimum-energy double integrator (closed form).

    x1' = x2, x2' = u, u in R, min 1/2 int_0^tf u^2 dt, x(0) = (x10, x20), x(tf) = (x1f, x2f).
    H = l1 x2 + l2 u - u^2/2, so u = l2 (dH/du = 0, d2H/du2 = -1); l1' = 0, l2' = -l1:
    l1 = c1, l2 = c2 - c1 t, u = c2 - c1 t (the classical cubic interpolation).  With
    a = x1f - x10 - x20 tf, b = x2f - x20 the end conditions are linear in (c1, c2):

        c1 = (12 a - 6 b tf) / tf^3,   c2 = (6 a - 2 b tf) / tf^2,
        J = (c2^2 tf - c1 c2 tf^2 + c1^2 tf^3 / 3) / 2,   H = c1 x20 + c2^2 / 2.

    Defaults: c = (12, 6), J = 6, H = 18.  The classical minimum-energy transfer of the double
    integrator; the values are derived here, not taken from a source.
    """
    if tf <= 0:
        raise ValueError(f"tf must be > 0, got {tf}")
    T = float(tf)
    a = x1f - x10 - x20 * T
    b = x2f - x20
    c1 = (12.0 * a - 6.0 * b * T) / T**3
    c2 = (6.0 * a - 2.0 * b * T) / T**2
    cost = 0.5 * (c2**2 * T - c1 * c2 * T**2 + c1**2 * T**3 / 3.0)

    def state(t):
        return np.array([x10 + x20 * t + c2 * t**2 / 2 - c1 * t**3 / 6, x20 + c2 * t - c1 * t**2 / 2])

    def costate(t):
        return np.array([c1, c2 - c1 * t])

    return {
        "tf": T,
        "cost": float(cost),
        "costate0": [c1, c2],
        "costate_final": _floats(costate(T)),
        "initial_state": [float(x10), float(x20)],
        "final_state": [float(x1f), float(x2f)],
        "switching_times": [],
        "structure": ["interior (u = lambda2)"],
        "hamiltonian": float(c1 * x20 + c2**2 / 2),
        "state": state,
        "costate": costate,
        "control": lambda t: c2 - c1 * t,
    }


# --------------------------------------------------------------------------------------------
# 2. double_integrator_free_speed
# --------------------------------------------------------------------------------------------

def double_integrator_free_speed(b: float = 1.0, x10: float = -1.0, x20: float = 0.0) -> dict:
    """Minimum time to the origin's line x1 = 0 with free final speed (closed form).

    x1' = x2, x2' = u, |u| <= b, x(0) = (x10, x20) with x10 < 0, x1(tf) = 0, x2(tf) free,
    min tf.  u = +b maximizes x1(t) pointwise, so it is optimal: x1 = x10 + x20 t + b t^2/2,

        tf = (v_f - x20) / b,   v_f = x2(tf) = sqrt(x20^2 - 2 b x10).

    H = l1 x2 + l2 u - 1, l1 const, l2' = -l1; free x2(tf): l2(tf) = 0; H(tf) = 0 gives
    l1 v_f = 1: l1 = 1/v_f, l2(t) = (tf - t)/v_f, l2(0) = tf/v_f (= 1/b when x20 = 0).
    phi = l2 > 0 on [0, tf) and vanishes exactly at tf: no switch.
    Defaults: tf = sqrt(2), lambda(0) = (1/sqrt(2), 1), final speed sqrt(2).
    """
    if b <= 0:
        raise ValueError(f"b must be > 0, got {b}")
    if x10 >= 0:
        raise ValueError(f"x10 must be < 0 (u = +b then reaches x1 = 0), got {x10}")
    vf = math.sqrt(x20**2 - 2.0 * b * x10)
    tf = (vf - x20) / b
    l1 = 1.0 / vf

    def state(t):
        return np.array([x10 + x20 * t + b * t**2 / 2, x20 + b * t])

    def costate(t):
        return np.array([l1, l1 * (tf - t)])

    return {
        "tf": tf,
        "cost": tf,
        "costate0": [l1, l1 * tf],
        "costate_final": [l1, 0.0],
        "initial_state": [float(x10), float(x20)],
        "final_state": [0.0, vf],
        "switching_times": [],
        "structure": ["u = +b"],
        "hamiltonian": 0.0,
        "state": state,
        "costate": costate,
        "control": lambda t: b,
    }


# --------------------------------------------------------------------------------------------
# 3. turnpike
# --------------------------------------------------------------------------------------------

def turnpike(x0: float = 1.0, xf: float = 0.5, tf: float = 2.0, b: float = 1.0) -> dict:
    """Bang-singular-bang 'turnpike' (closed form).

    x' = u, |u| <= b, x(0) = x0 > 0, x(tf) = xf > 0, tf fixed with (x0 + xf)/b < tf,
    min int_0^tf x^2 dt.  H = l u - x^2, l' = 2 x, phi = l, phi' = 2 x, phi'' = 2 u: a singular
    arc of order 1 (l = x = u = 0), generalized Legendre-Clebsch (-1)^1 d(phi'')/du = -2 < 0.
    Since |x'| <= b, every admissible x has x(t) >= max(x0 - b t, xf - b (tf - t), 0) >= 0 on the
    bang arcs and the reference attains this pointwise lower bound: it is the global minimum.

        t1 = x0/b, t2 = tf - xf/b,   J = (x0^3 + xf^3) / (3 b),   H = 0,
        [0, t1]:   u = -b, x = x0 - b t,       l = -(x0 - b t)^2 / b      (phi < 0),
        [t1, t2]:  u = 0,  x = 0,              l = 0                     (singular),
        [t2, tf]:  u = +b, x = b (t - t2),     l = b (t - t2)^2          (phi > 0).

    Defaults: switches 1, 1.5, J = 3/8, lambda(0) = -1, lambda(tf) = 1/4.
    """
    if b <= 0 or x0 <= 0 or xf <= 0:
        raise ValueError("need b > 0, x0 > 0, xf > 0")
    if (x0 + xf) / b >= tf:
        raise ValueError(f"need (x0 + xf)/b < tf for a singular arc, got {(x0 + xf) / b} >= {tf}")
    t1, t2 = x0 / b, tf - xf / b

    def state(t):
        if t <= t1:
            return np.array([x0 - b * t])
        if t <= t2:
            return np.array([0.0])
        return np.array([b * (t - t2)])

    def costate(t):
        if t <= t1:
            return np.array([-((x0 - b * t) ** 2) / b])
        if t <= t2:
            return np.array([0.0])
        return np.array([b * (t - t2) ** 2])

    def control(t):
        return -b if t < t1 else (0.0 if t < t2 else b)

    return {
        "tf": float(tf),
        "cost": (x0**3 + xf**3) / (3.0 * b),
        "costate0": [-(x0**2) / b],
        "costate_final": [xf**2 / b],
        "initial_state": [float(x0)],
        "final_state": [float(xf)],
        "switching_times": [t1, t2],
        "structure": ["u = -b", "singular u = 0", "u = +b"],
        "singular_control": 0.0,
        "hamiltonian": 0.0,
        "state": state,
        "costate": costate,
        "control": control,
    }


# --------------------------------------------------------------------------------------------
# 4. lunar_landing (Meditch 1964)
# --------------------------------------------------------------------------------------------

def lunar_landing(g: float = 1.0, k: float = 0.5, u_max: float = 2.0, h0: float = 1.0, v0: float = -0.5,
                  m0: float = 1.0) -> dict:
    """Minimum-fuel soft landing: J. S. Meditch, "On the problem of optimal thrust programming
    for a lunar soft landing", IEEE Trans. Automatic Control AC-9(4), 477-484 (1964),
    doi:10.1109/TAC.1964.1105758 (optimal: full thrust throughout, or free fall then full thrust).

    h' = v, v' = -g + u/m, m' = -k u, u in [0, u_max], (h, v, m)(0) = (h0, v0, m0),
    h(tf) = 0, v(tf) = 0, m(tf) and tf free, min J = -m(tf) (g(x) = -m, L = 0).

    H = l_h v + l_v (-g + u/m) - l_m k u = l_h v - g l_v + u phi,  phi = l_v/m - k l_m;
    l_h' = 0, l_v' = -l_h, l_m' = l_v u / m^2, hence phi' = -l_h / m on every arc (monotone:
    at most one switch, no singular arc).  Transversality: l_m(tf) = 1, H(tf) = 0 (H == 0).

    Free fall (u = 0) on [0, ts], full thrust on [ts, tf], tau = tf - ts, c = k u_max / m0:
        v_s = v0 - g ts,   h_s = h0 - (v_s^2 - v0^2) / (2 g),
        m = m0 (1 - c s),  v = v_s - g s - ln(1 - c s)/k,
        h = h_s + v_s s - g s^2/2 + (s + (1 - c s) ln(1 - c s)/c)/k        (s = t - ts).
    v(tau) = 0 gives v_s = g tau + ln(1 - c tau)/k (so ts = (v0 - v_s)/g) and h(tau) = 0 is a
    scalar equation in tau, solved by brentq.  Costate in closed form:
        l_v(tf) = k u_max m_f / (u_max - g m_f)   (H(tf) = 0 with v = 0, l_m = 1),
        l_h = A = g l_v(tf) / (v_s - g tau) < 0    (H(ts) = 0),   l_v(t) = l_v(tf) + A (tf - t),
        phi = -A (t - ts)/m0 on [0, ts] (< 0),  phi = -A ln(m0/m)/(k u_max) on [ts, tf] (> 0),
        l_m = (l_v/m - phi)/k.
    Well posed: h0 > 0, v0 <= 0, u_max > g m0 (thrust decelerates from the switch on), and thrust
    from t = 0 would stop above the ground (else a crash is unavoidable: ValueError).
    Extra keys: 'ts', 'thrust_duration', 'final_mass', 'switching_function(t)'.
    """
    if not (g > 0 and k > 0 and m0 > 0 and h0 > 0):
        raise ValueError("need g, k, m0, h0 > 0")
    if v0 > 0:
        raise ValueError(f"v0 must be <= 0, got {v0}")
    if u_max <= g * m0:
        raise ValueError(f"u_max must exceed the weight g m0 = {g * m0}, got {u_max}")
    c = k * u_max / m0
    tau_max = 1.0 / c  # the mass would reach 0

    def v_s_of(tau):
        return g * tau + math.log1p(-c * tau) / k

    def h_final(tau):
        vs = v_s_of(tau)
        hs = h0 - (vs**2 - v0**2) / (2.0 * g)
        return hs + vs * tau - g * tau**2 / 2 + (tau + (1 - c * tau) * math.log1p(-c * tau) / c) / k

    hi = tau_max * (1.0 - 1e-13)
    tau_min = 0.0 if v0 == 0 else brentq(lambda s: v_s_of(s) - v0, 0.0, hi, xtol=XTOL)
    if h_final(tau_min) < 0:
        raise ValueError("full thrust from t = 0 does not stop above the ground: no soft landing")
    tau = brentq(h_final, tau_min, hi, xtol=XTOL)
    vs = v_s_of(tau)
    ts = (v0 - vs) / g
    hs = h0 - (vs**2 - v0**2) / (2.0 * g)
    tf = ts + tau
    mf = m0 * (1.0 - c * tau)
    lvf = k * u_max * mf / (u_max - g * mf)
    A = g * lvf / (vs - g * tau)

    def mass(t):
        return m0 if t <= ts else m0 * (1.0 - c * (t - ts))

    def phi(t):
        if t <= ts:
            return -A * (t - ts) / m0
        return -A * math.log(m0 / mass(t)) / (k * u_max)

    def state(t):
        if t <= ts:
            return np.array([h0 + v0 * t - g * t**2 / 2, v0 - g * t, m0])
        s = t - ts
        lg = math.log1p(-c * s)
        return np.array([hs + vs * s - g * s**2 / 2 + (s + (1 - c * s) * lg / c) / k,
                         vs - g * s - lg / k, m0 * (1 - c * s)])

    def costate(t):
        lv = lvf + A * (tf - t)
        return np.array([A, lv, (lv / mass(t) - phi(t)) / k])

    return {
        "tf": tf,
        "cost": -mf,
        "costate0": _floats(costate(0.0)),
        "costate_final": _floats(costate(tf)),
        "initial_state": [float(h0), float(v0), float(m0)],
        "final_state": [0.0, 0.0, mf],
        "switching_times": [ts],
        "structure": ["u = 0 (free fall)", "u = u_max"],
        "hamiltonian": 0.0,
        "ts": ts,
        "thrust_duration": tau,
        "final_mass": mf,
        "switch_state": [hs, vs, float(m0)],
        "state": state,
        "costate": costate,
        "control": lambda t: 0.0 if t < ts else u_max,
        "switching_function": phi,
    }


# --------------------------------------------------------------------------------------------
# 5. lq_terminal (Kirk-style free-final-state LQ with a terminal penalty)
# --------------------------------------------------------------------------------------------

LQ_A = np.array([[0.0, 1.0], [0.0, -1.0]])
LQ_B = np.array([0.0, 1.0])


def lq_terminal(w: float = 1.0, tf: float = 2.0, x1T: float = 5.0, x2T: float = 2.0, x10: float = 0.0,
                x20: float = 0.0) -> dict:
    """Free-final-state LQ problem with a terminal penalty (linear solve with expm).

    In the style of D. E. Kirk, Optimal Control Theory: An Introduction (Prentice-Hall 1970;
    Dover 2004), Sec. 5.1 (the system x1' = x2, x2' = -x2 + u on [0, 2] with the target (5, 2)):
        x1' = x2, x2' = -x2 + u, u in R, x(0) = (x10, x20), tf fixed, x(tf) free,
        min J = w/2 [(x1(tf) - x1T)^2 + (x2(tf) - x2T)^2] + 1/2 int_0^tf u^2 dt.
    H = l1 x2 + l2 (-x2 + u) - u^2/2, u = l2; l1' = 0, l2' = -l1 + l2;
    transversality l(tf) = -w (x(tf) - xT).  z = (x, l) solves z' = M z, M = [[A, B B^T],
    [0, -A^T]], so z(tf) = expm(M tf) z(0) and the transversality condition is a 2x2 linear
    system for l(0).  Cost: d(l.x)/dt = u^2 along extremals, so
        J = (l(tf).x(tf) - l(0).x(0))/2 + w/2 |x(tf) - xT|^2.
    Extra key: 'integral_cost' (1/2 int u^2).
    """
    if w <= 0 or tf <= 0:
        raise ValueError("need w > 0, tf > 0")
    M = np.zeros((4, 4))
    M[:2, :2] = LQ_A
    M[:2, 2:] = np.outer(LQ_B, LQ_B)
    M[2:, 2:] = -LQ_A.T
    x0 = np.array([x10, x20], float)
    xT = np.array([x1T, x2T], float)
    E = expm(M * tf)
    # l(tf) + w x(tf) = w xT with x(tf) = Exx x0 + Exl l0, l(tf) = Elx x0 + Ell l0 (Elx = 0)
    Exx, Exl, Elx, Ell = E[:2, :2], E[:2, 2:], E[2:, :2], E[2:, 2:]
    lhs = Ell + w * Exl
    rhs = w * xT - (Elx + w * Exx) @ x0
    l0 = np.linalg.solve(lhs, rhs)
    z0 = np.concatenate([x0, l0])
    zf = E @ z0
    xf, lf = zf[:2], zf[2:]
    integral = 0.5 * (lf @ xf - l0 @ x0)
    cost = integral + 0.5 * w * float((xf - xT) @ (xf - xT))

    def z(t):
        return expm(M * t) @ z0

    ham = float(l0[0] * x0[1] + l0[1] * (-x0[1]) + 0.5 * l0[1] ** 2)
    return {
        "tf": float(tf),
        "cost": float(cost),
        "integral_cost": float(integral),
        "costate0": _floats(l0),
        "costate_final": _floats(lf),
        "initial_state": _floats(x0),
        "final_state": _floats(xf),
        "switching_times": [],
        "structure": ["interior (u = lambda2)"],
        "hamiltonian": ham,
        "state": lambda t: z(t)[:2],
        "costate": lambda t: z(t)[2:],
        "control": lambda t: float(z(t)[3]),
    }


# --------------------------------------------------------------------------------------------
# 6. harmonic_lq
# --------------------------------------------------------------------------------------------

def harmonic_lq(T: float = 4.0) -> dict:
    """x' = u, u in R, min 1/2 int_0^T (u^2 - x^2) dt, x(0) = 0, x(T) = 1 (closed form).

    H = l u - (u^2 - x^2)/2, u = l, l' = -x: x'' = -x, so x = sin t / sin T, l = cos t / sin T,
    l(0) = 1/sin T, J = cot(T)/2, H = 1/(2 sin^2 T).  Jacobi field (variation of l(0)):
    dx = sin t, zero first at the conjugate time t_c = pi (independent of T).  For T < pi the
    second variation int (dv'^2 - dv^2) is positive definite (Wirtinger) and, the problem being
    quadratic, the extremal is the global minimum; for T > pi it is not a local minimum
    (J is unbounded below).  T must not be a multiple of pi.
    Extra keys: 'conjugate_time', 'local_minimum'.
    Defaults (T = 4): J = cot(4)/2 = 0.4318..., l(0) = 1/sin 4 = -1.3213....
    """
    if T <= 0:
        raise ValueError(f"T must be > 0, got {T}")
    s = math.sin(T)
    if abs(s) < 1e-8:
        raise ValueError(f"T = {T} is (close to) a multiple of pi: no extremal reaches x(T) = 1")
    return {
        "tf": float(T),
        "cost": 0.5 * math.cos(T) / s,
        "costate0": [1.0 / s],
        "costate_final": [math.cos(T) / s],
        "initial_state": [0.0],
        "final_state": [1.0],
        "switching_times": [],
        "structure": ["interior (u = lambda)"],
        "hamiltonian": 0.5 / s**2,
        "conjugate_time": math.pi,
        "local_minimum": bool(T < math.pi),
        "state": lambda t: np.array([math.sin(t) / s]),
        "costate": lambda t: np.array([math.cos(t) / s]),
        "control": lambda t: math.cos(t) / s,
    }


# --------------------------------------------------------------------------------------------
# 7. double_integrator (minimum time to the origin)
# --------------------------------------------------------------------------------------------

def double_integrator(b: float = 1.0, x10: float = -1.0) -> dict:
    """Minimum-time double integrator x1' = x2, x2' = u, |u| <= b, (x10, 0) -> (0, 0).

    Bang-bang with one switch: sigma = sign(-x10), u = sigma b on [0, ts], -sigma b on [ts, tf],
    ts = sqrt(|x10|/b), tf = 2 ts.  H = l1 x2 + l2 u - 1, l1 const, l2 = l2(0) - l1 t; phi = l2
    vanishes at ts and H(0) = l2(0) sigma b - 1 = 0: l2(0) = sigma/b, l1 = sigma/(b ts).
    Defaults: tf = 2, switch at 1, lambda(0) = (1, 1), lambda(tf) = (1, -1).
    """
    if b <= 0 or x10 == 0:
        raise ValueError("need b > 0 and x10 != 0")
    sg = 1.0 if x10 < 0 else -1.0
    ts = math.sqrt(abs(x10) / b)
    tf = 2.0 * ts
    l1, l20 = sg / (b * ts), sg / b

    def state(t):
        if t <= ts:
            return np.array([x10 + sg * b * t**2 / 2, sg * b * t])
        s = tf - t
        return np.array([-sg * b * s**2 / 2, sg * b * s])

    def costate(t):
        return np.array([l1, l20 - l1 * t])

    return {
        "tf": tf,
        "cost": tf,
        "costate0": [l1, l20],
        "costate_final": [l1, l20 - l1 * tf],
        "initial_state": [float(x10), 0.0],
        "final_state": [0.0, 0.0],
        "switching_times": [ts],
        "structure": ["u = +b", "u = -b"] if sg > 0 else ["u = -b", "u = +b"],
        "hamiltonian": 0.0,
        "state": state,
        "costate": costate,
        "control": lambda t: sg * b if t < ts else -sg * b,
    }


# --------------------------------------------------------------------------------------------
# 8. singular_tracking
# --------------------------------------------------------------------------------------------

def singular_tracking_rhs(y, u, a):
    """State-costate field of singular_tracking: y = (x1, x2, l1, l2), control u."""
    x1, x2, l1, l2 = y
    e = x2 - a * math.sin(x1)
    return [1.0 - e * e, u, -2.0 * a * e * math.cos(x1) * l1, 2.0 * e * l1]


def singular_tracking(a: float = 0.5, b: float = 1.0, L: float = 3.0, e0: float = 0.5,
                      ef: float = 0.5) -> dict:
    """Minimum time along x2 = a sin x1 (pmp_shoot.models.singular_tracking), by solve_ivp.

    x1' = 1 - e^2, x2' = u, e = x2 - a sin x1, |u| <= b, (0, e0) -> (L, a sin L + ef), min tf.
    H = l1 (1 - e^2) + l2 u - 1, l1' = -2 a e cos(x1) l1, l2' = 2 e l1, phi = l2.
    Bang-singular-bang: u = -b sign(e0) until e = 0 (event), the singular arc e = 0 (x1' = 1,
    u = a cos x1, l = (1, 0) by phi = 0 and H = 0), u = +b sign(ef) from e = 0 to the target
    (found backwards from the target with an event).  The singular arc lasts x1b - x1a.
    The costate is integrated backwards from l(t1) = (1, 0) to get l(0), forwards from
    l(t2) = (1, 0) to get l(tf).  Needs b > a (u_sing admissible, e monotone on the bang arcs).
    Extra keys: 'junction_states' ([x(t1), x(t2)]), 'integral_e2' (int e^2 dt = tf - L).
    """
    if b <= a or a < 0:
        raise ValueError(f"need 0 <= a < b, got a = {a}, b = {b}")
    if abs(e0) >= 1 or abs(ef) >= 1 or L <= 0:
        raise ValueError("need |e0|, |ef| < 1 and L > 0")
    opts = dict(method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True)

    def e_event(t, y):
        return y[1] - a * math.sin(y[0])
    e_event.terminal = True

    # arc 1 forward from (0, e0)
    u1 = -b * np.sign(e0)
    if e0 != 0:
        s1 = solve_ivp(lambda t, y: singular_tracking_rhs([*y, 0.0, 0.0], u1, a)[:2], (0.0, 50.0),
                       [0.0, e0], events=e_event, **opts)
        t1 = float(s1.t_events[0][0])
        xa = s1.y_events[0][0]
    else:
        t1, xa = 0.0, np.array([0.0, 0.0])
    # arc 3 backward from the target (reversed time r = tf - t)
    u3 = b * np.sign(ef)
    xT = np.array([L, a * math.sin(L) + ef])
    if ef != 0:
        s3 = solve_ivp(lambda r, y: [-v for v in singular_tracking_rhs([*y, 0.0, 0.0], u3, a)[:2]],
                       (0.0, 50.0), xT, events=e_event, **opts)
        tau3 = float(s3.t_events[0][0])
        xb = s3.y_events[0][0]
    else:
        tau3, xb = 0.0, xT.copy()
    x1a, x1b = float(xa[0]), float(xb[0])
    if x1b < x1a:
        raise ValueError("the two bang arcs overlap: no bang-singular-bang extremal")
    t2 = t1 + (x1b - x1a)
    tf = t2 + tau3
    # costates: backward on arc 1 from l(t1) = (1, 0), forward on arc 3 from l(t2) = (1, 0)
    ya = np.array([x1a, a * math.sin(x1a), 1.0, 0.0])
    c1 = solve_ivp(lambda t, y: singular_tracking_rhs(y, u1, a), (t1, 0.0), ya, **opts)
    yb = np.array([x1b, a * math.sin(x1b), 1.0, 0.0])
    c3 = solve_ivp(lambda t, y: singular_tracking_rhs(y, u3, a), (t2, tf), yb, **opts)
    lam0 = c1.y[2:, -1]
    lamf = c3.y[2:, -1]

    def full(t):
        if t <= t1:
            return c1.sol(t)
        if t <= t2:
            x1 = x1a + (t - t1)
            return np.array([x1, a * math.sin(x1), 1.0, 0.0])
        return c3.sol(t)

    def control(t):
        if t < t1:
            return float(u1)
        if t < t2:
            return a * math.cos(x1a + (t - t1))
        return float(u3)

    return {
        "tf": tf,
        "cost": tf,
        "costate0": _floats(lam0),
        "costate_final": _floats(lamf),
        "initial_state": [0.0, float(e0)],
        "final_state": _floats(xT),
        "switching_times": [t1, t2],
        "structure": ["u = -b" if u1 < 0 else "u = +b", "singular u = a cos x1",
                      "u = +b" if u3 > 0 else "u = -b"],
        "hamiltonian": 0.0,
        "junction_states": [[x1a, a * math.sin(x1a)], [x1b, a * math.sin(x1b)]],
        "integral_e2": tf - L,
        "state": lambda t: full(t)[:2],
        "costate": lambda t: full(t)[2:],
        "control": control,
    }


ALL = {
    "double_integrator_energy": double_integrator_energy,
    "double_integrator_free_speed": double_integrator_free_speed,
    "turnpike": turnpike,
    "lunar_landing": lunar_landing,
    "lq_terminal": lq_terminal,
    "harmonic_lq": harmonic_lq,
    "double_integrator": double_integrator,
    "singular_tracking": singular_tracking,
}


# --------------------------------------------------------------------------------------------
# 9. saturated_energy
# --------------------------------------------------------------------------------------------

def saturated_energy(c: float = 3.0, u_max: float = 1.0, tf: float = 2.0) -> dict:
    """Energy-optimal push with a saturating actuator (closed form).

    x' = -x + u, u in [0, u_max], x(0) = 0, tf fixed, min 1/2 int u^2 dt - c x(tf), x(tf) free.
    H = l (-x + u) - u^2/2, u = clip(l, 0, u_max); l' = l, l(tf) = -dg/dx = c, so
    l = c e^(t - tf) > 0 and u = l until t_s = tf + ln(u_max/c) (if c > u_max), u_max after:
        x = (c/2) (e^(t - tf) - e^(-t - tf))                   on [0, t_s],
        x = u_max + (x(t_s) - u_max) e^(-(t - t_s))             on [t_s, tf],
        J = (c^2/4) (e^(2 (t_s - tf)) - e^(-2 tf)) + u_max^2 (tf - t_s)/2 - c x(tf).
    Defaults: t_s = 2 - ln 3.  An example made for the gallery (smooth and saturated arcs).
    """
    if not (c > u_max > 0 and tf > 0):
        raise ValueError("need c > u_max > 0 and tf > 0 (a saturated arc)")
    ts = tf + math.log(u_max / c)
    if ts <= 0:
        raise ValueError("saturated from the start: choose c < u_max e^tf")

    def state(t):
        if t <= ts:
            return [0.5 * c * (math.exp(t - tf) - math.exp(-t - tf))]
        xs = 0.5 * c * (math.exp(ts - tf) - math.exp(-ts - tf))
        return [u_max + (xs - u_max) * math.exp(-(t - ts))]

    xT = state(tf)[0]
    cost = 0.25 * c * c * (math.exp(2 * (ts - tf)) - math.exp(-2 * tf)) + 0.5 * u_max ** 2 * (tf - ts) - c * xT
    lam0 = c * math.exp(-tf)
    return {"tf": tf, "cost": cost, "costate0": [lam0], "costate_final": [c], "initial_state": [0.0],
            "final_state": [xT], "switching_times": [ts], "structure": ["smooth", "saturated"],
            "hamiltonian": None, "state": state, "costate": lambda t: [c * math.exp(t - tf)],
            "control": lambda t: [min(c * math.exp(t - tf), u_max)]}


ALL["saturated_energy"] = saturated_energy


# --------------------------------------------------------------------------------------------
# 10. bratu (a fold)
# --------------------------------------------------------------------------------------------

def _bratu_c(theta: float) -> float:
    """c(theta) = theta^2 / (2 cosh^2(theta/4)): the parameter of the solution with theta."""
    return theta * theta / (2.0 * math.cosh(theta / 4) ** 2)


def bratu_fold() -> tuple[float, float]:
    """(theta*, c*): the maximum of c(theta), where dc/dtheta = 0 <=> theta tanh(theta/4) = 4
    (brentq on that relation)."""
    theta = brentq(lambda th: th * math.tanh(th / 4) - 4.0, 1.0, 10.0, xtol=XTOL)
    return theta, _bratu_c(theta)


def bratu(c: float = 1.0, branch: str = "lower") -> dict:
    """x' = u, u in R, min int_0^1 (u^2/2 - c e^x) dt, x(0) = x(1) = 0 (closed form).

    H = l u - u^2/2 + c e^x, u = l, l' = -c e^x: x'' = -c e^x (Bratu), solved by
    x(t) = -2 ln(cosh((t - 1/2) theta/2) / cosh(theta/4)) with theta = sqrt(2c) cosh(theta/4)
    (two roots for 0 < c < c*: ``branch`` "lower" (theta < theta*) or "upper"); x' = -theta
    tanh((t - 1/2) theta/2), so l(0) = theta tanh(theta/4) = -l(1);
    J = theta^2/2 - 4 theta tanh(theta/4); H = x'^2/2 + c e^x = l(0)^2/2 + c.
    The fold c* = max c(theta) (`bratu_fold`): 3.51383071912516.
    Extra keys: 'theta', 'fold_c', 'fold_theta', 'branch'.
    """
    th_star, c_star = bratu_fold()
    if not 0 < c < c_star:
        raise ValueError(f"need 0 < c < c* = {c_star:.14g}, got {c}")
    if branch == "lower":
        theta = brentq(lambda th: _bratu_c(th) - c, 0.0, th_star, xtol=XTOL)
    elif branch == "upper":
        hi = th_star
        while _bratu_c(hi) > c:
            hi *= 2.0
        theta = brentq(lambda th: _bratu_c(th) - c, th_star, hi, xtol=XTOL)
    else:
        raise ValueError(f"branch must be 'lower' or 'upper', got {branch!r}")
    k = theta * math.tanh(theta / 4)

    def state(t):
        return np.array([-2.0 * math.log(math.cosh((t - 0.5) * theta / 2) / math.cosh(theta / 4))])

    def costate(t):
        return np.array([-theta * math.tanh((t - 0.5) * theta / 2)])

    return {"tf": 1.0, "cost": theta * theta / 2 - 4 * k, "costate0": [k], "costate_final": [-k],
            "initial_state": [0.0], "final_state": [0.0], "switching_times": [], "structure": ["smooth"],
            "hamiltonian": k * k / 2 + c, "state": state, "costate": costate,
            "control": lambda t: float(costate(t)[0]), "theta": theta, "fold_c": c_star,
            "fold_theta": th_star, "branch": branch}


ALL["bratu"] = bratu


def bang_flow(rhs, phis, y0, T, tol=1e-13):
    """The flow on [0, T] of ``rhs(t, y, s)`` with bang controls of signs ``s``: solve_ivp (DOP853, rtol =
    atol = ``tol``) with the switching functions ``phis`` as terminal events, restarted at each with the
    sign flipped.  Returns (y(T), [(t, index), ...] of the switches)."""
    y, t = np.asarray(y0, float), 0.0
    s = [1.0 if p(y) >= 0 else -1.0 for p in phis]
    switches = []
    while t < T:
        events = []
        for i, p in enumerate(phis):
            def ev(tt, yy, *args, p=p):
                return p(yy)
            ev.terminal, ev.direction = True, (-1 if s[i] > 0 else 1)
            events.append(ev)
        sol = solve_ivp(rhs, (t, T), y, args=(s,), method="DOP853", rtol=tol, atol=tol, events=events)
        y, t = sol.y[:, -1], sol.t[-1]
        hit = [i for i, te in enumerate(sol.t_events) if len(te)]
        if not hit or t >= T:
            break
        for i in hit:
            s[i] = -s[i]
            switches.append((t, i))
    return y, switches


# --------------------------------------------------------------------------------------------
# 11. l1_double_integrator (L1 cost: bang-off-bang)
# --------------------------------------------------------------------------------------------

def l1_double_integrator(x1f: float = 1.0, tf: float = 3.0) -> dict:
    """Minimum-fuel (L1) double integrator, rest to rest (closed form).

    x1' = x2, x2' = u, |u| <= 1, min int_0^tf |u| dt, x(0) = (0, 0), x(tf) = (x1f, 0), tf fixed,
    with x1f > 0 and tf > 2 sqrt(x1f) (the minimum time).  H = l1 x2 + l2 u - |u| is maximized by
    u = +1 (l2 > 1), u = 0 (|l2| < 1), u = -1 (l2 < -1); l1 = c1 constant, l2 = c2 - c1 t affine,
    so the extremal is bang-off-bang, symmetric: u = 1 on [0, a], 0 on [a, tf - a], -1 after, with
    x1(tf) = a (tf - a) = x1f:

        a = (tf - sqrt(tf^2 - 4 x1f)) / 2,   J = 2 a,
        c1 = 2 / (tf - 2 a),   c2 = 1 + c1 a     (l2(a) = 1, l2(tf - a) = -1),   H = c2 - 1.

    The problem is convex (linear dynamics, convex cost and control set), so this normal extremal
    is the global minimum (its dual certificate is checked in tests/test_references.py).
    Defaults: a = (3 - sqrt 5)/2, J = 3 - sqrt 5, lambda(0) = (2/sqrt 5, 3/sqrt 5).
    Extra key: 'switching_function(t)' (|l2| - 1, the dead-zone margin, signed as l2 - sign(l2)).
    """
    if x1f <= 0 or tf * tf <= 4.0 * x1f:
        raise ValueError(f"need x1f > 0 and tf > 2 sqrt(x1f) (the minimum time), got x1f = {x1f}, tf = {tf}")
    a = 0.5 * (tf - math.sqrt(tf * tf - 4.0 * x1f))
    c1 = 2.0 / (tf - 2.0 * a)
    c2 = 1.0 + c1 * a
    t1, t2 = a, tf - a

    def state(t):
        if t <= t1:
            return np.array([t * t / 2, t])
        if t <= t2:
            return np.array([a * a / 2 + a * (t - t1), a])
        s = tf - t
        return np.array([x1f - s * s / 2, s])

    def costate(t):
        return np.array([c1, c2 - c1 * t])

    def control(t):
        return 1.0 if t < t1 else (0.0 if t < t2 else -1.0)

    return {
        "tf": float(tf),
        "cost": 2.0 * a,
        "costate0": [c1, c2],
        "costate_final": [c1, c2 - c1 * tf],
        "initial_state": [0.0, 0.0],
        "final_state": [float(x1f), 0.0],
        "switching_times": [t1, t2],
        "structure": ["u = +1", "u = 0", "u = -1"],
        "hamiltonian": c2 - 1.0,
        "state": state,
        "costate": costate,
        "control": control,
        "switching_function": lambda t: abs(c2 - c1 * t) - 1.0,
    }


ALL["l1_double_integrator"] = l1_double_integrator


# --------------------------------------------------------------------------------------------
# 12. ball_min_time (Euclidean-ball control, minimum time)
# --------------------------------------------------------------------------------------------

def ball_thrust(lr, lv0, gamma: float):
    """The field (t, y) -> (v, u) of the planar double integrator r'' = u with the ball-control
    maximizer u = gamma lambda_v / ||lambda_v||, lambda_v(t) = lv0 - lr t (lambda_r = lr constant);
    y = (rx, ry, vx, vy)."""
    lr, lv0 = np.asarray(lr, float), np.asarray(lv0, float)

    def rhs(t, y):
        lx, ly = lv0[0] - lr[0] * t, lv0[1] - lr[1] * t
        n = math.hypot(lx, ly)
        if n == 0.0:        # lambda_v = 0 (only ever at an iterate's split point): any u maximizes H
            return [y[2], y[3], 0.0, 0.0]
        return [y[2], y[3], gamma * lx / n, gamma * ly / n]
    return rhs


class _Pieces:
    """Two solve_ivp solutions end to end, seen as one (``y[:, -1]``, ``sol(t)``)."""

    def __init__(self, first, second, t_split):
        self.first, self.second, self.t_split = first, second, t_split
        self.y = second.y

    def sol(self, t):
        t = np.asarray(t, float)
        return np.where(t <= self.t_split, self.first.sol(t), self.second.sol(t))


def _ball_arc(lr, lv0, gamma, ta, tb, y0):
    """The thrust arc on [ta, tb] by solve_ivp DOP853.  lambda_v(t) = lv0 - lr t is closest to 0
    at t* = lv0.lr / lr.lr, where the direction u = gamma lambda_v/||lambda_v|| turns fastest (and
    jumps if lambda_v passes through 0, which an iterate of the shooting may do): the arc is
    integrated in two pieces split at t* when t* lies inside, so the integrator never steps across it."""
    lr, lv0, y0 = np.asarray(lr, float), np.asarray(lv0, float), np.asarray(y0, float)

    def piece(a, b, y):
        sol = solve_ivp(ball_thrust(lr, lv0, gamma), (a, b), y, method="DOP853", rtol=RTOL, atol=ATOL,
                        dense_output=True)
        if not sol.success:
            raise RuntimeError(sol.message)
        return sol

    ts = float(lv0 @ lr / (lr @ lr)) if lr @ lr > 0 else ta
    if not ta < ts < tb:
        return piece(ta, tb, y0)
    first = piece(ta, ts, y0)
    return _Pieces(first, piece(ts, tb, first.y[:, -1]), ts)


def _least_squares(S, guess, lower, upper):
    from scipy.optimize import least_squares

    res = least_squares(S, guess, bounds=(lower, upper), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return res.x, float(np.abs(res.fun).max())


def ball_min_time(gamma: float = 1.0, guess=None) -> dict:
    """Minimum time of the planar double integrator with a Euclidean-ball control (scipy shooting).

    r'' = u in R^2, ||u|| <= gamma; states (rx, ry, vx, vy); r(0) = (0, 0), v(0) = (0, 1),
    r(tf) = (1, 0), v(tf) = (0, 0), min tf (L = 1).  H = l_r . v + l_v . u - 1 is maximized on the
    ball by u = gamma l_v / ||l_v|| (l_v != 0); l_r' = 0, l_v' = -l_r, so l_v(t) = l_v(0) - l_r t
    (affine) and the control always saturates the ball (no singular arc unless l_v vanishes, which
    the result excludes: 'min_norm_lambda_v').  Free tf: H(tf) = 0, hence H == 0; with v(tf) = 0
    this is gamma ||l_v(tf)|| = 1.
    Shooting: unknowns (lambda(0), tf), equations r(tf), v(tf) reached and H(0) = 0, i.e.
    l_r . v(0) + gamma ||l_v(0)|| = 1, solved by scipy least_squares (tf > 0) from a generic
    guess, the state flow by solve_ivp DOP853 at rtol = atol = 1e-12.  costate0 is in the state
    order (l_rx, l_ry, l_vx, l_vy).  Defaults: tf = 2.75274818262.
    ``guess`` (lambda(0), tf) replaces the generic starting guess (to test that the result does
    not depend on it).  Extra keys: 'residual', 'min_norm_lambda_v' (its minimum over [0, tf]),
    'thrust_angle(t)' (radians).
    """
    if gamma <= 0:
        raise ValueError(f"gamma must be > 0, got {gamma}")
    x0 = np.array([0.0, 0.0, 0.0, 1.0])
    xT = np.array([1.0, 0.0, 0.0, 0.0])

    def S(z):
        lr, lv0, T = z[:2], z[2:4], z[4]
        y = _ball_arc(lr, lv0, gamma, 0.0, T, x0).y[:, -1]
        return [*(y - xT), lr @ x0[2:] + gamma * math.hypot(*lv0) - 1.0]

    guess = np.array([1.0, -1.0, 1.0, -1.0, 3.0 / math.sqrt(gamma)] if guess is None else guess, float)
    z, res = _least_squares(S, guess, [-np.inf] * 4 + [1e-6], [np.inf] * 5)
    if res > 1e-11:
        raise RuntimeError(f"ball_min_time: the shooting did not converge (residual {res:.1e})")
    lr, lv0, T = z[:2], z[2:4], float(z[4])
    sol = _ball_arc(lr, lv0, gamma, 0.0, T, x0)
    # ||l_v|| along [0, T]: its minimum over the segment (a convex quadratic in t)
    tmin = min(max(float(lv0 @ lr / (lr @ lr)), 0.0), T) if lr @ lr > 0 else 0.0
    min_norm = math.hypot(*(lv0 - lr * tmin))
    if min_norm < 1e-6:
        raise RuntimeError("ball_min_time: lambda_v passes through 0 (the maximizer is not defined)")

    def costate(t):
        return np.array([lr[0], lr[1], *(lv0 - lr * t)])

    def control(t):
        lv = lv0 - lr * t
        return gamma * lv / math.hypot(*lv)

    return {
        "tf": T,
        "cost": T,
        "costate0": _floats(z[:4]),
        "costate_final": _floats(costate(T)),
        "initial_state": _floats(x0),
        "final_state": _floats(xT),
        "switching_times": [],
        "structure": ["||u|| = gamma (u = gamma lambda_v/||lambda_v||)"],
        "hamiltonian": 0.0,
        "residual": res,
        "min_norm_lambda_v": min_norm,
        "state": lambda t: sol.sol(t),
        "costate": costate,
        "control": control,
        "thrust_angle": lambda t: math.atan2(*(lv0 - lr * t)[::-1]),
    }


ALL["ball_min_time"] = ball_min_time


# --------------------------------------------------------------------------------------------
# 13. time_varying_gain (explicit time)
# --------------------------------------------------------------------------------------------

def time_varying_gain(xf: float = 1.0, tf: float = 1.0) -> dict:
    """x' = t u, u in R, min 1/2 int_0^tf u^2 dt, x(0) = 0, x(tf) = xf, tf fixed (closed form).

    H = l t u - u^2/2 depends on t explicitly; u = l t (d2H/du2 = -1), l' = -dH/dx = 0, so l is
    constant and x(tf) = l tf^3/3: l = 3 xf / tf^3, J = l^2 tf^3 / 6 = 3 xf^2 / (2 tf^3).
    H(t) = l^2 t^2 / 2 is NOT constant (dH/dt = dH/dt|explicit = l u): 'hamiltonian' is None and
    'hamiltonian_at(t)' gives it.  Global minimum by Cauchy-Schwarz: int t u = xf forces
    int u^2 >= xf^2 / int t^2, with equality for u proportional to t.
    Defaults: lambda = 3, J = 3/2, u = 3 t, x = t^3.
    """
    if tf <= 0:
        raise ValueError(f"tf must be > 0, got {tf}")
    lam = 3.0 * xf / tf**3
    return {
        "tf": float(tf),
        "cost": lam * lam * tf**3 / 6.0,
        "costate0": [lam],
        "costate_final": [lam],
        "initial_state": [0.0],
        "final_state": [float(xf)],
        "switching_times": [],
        "structure": ["interior (u = lambda t)"],
        "hamiltonian": None,
        "hamiltonian_at": lambda t: lam * lam * t * t / 2.0,
        "state": lambda t: np.array([lam * t**3 / 3.0]),
        "costate": lambda t: np.array([lam]),
        "control": lambda t: lam * t,
    }


ALL["time_varying_gain"] = time_varying_gain


# --------------------------------------------------------------------------------------------
# 14. fuel_transfer (Euclidean-ball control, norm cost: thrust-coast-thrust)
# --------------------------------------------------------------------------------------------

def fuel_transfer(gamma: float = 1.0, tf: float = 3.0, vy0: float = 0.5, guess=None) -> dict:
    """Minimum-fuel planar transfer with a Euclidean-ball thrust (scipy shooting).

    r'' = u in R^2, ||u|| <= gamma; states (rx, ry, vx, vy); r(0) = (0, 0), v(0) = (0, vy0),
    r(tf) = (1, 0), v(tf) = (0, 0), tf fixed, min J = int_0^tf ||u|| dt.
    H = l_r . v + l_v . u - ||u||; over the ball its maximum is at u = gamma l_v/||l_v|| where
    ||l_v|| > 1 (thrust) and at u = 0 where ||l_v|| < 1 (coast): switching function
    ||l_v|| - 1.  l_r is constant, l_v(t) = l_v(0) - l_r t is affine, so ||l_v||^2 is a convex
    quadratic in t: at most two switches, and thrust-coast-thrust is the only structure with two.
    The thrust direction l_v/||l_v|| turns along the line l_v(t) (not through 0): the geometry is
    not collinear.  Shooting: unknowns lambda(0) (4) and the switching times t1 < t2, equations
    r(tf), v(tf) reached and ||l_v(t1)|| = ||l_v(t2)|| = 1, solved by scipy least_squares (0 <= t1,
    t2 <= tf) from a generic guess; thrust arcs by solve_ivp DOP853 at rtol = atol = 1e-12, the
    coast arc in closed form.  The result is checked to be that structure: ||l_v|| - 1 > 0 on
    [0, t1), < 0 on (t1, t2), > 0 on (t2, tf] (exactly those two zeros).  J = gamma (t1 + tf - t2).
    The problem is convex, so the extremal is the global minimum (the duality certificate
    J = max_p [p . d - gamma int max(0, ||l_v|| - 1)] is checked in tests/test_references.py).
    Defaults: J = 1.11821037421, switches 0.704146767, 2.585936388.
    ``guess`` (lambda(0), t1, t2) replaces the generic starting guess.
    Extra keys: 'residual', 'min_norm_lambda_v', 'switching_function(t)', 'thrust_angle(t)'.
    """
    if gamma <= 0 or tf <= 0:
        raise ValueError("need gamma > 0 and tf > 0")
    x0 = np.array([0.0, 0.0, 0.0, float(vy0)])
    xT = np.array([1.0, 0.0, 0.0, 0.0])

    def arcs(z):
        lr, lv0, t1, t2 = z[:2], z[2:4], z[4], z[5]
        s1 = _ball_arc(lr, lv0, gamma, 0.0, t1, x0)
        y1 = s1.y[:, -1]
        y2 = np.array([y1[0] + y1[2] * (t2 - t1), y1[1] + y1[3] * (t2 - t1), y1[2], y1[3]])
        s3 = _ball_arc(lr, lv0, gamma, t2, tf, y2)
        return s1, y1, y2, s3

    def S(z):
        lr, lv0, t1, t2 = z[:2], z[2:4], z[4], z[5]
        y = arcs(z)[3].y[:, -1]
        return [*(y - xT), math.hypot(*(lv0 - lr * t1)) - 1.0, math.hypot(*(lv0 - lr * t2)) - 1.0]

    guess = np.array([1.0, -1.0, 1.0, -1.0, tf / 4, 3 * tf / 4] if guess is None else guess, float)
    z, res = _least_squares(S, guess, [-np.inf] * 4 + [0.0, 0.0], [np.inf] * 4 + [tf, tf])
    if res > 1e-11:
        raise RuntimeError(f"fuel_transfer: the shooting did not converge (residual {res:.1e})")
    lr, lv0, t1, t2 = z[:2], z[2:4], float(z[4]), float(z[5])
    if not 0.0 < t1 < t2 < tf:
        raise ValueError(f"fuel_transfer: no thrust-coast-thrust extremal for these data (t1 = {t1}, t2 = {t2})")

    def phi(t):
        return math.hypot(*(lv0 - lr * t)) - 1.0

    # the zeros of ||l_v||^2 - 1 (a quadratic in t) are exactly t1 and t2, with the right signs
    qa, qb, qc = lr @ lr, -2.0 * (lv0 @ lr), lv0 @ lv0 - 1.0
    disc = qb * qb - 4.0 * qa * qc
    if qa <= 0 or disc <= 0:
        raise ValueError("fuel_transfer: ||lambda_v|| - 1 does not change sign twice")
    roots = sorted([(-qb - math.sqrt(disc)) / (2 * qa), (-qb + math.sqrt(disc)) / (2 * qa)])
    if abs(roots[0] - t1) > 1e-9 or abs(roots[1] - t2) > 1e-9 or not phi(0.0) > 0 or not phi(tf) > 0:
        raise ValueError("fuel_transfer: the switching function's zeros are not the switching times")
    tmin = -qb / (2 * qa)
    min_norm = math.hypot(*(lv0 - lr * tmin))
    s1, y1, y2, s3 = arcs(z)

    def state(t):
        if t <= t1:
            return s1.sol(t)
        if t <= t2:
            return np.array([y1[0] + y1[2] * (t - t1), y1[1] + y1[3] * (t - t1), y1[2], y1[3]])
        return s3.sol(t)

    def costate(t):
        return np.array([lr[0], lr[1], *(lv0 - lr * t)])

    def control(t):
        if t1 <= t < t2:
            return np.zeros(2)
        lv = lv0 - lr * t
        return gamma * lv / math.hypot(*lv)

    lvT = lv0 - lr * tf
    return {
        "tf": float(tf),
        "cost": gamma * (t1 + tf - t2),
        "costate0": _floats(z[:4]),
        "costate_final": [float(lr[0]), float(lr[1]), float(lvT[0]), float(lvT[1])],
        "initial_state": _floats(x0),
        "final_state": _floats(xT),
        "switching_times": [t1, t2],
        "structure": ["thrust (u = gamma lambda_v/||lambda_v||)", "coast (u = 0)",
                      "thrust (u = gamma lambda_v/||lambda_v||)"],
        # H = l_r . v + gamma (||l_v|| - 1)^+ , constant; at t = 0 on the thrust arc
        "hamiltonian": float(lr @ x0[2:] + gamma * phi(0.0)),
        "residual": res,
        "min_norm_lambda_v": min_norm,
        "state": state,
        "costate": costate,
        "control": control,
        "switching_function": phi,
        "thrust_angle": lambda t: math.atan2(*(lv0 - lr * t)[::-1]),
    }


ALL["fuel_transfer"] = fuel_transfer


# --------------------------------------------------------------------------------------------
# 15-18. path constraints: boundary arcs, a touch point, a mixed constraint (closed forms)
# --------------------------------------------------------------------------------------------

def bryson(l: float = 0.1) -> dict:  # noqa: E741 - the bound's name in Bryson and Ho
    """min 1/2 int_0^1 u^2, x1' = x2, x2' = u, x(0) = (0, 1), x(1) = (0, -1), x1 <= l (order 2).

    Bryson and Ho (1975), section 3.11.  l >= 1/4: inactive, u = -2, x1 = t - t^2.
    1/6 <= l <= 1/4: one touch point at 1/2; on [0, 1/2] x1 = t + b t^2 + c t^3 with
    x1(1/2) = l, x1'(1/2) = 0: c = 4 (1 - 4 l), b = -4 + 12 l; u = 2 b + 6 c t, mirrored after
    1/2; lambda2 = u (H_u = lambda2 - u = 0), lambda1 = -lambda2' = -6 c constant on each half:
    it jumps from -6c to +6c, by 48 (1 - 4 l) >= 0 (direct adjoining, lambda(t+) = lambda(t-) +
    nu grad g).  Cost 2 int_0^1/2 u^2 / 2.
    l <= 1/6: boundary arc [3 l, 1 - 3 l]; on [0, 3 l] x1 = l (1 - (1 - t / (3 l))^3), u =
    -(2 / (3 l)) (1 - t / (3 l)), lambda = (-2 / (9 l^2), u); on the arc u = 0 and (direct)
    lambda = 0, mu = 0; the jumps at entry and exit nu = 2 / (9 l^2); cost 4 / (9 l).
    The direct-adjoining costate on a boundary arc is 0 (lambda2 = u = 0 and lambda2' = -lambda1).
    """
    if l >= 0.25:
        return {"cost": 2.0, "costate0": [0.0, -2.0], "switching_times": [], "structure": ["inactive"],
                "control": lambda t: -2.0, "state": lambda t: np.array([t - t * t, 1 - 2 * t]), "tf": 1.0}
    if l >= 1.0 / 6.0:
        c, b = 4.0 * (1.0 - 4.0 * l), -4.0 + 12.0 * l

        def u(t):
            s = t if t <= 0.5 else 1.0 - t
            return 2 * b + 6 * c * s

        def state(t):
            s = t if t <= 0.5 else 1.0 - t
            x1 = s + b * s * s + c * s ** 3
            v = 1 + 2 * b * s + 3 * c * s * s
            return np.array([x1, v if t <= 0.5 else -v])

        cost = 2.0 * ((2 * b) ** 2 * 0.5 + 2 * (2 * b) * (6 * c) * 0.125 + (6 * c) ** 2 / 24.0) / 2.0
        return {"tf": 1.0, "cost": cost, "costate0": [-6.0 * c, 2.0 * b], "switching_times": [0.5],
                "structure": ["free", "touch", "free"], "jump": 48.0 * (1.0 - 4.0 * l), "control": u,
                "state": state}
    a = 3.0 * l

    def u(t):
        if t <= a:
            return -(2.0 / a) * (1.0 - t / a)
        if t >= 1.0 - a:
            return -(2.0 / a) * (1.0 - (1.0 - t) / a)
        return 0.0

    def state(t):
        if t <= a:
            return np.array([l * (1.0 - (1.0 - t / a) ** 3), (1.0 - t / a) ** 2])
        if t >= 1.0 - a:
            s = 1.0 - t
            return np.array([l * (1.0 - (1.0 - s / a) ** 3), -(1.0 - s / a) ** 2])
        return np.array([l, 0.0])

    return {"tf": 1.0, "cost": 4.0 / (9.0 * l), "costate0": [-2.0 / (9.0 * l * l), -2.0 / (3.0 * l)],
            "switching_times": [a, 1.0 - a], "structure": ["free", "boundary", "free"], "mu": 0.0,
            "jumps": [2.0 / (9.0 * l * l), 2.0 / (9.0 * l * l)], "control": u, "state": state}


def velocity_limited(v_max: float = 0.5, d: float = 2.0) -> dict:
    """min t_f, x1' = x2, x2' = u, |u| <= 1, (0, 0) -> (d, 0), x2 <= v_max (order 1), v_max^2 < d.

    Accelerate to v_max (u = 1 on [0, v_max]), cruise on the boundary (u = 0), brake (u = -1 on
    the last v_max): t_f = d / v_max + v_max.  With H = lambda1 x2 + lambda2 u - 1 = 0: lambda1
    is constant (= mu on the arc, direct adjoining: lambda2 = 0 there), the exit needs
    lambda2 = 0 (phi = 0: H continuous); on the braking arc lambda2 = -lambda1 (t - t_exit), and
    H(t_f) = -lambda2(t_f) - 1 = 0 gives lambda1 = 1 / v_max; on the first arc lambda2 =
    lambda1 (v_max - t): lambda(0) = (1 / v_max, 1).  mu = 1 / v_max, jumps 0 (order 1)."""
    if not v_max * v_max < d:
        raise ValueError("the speed limit is not reached: the answer is bang-bang")
    t1, t2 = v_max, d / v_max
    return {"tf": t2 + v_max, "cost": t2 + v_max, "costate0": [1.0 / v_max, 1.0], "switching_times": [t1, t2],
            "structure": ["bang+", "boundary", "bang-"], "mu": 1.0 / v_max, "jumps": [0.0, 0.0]}


def mixed_constraint_regulator(T: float = 2.0) -> dict:
    """min 1/2 int_0^T (x^2 + u^2), x' = u, x(0) = 1, x(T) free, u >= -x/2 (mixed, regular).

    On the boundary u = -x/2 from t = 0: x = e^{-t/2}; the closed-loop Hamiltonian
    H_b = -lambda x / 2 - 5 x^2 / 8 gives lambda' = lambda / 2 + 5 x / 4 (the costate of
    H - nu c with nu = H_u / c_u).  After the exit t1 (free, u continuous), u = lambda,
    lambda' = x, lambda(T) = 0: x = x1 cosh(T - t) / cosh(T - t1), and u(t1) = -x1 tanh(T - t1)
    = -x1 / 2 gives T - t1 = atanh(1/2).  On the arc lambda = C e^{t/2} - 5/4 e^{-t/2} with
    lambda(t1) = -x1 / 2: C = 3/4 e^{-t1}; nu = -(lambda + x/2) = 3/4 (e^{-t/2} - e^{t/2 - t1})
    >= 0 on [0, t1].  Cost 5/8 (1 - e^{-t1}) + x1^2 tanh(T - t1) / 2 = 5/8 (1 - e^{-t1}) +
    e^{-t1} / 4."""
    t1 = T - math.atanh(0.5)
    if t1 <= 0:
        raise ValueError("T must exceed atanh(1/2)")
    e = math.exp(-t1)

    def state(t):
        if t <= t1:
            return np.array([math.exp(-t / 2)])
        return np.array([math.exp(-t1 / 2) * math.cosh(T - t) / math.cosh(T - t1)])

    def costate(t):
        if t <= t1:
            return np.array([0.75 * e * math.exp(t / 2) - 1.25 * math.exp(-t / 2)])
        return np.array([-math.exp(-t1 / 2) * math.sinh(T - t) / math.cosh(T - t1)])

    return {"tf": float(T), "cost": 0.625 * (1 - e) + 0.25 * e, "costate0": [0.75 * e - 1.25],
            "switching_times": [t1], "structure": ["boundary", "free"], "state": state, "costate": costate,
            "nu": lambda t: 0.75 * (math.exp(-t / 2) - math.exp(t / 2 - t1)) if t <= t1 else 0.0}


#: the path-constrained problems (their dicts carry the keys that apply: no costate_final, H)
CONSTRAINED = {"bryson_boundary_arc": bryson, "bryson_touch_point": lambda **p: bryson(**{"l": 0.2, **p}),
               "velocity_limited_min_time": velocity_limited,
               "mixed_constraint_regulator": mixed_constraint_regulator}
