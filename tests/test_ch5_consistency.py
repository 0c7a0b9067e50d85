"""``hydrajax run`` (engine metrics + the ch5_robustness analysis) and
``robustness.robustness_study`` (its own β sweep) give the same window metrics, verdicts
and headline numbers (ranges, saturation, marginal β, errors at β_nom) on the same grid."""

import json
from pathlib import Path

import numpy as np
import pytest

from hydrajax.faces.cli import main
import hydrajax.workflows.bulk_modulus_robustness as robustness

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"
N = 9  # 0.05 (valve-saturated oscillation), 0.097 (just stable), …, 10 β_nom


def _config(tmp_path) -> Path:
    """sweeps/ch5_bulk_modulus.toml with the SP model only and a 9-point axis."""
    text = (SWEEPS / "ch5_bulk_modulus.toml").read_text()
    head, rest = text.split("[models.fl]", 1)
    rest = rest[rest.index("[solver]"):]
    text = head + rest
    for model in ("fl", "pid"):
        for metric in ("max_error", "ss_error", "growth", "saturation"):
            start = text.index(f"[metrics.{metric}_{model}]")
            end = text.index("\n\n", start) + 2
            text = text[:start] + text[end:]
    text = text.replace("num = 200", f"num = {N}")
    start = text.index("[outputs]")
    text = text[:start] + text[text.index("[summary]"):]
    text = text.replace('"max_error_fl",\n            "max_error_pid"', "")
    path = tmp_path / "ch5_sp.toml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_cli_and_study_report_the_same_robust_range(tmp_path):
    import xarray as xr

    out = tmp_path / "out"
    assert main(["run", str(_config(tmp_path)), "--out", str(out), "--no-figures"]) == 0
    cli = json.loads((out / "summary.json").read_text())
    summaries, sweeps = robustness.robustness_study(N, controllers=("singular_perturbation",),
                                                    trajectories=("sine",))
    sp = "singular_perturbation"
    ds = xr.open_zarr(out / "results.zarr")
    sw = sweeps[(sp, "sine")]
    # the engine's metrics and the study's own β sweep, sample window for sample window
    np.testing.assert_allclose(ds["beta_ratio"].values, sw["ratio"], rtol=1e-13)
    for name, key in (("max_error", "max_error_sp"), ("ss_error", "ss_error_sp"),
                      ("saturation_fraction", "saturation_sp")):
        np.testing.assert_allclose(ds[key].values, sw[name], rtol=1e-9)
    # engine: σT per period; study: σ [1/s]; T = 0.1 s
    np.testing.assert_allclose(ds["growth_sp"].values, sw["growth_rate"] * 0.1, rtol=1e-9)
    verdicts = robustness.sweep_summary(ds["beta_ratio"].values, {sp: {
        "status": ds["status_sp"].values, "growth_rate": ds["growth_sp"].values,
        "max_error": ds["max_error_sp"].values,
        "saturation_fraction": ds["saturation_sp"].values}})["verdicts"][sp]
    # the verdicts from the engine's arrays and those of the study's runs
    assert list(verdicts) == list(sw["verdict"]) == [0, 1, 1, 1, 1, 1, 1, 1, 1]
    # every headline entry of the study is in summary.json with the same value
    study = summaries["sine"]
    assert set(study) <= set(cli)
    for key, value in study.items():
        _assert_close(cli[key], value, key)
    # saturation only at 0.05 β_nom, where the loop is unstable
    assert cli["saturation"][sp]["ratio_max"] == pytest.approx(0.05, rel=1e-12)
    assert cli["saturation"][sp]["points"] == 1
    assert cli["beta_marginal_ratio"] == pytest.approx(cli["beta_marginal_ratio_analytic"],
                                                       rel=1e-3)


def _assert_close(got, expected, where):
    """Equal structure; numbers to 1e-9 relative."""
    if isinstance(expected, dict):
        assert isinstance(got, dict) and set(got) == set(expected), where
        for k in expected:
            _assert_close(got[k], expected[k], f"{where}.{k}")
    elif isinstance(expected, list | tuple):
        assert isinstance(got, list) and len(got) == len(expected), where
        for i, (g, e) in enumerate(zip(got, expected)):
            _assert_close(g, e, f"{where}[{i}]")
    elif isinstance(expected, float):
        assert got == pytest.approx(expected, rel=1e-9), where
    else:
        assert got == expected, where
