"""Time-series data of a valve–cylinder–load rig and their data channel.

Data: times t [s], spool position (or command) x_v [m], piston position x_p [m]
from mid-stroke, chamber pressures P_1, P_2 [Pa]. The model is driven by the
cubic spline through the x_v samples and starts at rest at the first row's
measured x_p, P_1, P_2; its prediction of (x_p, P_1, P_2) is compared with the
measurements, each divided by its noise level.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ...components.inputs.cubic_spline import CubicSplineSignal
from ...kernel.fixed_step import simulate_fixed_step
from ...kernel.simulate import simulate
from ...kernel.solver import SolverSettings
from ..fitting import Channel

CHANNELS = ("x_p", "P_1", "P_2")
CHANNEL_UNITS = ("m", "Pa", "Pa")
#: Default sensor noise: σ_x = 1 µm, σ_P = 20 kPa.
DEFAULT_SIGMA = {"x_p": 1e-6, "P_1": 2e4, "P_2": 2e4}


@dataclasses.dataclass(frozen=True)
class TimeSeries:
    """Measured (or generated) rig data, SI units, rows in time order.

    Attributes:
        t [s], xv [m], xp [m], P1 [Pa], P2 [Pa]: equal-length 1-D arrays.
        source: where the data came from (file name or generator description).
        truth: for generated data, the hidden effects and strengths (else empty).
        dropped_lines: file lines skipped as dropouts when read (empty or non-finite cells).
    """

    t: np.ndarray
    xv: np.ndarray
    xp: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    source: str = ""
    truth: dict = dataclasses.field(default_factory=dict)
    dropped_lines: tuple[int, ...] = ()

    def __post_init__(self):
        n = np.size(self.t)
        for name in ("t", "xv", "xp", "P1", "P2"):
            a = np.asarray(getattr(self, name), float)
            object.__setattr__(self, name, a)
            if a.ndim != 1 or a.size != n:
                raise ParameterError(f"TimeSeries({self.source}): column {name!r} has shape "
                                     f"{a.shape}; expected ({n},) like t")

    @property
    def observed(self) -> np.ndarray:
        """(n, 3): x_p, P_1, P_2."""
        return np.stack([self.xp, self.P1, self.P2], axis=1)

    def command(self) -> CubicSplineSignal:
        """The x_v(t) spline through the samples [m]."""
        return CubicSplineSignal.through(self.t - self.t[0], self.xv)


#: The adaptive reference of :func:`integration_error` (tighter than any fit needs).
REFERENCE_SETTINGS = SolverSettings("tsit5", 1e-9, 1e-11, 400_000)

STATE_COLUMNS = (0, 2, 3)  # x_p, P_1, P_2 in the plant state (x_p, v_p, P_1, P_2, ...)


def integration_error(model, data: TimeSeries, substeps: int, sigma=None) -> dict:
    """max |fixed-step − adaptive reference| / σ per channel at the sample times.

    The fits integrate with RK4 at ``substeps`` steps per sample interval; this
    compares that prediction of ``model`` with :func:`hydrajax.kernel.simulate`
    at :data:`REFERENCE_SETTINGS`. Values well below 1 mean the step count does
    not bias the fit or the gap."""
    sigma = dict(DEFAULT_SIGMA if sigma is None else sigma)
    ts = jnp.asarray(data.t - data.t[0])
    fixed = np.asarray(simulate_fixed_step(model, ts, substeps).states)[:, STATE_COLUMNS]
    ref = simulate(model, ts, REFERENCE_SETTINGS)
    exact = np.asarray(ref.states)[:, STATE_COLUMNS]
    err = np.max(np.abs(fixed - exact), axis=0) / np.asarray([sigma[c] for c in CHANNELS])
    return {c: float(e) if np.isfinite(e) else float("inf") for c, e in zip(CHANNELS, err)}


def heldout_mask(n: int, fraction: float) -> np.ndarray:
    """True on the last ``fraction`` of the rows (the held-out time segment)."""
    if not 0 < fraction < 1:
        raise ParameterError(f"heldout fraction = {fraction}: expected 0 < fraction < 1")
    held = np.zeros(n, bool)
    held[int(round(n * (1 - fraction))):] = True
    return held


def time_series_channel(data: TimeSeries, substeps: int, sigma=None, heldout_fraction=0.3):
    """(channel, held-out mask (n, 3)) for ``data``; held-out rows get weight 0.

    The channel's prediction integrates the model with RK4 at ``substeps`` steps
    per sample interval (:func:`hydrajax.kernel.fixed_step.simulate_fixed_step`):
    it compiles in seconds where the adaptive solve takes minutes inside a
    least-squares fit, and it is differentiated in forward mode at the cost of
    one extra pass. Check the choice with :func:`integration_error`."""
    sigma = dict(DEFAULT_SIGMA if sigma is None else sigma)
    n = data.t.size
    held = heldout_mask(n, heldout_fraction)
    held2 = np.repeat(held[:, None], 3, axis=1)
    sig = np.broadcast_to(np.asarray([sigma[c] for c in CHANNELS], float), (n, 3)).copy()
    ch = Channel(",".join(CHANNELS), _StatesPrediction(substeps), jnp.asarray(data.t - data.t[0]),
                 data.observed, sig, (~held2).astype(float), "m,Pa,Pa")
    return ch, held2


class _StatesPrediction(eqx.Module):
    """Simulated (x_p, P_1, P_2) at the save times, (n, 3); non-finite values read as 0."""

    substeps: int = eqx.field(static=True)

    def __call__(self, model, ts):
        y = simulate_fixed_step(model, ts, self.substeps).states[:, jnp.asarray(STATE_COLUMNS)]
        return jnp.where(jnp.isfinite(y), y, 0.0)
