"""The a-priori accuracy chart: interpolation and queries on a tiny stored chart
whose e_∞ is bilinear in (ζ_h, ε/L) and linear in log f/f_h, so every answer
has a closed form; queries outside the chart are refused; the CLI reads a
stored chart. The shipped chart configuration validates."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hydrajax.faces.cli import main
from hydrajax.faces.config import load_config
from hydrajax.workflows.sweep.analyses import apply_analyses
from hydrajax.workflows.valve_accuracy import AccuracyChart, ChartQueryError, chart_summary, query_chart

ZETA = np.array([0.1, 0.5, 1.5])
LAP = np.array([-0.2, 0.0, 0.2])
F = np.array([0.02, 0.05, 0.1, 0.2, 0.5, 1.0])


def e_closed(z, lr, f):
    """Bilinear in (ζ, ε/L), linear in log f: exact under the chart's interpolation."""
    return 0.35 + 0.05 * math.log(f) - 0.04 * z + 0.1 * lr + 0.02 * z * lr


def f_limit(z, lr, bound):
    return math.exp((bound - (0.35 - 0.04 * z + 0.1 * lr + 0.02 * z * lr)) / 0.05)


@pytest.fixture(scope="module")
def chart_ds():
    e = np.array([[[e_closed(z, lr, f) for f in F] for lr in LAP] for z in ZETA])
    return xr.Dataset({"e_inf_cv": (("zeta", "lap_ratio", "f_over_fh"), e),
                       "periodicity_e_inf_cv": (("zeta", "lap_ratio", "f_over_fh"), np.zeros_like(e))},
                      coords={"zeta": ZETA, "lap_ratio": LAP, "f_over_fh": F})


@pytest.fixture(scope="module")
def stored(chart_ds, tmp_path_factory):
    out = tmp_path_factory.mktemp("chart")
    chart_ds.to_zarr(out / "results.zarr", zarr_format=2, consolidated=True)
    return out


def test_query_matches_closed_form_off_grid(chart_ds):
    chart = AccuracyChart.from_dataset(chart_ds)
    for z, lr in ((0.3, 0.1), (1.2, -0.15), (0.5, 0.0)):
        ans = query_chart(chart, zeta=z, lap_ratio=lr, bound=0.2, omega_h=1000.0)
        assert ans["status"] == "crossed"
        assert ans["f_over_fh"] == pytest.approx(f_limit(z, lr, 0.2), rel=1e-12)
        assert ans["f_max_Hz"] == pytest.approx(f_limit(z, lr, 0.2) * 1000.0 / (2 * math.pi), rel=1e-12)


def test_query_outside_chart_is_refused(chart_ds):
    chart = AccuracyChart.from_dataset(chart_ds)
    with pytest.raises(ChartQueryError, match=r"zeta_h = 2 is outside the chart's \[0.1, 1.5\]"):
        query_chart(chart, zeta=2.0, lap_ratio=0.0, bound=0.1)
    with pytest.raises(ChartQueryError, match=r"eps/L = -0.3 is outside"):
        query_chart(chart, zeta=0.5, lap_ratio=-0.3, bound=0.1)
    with pytest.raises(ChartQueryError, match="positive"):
        query_chart(chart, zeta=0.5, lap_ratio=0.0, bound=-1.0)


def test_bounds_beyond_the_frequency_range(chart_ds):
    chart = AccuracyChart.from_dataset(chart_ds)
    hi = query_chart(chart, zeta=0.5, lap_ratio=0.0, bound=0.5)
    assert hi["status"] == "never_exceeded" and hi["f_over_fh"] == 1.0 and "at least" in hi["message"]
    lo = query_chart(chart, zeta=0.5, lap_ratio=0.0, bound=0.1)
    assert lo["status"] == "exceeded_at_lowest" and math.isnan(lo["f_over_fh"])


def test_unsettled_or_failed_cells_are_flagged(chart_ds):
    ds = chart_ds.copy(deep=True)
    ds["periodicity_e_inf_cv"][0, 0, 0] = 0.5   # (ζ 0.1, ε/L −0.2, lowest f)
    ds["e_inf_cv"][2, 2, 0] = np.nan            # (ζ 1.5, ε/L 0.2, lowest f)
    chart = AccuracyChart.from_dataset(ds)
    rough = query_chart(chart, zeta=0.2, lap_ratio=-0.1, bound=0.2)
    assert rough["max_periodicity"] == 0.5 and "not periodic" in rough["message"]
    failed = query_chart(chart, zeta=1.0, lap_ratio=0.1, bound=0.2)
    assert "1 chart point(s) used here failed" in failed["message"]
    clean = query_chart(chart, zeta=1.0, lap_ratio=-0.1, bound=0.2)
    assert clean["warnings"] == [] and clean["max_periodicity"] == 0.0


def test_chart_summary_grid(chart_ds):
    s = chart_summary(chart_ds, bound=0.2)
    assert s["f_ratio_at_bound"][1][2] == pytest.approx(f_limit(0.5, 0.2, 0.2), rel=1e-12)
    assert s["f_ratio_at_bound_status"][1][2] == "crossed"


def test_chart_config_summary_is_the_chart_grid(chart_ds):
    # the analysis sweeps/ch3_chart.toml names, applied as the sweep engine applies it
    spec = load_config(Path(__file__).resolve().parents[1] / "sweeps" / "ch3_chart.toml").spec
    s = apply_analyses(spec.analyses, chart_ds, {})
    np.testing.assert_equal(s, chart_summary(chart_ds))  # checked against the closed form above


def test_cli_reads_stored_chart(stored, capsys):
    assert main(["chart", "--zeta", "0.3", "--lap-ratio", "0.1", "--bound", "0.2",
                 "--f-h", "160", "--chart", str(stored), "--json"]) == 0
    ans = json.loads(capsys.readouterr().out)
    assert ans["f_over_fh"] == pytest.approx(f_limit(0.3, 0.1, 0.2), rel=1e-12)
    assert ans["f_max_Hz"] == pytest.approx(160 * f_limit(0.3, 0.1, 0.2), rel=1e-12)
    assert main(["chart", "--zeta", "3", "--lap-ratio", "0.1", "--chart", str(stored)]) == 2
    assert "outside the chart" in capsys.readouterr().err
    assert main(["chart", "--zeta", "0.3", "--lap-ratio", "0", "--chart", str(stored / "nope")]) == 2
    assert "hydrajax run sweeps/ch3_chart.toml" in capsys.readouterr().err


def test_shipped_chart_config_validates():
    spec = load_config(Path(__file__).resolve().parents[1] / "sweeps" / "ch3_chart.toml").spec
    names = [a.name for a in spec.axes]
    assert names == ["zeta", "lap_ratio", "f_over_fh"]
    z = spec.axes[0].values[0]
    assert min(z) <= 0.1 and max(z) >= 1.5
    lr = spec.axes[1].values[0]
    assert min(lr) < 0 < max(lr)
