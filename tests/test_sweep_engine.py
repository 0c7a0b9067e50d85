"""The sweep engine on a tiny grid: one compilation per plan, chunking equals
no chunking, resume equals an uninterrupted run, failed scenarios are kept with
their status, metrics against closed forms."""

import dataclasses
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

from hydrajax.faces.config import load_config
from hydrajax.kernel import Status
from hydrajax.workflows.sweep import compile_plan, plan_sweep, run_sweep
from hydrajax.workflows.sweep.metrics import get_metric
from hydrajax.workflows.sweep.metrics.errors import RelativeErrorOptions, SignalNormOptions
from hydrajax.workflows.sweep.store import RESULTS

TINY = Path(__file__).resolve().parent / "fixtures" / "sweeps" / "tiny.toml"


@pytest.fixture(scope="module")
def spec():
    return load_config(TINY).spec


@pytest.fixture(scope="module")
def chunked(spec, tmp_path_factory):
    """Chunks of 2 (two chunks), compiled once and shared."""
    plan = plan_sweep(spec, chunk_size=2)
    compiled = compile_plan(plan)
    out = tmp_path_factory.mktemp("chunked")
    outcome = run_sweep(plan, out, compiled=compiled)
    return plan, compiled, outcome, out


@pytest.fixture(scope="module")
def unchunked(spec, tmp_path_factory):
    plan = plan_sweep(spec, chunk_size=4)
    out = tmp_path_factory.mktemp("unchunked")
    return run_sweep(plan, out), out


def test_compiled_once_for_all_chunks(chunked):
    plan, compiled, outcome, _ = chunked
    assert plan.n_chunks == 2
    assert compiled.traces == 1
    assert outcome.summary["chunks"] == {"size": 2, "count": 2, "computed": 2, "resumed": False}
    assert outcome.summary["scenarios_computed"] == 4


def test_dataset_layout(chunked):
    _, _, outcome, out = chunked
    ds = xr.open_zarr(out / RESULTS)
    assert dict(ds.sizes) == {"lap": 2, "frequency": 2, "phase": 33}
    assert ds["frequency"].attrs["units"] == "Hz" and ds["lap"].attrs["units"] == "m"
    np.testing.assert_array_equal(ds["frequency"].values, [2.0, 75.0])
    assert ds["q_rms"].attrs["units"] == "m^3/s"
    assert ds["Q_L_full"].dims == ("lap", "frequency", "phase")
    assert ds.attrs["hydrajax_config"] == TINY.read_text()
    assert json.loads(ds.attrs["hydrajax_versions"])["hydrajax"]


def test_failed_scenarios_are_kept(chunked):
    _, _, outcome, out = chunked
    ds = outcome.dataset
    status = ds["status_full"].values
    # At 2 Hz the piston travels ~±37 mm > S/2 = 25 mm: out of stroke; 75 Hz is fine.
    np.testing.assert_array_equal(status[:, 0], Status.OUT_OF_STROKE)
    np.testing.assert_array_equal(status[:, 1], Status.SUCCESS)
    assert np.all(np.isnan(ds["q_rms"].values[:, 0]))
    assert np.all(np.isfinite(ds["q_rms"].values[:, 1]))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == {"all_models_ok": 2,
                                 "per_model": {"full": {"success": 2, "out_of_stroke": 2}}}
    assert summary["headline"]["q_rms"]["n_finite"] == 2


def test_metric_matches_stored_trace(chunked):
    # rms over the last period (endpoint excluded) from the stored last-period trace
    ds = chunked[2].dataset
    trace = ds["Q_L_full"].values[:, 1, :-1]
    np.testing.assert_allclose(ds["q_rms"].values[:, 1], np.sqrt(np.mean(trace**2, axis=-1)), rtol=1e-14)
    assert np.all(ds["periodicity_q_rms"].values[:, 1] < 1e-2)


def test_chunking_equals_no_chunking(chunked, unchunked):
    a, b = chunked[2].dataset, unchunked[0].dataset
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_resume_equals_uninterrupted(spec, chunked, tmp_path):
    plan, compiled, full, _ = chunked
    out = tmp_path / "resumed"
    partial = run_sweep(plan, out, compiled=compiled, max_chunks=1)
    assert partial.dataset is None
    assert not (out / RESULTS).exists()  # an interrupted run never looks complete
    assert len(list((out / "work" / "done").iterdir())) == 1
    resumed = run_sweep(plan, out, compiled=compiled)
    assert resumed.summary["chunks"]["computed"] == 1 and resumed.summary["chunks"]["resumed"]
    assert resumed.summary["scenarios_computed"] == 2
    a, b = xr.open_zarr(out / RESULTS).load(), full.dataset
    for name in b.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    # a third run finds everything done and compiles nothing
    again = run_sweep(plan, out)
    assert again.summary["chunks"]["computed"] == 0
    assert again.summary["wall_time_s"]["compile"] == 0.0


def test_changed_config_starts_afresh(spec, chunked, tmp_path):
    import shutil

    from hydrajax.workflows.sweep.store import WorkStore

    plan, compiled, _, out = chunked
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    meta = json.loads((copy / "work" / "meta.json").read_text())
    assert WorkStore.finished(copy, meta)
    other = dataclasses.replace(spec, parameters={**spec.parameters, "load.mass": 21.0})
    assert other.digest({}) != spec.digest({})
    new_meta = dict(meta, digest=other.digest({}))
    assert not WorkStore.finished(copy, new_meta)
    store, resumed = WorkStore.open(copy, new_meta, dict(compiled.out_info))
    assert not resumed and store.done() == set()
    assert not (copy / RESULTS).exists()  # stale results of the old config are gone


def test_cost_ordering_puts_similar_scenarios_together(chunked):
    plan = chunked[0]
    # cost hint ∝ max(f_h/f, 1): both 2 Hz scenarios run first, in one chunk
    freqs = plan.grid.values["input.frequency"][plan.order]
    np.testing.assert_array_equal(freqs, [2.0, 2.0, 75.0, 75.0])


# --- metrics against closed forms -------------------------------------------------

def test_relative_error_closed_forms():
    t = np.arange(400) / 400.0
    ref = jnp.sin(2 * np.pi * t)
    y = ref + 0.1 * jnp.sin(2 * np.pi * t) + 0.05 * jnp.cos(4 * np.pi * t)
    sig = {("a", "Q"): y, ("b", "Q"): ref}
    e = get_metric("relative_error")
    e2 = e(RelativeErrorOptions(output="Q", model="a", reference="b", order=2), sig)
    einf = e(RelativeErrorOptions(output="Q", model="a", reference="b", order="inf"), sig)
    # ∫(0.1 s + 0.05 c2)² / ∫ s² = (0.01/2 + 0.0025/2)/(1/2)
    assert float(e2) == pytest.approx(np.sqrt(0.01 + 0.0025), rel=1e-12)
    d = 0.1 * np.sin(2 * np.pi * t) + 0.05 * np.cos(4 * np.pi * t)
    assert float(einf) == pytest.approx(np.max(np.abs(d)), rel=1e-12)
    rms = get_metric("rms")(SignalNormOptions(output="Q", model="b"), sig)
    assert float(rms) == pytest.approx(np.sqrt(0.5), rel=1e-12)
    mx = get_metric("max_abs")(SignalNormOptions(output="Q", model="b"), sig)
    assert float(mx) == pytest.approx(1.0, rel=1e-12)


# --- sharding over forced host devices (one subprocess per device count) ----------

@pytest.mark.slow
def test_sharded_equals_unsharded(unchunked, tmp_path):
    import os
    import subprocess
    import sys

    # Two scenarios per device in both cases (4 devices: chunks of 8, half padding).
    # With one scenario per device XLA emits scalar rather than vector code and the
    # results agree only to the solver tolerance (~1e-8 relative), not to the bit.
    procs = {}
    for n in (2, 4):
        env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={n}")
        out = tmp_path / f"dev{n}"
        procs[n] = (out, subprocess.Popen(
            [sys.executable, "-m", "hydrajax.faces.cli", "run", str(TINY), "--chunk-size", str(2 * n),
             "--out", str(out), "--no-figures"], env=env, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True))
    ref = unchunked[0].dataset
    for n, (out, proc) in procs.items():
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, stderr
        summary = json.loads((out / "summary.json").read_text())
        assert summary["devices"] == n
        ds = xr.open_zarr(out / RESULTS).load()
        for name in ref.data_vars:
            np.testing.assert_array_equal(ds[name].values, ref[name].values, err_msg=f"{n} devices: {name}")


def test_saving_only_the_metric_window_equals_saving_every_period(spec, chunked):
    # The engine saves the last 2·metric_periods periods only. Against a dense
    # solve of the same scenario on the whole grid (compiled on its own, outside
    # vmap: its steps may differ at the rounding level, so the comparison is at
    # the solver tolerance; the exact identity is tested in test_kernel.py).
    from hydrajax.kernel import SolverSettings, simulate
    from hydrajax.workflows.sweep.models import get_model

    ds = chunked[2].dataset
    t = spec.time
    assert t.saved_points == 2 * t.metric_periods * t.points_per_period + 1 < t.n_points
    s = spec.solver
    settings = SolverSettings(s.name, s.rtol, s.atol, s.max_steps, s.dt0)
    ppp, w = t.points_per_period, t.metric_periods * t.points_per_period
    for i, lap in enumerate((1e-3, -1e-3)):
        params = dict(spec.parameters, **{"valve.lap": lap, "input.frequency": 75.0})
        res = simulate(get_model("valve_cylinder").build(params),
                       jnp.arange(t.n_points, dtype=float) / (ppp * 75.0), settings)
        q = np.asarray(res.outputs["Q_L"])
        # (every parameter is an input of the compiled chunk, not a folded constant,
        # so the two programs round differently and their step sequences drift apart)
        assert abs(int(res.num_steps) / int(ds["num_steps_full"].values[i, 1]) - 1) < 0.05
        scale = np.max(np.abs(q))
        np.testing.assert_allclose(ds["Q_L_full"].values[i, 1], q[-(ppp + 1):], rtol=0,
                                   atol=1e-6 * scale)
        last, before = q[-1 - w:-1], q[-1 - 2 * w:-1 - w]
        rms, rms_before = np.sqrt(np.mean(last**2)), np.sqrt(np.mean(before**2))
        np.testing.assert_allclose(ds["q_rms"].values[i, 1], rms, rtol=1e-6)
        np.testing.assert_allclose(ds["periodicity_q_rms"].values[i, 1],
                                   abs(rms - rms_before) / rms, rtol=0.05, atol=1e-7)
