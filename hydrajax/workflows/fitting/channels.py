"""Data channels: what is measured, how the model predicts it, how much to trust it.

A :class:`Channel` holds one measured curve or signal ``observed`` (any shape),
the ``inputs`` its prediction needs (a pytree: currents and a supply, save
times, …), a ``prediction(model, inputs)`` function returning an array of the
same shape, and a noise level ``sigma`` (scalar or per point, in the unit of
the data). Its weighted residuals are

    r = weight · (prediction − observed) / sigma,

so with ``sigma`` the measurement noise standard deviation and ``weight = 1``
the fit is maximum-likelihood under Gaussian noise and the covariance is
absolute (``covariance="sigma"``).

Predictions for the static servovalve tests (Chapter 4) and for time series
through :func:`hydrajax.kernel.simulate` are provided; any function of
``(model, inputs)`` works.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from ..._checks import ParameterError, check, positive
from ...components.supply import Supply
from ...components.valves.base import AbstractValve
from ...kernel.simulate import simulate
from ...kernel.solver import SolverSettings


class Channel(eqx.Module):
    """One measured quantity and its model prediction.

    Attributes:
        name: label used in results (static).
        prediction: ``prediction(model, inputs) -> array`` shaped like ``observed``.
        inputs: pytree passed to ``prediction`` (may hold arrays; batched with the data).
        observed: the measurements, in SI units (``unit``).
        sigma: noise standard deviation, scalar or shaped like ``observed`` [``unit``] (> 0).
        weight: extra multiplier on the residuals [-] (>= 0), scalar or per point.
        unit: SI unit of ``observed`` (static, for reports).
    """

    name: str = eqx.field(static=True)
    prediction: Callable
    inputs: Any
    observed: Array = eqx.field(converter=lambda a: jnp.asarray(a, float))
    sigma: Array = eqx.field(converter=lambda a: jnp.asarray(a, float))
    weight: Array = eqx.field(default=1.0, converter=lambda a: jnp.asarray(a, float))
    unit: str = eqx.field(static=True, default="")

    def __check_init__(self):
        owner = f"Channel(name={self.name!r})"
        positive(owner, "sigma", self.sigma, self.unit)
        check(owner, "weight", self.weight, "1", lambda a: a >= 0, ">= 0")
        check(owner, "observed", self.observed, self.unit, lambda a: True, "real-valued")
        for field in ("sigma", "weight"):
            shp = np.shape(getattr(self, field))
            if shp not in ((), np.shape(self.observed)):
                raise ParameterError(f"{owner}: {field} has shape {shp}; expected a scalar "
                                     f"or the shape of observed {np.shape(self.observed)}")

    def predict(self, model):
        return self.prediction(model, self.inputs)

    def raw_residuals(self, model):
        """prediction − observed, in the data's unit."""
        return self.predict(model) - self.observed

    def residuals(self, model):
        """weight·(prediction − observed)/sigma [-]."""
        return self.weighted(self.raw_residuals(model))

    def weighted(self, raw):
        """weight·raw/sigma [-] for raw residuals ``raw`` (prediction − observed)."""
        return self.weight * raw / self.sigma


def stack_channels(channel_sets):
    """Stack several equally shaped tuples of channels along a new leading axis
    (one row per dataset), for :func:`hydrajax.workflows.fitting.fit_many`."""
    arrays = [eqx.filter(cs, eqx.is_array) for cs in channel_sets]
    rest = eqx.filter(channel_sets[0], eqx.is_array, inverse=True)
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *arrays)
    return eqx.combine(stacked, rest)


# --- static servovalve tests (Chapter 4) ----------------------------------------


class AbstractCurveTerm(eqx.Module):
    """An extra additive contribution to the static test curves.

    The Chapter 4 model can be extended without touching it: a term adds its
    own share to each curve (zero by default) and its parameters are fitted by
    path like any other, e.g. ``"terms[0].<field>"`` of a :class:`ValveTestModel`."""

    def internal_leakage(self, x, supply: Supply):
        """Added Q_S [m³/s]."""
        return jnp.zeros_like(jnp.asarray(x, float))

    def load_pressure(self, x, supply: Supply):
        """Added P_L [Pa]."""
        return jnp.zeros_like(jnp.asarray(x, float))

    def control_flow(self, x, pressure_drop):
        """Added no-load control flow Q_L [m³/s]."""
        return jnp.zeros_like(jnp.asarray(x, float))


class ValveTestModel(eqx.Module):
    """A valve on the static test bench: blocked-port and no-load flow tests.

    Attributes:
        valve: the valve model (e.g. :class:`hydrajax.LeakyServovalve`, whose
            ``x`` may be the input current [A]).
        terms: extra curve terms (:class:`AbstractCurveTerm`), default none.
    """

    valve: AbstractValve
    terms: tuple = ()

    def internal_leakage(self, x, supply: Supply):
        """Q_S(x) with blocked control ports [m³/s] (eqs. 4.10, 4.3; 4.11 if symmetric).

        ``supply`` may hold one pressure per point (arrays shaped like ``x``)."""
        x = jnp.asarray(x, float)
        q = _pointwise(lambda xi, si: self.valve.internal_leakage(xi, si), x, supply)
        return q + sum((t.internal_leakage(x, supply) for t in self.terms), jnp.zeros_like(x))

    def load_pressure(self, x, supply: Supply):
        """P_L(x) = P_1 − P_2 with blocked control ports [Pa] (eqs. 4.6, 4.8; 4.12)."""
        x = jnp.asarray(x, float)
        p = _pointwise(lambda xi, si: self.valve.blocked_load_pressure(xi, si), x, supply)
        return p + sum((t.load_pressure(x, supply) for t in self.terms), jnp.zeros_like(x))

    def blocked_port_transient(self, x, supply: Supply, capacitance_per_interval):
        """(Q_S, P_L) along the samples ``x`` (file order) with the blocked ports behind a
        capacitance C each (``capacitance_per_interval`` = C/Δt [m³/(s·Pa)]), the
        valve's :meth:`~hydrajax.LeakyServovalve.blocked_port_transient` plus the terms."""
        x = jnp.asarray(x, float)
        p, q = self.valve.blocked_port_transient(x, supply, capacitance_per_interval)
        q = q + sum((t.internal_leakage(x, supply) for t in self.terms), jnp.zeros_like(x))
        pl = p[:, 0] - p[:, 1] + sum((t.load_pressure(x, supply) for t in self.terms),
                                     jnp.zeros_like(x))
        return q, pl

    def control_flow(self, x, pressure_drop):
        """No-load control flow Q_L = (Q_1 + Q_2)/2 [m³/s] of the flow-gain test.

        The ports are joined through a flow meter (P_L = 0) and the valve drop
        ``pressure_drop`` [Pa] is P_S − P_R; P_1 = P_2 = (P_S + P_R)/2, which is
        exact for a symmetric valve (eqs. 4.2, 4.4, 4.5)."""
        x = jnp.asarray(x, float)
        supply = Supply(pressure_drop, 0.0)
        mid = jnp.stack([pressure_drop / 2.0, pressure_drop / 2.0])

        def one(xi):
            q1, q2 = self.valve.port_flows(xi, mid, supply)
            return (q1 + q2) / 2.0

        q = jax.vmap(one)(x.ravel()).reshape(x.shape)
        return q + sum((t.control_flow(x, pressure_drop) for t in self.terms), jnp.zeros_like(x))


def _pointwise(fn, x, supply):
    """fn(x_i, supply_i) over the points of x, supply leaves broadcast to x's shape."""
    flat = jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, float), x.shape).ravel(),
                        supply)
    return jax.vmap(fn)(x.ravel(), flat).reshape(x.shape)


def as_test_model(model) -> ValveTestModel:
    return model if isinstance(model, ValveTestModel) else ValveTestModel(model)


def predict_internal_leakage(model, inputs):
    """Prediction for Q_S [m³/s]; ``inputs = (x, supply)``."""
    x, supply = inputs
    return as_test_model(model).internal_leakage(x, supply)


def predict_load_pressure(model, inputs):
    """Prediction for blocked-port P_L [Pa]; ``inputs = (x, supply)``."""
    x, supply = inputs
    return as_test_model(model).load_pressure(x, supply)


def predict_control_flow(model, inputs):
    """Prediction for no-load Q_L [m³/s]; ``inputs = (x, pressure_drop, sign)``:
    ``sign`` (±1) carries a bench's sign convention."""
    x, pressure_drop, sign = inputs
    return sign * as_test_model(model).control_flow(x, pressure_drop)


def leakage_channel(x, observed, supply: Supply, sigma, *, name="Q_S", weight=1.0):
    """Internal-leakage curve Q_S(x) [m³/s] at ``supply`` (one, or one per point)."""
    return Channel(name, predict_internal_leakage, (jnp.asarray(x, float), supply),
                   observed, sigma, weight, "m^3/s")


def load_pressure_channel(x, observed, supply: Supply, sigma, *, name="P_L", weight=1.0):
    """Pressure-sensitivity curve P_L(x) [Pa], blocked ports, at ``supply`` (one, or per point)."""
    return Channel(name, predict_load_pressure, (jnp.asarray(x, float), supply),
                   observed, sigma, weight, "Pa")


def control_flow_channel(x, observed, pressure_drop, sigma, *, sign=1.0, name="Q_L",
                         weight=1.0):
    """No-load flow-gain curve Q_L(x) [m³/s] at valve pressure drop ``pressure_drop`` [Pa]."""
    return Channel(name, predict_control_flow,
                   (jnp.asarray(x, float), jnp.asarray(pressure_drop, float),
                    jnp.asarray(sign, float)), observed, sigma, weight, "m^3/s")


# --- time series through the kernel ---------------------------------------------


class SimulatedOutput(eqx.Module):
    """Prediction of a time series: ``simulate(system, ts, settings)`` then one output.

    Forward-mode sensitivities through diffrax (``diffrax.ForwardMode()``) are
    used, as the Levenberg–Marquardt Jacobian is built column by column with
    JVPs.

    Attributes:
        output: a key of ``SimulationResult.outputs`` or a state name (static).
        settings: solver settings of the simulation.
    """

    output: str = eqx.field(static=True)
    settings: SolverSettings

    def __call__(self, system, ts):
        result = simulate(system, ts, self.settings, adjoint=diffrax.ForwardMode())
        if self.output in system.state_names:
            return result.states[:, system.state_names.index(self.output)]
        return result.outputs[self.output]


def time_series_channel(output: str, ts: ArrayLike, observed, sigma, settings: SolverSettings,
                        *, unit="", weight=1.0, name=None):
    """A measured time series of ``output`` (state or output name) at times ``ts`` [s]."""
    return Channel(name or output, SimulatedOutput(output, settings), jnp.asarray(ts, float),
                   observed, sigma, weight, unit)
