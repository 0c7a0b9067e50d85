"""The structure of a sweep configuration file (pydantic models).

Quantities are kept as given (numbers or unit strings) at this level; the
loader converts them to SI with each parameter's declared unit.
"""

from __future__ import annotations

import warnings
from typing import Annotated, Literal

import pydantic
from pydantic import ConfigDict, Field, StrictBool, StrictFloat, StrictInt, StrictStr

from ...io.schema import Strict
from ...kernel.solver import SOLVERS, ToleranceWarning, tolerance_problem, tolerance_warning

Quantity = StrictFloat | StrictInt | StrictStr
Value = StrictBool | StrictFloat | StrictInt | StrictStr


class SolverConfig(Strict):
    """``[solver]``: all tolerances explicit."""

    name: Literal[tuple(sorted(SOLVERS))]  # type: ignore[valid-type]
    rtol: StrictFloat = Field(gt=0, lt=1)
    atol: StrictFloat = Field(gt=0)
    max_steps: StrictInt = Field(gt=0)
    dt0: Quantity | None = None

    @pydantic.field_validator("rtol", "atol", mode="before")
    @classmethod
    def _plain_number(cls, value):
        if isinstance(value, str):
            raise ValueError("tolerances are plain numbers without units: rtol is relative "
                             "and atol applies to the states scaled to order one "
                             f"(positions over S/2, pressures over P_S) (got {value!r})")
        return value

    @pydantic.field_validator("rtol", "atol")
    @classmethod
    def _resolvable(cls, value, info):
        problem = tolerance_problem(info.field_name, value)
        if problem is not None:
            raise ValueError(problem)
        advice = tolerance_warning(info.field_name, value)
        if advice is not None:
            warnings.warn(f"[solver] {advice}", ToleranceWarning, stacklevel=2)
        return value


class TimeConfig(Strict):
    """``[time]``: the grid in periods of the excitation."""

    periods: StrictInt = Field(ge=2)
    points_per_period: StrictInt = Field(ge=16)
    metric_periods: StrictInt = Field(ge=1)


class ModelConfig(Strict):
    """``[models.NAME]``: a registered builder and optional parameter overrides."""

    builder: StrictStr
    parameters: dict[StrictStr, dict[StrictStr, Value]] = {}
    #: for ``builder = "circuit"``: a circuit file (relative to this file) or an
    #: inline ``[circuit]`` table (read by :mod:`.circuit`)
    circuit: StrictStr | dict | None = None
    #: parameters of this model set per scenario from another model's derived
    #: quantities: ``"path" = "MODEL.QUANTITY"``
    from_derived: dict[StrictStr, StrictStr] = {}


class RangeConfig(Strict):
    """``linspace``/``logspace`` of an axis: endpoint values (with units) and count."""

    start: Quantity
    stop: Quantity
    num: StrictInt = Field(ge=1)


class AxisConfig(Strict):
    """``[[axes]]``: one sweep dimension (see the loader for the rules)."""

    name: StrictStr = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    path: StrictStr | None = None
    values: list[Quantity] | None = None
    linspace: RangeConfig | None = None
    logspace: RangeConfig | None = None
    sets: dict[StrictStr, list[Quantity]] | None = None
    labels: list[StrictStr] | None = None


class MetricConfig(pydantic.BaseModel):
    """``[metrics.NAME]``: ``kind`` plus that kind's options."""

    model_config = ConfigDict(extra="allow", frozen=True)
    kind: StrictStr


class SensitivityConfig(Strict):
    """``[[sensitivities]]``: ∂metric/∂parameter for each listed parameter path."""

    metric: StrictStr
    parameters: list[StrictStr] = Field(min_length=1)


class MetricsFigureConfig(Strict):
    """A figure of metrics against an axis or derived variable, one line per
    entry of another axis, at the entries of the axes named in ``select`` (axis
    name → value; the other axes' points all plotted)."""

    kind: Literal["metrics"]
    file: StrictStr = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    metrics: list[StrictStr] = Field(min_length=1)
    x: StrictStr
    lines: StrictStr | None = None
    select: dict[StrictStr, Quantity] = {}
    logx: StrictBool = False
    logy: StrictBool = False
    title: StrictStr | None = None


class TraceFigureConfig(Strict):
    """A figure of a stored trace (``outputs.traces``) of every model over the
    last period, for the scenario nearest to ``select`` (axis name → value)."""

    kind: Literal["trace"]
    file: StrictStr = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    output: StrictStr
    select: dict[StrictStr, Quantity] = {}
    title: StrictStr | None = None


FigureConfig = Annotated[MetricsFigureConfig | TraceFigureConfig, Field(discriminator="kind")]


class OutputsConfig(Strict):
    """``[outputs]``: stored traces and figures."""

    traces: list[StrictStr] = []
    figures: list[FigureConfig] = []


class SummaryConfig(Strict):
    """``[summary]``: metrics summarised in summary.json."""

    headline: list[StrictStr] = []
    analyses: list[StrictStr] = []  # registered sweep analyses (hydrajax.workflows.sweep.analyses)


class SmokeConfig(Strict):
    """``[smoke]``: overrides used by ``--smoke`` (axes are always cut to their
    first and last entries)."""

    periods: StrictInt | None = Field(default=None, ge=2)
    points_per_period: StrictInt | None = Field(default=None, ge=16)


class SweepConfig(Strict):
    """A whole configuration file."""

    name: StrictStr | None = None
    description: StrictStr = ""
    parameters: dict[StrictStr, dict[StrictStr, Value]]
    models: dict[StrictStr, ModelConfig] = Field(min_length=1)
    axes: list[AxisConfig] = []
    solver: SolverConfig
    time: TimeConfig
    metrics: dict[StrictStr, MetricConfig] = {}
    sensitivities: list[SensitivityConfig] = []
    outputs: OutputsConfig = OutputsConfig()
    summary: SummaryConfig = SummaryConfig()
    smoke: SmokeConfig = SmokeConfig()
