"""An independent simulator of the servovalve blocked-port bench tests (plain numpy/scipy,
sharing no code with ``hydrajax``).

The valve is the symmetric Chapter 4 leakage valve written from the thesis: a land of
signed opening z passes K a(z) sqrt(dp), a(z) = x_0 + z for z >= 0 and
x_0^2/(x_0 - k z) for z < 0 (eqs. 4.4-4.5). Port 1's supply land opens with +x, its
return land with -x; port 2 the other way. With both control ports blocked each port is
a fixed volume of capacitance C = V/beta:

    C dP_i/dt = K a(+/-x) sqrt(P_S - P_i) - K a(-/+x) sqrt(P_i - P_R),

integrated here by scipy's stiff BDF solver at tight tolerance with the input current
interpolated linearly between rows. The supply flow is the sum of the two supply-land
flows. With C = 0 the ports are at their steady pressures, computed here by brentq.
"""

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


def opening(z, x0, k):
    z = np.asarray(z, float)
    return np.where(z >= 0, x0 + z, x0 * x0 / (x0 - k * np.minimum(z, 0.0)))


def _land_flows(x, p, K, x0, k, ps, pr):
    sign = np.array([1.0, -1.0])
    a_s = opening(sign * x, x0, k)
    a_r = opening(-sign * x, x0, k)
    q_s = K * a_s * np.sqrt(np.clip(ps - p, 0.0, None))
    q_r = K * a_r * np.sqrt(np.clip(p - pr, 0.0, None))
    return q_s, q_r


def steady_pressures(x, K, x0, k, ps, pr=0.0):
    """Port pressures with no compliance, one root per port (brentq)."""
    out = []
    for i in range(2):
        def g(p):
            q_s, q_r = _land_flows(x, np.array([p, p]), K, x0, k, ps, pr)
            return q_s[i] - q_r[i]
        out.append(brentq(g, pr, ps, xtol=1e-9, rtol=1e-14))
    return np.array(out)


def blocked_port_curves(x, dt, K, x0, k, C, ps, pr=0.0, rtol=1e-10):
    """(Q_S, P_L) at the rows of ``x`` logged every ``dt`` seconds, from rest at the steady
    pressures of the first row."""
    x = np.asarray(x, float)
    t = np.arange(x.size) * dt
    p0 = steady_pressures(x[0], K, x0, k, ps, pr)
    if C == 0:
        p = np.array([steady_pressures(xi, K, x0, k, ps, pr) for xi in x])
    else:
        def rhs(tt, p):
            q_s, q_r = _land_flows(np.interp(tt, t, x), p, K, x0, k, ps, pr)
            return (q_s - q_r) / C
        sol = solve_ivp(rhs, (0.0, t[-1]), p0, t_eval=t, method="BDF", rtol=rtol,
                        atol=1e-6 * ps, max_step=dt)
        assert sol.success, sol.message
        p = sol.y.T
    q = np.array([_land_flows(xi, pi, K, x0, k, ps, pr)[0].sum() for xi, pi in zip(x, p)])
    return q, p[:, 0] - p[:, 1]


def lagged(u, dt, tau):
    """tau dy/dt = u - y, y(0) = u(0), with u linear between rows: exact solution of the
    linear ODE over each interval (no time-stepping error)."""
    u = np.asarray(u, float)
    y = np.empty_like(u)
    y[0] = u[0]
    if tau == 0:
        return u.copy()
    e = np.exp(-dt / tau)
    for n in range(1, u.size):
        s = (u[n] - u[n - 1]) / dt
        # y' = (u_{n-1} + s t - y)/tau over [0, dt]
        y[n] = u[n] - s * tau + (y[n - 1] - u[n - 1] + s * tau) * e
    return y
