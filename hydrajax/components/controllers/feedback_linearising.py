"""Feedback-linearising force/position tracking law with a built-in bulk modulus."""

from typing import ClassVar

from jaxtyping import ArrayLike

from ..._checks import check_fields
from ..inputs.base import AbstractSignal
from ..inputs.derivatives import time_derivatives
from .base import AbstractTrackingController
from .nominal import NominalPlant


class FeedbackLinearisingController(AbstractTrackingController):
    """Force tracking by inversion of (1/β)Ḟ = f + g x_v with β = β_nom assumed,

        x_v = (1/g)[−f + (ḣ − λ(F − h))/β_nom],

    around the same desired force h = v(e, ė) + F_d as eq. (5.13) — the
    structure of the Lyapunov-based position/force laws of Sohl and Bobrow
    (thesis reference [45]), where β is a known, fixed parameter. With the true
    β = β_nom the plant becomes Ḟ − ḣ = −λ(F − h): y = F − h decays at rate λ
    and e obeys ë + k_v ė + k_p e = 0 exactly; with β = r β_nom the loop has
    ẏ = (r − 1)ḣ − rλy instead. ḣ needs ë: it is computed from the measured force
    through the load model, ẍ_p = (F − b ẋ_p − k x_p)/m (no accelerometer), and
    Ḟ_d = m x_d''' + b ẍ_d + k ẋ_d from the reference. Same f, g, branch rule and
    clipping as :class:`SingularPerturbationController`; "same error bandwidth"
    means the same k_p, k_v and λ = β_nom K.

    Attributes:
        nominal: the controller's plant model (no β).
        reference: x_d(t) [m]; derivatives up to x_d''' by automatic differentiation.
        position_gain: k_p [1/s²].
        velocity_gain: k_v [1/s].
        force_rate: λ, decay rate of the force error [1/s].
        nominal_bulk_modulus: β_nom [Pa], the value built into the law.
        command_limit: largest |x_v| commanded [m].
    """

    nominal: NominalPlant
    reference: AbstractSignal
    position_gain: ArrayLike
    velocity_gain: ArrayLike
    force_rate: ArrayLike
    nominal_bulk_modulus: ArrayLike
    command_limit: ArrayLike

    units: ClassVar[dict] = {"position_gain": "1/s^2", "velocity_gain": "1/s",
                             "force_rate": "1/s", "nominal_bulk_modulus": "Pa",
                             "command_limit": "m"}

    def __check_init__(self):
        check_fields(self, positive=tuple(self.units))

    def spool_position(self, t, measurement, plant=None):
        nom = self.nominal
        m, b, k = nom.mass, nom.damping, nom.stiffness
        kp, kv = self.position_gain, self.velocity_gain
        x, v, p = measurement[0], measurement[1], measurement[2:4]
        xd, vd, ad, jd = time_derivatives(self.reference, t, 3)
        e, de = x - xd, v - vd
        force = nom.force(p)
        dde = nom.load_acceleration(x, v, force) - ad
        h = (b - m * kv) * de + (k - m * kp) * e + m * ad + b * vd + k * xd
        dh = (b - m * kv) * dde + (k - m * kp) * de + m * jd + b * ad + k * vd
        numerator = (-nom.drift(x, v, p)
                     + (dh - self.force_rate * (force - h)) / self.nominal_bulk_modulus)
        return nom.spool_for_rate(numerator, x, p, self.command_limit)
