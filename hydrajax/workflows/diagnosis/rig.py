"""What the engineer knows about a valve–cylinder–load rig (SI units), and its baseline model."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from ..._checks import ParameterError
from ...components.actuators.cylinder import DoubleActingCylinder
from ...components.loads.mass_spring_damper import MassSpringDamper
from ...components.supply import Supply
from ...systems.effect_plant import EffectPlant

#: Rig-file names of the parameters a baseline calibration may move -> plant paths, units.
RIG_PARAMETERS = {
    "valve.alpha": ("flow_coefficient", "m^2/(s Pa^0.5)"),
    "cylinder.beta": ("cylinder.bulk_modulus", "Pa"),
    "load.b": ("load.damping", "N s/m"),
    "load.m": ("load.mass", "kg"),
    "load.k": ("load.stiffness", "N/m"),
}

DEFAULT_FIT = ("valve.alpha", "cylinder.beta", "load.b")
#: Default v_s of the smoothed Coulomb law [m/s].
#: What the model takes a record's spool command to do between samples
#: (:meth:`~.records.TimeSeries.command`; the rig file's
#: ``[options] command_between_samples``).
COMMAND_BETWEEN_SAMPLES = ("spline", "linear")
FRICTION_VELOCITY = 2e-3
#: Default start of the Chapter 4 leakage gain k [-].
LEAKAGE_GAIN = 0.3


@dataclasses.dataclass(frozen=True)
class Rig:
    """A rig: supply, valve (Q = α φ(ΔP) x_v per land, critically centred, saturated at ±L),
    cylinder (V_1 = V_10 + A_1 x_p, V_2 = V_20 − A_2 x_p, stroke centred on x_p = 0, β)
    and load (m, b, k).

    Attributes:
        PS, PR: supply and return pressure [Pa].
        alpha: α [m²/(s·Pa^½)]; L: spool stroke [m].
        A1, A2: piston areas [m²]; V10, V20: chamber volumes at mid-stroke [m³];
        stroke: total stroke [m]; beta: bulk modulus [Pa].
        m [kg], b [N·s/m], k [N/m]: load.
        fit: rig-file names of the parameters the baseline calibration moves.
        friction_velocity: v_s of the smoothed Coulomb law tanh(v/v_s) [m/s].
        leakage_gain: k of the Chapter 4 leakage candidate [-].
        command_between_samples: what the recorded spool command does between
            samples: ``"spline"`` (a natural cubic spline through them) or
            ``"linear"`` (a controller ramping from one sample to the next).
    """

    PS: float
    PR: float
    alpha: float
    L: float
    A1: float
    A2: float
    V10: float
    V20: float
    stroke: float
    beta: float
    m: float
    b: float = 0.0
    k: float = 0.0
    fit: tuple = DEFAULT_FIT
    friction_velocity: float = FRICTION_VELOCITY
    leakage_gain: float = LEAKAGE_GAIN
    command_between_samples: str = "spline"

    def __post_init__(self):
        for name in ("PS", "alpha", "L", "A1", "A2", "V10", "V20", "stroke", "beta", "m",
                     "friction_velocity"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0):
                raise ParameterError(f"Rig({name}={v!r}): {name} must be a number > 0 (SI units)")
        for name in ("PR", "b", "k", "leakage_gain"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v >= 0):
                raise ParameterError(f"Rig({name}={v!r}): {name} must be a number >= 0 (SI units)")
        if self.command_between_samples not in COMMAND_BETWEEN_SAMPLES:
            raise ParameterError(f"Rig(command_between_samples={self.command_between_samples!r}): "
                                 f"expected one of {COMMAND_BETWEEN_SAMPLES}")
        if not self.PR < self.PS:
            raise ParameterError(f"Rig(PR={self.PR}): PR must be < PS = {self.PS} Pa")
        fit = tuple(self.fit)
        object.__setattr__(self, "fit", fit)
        for f in fit:
            if f not in RIG_PARAMETERS:
                raise ParameterError(f"Rig(fit={list(fit)}): unknown parameter {f!r}; expected "
                                     f"some of {sorted(RIG_PARAMETERS)}")

    def plant(self, command, initial_position=0.0, initial_pressures=None) -> EffectPlant:
        """The baseline :class:`EffectPlant` driven by ``command`` (every effect off)."""
        cyl = DoubleActingCylinder(jnp.array([self.A1, self.A2]), jnp.array([self.V10, self.V20]),
                                   self.stroke, self.beta,
                                   friction_velocity=self.friction_velocity)
        if initial_pressures is None:
            mid = (self.PS + self.PR) / 2
            initial_pressures = (mid, mid)
        return EffectPlant(self.alpha, self.L, 0.0, 0.0, self.leakage_gain, cyl,
                           MassSpringDamper(self.m, self.b, self.k), Supply(self.PS, self.PR),
                           command, initial_position=initial_position,
                           initial_pressures=jnp.asarray(initial_pressures, float))
