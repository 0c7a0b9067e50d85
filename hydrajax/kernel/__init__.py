"""The simulation kernel: one entry point over diffrax, statuses, batching."""

from .simulate import (
    SimulationResult as SimulationResult,
    default_adjoint as default_adjoint,
    simulate as simulate,
    simulate_batch as simulate_batch,
    stack as stack,
)
from .solver import SolverSettings as SolverSettings, ToleranceWarning as ToleranceWarning
from .status import Status as Status, describe as describe
