"""Multiple shooting of a rig record: the segmented prediction, its Jacobian, and the
fit and diagnosis it gives against single shooting on the short multi-sine record.

The record (0.8 s at 250 Hz, 200 rows) is fitted by single shooting by default;
50-sample segments cut it into four."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hidden_effects import MULTISINE, RIG
from hydrajax.kernel.fixed_step import simulate_fixed_step
from hydrajax.workflows.diagnosis import diagnose_time_series
from hydrajax.workflows.diagnosis.effects import system_effects
from hydrajax.workflows.diagnosis.generator import generate_seeds
from hydrajax.workflows.diagnosis.records import (
    segment_starts,
    time_series_channel,
    with_segment_states,
)
from hydrajax.workflows.diagnosis.time_series import (
    DEFAULT_FIT,
    baseline_parameters,
    start_plant,
)
from hydrajax.workflows.effect_search import fit_free, full_parameters
from hydrajax.workflows.fitting.parameters import ParameterSet

SUBSTEPS = 8
SEGMENT = 50
FRICTION = {"coulomb_friction": {"mu": 200.0}}


@pytest.fixture(scope="module")
def record():
    kind, duration, rate = MULTISINE
    (data,) = generate_seeds(RIG, kind, FRICTION, [0], duration=duration, rate=rate)
    return data


def test_segments_cover_the_record_and_are_capped():
    assert list(segment_starts(201, 50)) == [0, 50, 100, 150]
    assert list(segment_starts(200, 50)) == [0, 50, 100, 150]  # the last one is shorter
    assert list(segment_starts(200, 4000)) == [0]  # single shooting
    starts = segment_starts(100_001, 250)
    assert starts.size == 16 and starts[1] * 16 >= 100_000


def test_segments_started_on_the_trajectory_reproduce_single_shooting(record):
    # the segmented prediction is exact: started from the single-shooting states at
    # the segment starts, it gives the single-shooting samples and zero jumps
    plant = start_plant(RIG, record, SEGMENT)
    ts = jnp.asarray(record.t - record.t[0])
    states = np.asarray(simulate_fixed_step(plant, ts, SUBSTEPS).states)
    starts = segment_starts(record.t.size, SEGMENT)
    plant = with_segment_states(plant, states[starts[1:], :4])
    single, _ = time_series_channel(record, SUBSTEPS, segment_length=4000)
    multi, held = time_series_channel(record, SUBSTEPS, segment_length=SEGMENT)
    y1 = np.asarray(single.predict(plant))
    y4 = np.asarray(multi.predict(plant))
    n = record.t.size
    assert y4.shape == (n + starts.size - 1, 3) and held.shape == y4.shape
    scale = np.array([1e-6, 2e4, 2e4])  # σ of each channel
    assert np.max(np.abs(y4[:n] - y1) / scale) < 1e-6
    assert np.max(np.abs(y4[n:]) / scale) < 1e-6
    assert not held[n:].any()  # the continuity rows are training rows


@pytest.mark.parametrize("flow_and_force", [False, True], ids=["states", "with_Q_F"])
def test_jacobian_of_the_segmented_prediction_matches_finite_differences(record,
                                                                        flow_and_force):
    # with_Q_F: the record also measures Q and F, columns read from the plant's
    # outputs at the segments' states (the values observed do not matter here)
    if flow_and_force:
        record = dataclasses.replace(record, Q=0 * record.xp, F=0 * record.xp)
    plant = start_plant(RIG, record, SEGMENT)
    channel, _ = time_series_channel(record, SUBSTEPS, segment_length=SEGMENT)
    assert np.shape(channel.observed)[1] == (5 if flow_and_force else 3)
    pset = ParameterSet.resolve(plant, full_parameters(baseline_parameters(RIG, plant),
                                                       system_effects(RIG)))
    s0 = pset.s_from_theta(jnp.asarray(pset.read(plant)))

    @jax.jit
    def f(s):
        return channel.residuals(pset.insert(plant, pset.theta_from_s(s))).ravel()

    jac = np.asarray(jax.jit(jax.jacfwd(f))(s0))
    names = ["valve.alpha", "initial.P_1", "segment_1.x_p", "segment_2.v_p", "segment_3.P_2",
             "coulomb_friction.mu"]
    h = 1e-5
    # every residual, and the Q and F columns on their own (rows of 5 when measured)
    parts = [np.ones(jac.shape[0], bool)]
    if flow_and_force:
        parts.append(np.arange(jac.shape[0]) % 5 >= 3)
    for name in names:
        j = pset.names.index(name)
        e = jnp.zeros_like(s0).at[j].set(h)
        fd = (np.asarray(f(s0 + e)) - np.asarray(f(s0 - e))) / (2 * h)
        if name == "valve.alpha":  # the flow moves with α directly
            assert all(np.max(np.abs(fd[part])) > 1e-2 for part in parts)
        for part in parts:
            assert (np.max(np.abs(jac[part, j] - fd[part]))
                    < 1e-4 * np.max(np.abs(fd[part])) + 1e-6), name


@pytest.mark.expensive
def test_multiple_shooting_fit_agrees_with_single_shooting(record):
    # calibration plus the hidden friction, by single shooting and in four segments:
    # the same estimates within their standard errors (the segment states are four
    # fitted numbers per boundary, so multiple shooting's errors are a little larger)
    out = {}
    for length in (4000, SEGMENT):
        plant = start_plant(RIG, record, length)
        channel, _ = time_series_channel(record, SUBSTEPS, segment_length=length)
        base = baseline_parameters(RIG, plant)
        friction = system_effects(RIG, ["coulomb_friction"])
        pset = ParameterSet.resolve(plant, full_parameters(base, friction))
        model = friction[0].with_values(plant, [10.0])
        r = fit_free(model, pset, np.ones(len(pset), bool), [channel], DEFAULT_FIT)
        assert bool(r.converged)
        out[length] = dict(zip(r.names, zip(np.asarray(r.estimates),
                                            np.asarray(r.standard_errors))))
    assert len(out[SEGMENT]) == len(out[4000]) + 4 * 3  # three boundaries
    for name in ("valve.alpha", "cylinder.beta", "load.b", "coulomb_friction.mu"):
        (v1, e1), (v4, e4) = out[4000][name], out[SEGMENT][name]
        assert abs(v1 - v4) < 2 * max(e1, e4), name
    assert abs(out[SEGMENT]["coulomb_friction.mu"][0] - 200.0) < 4 * out[SEGMENT][
        "coulomb_friction.mu"][1] + 10.0


CASES = [("coulomb_friction", {"mu": 200.0}, ["cylinder_leakage"]),
         ("valve_lap", {"lap": -3e-5}, ["valve_leakage"]),
         ("valve_leakage", {"x0": 2e-5, "k": 0.3}, ["valve_lap"])]


@pytest.mark.expensive
@pytest.mark.parametrize("name, strength, rivals", CASES, ids=[c[0] for c in CASES])
def test_diagnosis_names_the_same_effect_in_segments(name, strength, rivals):
    kind, duration, rate = MULTISINE
    (data,) = generate_seeds(RIG, kind, {name: strength}, [0], duration=duration, rate=rate)
    single = diagnose_time_series(data, RIG, effects=[name] + rivals)
    multi = diagnose_time_series(data, RIG, effects=[name] + rivals, segment_length=SEGMENT)
    assert multi["segments"] == 4 and single["segments"] == 1
    assert multi["effect"] == single["effect"] == name
    assert multi["effects"] == single["effects"]
    for k in strength:
        a = single["parameters"][f"{name}.{k}"]
        b = multi["parameters"][f"{name}.{k}"]
        assert abs(a["value"] - b["value"]) < 2 * max(a["standard_error"],
                                                      b["standard_error"])
