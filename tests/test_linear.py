"""Linearised hydraulics: Table 3.1 frequencies and the second-order model (3.9)–(3.11)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hydrajax as hj
from hydrajax.systems import velocity_transfer_function

from nominal import AREA, BETA, KC, L, MASS, RIP, SUPPLY, VT, full_system

# Table 3.1: (mass, beta, area, volume) multipliers and the tabulated ω_h [Hz]
TABLE_3_1 = {
    1: ((1, 1, 1, 1), 160),
    2: ((0.1, 10, 1, 1), 1600),
    3: ((0.1, 1, 10 ** -0.5, 1), 160),
    4: ((10, 0.1, 1, 1), 16),
    5: ((10, 1, 1, 10), 16),
}


@pytest.mark.parametrize("set_id", sorted(TABLE_3_1))
def test_table_3_1(set_id):
    (km, kb, ka, kv), f_h = TABLE_3_1[set_id]
    m, b, a, v = MASS * km, BETA * kb, AREA * ka, VT * kv
    w = hj.hydraulic_natural_frequency(a, b, m, v)
    z = hj.hydraulic_damping_ratio(a, b, m, v, RIP, KC)
    # the thesis rounds to two significant figures: 161.2 Hz -> 160, 0.599 -> 0.6
    assert float(w) / (2 * np.pi) == pytest.approx(f_h, rel=0.01)
    assert float(z) == pytest.approx(0.6, abs=0.005)
    # and every set has exactly the nominal ζ_h, and ω_h a power of ten times nominal
    z1 = hj.hydraulic_damping_ratio(AREA, BETA, MASS, VT, RIP, KC)
    w1 = hj.hydraulic_natural_frequency(AREA, BETA, MASS, VT)
    assert float(z) == pytest.approx(float(z1), rel=1e-12)
    assert float(w / w1) == pytest.approx(f_h / 160, rel=1e-12)


def _linearisation(lap):
    """Jacobian of the full constant-volume model at rest about null, and the
    valve's K_q, K_c there by autodiff of Q_L."""
    system = full_system(1.0, lap=lap, amplitude=0.0, constant_volume=True)
    y0 = system.initial_state()
    jac = jax.jacfwd(lambda y: system.vector_field(0.0, y))(y0)
    mid = y0[2]

    def q_load(x, p_l):
        q1, q2 = system.valve.port_flows(x, jnp.stack([mid + p_l / 2, mid - p_l / 2]), SUPPLY)
        return (q1 + q2) / 2

    kq = jax.grad(q_load, 0)(0.0, 0.0)
    kc = -jax.grad(q_load, 1)(0.0, 0.0)
    return np.asarray(jac), float(kq), float(kc)


def test_eigenvalues_match_second_order_model():
    # the load-pressure/velocity mode of the linearised full model has the
    # natural frequency and damping of (3.9), with K_c the valve's at null
    jac, kq, kc = _linearisation(0.1 * L)
    eig = np.linalg.eigvals(jac)
    complex_pair = eig[np.argmax(np.abs(eig.imag))]
    w = float(hj.hydraulic_natural_frequency(AREA, BETA, MASS, VT))
    z = float(hj.hydraulic_damping_ratio(AREA, BETA, MASS, VT, RIP, kc))
    expected = -z * w + 1j * w * np.sqrt(1 - z * z)
    assert complex_pair.real == pytest.approx(expected.real, rel=1e-10)
    assert abs(complex_pair.imag) == pytest.approx(expected.imag, rel=1e-10)
    # the underlapped valve at null: K_q = √2 α √(P_S − P_R) (upper flow-gain bound)
    assert kq == pytest.approx(np.sqrt(2) * 10e-6 * np.sqrt(SUPPLY.pressure_difference), rel=1e-12)


def test_small_signal_frequency_response():
    # velocity response to a small spool sine inside the underlap region against
    # |V_p/V̄_p| of (3.10) with V̄_p = (K_q/A) X_v
    _, kq, kc = _linearisation(0.1 * L)
    w = float(hj.hydraulic_natural_frequency(AREA, BETA, MASS, VT))
    z = float(hj.hydraulic_damping_ratio(AREA, BETA, MASS, VT, RIP, kc))
    f = 0.5 * w / (2 * np.pi)
    amp = 1e-3 * L
    system = full_system(f, lap=0.1 * L, amplitude=amp, constant_volume=True)
    n_periods, per = 30, 400
    ts = jnp.linspace(0, n_periods / f, n_periods * per + 1)
    res = hj.simulate(system, ts, hj.SolverSettings("tsit5", 1e-10, 1e-13, 200_000))
    v = np.asarray(res.states[-2 * per:, 1])
    t = np.asarray(ts[-2 * per:])
    basis = np.stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)], 1)
    coef = np.linalg.lstsq(basis, v, rcond=None)[0]
    gain = np.hypot(coef[0], coef[1]) / (kq / AREA * amp)
    expected = abs(complex(velocity_transfer_function(1j * 2 * np.pi * f, w, z)))
    assert gain == pytest.approx(expected, rel=2e-3)
