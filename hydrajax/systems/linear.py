"""Linear theory: the hydraulic natural frequency and damping ratio (thesis eqs. 3.8–3.11)
and the linearised closed loop of the tracking controller under exact
cancellation (Section 5.4, eqs. 5.12–5.14)."""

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


# --- the tracking loop under exact cancellation (Chapter 5) ------------------------

def closed_loop_polynomial(bulk_modulus, mass, damping, stiffness, position_gain,
                           velocity_gain, force_gain):
    """Coefficients (a_3, a_2, a_1, a_0) of the error dynamics' characteristic polynomial.

    With exact cancellation the plant under law (5.11) is εḞ = −K(F − h) (5.12b);
    with y = F − h, m(ë + k_v ė + k_p e) = y (5.14a), and Ḟ − Ḟ_d = m e''' + b ë + k ė
    from (5.12a), this is the linear third-order error equation

        m e''' + (b + cm) ë + (k + c m k_v) ė + c m k_p e = −Ḟ_d,   c = βK,

    whose characteristic polynomial, divided by m, is
    s³ + (b/m + c) s² + (k/m + c k_v) s + c k_p."""
    c = bulk_modulus * force_gain
    return (1.0, damping / mass + c, stiffness / mass + c * velocity_gain, c * position_gain)


def routh_hurwitz_boundary(mass, damping, stiffness, position_gain, velocity_gain,
                           force_gain):
    """(β_low, β*) [Pa]: the loop of :func:`closed_loop_polynomial` is unstable for
    β_low < β < β* and stable outside (all coefficients are positive for β > 0).

    Routh–Hurwitz for s³ + a_2 s² + a_1 s + a_0 requires a_2 a_1 > a_0:
    (b/m + c)(k/m + c k_v) > c k_p, i.e. the quadratic in c = βK

        k_v c² + (b k_v/m + k/m − k_p) c + b k/m² > 0,

    negative between its roots c_1 < c_2 (real when
    (k_p − k/m − b k_v/m)² > 4 k_v b k/m²). Returns (c_1/K, c_2/K); β* = c_2/K is
    the marginal-stability point. Differentiable (``jax.grad``)."""
    m, b, k = mass, damping, stiffness
    qa = velocity_gain
    qb = b * velocity_gain / m + k / m - position_gain
    qc = b * k / m**2
    disc = jnp.sqrt(qb * qb - 4 * qa * qc)
    c1 = (-qb - disc) / (2 * qa)
    c2 = (-qb + disc) / (2 * qa)
    return c1 / force_gain, c2 / force_gain


def error_frequency_response(omega, bulk_modulus, mass, damping, stiffness, position_gain,
                             velocity_gain, force_gain):
    """E(jω)/X_d(jω) of the exactly cancelled loop [-]:
    −jω(m(jω)² + b jω + k) / (m·P(jω)), P of :func:`closed_loop_polynomial`."""
    s = 1j * omega
    a3, a2, a1, a0 = closed_loop_polynomial(bulk_modulus, mass, damping, stiffness,
                                            position_gain, velocity_gain, force_gain)
    return -s * (mass * s * s + damping * s + stiffness) / (mass * (a3 * s**3 + a2 * s**2
                                                                     + a1 * s + a0))
