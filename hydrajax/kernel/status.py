"""Per-scenario simulation statuses (integer codes with human messages)."""

import enum


class Status(enum.IntEnum):
    """Outcome of one simulated scenario. Stored as int8 in results."""

    SUCCESS = 0
    MAX_STEPS = 1
    OUT_OF_STROKE = 2
    PRESSURE_OUT_OF_RANGE = 3
    NON_FINITE = 4
    SOLVER_FAILURE = 5

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    Status.SUCCESS: "the solve reached t1",
    Status.MAX_STEPS: "the solver reached max_steps before t1",
    Status.OUT_OF_STROKE: "the piston left the stroke (|x_p| > S/2); the solve stopped there",
    Status.PRESSURE_OUT_OF_RANGE: "a chamber pressure left [P_R − margin, P_S + margin]; "
                                  "the solve stopped there",
    Status.NON_FINITE: "a state became NaN or infinite",
    Status.SOLVER_FAILURE: "the solver failed (step size collapse or nonlinear solve failure)",
}


def describe(codes) -> dict[str, int]:
    """Count of scenarios per status name for an array of codes."""
    import numpy as np

    codes = np.asarray(codes).ravel()
    return {s.name.lower(): int(np.sum(codes == s)) for s in Status if np.any(codes == s)}
