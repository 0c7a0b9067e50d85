"""A hydraulic circuit: nodes and elements assembled into one system.

State layout (``state_names``): the pressure of every node, in the order the
nodes were given, then every element's internal states in the order the
elements were given, named ``"element.state"`` (``"cylinder.x_p"``), then the
controllers' states (a PID controller's error integral ``"valve.z"``). Each node
obeys continuity with every connected element (see
:mod:`hydrajax.components.circuit.base`):

    (V_i/β_i(P_i) + C_i(P_i)) dP_i/dt = Σ_elements q_into_i          (2.7)

where V_i is the node's own volume plus what its elements hold (a cylinder
chamber's V_i0 + d_i A_i x_p, eq. 2.8, half a line segment). A node at its
fluid's vapour pressure stops falling (cavitation: the liquid column breaks).
"""

from __future__ import annotations

from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._checks import ParameterError, _concrete
from ..components.circuit.base import AbstractElement, scalars
from ..components.circuit.directional_valve import DirectionalValve
from ..components.circuit.feedback import SensedController
from ..components.inputs.constant import Constant
from ..components.circuit.node import Node, PressureSource
from .base import DEFAULT_PRESSURE_MARGIN_FRACTION, AbstractSystem
from ..components.circuit.cylinder import VELOCITY_SCALE_RATE


class CircuitError(ValueError):
    """A circuit's structure is inconsistent (an unknown node, a port not
    connected, a node without volume)."""


class Circuit(AbstractSystem):
    """Nodes, fixed-pressure sources and elements, as one system of ODEs.

    Attributes:
        nodes: the lumped volumes by name (their pressures are states).
        sources: the fixed-pressure nodes by name (supply lines, tank).
        elements: the elements by name, each naming the node of each port.
        controllers: feedback controllers by the name of the directional valve
            they command (:class:`SensedController`); a tracking controller adds
            the outputs ``valve.reference`` and ``valve.tracking_error`` (the
            first sensor minus x_d) [m].
        rated_pressure: the circuit's design pressure [Pa] (> 0): pressure
            states are integrated scaled by it, and a node above it by more
            than the kernel's margin (default 10 % of it) stops the solve with
            the status ``pressure_out_of_range``.
    """

    nodes: dict[str, Node]
    sources: dict[str, PressureSource]
    elements: dict[str, AbstractElement]
    rated_pressure: ArrayLike
    controllers: dict[str, SensedController]
    node_order: tuple[str, ...] = eqx.field(static=True)
    source_order: tuple[str, ...] = eqx.field(static=True)
    element_order: tuple[str, ...] = eqx.field(static=True)
    port_index: tuple[tuple[int, ...], ...] = eqx.field(static=True)
    state_slices: tuple[tuple[int, int], ...] = eqx.field(static=True)
    sensor_index: dict[str, tuple[int, ...]] = eqx.field(static=True)
    controller_slices: dict[str, tuple[int, int]] = eqx.field(static=True)

    def __init__(self, nodes: Mapping[str, Node], elements: Mapping[str, AbstractElement],
                 rated_pressure, sources: Mapping[str, PressureSource] | None = None,
                 controllers: Mapping[str, SensedController] | None = None):
        sources = dict(sources or {})
        self.controllers = dict(controllers or {})
        self.node_order, self.source_order = tuple(nodes), tuple(sources)
        self.element_order = tuple(elements)
        self.nodes, self.sources, self.elements = dict(nodes), sources, dict(elements)
        self.rated_pressure = rated_pressure
        both = set(self.node_order) & set(self.source_order)
        if both:
            raise CircuitError(f"Circuit: {sorted(both)} named both as a node and as a source; "
                               "expected each name once")
        known = {n: i for i, n in enumerate(self.node_order + self.source_order)}
        index, slices, offset = [], [], len(self.node_order)
        for name, el in self.elements.items():
            ports = tuple(el.ports)
            if len(ports) != len(el.port_roles):
                raise CircuitError(
                    f"Circuit: element {name!r} ({type(el).__name__}) has ports {ports}; expected "
                    f"one node for each of its ports {el.port_roles}")
            for role, node in zip(el.port_roles, ports):
                if node not in known:
                    raise CircuitError(
                        f"Circuit: element {name!r} port {role!r} connects to {node!r}, which is "
                        f"neither a node {list(self.node_order)} nor a source "
                        f"{list(self.source_order)}")
            index.append(tuple(known[n] for n in ports))
            n_states = len(el.internal_state_names)
            slices.append((offset, offset + n_states))
            offset += n_states
        self.port_index, self.state_slices = tuple(index), tuple(slices)
        own = {}
        for valve, ctrl in self.controllers.items():
            own[valve] = (offset, offset + len(ctrl.internal_state_names))
            offset += len(ctrl.internal_state_names)
        self.controller_slices = own
        names = self.state_names
        sensors = {}
        for valve, ctrl in self.controllers.items():
            if not isinstance(self.elements.get(valve), DirectionalValve):
                raise CircuitError(f"Circuit: controller for {valve!r}: expected the name of a "
                                   "directional valve of the circuit (the element it commands)")
            unknown = [s for s in ctrl.sensors if s not in names]
            if unknown:
                raise CircuitError(f"Circuit: controller for {valve!r}: sensors {unknown} are not "
                                   f"states of the circuit ({', '.join(names)})")
            sensors[valve] = tuple(names.index(s) for s in ctrl.sensors)
        self.sensor_index = sensors
        self._check_nodes()

    def _check_nodes(self):
        """Every node is connected and has fluid in it at the initial state."""
        connected = {i for ports in self.port_index for i in ports}
        for i, name in enumerate(self.node_order):
            if i not in connected:
                raise CircuitError(f"Circuit: node {name!r} is connected to no element; "
                                   "expected at least one element port on it")
        if any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(self)):
            return  # rebuilt inside a compiled program from checked values
        try:
            volumes = np.asarray(self.node_volumes(self.initial_state()), float)
        except (ValueError, TypeError):
            volumes = None  # batched parameters: the sweep's builder checks each scenario
        if volumes is None or volumes.shape != (len(self.node_order),):
            volumes = ()
        for name, v in zip(self.node_order, volumes):
            if not np.all(v > 0):
                raise CircuitError(
                    f"Circuit: node {name!r} has volume {v.min():g} m³ (its own plus what its "
                    "elements hold); expected > 0: give the node a volume [m³]")
        rp = _concrete(self.rated_pressure)
        if rp is not None and not np.all(rp > 0):
            raise ParameterError(f"Circuit(rated_pressure={rp}): rated_pressure [Pa] must be > 0")

    # -- layout ---------------------------------------------------------------

    @property
    def state_names(self) -> tuple[str, ...]:
        names = list(self.node_order)
        for name in self.element_order:
            names += [f"{name}.{s}" for s in self.elements[name].internal_state_names]
        for valve, ctrl in self.controllers.items():
            names += [f"{valve}.{s}" for s in ctrl.internal_state_names]
        return tuple(names)

    @property
    def state_units(self) -> tuple[str, ...]:
        units = ["Pa"] * len(self.node_order)
        for name in self.element_order:
            units += list(self.elements[name].internal_state_units)
        for ctrl in self.controllers.values():
            units += list(ctrl.internal_state_units)
        return tuple(units)

    def state_index(self, name: str) -> int:
        """Position of state ``name`` in y."""
        names = self.state_names
        if name not in names:
            raise KeyError(f"Circuit: no state {name!r}; the states are {list(names)}")
        return names.index(name)

    def _element(self, t, y, name):
        """The element, with its command from its controller if it has one."""
        el = self.elements[name]
        if name in self.controllers:
            a, b = self.controller_slices[name]
            u = self.controllers[name].command(t, self._measurement(y, name), y[a:b])
            el = eqx.tree_at(lambda e: e.command, el, Constant(u))
        return el

    def _measurement(self, y, valve):
        return jnp.stack([y[i] for i in self.sensor_index[valve]])

    def _element_state(self, y, k):
        a, b = self.state_slices[k]
        return y[a:b]

    # -- AbstractSystem ---------------------------------------------------------

    def initial_state(self):
        p0 = self._node_vector([self.nodes[n].initial_pressure for n in self.node_order])
        p_vec = self._pressure_vector(p0)
        parts = [p0]
        for k, name in enumerate(self.element_order):
            parts.append(self.elements[name].initial_internal_state(
                _take(p_vec, self.port_index[k])))
        for ctrl in self.controllers.values():
            parts.append(jnp.zeros((len(ctrl.internal_state_names),)))
        return jnp.concatenate(parts)

    def _pressure_vector(self, y):
        """The pressures of the nodes then the sources, as one vector."""
        n = len(self.node_order)
        if not self.source_order:
            return y[:n]
        return jnp.concatenate([y[:n], scalars(*(self.sources[s].pressure
                                                 for s in self.source_order))])

    def node_volumes(self, y):
        """V_i of every node [m³] at state y (own volume + what the elements hold)."""
        return self._volumes({k: self.elements[name].port_volumes(self._element_state(y, k))
                              for k, name in enumerate(self.element_order)})

    def _volumes(self, held):
        """V_i of every node [m³]: its own volume plus ``held``, the elements'
        per-port volumes by element position (see :meth:`_node_sum`)."""
        own = self._node_vector([self.nodes[m].volume for m in self.node_order])
        h = self._node_sum(held)
        return own if h is None else own + h

    @staticmethod
    def _node_vector(values):
        """Per-node values (one scalar per node, in node order) as a vector
        (:func:`~hydrajax.components.circuit.base.scalars`: no stack of scalars)."""
        return scalars(*values)

    def _placed(self, k, values):
        """Element k's per-port ``values`` as a vector over the nodes: its value
        at the node of each port, 0 at the nodes it does not touch (its source
        ports dropped). Consecutive ports on consecutive nodes are one slice."""
        n = len(self.node_order)
        at = [[j for j, i in enumerate(self.port_index[k]) if i == node] for node in range(n)]
        if any(len(ports) > 1 for ports in at):  # two ports on one node: summed in port order
            return jnp.stack([sum((values[j] for j in ports[1:]), values[ports[0]]) if ports
                              else jnp.zeros(()) for ports in at])
        pieces, i = [], 0
        while i < n:
            first = i
            if not at[i]:
                while i < n and not at[i]:
                    i += 1
                pieces.append(jnp.zeros((i - first,)))
                continue
            i += 1
            while i < n and at[i] and at[i][0] == at[i - 1][0] + 1:
                i += 1
            pieces.append(values[at[first][0]:at[first][0] + i - first])
        return pieces[0] if len(pieces) == 1 else jnp.concatenate(pieces)

    def _node_sum(self, contributions):
        """Σ of per-port values for every node, as a vector over the nodes:
        ``contributions`` maps element position k → values at its ports (or
        None); None when no element contributes. Each node's terms are added
        in element order, as a sum of scalars would add them (the zeros added
        at the nodes an element does not touch change no value)."""
        total = None
        for k, values in contributions.items():
            if values is not None:
                v = self._placed(k, values)
                total = v if total is None else total + v
        return total

    def _balance(self, t, y):
        """(net inflow, dP/dt per unit inflow), each a vector over the nodes, the
        flows into the sources (a list of scalars) and the elements' internal
        state rates."""
        n = len(self.node_order)
        p_vec = self._pressure_vector(y)
        flows, extra, held, rates = {}, {}, {}, []
        for k, name in enumerate(self.element_order):
            el = self._element(t, y, name)
            pk = _take(p_vec, self.port_index[k])
            zk = self._element_state(y, k)
            flows[k], dz = el.rates(t, pk, zk)
            extra[k] = el.port_compliances(pk)
            held[k] = el.port_volumes(zk)
            rates.append(dz)
        inflow = self._node_sum(flows)
        volume = self._volumes(held)
        fluids = [self.nodes[m].fluid for m in self.node_order]
        if not any(f.entrains_air for f in fluids):
            beta = self._node_vector([f.bulk_modulus for f in fluids])
        else:
            fluid = jax.tree.map(lambda *v: self._node_vector(v), *fluids)
            beta = fluid.effective_bulk_modulus(y[:n])
        stiffness = beta / volume  # dP/dt per unit net inflow: β_eff/V, or 1/(V/β_eff + C)
        c = self._node_sum(extra)
        if c is not None:
            with_c = np.array([any(extra[k] is not None and i in self.port_index[k]
                                   for k in extra) for i in range(n)])
            stiffness = jnp.where(with_c, 1.0 / (volume / beta + c), stiffness)
        to_sources = []
        for j in range(len(self.source_order)):
            q = [flows[k][jj] for k in flows for jj, i in enumerate(self.port_index[k])
                 if i == n + j]
            to_sources.append(sum(q[1:], q[0]) if q else jnp.zeros(()))
        return inflow, stiffness, to_sources, jnp.concatenate(rates) if rates else jnp.zeros((0,))

    def node_balance(self, t, y):
        """(inflow, compliance, element rates): the net flow into every node and
        source [m³/s], every node's total compliance V/β_eff + C [m³/Pa], and the
        internal state rates of the elements (concatenated)."""
        inflow, stiffness, to_sources, rates = self._balance(t, y)
        if to_sources:
            inflow = jnp.concatenate([inflow, jnp.stack(to_sources)])
        return inflow, 1.0 / stiffness, rates

    def vapour_pressures(self):
        return self._node_vector([self.nodes[m].fluid.vapour_pressure for m in self.node_order])

    def vector_field(self, t, y):
        inflow, stiffness, _, rates = self._balance(t, y)
        n = len(self.node_order)
        rate = stiffness * inflow
        if any(self.nodes[m].fluid.has_floor for m in self.node_order):
            rate = jnp.where((y[:n] <= self.vapour_pressures()) & (rate < 0), 0.0, rate)
        dp = rate
        own = [ctrl.internal_rates(t, self._measurement(y, valve),
                                   y[slice(*self.controller_slices[valve])])
               for valve, ctrl in self.controllers.items()]
        return jnp.concatenate([dp, rates, *own])

    def state_scale(self):
        n = len(self.node_order)
        parts = [jnp.full((n,), self.rated_pressure)]
        for name in self.element_order:
            parts.append(self.elements[name].internal_scale(self.rated_pressure))
        scale = jnp.concatenate(parts)
        # a controller's error integral: its tracked position's scale over
        # VELOCITY_SCALE_RATE (as IntegralActionSystem scales it)
        own = [jnp.full((len(ctrl.internal_state_names),),
                        scale[self.sensor_index[valve][0]] / VELOCITY_SCALE_RATE)
               for valve, ctrl in self.controllers.items()]
        return jnp.concatenate([scale, *own])

    def outputs(self, t, y):
        """Every node's pressure as ``"node.P"`` [Pa], every element's outputs
        as ``"element.name"``, the flow into every
        source as ``"source.Q_in"`` [m³/s], and ``"node.cavitating"`` (1.0 at the
        vapour pressure floor, else 0.0)."""
        n = len(self.node_order)
        out = {f"{m}.P": y[i] for i, m in enumerate(self.node_order)}
        p_vec = self._pressure_vector(y)
        for k, name in enumerate(self.element_order):
            el = self._element(t, y, name)
            pk = _take(p_vec, self.port_index[k])
            for key, value in el.outputs(t, pk, self._element_state(y, k)).items():
                out[f"{name}.{key}"] = value
        for valve, ctrl in self.controllers.items():
            if ctrl.tracks:
                xd = ctrl.controller.reference(t)
                out[f"{valve}.reference"] = xd
                out[f"{valve}.tracking_error"] = self._measurement(y, valve)[0] - xd
        _, _, to_sources, _ = self._balance(t, y)
        for s, q in zip(self.source_order, to_sources):
            out[f"{s}.Q_in"] = q
        cav = y[:n] <= self.vapour_pressures()
        for i, m in enumerate(self.node_order):
            out[f"{m}.cavitating"] = jnp.where(cav[i], 1.0, 0.0)
        return out

    @property
    def output_units(self) -> dict:
        units = {f"{m}.P": "Pa" for m in self.node_order}
        for name in self.element_order:
            for key, unit in type(self.elements[name]).output_units.items():
                units[f"{name}.{key}"] = unit
        for valve, ctrl in self.controllers.items():
            if ctrl.tracks:
                units |= {f"{valve}.reference": "m", f"{valve}.tracking_error": "m"}
        units |= {f"{s}.Q_in": "m^3/s" for s in self.source_order}
        units |= {f"{m}.cavitating": "1" for m in self.node_order}
        return units

    def out_of_stroke(self, y):
        flags = [self.elements[name].out_of_range(self._element_state(y, k))
                 for k, name in enumerate(self.element_order)]
        return jnp.any(jnp.stack(flags)) if flags else jnp.zeros((), bool)

    def pressure_out_of_range(self, y, margin):
        p = y[:len(self.node_order)]
        return jnp.any((p > self.rated_pressure + margin)
                       | (p < self.vapour_pressures() - margin))

    def default_pressure_margin(self):
        return DEFAULT_PRESSURE_MARGIN_FRACTION * self.rated_pressure

    @property
    def limit_labels(self) -> tuple[str, ...]:
        """``"NODE: above rated pressure"`` and ``"NODE: cavitating"`` for every
        node, ``"ELEMENT: out of stroke"`` for every element with a range (an
        actuator)."""
        labels = []
        for m in self.node_order:
            labels += [f"{m}: above rated pressure", f"{m}: cavitating"]
        for name in self.element_order:
            if self.elements[name].has_range:
                labels.append(f"{name}: out of stroke")
        return tuple(labels)

    def limit_flags(self, y, margin):
        flags = []
        for i, m in enumerate(self.node_order):
            fluid = self.nodes[m].fluid
            vapour = fluid.vapour_pressure
            flags += [y[i] > self.rated_pressure + margin,
                      (y[i] <= vapour + 1e-9 * jnp.abs(vapour)) if fluid.has_floor
                      else jnp.zeros((), bool)]
        for k, name in enumerate(self.element_order):
            el = self.elements[name]
            if el.has_range:
                flags.append(el.out_of_range(self._element_state(y, k)))
        return jnp.stack(flags) if flags else jnp.zeros((0,), bool)


def _take(vector, index):
    """``vector[index]`` for a static, non-empty tuple of indices, as slices of
    its contiguous runs joined by one concatenate (no stack of scalars: under
    vmap that puts the batch axis second, and the slices after it transpose
    back)."""
    runs, start = [], index[0]
    for a, b in zip(index, index[1:] + (None,)):
        if b != a + 1:
            runs.append(vector[start:a + 1])
            start = b
    return runs[0] if len(runs) == 1 else jnp.concatenate(runs)
