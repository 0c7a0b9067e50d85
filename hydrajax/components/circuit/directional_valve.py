"""4/3 directional control valve: any four-land valve of the thesis between ports P, T, A, B."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from ..inputs.base import AbstractSignal
from ..valves.base import AbstractValve
from .base import AbstractElement, scalars


class DirectionalValve(AbstractElement):
    """A four-land spool valve (the unified valve of eqs. 2.1–2.5 with four
    independent laps, the Chapter 4 servovalve with null leakage, eqs. 4.4–4.5,
    or any :class:`~hydrajax.components.AbstractValve`) whose P, T, A and B
    ports connect to circuit nodes. With the supply land of chamber i passing
    Q_S,i and its return land Q_R,i (``AbstractValve.land_flows``, with P_S
    and P_R the pressures at P and T):

        into A: Q_S,1 − Q_R,1    into B: Q_S,2 − Q_R,2
        into P: −(Q_S,1 + Q_S,2) into T: Q_R,1 + Q_R,2          (4.3)

    so the valve stores no fluid (its four flows sum to zero). Outputs: the
    spool x_v, the flows into A and B and out of P and into T, and the load
    flow Q_L = (Q_A − Q_B)/2, the thesis's (Q_1 + Q_2)/2 (Q_1 = Q_A, Q_2 = −Q_B).

    Attributes:
        ports: the nodes at (P, T, A, B).
        valve: the land model.
        command: the spool position (or, for a valve identified from current,
            the current) as a signal of time [m or A].
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    valve: AbstractValve
    command: AbstractSignal

    port_roles: ClassVar[tuple[str, ...]] = ("P", "T", "A", "B")

    def land_flows(self, t, pressures):
        return self.valve.land_flows_between(self.command(t), pressures[2:4],
                                             pressures[0], pressures[1])

    def rates(self, t, pressures, z):
        q_s, q_r = self.land_flows(t, pressures)
        # the A and B flows as one vector subtraction, not two scalars: in the
        # fused right-hand side the scalar form cost about 15 % per evaluation
        return jnp.concatenate([scalars(-jnp.sum(q_s), jnp.sum(q_r)), q_s - q_r]), z

    def outputs(self, t, pressures, z):
        q_s, q_r = self.land_flows(t, pressures)
        q_a, q_b = q_s[0] - q_r[0], q_s[1] - q_r[1]
        return {"x_v": self.command(t), "Q_A": q_a, "Q_B": q_b, "Q_L": (q_a - q_b) / 2,
                "Q_P": jnp.sum(q_s), "Q_T": jnp.sum(q_r)}

    output_units: ClassVar[dict] = {"x_v": "m", "Q_A": "m^3/s", "Q_B": "m^3/s",
                                    "Q_L": "m^3/s", "Q_P": "m^3/s", "Q_T": "m^3/s"}
