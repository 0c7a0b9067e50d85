"""Solver settings: the solver and its tolerances, always stated by the caller."""

import warnings

import diffrax
import equinox as eqx
import numpy as np

from .._checks import ParameterError, positive

SOLVERS = {
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
    "dopri8": diffrax.Dopri8,
    "bosh3": diffrax.Bosh3,
    "kvaerno3": diffrax.Kvaerno3,
    "kvaerno5": diffrax.Kvaerno5,
}

_EPS = float(np.finfo(np.float64).eps)
#: Smallest relative tolerance that can be asked for: float64 does not represent
#: relative differences below ε = 2.2e-16.
MIN_RTOL = _EPS
#: Below this rtol the solution gains no accuracy, only steps: on the README's
#: valve–cylinder example max |Q_L| agrees to 4e-16 between rtol = 1e-14 (14 774 steps)
#: and rtol = 1e-16 (33 921 steps), the level of float64 rounding.
USEFUL_RTOL = 1e-14


class ToleranceWarning(UserWarning):
    """A tolerance float64 rounding makes pointless: more steps, no accuracy gained."""


def tolerance_problem(name: str, value: float) -> str | None:
    """Why tolerance ``name`` (``"rtol"`` or ``"atol"``) = ``value`` cannot be asked of
    a float64 solve, or ``None``."""
    if name == "rtol" and value < MIN_RTOL:
        return (f"expected >= {MIN_RTOL:.1e} (got {value:g}): float64 does not represent "
                f"relative differences below ε = {_EPS:.1e}")
    return None


def tolerance_warning(name: str, value: float) -> str | None:
    """Why tolerance ``name`` = ``value`` buys nothing in float64, or ``None``."""
    if name == "rtol" and value < USEFUL_RTOL:
        return (f"rtol = {value:g} is below {USEFUL_RTOL:g}: float64 rounding (ε = {_EPS:.1e} "
                "per operation, accumulated over the steps) limits the accuracy to about "
                "that, so a smaller rtol only adds steps")
    if name == "atol" and value < _EPS:
        return (f"atol = {value:g} is below ε = {_EPS:.1e}, what float64 resolves on the states "
                "scaled to order one (system.state_scale()); there rtol alone sets the step")
    return None


class SolverSettings(eqx.Module):
    """How to integrate. No tolerance has a default.

    Attributes:
        solver: a diffrax solver name (``tsit5``, ``dopri5``, ``dopri8``, ``bosh3``,
            ``kvaerno3``, ``kvaerno5``) (static).
        rtol: relative tolerance of the PID step-size controller.
        atol: absolute tolerance, in the system's scaled state units
            (``system.state_scale()``: positions over S/2, pressures over P_S …).
        max_steps: step budget per scenario (static).
        dt0: first step [s]; ``None`` lets diffrax choose.
    """

    solver: str = eqx.field(static=True)
    rtol: float
    atol: float
    max_steps: int = eqx.field(static=True)
    dt0: float | None = None

    def __check_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"SolverSettings(solver={self.solver!r}): unknown solver; "
                             f"expected one of {sorted(SOLVERS)}")
        positive("SolverSettings", "rtol", self.rtol, "1")
        positive("SolverSettings", "atol", self.atol, "1")
        for name in ("rtol", "atol"):
            value = float(getattr(self, name))
            problem = tolerance_problem(name, value)
            if problem is not None:
                raise ParameterError(f"SolverSettings({name}={value!r}): {problem}")
            advice = tolerance_warning(name, value)
            if advice is not None:
                warnings.warn(f"SolverSettings: {advice}", ToleranceWarning, stacklevel=3)
        if not (isinstance(self.max_steps, int) and self.max_steps > 0):
            raise ValueError(f"SolverSettings(max_steps={self.max_steps!r}): "
                             "max_steps must be a positive integer")

    def make_solver(self):
        return SOLVERS[self.solver]()

    def make_controller(self):
        return diffrax.PIDController(rtol=self.rtol, atol=self.atol)
