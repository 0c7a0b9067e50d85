"""Abstract system: an assembled right-hand side with its derived outputs."""

import abc

import equinox as eqx
import jax.numpy as jnp

#: Default pressure margin as a fraction of the system's pressure range
#: (P_S − P_R, or a circuit's rated pressure); see ``default_pressure_margin``.
DEFAULT_PRESSURE_MARGIN_FRACTION = 0.1


class AbstractSystem(eqx.Module):
    """A system of ODEs y' = f(t, y) assembled from components.

    Concrete systems define the state layout (``state_names``), a
    characteristic magnitude per state (``state_scale``, used by the kernel to
    integrate in scaled units so that one rtol/atol fits positions and
    pressures alike), the initial state, derived outputs and the failure
    conditions the kernel watches for.
    """

    state_names: eqx.AbstractClassVar[tuple[str, ...]]

    def prepared(self) -> "AbstractSystem":
        """The system ready to integrate (default: itself).

        The kernels call this once per solve, inside the compiled program, so a
        system can precompute what depends on its parameters only (e.g. the
        response of a lag to its input signal) and a fit that changes a
        parameter gets it recomputed."""
        return self

    @abc.abstractmethod
    def initial_state(self):
        """y(t0) in SI units."""

    @abc.abstractmethod
    def vector_field(self, t, y):
        """dy/dt in SI units."""

    @abc.abstractmethod
    def state_scale(self):
        """Characteristic magnitude of each state, same shape as y."""

    @abc.abstractmethod
    def outputs(self, t, y):
        """Derived quantities at (t, y): dict of scalars in SI units."""

    @abc.abstractmethod
    def out_of_stroke(self, y):
        """True where the piston has left the stroke."""

    @abc.abstractmethod
    def pressure_out_of_range(self, y, margin):
        """True where a chamber pressure has left [P_R − margin, P_S + margin]."""

    @property
    def limit_labels(self) -> tuple[str, ...]:
        """Names of the limits :meth:`limit_flags` checks, one per flag (none by
        default: a hand-written plant's status says all there is)."""
        return ()

    def limit_flags(self, y, margin):
        """Which named limit state ``y`` breaks (bool array, one per label)."""
        return jnp.zeros((0,), bool)

    def default_pressure_margin(self):
        """The kernel's pressure margin when the caller gives none [Pa]:
        0.1·(P_S − P_R) of the system's ``supply``, or no margin check (∞) for
        a system without one."""
        supply = getattr(self, "supply", None)
        if supply is None:
            return jnp.inf
        return DEFAULT_PRESSURE_MARGIN_FRACTION * supply.pressure_difference


class AbstractPlantWrapper(AbstractSystem):
    """A system built around a wrapped ``plant`` (extra states, extra outputs or
    time-varying parameters). The end stops, the pressure range and the supply
    are the plant's, evaluated on the plant's part of the state
    (:meth:`plant_state`)."""

    plant: eqx.AbstractVar[AbstractSystem]

    def plant_state(self, y):
        """The plant's states within ``y`` (all of them unless overridden)."""
        return y

    def out_of_stroke(self, y):
        return self.plant.out_of_stroke(self.plant_state(y))

    def pressure_out_of_range(self, y, margin):
        return self.plant.pressure_out_of_range(self.plant_state(y), margin)

    @property
    def supply(self):
        """The plant's supply (the kernel's default pressure margin)."""
        return self.plant.supply
