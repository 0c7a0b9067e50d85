"""The effect-search engine on a model linear in its parameters, where every answer is known.

For y = b0 + b1 x + Σ e_k f_k(x) one Gauss–Newton step is the exact least-squares
solution, so the score statistic of an effect must equal the exact fall of the
residual sum of squares when it is added and everything refitted, its one-step
estimate the least-squares coefficient, and the BIC changes follow by hand from
numpy least squares on the training rows."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import optimize, stats

from hydrajax._checks import ParameterError
from hydrajax.workflows.effect_search import (
    Effect,
    EffectParameter,
    SearchOptions,
    at_noise_floor,
    bic,
    evaluate,
    full_parameters,
    huber_channels,
    noise_floor_chi2,
    refit_each,
    score_tests,
    search,
)
from hydrajax.workflows.effect_search import score as score_module
from hydrajax.workflows.fitting import Channel, FitParameter, FitSettings, ParameterSet, fit

N = 200
SIGMA = 0.1
FIT = FitSettings(rtol=1e-12, atol=1e-14, max_steps=200, covariance="sigma")
X = np.linspace(-1.0, 1.0, N)
HELD = np.arange(N) % 4 == 3  # every 4th row held out (weight 0)
REGRESSORS = {"bump": np.exp(-(X / 0.3) ** 2), "step": np.tanh(X / 0.1),
              "anti": -np.tanh(X / 0.1), "sq": X**2, "cube": X**3}
COLUMNS = ["b0", "b1", *REGRESSORS]  # coefficient k multiplies DESIGN[:, k]
DESIGN = np.stack([np.ones(N), X, *REGRESSORS.values()], axis=1)


class Linear(eqx.Module):
    """y = DESIGN @ coef: a constant, a slope and one coefficient per regressor."""

    coef: jax.Array = eqx.field(default_factory=lambda: jnp.zeros(len(COLUMNS)))


def _predict(model, design):
    return design @ model.coef


def _path(name):
    return f"coef[{COLUMNS.index(name)}]"


BASE = [FitParameter(n, _path(n), unit="1", typical=1.0) for n in ("b0", "b1")]


def _effect(name, lower=-10.0, upper=10.0):
    return Effect(name, f"adds {name}(x)",
                  (EffectParameter("e", _path(name), 0.0, lower, upper, 1.0, "1", 0.1),))


BUMP, STEP = _effect("bump"), _effect("step")
#: a one-sided effect: off at its lower bound 0
STEP_UP = _effect("step", lower=0.0)
#: a two-parameter effect (q = 2)
POLY = Effect("poly", "adds sq x² + cube x³",
              (EffectParameter("sq", _path("sq"), 0.0, -10.0, 10.0, 1.0, "1", 0.1),
               EffectParameter("cube", _path("cube"), 0.0, -10.0, 10.0, 1.0, "1", 0.1)))


def _data(truth, seed, held_truth=None):
    y = 1.0 + 2.0 * X + sum(v * REGRESSORS[k] for k, v in truth.items())
    if held_truth is not None:
        y_held = 1.0 + 2.0 * X + sum(v * REGRESSORS[k] for k, v in held_truth.items())
        y = np.where(HELD, y_held, y)
    return y + SIGMA * np.random.default_rng(seed).normal(size=N)


def _channel(y):
    return Channel("y", _predict, jnp.asarray(DESIGN), y, SIGMA, (~HELD).astype(float))


def _rss(y, columns):
    """Exact least-squares residual sum of squares on the training rows, and coefficients."""
    a = DESIGN[:, [COLUMNS.index(c) for c in ["b0", "b1", *columns]]][~HELD]
    coef = np.linalg.lstsq(a, y[~HELD], rcond=None)[0]
    res = y[~HELD] - a @ coef
    return float(res @ res), coef


def _baseline(y, library):
    ch = _channel(y)
    pset = ParameterSet.resolve(Linear(), full_parameters(BASE, library))
    base = fit(Linear(), BASE, [ch], FIT)
    return base.model, pset, ch


@pytest.mark.parametrize("jacobian", ["differentiated", "from_the_fit"])
def test_score_is_the_exact_rss_fall_and_one_step_the_least_squares_coefficient(
        jacobian, monkeypatch):
    # "from_the_fit": the baseline fitted over the whole set with the effects held
    # off, whose set_jacobian (the held columns included) the test reads (and
    # nothing is differentiated again)
    y = _data({"bump": 0.08}, seed=1)
    model, pset, ch = _baseline(y, [BUMP, STEP, POLY])
    free = np.arange(len(pset)) < 2
    n_train = int(np.sum(~HELD))
    given = None
    if jacobian == "from_the_fit":
        given = fit(Linear(), pset, [ch], FIT, free=free)
        model = given.model
        assert given.set_jacobian.shape == (N, len(pset))
        monkeypatch.setattr(score_module, "_jacobian", None)
    rows = {s["effect"]: s for s in score_tests(model, pset, free, [BUMP, STEP, POLY], [ch],
                                                n_train, fit=given)}
    rss_b, _ = _rss(y, [])
    s2 = rss_b / SIGMA**2 / (n_train - 2)  # the baseline's reduced chi2
    for name, cols in (("bump", ["bump"]), ("step", ["step"]), ("poly", ["sq", "cube"])):
        rss_e, coef = _rss(y, cols)
        row = rows[name]
        assert row["dof"] == len(cols)
        assert row["score"] == pytest.approx((rss_b - rss_e) / SIGMA**2, rel=1e-8)
        assert row["score_scaled"] == pytest.approx(row["score"] / s2, rel=1e-8)
        assert row["p_value"] == pytest.approx(stats.chi2.sf(row["score_scaled"], len(cols)),
                                               rel=1e-8)
        np.testing.assert_allclose(row["one_step"], coef[2:], rtol=1e-8, atol=1e-12)
    assert rows["bump"]["p_value"] < 1e-3  # 0.8 σ bump over 150 rows


def test_score_away_from_the_baseline_optimum_is_still_the_rss_fall():
    # from an uncalibrated baseline (b0 = b1 = 0) one Gauss-Newton step in (b, e) and
    # one in b alone both land on the least-squares solutions: the projection form
    # still gives the exact fall, where (J_e^T r)^2 / I_ee.b would not (J_b^T r != 0)
    y = _data({"bump": 0.08}, seed=1)
    ch = _channel(y)
    pset = ParameterSet.resolve(Linear(), full_parameters(BASE, [BUMP]))
    n_train = int(np.sum(~HELD))
    (row,) = score_tests(Linear(), pset, np.arange(len(pset)) < 2, [BUMP], [ch], n_train)
    rss_b, _ = _rss(y, [])
    rss_e, coef = _rss(y, ["bump"])
    assert row["score"] == pytest.approx((rss_b - rss_e) / SIGMA**2, rel=1e-8)
    np.testing.assert_allclose(row["one_step"], coef[2:], rtol=1e-8)


def test_one_sided_effect_scores_zero_from_the_wrong_side():
    y = _data({"step": -0.3}, seed=2)  # a negative step; STEP_UP allows only >= 0
    model, pset, ch = _baseline(y, [STEP_UP])
    free = np.arange(len(pset)) < 2
    n_train = int(np.sum(~HELD))
    (two,) = score_tests(model, pset, free, [STEP_UP], [ch], n_train)
    (one,) = score_tests(model, pset, free, [STEP_UP], [ch], n_train, one_sided=True)
    rss_b, _ = _rss(y, [])
    rss_e, coef = _rss(y, ["step"])
    assert coef[2] < 0 and two["one_step"][0] < 0
    assert two["score"] == pytest.approx((rss_b - rss_e) / SIGMA**2, rel=1e-8)
    assert two["p_value"] < 1e-3
    assert one["score"] == 0.0 and one["score_scaled"] == 0.0 and one["p_value"] == 1.0
    # from the right side the one-sided statistic is the two-sided one
    y = _data({"step": 0.3}, seed=2)
    model, pset, ch = _baseline(y, [STEP_UP])
    (two,) = score_tests(model, pset, free, [STEP_UP], [ch], n_train)
    (one,) = score_tests(model, pset, free, [STEP_UP], [ch], n_train, one_sided=True)
    assert one["score"] == two["score"] > 0


def test_bic_known_and_estimated_noise_by_hand():
    assert bic(100.0, 3, 50) == pytest.approx(100.0 + 3 * 3.912023005428146, rel=1e-15)
    assert bic(100.0, 3, 50, noise="estimated") == pytest.approx(
        50 * 0.6931471805599453 + 3 * 3.912023005428146, rel=1e-15)
    with pytest.raises(ValueError, match="noise='sigma'"):
        bic(1.0, 1, 10, noise="sigma")


def test_search_adds_the_hidden_effect_with_the_bic_change_by_hand():
    y = _data({"bump": 0.5}, seed=3)
    model, pset, ch = _baseline(y, [BUMP, STEP])
    n_train = int(np.sum(~HELD))
    found = search(model, pset, np.arange(len(pset)) < 2, [STEP, BUMP], [ch], [HELD], n_train,
                   refit_each([ch], FIT), SearchOptions(noise="known", bic_threshold=10.0))
    assert found.added == ["bump"]
    first = found.rounds[0]
    assert first.significant[0] == "bump"
    assert list(first.refits) == first.significant[:2]  # refit_top = 2, score order
    rss_b, _ = _rss(y, [])
    rss_e, coef = _rss(y, ["bump"])
    expected = (rss_e - rss_b) / SIGMA**2 + math.log(n_train)  # one parameter more
    assert first.refits["bump"].delta_bic == pytest.approx(expected, rel=1e-7)
    assert first.refits["bump"].delta_chi2_heldout < 0
    assert float(found.model.coef[COLUMNS.index("bump")]) == pytest.approx(coef[2], rel=1e-7)
    assert found.free.tolist() == [True, True, True, False]
    # the next round tests only the step, which explains nothing: no second effect
    assert [s["effect"] for s in found.rounds[1].scores] == ["step"]
    assert found.rounds[-1].added is None


def test_estimated_noise_refit_all_and_threshold():
    y = _data({"bump": 0.03}, seed=4)
    model, pset, ch = _baseline(y, [BUMP, STEP])
    n_train = int(np.sum(~HELD))
    opts = SearchOptions(noise="estimated", bic_threshold=2.0, refit="all", max_effects=1)
    found = search(model, pset, np.arange(len(pset)) < 2, [BUMP, STEP], [ch], [HELD], n_train,
                   refit_each([ch], FIT), opts)
    (rnd,) = found.rounds
    assert set(rnd.refits) == {"bump", "step"}  # every candidate, significant or not
    rss_b, _ = _rss(y, [])
    for name in ("bump", "step"):
        rss_e, _ = _rss(y, [name])
        expected = n_train * math.log(rss_e / rss_b) + math.log(n_train)
        assert rnd.refits[name].delta_bic == pytest.approx(expected, rel=1e-6, abs=1e-8)
    # the rule by hand: the lowest BIC below -2 whose held-out chi2 falls
    ok = sorted((c for c in rnd.refits.values()
                 if c.delta_bic < -2.0 and c.delta_chi2_heldout < 0), key=lambda c: c.delta_bic)
    assert rnd.added == (ok[0].effect.name if ok else None)
    assert found.added == ([rnd.added] if rnd.added else [])


def test_held_out_rows_veto_a_refit_that_only_fits_the_training_rows():
    # the bump is +3 on the training rows and -3 on the held-out ones
    y = _data({"bump": 3.0}, seed=5, held_truth={"bump": -3.0})
    model, pset, ch = _baseline(y, [BUMP])
    n_train = int(np.sum(~HELD))
    found = search(model, pset, np.arange(len(pset)) < 2, [BUMP], [ch], [HELD], n_train,
                   refit_each([ch], FIT), SearchOptions())
    (rnd,) = found.rounds
    c = rnd.refits["bump"]
    assert c.delta_bic < -1000 and c.delta_chi2_heldout > 0
    assert rnd.added is None and found.added == [] and found.fit is None
    before, after = evaluate(model, [ch], [HELD]), evaluate(c.model, [ch], [HELD])
    assert after.chi2_train < before.chi2_train and after.chi2_heldout > before.chi2_heldout
    assert before.n_train == n_train and before.n_heldout == int(np.sum(HELD))


def test_two_candidates_explaining_the_same_thing_are_alternatives():
    # the step and its mirror image (−step, fitted with the opposite sign) explain the
    # data equally: the one added has the other as its alternative
    anti = _effect("anti")
    y = _data({"step": 0.5}, seed=6)
    model, pset, ch = _baseline(y, [STEP, anti])
    n_train = int(np.sum(~HELD))
    found = search(model, pset, np.arange(len(pset)) < 2, [STEP, anti], [ch], [HELD], n_train,
                   refit_each([ch], FIT), SearchOptions(max_effects=1))
    (rnd,) = found.rounds
    assert set(rnd.refits) == {"step", "anti"}
    assert rnd.refits["step"].delta_bic == pytest.approx(rnd.refits["anti"].delta_bic,
                                                         rel=1e-6)
    step, anti = COLUMNS.index("step"), COLUMNS.index("anti")
    assert float(rnd.refits["anti"].model.coef[anti]) == pytest.approx(
        -float(rnd.refits["step"].model.coef[step]), rel=1e-6)
    assert rnd.added in ("step", "anti")
    assert rnd.alternatives == [({"step", "anti"} - {rnd.added}).pop()]


@pytest.mark.parametrize("kw,match", [
    ({"noise": "sigma"}, r"SearchOptions\(noise='sigma'\)"),
    ({"refit": "top"}, r"SearchOptions\(refit='top'\)"),
    ({"bic_threshold": 0.0}, r"bic_threshold=0.0\): must be > 0"),
    ({"refit_top": 0}, r"refit_top=0"),
    ({"score_level": 1.5}, r"score_level=1.5"),
    ({"max_effects": -1}, r"max_effects=-1"),
    ({"noise_floor_z": 0.0}, r"noise_floor_z=0.0\): must be > 0"),
    ({"noise_floor_z": 3.0, "noise": "estimated"}, r"noise_floor_z=3.0\) needs noise='known'"),
    ({"refit_rest": True}, r"refit_rest=True\) needs noise_floor_z"),
])
def test_options_are_checked(kw, match):
    with pytest.raises(ParameterError, match=match):
        SearchOptions(**kw)


def test_noise_floor_bound_is_the_chi2_quantile():
    # the chi-square quantile at Phi(z) against scipy's, to a small share of the
    # spread sqrt(2n) (the normal approximation n + 3 sqrt(2n) is 0.15 spread low at
    # n = 600)
    for n in (100, 600, 3600, 12000):
        exact = stats.chi2.ppf(stats.norm.cdf(3.0), n)
        assert abs(noise_floor_chi2(n, 3.0) - exact) < 0.01 * math.sqrt(2 * n)
    # and under noise alone about Phi(3) of the held-out chi2 fall below it
    rng = np.random.default_rng(0)
    chi2 = np.sum(rng.normal(size=(4000, 600)) ** 2, axis=1)
    assert np.mean(chi2 <= noise_floor_chi2(600, 3.0)) == pytest.approx(
        stats.norm.cdf(3.0), abs=0.004)


def test_search_refits_nothing_at_the_noise_floor():
    # a weak bump: its score test is significant on the training rows, but the
    # held-out residuals of the baseline are consistent with the noise alone
    y = _data({"bump": 0.08}, seed=1)
    model, pset, ch = _baseline(y, [BUMP])
    n_train = int(np.sum(~HELD))
    free = np.arange(len(pset)) < 2
    opts = SearchOptions(noise_floor_z=3.0)
    found = search(model, pset, free, [BUMP], [ch], [HELD], n_train, refit_each([ch], FIT), opts)
    (rnd,) = found.rounds
    # the bound by hand: the baseline's held-out chi2 from numpy least squares
    _, coef = _rss(y, [])
    z = (y - DESIGN[:, :2] @ coef) / SIGMA
    n_held = int(np.sum(HELD))
    assert float(np.sum(z[HELD] ** 2)) <= stats.chi2.ppf(stats.norm.cdf(3.0), n_held)
    assert rnd.significant == ["bump"] and rnd.at_noise_floor
    assert rnd.refits == {} and found.added == []
    # without the floor the same data get the bump refitted
    (plain,) = search(model, pset, free, [BUMP], [ch], [HELD], n_train,
                      refit_each([ch], FIT), SearchOptions()).rounds
    assert not plain.at_noise_floor and "bump" in plain.refits


def test_search_stops_once_the_model_reaches_the_noise_floor():
    y = _data({"bump": 0.5}, seed=3)
    model, pset, ch = _baseline(y, [BUMP, STEP])
    n_train = int(np.sum(~HELD))
    found = search(model, pset, np.arange(len(pset)) < 2, [STEP, BUMP], [ch], [HELD], n_train,
                   refit_each([ch], FIT), SearchOptions(noise_floor_z=3.0))
    assert found.added == ["bump"]
    first, second = found.rounds
    assert not first.at_noise_floor and not at_noise_floor(first.before, 3.0)
    assert second.at_noise_floor and second.refits == {}
    assert at_noise_floor(evaluate(found.model, [ch], [HELD]), 3.0)


def test_the_rest_is_refitted_when_no_refit_reaches_the_noise_floor():
    # bump and step both hidden: refitting only the top-scored candidate leaves the
    # other's signature, above the floor, so the rest is refitted in the same round
    y = _data({"bump": 0.5, "step": 0.5}, seed=7)
    model, pset, ch = _baseline(y, [BUMP, STEP, POLY])
    n_train = int(np.sum(~HELD))
    free = np.arange(len(pset)) < 2
    opts = SearchOptions(refit_top=1, noise_floor_z=3.0, refit_rest=True, max_effects=1)
    (rnd,) = search(model, pset, free, [BUMP, STEP, POLY], [ch], [HELD], n_train,
                    refit_each([ch], FIT), opts).rounds
    assert rnd.refitted_rest
    assert set(rnd.refits) == {"bump", "step", "poly"}
    assert not any(at_noise_floor(c.evaluation, 3.0) for c in rnd.refits.values())
    # without it only the top-scored one is refitted
    (plain,) = search(model, pset, free, [BUMP, STEP, POLY], [ch], [HELD], n_train,
                      refit_each([ch], FIT), SearchOptions(refit_top=1, noise_floor_z=3.0,
                                                           max_effects=1)).rounds
    assert list(plain.refits) == [plain.significant[0]] and not plain.refitted_rest
    # each refit's BIC change is the exact least-squares one
    rss_b, _ = _rss(y, [])
    for name in ("bump", "step"):
        rss_e, _ = _rss(y, [name])
        expected = (rss_e - rss_b) / SIGMA**2 + math.log(n_train)
        assert rnd.refits[name].delta_bic == pytest.approx(expected, rel=1e-6)


def test_huber_weights_converge_to_the_huber_estimate_of_scipy():
    # three gross outliers among the training rows and one among the held-out ones
    y = _data({}, seed=8)
    bad = [10, 50, 120, 3]  # row 3 is held out
    y[bad] += np.array([3.0, -4.0, 5.0, 6.0])
    ch = _channel(y)
    model = fit(Linear(), BASE, [ch], FIT).model
    for _ in range(30):  # iteratively reweighted least squares
        chs, w = huber_channels(model, [ch], [HELD], 3.0)
        model = fit(model, BASE, chs, FIT).model
    # the weights by hand: w = min(1, c s/|z|), s = 1.4826 median |z| over every row
    z = (DESIGN[:, :2] @ np.asarray(model.coef[:2]) - y) / SIGMA
    s = 1.4826 * np.median(np.abs(z))
    assert w.scale["y"] == pytest.approx(s, rel=1e-3)
    np.testing.assert_allclose(w.weights[0], np.minimum(1, 3.0 * w.scale["y"] / np.abs(z)),
                               rtol=1e-5)
    # the outliers (the held-out one too) and at most a Gaussian sample or two beyond 3 s
    assert set(bad) <= set(w.rows["y"]) and len(w.rows["y"]) <= len(bad) + 2
    np.testing.assert_allclose(np.asarray(chs[0].sigma), SIGMA / np.sqrt(w.weights[0]))
    # the fixed point is Huber's M-estimate at that scale: scipy's robust least squares
    a = DESIGN[~HELD, :2]
    ref = optimize.least_squares(lambda b: (a @ b - y[~HELD]) / SIGMA, np.zeros(2),
                                 loss="huber", f_scale=3.0 * w.scale["y"], xtol=1e-14,
                                 ftol=1e-14, gtol=1e-14)
    np.testing.assert_allclose(np.asarray(model.coef[:2]), ref.x, rtol=1e-6)
    plain = np.linalg.lstsq(a, y[~HELD], rcond=None)[0]
    assert np.max(np.abs(plain - ref.x)) > 10 * np.max(np.abs(np.asarray(model.coef[:2]) - ref.x))


# ------------------------------------------------------------ refit starts
# y = b0 + sin(ω x) on x in [-1, 1], ω = 12: the misfit in ω is not convex (it
# oscillates), so a local refit from ω = 1 stops in a wrong minimum; among the
# further starts 3, 10, 30 the misfit at 10 is lowest (∫ sin 12x sin 10x dx = 0.46
# over the range, against 0.002 at 3 and −0.02 at 30), and the fit from there
# reaches ω = 12 (its error at the range's ends, 2 rad, is inside the basin).


class Sine(eqx.Module):
    b0: jax.Array = eqx.field(default_factory=lambda: jnp.zeros(()))
    omega: jax.Array = eqx.field(default_factory=lambda: jnp.zeros(()))


def _sine(model, x):
    return model.b0 + jnp.sin(model.omega * x)


def _frequency(starts=()):
    return Effect("frequency", "adds sin(omega x)",
                  (EffectParameter("omega", "omega", 0.0, 0.0, 50.0, 1.0, "rad", 1.0,
                                   starts=starts),))


@pytest.mark.parametrize("starts", [(), (3.0, 10.0, 30.0)], ids=["start_only", "starts"])
def test_a_refit_starts_where_the_misfit_is_lowest(starts):
    from hydrajax.workflows.effect_search import refit_with

    rng = np.random.default_rng(0)
    y = 1.0 + np.sin(12.0 * X) + rng.normal(0, SIGMA, N)
    ch = Channel("y", _sine, jnp.asarray(X), jnp.asarray(y), SIGMA, 1.0, "1")
    effect = _frequency(starts)
    base = [FitParameter("b0", "b0", unit="1", typical=1.0)]
    model = Sine(jnp.asarray(1.0), jnp.asarray(0.0))
    pset = ParameterSet.resolve(model, full_parameters(base, [effect]))
    free = np.array([True, False])
    r = refit_with(model, pset, free, effect, [ch], FIT)
    omega = float(np.asarray(r.estimates)[list(r.names).index("frequency.omega")])
    if starts:
        se = float(np.asarray(r.standard_errors)[list(r.names).index("frequency.omega")])
        assert abs(omega - 12.0) < 4 * se and se < 0.05
        assert float(r.reduced_chi2) < 1.3
    else:  # the local fit from ω = 1 alone does not get there
        assert abs(omega - 12.0) > 1.0 and float(r.reduced_chi2) > 10
