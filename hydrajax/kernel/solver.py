"""Solver settings: the solver and its tolerances, always stated by the caller."""

import diffrax
import equinox as eqx

from .._checks import positive

SOLVERS = {
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
    "dopri8": diffrax.Dopri8,
    "bosh3": diffrax.Bosh3,
    "kvaerno3": diffrax.Kvaerno3,
    "kvaerno5": diffrax.Kvaerno5,
}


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
        if not (isinstance(self.max_steps, int) and self.max_steps > 0):
            raise ValueError(f"SolverSettings(max_steps={self.max_steps!r}): "
                             "max_steps must be a positive integer")

    def make_solver(self):
        return SOLVERS[self.solver]()

    def make_controller(self):
        return diffrax.PIDController(rtol=self.rtol, atol=self.atol)
