"""Sweep model of any circuit: a :class:`~hydrajax.systems.netlist.Netlist` as a builder.

Unlike the registered families, a circuit builder is made per configuration
(``builder = "circuit"`` with a circuit file or an inline ``[circuit]``
table): its parameters are the netlist's, by path
(``elements.relief.cracking_pressure``), each defaulting to the value the
circuit gives, so that any of them can be an axis, a sensitivity or a fit
parameter. The time grid's period is the sine command of the element named by
the circuit's ``excitation``, or the circuit's ``period``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from ...._checks import ParameterError
from ....systems.circuit import CircuitError
from ....systems.netlist import Netlist
from .base import AbstractModelBuilder, Derived, ParamSpec


class CircuitModelBuilder(AbstractModelBuilder):
    """Builds the circuit of ``netlist`` from parameter values by path.

    Args:
        netlist: the circuit.
        source: where it came from (shown in logs: a file name or ``inline``).
        excitation: the directional valve whose sine command sets the period, or None.
        period: the period of the time grid [s] when there is no excitation.
    """

    def __init__(self, netlist: Netlist, source: str, excitation: str | None = None,
                 period: float | None = None):
        self.netlist, self.source = netlist, source
        self.excitation, self.period = excitation, period
        table = {path: ParamSpec(unit, what, value)
                 for path, (unit, value, what) in netlist.parameters().items()}
        table.update({path: ParamSpec("1", what, value, kind="bool")
                      for path, (value, what) in netlist.switches().items()})
        if excitation is None:
            table["circuit.period"] = ParamSpec("s", "period of the time grid", period, lower=0.0)
        self.parameters = table
        self._checked = {}  # consistency_errors by parameter values

    def __str__(self):
        return f"circuit {self.source}"

    def __repr__(self):
        return f"CircuitModelBuilder({self.source!r})"

    def canonical(self) -> dict:
        """JSON-serialisable form of everything that determines the results."""
        return {"circuit": dataclasses.asdict(self.netlist), "excitation": self.excitation,
                "period": self.period}

    def build(self, params: Mapping[str, object]):
        return self.netlist.build(params)

    def excitation_frequency(self, params):
        if self.excitation is not None:
            return params[f"elements.{self.excitation}.command.frequency"]
        return 1.0 / params["circuit.period"]

    def consistency_errors(self, params):
        # A sweep is validated when its configuration is read and again when it is
        # planned; building the circuit per scenario is most of that time (about
        # 20 ms each), so the answer for the same values is kept.
        key = tuple(sorted((k, v) if isinstance(v, bool) or v is None else
                           (k, np.asarray(v).dtype.str, np.shape(v), np.asarray(v).tobytes())
                           for k, v in params.items()))
        if key not in self._checked:
            self._checked[key] = self._consistency_errors(params)
        return self._checked[key]

    def _consistency_errors(self, params):
        if self.excitation is None and params.get("circuit.period") is None:
            return [("circuit.period", "expected the period of the time grid [s]: give the "
                                       "circuit an excitation (a valve with a sine command) "
                                       "or a period")]
        n = max((np.size(v) for v in params.values() if not isinstance(v, bool)), default=1)
        for i in range(n):
            one = {k: (v if isinstance(v, bool) or np.ndim(v) == 0 else float(np.asarray(v)[i]))
                   for k, v in params.items()}
            try:
                self.netlist.build(one)
            except (CircuitError, ParameterError) as err:
                return [("circuit", f"scenario {i}: {err}")]
        return []

    def derived(self, params):
        f = self.excitation_frequency(params)
        return {"excitation_frequency": Derived(f, "Hz", "frequency of the time grid's period",
                                                "f")}
