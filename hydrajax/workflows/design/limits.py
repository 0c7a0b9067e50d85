"""The limits a test must respect, as smooth penalties in the objective and as checks of
the predicted record.

* spool: |x_v(t)| ≤ L_v [m] (default the rig's stroke L);
* command rate: |dx_v/dt| ≤ R_v [m/s] (default L · 2π f_max, the rate of a full-stroke
  sine at the grid's highest frequency);
* piston: |x_p| ≤ S/2 − m_x S, m_x = ``stroke_margin`` (default 0.1 of the stroke S at
  each end);
* chamber pressures: P_R + m_P ≤ P_1, P_2 ≤ P_S − m_P, m_P = ``pressure_margin``
  (P_S − P_R) (default 0.05).

Penalty: for each sampled quantity q with bound B, g = |q|/(κ B) − 1 (κ =
``safety``, default 0.97, so that the penalised optimum lies a little inside the
bound) and the penalty is ``weight`` · Σ max(g, 0)² over the samples —
continuously differentiable, zero inside. The command and its rate are sampled on
a grid ``oversampling`` times finer than the record; the piston and pressures at
the record's samples (of the simulation the criterion uses).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError

#: The limits' names, in report order.
LIMIT_NAMES = ("spool", "command_rate", "piston", "pressure_low", "pressure_high")
LIMIT_UNITS = {"spool": "m", "command_rate": "m/s", "piston": "m", "pressure_low": "Pa",
               "pressure_high": "Pa"}


@dataclasses.dataclass(frozen=True)
class Limits:
    """What the test must respect (module doc).

    Attributes:
        spool: L_v [m], bound on |x_v| (``None``: the rig's L).
        command_rate: R_v [m/s], bound on |dx_v/dt| (``None``: L · 2π f_max).
        stroke_margin: m_x [-], share of the stroke kept free at each end (0 ≤ m_x < 0.5).
        pressure_margin: m_P [-], share of P_S − P_R kept from each of P_R and P_S
            (0 ≤ m_P < 0.5).
        weight: penalty weight [1] (> 0).
        safety: κ [-] (0 < κ ≤ 1), the penalty starts at κ × the bound.
        oversampling: command samples per record sample for the command checks (>= 1).
    """

    spool: float | None = None
    command_rate: float | None = None
    stroke_margin: float = 0.1
    pressure_margin: float = 0.05
    weight: float = 100.0
    safety: float = 0.97
    oversampling: int = 4

    def __post_init__(self):
        for name, unit in (("spool", "m"), ("command_rate", "m/s")):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int | float) and v > 0):
                raise ParameterError(f"Limits({name}={v!r}): expected a number > 0 [{unit}] "
                                     "or None")
        for name in ("stroke_margin", "pressure_margin"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 <= v < 0.5):
                raise ParameterError(f"Limits({name}={v!r}): expected a fraction in [0, 0.5)")
        if not self.weight > 0:
            raise ParameterError(f"Limits(weight={self.weight!r}): expected a number > 0")
        if not 0 < self.safety <= 1:
            raise ParameterError(f"Limits(safety={self.safety!r}): expected 0 < safety <= 1")
        if not (isinstance(self.oversampling, int) and self.oversampling >= 1):
            raise ParameterError(f"Limits(oversampling={self.oversampling!r}): expected an "
                                 "integer >= 1")

    def bounds(self, rig, f_max: float) -> dict:
        """{limit: bound} in SI: spool [m], command_rate [m/s], piston [m] (on |x_p|),
        pressure_low and pressure_high [Pa]."""
        mp = self.pressure_margin * (rig.PS - rig.PR)
        return {"spool": rig.L if self.spool is None else float(self.spool),
                "command_rate": (rig.L * 2 * np.pi * f_max if self.command_rate is None
                                 else float(self.command_rate)),
                "piston": rig.stroke / 2 - self.stroke_margin * rig.stroke,
                "pressure_low": rig.PR + mp, "pressure_high": rig.PS - mp}


def command_samples(signal, duration: float, n: int):
    """(t, x_v, dx_v/dt) of ``signal`` on ``n`` points over [0, duration] [s, m, m/s]."""
    t = jnp.linspace(0.0, duration, n)
    x = jax.vmap(signal)(t)
    dx = jax.vmap(jax.grad(lambda s: signal(s)))(t)
    return t, x, dx


def _hinge(q, bound, safety):
    g = q / (safety * bound) - 1.0
    return jnp.sum(jnp.maximum(g, 0.0) ** 2)


def penalty(limits: Limits, bounds: dict, signal, states, duration: float, n_samples: int):
    """The limits' penalty (module doc) of a command ``signal`` and the predicted
    ``states`` (n, ≥ 4: x_p [m], v_p, P_1 [Pa], P_2 [Pa])."""
    _, x, dx = command_samples(signal, duration, limits.oversampling * n_samples)
    k = limits.safety
    p = _hinge(jnp.abs(x), bounds["spool"], k) + _hinge(jnp.abs(dx), bounds["command_rate"], k)
    p = p + _hinge(jnp.abs(states[:, 0]), bounds["piston"], k)
    # pressures: distance into the band, normalised by the band's half-width
    lo, hi = bounds["pressure_low"], bounds["pressure_high"]
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    p = p + _hinge(jnp.abs(states[:, 2:4] - mid), half, k)
    return limits.weight * p


def check_limits(bounds: dict, signal, states, duration: float, n_command: int) -> dict:
    """{limit: {bound, extreme, margin, ok}} of a command and its predicted states
    (SI; margin = bound − extreme for upper bounds, extreme − bound for
    pressure_low: positive inside). Non-finite states (a failed simulation) are
    reported as not ok."""
    _, x, dx = command_samples(signal, duration, n_command)
    states = np.asarray(states, float)
    p = states[:, 2:4]
    extremes = {"spool": float(np.max(np.abs(np.asarray(x)))),
                "command_rate": float(np.max(np.abs(np.asarray(dx)))),
                "piston": float(np.max(np.abs(states[:, 0]))),
                "pressure_low": float(np.min(p)),
                "pressure_high": float(np.max(p))}
    out = {}
    for name in LIMIT_NAMES:
        b, e = bounds[name], extremes[name]
        margin = e - b if name == "pressure_low" else b - e
        out[name] = {"bound": float(b), "extreme": e, "margin": float(margin),
                     "unit": LIMIT_UNITS[name], "ok": bool(np.isfinite(margin) and margin >= 0)}
    return out
