"""An independent simulator of the diagnosis test rig: plain numpy and scipy, no hydrajax code.

It writes the records the hidden-effect tests diagnose, so that those tests are
not a closed world: its own arrangement of the same physics, its own
excitations and its own integrator, and a command that is *linear between
samples* (what a logger's samples say about it; hydrajax interpolates the
recorded command by a cubic spline, so the two disagree slightly, as any
record does).

Physics (thesis ch. 2, the valve's land law eq. (2.3); the Chapter 4 leakage
opening; one constant β per chamber unless air is entrained):

* spool x_s = x_cmd, or τ ẋ_s = x_cmd − x_s with a spool lag τ [s];
* land openings, ε the lap (> 0 underlap): supply → chamber 1 and chamber 2 →
  return open as clip(x_s + ε, 0, L); chamber 1 → return and supply →
  chamber 2 as clip(−x_s + ε, 0, L); with a leakage opening x_0 each land also
  passes x_0²/(x_0 + k·max(−z, 0)) where z is that land's signed opening;
* chamber flow q = α [√(P_S − P)·a_supply − √(P − P_R)·a_return] (signed roots);
* continuity V_1 Ṗ_1/β_1 = q_1 − A_1 v − R_ip (P_1 − P_2),
  V_2 Ṗ_2/β_2 = q_2 + A_2 v + R_ip (P_1 − P_2), V_1 = V_10 + A_1 x, V_2 = V_20 − A_2 x,
  1/β_i = 1/β + X/max(P_i, 1e5 Pa) with entrained air X;
* load m ẍ = A_1 P_1 − A_2 P_2 − μ tanh(v/v_s) − b v − k x (v_s = 2 mm/s, the
  rig's smoothed Coulomb law).

Integrated sample interval by sample interval (the command's corners are at
the samples) by ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

#: The test rig (the same numbers as ``hidden_effects.RIG``, written out here).
RIG = dict(PS=1e7, PR=0.0, alpha=2e-5, L=1e-3, A1=5e-4, A2=5e-4, V10=7e-5, V20=7e-5,
           stroke=0.2, beta=1e9, m=20.0, b=2000.0, k=0.0)
FRICTION_VELOCITY = 2e-3  # [m/s]
AIR_FLOOR = 1e5  # [Pa]
NOISE = {"x_p": 1e-6, "P_1": 2e4, "P_2": 2e4, "Q": 1e-6, "F": 10.0}
#: Hidden effects at the library's nominal strengths (SI): name -> parameters.
NOMINAL = {
    "valve_leakage": {"x0": 2e-5, "k": 0.3},
    "valve_lap": {"lap": -3e-5},
    "cylinder_leakage": {"R_ip": 2e-12},
    "coulomb_friction": {"mu": 200.0},
    "spool_dynamics": {"tau": 5e-3},
    "entrained_air": {"X_air": 2e-3},
}


def natural_frequency(rig=RIG) -> float:
    """Hydraulic natural frequency at mid-stroke [Hz], √(β(A_1²/V_10 + A_2²/V_20)/m)/2π."""
    r = rig
    return float(np.sqrt(r["beta"] * (r["A1"] ** 2 / r["V10"] + r["A2"] ** 2 / r["V20"])
                         / r["m"]) / (2 * np.pi))


def command(kind, t, rng, rig=RIG):
    """Spool command samples [m]: ``"multisine"`` (four lines 0.6–5.9 Hz, 0.2 L each)
    or ``"resonance"`` (those plus 0.6 and 0.9 of the natural frequency, 0.25 L each;
    the slow lines at 0.15 L), random phases, faded in over 50 ms."""
    L = rig["L"]
    f = [0.6, 1.7, 3.3, 5.9]
    a = [0.2 * L] * 4
    if kind == "resonance":
        fh = natural_frequency(rig)
        f, a = f + [0.6 * fh, 0.9 * fh], [0.15 * L] * 4 + [0.25 * L] * 2
    elif kind != "multisine":
        raise ValueError(kind)
    phases = rng.uniform(0, 2 * np.pi, len(f))
    x = sum(ai * np.sin(2 * np.pi * fi * t + ph) for ai, fi, ph in zip(a, f, phases))
    return x * (1 - np.exp(-t / 0.05))


def _root(dp):
    return np.sign(dp) * np.sqrt(np.abs(dp))


def _rhs(rig, fx, hidden, spool_command):
    """The vector field with the command ``spool_command(t)`` [m]."""
    r = rig
    lap = hidden.get("valve_lap", {}).get("lap", 0.0)
    x0 = hidden.get("valve_leakage", {}).get("x0", 0.0)
    kl = hidden.get("valve_leakage", {}).get("k", 0.3)
    rip = hidden.get("cylinder_leakage", {}).get("R_ip", 0.0)
    mu = hidden.get("coulomb_friction", {}).get("mu", 0.0)
    tau = hidden.get("spool_dynamics", {}).get("tau", 0.0)
    air = hidden.get("entrained_air", {}).get("X_air", 0.0)

    def land(z):
        a = np.clip(z + lap, 0.0, r["L"])
        if x0 > 0:
            a = a + x0 * x0 / (x0 + kl * max(-z, 0.0))
        return a

    def flows(spool, p1, p2):
        ps, pr = r["PS"], r["PR"]
        q1 = r["alpha"] * (_root(ps - p1) * land(spool) - _root(p1 - pr) * land(-spool))
        q2 = r["alpha"] * (_root(ps - p2) * land(-spool) - _root(p2 - pr) * land(spool))
        return q1, q2

    def f(t, y):
        x, v, p1, p2, xs = y
        u = spool_command(t)
        spool = xs if tau > 0 else u
        q1, q2 = flows(spool, p1, p2)
        leak = rip * (p1 - p2)
        v1, v2 = r["V10"] + r["A1"] * x, r["V20"] - r["A2"] * x
        c1 = 1 / r["beta"] + air / max(p1, AIR_FLOOR)
        c2 = 1 / r["beta"] + air / max(p2, AIR_FLOOR)
        force = (r["A1"] * p1 - r["A2"] * p2 - mu * np.tanh(v / fx) - r["b"] * v
                 - r["k"] * x)
        return [v, force / r["m"], (q1 - r["A1"] * v - leak) / (v1 * c1),
                (q2 + r["A2"] * v + leak) / (v2 * c2), (u - xs) / tau if tau > 0 else 0.0]

    def flow_and_force(u, y):
        """The line-A flow q_1 into chamber 1 [m³/s] and the rod force A_1 P_1 − A_2 P_2
        − μ tanh(v/v_s) [N] (a load cell between rod and load) at command u, state y."""
        x, v, p1, p2, xs = y
        q1, _ = flows(xs if tau > 0 else u, p1, p2)
        return q1, r["A1"] * p1 - r["A2"] * p2 - mu * np.tanh(v / fx)

    f.flow_and_force = flow_and_force
    return f


def simulate(kind, hidden=None, *, duration, rate, phase_seed=0, rig=RIG, between=None):
    """Noise-free samples ``(t, x_cmd, x_p, P_1, P_2)`` of the rig under ``kind``.

    ``between(t, u) -> callable``: the command between the samples (default: linear
    between neighbours; the integration restarts at every sample either way)."""
    t, u, out = simulate_states(kind, hidden, duration=duration, rate=rate,
                                phase_seed=phase_seed, rig=rig, between=between)
    return t, u, out[:, 0], out[:, 2], out[:, 3]


def flow_and_force(u, states, hidden=None, rig=RIG):
    """Noise-free line-A flow Q [m³/s] and rod force F [N] at the samples of
    :func:`simulate_states` (the command's samples ``u``, the states (n, 5))."""
    of = _rhs(rig, FRICTION_VELOCITY, hidden or {}, None).flow_and_force
    q, f = zip(*(of(ui, yi) for ui, yi in zip(u, states)))
    return np.asarray(q), np.asarray(f)


def simulate_states(kind, hidden=None, *, duration, rate, phase_seed=0, rig=RIG, between=None):
    """``(t, x_cmd, states)``: :func:`simulate` with every state (n, 5): x_p, ẋ_p, P_1,
    P_2, x_s. ``kind`` is an excitation of :func:`command` or the command's samples
    [m] themselves (an array with one value per sample, e.g. a designed excitation)."""
    hidden = hidden or {}
    t = np.arange(int(round(duration * rate))) / rate
    if isinstance(kind, str):
        u = command(kind, t, np.random.default_rng(1000 + phase_seed), rig)
    else:  # the command's samples, given
        u = np.asarray(kind, dtype=float)
        if u.shape != t.shape:
            raise ValueError(f"command samples: shape {u.shape}, expected {t.shape} "
                             f"({duration} s at {rate} Hz)")
    shape = between(t, u) if between is not None else None
    y = np.array([0.0, 0.0, 0.5 * (rig["PS"] + rig["PR"]), 0.5 * (rig["PS"] + rig["PR"]), u[0]])
    out = np.empty((t.size, 5))
    out[0] = y
    scale = np.array([1e-3, 1e-3, 1e5, 1e5, 1e-6])
    for i in range(t.size - 1):
        if shape is None:  # linear between samples i and i + 1
            def shape_i(s, t0=t[i], t1=t[i + 1], u0=u[i], u1=u[i + 1]):
                return u0 + (u1 - u0) * (s - t0) / (t1 - t0)
        else:
            shape_i = shape
        sol = solve_ivp(_rhs(rig, FRICTION_VELOCITY, hidden, shape_i),
                        (t[i], t[i + 1]), y, method="DOP853", rtol=1e-10, atol=1e-10 * scale)
        if not sol.success:
            raise RuntimeError(f"independent rig: {sol.message} at t = {t[i]}")
        y = sol.y[:, -1]
        out[i + 1] = y
    return t, u, out


def records(kind, hidden=None, seeds=(0,), *, duration, rate, phase_seed=0,
            flow_and_force_too=False):
    """One noisy record ``{"t", "xv", "xp", "P1", "P2"}`` per noise seed (one simulation);
    with ``flow_and_force_too`` also ``"Q"`` and ``"F"`` (:func:`flow_and_force`, noise
    drawn after the others', so the other columns are those of the record without)."""
    t, u, y = simulate_states(kind, hidden, duration=duration, rate=rate,
                              phase_seed=phase_seed)
    q, f = flow_and_force(u, y, hidden) if flow_and_force_too else (None, None)
    out = []
    for s in seeds:
        rng = np.random.default_rng(s)
        rec = {"t": t, "xv": u, "xp": y[:, 0] + rng.normal(0, NOISE["x_p"], t.size),
               "P1": y[:, 2] + rng.normal(0, NOISE["P_1"], t.size),
               "P2": y[:, 3] + rng.normal(0, NOISE["P_2"], t.size)}
        if flow_and_force_too:
            rec["Q"] = q + rng.normal(0, NOISE["Q"], t.size)
            rec["F"] = f + rng.normal(0, NOISE["F"], t.size)
        out.append(rec)
    return out


def write_csv(path, rec):
    """The record as the ``t,xv,xp,P1,P2`` CSV that ``hydrajax diagnose`` reads."""
    cols = np.column_stack([rec[k] for k in ("t", "xv", "xp", "P1", "P2")])
    np.savetxt(path, cols, delimiter=",", header="t,xv,xp,P1,P2", comments="", fmt="%.12g")
    return path
