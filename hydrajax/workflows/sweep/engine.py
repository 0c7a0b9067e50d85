"""The sweep engine: plan (validate, order, chunk), compile once, run chunks,
store, assemble the labelled dataset and the summary."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import diffrax
import equinox
import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ... import __version__
from ..._checks import ParameterError
from ...io.json_files import write_json
from ...kernel import Status
from ...kernel.program_cache import compile_program
from ...kernel.status import describe as describe_status
from ...units import same_unit
from .analyses import ANALYSES, apply_analyses
from .grid import Grid, expand
from .metrics import AbstractSystemMetric, get_metric
from .models import get_model
from .scenario import (
    limit_labels,
    _model_params,
    _placeholder,
    fixed_inputs,
    make_scenario_function,
    sensitivity_paths,
    structure,
    variable_info,
    varying_paths,
    with_derived,
)
from .spec import SweepSpec, SweepSpecError
from .store import WorkStore, output_lock, write_results

#: Largest default chunk per device. Bigger chunks make every lane wait longer
#: for the slowest one (lanes are sorted by cost to limit that), but on CPU the
#: cost per lane-step falls steeply with the batch width (about 2.5x from 64 to
#: 480 lanes of the Chapter 3 model), which outweighs the extra lockstep waste.
MAX_DEFAULT_CHUNK_PER_DEVICE = 256
#: Fraction of available memory a chunk may use by default.
DEFAULT_MEMORY_FRACTION = 0.25
#: Working-memory multiple of the saved trajectories (solver stages, outputs).
MEMORY_OVERHEAD_FACTOR = 4.0


def versions() -> dict[str, str]:
    """Versions that key the results (package and numerical stack)."""
    return {"hydrajax": __version__, "jax": jax.__version__, "diffrax": diffrax.__version__,
            "equinox": equinox.__version__}


@dataclasses.dataclass(frozen=True)
class SweepPlan:
    """An expanded, validated sweep with its chunk layout.

    Attributes:
        spec, grid: what is run.
        order: scenario indices (into the flat C-order grid) in run order,
            sorted by the builders' cost hint so that lanes of a chunk cost alike.
        chunk_size: scenarios per compiled call (a multiple of ``len(devices)``).
        devices: the local devices the scenario axis is sharded over.
        bytes_per_scenario: estimated working memory of one scenario.
    """

    spec: SweepSpec
    grid: Grid
    order: np.ndarray
    chunk_size: int
    devices: tuple
    bytes_per_scenario: int

    @property
    def n_scenarios(self) -> int:
        return self.grid.size

    @property
    def n_chunks(self) -> int:
        return math.ceil(self.n_scenarios / self.chunk_size)

    @property
    def estimated_chunk_bytes(self) -> int:
        return self.bytes_per_scenario * self.chunk_size

    def describe(self) -> str:
        lines = [f"sweep {self.spec.name!r}: models "
                 + ", ".join(f"{m.name} ({m.builder})" for m in self.spec.models)]
        for a in self.spec.axes:
            lines.append(f"  axis {a.name}: {a.size} ({', '.join(a.paths)})")
        lines.append(f"  scenarios: {self.n_scenarios} = "
                     + (" x ".join(str(s) for s in self.grid.shape) or "1"))
        t = self.spec.time
        lines.append(f"  time grid: {t.periods} periods x {t.points_per_period} points; "
                     f"{t.saved_points} saved per model (the last {2 * t.metric_periods} periods); "
                     f"metrics over the last {t.metric_periods}")
        lines.append(f"  chunks: {self.n_chunks} of {self.chunk_size} on {len(self.devices)} device(s)")
        lines.append(f"  estimated memory: {_mib(self.bytes_per_scenario)} per scenario, "
                     f"{_mib(self.estimated_chunk_bytes)} per chunk")
        return "\n".join(lines)


def _mib(n) -> str:
    return f"{n / 2**20:.1f} MiB"


def available_memory() -> int:
    """Available memory [bytes] (``MemAvailable`` on Linux, else physical pages)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def _batched_params(spec: SweepSpec, grid: Grid, model) -> dict:
    p = dict(spec.parameters)
    p.update(model.overrides)
    p.update(grid.values)
    return with_derived(spec, model, p, lambda src: _batched_params(spec, grid, src))


def validate(spec: SweepSpec, grid: Grid) -> None:
    """Concrete checks on every scenario at once, before compiling.

    Raises :class:`SweepSpecError`."""
    _validate_from_derived(spec, grid)
    names = set()
    for m in spec.models:
        builder = get_model(m.builder)
        p = _batched_params(spec, grid, m)
        for path, message in builder.consistency_errors({k: (np.asarray(v) if not isinstance(v, bool) else v)
                                                         for k, v in p.items()}):
            raise SweepSpecError(f"parameters.{path}", message)
        try:
            builder.build(p)
        except (ParameterError, ValueError) as err:
            raise SweepSpecError(f"models.{m.name}", f"parameters rejected by the model: {err}") from None
        names.add(m.name)
    for i, name in enumerate(spec.analyses):
        if name not in ANALYSES:
            raise SweepSpecError(f"summary.analyses[{i}]", f"a registered analysis, one of: "
                                                          f"{', '.join(ANALYSES.names())} (got {name!r})")
    for s in spec.sensitivities:
        for path in s.parameters:
            base = spec.parameters.get(path, grid.values.get(path))
            if base is None or isinstance(base, bool):
                raise SweepSpecError("sensitivities", f"{path} is not a continuous parameter of this sweep")


def _validate_from_derived(spec: SweepSpec, grid: Grid) -> None:
    """Each ``from_derived`` entry names a parameter of its model that nothing else
    sets, and a derived quantity of another model (one without such entries of its
    own) in the parameter's unit."""
    by_name = {m.name: m for m in spec.models}
    for m in spec.models:
        table = get_model(m.builder).parameters
        for path, (source, name) in m.from_derived.items():
            key = f"models.{m.name}.from_derived.{path}"
            if path not in table:
                raise SweepSpecError(key, f"a parameter of model {m.name!r} (got {path!r})")
            if path in grid.values or path in m.overrides:
                raise SweepSpecError(key, f"{path} is also set by "
                                          f"{'an axis' if path in grid.values else 'the model'}"
                                          "; give it one source")
            src = by_name.get(source)
            if src is None or src is m:
                raise SweepSpecError(key, f"MODEL.QUANTITY with MODEL another model of this "
                                          f"sweep, one of {sorted(set(by_name) - {m.name})} "
                                          f"(got {source}.{name})")
            if src.from_derived:
                raise SweepSpecError(key, f"model {source!r} sets parameters from derived "
                                          "quantities itself; take them from a model that "
                                          "does not")
            derived = get_model(src.builder).derived(_batched_params(spec, grid, src))
            if name not in derived:
                raise SweepSpecError(key, f"a derived quantity of model {source!r}, one of "
                                          f"{sorted(derived)} (got {name!r})")
            unit = table[path].unit
            if not same_unit(derived[name].unit, unit):
                raise SweepSpecError(key, f"{source}.{name} is in {derived[name].unit}; "
                                          f"{path} expects {unit}")


def plan_sweep(spec: SweepSpec, chunk_size: int | None = None, devices: int | None = None) -> SweepPlan:
    """Expand, validate and lay out ``spec`` (nothing is compiled)."""
    grid = expand(spec)
    validate(spec, grid)
    local = jax.local_devices()
    n_dev = len(local) if devices is None else devices
    if not 1 <= n_dev <= len(local):
        raise SweepSpecError("devices", f"between 1 and {len(local)} local devices (got {n_dev})")
    devs = tuple(local[:n_dev])
    first = spec.models[0]
    cost = get_model(first.builder).cost_hint({k: np.asarray(v) for k, v in
                                               _batched_params(spec, grid, first).items()
                                               if not isinstance(v, bool)})
    cost = np.broadcast_to(np.asarray(cost, float), (grid.size,))
    order = np.argsort(-cost, kind="stable")
    per = _bytes_per_scenario(spec)
    n = grid.size
    if chunk_size is None:
        budget = DEFAULT_MEMORY_FRACTION * available_memory()
        chunk_size = int(max(1, min(budget // per, MAX_DEFAULT_CHUNK_PER_DEVICE * n_dev,
                                    math.ceil(n / n_dev) * n_dev)))
    elif chunk_size < 1:
        raise SweepSpecError("chunk_size", f"a positive integer (got {chunk_size})")
    chunk_size = math.ceil(chunk_size / n_dev) * n_dev
    return SweepPlan(spec, grid, order, chunk_size, devs, per)


def _bytes_per_scenario(spec: SweepSpec) -> int:
    total = 0
    theta = _placeholder(spec)
    for m in spec.models:
        system = get_model(m.builder).build(_model_params(spec, m, theta))
        width = len(system.state_names) + len(getattr(system, "output_units", {})) + 1
        total += spec.time.saved_points * width * 8
    return int(total * MEMORY_OVERHEAD_FACTOR * (1 + len(sensitivity_paths(spec))))


@dataclasses.dataclass
class CompiledSweep:
    """The one compiled chunk function of a plan.

    Attributes:
        call: ``call(inputs) -> outputs`` for one chunk (inputs: :func:`chunk_inputs`).
        out_info: ``jax.ShapeDtypeStruct`` of each output.
        compile_seconds: wall time to get ``call`` (trace + compile, or the load) [s].
        traces: times the scenario function was traced (0 when loaded from the cache).
        source: where the program came from (:attr:`hydrajax.kernel.program_cache.Program.source`).
        key: its cache key (``None`` with the cache off).
    """

    call: Callable
    out_info: dict
    compile_seconds: float
    traces: int
    source: str = "compiled"
    key: str | None = None


def compile_plan(plan: SweepPlan) -> CompiledSweep:
    """The chunk function, sharded over the plan's devices: loaded from the program
    cache (:mod:`hydrajax.kernel.program_cache`) when it is enabled and holds this
    structure, else traced and compiled once (AOT) and stored.

    Its inputs are the per-scenario values of the varying paths (batched) and
    the :func:`~.scenario.fixed_inputs` (shared), so the key is the sweep's
    :func:`~.scenario.structure`, the chunk size and the device count: other
    parameter or axis values reuse the program."""
    counter = [0]
    fn = jax.vmap(make_scenario_function(plan.spec, counter), in_axes=(0, None))
    paths = varying_paths(plan.spec)
    fixed = fixed_inputs(plan.spec)
    example = ({p: jax.ShapeDtypeStruct((plan.chunk_size,), jnp.float64) for p in paths},
               {k: jax.ShapeDtypeStruct((), jnp.float64) for k in fixed})
    shardings = {}
    if len(plan.devices) > 1:
        mesh = Mesh(np.asarray(plan.devices), ("scenario",))
        batched, shared = PartitionSpec("scenario"), PartitionSpec()
        fn = jax.shard_map(fn, mesh=mesh, in_specs=(batched, shared), out_specs=batched,
                           check_vma=False)
        shardings = {"in_shardings": (NamedSharding(mesh, batched), NamedSharding(mesh, shared)),
                     "out_shardings": NamedSharding(mesh, batched)}

        def place(x, sharding):
            return jax.device_put(x, sharding)
    else:
        def place(x, sharding):
            return x
    jitted = jax.jit(fn, **shardings)
    key_parts = {"program": "sweep chunk", "structure": structure(plan.spec),
                 "chunk_size": plan.chunk_size, "devices": len(plan.devices),
                 "varying": list(paths), "fixed": sorted(fixed)}
    program = compile_program(key_parts, jitted, *example, **shardings)
    in_shardings = shardings.get("in_shardings", (None, None))
    fixed_values = {k: place(np.float64(v), in_shardings[1]) for k, v in fixed.items()}

    def call(inputs):
        return program.call({k: place(v, in_shardings[0]) for k, v in inputs.items()}, fixed_values)

    return CompiledSweep(call, program.out_info, program.seconds, counter[0], program.source,
                         program.key)


@dataclasses.dataclass
class SweepOutcome:
    """What :func:`run_sweep` returns."""

    dataset: object
    summary: dict
    out_dir: Path | None


def chunk_inputs(plan: SweepPlan, k: int) -> dict[str, np.ndarray]:
    """Per-scenario inputs of chunk ``k`` (the last chunk padded by repetition)."""
    cs = plan.chunk_size
    idx = plan.order[k * cs:(k + 1) * cs]
    idx = np.concatenate([idx, np.full(cs - len(idx), idx[-1])])
    out = {}
    for p in varying_paths(plan.spec):
        if p in plan.grid.values:
            out[p] = plan.grid.values[p][idx]
        else:
            out[p] = np.full(cs, float(plan.spec.parameters[p]))
    return out


def run_sweep(plan: SweepPlan, out_dir: str | Path | None = None, *,
              on_chunk: Callable[[int, int, bool], None] | None = None,
              max_chunks: int | None = None,
              compiled: CompiledSweep | None = None) -> SweepOutcome:
    """Run ``plan``; with ``out_dir``, resumable chunk-by-chunk storage.

    ``on_chunk(done, total, skipped)`` is called after each chunk with the number
    of scenarios finished so far. ``max_chunks`` stops after computing that many
    chunks (an interrupted run, for tests); the results are then not assembled
    and ``dataset`` is ``None``. ``compiled`` reuses the result of
    :func:`compile_plan` for the same plan (compile time is then not counted).

    While it runs, ``out_dir`` is locked (:func:`~.store.output_lock`): a second
    process started on the same folder raises :class:`~.store.OutputFolderBusy`."""
    if out_dir is None:
        return _run_sweep(plan, None, on_chunk, max_chunks, compiled)
    with output_lock(out_dir):
        return _run_sweep(plan, Path(out_dir), on_chunk, max_chunks, compiled)


def _run_sweep(plan, out_dir, on_chunk, max_chunks, compiled) -> SweepOutcome:
    t_start = time.perf_counter()
    digest = plan.spec.digest(versions())
    meta = {"digest": digest, "chunk_size": plan.chunk_size, "n_chunks": plan.n_chunks,
            "n_scenarios": plan.n_scenarios, "order": plan.order.tolist()}
    if out_dir is not None and compiled is None and WorkStore.finished(out_dir, meta):
        compiled = CompiledSweep(None, None, 0.0, 0, "none needed: all chunks resumed")
        store, resumed = WorkStore(out_dir, meta), True
        done = store.done()
    elif out_dir is not None:
        if compiled is None:
            compiled = compile_plan(plan)
        store, resumed = WorkStore.open(out_dir, meta, dict(compiled.out_info))
        done = store.done()
    else:
        if compiled is None:
            compiled = compile_plan(plan)
        store, resumed, done = None, False, set()
        memory = {}
    run_start = time.perf_counter()
    computed = scenarios_done = 0
    n = plan.n_scenarios
    if on_chunk:
        on_chunk(0, n, False)
    for k in range(plan.n_chunks):
        finished = min((k + 1) * plan.chunk_size, n)
        if k in done:
            if on_chunk:
                on_chunk(finished, n, True)
            continue
        if max_chunks is not None and computed >= max_chunks:
            return SweepOutcome(None, {}, out_dir)
        out = jax.block_until_ready(compiled.call(chunk_inputs(plan, k)))
        out = {name: np.asarray(v) for name, v in out.items()}
        if store is not None:
            store.write_chunk(k, out)
        else:
            memory[k] = out
        computed += 1
        scenarios_done += min(plan.chunk_size, n - k * plan.chunk_size)
        if on_chunk:
            on_chunk(finished, n, False)
    run_seconds = time.perf_counter() - run_start
    raw = store.read_all() if store is not None else {
        name: np.concatenate([memory[k][name] for k in range(plan.n_chunks)]) for name in memory[0]}
    dataset = assemble(plan, raw, digest)
    summary = make_summary(plan, dataset, digest, compiled, run_seconds,
                           time.perf_counter() - t_start, computed, resumed, scenarios_done)
    return finish(plan, dataset, summary, out_dir)


def finish(plan: SweepPlan, dataset, summary: dict, out_dir: Path | None) -> SweepOutcome:
    """The last step of every backend: with ``out_dir``, write ``results.zarr`` and
    ``summary.json`` (strict JSON); then apply the spec's analyses (:mod:`.analyses`)
    to ``dataset``, merge their entries into ``summary`` and rewrite ``summary.json``
    (a failing analysis leaves the engine's summary in place)."""
    if out_dir is not None:
        write_results(out_dir, dataset)
        write_json(Path(out_dir) / "summary.json", summary)
    if plan.spec.analyses:
        summary = apply_analyses(plan.spec.analyses, dataset, summary)
        if out_dir is not None:
            write_json(Path(out_dir) / "summary.json", summary)
    return SweepOutcome(dataset, summary, out_dir)


def assemble(plan: SweepPlan, raw: dict, digest: str):
    """The labelled dataset from raw run-ordered arrays."""
    spec, grid = plan.spec, plan.grid
    n = grid.size
    info = variable_info(spec)
    dims = tuple(a.name for a in spec.axes)
    data_vars = {}
    for name, arr in raw.items():
        flat = np.empty((n,) + arr.shape[1:], arr.dtype)
        flat[plan.order] = arr[:n]
        vi = info[name]
        attrs = {"units": vi.unit, "description": vi.description}
        if vi.symbol:
            attrs["long_name"] = vi.symbol
        if name.startswith("status_"):
            attrs["flag_values"] = [int(s) for s in Status]
            attrs["flag_meanings"] = " ".join(s.name.lower() for s in Status)
        data_vars[name] = (dims + vi.dims, flat.reshape(grid.shape + arr.shape[1:]), attrs)
    coords = {}
    for a in spec.axes:
        if len(a.paths) == 1 and a.labels is None:
            coords[a.name] = (a.name, np.asarray(a.values[0]), {"units": a.units[0], "path": a.paths[0]})
        else:
            labels = a.labels if a.labels is not None else tuple(str(v) for v in a.values[0])
            coords[a.name] = (a.name, np.asarray(labels, dtype=str), {"description": "named set"})
            for path, vals, unit in zip(a.paths, a.values, a.units):
                coords[path] = (a.name, np.asarray(vals), {"units": unit, "path": path})
    for m in spec.models:
        if f"limits_{m.name}" in data_vars:
            coords[f"limit_{m.name}"] = (f"limit_{m.name}", np.asarray(limit_labels(spec, m)),
                                         {"description": "node, element and the limit"})
    for ms in spec.metrics:
        kind = get_metric(ms.kind)
        if isinstance(kind, AbstractSystemMetric):
            for dim, (values, unit, what) in kind.extra_dims(ms.name, ms.options).items():
                coords[dim] = (dim, np.asarray(values), {"units": unit, "description": what})
    if spec.traces:
        ppp = spec.time.points_per_period
        coords["phase"] = ("phase", np.arange(ppp + 1) / ppp,
                           {"units": "1", "description": "t/T over the last simulated period"})
    attrs = {"hydrajax_config": spec.source, "hydrajax_spec": json.dumps(spec.canonical()),
             "hydrajax_digest": digest, "hydrajax_versions": json.dumps(versions()),
             "title": spec.name}
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def make_summary(plan, ds, digest, compiled, run_seconds, total_seconds, computed, resumed,
                 scenarios_computed) -> dict:
    """The ``summary.json`` content. ``computed``: chunks computed by this run;
    ``scenarios_computed``: the scenarios in them (padding excluded)."""
    spec = plan.spec
    status, limits = {}, {}
    all_ok = np.ones(plan.grid.shape, bool)
    for m in spec.models:
        codes = ds[f"status_{m.name}"].values
        status[m.name] = describe_status(codes)
        if f"limits_{m.name}" in ds:
            flags = ds[f"limits_{m.name}"].values.reshape(-1, ds.sizes[f"limit_{m.name}"])
            counts = flags.sum(axis=0)
            reached = {str(label): int(c) for label, c in
                       zip(ds[f"limit_{m.name}"].values, counts) if c}
            if reached:
                limits[m.name] = reached
        all_ok &= codes == Status.SUCCESS
    headline = {}
    for name in spec.headline:
        v = ds[name]
        finite = np.isfinite(v.values)
        entry = {"description": v.attrs["description"], "units": v.attrs["units"],
                 "n_finite": int(finite.sum())}
        if finite.any():
            vals = v.values[finite]
            entry.update(min=float(vals.min()), max=float(vals.max()), mean=float(vals.mean()))
            where = v.where(np.isfinite(v), -np.inf).argmax(...)
            entry["argmax"] = {d: _plain(v[d].values[int(i)]) for d, i in where.items()}
            pname = f"periodicity_{name}"
            periodicity = ds[pname].values if pname in ds else np.array([])
            periodicity = periodicity[np.isfinite(periodicity)]
            if periodicity.size:  # none where the metric is 0 in every scenario (0/0)
                entry["max_periodicity"] = float(periodicity.max())
        headline[name] = entry
    return {
        "name": spec.name,
        "digest": digest,
        "versions": versions(),
        "n_scenarios": plan.n_scenarios,
        "shape": dict(zip([a.name for a in spec.axes], plan.grid.shape)),
        "status": {"all_models_ok": int(all_ok.sum()), "per_model": status,
                   # named limits: only for models that name theirs (circuits)
                   **({"limits": limits} if any(f"limits_{m.name}" in ds
                                                for m in spec.models) else {})},
        "wall_time_s": {"compile": compiled.compile_seconds, "run": run_seconds, "total": total_seconds},
        "program": {"source": compiled.source, "key": compiled.key},
        "scenarios_computed": scenarios_computed,
        "scenarios_per_s": (scenarios_computed / run_seconds
                            if scenarios_computed and run_seconds > 0 else None),
        "chunks": {"size": plan.chunk_size, "count": plan.n_chunks, "computed": computed,
                   "resumed": resumed},
        "devices": len(plan.devices),
        "backend": "local",
        "headline": headline,
    }


def _plain(x):
    x = np.asarray(x)
    return x.item() if x.dtype.kind != "U" else str(x)
