"""Clipped transducers: runs of equal values at a channel's extreme are found when a
record is diagnosed, listed, and masked — no fit, gap or residual count uses them."""

import numpy as np
import pytest

from hidden_effects import MULTISINE, RIG, RIG_TOML
from hydrajax.io import DataError
from hydrajax.workflows.diagnosis import diagnose_record_file, write_time_series
from hydrajax.workflows.diagnosis.data import (clipped_samples, read_rig, read_time_series,
                                               with_clipping_masked)
from hydrajax.workflows.diagnosis.generator import generate_seeds
from hydrajax.workflows.diagnosis.records import time_series_channel
from hydrajax.workflows.diagnosis.time_series import start_plant
from hydrajax.workflows.effect_search import evaluate


def test_runs_at_the_extremes_and_only_those():
    x = np.array([0.0, 1.0, 3.0, 3.0, 3.0, 2.0, 3.0, 3.0, 1.0, -1.0, -1.0, -1.0, -1.0, 0.0])
    # three 3.0 in a row at the maximum and four -1.0 at the minimum; the pair of 3.0 is
    # not a run of three
    np.testing.assert_array_equal(clipped_samples(x), [2, 3, 4, 9, 10, 11, 12])
    # equal values away from the extremes are not clipping
    y = np.array([0.0, 5.0, 1.0, 1.0, 1.0, 1.0, -5.0, 2.0])
    assert clipped_samples(y).size == 0
    assert clipped_samples(np.array([0.0, 1.0, 1.0, 0.5, 1.0, 2.0])).size == 0


@pytest.fixture(scope="module")
def record():
    kind, duration, rate = MULTISINE
    (data,) = generate_seeds(RIG, kind, {}, [3], duration=duration, rate=rate)
    return data


def _runs_at(values, level):
    """The samples equal to ``level`` in runs of three or more (a plain loop; where the
    noisy signal dips below the limit between two samples at it, those are no run)."""
    runs, run = [], []
    for k, v in enumerate(list(values) + [None]):
        if v == level:
            run.append(k)
            continue
        runs += run if len(run) >= 3 else []
        run = []
    return runs


def _clip(data, tmp_path, level):
    p1 = np.minimum(data.P1, level)
    clipped = type(data)(data.t, data.xv, data.xp, p1, data.P2, source="clipped")
    path = tmp_path / "clipped.csv"
    write_time_series(path, clipped)
    return path, p1


def test_a_clipped_pressure_is_found_listed_and_masked(record, tmp_path):
    level = float(np.quantile(record.P1, 0.9))  # the top tenth of P_1 clipped
    path, p1 = _clip(record, tmp_path, level)
    data = with_clipping_masked(read_time_series(path, read_rig(_rig(tmp_path))))
    runs = _runs_at(p1, level)
    assert set(data.clipped) == {"P1"}
    assert list(data.clipped["P1"]) == runs and len(runs) >= 10
    masked = np.asarray(data.clipped["P1"])
    channel, held = time_series_channel(data, 8)
    weight = np.asarray(channel.weight)
    assert not weight[masked, 1].any() and not held[masked, 1].any()
    assert ((weight[masked, 0] > 0) ^ held[masked, 0]).all()  # x_p of those rows still counts
    # the gaps leave them out: computed here from the prediction with numpy
    plant = start_plant(RIG, data)
    ev = evaluate(plant, [channel], [held])
    z = (np.asarray(channel.predict(plant)) - np.asarray(channel.observed)) / np.asarray(
        channel.sigma)
    ok = np.ones_like(held)
    ok[masked, 1] = False
    assert ev.n_train == int(np.sum(~held & ok)) and ev.n_heldout == int(np.sum(held))
    assert ev.gap_train == pytest.approx(np.sqrt(np.mean(z[~held & ok] ** 2)), rel=1e-12)
    assert ev.gap_heldout == pytest.approx(np.sqrt(np.mean(z[held] ** 2)), rel=1e-12)


def test_a_saturated_channel_is_refused(record, tmp_path):
    level = float(np.quantile(record.P1, 0.3))  # 70 % of P_1 at one value
    path, _ = _clip(record, tmp_path, level)
    with pytest.raises(DataError, match=r"clipped\.csv, column 'P1': \d+ of 200 samples sit at "
                                        r"the channel's limit .* the transducer is saturated"):
        with_clipping_masked(read_time_series(path, read_rig(_rig(tmp_path))))


def _rig(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(RIG_TOML)
    return path


@pytest.mark.expensive
def test_diagnosis_of_a_record_with_a_clipped_pressure(tmp_path):
    # the friction case of the multi-sine tests, P_1 clipped over its top 40 % (80
    # samples in runs, excursions up to 7 sigma): the masked record names the effect at
    # the noise floor with mu within its standard errors (without the mask, measured:
    # mu = 190.2 +- 1.5 N, gap 1.20), and the report lists the rows
    kind, duration, rate = MULTISINE
    (data,) = generate_seeds(RIG, kind, {"coulomb_friction": {"mu": 200.0}}, [0],
                             duration=duration, rate=rate)
    level = float(np.quantile(data.P1, 0.6))
    path, p1 = _clip(data, tmp_path, level)
    lines = []
    rep = diagnose_record_file(path, _rig(tmp_path), effects=["coulomb_friction",
                                                                "cylinder_leakage"],
                               log=lines.append)
    assert rep["effect"] == "coulomb_friction" and rep["gap_after"] < 1.3
    assert rep["clipped"]["P1"]["rows"] == _runs_at(p1, level) != []
    assert any(line.startswith("P1: ") and "masked" in line for line in lines)
    est = rep["parameters"]["coulomb_friction.mu"]
    assert abs(est["value"] - 200.0) < 4 * est["standard_error"]
