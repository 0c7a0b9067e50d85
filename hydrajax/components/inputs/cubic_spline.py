"""C² cubic spline through knots (natural, clamped or periodic end conditions)."""

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from ..._checks import check
from .base import AbstractSignal

BOUNDARIES = ("natural", "clamped", "periodic")


def _second_derivatives(t, boundary):
    """Linear maps (W, V) giving the knot second derivatives M = W y + V s'_ends.

    Continuity of s' at interior knots gives, for j = 1 … n−2,
        h_{j−1} M_{j−1} + 2(h_{j−1} + h_j) M_j + h_j M_{j+1} = 6(δ_j − δ_{j−1}),
    with δ_j = (y_{j+1} − y_j)/h_j; the end rows are
        natural:  M_0 = M_{n−1} = 0,
        clamped:  2h_0 M_0 + h_0 M_1 = 6(δ_0 − s'_0),
                  h_{n−2} M_{n−2} + 2h_{n−2} M_{n−1} = 6(s'_{n−1} − δ_{n−2}),
        periodic: M_0 = M_{n−1} and s'(t_0) = s'(t_{n−1}) (y_0 = y_{n−1} required).
    The system A M = D y + E s' depends on the knot times only, so it is solved
    once in numpy (t must be concrete); M is then linear in the knot values and
    end slopes, and the spline is differentiable with respect to both."""
    n = t.shape[0]
    h = np.diff(t)
    a = np.zeros((n, n))
    dmat = np.zeros((n - 1, n))  # δ = dmat @ y
    dmat[np.arange(n - 1), np.arange(n - 1)] = -1 / h
    dmat[np.arange(n - 1), np.arange(1, n)] = 1 / h
    rhs = np.zeros((n, n))  # r = rhs @ y + ends @ s'
    ends = np.zeros((n, 2))
    for j in range(1, n - 1):
        a[j, j - 1], a[j, j], a[j, j + 1] = h[j - 1], 2 * (h[j - 1] + h[j]), h[j]
        rhs[j] = 6 * (dmat[j] - dmat[j - 1])
    if boundary == "natural":
        a[0, 0] = a[n - 1, n - 1] = 1.0
    elif boundary == "clamped":
        a[0, 0], a[0, 1] = 2 * h[0], h[0]
        rhs[0], ends[0, 0] = 6 * dmat[0], -6.0
        a[n - 1, n - 2], a[n - 1, n - 1] = h[-1], 2 * h[-1]
        rhs[n - 1], ends[n - 1, 1] = -6 * dmat[-1], 6.0
    else:  # periodic: M_0 − M_{n−1} = 0 and s'(t_0) − s'(t_{n−1}) = 0, where
        # s'(t_0) = δ_0 − h_0 (2M_0 + M_1)/6, s'(t_{n−1}) = δ_{n−2} + h_{n−2}(M_{n−2} + 2M_{n−1})/6
        a[0, 0], a[0, n - 1] = 1.0, -1.0
        a[n - 1, 0] += -2 * h[0]
        a[n - 1, 1] += -h[0]
        a[n - 1, n - 2] += -h[-1]
        a[n - 1, n - 1] += -2 * h[-1]
        rhs[n - 1] = 6 * (dmat[-1] - dmat[0])
    inv = np.linalg.inv(a)
    return inv @ rhs, inv @ ends


def _tridiagonal_second_derivatives(t, y, boundary, end_slopes):
    """The knot second derivatives M of :func:`_second_derivatives`' system for concrete
    knot values and a natural or clamped end, by the Thomas algorithm (O(n) time and
    memory: a record of 1e5 samples needs no n × n matrix)."""
    n = t.shape[0]
    h = np.diff(t)
    delta = np.diff(y) / h
    sub, diag, sup, r = np.zeros(n), np.ones(n), np.zeros(n), np.zeros(n)
    sub[1:-1], diag[1:-1], sup[1:-1] = h[:-1], 2 * (h[:-1] + h[1:]), h[1:]
    r[1:-1] = 6 * (delta[1:] - delta[:-1])
    if boundary == "clamped":
        diag[0], sup[0], r[0] = 2 * h[0], h[0], 6 * (delta[0] - end_slopes[0])
        sub[-1], diag[-1], r[-1] = h[-1], 2 * h[-1], 6 * (end_slopes[1] - delta[-1])
    c, d = np.zeros(n), np.zeros(n)
    c[0], d[0] = sup[0] / diag[0], r[0] / diag[0]
    for j in range(1, n):  # forward sweep; the system is diagonally dominant
        den = diag[j] - sub[j] * c[j - 1]
        c[j] = sup[j] / den
        d[j] = (r[j] - sub[j] * d[j - 1]) / den
    m = np.zeros(n)
    m[-1] = d[-1]
    for j in range(n - 2, -1, -1):
        m[j] = d[j] - c[j] * m[j + 1]
    return m


class CubicSplineSignal(AbstractSignal):
    """Cubic spline x(t) through knots (t_j, x_j): C² on [t_0, t_{n−1}].

    On [t_j, t_{j+1}], with h_j = t_{j+1} − t_j, u = t − t_j, w = t_{j+1} − t,

        s(t) = [M_j w³ + M_{j+1} u³]/(6h_j) + (x_j/h_j − M_j h_j/6) w
               + (x_{j+1}/h_j − M_{j+1} h_j/6) u,

    where the knot second derivatives M solve the tridiagonal continuity system
    of the chosen end condition. Outside the knot span the end polynomials are
    extended, except with ``boundary="periodic"`` where t is wrapped into the
    span (period t_{n−1} − t_0, x_0 = x_{n−1} required), so the signal is C²
    for all t. Derivatives in t: :func:`time_derivatives`, or automatic
    differentiation directly; they are exact for the piece containing t.

    Build with :meth:`through` (knot times concrete); the stored coefficients
    are then differentiable with respect to the knot values and end slopes.

    Attributes:
        knot_times: t_j, strictly increasing [s], shape (n,), n >= 3.
        knot_values: x_j [signal unit, e.g. m], shape (n,).
        second_derivatives: M_j [signal unit/s²], shape (n,).
        periodic: wrap t into [t_0, t_{n−1}) (static).
    """

    knot_times: Array
    knot_values: Array
    second_derivatives: Array
    periodic: bool = eqx.field(static=True, default=False)

    units: ClassVar[dict] = {"knot_times": "s", "knot_values": "signal",
                             "second_derivatives": "signal/s^2"}

    def __check_init__(self):
        name = "CubicSplineSignal"
        check(name, "knot_times", self.knot_times, "s",
              lambda a: (a.ndim >= 1) and a.shape[-1] >= 3, "an array of at least 3 knots")
        check(name, "knot_times", self.knot_times, "s",
              lambda a: np.all(np.diff(a, axis=-1) > 0), "strictly increasing")
        check(name, "knot_values", self.knot_values, "signal unit",
              lambda a: a.shape == np.shape(self.knot_times), "the same shape as knot_times")

    @classmethod
    def through(cls, knot_times: ArrayLike, knot_values: ArrayLike, boundary: str = "natural",
                end_slopes: ArrayLike = (0.0, 0.0)):
        """The C² cubic spline through the knots.

        Args:
            knot_times: [s], strictly increasing, at least 3 (concrete values).
            knot_values: [signal unit].
            boundary: ``"natural"`` (s'' = 0 at both ends), ``"clamped"`` (s' =
                ``end_slopes`` at the ends) or ``"periodic"`` (s, s', s'' equal at
                both ends; requires knot_values[0] == knot_values[-1]).
            end_slopes: (s'(t_0), s'(t_{n−1})) for ``"clamped"`` [signal unit/s].
        """
        if boundary not in BOUNDARIES:
            raise ValueError(f"CubicSplineSignal.through(boundary={boundary!r}): "
                             f"expected one of {BOUNDARIES}")
        t = np.asarray(knot_times, float)
        concrete = not any(isinstance(v, jax.core.Tracer)
                           for v in jax.tree.leaves((knot_values, end_slopes)))
        xp = np if concrete else jnp  # concrete knots stay constants even inside jit
        y = xp.asarray(knot_values, float)
        check("CubicSplineSignal", "knot_times", t, "s",
              lambda a: a.ndim == 1 and a.shape[0] >= 3 and np.all(np.diff(a) > 0),
              "a 1-D strictly increasing array of at least 3 knots")
        check("CubicSplineSignal", "knot_values", y, "signal unit",
              lambda a: a.shape == t.shape, f"of shape {t.shape} like knot_times")
        if boundary == "periodic":
            check("CubicSplineSignal", "knot_values", y, "signal unit",
                  lambda a: np.isclose(a[0], a[-1], rtol=0.0, atol=1e-12 * np.max(np.abs(a))),
                  "equal at the first and last knot for boundary='periodic'")
        if concrete and boundary != "periodic":
            m = _tridiagonal_second_derivatives(t, y, boundary, np.asarray(end_slopes, float))
        else:
            w, v = _second_derivatives(t, boundary)
            m = w @ y + v @ xp.asarray(end_slopes, float)
        if concrete:
            with jax.ensure_compile_time_eval():
                return cls(jnp.asarray(t), jnp.asarray(y), jnp.asarray(m),
                           periodic=(boundary == "periodic"))
        return cls(jnp.asarray(t), y, m, periodic=(boundary == "periodic"))

    def __call__(self, t):
        tk, y, m = self.knot_times, self.knot_values, self.second_derivatives
        t = jnp.asarray(t, float)
        if self.periodic:
            t = tk[0] + jnp.mod(t - tk[0], tk[-1] - tk[0])
        j = jnp.clip(jnp.searchsorted(tk, t, side="right") - 1, 0, tk.shape[0] - 2)
        h = tk[j + 1] - tk[j]
        u = t - tk[j]
        w = tk[j + 1] - t
        return ((m[j] * w**3 + m[j + 1] * u**3) / (6 * h)
                + (y[j] / h - m[j] * h / 6) * w + (y[j + 1] / h - m[j + 1] * h / 6) * u)
