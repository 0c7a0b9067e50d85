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
#: The calibration parameter of a record whose command is the valve current: the
#: spool position per ampere K_i [m/A] (x_cmd = K_i i, from L/i_rated). It replaces
#: ``valve.alpha`` in the calibration, because such a record sets only the product
#: α K_i while the spool stays inside its stroke (:func:`calibration_names`).
CURRENT_GAIN = ("valve.current_gain", "command_gain", "m/A")
#: Every calibration parameter -> plant path, unit: :data:`RIG_PARAMETERS` and
#: :data:`CURRENT_GAIN`.
CALIBRATION_PARAMETERS = RIG_PARAMETERS | {CURRENT_GAIN[0]: CURRENT_GAIN[1:]}
#: What the model takes a record's command to do between samples
#: (:meth:`~.records.TimeSeries.command`; the rig file's
#: ``[options] command_between_samples``).
COMMAND_BETWEEN_SAMPLES = ("spline", "linear")
#: Default v_s of the smoothed Coulomb law [m/s].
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
        rated_current: the valve current that opens the spool to ±L [A] (records
            whose command is the current ``i``; ``None`` when not known).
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
    rated_current: float | None = None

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
        if self.rated_current is not None and not (
                isinstance(self.rated_current, int | float) and self.rated_current > 0):
            raise ParameterError(f"Rig(rated_current={self.rated_current!r}): rated_current "
                                 "must be a number > 0 [A] or None")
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

    def command_gain(self, command_column: str) -> float:
        """x_cmd per unit of the command: 1 for a spool position ``"xv"``, L/i_rated
        [m/A] for a valve current ``"i"`` (which needs :attr:`rated_current`)."""
        if command_column == "xv":
            return 1.0
        if self.rated_current is None:
            raise ParameterError("a record whose command is the valve current 'i' needs the "
                                 "rig's valve.rated_current [A] (the current that opens the "
                                 "spool fully)")
        return self.L / self.rated_current

    def calibration_names(self, command_column: str) -> tuple[str, ...]:
        """The calibration's parameters for a record commanded by ``command_column``:
        :attr:`fit`, with ``valve.alpha`` replaced by :data:`CURRENT_GAIN` for a current."""
        if command_column == "xv":
            return self.fit
        return tuple(CURRENT_GAIN[0] if f == "valve.alpha" else f for f in self.fit) + (
            () if "valve.alpha" in self.fit else (CURRENT_GAIN[0],))

    def plant(self, command, initial_position=0.0, initial_pressures=None,
              command_gain=1.0) -> EffectPlant:
        """The baseline :class:`EffectPlant` driven by ``command`` (every effect off);
        ``command_gain``: x_cmd per unit of the command (:meth:`command_gain`)."""
        cyl = DoubleActingCylinder(jnp.array([self.A1, self.A2]), jnp.array([self.V10, self.V20]),
                                   self.stroke, self.beta,
                                   friction_velocity=self.friction_velocity)
        if initial_pressures is None:
            mid = (self.PS + self.PR) / 2
            initial_pressures = (mid, mid)
        return EffectPlant(self.alpha, self.L, 0.0, 0.0, self.leakage_gain, cyl,
                           MassSpringDamper(self.m, self.b, self.k), Supply(self.PS, self.PR),
                           command, command_gain=jnp.asarray(command_gain, float),
                           initial_position=initial_position,
                           initial_pressures=jnp.asarray(initial_pressures, float))
