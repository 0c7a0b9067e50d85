"""Typed description of a sweep, in SI units: what the engine receives.

Nothing here knows about files, TOML or unit strings; the configuration face
(:mod:`hydrajax.faces.config`) builds a :class:`SweepSpec` from a file, and a
Python user can build one directly.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

from .metrics import MetricOptions


class SweepSpecError(ValueError):
    """A sweep description is inconsistent. ``path`` is the offending key path
    (e.g. ``"axes[1].values"``), ``expected`` what was expected."""

    def __init__(self, path: str, expected: str):
        super().__init__(f"{path}: {expected}")
        self.path = path
        self.expected = expected


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    """One model of the comparison.

    Attributes:
        name: label used in result variable names (``status_<name>``).
        builder: registered builder name (:func:`~.models.get_model`), or a builder
            made for one configuration (a circuit).
        overrides: parameter values [SI] for this model only, by path.
        from_derived: parameters of this model set in every scenario from a derived
            quantity of another model, path → (model name, derived name): e.g. a
            circuit's excitation frequency from the Chapter 3 model's f/f_h.
    """

    name: str
    builder: object  # str or AbstractModelBuilder
    overrides: dict = dataclasses.field(default_factory=dict)
    from_derived: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class Axis:
    """One sweep dimension.

    A plain axis varies one parameter (``paths`` has one entry); a zipped axis
    varies several together, one tuple of values per named set (e.g. Table 3.1).

    Attributes:
        name: dimension name in the results.
        paths: parameter paths varied along this axis.
        values: ``values[j][i]`` is the SI value of ``paths[j]`` at index i.
        labels: optional names of the entries (required for zipped axes).
        units: SI unit of each path (for coordinate attributes).
    """

    name: str
    paths: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    labels: tuple[str, ...] | None = None
    units: tuple[str, ...] = ()

    @property
    def size(self) -> int:
        return len(self.values[0])


@dataclasses.dataclass(frozen=True)
class TimeGrid:
    """Time grid in periods of each scenario's excitation frequency f.

    The solve runs over ``periods`` periods from rest on a grid of
    ``points_per_period`` equally spaced points per period (plus t = 0).
    Metrics use the last ``metric_periods`` periods; the same metric over the
    ``metric_periods`` periods before those gives the periodicity measure
    |m_last − m_previous| / |m_last| stored beside each metric. Only those
    2·``metric_periods`` periods are saved (``saved_points``); the earlier
    periods are integrated but not stored, which leaves the solver's steps, and
    so the metrics, unchanged.
    """

    periods: int
    points_per_period: int
    metric_periods: int

    def __post_init__(self):
        if not 1 <= 2 * self.metric_periods <= self.periods:
            raise SweepSpecError("time.metric_periods",
                                 f"between 1 and periods/2 = {self.periods // 2} (the periodicity "
                                 f"measure compares the last metric_periods periods with the ones "
                                 f"before; got {self.metric_periods})")

    @property
    def n_points(self) -> int:
        """Points of the whole grid, t = 0 to the end."""
        return self.periods * self.points_per_period + 1

    @property
    def saved_points(self) -> int:
        """Points saved per model: the last 2·metric_periods periods, both ends included."""
        return 2 * self.metric_periods * self.points_per_period + 1


@dataclasses.dataclass(frozen=True)
class SolverSpec:
    """Solver name and tolerances (see :class:`~hydrajax.kernel.SolverSettings`)."""

    name: str
    rtol: float
    atol: float
    max_steps: int
    dt0: float | None = None


@dataclasses.dataclass(frozen=True)
class MetricSpec:
    name: str
    kind: str
    options: MetricOptions


@dataclasses.dataclass(frozen=True)
class SensitivitySpec:
    """d metric / d parameter by forward-mode autodiff, for each path."""

    metric: str
    parameters: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A complete sweep.

    Attributes:
        name: run name (the configuration's stem by default).
        parameters: base parameter values [SI] by path, defaults filled in.
        models: the models simulated for every scenario.
        axes: the sweep dimensions, combined as a full product.
        solver, time: how to integrate.
        metrics: per-scenario metrics by name.
        traces: outputs whose last period is stored for every scenario and model.
        sensitivities: requested derivatives.
        headline: metrics summarised in ``summary.json``.
        analyses: registered study analyses (:mod:`.analyses`) whose entries are added
            to ``summary.json``; like ``headline``, not part of the digest.
        source: the configuration text (stored with the results).
    """

    name: str
    parameters: dict
    models: tuple[ModelSpec, ...]
    axes: tuple[Axis, ...]
    solver: SolverSpec
    time: TimeGrid
    metrics: tuple[MetricSpec, ...]
    traces: tuple[str, ...] = ()
    sensitivities: tuple[SensitivitySpec, ...] = ()
    headline: tuple[str, ...] = ()
    analyses: tuple[str, ...] = ()
    source: str = ""

    def canonical(self) -> dict:
        """JSON-serialisable form of everything that determines the results."""
        return {
            "parameters": {k: self.parameters[k] for k in sorted(self.parameters)},
            "models": [{"name": m.name, "overrides": m.overrides,
                        "from_derived": {k: list(v) for k, v in sorted(m.from_derived.items())},
                        "builder": m.builder if isinstance(m.builder, str)
                        else m.builder.canonical()} for m in self.models],
            "axes": [dataclasses.asdict(a) for a in self.axes],
            "solver": dataclasses.asdict(self.solver),
            "time": dataclasses.asdict(self.time),
            "metrics": [{"name": m.name, "kind": m.kind, "options": m.options.model_dump(mode="json")}
                        for m in self.metrics],
            "traces": list(self.traces),
            "sensitivities": [dataclasses.asdict(s) for s in self.sensitivities],
        }

    def digest(self, versions: dict) -> str:
        """SHA-256 of the canonical spec and the given package versions."""
        blob = json.dumps({"spec": self.canonical(), "versions": versions}, sort_keys=True,
                          default=float)
        return hashlib.sha256(blob.encode()).hexdigest()
