"""TOML file → validated :class:`~hydrajax.workflows.sweep.SweepSpec`.

Every problem is reported before anything is compiled, as one
:class:`ConfigError` whose lines read ``FILE: KEY.PATH: what was expected``.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pydantic

# the studies register the builders, metric kinds and analyses their configs name
from ...workflows import bulk_modulus_robustness as _robustness, valve_accuracy as _accuracy  # noqa: F401
from ...workflows.linearisation import metric as _frequency_response  # noqa: F401
from ...workflows.sweep import (
    Axis,
    MetricSpec,
    ModelSpec,
    SensitivitySpec,
    SolverSpec,
    SweepSpec,
    SweepSpecError,
    TimeGrid,
)
from ...workflows.sweep.analyses import analysis_names
from ...workflows.sweep.engine import validate
from ...workflows.sweep.grid import expand
from ...workflows.sweep.metrics import AbstractSystemMetric, get_metric, metric_names
from ...workflows.sweep.models import REQUIRED, get_model, model_names
from ...workflows.sweep.models.circuit import CircuitModelBuilder
from ...workflows.sweep.scenario import _output_units, variable_info
from ...io.schema import ConfigError, error_lines
from ...units import QuantityError, to_si
from .circuit import read_circuit, read_circuit_file
from .schema import SweepConfig

#: The builder name whose model is a circuit given by the configuration.
CIRCUIT_BUILDER = "circuit"


@dataclasses.dataclass(frozen=True)
class LoadedConfig:
    """A validated configuration: the engine's spec plus what the face presents."""

    path: Path
    spec: SweepSpec
    config: SweepConfig


class _Errors:
    def __init__(self, file: str):
        self.file = file
        self.lines: list[str] = []

    def add(self, path: str, message: str) -> None:
        self.lines.append(f"{self.file}: {path}: {message}")

    def raise_if_any(self) -> None:
        if self.lines:
            raise ConfigError("\n".join(self.lines))


def load_config(path: str | Path, *, smoke: bool = False,
                models: list[str] | None = None) -> LoadedConfig:
    """Read, validate and convert a sweep configuration.

    With ``smoke=True`` every axis is cut to its first and last entries and the
    ``[smoke]`` time overrides apply (a quick end-to-end check of a config).
    ``models`` keeps only those ``[models]`` entries, with the metrics,
    sensitivities, figures and headline entries that read them."""
    path = Path(path)
    errors = _Errors(str(path))
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the file ({err.strerror})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from None
    if models is not None:
        raw = _select_models(raw, models, errors)
    try:
        cfg = SweepConfig.model_validate(raw)
    except pydantic.ValidationError as err:
        errors.lines += error_lines(err, SweepConfig, path)
        errors.raise_if_any()
    spec = _to_spec(cfg, path, text, errors, smoke)
    errors.raise_if_any()
    return LoadedConfig(path, spec, cfg)


def _select_models(raw: dict, models: list[str], errors: _Errors) -> dict:
    """``raw`` with only the named models and what reads them (metrics, their
    sensitivities, figure lines, headline entries); a figure left with no metric goes."""
    defined = list(raw.get("models", {}))
    unknown = [m for m in models if m not in defined]
    if unknown or not models:
        errors.add("models", f"--models {','.join(models)!s}: expected names of [models] entries, "
                             f"some of: {', '.join(defined)}")
        errors.raise_if_any()
    out = dict(raw)
    out["models"] = {k: v for k, v in raw["models"].items() if k in models}
    metrics = {k: v for k, v in raw.get("metrics", {}).items()
               if not isinstance(v, dict) or v.get("model", models[0]) in models}
    out["metrics"] = metrics
    out["sensitivities"] = [s for s in raw.get("sensitivities", [])
                            if not isinstance(s, dict) or s.get("metric") in metrics]
    if "outputs" in raw:
        figures = []
        for fig in raw["outputs"].get("figures", []):
            if isinstance(fig, dict) and isinstance(fig.get("metrics"), list):
                fig = {**fig, "metrics": [m for m in fig["metrics"] if m in metrics]}
                if not fig["metrics"]:
                    continue
            figures.append(fig)
        out["outputs"] = {**raw["outputs"], "figures": figures}
    if isinstance(raw.get("summary"), dict) and isinstance(raw["summary"].get("headline"), list):
        out["summary"] = {**raw["summary"],
                          "headline": [h for h in raw["summary"]["headline"] if h in metrics]}
    return out


def _builders(cfg: SweepConfig, path: Path, errors: _Errors) -> dict:
    """Each configured model's builder: a registered name, or for ``builder =
    "circuit"`` a builder made from its circuit file or inline table."""
    out = {}
    for name, m in cfg.models.items():
        key = f"models.{name}"
        if m.builder == CIRCUIT_BUILDER:
            if m.circuit is None:
                errors.add(f"{key}.circuit", "required for builder = \"circuit\": a circuit "
                                             "file (relative to this file) or a [circuit] table")
                continue
            try:
                if isinstance(m.circuit, str):
                    file = path.parent / m.circuit
                    netlist, extra = read_circuit_file(file)
                    source = m.circuit
                else:
                    netlist, extra = read_circuit(m.circuit, path, prefix=f"{key}.circuit.")
                    source = f"{path.name} [{key}.circuit]"
            except ConfigError as err:
                errors.lines += str(err).splitlines()
                continue
            out[name] = CircuitModelBuilder(netlist, source, extra.get("excitation"),
                                            extra.get("period"))
            continue
        if m.circuit is not None:
            errors.add(f"{key}.circuit", f"only for builder = \"circuit\" (got builder "
                                         f"{m.builder!r})")
        try:
            get_model(m.builder)
        except KeyError:
            errors.add(f"{key}.builder", f"unknown model builder {m.builder!r}; expected one of: "
                                         f"{', '.join(model_names() + [CIRCUIT_BUILDER])}")
            continue
        out[name] = m.builder
    return out


def _parameter_table(builders: dict):
    """Union of the parameters declared by the configured models' builders."""
    table = {}
    for b in builders.values():
        for p, ps in get_model(b).parameters.items():
            table.setdefault(p, ps)
    return table


def _convert(path: str, key: str, value, ps, errors: _Errors):
    if ps.kind == "bool":
        if not isinstance(value, bool):
            errors.add(key, f"expected true or false (got {value!r})")
            return None
        return value
    try:
        x = to_si(value, ps.unit)
    except QuantityError as err:
        errors.add(key, str(err))
        return None
    if not ps.accepts(x):
        errors.add(key, f"expected {ps.allowed()} (got {value!r})")
        return None
    return x


def _section_values(sections: dict, table: dict, prefix: str, errors: _Errors) -> dict:
    out = {}
    for section, entries in sections.items():
        for key, value in entries.items():
            path = f"{section}.{key}"
            ps = table.get(path)
            if ps is None:
                known = sorted(k.split(".", 1)[1] for k in table if k.startswith(section + "."))
                errors.add(f"{prefix}.{path}", "unknown parameter; expected one of: " + (
                    ", ".join(known) if known else
                    "sections " + ", ".join(sorted({k.split('.')[0] for k in table}))))
                continue
            v = _convert(path, f"{prefix}.{path}", value, ps, errors)
            if v is not None:
                out[path] = v
    return out


def _axis(i: int, a, table: dict, errors: _Errors, smoke: bool) -> Axis | None:
    key = f"axes[{i}]"
    given = [k for k in ("values", "linspace", "logspace", "sets") if getattr(a, k) is not None]
    if len(given) != 1:
        errors.add(key, "exactly one of values, linspace, logspace, sets "
                        f"(got {', '.join(given) if given else 'none'})")
        return None
    if (a.sets is None) == (a.path is None):
        errors.add(key, "a path with values/linspace/logspace, or sets without a path")
        return None
    columns: dict[str, list] = {}
    if a.sets is not None:
        if not a.sets:
            errors.add(f"{key}.sets", "at least one parameter path")
            return None
        lengths = {len(v) for v in a.sets.values()}
        if len(lengths) != 1:
            errors.add(f"{key}.sets", f"lists of equal length (got lengths "
                                      f"{', '.join(str(len(v)) for v in a.sets.values())})")
            return None
        if a.labels is None:
            errors.add(f"{key}.labels", "required for a zipped axis (one name per set)")
            return None
        raw = dict(a.sets)
    else:
        raw = {a.path: a.values if a.values is not None else None}
    paths = list(raw)
    units = []
    for p in paths:
        ps = table.get(p)
        where = f"{key}.sets.{p}" if a.sets is not None else f"{key}.path"
        if ps is None:
            errors.add(where, f"unknown parameter {p!r}; expected one of: {', '.join(sorted(table))}")
            return None
        if ps.kind != "float":
            errors.add(where, f"{p} is a static {ps.kind} parameter and cannot be swept")
            return None
        units.append(ps.unit)
        if raw[p] is not None:
            vals = [_convert(p, f"{where if a.sets is not None else key + '.values'}[{j}]", v, ps, errors)
                    for j, v in enumerate(raw[p])]
            if any(v is None for v in vals):
                return None
            if not vals:
                errors.add(f"{key}.values", "at least one value")
                return None
        else:
            rng = a.linspace if a.linspace is not None else a.logspace
            rkey = f"{key}.{'linspace' if a.linspace is not None else 'logspace'}"
            lo = _convert(p, f"{rkey}.start", rng.start, ps, errors)
            hi = _convert(p, f"{rkey}.stop", rng.stop, ps, errors)
            if lo is None or hi is None:
                return None
            if a.logspace is not None:
                if lo <= 0 or hi <= 0:
                    errors.add(rkey, f"positive start and stop for a logspace (got {lo:g} and {hi:g} {ps.unit})")
                    return None
                vals = list(np.geomspace(lo, hi, rng.num))
            else:
                vals = list(np.linspace(lo, hi, rng.num))
            vals = [float(v) for v in vals]
            bad = [v for v in vals if not ps.accepts(v)]
            if bad:
                errors.add(rkey, f"values {ps.allowed()} (got {bad[0]:g})")
                return None
        columns[p] = vals
    n = len(columns[paths[0]])
    labels = a.labels
    if labels is not None and len(labels) != n:
        errors.add(f"{key}.labels", f"{n} labels, one per entry (got {len(labels)})")
        return None
    if labels is not None and len(set(labels)) != len(labels):
        errors.add(f"{key}.labels", "distinct labels")
        return None
    if a.path is not None and len(set(columns[paths[0]])) != n:
        errors.add(f"{key}.values", "distinct values")
        return None
    keep = list(range(n))
    if smoke and n > 2:
        keep = [0, n - 1]
    return Axis(a.name, tuple(paths), tuple(tuple(columns[p][j] for j in keep) for p in paths),
                tuple(labels[j] for j in keep) if labels is not None else None, tuple(units))


def _to_spec(cfg: SweepConfig, path: Path, text: str, errors: _Errors, smoke: bool) -> SweepSpec | None:
    builders = _builders(cfg, path, errors)
    errors.raise_if_any()
    table = _parameter_table(builders)
    base = _section_values(cfg.parameters, table, "parameters", errors)
    given = {f"{section}.{key}" for section, entries in cfg.parameters.items() for key in entries}
    for p, ps in table.items():
        if p in given:
            continue
        if ps.default is REQUIRED:
            errors.add(f"parameters.{p}", f"required parameter missing ({ps.description} [{ps.unit}])")
        elif ps.default is not None:
            base[p] = ps.default
    models = []
    for name, m in cfg.models.items():
        over = _section_values(m.parameters, table, f"models.{name}.parameters", errors)
        links = {}
        for target, source in m.from_derived.items():
            model, dot, quantity = source.partition(".")
            if not dot or not model or not quantity:
                errors.add(f"models.{name}.from_derived.{target}",
                           f"MODEL.QUANTITY, a derived quantity of another model (got {source!r})")
                continue
            if target in given:  # defaults are in base too; only a value given here clashes
                errors.add(f"models.{name}.from_derived.{target}",
                           f"{target} is also set under [parameters], whose value the derived "
                           "quantity would replace; give it one source")
                continue
            links[target] = (model, quantity)
        models.append(ModelSpec(name, builders[name], over, links))
    axes = []
    seen_paths: dict[str, str] = {}
    names = set()
    for i, a in enumerate(cfg.axes):
        if a.name in names:
            errors.add(f"axes[{i}].name", f"a name not used by another axis (got {a.name!r})")
            continue
        names.add(a.name)
        ax = _axis(i, a, table, errors, smoke)
        if ax is None:
            continue
        for p in ax.paths:
            if p in seen_paths:
                errors.add(f"axes[{i}]", f"{p} is already swept by axis {seen_paths[p]!r}")
            seen_paths[p] = ax.name
        axes.append(ax)
    # Swept parameters count as given (a required parameter may be given by an axis only).
    errors.lines = [ln for ln in errors.lines if not any(
        ln.endswith(f"parameters.{p}: required parameter missing ({table[p].description} [{table[p].unit}])")
        for p in seen_paths)]
    time = cfg.time
    periods = cfg.smoke.periods if smoke and cfg.smoke.periods else time.periods
    ppp = cfg.smoke.points_per_period if smoke and cfg.smoke.points_per_period else time.points_per_period
    if 2 * time.metric_periods > periods:
        errors.add("time.metric_periods", f"at most periods/2 = {periods // 2} (the periodicity measure "
                                          f"compares the last {time.metric_periods} periods with the "
                                          f"{time.metric_periods} before; got {time.metric_periods})")
    dt0 = None
    if cfg.solver.dt0 is not None:
        try:
            dt0 = to_si(cfg.solver.dt0, "s")
            if dt0 <= 0:
                errors.add("solver.dt0", f"expected > 0 s (got {cfg.solver.dt0!r})")
        except QuantityError as err:
            errors.add("solver.dt0", str(err))
    model_names_ = [m.name for m in models]
    metrics = []
    for name, mc in cfg.metrics.items():
        key = f"metrics.{name}"
        try:
            kind = get_metric(mc.kind)
        except KeyError:
            errors.add(f"{key}.kind", f"unknown metric kind {mc.kind!r}; expected one of: "
                                      f"{', '.join(metric_names())}")
            continue
        try:
            opts = kind.options.model_validate(mc.model_extra or {})
        except pydantic.ValidationError as err:
            errors.lines += error_lines(err, kind.options, path, prefix=f"{key}.",
                                        also_allowed=("kind",))
            continue
        read = [model for model, _ in kind.needs(opts)]
        if isinstance(kind, AbstractSystemMetric):
            read.append(kind.model(opts))
        for model in read:
            if model not in model_names_:
                errors.add(key, f"model {model!r} is not one of the configured models "
                                f"({', '.join(model_names_)})")
        metrics.append(MetricSpec(name, mc.kind, opts))
    sens = []
    for i, s in enumerate(cfg.sensitivities):
        if s.metric not in cfg.metrics:
            errors.add(f"sensitivities[{i}].metric", f"one of the metrics ({', '.join(cfg.metrics)}) "
                                                     f"(got {s.metric!r})")
        for j, p in enumerate(s.parameters):
            ps = table.get(p)
            if ps is None or ps.kind != "float":
                errors.add(f"sensitivities[{i}].parameters[{j}]",
                           f"a continuous parameter path (got {p!r})")
            elif p not in base and p not in seen_paths:
                errors.add(f"sensitivities[{i}].parameters[{j}]", f"{p} is not set in this configuration")
        sens.append(SensitivitySpec(s.metric, tuple(s.parameters)))
    for i, h in enumerate(cfg.summary.headline):
        if h not in cfg.metrics:
            errors.add(f"summary.headline[{i}]", f"one of the metrics ({', '.join(cfg.metrics)}) (got {h!r})")
    for i, name in enumerate(cfg.summary.analyses):
        if name not in analysis_names():
            errors.add(f"summary.analyses[{i}]", f"unknown analysis {name!r}; expected one of: "
                                                 f"{', '.join(analysis_names())}")
    errors.raise_if_any()
    spec = SweepSpec(
        name=cfg.name or path.stem, parameters=base, models=tuple(models), axes=tuple(axes),
        solver=SolverSpec(cfg.solver.name, cfg.solver.rtol, cfg.solver.atol, cfg.solver.max_steps, dt0),
        time=TimeGrid(periods, ppp, time.metric_periods), metrics=tuple(metrics),
        traces=tuple(cfg.outputs.traces), sensitivities=tuple(sens),
        headline=tuple(cfg.summary.headline), analyses=tuple(cfg.summary.analyses), source=text)
    try:
        validate(spec, expand(spec))
        _check_outputs(spec, cfg, errors)
    except SweepSpecError as err:
        key = err.path
        swept = key.removeprefix("parameters.")
        if key.startswith("parameters.") and swept in seen_paths:
            i = next(i for i, a in enumerate(cfg.axes) if a.name == seen_paths[swept])
            key = f"axes[{i}]" + (f".sets.{swept}" if cfg.axes[i].sets is not None else ".values")
        errors.add(key, err.expected)
    return spec


def _check_outputs(spec: SweepSpec, cfg: SweepConfig, errors: _Errors) -> None:
    units = _output_units(spec)
    for i, out in enumerate(spec.traces):
        for m in spec.models:
            if out not in units[m.name]:
                errors.add(f"outputs.traces[{i}]", f"an output of every model; {m.name} has "
                                                   f"{', '.join(sorted(units[m.name]))} (got {out!r})")
    for ms in spec.metrics:
        for model, out in get_metric(ms.kind).needs(ms.options):
            if model in units and out not in units[model]:
                errors.add(f"metrics.{ms.name}.output", f"an output of model {model}: "
                                                        f"{', '.join(sorted(units[model]))} (got {out!r})")
    errors.raise_if_any()
    info = variable_info(spec)
    axis_names = [a.name for a in spec.axes]
    for i, a in enumerate(spec.axes):
        if a.name in info or a.name == "phase":
            errors.add(f"axes[{i}].name", f"a name that is not a result variable (got {a.name!r})")
    for i, f in enumerate(cfg.outputs.figures):
        key = f"outputs.figures[{i}]"
        if f.kind == "metrics":
            for j, m in enumerate(f.metrics):
                if m not in info:
                    errors.add(f"{key}.metrics[{j}]", f"a result variable (got {m!r})")
            extra = {d for m in f.metrics if m in info for d in info[m].dims}
            if f.x not in axis_names and f.x not in info and f.x not in extra:
                dims = f", or a dimension of the metrics ({', '.join(sorted(extra))})" if extra else ""
                errors.add(f"{key}.x", f"an axis name or result variable{dims} (got {f.x!r})")
            if f.lines is not None and f.lines not in axis_names:
                errors.add(f"{key}.lines", f"an axis name ({', '.join(axis_names)}) (got {f.lines!r})")
            if f.lines is not None and f.lines in f.select:
                errors.add(f"{key}.select.{f.lines}", "an axis other than the figure's lines")
        elif f.output not in spec.traces:
            errors.add(f"{key}.output", f"one of outputs.traces ({', '.join(spec.traces)}) "
                                        f"(got {f.output!r})")
        for name in f.select:
            if name not in axis_names:
                errors.add(f"{key}.select.{name}", f"an axis name ({', '.join(axis_names)})")


def axis_value(spec: SweepSpec, axis_name: str, value):
    """A selection value for an axis: a label, or a quantity in the axis unit."""
    axis = next(a for a in spec.axes if a.name == axis_name)
    if axis.labels is not None:
        return str(value)
    return to_si(value, axis.units[0])


__all__ = ["ConfigError", "LoadedConfig", "load_config", "axis_value"]
