"""Singular-perturbation tracking controller (thesis Section 5.4, eqs. 5.11–5.16)."""

from typing import ClassVar

from jaxtyping import ArrayLike

from ..._checks import check_fields, positive
from ..inputs.base import AbstractSignal
from ..inputs.derivatives import time_derivatives
from .base import AbstractTrackingController
from .nominal import NominalPlant


class SingularPerturbationController(AbstractTrackingController):
    """x_v = (1/g)[−f − K(F − h)]                                         (5.11)

    with f, g of (5.3)–(5.4) evaluated from the measured (x_p, ẋ_p, P_1, P_2) and
    the nominal geometry in ``nominal`` (:class:`NominalPlant`, which has no β),
    F = A_1 P_1 − A_2 P_2 and

        h = v(e, ė) + F_d,   v = (b − m k_v) ė + (k − m k_p) e,
        F_d = m ẍ_d + b ẋ_d + k x_d,   e = x_p − x_d                       (5.13)

    Substituted in the plant's (1/β)Ḟ = f + g x_v it gives εḞ = −K(F − h),
    ε = 1/β (5.12b), whatever β is. The branch of g (it depends on sgn x_v) is
    the one of the sign of the numerator −f − K(F − h), which makes g > 0 and
    x_v of that sign (see :meth:`NominalPlant.spool_for_rate`). The command is
    clipped to ±``command_limit``; the plant valve saturates on its own at ±L.

    Attributes:
        nominal: the controller's plant model (geometry, valve, load; no β).
        reference: x_d(t) [m]; ẋ_d, ẍ_d by automatic differentiation.
        position_gain: k_p = ω_n² [1/s²] (5.16).
        velocity_gain: k_v = 2ζω_n [1/s] (5.16).
        force_gain: K [m²/(N·s)] (= 1/(Pa·s)); βK is the boundary-layer rate [1/s].
        command_limit: largest |x_v| commanded [m].
    """

    nominal: NominalPlant
    reference: AbstractSignal
    position_gain: ArrayLike
    velocity_gain: ArrayLike
    force_gain: ArrayLike
    command_limit: ArrayLike

    units: ClassVar[dict] = {"position_gain": "1/s^2", "velocity_gain": "1/s",
                             "force_gain": "m^2/(N s)", "command_limit": "m"}

    def __check_init__(self):
        check_fields(self, positive=tuple(self.units))

    @classmethod
    def from_bandwidth(cls, nominal, reference, natural_frequency, damping_ratio, force_gain,
                       command_limit):
        """Gains from (5.16): k_v = 2ζω_n, k_p = ω_n² (ω_n [rad/s], ζ [-])."""
        positive("SingularPerturbationController", "natural_frequency", natural_frequency,
                 "rad/s")
        positive("SingularPerturbationController", "damping_ratio", damping_ratio, "1")
        return cls(nominal, reference, natural_frequency**2,
                   2 * damping_ratio * natural_frequency, force_gain, command_limit)

    def desired_force(self, t, measurement):
        """(h, F_d) of eq. (5.13) [N]."""
        m, b, k = self.nominal.mass, self.nominal.damping, self.nominal.stiffness
        xd, vd, ad = time_derivatives(self.reference, t, 2)
        e, de = measurement[0] - xd, measurement[1] - vd
        f_d = m * ad + b * vd + k * xd
        v = (b - m * self.velocity_gain) * de + (k - m * self.position_gain) * e
        return v + f_d, f_d

    def spool_position(self, t, measurement, plant=None):
        x, v, p = measurement[0], measurement[1], measurement[2:4]
        h, _ = self.desired_force(t, measurement)
        force = self.nominal.force(p)
        numerator = -self.nominal.drift(x, v, p) - self.force_gain * (force - h)
        return self.nominal.spool_for_rate(numerator, x, p, self.command_limit)
