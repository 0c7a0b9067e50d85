"""An independent right-hand side of one circuit, in plain numpy, for scipy's solve_ivp.

It shares no code with hydrajax. The circuit (the supply side of a servo rig):

    tank ──pump──▶ S ──line (3 segments)──▶ L ──orifice──▶ tank
                   ├──relief valve (first-order lag)──▶ tank
                   └──gas accumulator

States: P_S, P_L [Pa], the relief flow q_r [m³/s], the line flows q_1..q_3
[m³/s] and its two junction pressures p_1, p_2 [Pa]. Gauge pressures; the
accumulator's gas law uses absolute pressure.
"""

import math

import numpy as np

P = dict(
    beta=1.5e9, rho=870.0, mu=0.03,
    displacement=1.0e-5 / (2 * math.pi), speed=150.0, pump_leak=2.0e-13,
    cracking=10.0e6, gradient=2.4e-10, tau=5.0e-3,
    gas_volume=0.5e-3, precharge=5.0e6, n=1.4, p_atm=101325.0, precharge_width=1.0e4,
    v_s=1.0e-4, v_l=1.0e-5,
    length=2.0, diameter=0.012, segments=3,
    k_out=3.5e-8,
    p0=1.0e5,
)


def accumulator_compliance(p):
    """dV_fluid/dP of the gas law p V^n = const with the node pressure floored
    smoothly at the precharge, P~ = p0 + w ln(1 + exp((P − p0)/w)) (the
    documented law; w = 1e4 Pa)."""
    w = P["precharge_width"]
    z = (p - P["precharge"]) / w
    floored = P["precharge"] + w * np.logaddexp(0.0, z)
    slope = 1.0 / (1.0 + math.exp(-z)) if z > -700 else 0.0
    pa = floored + P["p_atm"]
    vg = P["gas_volume"] * ((P["precharge"] + P["p_atm"]) / pa) ** (1 / P["n"])
    return vg / (P["n"] * pa) * slope


def rhs(t, y):
    n = P["segments"]
    ps, pl, qr = y[0], y[1], y[2]
    q = y[3:3 + n]
    pin = y[3 + n:]
    area = math.pi * P["diameter"] ** 2 / 4
    ls = P["length"] / n
    pump = P["displacement"] * P["speed"] - P["pump_leak"] * ps
    relief_ss = P["gradient"] * max(ps - P["cracking"], 0.0)
    out = P["k_out"] * math.copysign(math.sqrt(abs(pl)), pl)
    c_s = (P["v_s"] + area * ls / 2) / P["beta"] + accumulator_compliance(ps)
    c_l = (P["v_l"] + area * ls / 2) / P["beta"]
    dps = (pump - qr - q[0]) / c_s
    dpl = (q[-1] - out) / c_l
    dqr = (relief_ss - qr) / P["tau"]
    p = np.concatenate([[ps], pin, [pl]])
    resistance = 128 * P["mu"] * ls / (math.pi * P["diameter"] ** 4)
    dq = (p[:-1] - p[1:] - resistance * q) * area / (P["rho"] * ls)
    dpin = P["beta"] / (area * ls) * (q[:-1] - q[1:])
    return np.concatenate([[dps, dpl, dqr], dq, dpin])


def initial_state():
    n = P["segments"]
    return np.concatenate([[P["p0"], P["p0"], 0.0], np.zeros(n), np.full(n - 1, P["p0"])])


#: The record shipped as ``sweeps/data/supply_rig_record.csv`` (the circuit of
#: ``sweeps/circuits/supply_rig.toml``): noise seed, samples, noise σ [Pa].
RECORD = dict(seed=3, samples=100, t_end=2.5, sigma=2.0e4)


def record():
    """(t [s], P_S [bar], P_L [bar]): the pressures at S and L from ``rhs`` (LSODA at
    rtol 1e-10) plus Gaussian noise of σ = RECORD["sigma"], as the CSV holds them."""
    from scipy.integrate import solve_ivp

    t = np.linspace(RECORD["t_end"] / RECORD["samples"], RECORD["t_end"], RECORD["samples"])
    sol = solve_ivp(rhs, (0.0, RECORD["t_end"]), initial_state(), method="LSODA", t_eval=t,
                    rtol=1e-10, atol=1e-12)
    assert sol.success
    rng = np.random.default_rng(RECORD["seed"])
    p_s = sol.y[0] + RECORD["sigma"] * rng.standard_normal(t.size)
    p_l = sol.y[1] + RECORD["sigma"] * rng.standard_normal(t.size)
    return t, p_s / 1e5, p_l / 1e5


def write_record(path):
    """Write :func:`record` as CSV (columns t, P_S, P_L; pressures in bar)."""
    t, p_s, p_l = record()
    with open(path, "w") as f:
        f.write("t,P_S,P_L\n")
        for row in zip(t, p_s, p_l):
            f.write(",".join(f"{v:.10g}" for v in row) + "\n")
