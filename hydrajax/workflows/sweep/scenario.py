"""The per-scenario function: parameters → simulations → metrics, traceable.

``make_scenario_function(spec)`` returns ``fn(theta, fixed=None) -> dict``
where ``theta`` maps each varying parameter path to a scalar, ``fixed`` the
keys of :func:`fixed_inputs` to scalars (default: the spec's values), and the
result maps variable names to scalars or small arrays. It is what the engine
vmaps over ``theta``, shards and compiles; it is also usable on its own (e.g.
for finite differences).

Every continuous parameter is an input of the function, never a constant baked
into it: the compiled program depends on the sweep's structure only
(:func:`structure`), so a change of any parameter or axis value reuses it.
"""

from __future__ import annotations

import dataclasses
import warnings

import diffrax
import jax
import jax.numpy as jnp

from ...kernel import SolverSettings, Status, ToleranceWarning, simulate
from .metrics import AbstractSystemMetric, get_metric
from .models import get_model
from .spec import SweepSpec


@dataclasses.dataclass(frozen=True)
class VariableInfo:
    """Unit, description, extra dimensions and symbol (``""``: none) of one result
    variable."""

    unit: str
    description: str
    dims: tuple[str, ...] = ()
    symbol: str = ""


def sensitivity_paths(spec: SweepSpec) -> tuple[str, ...]:
    paths = []
    for s in spec.sensitivities:
        for p in s.parameters:
            if p not in paths:
                paths.append(p)
    return tuple(paths)


def varying_paths(spec: SweepSpec) -> tuple[str, ...]:
    """Paths passed per scenario: swept paths, then sensitivity paths."""
    paths = [p for a in spec.axes for p in a.paths]
    for p in sensitivity_paths(spec):
        if p not in paths:
            paths.append(p)
    return tuple(paths)


def _continuous(value) -> bool:
    return not isinstance(value, bool)


def fixed_inputs(spec: SweepSpec) -> dict[str, float]:
    """The continuous parameter values that are the same in every scenario, by key:
    the path for ``[parameters]`` entries, ``models.<name>.<path>`` for a model's
    overrides (swept and sensitivity paths excluded: they are per scenario)."""
    varying = set(varying_paths(spec))
    out = {path: float(v) for path, v in spec.parameters.items()
           if _continuous(v) and path not in varying}
    for m in spec.models:
        for path, v in m.overrides.items():
            if _continuous(v) and path not in varying:
                out[f"models.{m.name}.{path}"] = float(v)
    return out


def structure(spec: SweepSpec) -> dict:
    """What fixes the compiled scenario function: the spec without its continuous
    parameter values and axis values (their paths, units and counts stay)."""
    c = spec.canonical()
    c["parameters"] = {k: (v if not _continuous(v) else "input")
                       for k, v in c["parameters"].items()}
    for m in c["models"]:
        m["overrides"] = {k: (v if not _continuous(v) else "input")
                          for k, v in m["overrides"].items()}
    for a in c["axes"]:
        a["values"] = [len(v) for v in a["values"]]
        a.pop("labels", None)
    return c


def sensitivity_names(metric: str, path: str) -> tuple[str, str]:
    """(raw, normalised) variable names of d metric / d path."""
    key = path.replace(".", "__")
    return f"d_{metric}__d_{key}", f"dlog_{metric}__dlog_{key}"


def variable_info(spec: SweepSpec) -> dict[str, VariableInfo]:
    """Every variable the scenario function returns, with units."""
    info = {}
    for m in spec.models:
        info[f"status_{m.name}"] = VariableInfo("1", f"kernel status of model {m.name} "
                                                     "(0 = success; see flag_meanings)")
        info[f"num_steps_{m.name}"] = VariableInfo("1", f"solver steps of model {m.name}")
        if limit_labels(spec, m):
            info[f"limits_{m.name}"] = VariableInfo(
                "1", f"named limits of model {m.name} reached in the saved window or where the "
                     "solve ended (see the limit_ coordinate)", (f"limit_{m.name}",))
    first = get_model(spec.models[0].builder)
    for name, d in first.derived(_model_params(spec, spec.models[0],
                                               _placeholder(spec))).items():
        info[name] = VariableInfo(d.unit, d.description, symbol=d.symbol)
    units = _output_units(spec)
    for ms in spec.metrics:
        kind = get_metric(ms.kind)
        if isinstance(kind, AbstractSystemMetric):
            info[ms.name] = VariableInfo(kind.unit(ms.options, units), kind.describe(ms.options),
                                         tuple(kind.extra_dims(ms.name, ms.options)),
                                         symbol=kind.symbol(ms.options))
            continue
        info[ms.name] = VariableInfo(kind.unit(ms.options, units), kind.describe(ms.options),
                                     symbol=kind.symbol(ms.options))
        info[f"periodicity_{ms.name}"] = VariableInfo(
            "1", f"|{ms.name}(last {spec.time.metric_periods} periods) − {ms.name}(previous "
                 f"{spec.time.metric_periods})| / |{ms.name}(last)|")
    for out in spec.traces:
        for m in spec.models:
            info[f"{out}_{m.name}"] = VariableInfo(units[m.name].get(out, "1"),
                                                   f"{out} of model {m.name} over the last period",
                                                   ("phase",))
    for s in spec.sensitivities:
        munit = info[s.metric].unit
        for p in s.parameters:
            raw, norm = sensitivity_names(s.metric, p)
            punit = _param_unit(spec, p)
            info[raw] = VariableInfo(f"({munit})/({punit})", f"∂{s.metric}/∂{p} (forward-mode autodiff)")
            info[norm] = VariableInfo("1", f"∂log {s.metric}/∂log {p}")
    return info


def _param_unit(spec, path):
    for m in spec.models:
        ps = get_model(m.builder).parameters.get(path)
        if ps is not None:
            return ps.unit
    return "1"


def limit_labels(spec, model) -> tuple[str, ...]:
    """The named limits a model's system checks (its ``limit_labels``)."""
    system = get_model(model.builder).build(_model_params(spec, model, _placeholder(spec)))
    return tuple(system.limit_labels)


def _output_units(spec):
    out = {}
    for m in spec.models:
        params = _model_params(spec, m, _placeholder(spec))
        system = get_model(m.builder).build(params)
        out[m.name] = dict(getattr(system, "output_units", {}))
    return out


def with_derived(spec, model, p, params_of):
    """``p`` with ``model.from_derived`` applied: each path set to the named derived
    quantity of its source model, whose parameters are ``params_of(source)``."""
    if not model.from_derived:
        return p
    p = dict(p)
    by_name = {m.name: m for m in spec.models}
    for path, (source, name) in model.from_derived.items():
        src = by_name[source]
        p[path] = get_model(src.builder).derived(params_of(src))[name].value
    return p


def _model_params(spec, model, theta, fixed=None):
    """The parameters of ``model``: the spec's, its overrides, then ``theta``; with
    ``fixed`` (keys of :func:`fixed_inputs`) their continuous values replaced; then
    its ``from_derived`` parameters."""
    p = dict(spec.parameters)
    p.update(model.overrides)
    if fixed is not None:
        prefix = f"models.{model.name}."
        p.update({k: v for k, v in fixed.items() if not k.startswith("models.")})
        p.update({k[len(prefix):]: v for k, v in fixed.items() if k.startswith(prefix)})
    p.update(theta)
    return with_derived(spec, model, p, lambda src: _model_params(spec, src, theta, fixed))


def _placeholder(spec):
    p = {}
    for a in spec.axes:
        for path, vals in zip(a.paths, a.values):
            p[path] = vals[0]
    return p


def make_scenario_function(spec: SweepSpec, trace_counter: list | None = None):
    """``fn(theta) -> dict[str, Array]`` for one scenario (see module doc).

    ``trace_counter``, if given, is a one-element list incremented each time
    the function is traced (to assert one compilation per sweep)."""
    grid = spec.time
    n = grid.n_points
    ppp = grid.points_per_period
    w = grid.metric_periods * ppp
    # Save only the window the metrics and traces read: grid indices n − 1 − 2w
    # … n − 1 (traces read the last ppp + 1 ≤ 2w + 1 of them). The save times
    # are interpolated inside the steps, so the steps do not depend on them.
    saved = jnp.arange(n - 1 - 2 * w, n, dtype=float)
    m_saved = grid.saved_points
    sens_paths = sensitivity_paths(spec)
    with warnings.catch_warnings():  # the configuration's validation has warned already
        warnings.simplefilter("ignore", ToleranceWarning)
        settings = SolverSettings(spec.solver.name, spec.solver.rtol, spec.solver.atol,
                                  spec.solver.max_steps, spec.solver.dt0)
    adjoint = diffrax.ForwardMode() if sens_paths else None
    needed = {}
    for ms in spec.metrics:
        for model, out in get_metric(ms.kind).needs(ms.options):
            needed.setdefault(model, set()).add(out)
    for out in spec.traces:
        for m in spec.models:
            needed.setdefault(m.name, set()).add(out)

    def primal(theta, fixed):
        result = {}
        last, previous = {}, {}
        ok, systems = {}, {}
        for m in spec.models:
            builder = get_model(m.builder)
            p = _model_params(spec, m, theta, fixed)
            system = systems[m.name] = builder.build(p)
            f = builder.excitation_frequency(p)
            ts = saved / (ppp * f)
            res = simulate(system, ts, settings, adjoint=adjoint)
            result[f"status_{m.name}"] = res.status.astype(jnp.int8)
            if system.limit_labels:
                margin = system.default_pressure_margin()
                rows = jax.vmap(lambda y: system.limit_flags(y, margin))(res.states)
                finite = jnp.all(jnp.isfinite(res.states), axis=-1)
                seen = jnp.any(rows & finite[:, None], axis=0)
                result[f"limits_{m.name}"] = seen | system.limit_flags(res.final_state, margin)
            result[f"num_steps_{m.name}"] = res.num_steps.astype(jnp.int32)
            ok[m.name] = res.status == Status.SUCCESS
            for out in sorted(needed.get(m.name, ())):
                y = res.outputs[out]
                last[(m.name, out)] = y[m_saved - 1 - w:m_saved - 1]
                previous[(m.name, out)] = y[:m_saved - 1 - w]
                if out in spec.traces:
                    result[f"{out}_{m.name}"] = jnp.where(ok[m.name], y[m_saved - 1 - ppp:], jnp.nan)
        first = get_model(spec.models[0].builder)
        for name, d in first.derived(_model_params(spec, spec.models[0], theta, fixed)).items():
            result[name] = jnp.asarray(d.value, float)
        for ms in spec.metrics:
            kind = get_metric(ms.kind)
            if isinstance(kind, AbstractSystemMetric):
                result[ms.name] = jnp.asarray(
                    kind.evaluate(ms.options, systems[kind.model(ms.options)]), float)
                continue
            good = jnp.all(jnp.stack([ok[mod] for mod, _ in kind.needs(ms.options)]))
            value = kind(ms.options, last)
            before = kind(ms.options, previous)
            result[ms.name] = jnp.where(good, value, jnp.nan)
            result[f"periodicity_{ms.name}"] = jnp.where(
                good, jnp.abs(value - before) / jnp.abs(value), jnp.nan)
        return result

    defaults = fixed_inputs(spec)

    def fn(theta, fixed=None):
        if trace_counter is not None:
            trace_counter[0] += 1
        fixed = defaults if fixed is None else fixed
        if not sens_paths:
            return primal(theta, fixed)
        wanted = {s.metric for s in spec.sensitivities}

        def scalar_metrics(sv):
            out = primal({**theta, **sv}, fixed)
            return {k: out[k] for k in wanted}, out

        sv = {p: theta[p] for p in sens_paths}
        jac, out = jax.jacfwd(scalar_metrics, has_aux=True)(sv)
        for s in spec.sensitivities:
            for p in s.parameters:
                raw, norm = sensitivity_names(s.metric, p)
                d = jac[s.metric][p]
                out[raw] = d
                out[norm] = d * theta[p] / out[s.metric]
        return out

    return fn
