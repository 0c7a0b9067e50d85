"""A compiled scalar floor: the Chapter 3 models integrated by numba with the
same Tsit5 tableau (read from diffrax) and the same step-size rule as diffrax's
``PIDController`` with its defaults (an I controller: safety 0.9, error order 5,
factor in [0.2, 10], RMS norm of y_err / (atol + rtol·max(|y_0|, |y_1|)),
Hairer's initial step). Save points are interpolated (cubic Hermite from the
FSAL end slopes), so they do not shorten steps, as in diffrax.

Parameters per scenario: p = (mass [kg], β [Pa], A [m²], V_t [m³], ε [m], f [Hz]).
States are the kernel's scaled states (ch3.full_scale / ch3.simple_scale).
"""

import math

import numba
import numpy as np
from diffrax._solver.tsit5 import _tsit5_tableau

import ch3

_C = np.asarray(_tsit5_tableau.c, float)
_A = np.zeros((7, 7))
for _i, _row in enumerate(_tsit5_tableau.a_lower):
    _A[_i + 1, :len(_row)] = _row
_B = np.asarray(_tsit5_tableau.b_sol, float)
_E = np.asarray(_tsit5_tableau.b_error, float)
_C7 = np.concatenate([[0.0], _C])

L, ALPHA, PS, PR, RIP, AMP = ch3.L, ch3.ALPHA, ch3.PS, ch3.PR, ch3.RIP, ch3.AMPLITUDE
FULL_SCALE = ch3.full_scale()
SIMPLE_SCALE = ch3.simple_scale()
_FS0, _FS1, _FS2 = FULL_SCALE[0], FULL_SCALE[1], FULL_SCALE[2]
DP = PS - PR


@numba.njit(inline="always")
def _clip(a):
    return min(max(a, 0.0), L)


@numba.njit(inline="always")
def _phi(d):
    return math.copysign(math.sqrt(abs(d)), d)


@numba.njit
def rhs_full(t, z, p, out):
    m, beta, area, vt, lap, f = p[0], p[1], p[2], p[3], p[4], p[5]
    v, p1, p2 = z[1] * _FS1, z[2] * _FS2, z[3] * _FS2
    xv = AMP * math.sin(2 * math.pi * f * t)
    a1s, a1r = _clip(xv + lap), _clip(-xv + lap)
    q1 = ALPHA * (_phi(PS - p1) * a1s - _phi(p1 - PR) * a1r)
    q2 = ALPHA * (_phi(PS - p2) * a1r - _phi(p2 - PR) * a1s)
    flow = area * v + RIP * (p1 - p2)
    k = beta / (0.5 * vt) / _FS2
    out[0] = v / _FS0
    out[1] = area * (p1 - p2) / m / _FS1
    out[2] = k * (q1 - flow)
    out[3] = k * (q2 + flow)


@numba.njit
def load_pressure(xv, v, area, lap):
    """P_L of eq. (3.3) balance: safeguarded Newton on the decreasing g(P_L)."""
    u1, u2 = _clip(xv + lap), _clip(-xv + lap)
    c = ALPHA / math.sqrt(2.0)

    def g(q):
        return c * math.sqrt(max(DP - q, 0.0)) * u1 - c * math.sqrt(max(DP + q, 0.0)) * u2 \
            - area * v - RIP * q

    if g(-DP) <= 0.0:
        return -DP
    if g(DP) >= 0.0:
        return DP
    lo, hi, q = -DP, DP, 0.0
    tol = 1e-13 * DP
    for _ in range(100):
        r1, r2 = math.sqrt(max(DP - q, 0.0)), math.sqrt(max(DP + q, 0.0))
        gq = c * r1 * u1 - c * r2 * u2 - area * v - RIP * q
        if gq == 0.0 or hi - lo <= tol:
            break
        if gq > 0:
            lo = q
        else:
            hi = q
        dg = -RIP
        if r1 > 0:
            dg -= 0.5 * c * u1 / r1
        if r2 > 0:
            dg -= 0.5 * c * u2 / r2
        newton = q - gq / dg if dg < 0 else lo - 1.0
        q = newton if lo < newton < hi else 0.5 * (lo + hi)
    return q


@numba.njit
def rhs_simple(t, z, p, out):
    m, area, lap, f = p[0], p[2], p[4], p[5]
    v = z[1] * SIMPLE_SCALE[1]
    xv = AMP * math.sin(2 * math.pi * f * t)
    out[0] = v / SIMPLE_SCALE[0]
    out[1] = area * load_pressure(xv, v, area, lap) / m / SIMPLE_SCALE[1]


@numba.njit
def _rms(e, y0, y1, rtol, atol):
    s = 0.0
    for i in range(e.shape[0]):
        w = atol + rtol * max(abs(y0[i]), abs(y1[i]))
        s += (e[i] / w) ** 2
    return math.sqrt(s / e.shape[0])


@numba.njit
def tsit5(rhs, z0, p, ts, rtol, atol, max_steps, A, B, E, C7):
    """Integrate from ts[0] to ts[-1]; returns (ys at ts, steps, accepted, n_rhs)."""
    n = z0.shape[0]
    k = np.zeros((7, n))
    y, y1, yt, err = z0.copy(), np.empty(n), np.empty(n), np.empty(n)
    ys = np.empty((ts.shape[0], n))
    ys[0] = z0
    t0, t_end = ts[0], ts[-1]
    nfev = 0
    # Hairer's initial step (diffrax _select_initial_step, error order 5).
    rhs(t0, y, p, k[0])
    nfev += 1
    d0 = d1 = 0.0
    for i in range(n):
        sc = atol + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (k[0, i] / sc) ** 2
    d0, d1 = math.sqrt(d0 / n), math.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    for i in range(n):
        yt[i] = y[i] + h0 * k[0, i]
    rhs(t0 + h0, yt, p, k[1])
    nfev += 1
    d2 = 0.0
    for i in range(n):
        d2 += ((k[1, i] - k[0, i]) / (atol + abs(y[i]) * rtol)) ** 2
    d2 = math.sqrt(d2 / n) / h0
    md = max(d1, d2)
    h1 = max(1e-6, h0 * 1e-3) if md <= 1e-15 else (0.01 / md) ** 0.2
    dt = min(100 * h0, h1)
    t = t0
    steps = accepted = 0
    j = 1
    while t < t_end and steps < max_steps:
        h = min(dt, t_end - t)
        for s in range(1, 7):
            for i in range(n):
                acc = 0.0
                for r in range(s):
                    acc += A[s, r] * k[r, i]
                yt[i] = y[i] + h * acc
            rhs(t + C7[s] * h, yt, p, k[s])
            nfev += 1
        for i in range(n):
            acc = 0.0
            ea = 0.0
            for r in range(7):
                acc += B[r] * k[r, i]
                ea += E[r] * k[r, i]
            y1[i] = y[i] + h * acc
            err[i] = h * ea
        steps += 1
        e = _rms(err, y, y1, rtol, atol)
        keep = e < 1.0
        inv = 1.0 / e if e > 0 else np.inf
        factor = 0.9 * inv ** 0.2
        factor = min(max(factor, 1.0 if keep else 0.2), 10.0 if keep else 0.9)
        if keep:
            # FSAL: k[6] is f(t + h, y1); save points in (t, t + h] by Hermite.
            t_new = t + h
            while j < ts.shape[0] and ts[j] <= t_new:
                th = (ts[j] - t) / h
                h00 = (1 + 2 * th) * (1 - th) ** 2
                h10 = th * (1 - th) ** 2
                h01 = th * th * (3 - 2 * th)
                h11 = th * th * (th - 1)
                for i in range(n):
                    ys[j, i] = h00 * y[i] + h10 * h * k[0, i] + h01 * y1[i] + h11 * h * k[6, i]
                j += 1
            t = t_new
            y[:] = y1
            k[0] = k[6]
            accepted += 1
        dt = h * factor
    return ys, steps, accepted, nfev


def solve(model, params, ts, rtol=ch3.RTOL, atol=ch3.ATOL, max_steps=ch3.MAX_STEPS):
    """One scenario: model 'full' or 'simple'; returns (scaled ys, steps, accepted, n_rhs)."""
    if model == "full":
        z0 = np.array([0.0, 0.0, 0.5 * (PS + PR), 0.5 * (PS + PR)]) / FULL_SCALE
        fn = rhs_full
    else:
        z0 = np.zeros(2)
        fn = rhs_simple
    return tsit5(fn, z0, np.asarray(params, float), np.asarray(ts, float), rtol, atol,
                 max_steps, _A, _B, _E, _C7)


def params_of(sc, i):
    return np.array([sc["mass"][i], sc["beta"][i], sc["area"][i], sc["vt"][i], sc["lap"][i],
                     sc["frequency"][i]])
