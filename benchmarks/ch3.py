"""The Chapter 3 nominal grid (thesis Section 3.4, Table 3.1) for the benchmarks.

Scenarios: 5 parameter sets (Table 3.1) × 2 valves (ε = ±0.1 L) × n frequency
ratios f/f_h, each simulated with the full model (ValveCylinderSystem) and the
simplified one (IncompressibleSystem + PiecewiseLinearValve, eq. 3.3) over the
time grid of a :class:`Grid` (input periods from rest, saved points per period,
e_∞ of Q_L over the last few periods; ``GRID`` is the suite's). Chamber volumes
are constant (eq. 3.5) and the stroke long (see ``STROKE``).

Also here: the same right-hand sides written in plain numpy (what a user would
write for ``scipy.integrate.solve_ivp``), in the kernel's scaled state units.
"""

import math
from dataclasses import dataclass

import numpy as np

import hydrajax as hj

L, ALPHA, PS, PR = 10e-3, 10e-6, 1.6e7, 3.7e5
BETA, AREA, VT, RIP, MASS = 6.1e8, 5.8e-4, 40e-6, 1.8e-11, 20.0
#: Piston stroke [m]. The Section 3.4 runs compare load flows and do not model
#: the stroke ends: from rest the piston drifts by up to ~2 v_max/ω, about 1 m for
#: set 4 at f/f_h = 0.02, so the benchmark cylinder is long and its chamber
#: volumes are frozen at V_t/2 (eq. 3.5, the assumption under which ω_h of eq. 3.9
#: is defined); Q_L then does not depend on x_p.
STROKE = 4.0
AMPLITUDE = 1.5 * L
RTOL, ATOL = 1e-8, 1e-10
MAX_STEPS = 200_000
VELOCITY_SCALE_RATE = 10.0  # as hydrajax.systems.valve_cylinder

#: Table 3.1: (name, mass factor, β factor, area factor, V_t factor).
TABLE_3_1 = (
    ("1 nominal", 1.0, 1.0, 1.0, 1.0),
    ("2 m/10, 10β", 0.1, 10.0, 1.0, 1.0),
    ("3 m/10, A/√10", 0.1, 1.0, 1 / math.sqrt(10), 1.0),
    ("4 10m, β/10", 10.0, 0.1, 1.0, 1.0),
    ("5 10m, 10V_t", 10.0, 1.0, 1.0, 10.0),
)


def scenarios(n_freq=48, sets=None, laps=(0.1 * L, -0.1 * L), ratio_range=(0.02, 1.0)):
    """Parameter rows of the grid: dict of arrays (one entry per scenario)."""
    sets = TABLE_3_1 if sets is None else sets
    ratios = np.geomspace(*ratio_range, n_freq) if n_freq > 1 else np.array([ratio_range[1]])
    rows = []
    for name, fm, fb, fa, fv in sets:
        m, beta, area, vt = MASS * fm, BETA * fb, AREA * fa, VT * fv
        w_h = 2 * area * math.sqrt(beta / (m * vt))  # eq. (3.9)
        for lap in laps:
            for r in ratios:
                rows.append((name, m, beta, area, vt, lap, r, r * w_h / (2 * np.pi), w_h))
    cols = list(zip(*rows))
    keys = ("set", "mass", "beta", "area", "vt", "lap", "ratio", "frequency", "omega_h")
    out = {k: np.asarray(c) for k, c in zip(keys, cols)}
    return out


def subset(sc, idx):
    return {k: v[idx] for k, v in sc.items()}


@dataclass(frozen=True)
class Grid:
    """The time grid of a Chapter 3 run.

    Attributes:
        periods: input periods simulated from rest (t = 0 to ``periods``/f).
        per_period: saved points per input period.
        metric_periods: the last periods, over which e_∞ (and any metric) is taken.
        save_window_only: the hydrajax runs save only that metric window (True) or
            the whole grid (False, dense saving).
    """

    periods: int = 10
    per_period: int = 200
    metric_periods: int = 2
    save_window_only: bool = True

    @property
    def window_points(self) -> int:
        """Saved points in the metric window (both ends included)."""
        return self.metric_periods * self.per_period + 1


#: The suite's grid: 10 periods, 200 points per period, e_∞ over the last 2.
GRID = Grid()


def time_grid(frequency, grid):
    """(n_scenarios, periods·per_period + 1) times [s] of ``grid``, t = 0 to the end,
    for input frequencies ``frequency`` [Hz]."""
    frequency = np.atleast_1d(frequency)
    u = np.linspace(0.0, grid.periods, grid.periods * grid.per_period + 1)
    return u[None, :] / frequency[:, None]


def save_grid(frequency, grid):
    """Save times [s] of the hydrajax runs: the metric window of ``time_grid``
    (the same numbers), or the whole grid unless ``grid.save_window_only``."""
    ts = time_grid(frequency, grid)
    return ts[:, -grid.window_points:] if grid.save_window_only else ts


def systems(sc):
    """(full, simplified) lists of hydrajax systems for the scenario rows."""
    full, simple = [], []
    for m, beta, area, vt, lap, f in zip(sc["mass"], sc["beta"], sc["area"], sc["vt"],
                                         sc["lap"], sc["frequency"]):
        sup = hj.Supply(PS, PR)
        cyl = hj.DoubleActingCylinder.symmetric(float(area), float(vt), STROKE, float(beta), RIP,
                                                constant_volume=True)
        load = hj.MassSpringDamper(float(m))
        ctrl = hj.OpenLoop(hj.Sine(AMPLITUDE, float(f)))
        valve = hj.UnifiedProportionalValve.symmetric(ALPHA, L, float(lap))
        full.append(hj.ValveCylinderSystem(valve, cyl, load, sup, ctrl))
        simple.append(hj.IncompressibleSystem(hj.PiecewiseLinearValve(ALPHA, L, float(lap), float(lap)),
                                              cyl, load, sup, ctrl))
    return full, simple


def e_inf(q_full, q_simple, grid):
    """max |Q_non − Q_sim| / max |Q_sim| over the metric window of ``grid`` (the last
    ``grid.window_points`` points of each row)."""
    q_full, q_simple = np.atleast_2d(q_full), np.atleast_2d(q_simple)
    last = slice(-grid.window_points, None)
    d = np.abs(q_full[:, last] - q_simple[:, last]).max(axis=1)
    return d / np.abs(q_simple[:, last]).max(axis=1)


# --- plain numpy right-hand sides (scaled states) --------------------------------

def full_scale():
    return np.array([STROKE / 2, STROKE / 2 * VELOCITY_SCALE_RATE, PS, PS])


def simple_scale():
    return np.array([STROKE / 2, STROKE / 2 * VELOCITY_SCALE_RATE])


def _phi(dp):
    return np.sign(dp) * np.sqrt(np.abs(dp))


def full_rhs_factory(mass, beta, area, vt, lap, frequency):
    """z' = f(t, z) of the full model (eqs. 2.4–2.9, 3.4) in scaled states, numpy."""
    s = full_scale()
    v0 = vt / 2
    w = 2 * np.pi * frequency

    def rhs(t, z):
        v, p1, p2 = z[1] * s[1], z[2] * s[2], z[3] * s[3]
        xv = AMPLITUDE * math.sin(w * t)
        a1s = min(max(xv + lap, 0.0), L)
        a1r = min(max(-xv + lap, 0.0), L)
        a2s = min(max(-xv + lap, 0.0), L)
        a2r = min(max(xv + lap, 0.0), L)
        q1 = ALPHA * (_sqrt_signed(PS - p1) * a1s - _sqrt_signed(p1 - PR) * a1r)
        q2 = ALPHA * (_sqrt_signed(PS - p2) * a2s - _sqrt_signed(p2 - PR) * a2r)
        leak = RIP * (p1 - p2)
        dp1 = beta / v0 * (q1 - (area * v + leak))
        dp2 = beta / v0 * (q2 + (area * v + leak))
        acc = area * (p1 - p2) / mass
        return np.array([v / s[0], acc / s[1], dp1 / s[2], dp2 / s[3]])

    return rhs


def _sqrt_signed(dp):
    return math.copysign(math.sqrt(abs(dp)), dp)


def simple_load_pressure(xv, v, area, lap):
    """P_L of the incompressible model (eq. 3.3 flow balance) by Brent's method."""
    from scipy.optimize import brentq  # scipy: optional (the bench extra)

    dp = PS - PR
    u1 = min(max(xv + lap, 0.0), L)
    u2 = min(max(-xv + lap, 0.0), L)

    def g(p):
        m1 = ALPHA * math.sqrt(max(dp - p, 0.0) / 2)
        m2 = ALPHA * math.sqrt(max(dp + p, 0.0) / 2)
        return m1 * u1 - m2 * u2 - area * v - RIP * p

    if g(-dp) <= 0:
        return -dp
    if g(dp) >= 0:
        return dp
    return brentq(g, -dp, dp, xtol=1e-13 * dp, rtol=4 * np.finfo(float).eps)


def simple_rhs_factory(mass, area, lap, frequency):
    s = simple_scale()
    w = 2 * np.pi * frequency

    def rhs(t, z):
        v = z[1] * s[1]
        xv = AMPLITUDE * math.sin(w * t)
        p_l = simple_load_pressure(xv, v, area, lap)
        return np.array([v / s[0], area * p_l / mass / s[1]])

    return rhs


def full_outputs(t, y_si, lap, frequency):
    """Q_L = (Q_1 + Q_2)/2 from SI states (n, 4) at times t (n,)."""
    xv = AMPLITUDE * np.sin(2 * np.pi * frequency * t)
    p1, p2 = y_si[:, 2], y_si[:, 3]
    a1s, a1r = np.clip(xv + lap, 0, L), np.clip(-xv + lap, 0, L)
    q1 = ALPHA * (_phi(PS - p1) * a1s - _phi(p1 - PR) * a1r)
    q2c = ALPHA * (_phi(PS - p2) * a1r - _phi(p2 - PR) * a1s)  # into chamber 2
    return (q1 - q2c) / 2


def simple_outputs(t, y_si, area, lap, frequency):
    xv = AMPLITUDE * np.sin(2 * np.pi * frequency * t)
    p_l = np.array([simple_load_pressure(a, b, area, lap) for a, b in zip(xv, y_si[:, 1])])
    return area * y_si[:, 1] + RIP * p_l
