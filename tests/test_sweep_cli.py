"""``hydrajax run`` end to end: the shipped default config in smoke mode."""

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hydrajax.faces import run_cmd
from hydrajax.faces.cli import main

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "sweeps" / "default.toml"


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("default-smoke")
    rc = main(["run", str(DEFAULT), "--smoke", "--out", str(out)])
    return rc, out


@pytest.mark.slow
def test_default_smoke_run(smoke_run, capsys):
    rc, out = smoke_run
    assert rc == 0
    for stem in ("load_flow_75Hz", "errors_vs_frequency"):
        for ext in ("png", "pdf"):
            assert (out / "figures" / f"{stem}.{ext}").stat().st_size > 1000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_scenarios"] == 4
    assert summary["status"]["all_models_ok"] == 4
    assert set(summary["wall_time_s"]) == {"compile", "run", "total"}
    assert summary["scenarios_per_s"] > 0
    assert set(summary["headline"]) == {"e_inf", "e_2"}
    ds = xr.open_zarr(out / "results.zarr")
    assert list(ds["lap"].values) == ["underlapped", "overlapped"]
    np.testing.assert_array_equal(ds["frequency"].values, [10.0, 160.0])  # smoke: first and last
    # thesis Section 3.4: maximum errors below 10 % up to f_h/3 (10 Hz is f/f_h = 0.062) ...
    assert np.all(ds["frequency_ratio"].values[:, 0] < 1 / 3)
    assert np.all(ds["e_inf"].values[:, 0] < 0.10)
    # ... and larger near f_h
    assert np.all(ds["e_inf"].values[:, 1] > ds["e_inf"].values[:, 0])
    assert np.all(ds["e_2"].values <= ds["e_inf"].values)  # rms error never above the max error
    assert float(ds["periodicity_e_inf"].max()) < 1e-3  # periodic steady state reached


def test_rerun_resumes_without_computing(smoke_run, capsys):
    rc, out = smoke_run
    before = xr.open_zarr(out / "results.zarr").load()
    assert main(["run", str(DEFAULT), "--smoke", "--out", str(out), "--no-figures"]) == 0
    assert "(all chunks resumed)" in capsys.readouterr().out
    after = xr.open_zarr(out / "results.zarr").load()
    for name in before.data_vars:
        np.testing.assert_array_equal(after[name].values, before[name].values)


def test_engine_error_exit_code(tmp_path, monkeypatch, capsys):
    def broken(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(run_cmd, "run_sweep", broken)
    assert main(["run", str(DEFAULT), "--smoke", "--out", str(tmp_path)]) == 1
    assert "RuntimeError: disk on fire" in capsys.readouterr().err
