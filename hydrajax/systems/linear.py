"""Linearised hydraulic natural frequency and damping ratio (thesis eqs. 3.8–3.11)."""

import jax.numpy as jnp


def hydraulic_natural_frequency(area, bulk_modulus, mass, total_volume):
    """ω_h = 2A √(β/(m V_t)) [rad/s], eq. (3.9)."""
    return 2.0 * area * jnp.sqrt(bulk_modulus / (mass * total_volume))


def hydraulic_damping_ratio(area, bulk_modulus, mass, total_volume, leakage_coefficient,
                            flow_pressure_coefficient):
    """ζ_h = (R_ip + K_c)/A · √(β m / V_t) [-], eq. (3.9).

    ``flow_pressure_coefficient`` is K_c of the linear valve law Q_L = K_q x_v − K_c P_L
    (3.1) [m³/(s·Pa)]."""
    return ((leakage_coefficient + flow_pressure_coefficient) / area
            * jnp.sqrt(bulk_modulus * mass / total_volume))


def velocity_transfer_function(s, natural_frequency, damping_ratio):
    """V_p(s)/V̄_p(s) = ω_h²/(s² + 2ζ_h ω_h s + ω_h²), eq. (3.10), with V̄_p = (K_q/A) X_v."""
    w = natural_frequency
    return w * w / (s * s + 2.0 * damping_ratio * w * s + w * w)
