"""Closed-form identification of the leaky servovalve from manufacturer data (Section 4.4).

For a symmetric servovalve with matched ports (K = K_iS = K_iR, k = k_iS = k_iR)
the three leakage-model parameters follow from three standard catalogue items:

1. the rated flow Q_max at rated input I_max, no load     → K    (eq. 4.13)
2. the null leakage Q_S(0) with blocked control ports      → x_0  (eq. 4.14)
3. the pressure-sensitivity curve P_L(x), read at x = x_0  → k    (eqs. 4.15–4.16)

The valve "opening" x may be the spool position [m] or, as in Section 4.5, the
input current [A]; written [x] below. ``x_0`` is then in [x] and ``K`` in
m³/(s·Pa^½·[x]).

Every function here is JAX-traceable (``jit``, ``vmap``, ``grad``) and works in
float64. Arguments are checked when they are concrete; under a transformation
the checks are skipped and a value outside the model's range gives NaN.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..._checks import ParameterError, _concrete, _fmt, check, nonnegative, positive
from .servo import symmetric_internal_leakage, symmetric_load_pressure

#: Open interval of P_L(x_0)/(P_S − P_R) reachable with 0 < k < ∞ (text after eq. 4.16).
LOAD_PRESSURE_RATIO_RANGE = (0.6, 1.0)


class LeakageParameters(NamedTuple):
    """Parameters of the symmetric, matched leaky servovalve (Section 4.3).

    Attributes:
        flow_gain: K [m³/(s·Pa^½·[x])] (> 0).
        null_opening: x_0, equivalent opening at null [x] (> 0).
        leakage_gain: k [-] (>= 0).
    """

    flow_gain: ArrayLike
    null_opening: ArrayLike
    leakage_gain: ArrayLike


def _finite(owner, name, value, unit):
    check(owner, name, value, unit, lambda a: True, "real-valued")


def _f64(value):
    return jnp.asarray(value, dtype=float)


def rated_flow_gain(rated_flow, rated_input, pressure_drop):
    """Flow gain K = √2·Q_max / (√ΔP · I_max), eq. (4.13) [m³/(s·Pa^½·[x])].

    The classical no-leakage model at rated input and no load gives
    Q_max = K √(ΔP/2) I_max: each of the two open metering lands takes half of ΔP.
    In the thesis ΔP is P_S − P_R at no load, which equals the valve pressure drop
    P_V = P_S − P_R − P_L at P_L = 0 — the condition at which ratings are
    specified. Catalogue ratings quote that valve drop (the Moog 760-723A of
    Section 4.5 is rated 40 L/min at a 70 bar *valve* pressure drop and 25 mA), so
    pass the rating's drop here, not the supply pressure of another test.

    Args:
        rated_flow: Q_max, no-load rated flow [m³/s] (> 0).
        rated_input: I_max, rated input [x] (> 0), e.g. rated current [A].
        pressure_drop: ΔP = P_V at which Q_max is rated [Pa] (> 0).
    """
    owner = "rated_flow_gain"
    positive(owner, "rated_flow", rated_flow, "m^3/s")
    positive(owner, "rated_input", rated_input, "[x]")
    positive(owner, "pressure_drop", pressure_drop, "Pa")
    return jnp.sqrt(2.0) * _f64(rated_flow) / (jnp.sqrt(_f64(pressure_drop)) * _f64(rated_input))


def null_opening_from_leakage(null_leakage, flow_gain, pressure_difference):
    """Null opening x_0 = Q_S(0) / (√2 K √(P_S − P_R)), eq. (4.14) [x].

    From eq. (4.11) at x = 0, where f(0) = 1: Q_S(0) = √2 K (P_S − P_R)^½ x_0.

    Args:
        null_leakage: Q_S(0), internal leakage at null with blocked ports [m³/s] (> 0).
        flow_gain: K [m³/(s·Pa^½·[x])] (> 0).
        pressure_difference: P_S − P_R of the leakage test [Pa] (> 0).
    """
    owner = "null_opening_from_leakage"
    positive(owner, "null_leakage", null_leakage, "m^3/s")
    positive(owner, "flow_gain", flow_gain, "m^3/(s Pa^0.5 [x])")
    positive(owner, "pressure_difference", pressure_difference, "Pa")
    return _f64(null_leakage) / (jnp.sqrt(2.0) * _f64(flow_gain)
                                 * jnp.sqrt(_f64(pressure_difference)))


def load_pressure_at_null_opening(leakage_gain, pressure_difference):
    """P_L(x_0) = (4(1+k)² − 1)/(4(1+k)² + 1)·(P_S − P_R), eq. (4.15) [Pa].

    This is eq. (4.12) at x = x_0, where f(x_0) = 4(1+k)². It rises monotonically
    from 0.6·(P_S − P_R) at k = 0 towards P_S − P_R as k → ∞.

    Args:
        leakage_gain: k [-] (>= 0).
        pressure_difference: P_S − P_R of the pressure-sensitivity test [Pa] (> 0).
    """
    owner = "load_pressure_at_null_opening"
    nonnegative(owner, "leakage_gain", leakage_gain, "1")
    positive(owner, "pressure_difference", pressure_difference, "Pa")
    f = 4.0 * (1.0 + _f64(leakage_gain)) ** 2
    return (f - 1.0) / (f + 1.0) * _f64(pressure_difference)


def leakage_gain_from_load_pressure(load_pressure_at_x0, pressure_difference):
    """Leakage gain k = ½ √((ΔP + P_L(x_0)) / (ΔP − P_L(x_0))) − 1, eq. (4.16) [-].

    ΔP = P_S − P_R. A k > 0 exists only for 0.6 < P_L(x_0)/ΔP < 1 (text after
    eq. 4.16); outside that open interval a :class:`hydrajax.ParameterError`
    (a ``ValueError``) is raised, or NaN is returned under a JAX transformation.

    Args:
        load_pressure_at_x0: P_L(x_0), blocked-port load pressure at x = x_0 [Pa].
        pressure_difference: P_S − P_R of the pressure-sensitivity test [Pa] (> 0).
    """
    owner = "leakage_gain_from_load_pressure"
    positive(owner, "pressure_difference", pressure_difference, "Pa")
    _finite(owner, "load_pressure_at_x0", load_pressure_at_x0, "Pa")
    _check_ratio(owner, load_pressure_at_x0, pressure_difference, "load_pressure_at_x0")
    dp, pl = _f64(pressure_difference), _f64(load_pressure_at_x0)
    r = pl / dp
    lo, hi = LOAD_PRESSURE_RATIO_RANGE
    valid = (r > lo) & (r < hi)
    r_safe = jnp.where(valid, r, 0.8)
    k = 0.5 * jnp.sqrt((1.0 + r_safe) / (1.0 - r_safe)) - 1.0
    return jnp.where(valid, k, jnp.nan)


def _check_ratio(owner, load_pressure, pressure_difference, name, context=""):
    pl, dp = _concrete(load_pressure), _concrete(pressure_difference)
    if pl is None or dp is None:
        return
    r = pl / dp
    lo, hi = LOAD_PRESSURE_RATIO_RANGE
    if not np.all((r > lo) & (r < hi)):
        raise ParameterError(
            f"{owner}({name}={_fmt(pl)} Pa, pressure_difference={_fmt(dp)} Pa){context}: "
            f"the ratio {name}/pressure_difference = {_fmt(r)} must lie in the open "
            f"interval {lo} < P_L(x0)/(P_S - P_R) < {hi:g}, the only range in which "
            "eq. (4.16) gives a leakage gain k > 0")


def _interpolate(xs, ys, q):
    """Linear interpolation of the points (xs, ys) at q, in any order.

    Points with equal abscissae (repeated readings, both sweep directions of a
    cycled test) are averaged first. Returns (value, inside) where ``inside`` says
    whether q lies within [min xs, max xs]; the value is NaN outside."""
    x_lo = jnp.max(jnp.where(xs <= q, xs, -jnp.inf))
    x_hi = jnp.min(jnp.where(xs >= q, xs, jnp.inf))
    inside = jnp.isfinite(x_lo) & jnp.isfinite(x_hi)

    def mean_at(xv):
        hit = xs == xv
        return jnp.sum(jnp.where(hit, ys, 0.0)) / jnp.maximum(jnp.sum(hit), 1)

    y_lo, y_hi = mean_at(x_lo), mean_at(x_hi)
    span = x_hi - x_lo
    spread = inside & (span > 0)
    t = jnp.where(spread, (q - jnp.where(inside, x_lo, 0.0)) / jnp.where(spread, span, 1.0), 0.0)
    return jnp.where(inside, y_lo + t * (y_hi - y_lo), jnp.nan), inside


@jax.jit
def _odd_part_at(xs, ps, x0):
    """(P_L(x0) − P_L(−x0))/2 when the curve covers both, else the covered side."""
    p_plus, in_plus = _interpolate(xs, ps, x0)
    p_minus, in_minus = _interpolate(xs, ps, -x0)
    return jnp.where(in_plus & in_minus, 0.5 * (p_plus - p_minus),
                     jnp.where(in_plus, p_plus, -p_minus))


def _check_curve(owner, inputs, load_pressures):
    for name, value, unit in (("inputs", inputs, "[x]"), ("load_pressures", load_pressures, "Pa")):
        check(owner, name, value, unit, lambda a: a.ndim == 1 and a.size >= 2,
              "a one-dimensional array of at least 2 points")
    xs, ps = np.shape(inputs), np.shape(load_pressures)
    if xs != ps:
        raise ParameterError(
            f"{owner}(inputs shape {xs}, load_pressures shape {ps}): load_pressures [Pa] "
            "must have the same shape as inputs (one load pressure per input)")


def identify_from_manufacturer_data(rated_flow, rated_input, null_leakage, inputs,
                                    load_pressures, pressure_difference, *,
                                    rated_pressure_drop=None) -> LeakageParameters:
    """(K, x_0, k) from rated flow, null leakage and the pressure-sensitivity curve (Sec. 4.4).

    K from eq. (4.13), x_0 from eq. (4.14), then P_L(x_0) is read from the
    pressure-sensitivity curve by linear interpolation and k follows from eq.
    (4.16). When the curve covers both x_0 and −x_0, the odd part
    (P_L(x_0) − P_L(−x_0))/2 is used, which removes a null offset (a symmetric
    valve has an odd P_L(x)); otherwise the side that is covered. The curve may be
    in any order; repeated inputs are averaged (a cycled test's two sweep
    directions are thereby averaged where they share an input value).

    Args:
        rated_flow: Q_max, no-load rated flow [m³/s] (> 0).
        rated_input: I_max, rated input [x] (> 0).
        null_leakage: Q_S(0), internal leakage at null, ports blocked [m³/s] (> 0).
        inputs: valve inputs x of the pressure-sensitivity curve [x], shape (n,).
        load_pressures: P_L = P_1 − P_2 at ``inputs``, ports blocked [Pa], shape (n,),
            positive for positive inputs.
        pressure_difference: P_S − P_R of the leakage and pressure-sensitivity tests [Pa].
        rated_pressure_drop: valve pressure drop at which ``rated_flow`` is rated [Pa];
            default ``pressure_difference`` (the thesis's 4.13 with P_S − P_R).

    Returns:
        LeakageParameters(flow_gain, null_opening, leakage_gain).
    """
    owner = "identify_from_manufacturer_data"
    _check_curve(owner, inputs, load_pressures)
    positive(owner, "pressure_difference", pressure_difference, "Pa")
    if rated_pressure_drop is None:
        rated_pressure_drop = pressure_difference
    flow_gain = rated_flow_gain(rated_flow, rated_input, rated_pressure_drop)
    x0 = null_opening_from_leakage(null_leakage, flow_gain, pressure_difference)

    p_x0 = _odd_part_at(_f64(inputs), _f64(load_pressures), x0)

    x0_c, xs_c = _concrete(x0), _concrete(inputs)
    if x0_c is not None and xs_c is not None:
        if not (xs_c.min() <= x0_c <= xs_c.max() or xs_c.min() <= -x0_c <= xs_c.max()):
            raise ParameterError(
                f"{owner}(inputs=[{xs_c.min():.6g} .. {xs_c.max():.6g}]): the "
                f"pressure-sensitivity curve must cover x0 = {x0_c:.6g} or -x0 "
                "(x0 from the rated flow and null leakage, eqs. 4.13-4.14) [x]")
        _check_ratio(owner, p_x0, pressure_difference, "P_L(x0)",
                     context=(f" with P_L(x0) read at x0 = {x0_c:.6g} [x] from "
                              "load_pressures (a curve that falls with the input needs "
                              "its sign flipped)"))
    k = leakage_gain_from_load_pressure(p_x0, pressure_difference)
    return LeakageParameters(flow_gain, x0, k)


def synthetic_manufacturer_data(params: LeakageParameters, pressure_difference, rated_input,
                                inputs, *, rated_pressure_drop=None) -> dict:
    """The catalogue data that a valve with ``params`` would show (Sections 4.3–4.4).

    Args:
        params: LeakageParameters(K, x_0, k).
        pressure_difference: P_S − P_R of the leakage and pressure-sensitivity tests [Pa].
        rated_input: I_max [x] (> 0).
        inputs: valve inputs x at which the curves are evaluated [x].
        rated_pressure_drop: valve pressure drop of the flow rating [Pa]; default
            ``pressure_difference``.

    Returns:
        dict with ``rated_flow`` [m³/s] (the classical no-leakage Q_max =
        K √(ΔP_rated/2) I_max that eq. 4.13 inverts), ``null_leakage`` [m³/s]
        (eq. 4.11 at x = 0), ``load_pressures`` [Pa] (eq. 4.12 at ``inputs``) and
        ``leakage`` [m³/s] (eq. 4.11 at ``inputs``).
    """
    owner = "synthetic_manufacturer_data"
    flow_gain, x0, k = params
    positive(owner, "flow_gain", flow_gain, "m^3/(s Pa^0.5 [x])")
    positive(owner, "null_opening", x0, "[x]")
    nonnegative(owner, "leakage_gain", k, "1")
    positive(owner, "pressure_difference", pressure_difference, "Pa")
    positive(owner, "rated_input", rated_input, "[x]")
    _finite(owner, "inputs", inputs, "[x]")
    if rated_pressure_drop is None:
        rated_pressure_drop = pressure_difference
    positive(owner, "rated_pressure_drop", rated_pressure_drop, "Pa")
    return _synthetic(*(_f64(v) for v in (flow_gain, x0, k, pressure_difference, rated_input,
                                          inputs, rated_pressure_drop)))


@jax.jit
def _synthetic(flow_gain, x0, k, dp, rated_input, xs, rated_drop):
    return {
        "rated_flow": flow_gain * jnp.sqrt(rated_drop / 2.0) * rated_input,
        "null_leakage": symmetric_internal_leakage(0.0, flow_gain, x0, k, dp),
        "load_pressures": symmetric_load_pressure(xs, x0, k, dp),
        "leakage": symmetric_internal_leakage(xs, flow_gain, x0, k, dp),
    }
