"""The time-series fits' RK4 steps per sample, chosen from the measured integration error.

Reference values come from a tight adaptive solve (tsit5 at rtol 1e-9,
:func:`~hydrajax.workflows.diagnosis.records.integration_error`), a method the
step-halving estimate shares nothing with but the model's right-hand side."""

import jax.numpy as jnp
import numpy as np
import pytest

from hidden_effects import MULTISINE, RIG, check_named
from hydrajax.kernel.fixed_step import fixed_step_states, simulate_fixed_step
from hydrajax.workflows.diagnosis import diagnose_time_series
from hydrajax.workflows.diagnosis.effects import system_effects
from hydrajax.workflows.diagnosis.generator import generate_seeds
from hydrajax.workflows.diagnosis.records import (
    DEFAULT_SIGMA,
    integration_error,
    step_halving_error,
)
from hydrajax.workflows.diagnosis.time_series import (
    CHECK_STRENGTH,
    INTEGRATION_TOLERANCE,
    SUBSTEP_LADDER,
    chosen_substeps,
    stable_substeps,
    start_plant,
)

FRICTION = {"coulomb_friction": {"mu": 200.0}}
#: 1 s at 1 kHz: h = 1 ms per sample, four times finer than the 250 Hz record's
FAST = ("multisine", 1.0, 1000.0)


def record(excitation, hidden=FRICTION):
    kind, duration, rate = excitation
    (data,) = generate_seeds(RIG, kind, hidden, [0], duration=duration, rate=rate)
    return data


def at_check_strength(plant, effect):
    return effect.with_values(plant, [p.off + CHECK_STRENGTH * p.typical if p.score else p.start
                                      for p in effect.parameters])


def test_traced_step_count_gives_the_static_solve():
    data = record(MULTISINE)
    plant = start_plant(RIG, data)
    ts = jnp.asarray(data.t - data.t[0])
    for n in (1, 3):
        np.testing.assert_allclose(np.asarray(fixed_step_states(plant, ts, n)),
                                   np.asarray(simulate_fixed_step(plant, ts, n).states),
                                   rtol=1e-12, atol=1e-12 * RIG.PS)


def test_step_halving_estimates_the_error_against_a_tight_adaptive_solve():
    data = record(MULTISINE)
    plant = start_plant(RIG, data)
    (friction,) = system_effects(RIG, ["coulomb_friction"])
    strong = at_check_strength(plant, friction)  # mu = 200 N, the record's own
    for model, n in ((plant, 2), (strong, 4), (strong, 6)):
        exact = integration_error(model, data, n, DEFAULT_SIGMA)
        est = step_halving_error(model, None, np.zeros((1, 0)), data, n, DEFAULT_SIGMA)[0]
        # errors of 0.5-3 sigma, far above the reference's own (1e-9 relative)
        assert min(exact.values()) > 0 and max(exact.values()) > 0.3
        np.testing.assert_allclose(est, [exact[c] for c in ("x_p", "P_1", "P_2")], rtol=0.1)


@pytest.mark.parametrize("excitation, fewer_than_eight",
                         [(MULTISINE, False), (FAST, True)], ids=["250Hz", "1kHz"])
def test_chosen_step_count_is_the_fewest_that_meets_the_tolerance(excitation, fewer_than_eight):
    data = record(excitation)
    plant = start_plant(RIG, data)
    effects = system_effects(RIG, ["coulomb_friction", "valve_lap", "cylinder_leakage"])
    n, check = chosen_substeps(plant, data, RIG, effects, DEFAULT_SIGMA)
    assert (n < 8) == fewer_than_eight
    models = [plant] + [at_check_strength(plant, e) for e in effects]

    def worst(steps):
        return max(max(integration_error(m, data, steps, DEFAULT_SIGMA).values()) for m in models)

    assert worst(n) <= INTEGRATION_TOLERANCE
    ladder = [k for k in SUBSTEP_LADDER if k >= stable_substeps(data, RIG)]
    assert n in ladder and list(check["tried"]) == ladder[:ladder.index(n) + 1]
    if n > ladder[0]:  # the count below it fails on some model
        assert worst(ladder[ladder.index(n) - 1]) > INTEGRATION_TOLERANCE


def test_a_fit_stronger_than_the_check_is_rerun_at_more_steps():
    # Coulomb friction at 1000 N (20 typical scales, 20 % of the stall force): the
    # check at 4 scales passes with 8 steps, where the fitted model is tens of sigma
    # from the exact solution and its held-out gap far above the noise floor
    mu = 1000.0
    data = record(MULTISINE, {"coulomb_friction": {"mu": mu}})
    rep = diagnose_time_series(data, RIG, effects=["coulomb_friction"])
    check = rep["substep_check"]
    assert check["substeps"] == 8 and check["rerun_from"] == 8
    assert rep["substeps"] > 8
    assert max(rep["integration_error"]["final"].values()) <= INTEGRATION_TOLERANCE
    assert not rep["warnings"]
    check_named(rep, "coulomb_friction", {"mu": mu})
