"""Spool-position commands: open-loop signals and feedback controllers."""

import abc

import equinox as eqx

from ..inputs.base import AbstractSignal


class AbstractController(eqx.Module):
    """Produces the spool position x_v [m] from time and the measured plant state.

    ``measurement`` is the plant's state vector (x_p, ẋ_p, P_1, P_2) in SI units;
    ``plant`` is the system being controlled, for controllers that use its
    nominal geometry."""

    @abc.abstractmethod
    def spool_position(self, t, measurement, plant):
        """x_v [m]."""


class AbstractTrackingController(AbstractController):
    """A controller that makes the piston track a reference position x_d(t)."""

    reference: eqx.AbstractVar[AbstractSignal]


class OpenLoop(AbstractController):
    """x_v = signal(t), independent of the state.

    Attributes:
        signal: the spool-position signal [m]."""

    signal: AbstractSignal

    def spool_position(self, t, measurement, plant):
        return self.signal(t)
