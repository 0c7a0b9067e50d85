"""Abstract circuit element: what an element between hydraulic nodes must say.

A circuit (``hydrajax.systems.Circuit``) is a set of nodes — lumped volumes of
fluid whose pressures are states, or fixed-pressure sources — and elements
connected to them by *ports*. Each element says, at time t, given the pressures
at its ports and its own internal states z:

* the flow it delivers into the node at each port [m³/s] (``rates``; negative
  where it takes fluid out), and dz/dt;
* the volume of fluid it holds in each port's node [m³] (``port_volumes``: a
  cylinder chamber, the end half of a line segment), which the node adds to its
  own volume; and
* an extra compliance dV/dP [m³/Pa] at each port (``port_compliances``: a gas
  accumulator), which the node adds to V/β.

Node i then obeys continuity (thesis eq. 2.7, generalised to any number of
connections):

    (V_i/β_i(P_i) + C_i(P_i)) dP_i/dt = Σ_elements q_into_i.

The sign convention is the same for every element: positive flow enters the
node. Every element is a final ``eqx.Module``; its parameters are leaves, so a
sweep axis, a sensitivity or a fit can address them by path
(``elements["relief"].cracking_pressure``).
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp


def scalars(*values):
    """The scalar ``values`` as one vector, by (1,)-reshapes joined by one
    concatenate. The same numbers as ``jnp.stack(values)``; under ``jax.vmap``
    a stack of scalars puts the batch axis second and every slice or sum
    against a batch-first array then transposes it back, a copy per use in
    each right-hand-side evaluation. Element rates are built with this."""
    return jnp.concatenate([jnp.reshape(jnp.asarray(v, float), (1,)) for v in values])


class AbstractElement(eqx.Module):
    """An element connected to circuit nodes by named ports.

    Subclasses declare ``port_roles`` (what each port is, e.g. ``("P", "T",
    "A", "B")``) and a static ``ports`` field naming the node each port connects
    to, in the same order."""

    #: What each port is, in the order of ``ports``.
    port_roles: ClassVar[tuple[str, ...]]
    #: The node each port connects to (static: the circuit's structure).
    ports: eqx.AbstractVar[tuple[str, ...]]

    @property
    def internal_state_names(self) -> tuple[str, ...]:
        """Names of the element's own states (none unless overridden)."""
        return ()

    @property
    def internal_state_units(self) -> tuple[str, ...]:
        return ()

    def initial_internal_state(self, pressures):
        """z(t0) in SI units, shape (len(internal_state_names),), given the
        initial pressures at the element's ports [Pa]."""
        return jnp.zeros((0,))

    def internal_scale(self, pressure_scale):
        """Characteristic magnitude of each internal state (for the kernel's
        scaled integration); ``pressure_scale`` is the circuit's rated pressure."""
        return jnp.zeros((0,))

    @abc.abstractmethod
    def rates(self, t, pressures, z):
        """(q, dz/dt): flow into the node at each port [m³/s], shape (n_ports,),
        and the internal state rates."""

    def port_volumes(self, z):
        """Fluid volume the element holds in each port's node [m³], or None
        (the default) for an element that holds none."""
        return None

    def port_compliances(self, pressures):
        """Extra compliance dV/dP at each port's node [m³/Pa], or None (the
        default) for an element that adds none."""
        return None

    def outputs(self, t, pressures, z) -> dict:
        """Derived quantities of this element (dict of scalars, SI)."""
        return {}

    output_units: ClassVar[dict] = {}

    #: Whether the element has a physical range (an actuator's end stops) that
    #: :meth:`out_of_range` checks.
    has_range: ClassVar[bool] = False

    def out_of_range(self, z):
        """True where an internal state has left its physical range (a piston
        past its end stop); never, unless overridden (with ``has_range``)."""
        return jnp.zeros((), bool)


class AbstractTwoPortElement(AbstractElement):
    """An element that passes one flow Q from its first port's node to its
    second's (an orifice, a check or relief valve, a pump): q = (−Q, +Q), and
    one output ``Q``. Subclasses give :meth:`flow` and, if they have internal
    states, :meth:`internal_rates`."""

    @abc.abstractmethod
    def flow(self, pressures, z):
        """Q [m³/s] from the first port's node to the second's, given the two
        port pressures [Pa] and the internal states z."""

    def internal_rates(self, t, pressures, z):
        """dz/dt (none unless overridden)."""
        return z

    def rates(self, t, pressures, z):
        q = self.flow(pressures, z)
        return scalars(-q, q), self.internal_rates(t, pressures, z)

    def outputs(self, t, pressures, z):
        return {"Q": self.flow(pressures, z)}

    output_units: ClassVar[dict] = {"Q": "m^3/s"}
