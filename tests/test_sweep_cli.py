"""``hydrajax run`` end to end: the shipped default config in smoke mode."""

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hydrajax.faces import run_cmd
from hydrajax.faces.cli import main
from hydrajax.faces.config import load_config
from hydrajax.faces.figures import sweep as sweep_figures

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


def test_variables_and_figures_are_labelled_as_written_by_hand(smoke_run, monkeypatch, tmp_path):
    """The dataset carries each derived quantity's and metric's symbol (``long_name``);
    the metrics figure labels its axes with them, units in brackets, none for a ratio."""
    _, out = smoke_run
    ds = xr.open_zarr(out / "results.zarr")
    assert ds["frequency_ratio"].attrs["long_name"] == "f/f_h"
    assert ds["natural_frequency"].attrs["long_name"] == "f_h"
    assert ds["e_inf"].attrs["long_name"] == "e_∞" and ds["e_2"].attrs["long_name"] == "e_2"
    loaded = load_config(DEFAULT)
    (fig_cfg,) = [f for f in loaded.config.outputs.figures if f.kind == "metrics"]
    seen = {}

    def keep_labels(fig, plt, folder, stem):
        ax = fig.axes[0]
        seen.update(x=ax.get_xlabel(), y=ax.get_ylabel(),
                    legend=[t.get_text() for t in ax.get_legend().get_texts()])
        plt.close(fig)
        return []

    monkeypatch.setattr(sweep_figures, "save", keep_labels)
    sweep_figures.metrics_figure(ds, fig_cfg, tmp_path)
    assert seen["x"] == "f/f_h" and seen["y"] == "e_∞, e_2"
    assert seen["legend"][0] == "e_∞, underlapped"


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
