"""The closed loops of the bulk-modulus study (thesis Section 5.5) as sweep models.

Three builders share one parameter namespace, so that one sweep compares the
controllers scenario by scenario on the same plant:

* ``ch5_singular_perturbation`` — law (5.11) (no β in the controller);
* ``ch5_feedback_linearising`` — inversion with β_nom built in (thesis ref. [45]);
* ``ch5_pid`` — PID with velocity feed-forward, tuned at β_nom.

The plant, the valve/cylinder set, the gains of Section 5.5 and the reference
trajectories are those of :mod:`.loop` (documented there and
in ``docs/controller.md``); a sweep varies the plant's β and, for
sensitivities, k_p, k_v and K. Each system reports ``tracking_error`` and
``reference`` (:class:`~hydrajax.systems.tracking_loop.TrackingLoop`).
"""

from __future__ import annotations

import numpy as np

from ...systems.tracking_loop import TrackingLoop
from ..sweep.models import REQUIRED, AbstractModelBuilder, Derived, ParamSpec, register_model
from . import loop

_KP, _KV = loop.gains()

PARAMETERS = {
    "cylinder.bulk_modulus": ParamSpec("Pa", "β, effective bulk modulus of the plant", REQUIRED,
                                       lower=0.0),
    "controller.position_gain": ParamSpec("1/s^2", "k_p = ω_n² (5.16)", float(_KP), lower=0.0),
    "controller.velocity_gain": ParamSpec("1/s", "k_v = 2ζω_n (5.16)", float(_KV), lower=0.0),
    "controller.force_gain": ParamSpec("m^2/(N s)", "K of law (5.11)", loop.FORCE_GAIN, lower=0.0),
    "reference.large_displacement": ParamSpec(
        "1", "false: 10 Hz, 0.05 m sine (Fig. 5.3); true: the periodic C² spline across "
             "85 % of the stroke (Fig. 5.5)", False, kind="bool"),
}


class _Chapter5Family(AbstractModelBuilder):
    parameters = PARAMETERS
    controller = "singular_perturbation"

    @staticmethod
    def _reference(p):
        return loop.reference("spline" if p["reference.large_displacement"] else "sine")

    def excitation_frequency(self, p):
        return 1.0 / self._reference(p)[1]

    def derived(self, p):
        return {"beta_ratio": Derived(p["cylinder.bulk_modulus"] / loop.NOMINAL_BULK_MODULUS,
                                      "1", "β/β_nom (β_nom = 6.9e8 Pa)", "β/β_nom")}

    def cost_hint(self, p):
        return np.asarray(p["cylinder.bulk_modulus"], float)  # steps grow with β

    def _controller(self, ref, p):
        if self.controller == "singular_perturbation":
            return loop.singular_perturbation_controller(
                ref, p["controller.position_gain"], p["controller.velocity_gain"],
                p["controller.force_gain"])
        return loop.controller_for(self.controller, ref)

    def build(self, p):
        ref, _ = self._reference(p)
        closed = loop.system(ref, p["cylinder.bulk_modulus"], self._controller(ref, p))
        return TrackingLoop(closed, ref)


@register_model("ch5_singular_perturbation")
class SingularPerturbationModel(_Chapter5Family):
    """Law (5.11) with (k_p, k_v, K) from the parameters."""

    controller = "singular_perturbation"


@register_model("ch5_feedback_linearising")
class FeedbackLinearisingModel(_Chapter5Family):
    """Feedback linearisation with β_nom built in (gains fixed at Section 5.5's)."""

    controller = "feedback_linearising"


@register_model("ch5_pid")
class PIDModel(_Chapter5Family):
    """PID + velocity feed-forward tuned at β_nom (:func:`.loop.pid_gains`)."""

    controller = "pid"
