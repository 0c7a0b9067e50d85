"""Fitting the Chapter 4 leakage model to static bench curves, and describing the misfit.

Curves arrive as plain arrays in SI units (the face reads the files): input
current x [A] and, per test,

* ``leakage``: total internal leakage Q_S [m³/s], ports blocked, at P_S − P_R;
* ``pressure_gain``: load pressure P_L [Pa], ports blocked, at P_S − P_R;
* ``flow_gain``: no-load control flow [m³/s] at a valve pressure drop ΔP_V,
  with the bench's sign convention ``sign`` (±1).

All curves are fitted together with one (K, x_0, k) (or any parameter list).

A cycled test holds both sweep directions; :func:`sweep_direction` recovers the
direction of each row from the file order. Models whose curves depend on it
(a hysteresis) are :class:`AbstractSweptBenchModel`\\ s; a
:class:`~hydrajax.workflows.fitting.ValveTestModel` (or a bare valve) sees no
direction. One :class:`BenchCurveData` serves both.
"""

from __future__ import annotations

import abc
import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ...components.supply import Supply
from ...components.valves.identification import identify_from_manufacturer_data
from .channels import Channel, ValveTestModel, as_test_model

CURVE_KINDS = ("leakage", "pressure_gain", "flow_gain")


class AbstractSweptBenchModel(eqx.Module):
    """A model of the static bench tests whose curves depend on the sweep direction.

    ``direction`` is +1 where the input is being swept up, −1 down, 0 at turning
    points (:func:`sweep_direction`), one per point of ``x``. ``sample_interval``
    [s] is the time between rows of a curve recorded at a known rate (``None``: no
    time base); a model with dynamics simulates such a curve in file order."""

    @abc.abstractmethod
    def internal_leakage(self, x, direction, supply: Supply, sample_interval=None):
        """Q_S(x) with blocked control ports [m³/s]."""

    @abc.abstractmethod
    def load_pressure(self, x, direction, supply: Supply, sample_interval=None):
        """P_L(x) = P_1 − P_2 with blocked control ports [Pa]."""

    @abc.abstractmethod
    def control_flow(self, x, direction, pressure_drop, sample_interval=None):
        """No-load control flow Q_L(x) [m³/s] at the valve drop ``pressure_drop`` [Pa]."""


class _DirectionFree(AbstractSweptBenchModel):
    """A :class:`ValveTestModel` seen as a swept model: neither the direction nor the
    time base matters."""

    test: ValveTestModel

    def internal_leakage(self, x, direction, supply, sample_interval=None):
        return self.test.internal_leakage(x, supply)

    def load_pressure(self, x, direction, supply, sample_interval=None):
        return self.test.load_pressure(x, supply)

    def control_flow(self, x, direction, pressure_drop, sample_interval=None):
        return self.test.control_flow(x, pressure_drop)


def as_swept_model(model) -> AbstractSweptBenchModel:
    """``model`` itself when its curves depend on the sweep direction, else the
    :class:`ValveTestModel` (or bare valve) ``model`` with the direction ignored."""
    if isinstance(model, AbstractSweptBenchModel):
        return model
    return _DirectionFree(as_test_model(model))


def _predict_internal_leakage(model, inputs):
    x, direction, supply, dt = inputs
    return as_swept_model(model).internal_leakage(x, direction, supply, dt)


def _predict_load_pressure(model, inputs):
    x, direction, supply, dt = inputs
    return as_swept_model(model).load_pressure(x, direction, supply, dt)


def _predict_control_flow(model, inputs):
    x, direction, pressure_drop, sign, dt = inputs
    return sign * as_swept_model(model).control_flow(x, direction, pressure_drop, dt)


@dataclasses.dataclass(frozen=True)
class BenchCurveData:
    """One static test curve in SI units, rows in file order.

    Attributes:
        kind: ``"leakage"``, ``"pressure_gain"`` or ``"flow_gain"``.
        x: input current [A], file order.
        y: Q_S [m³/s], P_L [Pa] or Q_L [m³/s].
        sigma: noise level of ``y`` [SI unit of y] (> 0).
        pressure_difference: P_S − P_R (leakage, pressure gain) or the valve drop
            ΔP_V (flow gain) [Pa].
        sign: bench sign convention of ``y`` (±1).
        name: channel name (default: ``kind``).
        sample_interval: time between rows [s] where the rows were logged at a known
            rate, else ``None`` (the rows are then points of a static curve).
    """

    kind: str
    x: np.ndarray
    y: np.ndarray
    sigma: float
    pressure_difference: float
    sign: float = 1.0
    name: str = ""
    sample_interval: float | None = None

    def __post_init__(self):
        if self.kind not in CURVE_KINDS:
            raise ParameterError(f"BenchCurveData(kind={self.kind!r}): expected 'leakage', "
                                 "'pressure_gain' or 'flow_gain'")
        if self.sign not in (1.0, -1.0):
            raise ParameterError(f"BenchCurveData(sign={self.sign}): expected +1 or -1")
        if not self.name:
            object.__setattr__(self, "name", self.kind)
        if self.sample_interval is not None and not self.sample_interval > 0:
            raise ParameterError(f"BenchCurveData(sample_interval={self.sample_interval}): "
                                 "expected a time between rows > 0 [s], or None")

    @property
    def unit(self):
        return "Pa" if self.kind == "pressure_gain" else "m^3/s"

    @property
    def direction(self) -> np.ndarray:
        """Sweep direction of each row (:func:`sweep_direction`)."""
        return sweep_direction(self.x)

    def channel(self, weight=1.0) -> Channel:
        """The curve as a fit channel; ``weight`` (scalar or one per row, e.g. 0 on
        held-out rows) multiplies the residuals.

        The model is a :class:`ValveTestModel` (or a valve) or an
        :class:`AbstractSweptBenchModel`, which is also given the sweep direction."""
        x = jnp.asarray(self.x, float)
        d = jnp.asarray(self.direction, float)
        dt = self.sample_interval
        if self.kind == "flow_gain":
            inputs = (x, d, jnp.asarray(self.pressure_difference, float),
                      jnp.asarray(self.sign, float), dt)
            return Channel(self.name, _predict_control_flow, inputs, self.y, self.sigma,
                           weight, self.unit)
        supply = Supply(float(self.pressure_difference), 0.0)
        predict = (_predict_internal_leakage if self.kind == "leakage"
                   else _predict_load_pressure)
        return Channel(self.name, predict, (x, d, supply, dt), self.sign * np.asarray(self.y),
                       self.sigma, weight, self.unit)

    def predict(self, model):
        """Model curve at ``x`` in the data's sign convention (``model`` as for
        :meth:`channel`)."""
        m = as_swept_model(model)
        x = jnp.asarray(self.x, float)
        d = jnp.asarray(self.direction, float)
        dt = self.sample_interval
        if self.kind == "flow_gain":
            return self.sign * m.control_flow(x, d, self.pressure_difference, dt)
        supply = Supply(float(self.pressure_difference), 0.0)
        if self.kind == "leakage":
            return self.sign * m.internal_leakage(x, d, supply, dt)
        return self.sign * m.load_pressure(x, d, supply, dt)


def closed_form_from_curves(curves: dict, rated_input: float):
    """Section 4.4 estimate from bench curves, or the reason it does not exist.

    Rated flow = mean |flow| at |x| >= 0.98·rated_input; null leakage = mean Q_S
    within ±1 % of the rated input around null; P_L(x_0) interpolated.

    Returns:
        (LeakageParameters or None, dict of the inputs used, error message or None).
    """
    fg, lk, pg = curves["flow_gain"], curves["leakage"], curves["pressure_gain"]
    xf, yf = np.asarray(fg.x), fg.sign * np.asarray(fg.y)
    rated = np.abs(xf) >= 0.98 * rated_input
    rated_flow = float(np.mean(np.abs(yf[rated]))) if np.any(rated) else float("nan")
    xl, yl = np.asarray(lk.x), lk.sign * np.asarray(lk.y)
    near = np.abs(xl) <= 0.01 * rated_input
    null_leakage = float(np.mean(yl[near])) if np.any(near) else float(np.max(yl))
    used = {"rated_flow": rated_flow, "rated_input": rated_input,
            "rated_pressure_drop": fg.pressure_difference, "null_leakage": null_leakage,
            "pressure_difference": lk.pressure_difference}
    try:
        est = identify_from_manufacturer_data(
            rated_flow, rated_input, null_leakage, np.asarray(pg.x),
            pg.sign * np.asarray(pg.y), pg.pressure_difference,
            rated_pressure_drop=fg.pressure_difference)
    except ParameterError as e:
        return None, used, str(e)
    return est, used, None


def describe_misfit(curve: BenchCurveData, model: ValveTestModel, rated_input: float) -> dict:
    """Numbers that describe where the model misses a curve.

    * rms misfit overall, near null (|x| < 10 % rated) and far from null (|x| > 60 %);
    * mean residual far from null (a constant offset shows here);
    * for each sweep direction (rising / falling x, from the file order): rms misfit
      and, for the pressure gain, the input where P_L crosses zero.
    """
    x, y = np.asarray(curve.x), np.asarray(curve.y)
    pred = np.asarray(curve.predict(model))
    r = pred - y
    out = {"rms": float(np.sqrt(np.mean(r**2)))}
    near, far = np.abs(x) < 0.1 * rated_input, np.abs(x) > 0.6 * rated_input
    for lab, sel in (("near_null", near), ("far_from_null", far)):
        if np.any(sel):
            out[f"rms_{lab}"] = float(np.sqrt(np.mean(r[sel] ** 2)))
            out[f"mean_residual_{lab}"] = float(np.mean(r[sel]))
            out[f"mean_measured_{lab}"] = float(np.mean(y[sel]))
            out[f"mean_model_{lab}"] = float(np.mean(pred[sel]))
    direction = curve.direction
    for lab, sel in (("rising", direction > 0), ("falling", direction < 0)):
        if np.any(sel):
            out[f"rms_{lab}"] = float(np.sqrt(np.mean(r[sel] ** 2)))
            if curve.kind == "pressure_gain":
                out[f"zero_crossing_{lab}"] = _zero_crossing(x[sel], y[sel])
    if curve.kind == "pressure_gain":
        out["zero_crossing_model"] = _zero_crossing(x, pred)
    return out


def sweep_direction(x, window=None):
    """+1 where the input is being swept up, −1 down, 0 at turning points.

    Bench files repeat readings (4 significant digits), so the direction is the
    sign of x[i + w] − x[i − w] over a window w (default 1 % of the rows)."""
    x = np.asarray(x, float)
    w = max(1, x.size // 100) if window is None else int(window)
    padded = np.concatenate([np.full(w, x[0]), x, np.full(w, x[-1])])
    return np.sign(padded[2 * w:] - padded[:-2 * w])


def _zero_crossing(x, y):
    """Input where a curve crosses zero: median x of the points with |y| < 2 % of max |y|
    (robust to repeated readings and noise)."""
    band = np.abs(y) < 0.02 * np.max(np.abs(y))
    if not np.any(band):
        return float("nan")
    return float(np.median(x[band]))
