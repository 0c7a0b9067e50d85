"""Servovalve with internal leakage (thesis Chapter 4, eqs. 4.4–4.12)."""

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..._checks import check, check_fields
from ..._monotone_root import decreasing_root
from ..supply import Supply
from .base import CHAMBER_DIRECTION, AbstractValve


def _opening(z, x0, k):
    """Open length of a land for signed opening z: x0 + z (z >= 0, orifice) or
    x0²/(x0 − k z) (z < 0, leakage through the overlap), eqs. (4.4)–(4.5)."""
    z_neg = jnp.minimum(z, 0.0)
    return jnp.where(z >= 0, x0 + z, x0 * x0 / (x0 - k * z_neg))


class LeakyServovalve(AbstractValve):
    """Critically centred servovalve whose lands leak around null, eqs. (4.4)–(4.5).

    For chamber i with d = (+1, −1), the supply land opens as a(d_i x) and the
    return land as a(−d_i x), where a(z) = x_0 + z for z >= 0 (turbulent orifice)
    and a(z) = x_0²/(x_0 − k z) for z < 0 (turbulent leakage through the
    overlap, whose resistance grows with the overlap). The model is continuous
    at x = 0 where every land passes K φ(Δp) x_0.

    ``x`` is the spool position, or — as in Section 4.5, where the model is
    identified from manufacturer data — the input current; ``x0`` and the
    coefficients ``K`` are then in that unit ([A] and m³/(s·Pa^½·A)).

    Attributes:
        supply_coefficients: (K_1S, K_2S) [m³/(s·Pa^½·[x])].
        return_coefficients: (K_1R, K_2R) [m³/(s·Pa^½·[x])].
        null_opening: x_0, the equivalent opening at null [x] (> 0).
        supply_leakage_gains: (k_1S, k_2S) [-] (>= 0).
        return_leakage_gains: (k_1R, k_2R) [-] (>= 0).
        transition_pressure: laminar-transition pressure [Pa]; 0 = thesis model.
    """

    supply_coefficients: ArrayLike = eqx.field(converter=jnp.asarray)
    return_coefficients: ArrayLike = eqx.field(converter=jnp.asarray)
    null_opening: ArrayLike
    supply_leakage_gains: ArrayLike = eqx.field(converter=jnp.asarray)
    return_leakage_gains: ArrayLike = eqx.field(converter=jnp.asarray)
    transition_pressure: ArrayLike = 0.0

    units: ClassVar[dict] = {
        "supply_coefficients": "m^3/(s Pa^0.5 [x])",
        "return_coefficients": "m^3/(s Pa^0.5 [x])",
        "null_opening": "[x]",
        "supply_leakage_gains": "1",
        "return_leakage_gains": "1",
        "transition_pressure": "Pa",
    }

    def __check_init__(self):
        pairs = ("supply_coefficients", "return_coefficients",
                 "supply_leakage_gains", "return_leakage_gains")
        check_fields(self, positive=pairs[:2] + ("null_opening",),
                     nonnegative=pairs[2:] + ("transition_pressure",),
                     pairs=pairs)
        name = "LeakyServovalve"
        batch = np.shape(self.supply_coefficients)[:-1]
        check(name, "null_opening", self.null_opening, "[x]",
              lambda a: a.shape == () or a.shape == batch,
              f"a scalar (one x_0 shared by all lands) or of batch shape {batch}")

    @classmethod
    def symmetric(cls, flow_gain, null_opening, leakage_gain, transition_pressure=0.0):
        """Symmetric valve with matched ports: K = K_iS = K_iR, k = k_iS = k_iR (Sec. 4.3)."""
        k2 = jnp.stack([jnp.asarray(flow_gain, float)] * 2, axis=-1)
        g2 = jnp.stack([jnp.asarray(leakage_gain, float)] * 2, axis=-1)
        return cls(k2, k2, null_opening, g2, g2, transition_pressure)

    def land_coefficients(self):
        return self.supply_coefficients, self.return_coefficients

    def land_openings(self, x):
        d = CHAMBER_DIRECTION * x
        x0 = jnp.asarray(self.null_opening)[..., None]
        return (_opening(d, x0, self.supply_leakage_gains),
                _opening(-d, x0, self.return_leakage_gains))

    # --- blocked control ports (pressure-sensitivity and internal-leakage tests) ---
    # These closed forms assume the square-root orifice law of (4.4)–(4.5), i.e.
    # transition_pressure = 0; with a laminar transition they are approximations.

    def blocked_port_ratios(self, x):
        """f_i(x) of eqs. (4.7) and (4.9): (K_S a_S / (K_R a_R))² per chamber, shape (2,).

        With the port blocked, K_S a_S √(P_S−P_i) = K_R a_R √(P_i−P_R), so
        P_i = (f_i P_S + P_R)/(1 + f_i). (The thesis writes f_1n, f_2p as the
        inverse ratio and swaps P_S and P_R in the formula; it is the same.)"""
        k_s, k_r = self.land_coefficients()
        a_s, a_r = self.land_openings(x)
        return (k_s * a_s / (k_r * a_r)) ** 2

    def blocked_port_pressures(self, x, supply: Supply):
        """(P_1, P_2) with both control ports blocked, eqs. (4.6) and (4.8) [Pa]."""
        f = self.blocked_port_ratios(x)
        return (f * supply.supply_pressure + supply.return_pressure) / (1.0 + f)

    def blocked_load_pressure(self, x, supply: Supply):
        """P_L = P_1 − P_2 with blocked ports [Pa]; eq. (4.12) for a symmetric valve."""
        p = self.blocked_port_pressures(x, supply)
        return p[..., 0] - p[..., 1]

    def internal_leakage(self, x, supply: Supply):
        """Q_S = Q_1S + Q_2S with blocked ports [m³/s], eqs. (4.10) and (4.3)."""
        k_s, _ = self.land_coefficients()
        a_s, _ = self.land_openings(x)
        f = self.blocked_port_ratios(x)
        # √(P_S − P_i) = √(P_S − P_R)·(1 + f_i)^-½ with P_i from (4.6)/(4.8)
        return jnp.sum(k_s * a_s * jnp.sqrt(supply.pressure_difference / (1.0 + f)), axis=-1)

    # --- blocked ports behind a compliance (the port volumes of the bench) ---------------

    def blocked_port_transient(self, x, supply: Supply, capacitance_per_interval, xtol=1e-3):
        """Port pressures and supply flow along a sampled input ``x`` (shape (n,)) with
        the control ports blocked behind a hydraulic capacitance C = V/β each.

        Each port is a chamber (continuity, eqs. 2.6–2.7 with a fixed volume):
        C dP_i/dt = K_iS a_iS √(P_S − P_i) − K_iR a_iR √(P_i − P_R), stepped once per
        sample by the second-order backward difference (BDF2, L-stable: no ringing where
        a wide-open port is far faster than a sample): the new P_i is the root in
        [P_R, P_S] of the decreasing
        g(P) = Q_iS(P) − Q_iR(P) − (C/Δt)(3P/2 − 2P_i,n−1 + P_i,n−2/2), with
        ``capacitance_per_interval`` = C/Δt [m³/(s·Pa)]. The ports start at rest at the
        steady pressures of the first sample (eqs. 4.6, 4.8); with C = 0 every sample
        is at its steady pressures, the closed forms of eqs. (4.6)–(4.12).

        Returns ``(pressures, supply_flow)``: P_1, P_2 of shape (n, 2) [Pa] and
        Q_S = Q_1S + Q_2S of shape (n,) [m³/s]. Square-root land law only
        (``transition_pressure`` is ignored, as in the closed forms)."""
        k_s, k_r = self.land_coefficients()
        c = jnp.asarray(capacitance_per_interval, float)
        ps, pr = supply.supply_pressure, supply.return_pressure

        def step(carry, xi):
            p1, p2 = carry  # P at the last two samples
            a_s, a_r = self.land_openings(xi)
            history = 2.0 * p1 - 0.5 * p2

            def port(ks, kr, s, r, h, guess):
                def g(p):
                    return (ks * s * jnp.sqrt(jnp.maximum(ps - p, 0.0))
                            - kr * r * jnp.sqrt(jnp.maximum(p - pr, 0.0)) - c * (1.5 * p - h))
                return decreasing_root(g, pr, ps, xtol, guess=guess)

            p = jax.vmap(port)(k_s, k_r, a_s, a_r, history, p1)
            q = jnp.sum(k_s * a_s * jnp.sqrt(jnp.maximum(ps - p, 0.0)))
            return (p, p1), (p, q)

        x = jnp.asarray(x, float)
        rest = self.blocked_port_pressures(x[0], supply)
        _, (p, q) = jax.lax.scan(step, (rest, rest), x)
        return p, q


def symmetric_leakage_shape(x, null_opening, leakage_gain):
    """f(x) = (1 + |x|/x_0)² (1 + k|x|/x_0)², the symmetric form of (4.7)/(4.9)."""
    r = jnp.abs(x) / null_opening
    return (1.0 + r) ** 2 * (1.0 + leakage_gain * r) ** 2


def symmetric_internal_leakage(x, flow_gain, null_opening, leakage_gain, pressure_difference):
    """Q_S(x) = 2K(P_S−P_R)^½ (x_0 + |x|)(1 + f(x))^-½, eq. (4.11) [m³/s]."""
    f = symmetric_leakage_shape(x, null_opening, leakage_gain)
    return 2.0 * flow_gain * jnp.sqrt(pressure_difference) * (null_opening + jnp.abs(x)) / jnp.sqrt(1.0 + f)


def symmetric_load_pressure(x, null_opening, leakage_gain, pressure_difference):
    """P_L(x) = (f − 1)/(f + 1)·(P_S − P_R)·sgn(x), eq. (4.12) [Pa]."""
    f = symmetric_leakage_shape(x, null_opening, leakage_gain)
    return (f - 1.0) / (f + 1.0) * pressure_difference * jnp.sign(x)
