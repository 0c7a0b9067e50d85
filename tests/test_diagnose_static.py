"""Diagnosis of static bench curves with hidden effects (Chapter 4 leakage model baseline).

Strengths (stated): hysteresis h = 0.2 mA (real bench: 0.42 mA), null bias 0.1 mA,
pilot leakage 2e-6 m^3/s (0.032 GPM; real bench floor ≈ 0.17 GPM); noise 0.005 GPM,
30 psi, 0.02 GPM; 200 rows per curve swept up then down over ±25 mA."""

import numpy as np
import pytest

from hydrajax.workflows.effect_search import full_parameters, score_tests
from hydrajax.workflows.diagnosis.generator import generate_bench_curves
from hydrajax.workflows.diagnosis.static import (
    DEFAULT_STATIC_FIT,
    StaticBenchModel,
    diagnose_static,
    static_effects,
)
from hydrajax.workflows.fitting import fit
from hydrajax.workflows.fitting import leakage as lk
from hydrajax.workflows.fitting.parameters import ParameterSet

START = (3.4e-6, 5e-4, 0.6)
CASES = {
    "none": {},
    "hysteresis": {"hysteresis": {"h": 2e-4}},
    "null_bias": {"null_bias": {"x_b": 1e-4}},
    "pilot_leakage": {"pilot_leakage": {"Q_p": 2e-6}},
}
# seed 1 runs with `pytest -m expensive` (CI time); seed 0 always
SEEDS = (0, pytest.param(1, marks=pytest.mark.expensive))


def _run(hidden, seed, **kw):
    return diagnose_static(generate_bench_curves(hidden, seed=seed, points=200), 0.025,
                           start=START, **kw)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("case", sorted(CASES))
def test_hidden_static_effect_is_named(case, seed):
    rep = _run(CASES[case], seed)
    assert rep["effect"] == case
    assert rep["effects"] == ([] if case == "none" else [case])
    assert rep["gap_after"] < 1.3  # noise floor is 1
    if case != "none":
        assert rep["gap_before"] > 1.3
        (name, (key, true)), = [(k, *v.items()) for k, v in CASES[case].items()]
        est = rep["parameters"][f"{case}.{key}"]
        assert abs(est["value"] - true) < 5 * est["standard_error"] + 0.03 * abs(true)


def test_two_hidden_static_effects_are_both_found():
    rep = _run({"hysteresis": {"h": 2e-4}, "pilot_leakage": {"Q_p": 2e-6}}, 3)
    assert rep["effect"] == "hysteresis"
    assert set(rep["effects"]) == {"hysteresis", "pilot_leakage"}
    assert rep["gap_after"] < 1.3


def test_weak_effect_cannot_tell_or_none():
    # a 2 nA null bias is far below what 200 noisy rows resolve: never claimed as found
    rep = _run({"null_bias": {"x_b": 2e-6}}, 0)
    assert rep["effect"] in ("none", "cannot tell")
    assert rep["effects"] == []


def test_score_statistic_against_finite_differences():
    curves = generate_bench_curves({"pilot_leakage": {"Q_p": 1e-6}}, seed=2, points=200)
    model = StaticBenchModel(lk.symmetric_model(lk.LeakageParameters(*START)))
    chans = [c.channel(1.0) for c in curves.values()]
    params = lk.symmetric_parameters(prefix="test.valve.")
    base = fit(model, params, chans, DEFAULT_STATIC_FIT)
    effs = static_effects(curves, 0.025, ["pilot_leakage"])
    n = sum(c.x.size for c in curves.values())

    full = ParameterSet.resolve(base.model, full_parameters(params, effs))
    (s,) = score_tests(base.model, full, np.arange(len(full)) < len(params), effs, chans, n)

    # independent: central differences of the residual vector, then g^T I^-1 g
    pset = ParameterSet.resolve(base.model, params)
    th = pset.read(base.model)

    def res(theta, qp):
        m = pset.insert(base.model, np.asarray(theta))
        m = StaticBenchModel(m.test, 0.0, 0.0, qp)
        return np.concatenate([np.asarray(c.residuals(m)) for c in chans])

    r0 = res(th, 0.0)
    jb = np.stack([(res(th * np.exp(h * e), 0.0) - res(th * np.exp(-h * e), 0.0)) / (2 * h)
                   for e, h in zip(np.eye(3), (1e-6,) * 3)], axis=1)
    je = (res(th, 1e-9) - res(th, -1e-9)) / 2e-9
    proj = je - jb @ np.linalg.lstsq(jb, je, rcond=None)[0]
    lm = (proj @ r0) ** 2 / (proj @ proj)
    assert s["score"] == pytest.approx(lm, rel=1e-4)
    assert s["p_value"] < 1e-3
