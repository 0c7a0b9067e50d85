"""Open-loop signals: functions of time only."""

import abc

import equinox as eqx


class AbstractSignal(eqx.Module):
    """A scalar signal s(t) (e.g. spool position [m] or a reference trajectory)."""

    @abc.abstractmethod
    def __call__(self, t):
        """Value at time t [s]."""
