"""Sweep metric kind ``frequency_response``: the linearised system's response, per scenario.

Registered with the sweep engine (the engine imports no study): a sweep can
then produce Bode data batched over its axes. Options:

* ``model``, ``input`` (a parameter path or a signal path, as for
  :func:`~.linearise.linearise`), ``output`` (a state or output name);
* ``frequencies``: the frequencies [Hz] (quantities);
* ``quantity``: ``magnitude`` (|H|, output unit per input unit),
  ``magnitude_db`` (20 log10 |H|), ``phase_deg`` (unwrapped arg H, degrees)
  — each along the dimension ``NAME_frequency`` — or, over the same grid,
  ``peak_magnitude`` (max |H|), ``peak_frequency`` (its frequency) and
  ``bandwidth`` (the first grid frequency where |H| falls below |H(f_0)|/√2,
  NaN if it never does);
* ``input_unit``: the input's unit, for the magnitude's unit (``"m"`` for a
  spool command);
* ``operating_point``: ``initial`` (the scenario's initial state, default) or
  ``equilibrium`` (a Newton root find over the states named in ``free``, the
  others held; NaN where it does not converge).
"""

from __future__ import annotations

from typing import Literal

import jax.numpy as jnp
import optimistix as optx
import pydantic

from ...units import to_si
from ..sweep.metrics.base import AbstractSystemMetric, MetricOptions, register_metric
from .linearise import frequency_response_of, jacobians


class FrequencyResponseOptions(MetricOptions):
    """Options of ``frequency_response`` (see the module docstring)."""

    model: str
    input: str
    output: str
    frequencies: list[float | int | str] = pydantic.Field(min_length=1)
    quantity: Literal["magnitude", "magnitude_db", "phase_deg", "peak_magnitude",
                      "peak_frequency", "bandwidth"] = "magnitude"
    operating_point: Literal["initial", "equilibrium"] = "initial"
    free: list[str] | None = None
    input_unit: str = "input unit"

    @pydantic.field_validator("frequencies")
    @classmethod
    def _hz(cls, value):
        out = [to_si(v, "Hz") for v in value]
        if any(f < 0 for f in out) or sorted(out) != out:
            raise ValueError(f"increasing frequencies >= 0 Hz (got {value!r})")
        return out


VECTOR = ("magnitude", "magnitude_db", "phase_deg")


def _operating_point(opts, system):
    y0 = system.initial_state()
    if opts.operating_point == "initial":
        return y0, jnp.asarray(True)
    names = list(system.state_names)
    free = names if opts.free is None else opts.free
    unknown = [n for n in free if n not in names]
    if unknown:
        raise KeyError(f"frequency_response: free states {unknown} are not states of the "
                       f"model ({', '.join(names)})")
    idx = jnp.asarray([names.index(n) for n in free])
    scale = system.state_scale()

    def residual(z, _):
        return system.vector_field(0.0, y0.at[idx].set(z * scale[idx]))[idx] / scale[idx]

    sol = optx.root_find(residual, optx.Newton(rtol=1e-10, atol=1e-10), y0[idx] / scale[idx],
                         max_steps=100, throw=False)
    return y0.at[idx].set(sol.value * scale[idx]), sol.result == optx.RESULTS.successful


@register_metric("frequency_response")
class FrequencyResponse(AbstractSystemMetric):
    """The response of the model linearised about its operating point."""

    options = FrequencyResponseOptions

    def model(self, opts):
        return opts.model

    def unit(self, opts, output_units):
        if opts.quantity in ("peak_frequency", "bandwidth"):
            return "Hz"
        if opts.quantity in ("magnitude_db",):
            return "dB"
        if opts.quantity == "phase_deg":
            return "degree"
        out = output_units.get(opts.model, {}).get(opts.output, "?")
        return f"({out})/({opts.input_unit})"

    def describe(self, opts):
        return (f"{opts.quantity} of the response of {opts.output} to {opts.input} "
                f"({opts.model}, linearised about its {opts.operating_point} state)")

    def extra_dims(self, name, opts):
        if opts.quantity not in VECTOR:
            return {}
        return {f"{name}_frequency": (list(opts.frequencies), "Hz",
                                      f"frequencies of {name}")}

    def evaluate(self, opts, system):
        y, ok = _operating_point(opts, system)
        a, b, c, d = jacobians(system, opts.input, opts.output, y)
        f = jnp.asarray(opts.frequencies, float)
        h = frequency_response_of(a, b, c, d, f)
        mag = jnp.abs(h)
        if opts.quantity == "magnitude":
            value = mag
        elif opts.quantity == "magnitude_db":
            value = 20 * jnp.log10(mag)
        elif opts.quantity == "phase_deg":
            value = jnp.degrees(jnp.unwrap(jnp.angle(h)))
        elif opts.quantity == "peak_magnitude":
            value = jnp.max(mag)
        elif opts.quantity == "peak_frequency":
            value = f[jnp.argmax(mag)]
        else:
            below = mag < mag[0] / jnp.sqrt(2.0)
            value = jnp.where(jnp.any(below), f[jnp.argmax(below)], jnp.nan)
        return jnp.where(ok, value, jnp.nan)
