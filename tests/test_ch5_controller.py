"""Chapter 5 controllers: exact cancellation identities and the absence of β."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hydrajax as hj
from hydrajax import ParameterError
from hydrajax.components.controllers.feedback_linearising import FeedbackLinearisingController
from hydrajax.components.controllers.nominal import NominalPlant
from hydrajax.components.controllers.singular_perturbation import (
    SingularPerturbationController,
)
from hydrajax.components.inputs import time_derivatives
import hydrajax.workflows.bulk_modulus_robustness as robustness

REF = robustness.sine_reference()
RNG = np.random.default_rng(5)


def _measurements(n, rng=RNG):
    """Random states inside the stroke with pressures inside (P_R, P_S)."""
    x = rng.uniform(-0.1, 0.1, n)
    v = rng.uniform(-3, 3, n)
    p = rng.uniform(2e6, 19e6, (n, 2))
    return np.column_stack([x, v, p])


def _asymmetric_plant(beta):
    """A single-rod cylinder (A_1 ≠ A_2, V_10 ≠ V_20) to exercise every index."""
    valve = hj.UnifiedProportionalValve.symmetric(robustness.FLOW_COEFFICIENT, robustness.SPOOL_STROKE, 0.0)
    cyl = hj.DoubleActingCylinder(jnp.array([8e-4, 5e-4]), jnp.array([1.3e-4, 9e-5]), 0.25,
                                  beta, 2e-12)
    return valve, cyl, robustness.components()[2], robustness.components()[3]


@eqx.filter_jit
def _force_rate_and_target(system, t, y):
    """(Ḟ of the plant, −βK(F − h), x_v) at (t, y): Ḟ = A_1Ṗ_1 − A_2Ṗ_2."""
    dy = system.vector_field(t, y)
    ctrl = system.controller
    a = system.cylinder.areas
    fdot = a[0] * dy[2] - a[1] * dy[3]
    h, _ = ctrl.desired_force(t, y)
    target = -system.cylinder.bulk_modulus * ctrl.force_gain * (ctrl.nominal.force(y[2:4]) - h)
    return fdot, target, system.spool_position(t, y)


@pytest.mark.parametrize("asymmetric", [False, True])
def test_law_cancels_the_force_equation_exactly(asymmetric):
    """Inside the valve stroke the plant under (5.11) obeys εḞ = −K(F − h) (5.12b)
    for any β, on both branches of g."""
    for beta in (0.1 * robustness.NOMINAL_BULK_MODULUS, 3 * robustness.NOMINAL_BULK_MODULUS):
        parts = _asymmetric_plant(beta) if asymmetric else robustness.components(beta)
        nominal = NominalPlant.from_components(*parts)
        ctrl = SingularPerturbationController(nominal, REF, *robustness.gains(), robustness.FORCE_GAIN,
                                              robustness.COMMAND_LIMIT)
        sys = hj.ValveCylinderSystem(*parts, ctrl)
        signs = set()
        for y in _measurements(40):
            fdot, target, xv = (float(v) for v in _force_rate_and_target(sys, 0.0137, y))
            if abs(xv) >= robustness.SPOOL_STROKE:
                continue
            signs.add(np.sign(xv))
            assert fdot == pytest.approx(target, rel=1e-9, abs=1e-6 * abs(beta * 1e-6))
        assert signs == {-1.0, 1.0}


@eqx.filter_jit
def _commands(system, ys):
    return jax.vmap(lambda y: system.spool_position(0.021, y))(ys)


def test_controller_contains_no_bulk_modulus():
    """The same measurement gives the same command whatever β the plant (or the
    components the nominal model was copied from) has."""
    ys = _measurements(25)
    outs = []
    for ratio in (0.05, 1.0, 10.0):
        sys = robustness.system(REF, ratio * robustness.NOMINAL_BULK_MODULUS)
        nominal = NominalPlant.from_components(*robustness.components(ratio * robustness.NOMINAL_BULK_MODULUS))
        assert eqx.tree_equal(nominal, sys.controller.nominal)
        outs.append(np.asarray(_commands(sys, jnp.asarray(ys))))
    assert np.all(outs[0] == outs[1]) and np.all(outs[1] == outs[2])
    assert np.any(np.abs(outs[0]) > 1e-5)
    leaves = [np.asarray(leaf) for leaf in jax.tree.leaves(robustness.system(REF).controller)]
    assert not any(np.any(np.isclose(leaf, robustness.NOMINAL_BULK_MODULUS)) for leaf in leaves)


def test_branch_of_g_follows_the_numerator():
    sys = robustness.system(REF)
    ctrl = sys.controller
    for y in _measurements(30):
        x, v, p = y[0], y[1], y[2:4]
        h, _ = ctrl.desired_force(0.0, y)
        num = float(-ctrl.nominal.drift(x, v, p) - ctrl.force_gain * (ctrl.nominal.force(p) - h))
        g_pos, g_neg = (float(g) for g in ctrl.nominal.input_gains(x, p))
        xv = float(ctrl.spool_position(0.0, jnp.asarray(y)))
        assert g_pos > 0 and g_neg > 0
        expected = num / (g_pos if num >= 0 else g_neg)
        assert xv == pytest.approx(np.clip(expected, -robustness.COMMAND_LIMIT, robustness.COMMAND_LIMIT),
                                   rel=1e-12)


def test_no_authority_saturates_in_the_direction_of_the_numerator():
    ctrl = robustness.system(REF).controller
    # P_1 = P_S and P_2 = P_R: g₊ = 0; a positive numerator cannot be met
    y = jnp.array([0.0, 3.0, robustness.SUPPLY_PRESSURE, robustness.RETURN_PRESSURE])
    assert float(ctrl.nominal.input_gains(0.0, y[2:4])[0]) == 0.0
    assert float(ctrl.spool_position(0.0, y)) == robustness.COMMAND_LIMIT


def test_feedback_linearising_law_inverts_with_nominal_beta():
    """At β = β_nom the FL plant obeys Ḟ − ḣ = −λ(F − h), with ḣ evaluated on the
    true acceleration; at another β it does not."""
    ctrl = robustness.feedback_linearising_controller(REF)
    kp, kv = robustness.gains()
    m, b, k = robustness.MASS, robustness.DAMPING, robustness.STIFFNESS
    rng = np.random.default_rng(11)
    for ratio, should_hold in ((1.0, True), (2.0, False)):
        sys = robustness.system(REF, ratio * robustness.NOMINAL_BULK_MODULUS, ctrl)
        checked = 0
        for y in _measurements(40, rng):
            t = 0.031
            dy = np.asarray(sys.vector_field(t, jnp.asarray(y)))
            # the identity holds only inside the valve stroke (no spool saturation)
            if abs(float(sys.spool_position(t, jnp.asarray(y)))) >= robustness.SPOOL_STROKE:
                continue
            checked += 1
            xd, vd, ad, jd = (float(q) for q in time_derivatives(REF, t, 3))
            e, de, dde = y[0] - xd, y[1] - vd, dy[1] - ad
            force = robustness.AREA * (y[2] - y[3])
            h = (b - m * kv) * de + (k - m * kp) * e + m * ad + b * vd + k * xd
            dh = (b - m * kv) * dde + (k - m * kp) * de + m * jd + b * ad + k * vd
            fdot = robustness.AREA * (dy[2] - dy[3])
            lhs, rhs = fdot - dh, -ctrl.force_rate * (force - h)
            close = abs(lhs - rhs) <= 1e-8 * (abs(fdot) + abs(dh))
            assert close == should_hold
        assert checked >= 20, f"only {checked} of 40 states inside the valve stroke"


def test_bad_gains_are_named():
    nominal = robustness.nominal_plant()
    with pytest.raises(ParameterError, match="SingularPerturbationController.*force_gain"):
        SingularPerturbationController(nominal, REF, 1.0, 1.0, -1e-6, 1e-3)
    with pytest.raises(ParameterError, match="FeedbackLinearisingController.*nominal_bulk"):
        FeedbackLinearisingController(nominal, REF, 1.0, 1.0, 1.0, 0.0, 1e-3)
    with pytest.raises(ParameterError, match="NominalPlant.*supply_pressure"):
        NominalPlant(nominal.areas, nominal.volumes, 0.0, 1e-3, 1e5, 2e5, 1.0, 0.0, 0.0)


def test_pid_loop_carries_the_error_integral():
    from hydrajax.components.controllers.pid import PIDController
    from hydrajax.systems.integral_action import IntegralActionSystem

    sys = robustness.system(REF, controller=robustness.pid_controller(REF))
    assert isinstance(sys, IntegralActionSystem) and isinstance(sys.plant.controller,
                                                                PIDController)
    kp, ki, kd, ff = robustness.pid_gains()
    # the 6 dB gain-margin rule against the linear-model functions of hydrajax.systems
    wh = float(hj.hydraulic_natural_frequency(robustness.AREA, robustness.NOMINAL_BULK_MODULUS, robustness.MASS,
                                              2 * robustness.VOLUME))
    zh = float(hj.hydraulic_damping_ratio(robustness.AREA, robustness.NOMINAL_BULK_MODULUS, robustness.MASS,
                                          2 * robustness.VOLUME, robustness.LEAKAGE, 0.0))
    assert kp / ff == pytest.approx(zh * wh, rel=1e-12)
    t = 0.023
    for y4 in _measurements(5):
        y = jnp.concatenate([jnp.asarray(y4), jnp.array([1e-5])])
        xd, vd = (float(v) for v in time_derivatives(REF, t, 1))
        xv = np.clip(kp * (xd - y4[0]) + ki * 1e-5 + ff * vd, -robustness.COMMAND_LIMIT,
                     robustness.COMMAND_LIMIT)
        open_loop = hj.ValveCylinderSystem(*robustness.components(), hj.OpenLoop(hj.Constant(xv)))
        dy = np.asarray(sys.vector_field(t, y))
        np.testing.assert_allclose(dy[:4], np.asarray(open_loop.vector_field(t, jnp.asarray(y4))),
                                   rtol=1e-12)
        assert dy[4] == pytest.approx(xd - y4[0], rel=1e-12)
