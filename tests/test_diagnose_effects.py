"""Effect library: every effect reduces exactly to the baseline at its off value, and each
augmentation is the stated equation."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hydrajax as hj
from hydrajax.components.valves.lapped_leaky import leakage_opening
from hydrajax.components.valves.servo import _opening
from hydrajax.kernel import SolverSettings
from hydrajax.systems.effect_plant import EffectPlant
from hydrajax.systems.linear import hydraulic_natural_frequency
from hydrajax.workflows.diagnosis import Rig
from hydrajax.workflows.diagnosis.effects import (
    RATE_EFFECTS,
    STATIC_EFFECTS,
    SYSTEM_EFFECTS,
    system_effects,
)
from hydrajax.workflows.diagnosis.generator import (
    SumOfSines,
    excitation,
    generate_seeds,
    hydraulic_frequency,
    truth_plant,
)
from hydrajax.workflows.diagnosis.static import StaticBenchModel
from hydrajax.workflows.diagnosis.time_series import baseline_parameters
from hydrajax.workflows.effect_search import START_MARGIN, chi2_sf, strictly_inside
from hydrajax.workflows.fitting import leakage as lk
from hydrajax.workflows.fitting.bench import BenchCurveData
from hydrajax.workflows.fitting.parameters import ParameterSet

RIG = Rig(PS=1e7, PR=0.0, alpha=2e-5, L=1e-3, A1=5e-4, A2=5e-4, V10=7e-5, V20=7e-5,
          stroke=0.2, beta=1e9, m=20.0, b=2000.0)
CMD = SumOfSines(jnp.array([2e-4, 1e-4]), jnp.array([2.0, 5.0]), jnp.array([0.3, 1.0]))
TS = jnp.linspace(0.0, 0.3, 61)
ST = SolverSettings("tsit5", 1e-8, 1e-10, 50_000)


@pytest.fixture(scope="module")
def baseline_states():
    return np.asarray(hj.simulate(RIG.plant(CMD), TS, ST).states)


def test_library_names_are_the_interface():
    assert set(SYSTEM_EFFECTS) == {"valve_leakage", "valve_lap", "cylinder_leakage",
                                   "coulomb_friction", "spool_dynamics", "entrained_air"}
    assert set(STATIC_EFFECTS) == {"pilot_leakage", "null_bias", "hysteresis"}
    assert set(RATE_EFFECTS) == {"input_lag", "flow_meter_lag", "port_capacitance"}


@pytest.mark.parametrize("name", sorted(SYSTEM_EFFECTS))
def test_off_value_is_the_baseline_exactly(name, baseline_states):
    eff = SYSTEM_EFFECTS[name](RIG)
    on = eff.with_values(RIG.plant(CMD), [p.typical for p in eff.parameters])
    off = eff.switched_off(on)
    y = np.asarray(hj.simulate(off, TS, ST).states)
    np.testing.assert_array_equal(y, baseline_states)
    y_on = np.asarray(hj.simulate(on, TS, ST).states)
    assert np.max(np.abs(y_on[:, 2] - baseline_states[:, 2])) > 1.0  # the effect does something


def test_valve_leakage_is_chapter_4_opening():
    x0, k = 2e-5, 0.3
    z = jnp.linspace(-5e-4, 5e-4, 41)
    # eqs. (4.4)-(4.5): a(z) = x0 + z (z >= 0), x0^2/(x0 - k z) (z < 0)
    np.testing.assert_allclose(z.clip(0) + leakage_opening(z, x0, k), _opening(z, x0, k),
                               rtol=1e-14)
    g = jax.grad(lambda a: jnp.sum(leakage_opening(z, a, k)))(0.0)
    assert np.isfinite(g)


def test_plant_with_every_effect_against_an_independent_right_hand_side():
    """The plant (its valve, chambers and cylinder are the circuit layer's) with
    every system effect on at once at its nominal strength, the spool lag
    integrated as the fifth state, against the plain-numpy right-hand side of
    ``tests/independent_rig.py`` (sharing no code with hydrajax) at random states
    and times: chamber pressures on both sides of the air law's floor, the spool
    on both sides of the overlap."""
    import independent_rig as ir

    r, nominal = ir.RIG, ir.NOMINAL
    f = ir._rhs(r, ir.FRICTION_VELOCITY, nominal,
                lambda t: 0.6 * r["L"] * np.sin(14 * np.pi * t))
    cyl = hj.DoubleActingCylinder(jnp.array([r["A1"], r["A2"]]), jnp.array([r["V10"], r["V20"]]),
                                  r["stroke"], r["beta"],
                                  leakage_coefficient=nominal["cylinder_leakage"]["R_ip"],
                                  coulomb_friction=nominal["coulomb_friction"]["mu"],
                                  friction_velocity=ir.FRICTION_VELOCITY)
    plant = EffectPlant(
        r["alpha"], r["L"], nominal["valve_lap"]["lap"], nominal["valve_leakage"]["x0"],
        nominal["valve_leakage"]["k"], cyl, hj.MassSpringDamper(r["m"], r["b"], r["k"]),
        hj.Supply(r["PS"], r["PR"]), hj.Sine(0.6 * r["L"], 7.0),
        air_content=nominal["entrained_air"]["X_air"], air_pressure_floor=ir.AIR_FLOOR,
        spool_time_constant=nominal["spool_dynamics"]["tau"], spool_lag=True)
    field = jax.jit(lambda t, y: plant.vector_field(t, y))
    scale = np.asarray(plant.state_scale())
    rng = np.random.default_rng(11)
    for i in range(12):
        low = i % 3 == 0  # a chamber below the air floor
        y = np.array([rng.uniform(-0.09, 0.09), rng.uniform(-0.2, 0.2),
                      rng.uniform(2e4, 9e4) if low else rng.uniform(0.5e6, 9.5e6),
                      rng.uniform(0.5e6, 9.5e6), rng.uniform(-1.2, 1.2) * r["L"]])
        t = float(rng.uniform(0.0, 0.3))
        want = np.asarray(f(t, list(y)))
        got = np.asarray(field(t, jnp.asarray(y)))
        np.testing.assert_allclose(got / scale, want / scale, rtol=1e-12,
                                   atol=1e-12 * float(np.max(np.abs(want / scale))))


def test_entrained_air_bulk_modulus():
    eff = SYSTEM_EFFECTS["entrained_air"](RIG)
    X = 2e-3
    plant = eff.with_values(RIG.plant(CMD), [X])
    y = jnp.array([0.001, 0.02, 3e6, 6e6, 0.0])
    base = RIG.plant(CMD).vector_field(0.1, y)
    aug = plant.vector_field(0.1, y)
    beta = RIG.beta
    p = np.array([3e6, 6e6])
    expected = 1.0 / (1.0 / beta + X / p) / beta  # beta_eff/beta
    np.testing.assert_allclose(np.asarray(aug[2:4] / base[2:4]), expected, rtol=1e-12)


def test_spool_lag_state_matches_first_order_expansion_for_small_tau(baseline_states):
    tau = 2e-4
    eff = SYSTEM_EFFECTS["spool_dynamics"](RIG)
    first = eff.with_values(RIG.plant(CMD), [tau])
    lag = eff.refit_variant(first)
    ya = np.asarray(hj.simulate(first, TS, ST).states)
    yb = np.asarray(hj.simulate(lag, TS, ST).states)
    effect = np.max(np.abs(ya[:, 2] - baseline_states[:, 2]))
    diff = np.max(np.abs(ya[10:, 2] - yb[10:, 2]))
    assert effect > 100.0  # Pa, far above the solver error
    assert diff < 0.05 * effect  # O(tau^2) apart, after the lag's start-up transient


def test_lagged_spline_is_the_exact_lag_response():
    # independent: scipy's LSODA on tau x_s' = x(t) - x_s at tight tolerance
    from scipy.integrate import solve_ivp

    t = np.linspace(0.0, 0.2, 41)
    x = 1e-3 * np.sin(2 * np.pi * 7 * t) + 4e-4 * np.cos(2 * np.pi * 23 * t)
    spline = hj.components.inputs.CubicSplineSignal.through(t, x)
    command = jax.jit(lambda s: spline(s))  # one dispatch per LSODA call
    for tau in (2e-5, 1e-3, 2e-2):  # far below, at and above the knot spacing (5 ms)
        lag = hj.components.inputs.LaggedSpline.of(spline, tau)
        sol = solve_ivp(lambda s, y: (float(command(s)) - y) / tau, (0.0, 0.25), [x[0]],
                        method="LSODA", rtol=1e-12, atol=1e-16, dense_output=True)
        tt = np.linspace(0.0, 0.25, 307)  # past the last knot too
        got = np.asarray(jax.vmap(lag)(jnp.asarray(tt)))
        np.testing.assert_allclose(got, sol.sol(tt)[0], rtol=0, atol=1e-10 * np.max(np.abs(x)))
    g = jax.grad(lambda tau: hj.components.inputs.LaggedSpline.of(spline, tau)(0.1))(1e-3)
    fd = (float(hj.components.inputs.LaggedSpline.of(spline, 1e-3 + 1e-7)(0.1))
          - float(hj.components.inputs.LaggedSpline.of(spline, 1e-3 - 1e-7)(0.1))) / 2e-7
    assert float(g) == pytest.approx(fd, rel=1e-6)


class _NotASpline(hj.components.inputs.AbstractSignal):
    spline: hj.components.inputs.CubicSplineSignal

    def __call__(self, t):
        return self.spline(t)


def test_spool_lag_on_a_spline_is_the_integrated_lag_state():
    # the exact response (spline command) against the fifth state integrated by the
    # adaptive solver (the same command hidden behind another signal type)
    t = np.linspace(0.0, 0.3, 61)
    spline = hj.components.inputs.CubicSplineSignal.through(t, np.asarray(jax.vmap(CMD)(t)))
    eff = SYSTEM_EFFECTS["spool_dynamics"](RIG)
    exact = eff.refit_variant(eff.with_values(RIG.plant(spline), [5e-3]))
    state = eff.refit_variant(eff.with_values(RIG.plant(_NotASpline(spline)), [5e-3]))
    assert exact.prepared().spool_motion is not None and state.prepared().spool_motion is None
    ya = np.asarray(hj.simulate(exact, TS, ST).states)
    yb = np.asarray(hj.simulate(state, TS, ST).states)
    np.testing.assert_allclose(ya[:, 0], yb[:, 0], rtol=0, atol=1e-9)  # m
    np.testing.assert_allclose(ya[:, 2:4], yb[:, 2:4], rtol=0, atol=1.0)  # Pa


def test_the_lags_refit_form_has_the_baseline_plants_structure():
    # spool_lag is an input, not part of a compiled program's structure: the lag's
    # refit shares the calibration's programs (equinox's filter_jit keys on this)
    t = np.linspace(0.0, 0.3, 61)
    spline = hj.components.inputs.CubicSplineSignal.through(t, np.asarray(jax.vmap(CMD)(t)))
    eff = SYSTEM_EFFECTS["spool_dynamics"](RIG)
    base = eff.with_values(RIG.plant(spline), [5e-3])
    lag = eff.refit_variant(base)
    assert bool(lag.spool_lag) and not bool(base.spool_lag)
    for a, b in ((base, lag), (base.prepared(), lag.prepared())):
        da, sa = eqx.partition(a, eqx.is_array)
        db, sb = eqx.partition(b, eqx.is_array)
        assert jax.tree_util.tree_structure(da) == jax.tree_util.tree_structure(db)
        assert jax.tree_util.tree_structure(sa) == jax.tree_util.tree_structure(sb)


def test_truth_plant_refuses_unknown_names():
    with pytest.raises(hj.ParameterError, match="hidden effect 'friction'"):
        truth_plant(RIG, CMD, {"friction": {"mu": 1.0}})
    with pytest.raises(hj.ParameterError, match="unknown parameter 'mux'"):
        truth_plant(RIG, CMD, {"coulomb_friction": {"mux": 1.0}})


def test_static_effects_off_and_on():
    base = lk.symmetric_model(lk.LeakageParameters(3.4e-6, 5e-4, 0.6))
    x = np.concatenate([np.linspace(-0.02, 0.02, 50), np.linspace(0.02, -0.02, 50)])
    sup = hj.Supply(2e7, 0.0)
    m0 = StaticBenchModel(base)
    c = BenchCurveData("pressure_gain", x, np.zeros_like(x), 1.0, 2e7)
    np.testing.assert_array_equal(np.asarray(c.channel(1.0).predict(m0)),
                                  np.asarray(base.load_pressure(x, sup)))
    h, b, q = 1e-4, 3e-5, 1e-6
    m = StaticBenchModel(base, b, h, q)
    d = c.direction
    np.testing.assert_allclose(np.asarray(m.load_pressure(x, d, sup)),
                               np.asarray(base.load_pressure(x - b - h * d, sup)), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(m.internal_leakage(x, d, sup)),
                               np.asarray(base.internal_leakage(x - b - h * d, sup)) + q,
                               rtol=1e-14)
    assert set(np.unique(d[1:-1])) == {-1.0, 1.0}


def test_every_effect_declares_bounds_around_its_off_value():
    for eff in system_effects(RIG):
        for p in eff.parameters:
            lo = -np.inf if p.lower is None else p.lower
            hi = np.inf if p.upper is None else p.upper
            assert lo <= p.off <= hi and p.typical > 0 and p.unit


def test_chi2_tail_matches_scipy():
    from scipy import stats

    for x, q in [(3.84, 1), (10.8, 1), (5.99, 2), (30.0, 3), (0.0, 1)]:
        assert chi2_sf(x, q) == pytest.approx(stats.chi2.sf(x, q), rel=1e-10, abs=1e-300)


def test_refit_start_from_one_step_estimate():
    # A one-step estimate outside the bounds (a negative spool time constant, as the
    # linearisation around a baseline that absorbed the lag gives: -12 ms for a true
    # 5 ms on the multisine record) starts the refit from the parameter's start value,
    # not from the bound where the lag state is stiff.
    tau = SYSTEM_EFFECTS["spool_dynamics"](RIG).parameters[0]
    assert tau.lower == 0.0 and tau.start == 1e-3
    assert tau.refit_start(-0.012) == tau.start
    assert tau.refit_start(float("nan")) == tau.start
    assert tau.refit_start(None) == tau.start
    assert tau.refit_start(4e-3) == 4e-3
    lap = SYSTEM_EFFECTS["valve_lap"](RIG).parameters[0]
    assert lap.refit_start(-2e-5) == -2e-5  # inside ±L/2: kept (overlap is negative)


def test_resonance_excitation_sits_below_the_hydraulic_frequency():
    # eq. (3.9) for the symmetric rig at mid-stroke: w_h = 2A sqrt(beta/(m V_t))
    wh = float(hydraulic_natural_frequency(RIG.A1, RIG.beta, RIG.m, RIG.V10 + RIG.V20))
    assert hydraulic_frequency(RIG) == pytest.approx(wh / (2 * np.pi), rel=1e-12)
    sig = excitation("resonance", RIG, 0.5, np.random.default_rng(0))
    np.testing.assert_allclose(np.asarray(sig.frequencies)[-2:],
                               np.array([0.65, 0.87]) * wh / (2 * np.pi), rtol=1e-12)


def test_generate_seeds_share_the_excitation_and_differ_in_noise():
    fast = SolverSettings("tsit5", 1e-6, 1e-8, 50_000)
    a, b = generate_seeds(RIG, "multisine", {}, [0, 1], duration=0.2, rate=250.0,
                          settings=fast)
    np.testing.assert_array_equal(a.xv, b.xv)  # one excitation (phase seed 0)
    dp = (a.P1 - b.P1) / np.sqrt(2)  # the difference of two noise draws
    assert np.std(dp) == pytest.approx(2e4, rel=0.25)  # sigma_P = 20 kPa, 50 rows
    with pytest.raises(hj.ParameterError, match="expected one of"):
        generate_seeds(RIG, "sweep", {}, [0], duration=0.2, rate=250.0, settings=fast)


def test_refit_starts_strictly_inside_the_bounds():
    # a calibrated value on its bound (load.b driven to its lower bound b/10 when the
    # baseline mimics an overlap) must not stop the refit: the start moves inside
    plant = RIG.plant(CMD)
    pset = ParameterSet.resolve(plant, baseline_parameters(RIG, plant))
    theta = pset.read(plant)
    j = pset.names.index("load.b")
    theta[j] = pset.parameters[j].lower  # 200 N s/m
    with pytest.raises(hj.ParameterError, match="load.b"):
        pset.check_inside(theta)
    inside = strictly_inside(pset, theta)
    pset.check_inside(inside)
    assert inside[j] == pytest.approx(200.0 + START_MARGIN * 2000.0, rel=1e-12)
    np.testing.assert_array_equal(np.delete(inside, j), np.delete(theta, j))
