"""One definition of "robust": ``hydrajax run`` (engine + ch5_robustness analysis) and
``robustness.robustness_study`` report the same verdicts, ranges, saturation and marginal β on
the same grid."""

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
    study, sweeps = robustness.robustness_study(N, controllers=("singular_perturbation",),
                                         trajectories=("sine",))
    sp = "singular_perturbation"
    ds = xr.open_zarr(out / "results.zarr")
    sw = sweeps[(sp, "sine")]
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
    assert list(verdicts) == list(sw["verdict"]) == [0, 1, 1, 1, 1, 1, 1, 1, 1]
    assert cli["robust_range"] == pytest.approx(study["robust_range"], rel=1e-12)
    assert cli["robust_range_by_controller"][sp] == pytest.approx(
        study["robust_range_by_controller"][sp]["sine"], rel=1e-12)
    # saturation only at 0.05 β_nom, where the loop is unstable
    assert cli["saturation"][sp]["ratio_max"] == pytest.approx(0.05, rel=1e-12)
    assert cli["saturation"][sp]["points"] == study["saturation"][sp]["sine"]["points"] == 1
    assert cli["saturation"][sp]["max_fraction"] == pytest.approx(
        study["saturation"][sp]["sine"]["max_fraction"], rel=1e-12)
    for key in ("beta_marginal_ratio", "max_error_nominal", "ss_error_nominal"):
        assert cli[key] == pytest.approx(study[key], rel=1e-9)
    assert cli["beta_marginal_ratio"] == pytest.approx(cli["beta_marginal_ratio_analytic"],
                                                       rel=1e-3)
