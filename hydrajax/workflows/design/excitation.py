"""The designed excitation: a multisine over a fixed frequency grid, with free amplitudes
and phases.

    x_v(t) = Σ_j a_j sin(2π f_j t + φ_j) · (1 − e^(−t/t_r))   [m]

(the :class:`~hydrajax.workflows.diagnosis.generator.SumOfSines` of the built-in
excitations, ramped in over t_r). The optimised vector is x = (w, φ): the
amplitudes are a_j = a_0 softplus(w_j) (so a_j ≥ 0 for every x, smooth), a_0 =
``amplitude_unit`` [m]; the phases φ_j [rad] are free. The frequencies are a
log-spaced grid (:func:`frequency_grid`) and are not optimised.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ..diagnosis.generator import SumOfSines


def softplus_inverse(a):
    """w with softplus(w) = a (a > 0)."""
    a = np.asarray(a, float)
    return np.where(a > 30, a, np.log(np.expm1(np.maximum(a, 1e-300))))


def frequency_grid(f_min: float, f_max: float, n: int) -> np.ndarray:
    """``n`` log-spaced frequencies from ``f_min`` to ``f_max`` [Hz] (0 < f_min < f_max)."""
    if not (isinstance(n, int) and n >= 1):
        raise ParameterError(f"frequency_grid(n={n!r}): expected an integer >= 1")
    if not 0 < f_min < f_max:
        raise ParameterError(f"frequency_grid(f_min={f_min!r}, f_max={f_max!r}): expected "
                             "0 < f_min < f_max [Hz]")
    return np.geomspace(f_min, f_max, n) if n > 1 else np.array([float(f_min)])


@dataclasses.dataclass(frozen=True)
class MultisineGrid:
    """The excitation's parametrisation (module doc).

    Attributes:
        frequencies: f_j [Hz], shape (n,).
        amplitude_unit: a_0 [m]: a_j = a_0 softplus(w_j).
        ramp_time: t_r [s] of the ramp-in.
        padding: zero-amplitude lines appended to every signal (so that signals of
            different designs share one compiled program).
    """

    frequencies: np.ndarray
    amplitude_unit: float
    ramp_time: float = 0.05
    padding: int = 0

    def __post_init__(self):
        f = np.asarray(self.frequencies, float)
        object.__setattr__(self, "frequencies", f)
        if f.ndim != 1 or f.size < 1 or not np.all(f > 0):
            raise ParameterError(f"MultisineGrid(frequencies={f!r}): expected a 1-d array of "
                                 "frequencies > 0 [Hz]")
        for name in ("amplitude_unit", "ramp_time"):
            v = getattr(self, name)
            if not v > 0:
                raise ParameterError(f"MultisineGrid({name}={v!r}): expected a number > 0 "
                                     f"[{'m' if name == 'amplitude_unit' else 's'}]")

    @property
    def size(self) -> int:
        return int(self.frequencies.size)

    def amplitudes(self, x):
        """a_j [m] of the parameter vector x = (w, φ)."""
        return self.amplitude_unit * jax.nn.softplus(x[:self.size])

    def phases(self, x):
        """φ_j [rad]."""
        return x[self.size:]

    def parameters(self, amplitudes, phases) -> np.ndarray:
        """x = (w, φ) of given amplitudes [m] (> 0) and phases [rad]."""
        a = np.asarray(amplitudes, float) / self.amplitude_unit
        return np.concatenate([softplus_inverse(a), np.asarray(phases, float)])

    def signal(self, x) -> SumOfSines:
        """The command of x, a :class:`SumOfSines` [m] (with the padding lines)."""
        return padded(SumOfSines(self.amplitudes(x), jnp.asarray(self.frequencies),
                                 self.phases(x), self.ramp_time), self.size + self.padding)


def schroeder_phases(n: int) -> np.ndarray:
    """φ_k = −π k (k − 1)/n [rad], k = 1..n: a low crest factor for equal amplitudes."""
    k = np.arange(1, n + 1)
    return -np.pi * k * (k - 1) / n


def padded(signal: SumOfSines, size: int) -> SumOfSines:
    """``signal`` with zero-amplitude lines appended up to ``size`` lines (the same x_v(t))."""
    n = signal.frequencies.shape[0]
    if n > size:
        raise ParameterError(f"padded(size={size}): the signal already has {n} lines")
    extra = size - n
    z = jnp.zeros(extra)
    return SumOfSines(jnp.concatenate([jnp.asarray(signal.amplitudes, float), z]),
                      jnp.concatenate([jnp.asarray(signal.frequencies, float), jnp.ones(extra)]),
                      jnp.concatenate([jnp.asarray(signal.phases, float), z]),
                      signal.ramp_time)
