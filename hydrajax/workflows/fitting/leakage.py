"""The Chapter 4 servovalve leakage model as a fitting problem.

Parameter sets for the symmetric (K, x_0, k) and the per-port model, curves a
known valve would show on the blocked-port tests (for synthetic studies),
the closed-form Section 4.4 estimate beside the least-squares one, and the
autodiff sensitivities ∂Q_S/∂(K, x_0, k), ∂P_L/∂(x_0, k) that explain which
part of each curve identifies which parameter.

Input ``x`` is the valve input in the unit of ``x_0`` — the input current [A]
in Section 4.5 — and K is then in m³/(s·Pa^½·A).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ...components.supply import Supply
from ...components.valves.identification import (
    LeakageParameters,
    identify_from_manufacturer_data,
)
from ...components.valves.servo import (
    LeakyServovalve,
    symmetric_internal_leakage,
    symmetric_load_pressure,
)
from .channels import ValveTestModel, leakage_channel, load_pressure_channel
from .parameters import FitParameter

#: Thesis Section 4.5 values (Moog 760-723A, x in A of input current).
THESIS_PARAMETERS = LeakageParameters(1.46e-5, 8.28e-5, 0.293)

#: Units of the leakage parameters when x is the input current.
FLOW_GAIN_UNIT = "m^3/(s Pa^0.5 A)"
INPUT_UNIT = "A"

#: Default bounds (wide, physical): K [m³/(s·Pa^½·A)], x_0 [A], k [-].
DEFAULT_BOUNDS = {"K": (1e-9, 1e-1), "x0": (1e-8, 1e-1), "k": (1e-4, 1e3)}


def _p(prefix, field):
    return f"{prefix}{field}"


def symmetric_parameters(prefix: str = "valve.", bounds=None) -> list[FitParameter]:
    """(K, x_0, k) of the symmetric matched valve, each tied across its four lands,
    log-scaled. ``prefix`` is the path of the valve inside the fitted model
    (``"valve."`` for a :class:`ValveTestModel`, ``""`` for a bare valve)."""
    b = dict(DEFAULT_BOUNDS, **(bounds or {}))
    return [
        FitParameter("K", (_p(prefix, "supply_coefficients"), _p(prefix, "return_coefficients")),
                     *b["K"], "log", FLOW_GAIN_UNIT),
        FitParameter("x0", _p(prefix, "null_opening"), *b["x0"], "log", INPUT_UNIT),
        FitParameter("k", (_p(prefix, "supply_leakage_gains"), _p(prefix, "return_leakage_gains")),
                     *b["k"], "log", "1"),
    ]


#: Per-port parameter names and paths (port 1 = index 0).
PORT_PARAMETERS = {
    "K_1S": ("supply_coefficients[0]", "K"), "K_2S": ("supply_coefficients[1]", "K"),
    "K_1R": ("return_coefficients[0]", "K"), "K_2R": ("return_coefficients[1]", "K"),
    "k_1S": ("supply_leakage_gains[0]", "k"), "k_2S": ("supply_leakage_gains[1]", "k"),
    "k_1R": ("return_leakage_gains[0]", "k"), "k_2R": ("return_leakage_gains[1]", "k"),
}


def port_parameters(prefix: str = "valve.", names=None, bounds=None,
                    include_null_opening: bool = True) -> list[FitParameter]:
    """Per-port parameters K_1S, K_2S, K_1R, K_2R, k_1S, k_2S, k_1R, k_2R (and x_0)."""
    b = dict(DEFAULT_BOUNDS, **(bounds or {}))
    names = list(PORT_PARAMETERS) if names is None else list(names)
    out = []
    for n in names:
        path, kind = PORT_PARAMETERS[n]
        out.append(FitParameter(n, _p(prefix, path), *b[kind], "log",
                                FLOW_GAIN_UNIT if kind == "K" else "1"))
    if include_null_opening:
        out.append(FitParameter("x0", _p(prefix, "null_opening"), *b["x0"], "log", INPUT_UNIT))
    return out


def symmetric_model(params: LeakageParameters) -> ValveTestModel:
    """A :class:`ValveTestModel` around ``LeakyServovalve.symmetric(K, x0, k)``."""
    return ValveTestModel(LeakyServovalve.symmetric(*[float(v) for v in params]))


def synthetic_blocked_port_data(model: ValveTestModel, x, supply_pressures, noise_fraction,
                                key, return_pressure=0.0):
    """Leakage and pressure-sensitivity curves of ``model`` at several supply pressures.

    Gaussian noise of standard deviation ``noise_fraction`` × the curve's full
    scale (max |Q_S| per pressure; P_S − P_R for P_L) is added — a sensor with
    a full-scale accuracy class.

    Args:
        model: the true valve.
        x: inputs of each curve [A], shape (n,).
        supply_pressures: P_S values [Pa], shape (m,).
        noise_fraction: relative noise level [-].
        key: ``jax.random`` key.
        return_pressure: P_R [Pa].

    Returns:
        dict with ``x`` (m·n,), ``supply`` (a :class:`Supply` with per-point
        pressures), ``Q_S``, ``P_L`` (noisy) and ``Q_S_true``, ``P_L_true``,
        ``sigma_Q``, ``sigma_P`` (per point).
    """
    x = jnp.asarray(x, float)
    ps = jnp.asarray(supply_pressures, float)
    n, m = x.shape[0], ps.shape[0]
    xs = jnp.tile(x, m)
    supply = Supply(jnp.repeat(ps, n), jnp.full((m * n,), float(return_pressure)))
    q = model.internal_leakage(xs, supply)
    p = model.load_pressure(xs, supply)
    q_scale = jnp.repeat(jnp.max(jnp.abs(q.reshape(m, n)), axis=1), n)
    p_scale = supply.pressure_difference
    kq, kp = jax.random.split(key)
    sq, sp = noise_fraction * q_scale, noise_fraction * p_scale
    return {
        "x": xs, "supply": supply, "Q_S_true": q, "P_L_true": p, "sigma_Q": sq, "sigma_P": sp,
        "Q_S": q + sq * jax.random.normal(kq, q.shape),
        "P_L": p + sp * jax.random.normal(kp, p.shape),
    }


def blocked_port_channels(data: dict):
    """The two channels (Q_S, P_L) of :func:`synthetic_blocked_port_data` output."""
    return (leakage_channel(data["x"], data["Q_S"], data["supply"], data["sigma_Q"]),
            load_pressure_channel(data["x"], data["P_L"], data["supply"], data["sigma_P"]))


def closed_form_estimate(rated_flow, rated_input, rated_pressure_drop, x, leakage, load_pressure,
                         pressure_difference) -> LeakageParameters:
    """Section 4.4 estimate from curves: Q_S(0) is read as the leakage at the input
    closest to null (mean over points at that input), P_L(x_0) interpolated, then
    eqs. (4.13), (4.14), (4.16)."""
    x = np.asarray(x, float)
    leakage = np.asarray(leakage, float)
    near = np.abs(x) == np.min(np.abs(x))
    null_leakage = float(np.mean(leakage[near]))
    return identify_from_manufacturer_data(rated_flow, rated_input, null_leakage, x,
                                           np.asarray(load_pressure, float), pressure_difference,
                                           rated_pressure_drop=rated_pressure_drop)


def curve_errors(params: LeakageParameters, x, supply_pressure, leakage_true, load_pressure_true):
    """Relative rms errors of eqs. (4.11), (4.12) with ``params`` against true curves:
    rms(ΔQ_S)/max Q_S and rms(ΔP_L)/(P_S − P_R) [-]."""
    dp = float(supply_pressure)
    q = symmetric_internal_leakage(jnp.asarray(x), *params[:3], dp)
    p = symmetric_load_pressure(jnp.asarray(x), params[1], params[2], dp)
    eq = float(jnp.sqrt(jnp.mean((q - leakage_true) ** 2)) / jnp.max(jnp.abs(leakage_true)))
    ep = float(jnp.sqrt(jnp.mean((p - load_pressure_true) ** 2)) / dp)
    return {"Q_S": eq, "P_L": ep}


def sensitivities(params: LeakageParameters, x, pressure_difference):
    """Log-sensitivities of the symmetric curves by forward-mode autodiff.

    Returns a dict of arrays shaped like ``x``:
    ``dQ_S/dlnK``, ``dQ_S/dlnx0``, ``dQ_S/dlnk`` [m³/s] (= θ ∂Q_S/∂θ: the change of
    Q_S per relative change of θ) and ``dP_L/dlnx0``, ``dP_L/dlnk`` [Pa]
    (P_L does not depend on K, eq. 4.12).
    """
    x = jnp.asarray(x, float)
    theta = jnp.log(jnp.asarray([float(v) for v in params]))

    def q(lt, xi):
        K, x0, k = jnp.exp(lt)
        return symmetric_internal_leakage(xi, K, x0, k, pressure_difference)

    def p(lt, xi):
        _, x0, k = jnp.exp(lt)
        return symmetric_load_pressure(xi, x0, k, pressure_difference)

    jq = jax.vmap(jax.jacfwd(q), in_axes=(None, 0))(theta, x)
    jp = jax.vmap(jax.jacfwd(p), in_axes=(None, 0))(theta, x)
    return {"dQ_S/dlnK": jq[:, 0], "dQ_S/dlnx0": jq[:, 1], "dQ_S/dlnk": jq[:, 2],
            "dP_L/dlnx0": jp[:, 1], "dP_L/dlnk": jp[:, 2]}
