"""A circuit as data (a netlist): element kinds by name, parameters by path.

A :class:`Netlist` says which nodes, sources and elements a circuit has, which
node each element port connects to, and every parameter's SI value. Its
:meth:`Netlist.parameters` table names every continuous parameter by path
(``elements.relief.cracking_pressure``, ``nodes.S.volume``, ``sources.supply``,
``fluid.bulk_modulus``) so that a sweep axis, a sensitivity or a fit can
address it, and :meth:`Netlist.build` makes the :class:`~.circuit.Circuit`
from values that may be traced. The configuration face reads a netlist from a
``[circuit]`` TOML table; nothing here knows about files.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import equinox as eqx
import jax.numpy as jnp

from ..components.actuators.cylinder import DoubleActingCylinder
from ..components.circuit import (
    CheckValve,
    CompensatedPump,
    CounterbalanceValve,
    CylinderActuator,
    DirectionalValve,
    FixedDisplacementPump,
    FixedOrifice,
    Fluid,
    GasAccumulator,
    HydraulicMotor,
    Line,
    Node,
    PressureSource,
    ReliefValve,
)
from ..components.circuit.feedback import SensedController
from ..components.controllers.feedback_linearising import FeedbackLinearisingController
from ..components.controllers.nominal import NominalPlant
from ..components.controllers.pid import PIDController
from ..components.controllers.singular_perturbation import SingularPerturbationController
from ..components.inputs.constant import Constant
from ..components.inputs.piecewise_linear import PiecewiseLinearSignal
from ..components.inputs.sine import Sine
from ..components.loads.mass_spring_damper import MassSpringDamper
from ..components.loads.rotary_inertia import RotaryInertia
from ..components.supply import Supply
from ..components.valves.proportional import UnifiedProportionalValve
from .._checks import ParameterError
from .base import AbstractSystem
from .circuit import Circuit

class _Needed:
    def __repr__(self):
        return "NEEDED"


#: Marker for a parameter without a default (the netlist must give it). A
#: default of ``None`` marks an optional parameter that changes the element's
#: structure when given (a relief valve's poppet lag).
NEEDED = _Needed()


@dataclasses.dataclass(frozen=True)
class Kind:
    """An element kind: its class (for the port roles), its parameters
    (name → (SI unit, default or NEEDED, what it is)), its static options
    (name → (type, default)) and the constructor."""

    cls: type
    parameters: Mapping[str, tuple[str, object, str]]
    make: Callable
    static: Mapping[str, tuple[type, object]] = dataclasses.field(default_factory=dict)

    @property
    def port_roles(self) -> tuple[str, ...]:
        return self.cls.port_roles


#: Command signals of a directional valve, by ``kind``.
SIGNALS: dict[str, tuple[Mapping[str, tuple[str, float | None, str]], Callable]] = {
    "constant": ({"value": ("m", NEEDED, "spool position")}, lambda v: Constant(v["value"])),
    "sine": ({"amplitude": ("m", NEEDED, "spool amplitude"),
              "frequency": ("Hz", NEEDED, "frequency"),
              "phase": ("rad", 0.0, "phase"),
              "offset": ("m", 0.0, "offset")},
             lambda v: Sine(v["amplitude"], v["frequency"], v["phase"], v["offset"])),
    "step": ({"value": ("m", NEEDED, "spool position after the step"),
              "time": ("s", 0.0, "time the ramp starts"),
              "rise_time": ("s", 1.0e-3, "ramp duration (a step with a finite slope)")},
             lambda v: PiecewiseLinearSignal(
                 jnp.stack([v["time"], v["time"] + v["rise_time"]]),
                 jnp.stack([0.0 * v["value"], v["value"]]))),
}


def _directional(ports, v, static, fluid, command):
    valve = UnifiedProportionalValve(
        v["flow_coefficient"], v["spool_stroke"],
        jnp.stack([v["lap_PA"], v["lap_PB"]], axis=-1),
        jnp.stack([v["lap_AT"], v["lap_BT"]], axis=-1), v["transition_pressure"])
    return DirectionalValve(ports, valve, command)


def _cylinder(ports, v, static, fluid, command):
    cyl = DoubleActingCylinder(
        jnp.stack([v["area_A"], v["area_B"]], axis=-1),
        jnp.stack([v["volume_A"], v["volume_B"]], axis=-1), v["stroke"], None,
        v["leakage_coefficient"], v["coulomb_friction"], v["viscous_friction"],
        v["friction_velocity"], v["stribeck_friction"], v["stribeck_velocity"],
        constant_volume=static["constant_volume"])
    return CylinderActuator(ports, cyl, MassSpringDamper(v["mass"], v["damping"], v["stiffness"]),
                            Constant(v["force"]), v["initial_position"], v["initial_velocity"])


def _motor(ports, v, static, fluid, command):
    return HydraulicMotor(ports, v["displacement"], RotaryInertia(v["inertia"], v["damping"]),
                          v["leakage_coefficient"], v["friction_torque"], v["friction_speed"],
                          Constant(v["load_torque"]), v["initial_speed"])


KINDS: dict[str, Kind] = {
    "orifice": Kind(FixedOrifice, {
        "flow_coefficient": ("m^3/(s Pa^0.5)", NEEDED, "K = C_d A √(2/ρ)"),
        "transition_pressure": ("Pa", 0.0, "laminar-transition pressure")},
        lambda p, v, s, f, c: FixedOrifice(p, v["flow_coefficient"], v["transition_pressure"])),
    "directional_valve": Kind(DirectionalValve, {
        "flow_coefficient": ("m^2.5/kg^0.5", NEEDED, "α = C_d w √(2/ρ)"),
        "spool_stroke": ("m", NEEDED, "L, spool travel to full opening"),
        "lap_PA": ("m", 0.0, "ε_1S, lap of the P→A land (> 0 underlap)"),
        "lap_PB": ("m", 0.0, "ε_2S, lap of the P→B land"),
        "lap_AT": ("m", 0.0, "ε_1R, lap of the A→T land"),
        "lap_BT": ("m", 0.0, "ε_2R, lap of the B→T land"),
        "transition_pressure": ("Pa", 0.0, "laminar-transition pressure")}, _directional),
    "check_valve": Kind(CheckValve, {
        "flow_coefficient": ("m^3/(s Pa^0.5)", NEEDED, "K, fully open"),
        "cracking_pressure": ("Pa", 0.0, "p_c"),
        "opening_range": ("Pa", 1.0e5, "Δp_o from cracking to fully open")},
        lambda p, v, s, f, c: CheckValve(p, v["flow_coefficient"], v["cracking_pressure"],
                                         v["opening_range"])),
    "relief_valve": Kind(ReliefValve, {
        "cracking_pressure": ("Pa", NEEDED, "p_c"),
        "flow_gradient": ("m^3/(s Pa)", NEEDED, "G = ∂Q/∂P above cracking"),
        "time_constant": ("s", None, "τ of the poppet lag (absent: quasi-static)")},
        lambda p, v, s, f, c: ReliefValve(p, v["cracking_pressure"], v["flow_gradient"],
                                          v.get("time_constant"))),
    "counterbalance_valve": Kind(CounterbalanceValve, {
        "flow_coefficient": ("m^3/(s Pa^0.5)", NEEDED, "K, relief path fully open"),
        "setting": ("Pa", NEEDED, "p_set"),
        "pilot_ratio": ("1", NEEDED, "r"),
        "opening_range": ("Pa", 1.0e6, "Δp_o"),
        "check_coefficient": ("m^3/(s Pa^0.5)", None, "K_c (absent: K)"),
        "check_cracking_pressure": ("Pa", 2.0e5, "p_c of the integral check")},
        lambda p, v, s, f, c: CounterbalanceValve(
            p, v["flow_coefficient"], v["setting"], v["pilot_ratio"], v["opening_range"],
            v.get("check_coefficient"), v["check_cracking_pressure"])),
    "fixed_pump": Kind(FixedDisplacementPump, {
        "displacement": ("m^3/rad", NEEDED, "D (per radian; cm^3/rev converts)"),
        "speed": ("rad/s", NEEDED, "ω (rpm converts)"),
        "leakage_coefficient": ("m^3/(s Pa)", 0.0, "C_l")},
        lambda p, v, s, f, c: FixedDisplacementPump(p, v["displacement"], v["speed"],
                                                    v["leakage_coefficient"])),
    "compensated_pump": Kind(CompensatedPump, {
        "max_displacement": ("m^3/rad", NEEDED, "D_max"),
        "speed": ("rad/s", NEEDED, "ω"),
        "compensator_pressure": ("Pa", NEEDED, "p_set"),
        "regulation_range": ("Pa", NEEDED, "Δp_r"),
        "time_constant": ("s", NEEDED, "τ of the displacement"),
        "leakage_coefficient": ("m^3/(s Pa)", 0.0, "C_l"),
        "initial_fraction": ("1", 1.0, "ε(t0)")},
        lambda p, v, s, f, c: CompensatedPump(
            p, v["max_displacement"], v["speed"], v["compensator_pressure"],
            v["regulation_range"], v["time_constant"], v["leakage_coefficient"],
            v["initial_fraction"])),
    "accumulator": Kind(GasAccumulator, {
        "gas_volume": ("m^3", NEEDED, "V_0"),
        "precharge_pressure": ("Pa", NEEDED, "p_0"),
        "polytropic_exponent": ("1", 1.4, "n"),
        "atmospheric_pressure": ("Pa", 101325.0, "p_a"),
        "precharge_width": ("Pa", 1.0e4, "w, smoothing of the precharge floor")},
        lambda p, v, s, f, c: GasAccumulator(p, v["gas_volume"], v["precharge_pressure"],
                                             v["polytropic_exponent"], v["atmospheric_pressure"],
                                             v["precharge_width"])),
    "line": Kind(Line, {
        "length": ("m", NEEDED, "ℓ"),
        "diameter": ("m", NEEDED, "d, bore"),
        "viscosity": ("Pa s", 0.03, "μ, dynamic viscosity")},
        lambda p, v, s, f, c: Line(p, f, v["length"], v["diameter"], v["viscosity"],
                                   s["segments"]),
        static={"segments": (int, 4)}),
    "cylinder": Kind(CylinderActuator, {
        "area_A": ("m^2", NEEDED, "A_1, cap-side area"),
        "area_B": ("m^2", NEEDED, "A_2, rod-side area"),
        "volume_A": ("m^3", NEEDED, "V_10, chamber A at mid-stroke with its fittings"),
        "volume_B": ("m^3", NEEDED, "V_20"),
        "stroke": ("m", NEEDED, "S"),
        "leakage_coefficient": ("m^3/(s Pa)", 0.0, "R_ip"),
        "coulomb_friction": ("N", 0.0, "μ"),
        "viscous_friction": ("N s/m", 0.0, "b_f"),
        "friction_velocity": ("m/s", 0.0, "v_s"),
        "stribeck_friction": ("N", 0.0, "ΔF_s, breakaway friction above μ"),
        "stribeck_velocity": ("m/s", 0.01, "v_st, Stribeck velocity"),
        "mass": ("kg", NEEDED, "m, piston plus load"),
        "damping": ("N s/m", 0.0, "b, load damping"),
        "stiffness": ("N/m", 0.0, "k, load stiffness"),
        "force": ("N", 0.0, "constant external force along +x_p (gravity: −m g)"),
        "initial_position": ("m", 0.0, "x_p(t0) from mid-stroke"),
        "initial_velocity": ("m/s", 0.0, "v_p(t0)")}, _cylinder,
        static={"constant_volume": (bool, False)}),
    "motor": Kind(HydraulicMotor, {
        "displacement": ("m^3/rad", NEEDED, "D"),
        "inertia": ("kg m^2", NEEDED, "J, motor plus load"),
        "damping": ("N m s/rad", 0.0, "b"),
        "leakage_coefficient": ("m^3/(s Pa)", 0.0, "C_l"),
        "friction_torque": ("N m", 0.0, "T_c"),
        "friction_speed": ("rad/s", 0.0, "ω_s"),
        "load_torque": ("N m", 0.0, "constant load torque against +ω"),
        "initial_speed": ("rad/s", 0.0, "ω(t0)")}, _motor),
}

#: Parameters of the circuit's fluid (and of a node's own fluid, if it has one).
FLUID = {"bulk_modulus": ("Pa", NEEDED, "β"), "density": ("kg/m^3", 870.0, "ρ"),
         "air_content": ("1", 0.0, "X_air, entrained air"),
         "air_pressure_floor": ("Pa", 1.0e5, "P_floor of the air law"),
         "vapour_pressure": ("Pa", -1.0e5, "cavitation floor (gauge); \"none\" for no floor")}
NODE = {"volume": ("m^3", 0.0, "the node's own volume"),
        "initial_pressure": ("Pa", NEEDED, "P(t0)")}


#: The nominal-plant and error-dynamics parameters of the model-based controllers.
_MODEL_BASED = {
    "supply_pressure": ("Pa", NEEDED, "P_S the controller assumes"),
    "return_pressure": ("Pa", 0.0, "P_R the controller assumes"),
    "natural_frequency": ("rad/s", NEEDED, "ω_n of the error dynamics (5.16)"),
    "damping_ratio": ("1", NEEDED, "ζ of the error dynamics (5.16)"),
}
#: Feedback controllers of a directional valve, by ``kind``: their parameters.
#: The singular-perturbation and feedback-linearising controllers' nominal
#: plant (everything but β) is the circuit's own cylinder and valve, with the
#: supply pressure the controller assumes (k_p = ω_n², k_v = 2ζω_n, eq. 5.16);
#: the PID controller (with velocity feed-forward) carries its error integral
#: as the circuit state ``valve.z``.
CONTROLLERS: dict[str, Mapping[str, tuple[str, object, str]]] = {
    "singular_perturbation": {
        **_MODEL_BASED,
        "force_gain": ("m^2/(N s)", NEEDED, "K of eq. (5.11)"),
        "command_limit": ("m", NEEDED, "largest |x_v| commanded"),
    },
    "feedback_linearising": {
        **_MODEL_BASED,
        "force_rate": ("1/s", NEEDED, "λ, the rate of the force error"),
        "nominal_bulk_modulus": ("Pa", NEEDED, "β_nom built into the law"),
        "command_limit": ("m", NEEDED, "largest |x_v| commanded"),
    },
    "pid": {
        "proportional_gain": ("1", NEEDED, "K_P"),
        "integral_gain": ("1/s", 0.0, "K_I"),
        "derivative_gain": ("s", 0.0, "K_D"),
        "feedforward_gain": ("s", 0.0, "velocity feed-forward 1/G_v"),
        "command_limit": ("m", NEEDED, "largest |x_v| commanded"),
    },
}
#: Reference signals of a tracking controller, by ``kind``.
REFERENCES = {
    "sine": ({"amplitude": ("m", NEEDED, "amplitude of x_d"),
              "frequency": ("Hz", NEEDED, "frequency of x_d"),
              "phase": ("rad", 0.0, "phase of x_d"),
              "offset": ("m", 0.0, "offset of x_d")},
             lambda v: Sine(v["amplitude"], v["frequency"], v["phase"], v["offset"])),
}


@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """A feedback controller of one directional valve: its kind, the cylinder it
    positions, its SI values and its reference signal."""

    kind: str
    actuator: str
    values: Mapping[str, float]
    reference: str
    reference_values: Mapping[str, float]


@dataclasses.dataclass(frozen=True)
class ElementSpec:
    """One element: its kind, the node at each port role, its SI values, its
    static options and (for a directional valve) its command signal kind."""

    kind: str
    ports: Mapping[str, str]
    values: Mapping[str, float]
    static: Mapping[str, object] = dataclasses.field(default_factory=dict)
    command: str | None = None
    command_values: Mapping[str, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class Netlist:
    """A circuit as data; see the module docstring.

    Attributes:
        nodes: node name → {"volume", "initial_pressure", and optional fluid
            parameters that override the circuit's fluid}, SI.
        sources: source name → pressure [Pa].
        elements: element name → :class:`ElementSpec`.
        fluid: the circuit's fluid parameters (see :data:`FLUID`), SI.
        rated_pressure: [Pa].
        controllers: directional valve name → :class:`ControllerSpec`.
    """

    nodes: Mapping[str, Mapping[str, float]]
    sources: Mapping[str, float]
    elements: Mapping[str, ElementSpec]
    fluid: Mapping[str, float]
    rated_pressure: float
    controllers: Mapping[str, ControllerSpec] = dataclasses.field(default_factory=dict)

    def _groups(self):
        """Each group of continuous values: (path prefix, {name: value},
        name -> (SI unit, what it is)). Every path is ``prefix.name``."""
        yield "fluid", self.fluid, lambda k: (FLUID[k][0], f"fluid {FLUID[k][2]}")
        yield "sources", self.sources, lambda k: ("Pa", f"pressure of source {k}")
        for n, entries in self.nodes.items():
            yield (f"nodes.{n}", entries,
                   lambda k, n=n: ((NODE.get(k) or FLUID[k])[0],
                                   f"node {n}: {(NODE.get(k) or FLUID[k])[2]}"))
        for e, spec in self.elements.items():
            kind = KINDS[spec.kind]
            yield (f"elements.{e}", spec.values,
                   lambda k, e=e, spec=spec, kind=kind: (
                       kind.parameters[k][0], f"{spec.kind} {e}: {kind.parameters[k][2]}"))
            if spec.command is not None:
                params = SIGNALS[spec.command][0]
                yield (f"elements.{e}.command", spec.command_values,
                       lambda k, e=e, params=params: (params[k][0], f"{e} command: {params[k][2]}"))
        for valve, spec in self.controllers.items():
            params = CONTROLLERS[spec.kind]
            yield (f"controllers.{valve}", spec.values,
                   lambda k, valve=valve, spec=spec, params=params: (
                       params[k][0], f"{spec.kind} controller of {valve}: {params[k][2]}"))
            rparams = REFERENCES[spec.reference][0]
            yield (f"controllers.{valve}.reference", spec.reference_values,
                   lambda k, valve=valve, rparams=rparams: (
                       rparams[k][0], f"reference of {valve}: {rparams[k][2]}"))

    def parameters(self) -> dict[str, tuple[str, float, str]]:
        """Every continuous parameter by path → (SI unit, value in this netlist, what it is)."""
        table = {"circuit.rated_pressure": ("Pa", self.rated_pressure, "rated pressure")}
        for prefix, group, describe in self._groups():
            for k, val in group.items():
                unit, what = describe(k)
                table[f"{prefix}.{k}"] = (unit, val, what)
        return table

    def switches(self) -> dict[str, tuple[bool, str]]:
        """Every on/off option of an element by path (``elements.cylinder.constant_volume``)
        → (value in this netlist, what it is): structural, so fixed for a whole sweep."""
        return {f"elements.{e}.{k}": (spec.static.get(k, default), f"{spec.kind} {e}: {k}")
                for e, spec in self.elements.items()
                for k, (typ, default) in KINDS[spec.kind].static.items() if typ is bool}

    def build(self, values: Mapping[str, object] | None = None) -> Circuit:
        """The circuit, with ``values`` (path → SI value, possibly traced; an on/off
        option of :meth:`switches` → a bool) replacing this netlist's values where
        given."""
        values = values or {}

        def get(path, default):
            return values.get(path, default)

        def given(prefix, group):
            return {k: get(f"{prefix}.{k}", x) for k, x in group.items()}

        fluid_values = given("fluid", self.fluid)
        try:
            fluid = Fluid(**fluid_values)
        except ParameterError as err:
            raise ParameterError(f"fluid: {err}") from None
        nodes = {}
        for n, entries in self.nodes.items():
            own = given(f"nodes.{n}", entries)
            node_fluid = {**fluid_values, **{k: v for k, v in own.items() if k in FLUID}}
            try:
                nodes[n] = Node(Fluid(**node_fluid), own["initial_pressure"],
                                own.get("volume", 0.0))
            except ParameterError as err:
                raise ParameterError(f"nodes.{n}: {err}") from None
        sources = {s: PressureSource(p) for s, p in given("sources", self.sources).items()}
        elements = {}
        for e, spec in self.elements.items():
            kind = KINDS[spec.kind]
            v = given(f"elements.{e}", spec.values)
            command = Constant(0.0)  # a controlled valve's command comes from its controller
            if spec.command is not None:
                _, make_signal = SIGNALS[spec.command]
                command = make_signal(given(f"elements.{e}.command", spec.command_values))
            ports = tuple(spec.ports[r] for r in kind.port_roles)
            try:
                static = {k: (bool(values.get(f"elements.{e}.{k}", spec.static.get(k, default)))
                              if typ is bool else spec.static.get(k, default))
                          for k, (typ, default) in kind.static.items()}
                elements[e] = kind.make(ports, v, static, fluid, command)
            except ParameterError as err:
                raise ParameterError(f"elements.{e}: {err}") from None
        controllers = {}
        for valve, spec in self.controllers.items():
            v = given(f"controllers.{valve}", spec.values)
            ref = REFERENCES[spec.reference][1](
                given(f"controllers.{valve}.reference", spec.reference_values))
            act, valve_el = elements[spec.actuator], elements[valve]
            if spec.kind == "pid":
                ctrl = PIDController(ref, v["proportional_gain"], v["integral_gain"],
                                     v["derivative_gain"], v["feedforward_gain"],
                                     v["command_limit"])
            else:
                nominal = NominalPlant.from_components(
                    valve_el.valve, act.cylinder, act.load,
                    Supply(v["supply_pressure"], v["return_pressure"]))
                if spec.kind == "feedback_linearising":
                    wn, zeta = v["natural_frequency"], v["damping_ratio"]
                    ctrl = FeedbackLinearisingController(
                        nominal, ref, wn**2, 2 * zeta * wn, v["force_rate"],
                        v["nominal_bulk_modulus"], v["command_limit"])
                else:
                    ctrl = SingularPerturbationController.from_bandwidth(
                        nominal, ref, v["natural_frequency"], v["damping_ratio"],
                        v["force_gain"], v["command_limit"])
            sensors = (f"{spec.actuator}.x_p", f"{spec.actuator}.v_p", *act.ports)
            controllers[valve] = SensedController(ctrl, sensors)
        return Circuit(nodes, elements, get("circuit.rated_pressure", self.rated_pressure),
                       sources, controllers)


    def system(self, values: Mapping[str, object] | None = None) -> "NetlistSystem":
        """The circuit as a system whose leaves are this netlist's values, addressed by
        the same paths as :meth:`parameters` (what a fit moves; see :class:`NetlistSystem`)."""
        flat = {path: v for path, (_, v, _) in self.parameters().items()}
        flat.update(values or {})
        tree: dict = {}
        for path, v in flat.items():
            *head, last = path.split(".")
            node = tree
            for key in head:
                node = node.setdefault(key, {})
            node[last] = v
        netlist = self
        return NetlistSystem(lambda leaves: netlist.build(leaves), tree)


def _flatten(tree, prefix=""):
    out = {}
    for k, v in tree.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, path + "."))
        else:
            out[path] = v
    return out


class NetlistSystem(AbstractSystem):
    """A netlist's circuit with every continuous value a leaf at its netlist path
    (``elements.relief.flow_gradient``, ``fluid.bulk_modulus``,
    ``elements.valve.command.amplitude``): the paths of :meth:`Netlist.parameters`,
    so that a :class:`~hydrajax.workflows.fitting.FitParameter` or a sensitivity
    names a value as the circuit file and the sweep axes do, even where one
    value sets several leaves of the built :class:`~.circuit.Circuit` (the fluid's
    β in every node). The circuit is built once per solve, inside the compiled
    program (:meth:`prepared`). Make one with :meth:`Netlist.system`."""

    build: Callable = eqx.field(static=True)
    values: dict

    def __getattr__(self, name):
        # the paths start at the groups: elements.relief... = values["elements"]["relief"]...
        values = self.__dict__.get("values")
        if values is not None and name in values:
            return values[name]
        raise AttributeError(name)

    def prepared(self) -> Circuit:
        return self.build(_flatten(self.values)).prepared()

    @property
    def state_names(self):
        return self.prepared().state_names

    @property
    def output_units(self) -> dict:
        return self.prepared().output_units

    def initial_state(self):
        return self.prepared().initial_state()

    def vector_field(self, t, y):
        return self.prepared().vector_field(t, y)

    def state_scale(self):
        return self.prepared().state_scale()

    def outputs(self, t, y):
        return self.prepared().outputs(t, y)

    def out_of_stroke(self, y):
        return self.prepared().out_of_stroke(y)

    def pressure_out_of_range(self, y, margin):
        return self.prepared().pressure_out_of_range(y, margin)

    @property
    def limit_labels(self):
        return self.prepared().limit_labels

    def limit_flags(self, y, margin):
        return self.prepared().limit_flags(y, margin)

    def default_pressure_margin(self):
        return self.prepared().default_pressure_margin()
