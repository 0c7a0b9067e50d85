"""Exact first-order lag of a cubic spline: τ ẋ_s = x(t) − x_s, x_s(t_0) = x(t_0).

On a knot interval [t_j, t_{j+1}] the spline is a cubic p_j, for which the lag
has the particular solution (p''' is constant on the interval)

    q_j(t) = p_j − τ p_j' + τ² p_j'' − τ³ p_j''',

so that x_s(t) = q_j(t) + c_j e^{−(t − t_j)/τ}. The spline is C², so only p'''
jumps at a knot and continuity of x_s gives

    c_0 = τ p_0'(t_0) − τ² p_0''(t_0) + τ³ p_0''',
    c_j = c_{j−1} e^{−h_{j−1}/τ} + τ³ (p_j''' − p_{j−1}''').

The response is exact for any τ > 0 (no stiffness however small τ is relative
to a solver's step) and differentiable in τ and the knot values.
"""

from typing import ClassVar

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from ..._checks import ParameterError, positive
from .base import AbstractSignal
from .cubic_spline import CubicSplineSignal


def _segment(spline: CubicSplineSignal, t):
    """Index j of the knot interval of t, and (p, p', p'', p''') of that interval's cubic at t."""
    tk, y, m = spline.knot_times, spline.knot_values, spline.second_derivatives
    j = jnp.clip(jnp.searchsorted(tk, t, side="right") - 1, 0, tk.shape[0] - 2)
    h = tk[j + 1] - tk[j]
    u, w = t - tk[j], tk[j + 1] - t
    a, b = y[j] / h - m[j] * h / 6, y[j + 1] / h - m[j + 1] * h / 6
    p = (m[j] * w**3 + m[j + 1] * u**3) / (6 * h) + a * w + b * u
    dp = (-m[j] * w**2 + m[j + 1] * u**2) / (2 * h) - a + b
    ddp = (m[j] * w + m[j + 1] * u) / h
    dddp = (m[j + 1] - m[j]) / h
    return j, p, dp, ddp, dddp


class LaggedSpline(AbstractSignal):
    """The actual spool x_s(t) behind a first-order lag of time constant τ driven by a spline.

    Build with :meth:`of`; evaluating costs one spline evaluation (the
    homogeneous amplitudes c_j are computed once, in :meth:`of`).

    Attributes:
        spline: the commanded signal x(t) (a non-periodic :class:`CubicSplineSignal`).
        time_constant: τ [s] (> 0).
        amplitudes: c_j [signal unit] per knot interval, shape (n − 1,).
    """

    spline: CubicSplineSignal
    time_constant: ArrayLike
    amplitudes: Array

    units: ClassVar[dict] = {"time_constant": "s", "amplitudes": "signal"}

    def __check_init__(self):
        positive("LaggedSpline", "time_constant", self.time_constant, "s")

    @classmethod
    def of(cls, spline: CubicSplineSignal, time_constant) -> "LaggedSpline":
        """The lag response of ``spline`` starting at rest on it, x_s(t_0) = x(t_0)."""
        if not isinstance(spline, CubicSplineSignal) or spline.periodic:
            raise ParameterError(f"LaggedSpline.of(spline={type(spline).__name__}): expected a "
                                 "non-periodic CubicSplineSignal")
        tau = jnp.asarray(time_constant, float)
        tk, m = spline.knot_times, spline.second_derivatives
        h = jnp.diff(tk)
        jerk = jnp.diff(m) / h  # p''' per interval, (n − 1,)
        _, _, dp0, ddp0, _ = _segment(spline, tk[0])
        c0 = tau * dp0 - tau**2 * ddp0 + tau**3 * jerk[0]

        def step(c, inputs):
            decay, jump = inputs
            c = c * decay + tau**3 * jump
            return c, c

        _, rest = jax.lax.scan(step, c0, (jnp.exp(-h[:-1] / tau), jnp.diff(jerk)))
        return cls(spline, tau, jnp.concatenate([c0[None], rest]))

    def __call__(self, t):
        t = jnp.asarray(t, float)
        j, p, dp, ddp, dddp = _segment(self.spline, t)
        tau = self.time_constant
        q = p - tau * dp + tau**2 * ddp - tau**3 * dddp
        return q + self.amplitudes[j] * jnp.exp(-(t - self.spline.knot_times[j]) / tau)
