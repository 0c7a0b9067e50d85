"""Simulation kernel: reference solver agreement, vmap independence, statuses,
gradients, and the incompressible reduced system."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate

import hydrajax as hj
from hydrajax import ParameterError, SolverSettings
from hydrajax.kernel import ToleranceWarning, simulate_batch

from nominal import AREA, L, RIP, SUPPLY, TIGHT, full_system, simplified_system

F = 60.0
TS = jnp.linspace(0.0, 3 / F, 61)


def test_agrees_with_scipy_radau():
    system = full_system(F, lap=-0.1 * L)
    res = hj.simulate(system, TS, TIGHT)
    assert res.status == hj.Status.SUCCESS
    field = jax.jit(lambda t, y: system.vector_field(t, y))
    scale = np.asarray(system.state_scale())
    ref = scipy.integrate.solve_ivp(
        lambda t, z: np.asarray(field(t, jnp.asarray(z * scale))) / scale,
        (0.0, float(TS[-1])), np.asarray(system.initial_state()) / scale, method="Radau",
        t_eval=np.asarray(TS), rtol=1e-11, atol=1e-13)
    assert ref.success
    np.testing.assert_allclose(np.asarray(res.states) / scale, ref.y.T, rtol=0, atol=2e-6)


def test_vmap_lanes_are_independent():
    ts = jnp.linspace(0.0, 0.2, 41)
    good = [full_system(f) for f in (40.0, 30.0, 80.0)]
    failing = [good[0], full_system(2.0), good[2]]  # the 2 Hz lane runs out of stroke
    batch_good = simulate_batch(hj.stack(good), ts, TIGHT)
    batch_failing = simulate_batch(hj.stack(failing), ts, TIGHT)
    assert [int(s) for s in batch_good.status] == [0, 0, 0]
    assert [int(s) for s in batch_failing.status] == [0, hj.Status.OUT_OF_STROKE, 0]
    for i in (0, 2):
        # a failing neighbour changes nothing, to the bit
        np.testing.assert_array_equal(batch_failing.states[i], batch_good.states[i])
        assert int(batch_failing.num_steps[i]) == int(batch_good.num_steps[i])
        # and each lane took its own steps: it matches its solo run to within the
        # accuracy of the solve (vectorised arithmetic rounds differently, and
        # the adaptive controller then takes slightly different steps)
        solo = hj.simulate(good[i], ts, TIGHT)
        scale = np.asarray(good[i].state_scale())
        np.testing.assert_allclose(np.asarray(batch_good.states[i]) / scale,
                                   np.asarray(solo.states) / scale,
                                   rtol=0, atol=1e-6)
        assert abs(int(batch_good.num_steps[i]) - int(solo.num_steps)) <= 0.1 * int(solo.num_steps)
    assert int(batch_good.num_steps[0]) != int(batch_good.num_steps[2])


def test_nan_parameter_is_reported_not_propagated():
    system = full_system(F)
    bad = eqx.tree_at(lambda s: s.cylinder.bulk_modulus, system, jnp.nan)
    batch = simulate_batch(hj.stack([system, bad]), TS, TIGHT)
    assert int(batch.status[0]) == hj.Status.SUCCESS
    assert int(batch.status[1]) == hj.Status.NON_FINITE
    assert np.all(np.isfinite(batch.states[0]))


def test_max_steps_status():
    res = hj.simulate(full_system(F), TS, hj.SolverSettings("tsit5", 1e-9, 1e-11, 20))
    assert res.status == hj.Status.MAX_STEPS


def test_pressure_out_of_range_status():
    # overlapped valve held shut with the load moving: the chambers are sealed,
    # so the piston compresses one chamber far above the supply pressure
    system = full_system(F, lap=-0.1 * L, amplitude=0.0)
    system = eqx.tree_at(lambda s: s.initial_velocity, system, 3.0)
    res = hj.simulate(system, TS, TIGHT)
    assert res.status == hj.Status.PRESSURE_OUT_OF_RANGE
    assert float(jnp.max(res.final_state[2:4])) > SUPPLY.supply_pressure


def test_gradient_matches_finite_differences():
    ts = jnp.linspace(0.0, 2 / F, 41)

    def final_position(beta, alpha):
        system = full_system(F)
        system = eqx.tree_at(lambda s: (s.cylinder.bulk_modulus, s.valve.flow_coefficient),
                             system, (beta, alpha))
        return hj.simulate(system, ts, hj.SolverSettings("tsit5", 1e-11, 1e-13, 100_000)).states[-1, 0]

    beta, alpha = 6.1e8, 10e-6
    # jax.grad of the (internally jitted) solve: forward and backward passes are
    # separate programs, the case the kernel's default adjoint exists for
    grad = jax.grad(final_position, argnums=(0, 1))(beta, alpha)
    f = jax.jit(final_position)
    for i, (x, h) in enumerate([(beta, 1e-4 * beta), (alpha, 1e-4 * alpha)]):
        args = [beta, alpha]
        args[i] = x + h
        up = f(*args)
        args[i] = x - h
        down = f(*args)
        fd = (up - down) / (2 * h)
        assert float(grad[i]) == pytest.approx(float(fd), rel=1e-5)


def test_incompressible_load_pressure_balance_and_gradient():
    system = simplified_system(F)
    y = jnp.array([0.002, 0.3])
    for t in (0.001, 0.004, 0.011):
        p_l = system.load_pressure(t, y)
        xv = system.controller.spool_position(t, y, system)
        residual = system.valve.load_flow(xv, p_l, SUPPLY) - AREA * y[1] - RIP * p_l
        assert abs(float(residual)) < 1e-12 * 1e-3
    # implicit derivative dP_L/dv = −(A)/(∂g/∂P_L) against central differences
    dpdv = jax.grad(lambda v: system.load_pressure(0.004, jnp.array([0.002, v])))(0.3)
    h = 1e-6
    fd = (system.load_pressure(0.004, jnp.array([0.002, 0.3 + h]))
          - system.load_pressure(0.004, jnp.array([0.002, 0.3 - h]))) / (2 * h)
    assert float(dpdv) == pytest.approx(float(fd), rel=1e-6)


def test_incompressible_saturates_in_deadzone():
    # overlapped spool at null with the piston moving: no flow can match, and the
    # load pressure saturates at −(P_S − P_R), braking the load
    # (with cross-port leakage R_ip the balance A v + R_ip P_L = 0 holds while
    # |A v / R_ip| < P_S − P_R)
    system = simplified_system(F, lap=-0.1 * L, amplitude=0.0)
    slow = system.load_pressure(0.0, jnp.array([0.0, 0.2]))
    assert float(slow) == pytest.approx(-AREA * 0.2 / RIP, rel=1e-12)
    fast = system.load_pressure(0.0, jnp.array([0.0, 1.0]))
    assert float(fast) == -SUPPLY.pressure_difference


@pytest.mark.parametrize("lap", [0.1 * L, -0.1 * L])
def test_low_frequency_limit_full_equals_simplified(lap):
    # f/f_h = 0.02 (thesis Fig. 3.4/3.6 low end): compressibility is negligible
    f = 0.02 * 161.2
    amplitude = 0.3 * L  # keep the piston inside the stroke at this frequency
    ts = jnp.linspace(0.0, 3 / f, 601)
    full = hj.simulate(full_system(f, lap=lap, amplitude=amplitude), ts, TIGHT)
    simple = hj.simulate(simplified_system(f, lap=lap, amplitude=amplitude), ts, TIGHT)
    assert full.status == simple.status == hj.Status.SUCCESS
    last = slice(-401, None)  # last two periods
    qn, qs = full.outputs["Q_L"][last], simple.outputs["Q_L"][last]
    e_inf = float(jnp.max(jnp.abs(qn - qs)) / jnp.max(jnp.abs(qs)))
    assert e_inf < 0.01


@pytest.mark.parametrize("lap", [0.1 * L, -0.1 * L])
def test_incompressible_root_iterations_do_not_grow_under_vmap(lap):
    # The stopping rule must read only the iteration's carry: a test that
    # re-evaluated g(p) in the loop condition rounded differently from the body
    # for some states, and under vmap those lanes ran to max_iterations (100) at
    # every right-hand-side evaluation. Along the nominal trajectory both the
    # per-state and the vmapped iteration counts stay small and agree.
    from hydrajax._monotone_root import bracketed_newton
    from hydrajax.systems.incompressible import LOAD_PRESSURE_RTOL

    f = 75.0
    ts = jnp.linspace(0.0, 4 / f, 401)
    base = simplified_system(f, lap=lap)
    res = hj.simulate(base, ts, TIGHT)
    assert res.status == hj.Status.SUCCESS
    # parameters as arguments (traced), as in a batch of systems
    pairs = [(base, t, y) for t, y in zip(ts, res.states)]

    def iterations(system, t, y):
        xv = system.controller.spool_position(t, y, system)
        dp = system.supply.pressure_difference
        leak = system.cylinder.leakage_coefficient

        def g(p):
            return system.valve.load_flow(xv, p, system.supply) - system.area * y[1] - leak * p

        guess = jnp.clip(system._one_land_load_pressure(xv, y[1]), -dp, dp)
        return bracketed_newton(g, -dp, dp, LOAD_PRESSURE_RTOL * dp, guess, 100)

    batched = jax.jit(jax.vmap(iterations, in_axes=(None, 0, 0)))(base, ts, res.states)
    one = jax.jit(iterations)
    single = [one(*p) for p in pairs]
    single_it = np.array([int(s[1]) for s in single])
    np.testing.assert_array_equal(np.asarray(batched[1]), single_it)
    assert single_it.max() <= 6
    np.testing.assert_allclose(np.asarray(batched[0]), [float(s[0]) for s in single],
                               rtol=0, atol=1e-12 * float(base.supply.pressure_difference))


def test_python_float_parameters_do_not_recompile():
    # Systems built from Python floats differ only in leaf values: one compilation
    # serves them all (a Python float would be a compile-time constant to
    # eqx.filter_jit, one compilation per value).
    compiles = []

    def listener(event, duration, **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            compiles.append(event)

    ts = jnp.linspace(0.0, 0.01, 11)
    first = hj.simulate(full_system(61.0, mass=20.5), ts, TIGHT)  # compiles
    assert first.status == hj.Status.SUCCESS  # (warms the eager helpers too)
    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        for f, m in ((62.0, 21.0), (63.5, 19.0), (64.25, 22.5)):
            res = hj.simulate(full_system(f, mass=m), ts, TIGHT, t0=0.0)
            assert res.status == hj.Status.SUCCESS
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert compiles == []


def test_saving_a_final_window_leaves_steps_and_values_unchanged():
    # Save times are interpolated inside the solver's steps: saving only the last
    # period gives the same steps and, there, the same numbers as saving all.
    ts = jnp.linspace(0.0, 3 / F, 151)
    systems = hj.stack([full_system(F), full_system(1.3 * F, lap=-0.1 * L)])
    dense = simulate_batch(systems, ts, TIGHT)
    window = simulate_batch(systems, ts[-51:], TIGHT)
    np.testing.assert_array_equal(np.asarray(window.num_steps), np.asarray(dense.num_steps))
    np.testing.assert_array_equal(np.asarray(window.status), np.asarray(dense.status))
    np.testing.assert_array_equal(np.asarray(window.states), np.asarray(dense.states)[:, -51:])
    np.testing.assert_array_equal(np.asarray(window.outputs["Q_L"]),
                                  np.asarray(dense.outputs["Q_L"])[:, -51:])


def test_tolerances_below_float64_resolution():
    """rtol < ε cannot be asked for (float64 has no smaller relative difference); rtol
    below 1e-14 or atol below ε only add steps, and say so."""
    eps = float(np.finfo(np.float64).eps)
    with pytest.raises(ParameterError, match="rtol"):
        SolverSettings("tsit5", rtol=0.5 * eps, atol=1e-10, max_steps=10)
    with pytest.warns(ToleranceWarning, match="rtol = 1e-15 is below 1e-14"):
        SolverSettings("tsit5", rtol=1e-15, atol=1e-10, max_steps=10)
    with pytest.warns(ToleranceWarning, match="atol = 1e-17 is below ε"):
        SolverSettings("tsit5", rtol=1e-8, atol=1e-17, max_steps=10)
