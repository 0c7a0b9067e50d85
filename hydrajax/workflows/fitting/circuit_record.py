"""A circuit's parameters fitted to a logged record (``hydrajax fit`` with ``kind = "circuit"``).

The record is a set of measured time series of the circuit's states or outputs
(``pump_line.P``, ``cylinder.x_p``, ``relief.Q``) at times t [s], counted from
the circuit's initial state at t = 0. The parameters are named by their netlist
paths (:meth:`~hydrajax.systems.netlist.Netlist.parameters`:
``elements.relief.flow_gradient``, ``fluid.bulk_modulus``), the same names a
sweep axis uses, and fitted by :func:`~hydrajax.workflows.fitting.fit`
(weighted least squares, each channel weighted by its noise level σ, with
forward-mode sensitivities through the solve).

* :class:`RecordChannel`, :class:`CircuitRecord` — the measured series, in SI;
* :class:`CircuitParameter` — a parameter to fit: path, bounds, scaling, start;
* :func:`fit_circuit_record` — checks names and starts, fits, and returns a
  :class:`CircuitFit` (the :class:`~hydrajax.workflows.fitting.FitResult`, the
  rms misfit per channel at the start and at the estimate, and the fitted
  model's prediction of every channel).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ...kernel.simulate import simulate
from ...kernel.solver import SolverSettings
from ...kernel.status import Status
from ...systems.netlist import Netlist
from .parameters import SCALES, FitParameter
from .channels import time_series_channel
from .solve import FitResult, FitSettings, fit

#: The value of the fit configuration's ``kind`` key.
KIND = "circuit"


@dataclasses.dataclass(frozen=True)
class RecordChannel:
    """One measured series.

    Attributes:
        output: the circuit state or output it measures (``"pump_line.P"``).
        column: the record column it was read from (for reports).
        observed: the samples, in ``unit``.
        sigma: its noise level (> 0), in ``unit``.
        unit: the SI unit of the state or output.
    """

    output: str
    column: str
    observed: np.ndarray
    sigma: float
    unit: str


@dataclasses.dataclass(frozen=True)
class CircuitRecord:
    """A record: sample times t [s] (increasing, >= 0) and its channels."""

    path: str
    sha256: str
    t: np.ndarray
    channels: tuple[RecordChannel, ...]


@dataclasses.dataclass(frozen=True)
class CircuitParameter:
    """A netlist value to fit.

    Attributes:
        path: its netlist path (``elements.relief.flow_gradient``).
        lower, upper: bounds in the path's SI unit (``None`` = unbounded).
        scale: ``"log"`` (θ > 0) or ``"linear"``.
        start: the first guess in SI (``None``: the circuit file's value).
    """

    path: str
    lower: float | None = None
    upper: float | None = None
    scale: str = "log"
    start: float | None = None


@dataclasses.dataclass(frozen=True)
class CircuitFit:
    """What :func:`fit_circuit_record` found.

    Attributes:
        result: the fit (estimates in the parameters' SI units, standard errors,
            correlation, identifiability, rms misfit per channel).
        parameters: the fitted parameters, in ``result.names`` order.
        units: their SI units.
        starts: the first guesses [SI].
        start_rms: rms misfit per channel at the first guesses [channel unit].
        predicted: the fitted circuit's value of every channel at the record's
            times [channel unit].
        status: the fitted circuit's simulation status over the record.
    """

    result: FitResult
    parameters: tuple[CircuitParameter, ...]
    units: tuple[str, ...]
    starts: tuple[float, ...]
    start_rms: dict
    predicted: dict
    status: Status

    def as_dict(self) -> dict:
        r = self.result
        est, se = np.asarray(r.estimates), np.asarray(r.standard_errors)
        return {
            "converged": bool(r.converged),
            "result": r.message,
            "steps": int(r.num_steps),
            "reduced_chi2": float(r.reduced_chi2),
            "status": self.status.name,
            "parameters": {
                p.path: {"value": float(est[j]), "standard_error": float(se[j]),
                         "unit": self.units[j], "start": self.starts[j],
                         "lower": p.lower, "upper": p.upper, "scale": p.scale,
                         "identifiable": bool(np.asarray(r.identifiable)[j]),
                         "at_bound": bool(np.asarray(r.at_bound)[j])}
                for j, p in enumerate(self.parameters)},
            "correlation": np.asarray(r.correlation).tolist(),
            "channels": {name: {"rms": float(r.channel_rms[name]),
                                "rms_at_start": float(self.start_rms[name]), "unit": unit}
                         for name, unit in zip(r.channel_names, r.channel_units)},
        }


def measurable_units(netlist: Netlist) -> dict[str, str]:
    """Every state and output of ``netlist``'s circuit → its SI unit (what a record
    channel may measure)."""
    circuit = netlist.build()
    return dict(zip(circuit.state_names, circuit.state_units)) | dict(circuit.output_units)


def _check(netlist: Netlist, record: CircuitRecord, parameters) -> dict:
    table = netlist.parameters()
    problems = []
    for p in parameters:
        if p.path not in table:
            problems.append(f"parameters: {p.path!r} is not a parameter of the circuit; "
                            f"expected one of: {', '.join(table)}")
        elif p.scale not in SCALES:
            problems.append(f"parameters.{p.path}: scale = {p.scale!r}; expected one of "
                            f"{SCALES}")
    paths = [p.path for p in parameters]
    for path in sorted({q for q in paths if paths.count(q) > 1}):
        problems.append(f"parameters: {path!r} is given more than once")
    units = measurable_units(netlist)
    for ch in record.channels:
        if ch.output not in units:
            problems.append(f"channels: {ch.output!r} is not a state or output of the "
                            f"circuit; expected one of: {', '.join(units)}")
    if not parameters:
        problems.append("parameters: expected at least one parameter to fit")
    if not record.channels:
        problems.append("channels: expected at least one measured channel")
    if problems:
        raise ParameterError("\n".join(problems))
    return units


def fit_circuit_record(netlist: Netlist, record: CircuitRecord,
                       parameters: tuple[CircuitParameter, ...], solver: SolverSettings,
                       settings: FitSettings) -> CircuitFit:
    """Fit ``parameters`` of ``netlist``'s circuit to ``record``.

    Raises:
        ParameterError: an unknown parameter path or channel output, or a start
            outside its bounds (one line per problem).
    """
    table = netlist.parameters()
    _check(netlist, record, parameters)
    starts = tuple(float(table[p.path][1] if p.start is None else p.start) for p in parameters)
    units = tuple(table[p.path][0] for p in parameters)
    problems = []
    for p, s, u in zip(parameters, starts, units):
        if (p.lower is not None and not s > p.lower) or (p.upper is not None and not s < p.upper):
            problems.append(f"parameters.{p.path}: start = {s:g} {u} must lie strictly "
                            f"between lower = {p.lower} and upper = {p.upper} {u}")
        if p.scale == "log" and not s > 0:
            problems.append(f"parameters.{p.path}: start = {s:g} {u} must be > 0 for "
                            "scale = 'log'")
    if problems:
        raise ParameterError("\n".join(problems))
    model = netlist.system({p.path: s for p, s in zip(parameters, starts)})
    fit_parameters = [FitParameter(p.path, p.path, p.lower, p.upper, p.scale, u)
                      for p, u in zip(parameters, units)]
    ts = jnp.asarray(record.t, float)
    channels = [time_series_channel(ch.output, ts, ch.observed, ch.sigma, solver,
                                    unit=ch.unit) for ch in record.channels]
    result = fit(model, fit_parameters, channels, settings)
    start_sim = simulate(model, ts, solver)
    end_sim = simulate(result.model, ts, solver)

    def series(sim, name):
        if name in result.model.state_names:
            return np.asarray(sim.states[:, result.model.state_names.index(name)])
        return np.asarray(sim.outputs[name])

    start_rms = {ch.output: float(np.sqrt(np.mean((series(start_sim, ch.output)
                                                   - ch.observed) ** 2)))
                 for ch in record.channels}
    predicted = {ch.output: series(end_sim, ch.output) for ch in record.channels}
    return CircuitFit(result, tuple(parameters), units, starts, start_rms, predicted,
                      Status(int(end_sim.status)))
