"""Double-acting cylinder (eqs. 2.6–2.9): balance laws, steady states, checks."""

import jax.numpy as jnp
import numpy as np
import pytest

import hydrajax as hj
from hydrajax.kernel import SolverSettings

from nominal import AREA, BETA, L, PR, PS, RIP, STROKE, SUPPLY, TIGHT, VT, full_system


def test_volume_balance():
    # Integrated net flow into each chamber = displacement + compressibility:
    # ∫(q_i − d_i R_ip P_L) dt = ΔV_i + ∫ (V_i/β) dP_i   (eqs. 2.6–2.7)
    system = full_system(40.0, amplitude=0.5 * L)
    ts = jnp.linspace(0.0, 0.05, 20001)
    res = hj.simulate(system, ts, TIGHT)
    assert res.status == hj.Status.SUCCESS
    x, p = np.asarray(res.states[:, 0]), np.asarray(res.states[:, 2:4])
    q = np.stack([res.outputs["Q_1"], -res.outputs["Q_2"]], axis=1)
    d = np.array([1.0, -1.0])
    leak = RIP * (p[:, 0] - p[:, 1])
    net_in = np.trapezoid(q - d * leak[:, None], ts, axis=0)
    volumes = VT / 2 + d * AREA * x[:, None]
    displaced = volumes[-1] - volumes[0]
    compressed = np.trapezoid(volumes / BETA, p, axis=0)
    scale = float(np.max(np.trapezoid(np.abs(q), ts, axis=0)))
    np.testing.assert_allclose(net_in, displaced + compressed, rtol=0, atol=1e-6 * scale)


def test_blocked_cylinder_steady_state():
    # Underlapped valve held at x_v = δ, piston on a stiff spring, no cross leakage:
    # at rest each chamber's supply and return flows balance, so
    # P_i = (f_i P_S + P_R)/(1 + f_i) with f_1 = ((δ+ε)/(ε−δ))², f_2 = 1/f_1,
    # and the spring carries the hydraulic force: k x = A (P_1 − P_2).
    eps, delta, k = 0.1 * L, 0.3e-3, 5e7
    valve = hj.UnifiedProportionalValve.symmetric(1e-5, L, eps)
    cyl = hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, BETA, 0.0)
    system = hj.ValveCylinderSystem(valve, cyl, hj.MassSpringDamper(20.0, 5e4, k), SUPPLY,
                                    hj.OpenLoop(hj.Constant(delta)))
    res = hj.simulate(system, jnp.array([2.0]), SolverSettings("kvaerno5", 1e-10, 1e-12, 100_000))
    assert res.status == hj.Status.SUCCESS
    f1 = ((delta + eps) / (eps - delta)) ** 2
    p1 = (f1 * PS + PR) / (1 + f1)
    p2 = (PS / f1 + PR) / (1 + 1 / f1)
    np.testing.assert_allclose(res.states[-1, 2:4], [p1, p2], rtol=1e-8)
    assert float(res.states[-1, 0]) == pytest.approx(AREA * (p1 - p2) / k, rel=1e-8)
    assert abs(float(res.states[-1, 1])) < 1e-9


def test_constant_volume_option():
    var = hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, BETA)
    const = hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, BETA, constant_volume=True)
    np.testing.assert_allclose(var.chamber_volumes(0.01), [VT / 2 + AREA * 0.01, VT / 2 - AREA * 0.01])
    np.testing.assert_allclose(const.chamber_volumes(0.01), [VT / 2, VT / 2])
    # eq. (3.6): Ṗ_1 = 2β/V_t (Q_1 − A ẋ − R_ip P_L), whatever x_p; with the spool
    # at mid-travel of a zero-lap valve no land is open, so Q_1 = 0
    valve = hj.UnifiedProportionalValve.symmetric(1e-5, L, 0.0)
    system = hj.ValveCylinderSystem(valve, const, hj.MassSpringDamper(20.0), SUPPLY,
                                    hj.OpenLoop(hj.Constant(0.0)))
    p = jnp.array([9e6, 7e6])
    for x in (-0.02, 0.01):
        rates = system.vector_field(0.0, jnp.concatenate([jnp.array([x, 0.2]), p]))
        assert float(rates[2]) == pytest.approx(2 * BETA / VT * (-AREA * 0.2), rel=1e-14)
        assert float(rates[3]) == pytest.approx(2 * BETA / VT * (AREA * 0.2), rel=1e-14)


def test_friction_regularisation():
    exact = hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, BETA, coulomb_friction=100.0,
                                              viscous_friction=10.0)
    smooth = hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, BETA, coulomb_friction=100.0,
                                               viscous_friction=10.0, friction_velocity=1e-3)
    assert float(exact.friction_force(0.5)) == pytest.approx(105.0, rel=1e-14)
    assert float(exact.friction_force(-0.5)) == pytest.approx(-105.0, rel=1e-14)
    assert float(smooth.friction_force(0.5)) == pytest.approx(105.0, rel=1e-12)
    # inside the width the law is a steep viscous slope μ/v_s
    assert float(smooth.friction_force(1e-6)) == pytest.approx(100.0 * np.tanh(1e-3) + 1e-5, rel=1e-12)


def test_end_of_stroke_is_a_status():
    # a low-frequency large opening drives the piston to the end stop
    res = hj.simulate(full_system(2.0), jnp.linspace(0, 0.25, 11), TIGHT)
    assert res.status == hj.Status.OUT_OF_STROKE
    assert float(res.t_final) < 0.25
    # the stop is the first accepted step past the end stop
    assert STROKE / 2 < float(jnp.abs(res.final_state[0])) < 1.02 * STROKE / 2
    # the constant-volume idealisation (3.5)-(3.6) has no end stops
    const = hj.simulate(full_system(2.0, constant_volume=True), jnp.linspace(0, 0.25, 11), TIGHT)
    assert const.status == hj.Status.SUCCESS
    assert float(jnp.max(jnp.abs(const.states[:, 0]))) > STROKE / 2


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(area=-1.0), r"DoubleActingCylinder\(areas=\[-1, -1\]\): areas \[m\^2\] must be > 0"),
        (dict(bulk_modulus=0.0), r"bulk_modulus \[Pa\] must be > 0"),
        (dict(total_volume=2e-5),
         r"volumes \[m\^3\] must be > areas·stroke/2 = \[1.45e-05 1.45e-05\] m³ "
         r"\(each chamber must keep a positive volume at the end of stroke\)"),
        (dict(leakage_coefficient=-1e-12), r"leakage_coefficient \[m\^3/\(s Pa\)\] must be >= 0"),
    ],
)
def test_bad_cylinder_parameters(kwargs, message):
    args = dict(area=AREA, total_volume=VT, stroke=STROKE, bulk_modulus=BETA) | kwargs
    with pytest.raises(hj.ParameterError, match=message):
        hj.DoubleActingCylinder.symmetric(**args)


def test_initial_position_outside_stroke():
    with pytest.raises(hj.ParameterError, match=r"initial_position=0.03\): initial_position \[m\]"):
        hj.ValveCylinderSystem(
            hj.UnifiedProportionalValve.symmetric(1e-5, L), 
            hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, BETA),
            hj.MassSpringDamper(20.0), SUPPLY, hj.OpenLoop(hj.Constant(0.0)),
            initial_position=0.03)
