"""Hose or pipe as lumped segments with fluid inertia and laminar friction."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..._checks import check, check_fields
from .base import AbstractElement, scalars
from .fluid import Fluid


class Line(AbstractElement):
    """A line of length ℓ and bore d split into N equal segments (ℓ_s = ℓ/N,
    area A = πd²/4). Each segment k has a flow state Q_k (a → b), with inertance
    and Hagen–Poiseuille (laminar) resistance,

        (ρ ℓ_s/A) dQ_k/dt = p_{k−1} − p_k − R_s Q_k,   R_s = 128 μ ℓ_s/(π d⁴)

    and each of the N − 1 junctions inside the line has a pressure state with
    the volume of one segment, (A ℓ_s/β) dp_k/dt = Q_k − Q_{k+1}. The end half
    segments' volumes A ℓ_s/2 belong to the port nodes (``port_volumes``), so
    p_0 and p_N are the pressures at a and b (the lumped transmission-line model
    of Merritt, *Hydraulic Control Systems*, 1967, on lines; Watton, *Fluid Power
    Systems*, 1989). A line closed at one end and fed at constant pressure at
    the other has its lowest resonance at the quarter-wave frequency c/(4ℓ),
    c = √(β/ρ), approached as N grows; the lumped chain gives exactly
    f_1 = (c N/(π ℓ)) sin(π/(4N)).

    Attributes:
        ports: the nodes at (a, b).
        fluid: the fluid in the line (β, ρ).
        length: ℓ [m] (> 0).
        diameter: d, the bore [m] (> 0).
        viscosity: μ, dynamic viscosity [Pa·s] (>= 0).
        segments: N (static, >= 1).
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    fluid: Fluid
    length: ArrayLike
    diameter: ArrayLike
    viscosity: ArrayLike = 0.03
    segments: int = eqx.field(static=True, default=4)

    port_roles: ClassVar[tuple[str, ...]] = ("a", "b")
    units: ClassVar[dict] = {"length": "m", "diameter": "m", "viscosity": "Pa s"}

    def __check_init__(self):
        check_fields(self, positive=("length", "diameter"), nonnegative=("viscosity",))
        check("Line", "segments", self.segments, "1",
              lambda a: (a >= 1) & (a == np.round(a)), "an integer >= 1")

    @property
    def internal_state_names(self):
        n = self.segments
        return (tuple(f"Q_{k}" for k in range(1, n + 1))
                + tuple(f"p_{k}" for k in range(1, n)))

    @property
    def internal_state_units(self):
        return ("m^3/s",) * self.segments + ("Pa",) * (self.segments - 1)

    @property
    def area(self):
        return jnp.pi * self.diameter ** 2 / 4

    @property
    def segment_length(self):
        return self.length / self.segments

    def initial_internal_state(self, pressures):
        # at rest, the junction pressures interpolated between the ports'
        n = self.segments
        w = jnp.arange(1, n) / n
        return jnp.concatenate([jnp.zeros((n,)), pressures[0] + w * (pressures[1] - pressures[0])])

    def internal_scale(self, pressure_scale):
        n = self.segments
        # flow scale: the flow of a 1 m/s mean velocity
        return jnp.concatenate([jnp.full((n,), self.area * 1.0),
                                jnp.full((n - 1,), pressure_scale)])

    def rates(self, t, pressures, z):
        n = self.segments
        q, p_inside = z[:n], z[n:]
        p = jnp.concatenate([pressures[:1], p_inside, pressures[1:]])
        ls, a = self.segment_length, self.area
        resistance = 128.0 * self.viscosity * ls / (jnp.pi * self.diameter ** 4)
        dq = (p[:-1] - p[1:] - resistance * q) * a / (self.fluid.density * ls)
        beta = self.fluid.effective_bulk_modulus(p_inside)
        dp = beta / (a * ls) * (q[:-1] - q[1:])
        return scalars(-q[0], q[-1]), jnp.concatenate([dq, dp])

    def port_volumes(self, z):
        half = self.area * self.segment_length / 2
        return jnp.stack([half, half])

    def outputs(self, t, pressures, z):
        return {"Q_a": z[0], "Q_b": z[self.segments - 1]}

    output_units: ClassVar[dict] = {"Q_a": "m^3/s", "Q_b": "m^3/s"}
