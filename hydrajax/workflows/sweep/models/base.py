"""Model builders: from a flat dictionary of SI parameter values to a system.

A sweep names one or more *models* (e.g. the full compressible system and the
incompressible simplified one). Each model is made by a builder, registered
under a name with :func:`register_model`. A builder declares the parameters it
reads (path, unit, default, range), so that a configuration can be validated
and converted to SI before anything is compiled, and builds the system from
values that may be traced (inside ``jit``/``vmap``/``jvp``).

A new model family is one new module that subclasses :class:`AbstractModelBuilder`
and decorates it with ``@register_model("name")``.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from ...._registry import Registry


class Derived(NamedTuple):
    """A derived per-scenario quantity: ``value`` [``unit``], what it is, and the
    symbol a person writes for it (``"f/f_h"``), used as the variable's
    ``long_name`` and in figure labels."""

    value: object
    unit: str
    description: str
    symbol: str


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One parameter a builder reads.

    Attributes:
        unit: SI unit, as a units-library string (``"m^3/(s Pa)"``); ``"1"`` for
            dimensionless numbers.
        description: what the parameter is (with its thesis symbol).
        default: value used when the configuration does not give one; ``None``
            marks an optional parameter that is absent unless given;
            :data:`REQUIRED` marks a parameter the configuration must give.
        kind: ``"float"`` (continuous, may be swept and differentiated) or
            ``"bool"`` (static: fixed for the whole configuration).
        lower: lower bound (SI), or ``None``.
        lower_inclusive: whether ``lower`` itself is allowed.
    """

    unit: str
    description: str
    default: object = None
    kind: str = "float"
    lower: float | None = None
    lower_inclusive: bool = False

    def allowed(self) -> str:
        if self.kind == "bool":
            return "true or false"
        if self.lower is None:
            return "a finite number"
        op = ">=" if self.lower_inclusive else ">"
        return f"{op} {self.lower:g} {self.unit}"

    def accepts(self, value) -> bool:
        if self.kind == "bool":
            return isinstance(value, bool)
        arr = np.asarray(value, float)
        if not np.all(np.isfinite(arr)):
            return False
        if self.lower is None:
            return True
        return bool(np.all(arr >= self.lower) if self.lower_inclusive else np.all(arr > self.lower))


#: Marker default for parameters that must be given.
REQUIRED = object()


class AbstractModelBuilder(abc.ABC):
    """Builds a system of one model family from SI parameter values.

    ``params`` maps parameter paths (``"cylinder.bulk_modulus"``) to values: Python
    floats or (possibly traced) JAX scalars for ``float`` parameters, Python
    bools for ``bool`` parameters. Absent optional parameters are absent keys.
    """

    #: Parameters read by this builder, by path.
    parameters: Mapping[str, ParamSpec]

    @abc.abstractmethod
    def build(self, params: Mapping[str, object]):
        """The system (an :class:`~hydrajax.systems.base.AbstractSystem`)."""

    @abc.abstractmethod
    def excitation_frequency(self, params: Mapping[str, object]):
        """The frequency [Hz] whose periods define the time grid."""

    def consistency_errors(self, params: Mapping[str, np.ndarray]) -> list[tuple[str, str]]:
        """Cross-parameter checks on concrete (batched, shape (n,)) values.

        Returns ``(path, message)`` pairs; empty when consistent."""
        return []

    def derived(self, params: Mapping[str, object]) -> dict[str, Derived]:
        """Derived per-scenario quantities by name."""
        return {}

    def cost_hint(self, params: Mapping[str, np.ndarray]) -> np.ndarray:
        """Relative cost per scenario (concrete, shape (n,)), used to order
        scenarios so that lanes in a vmapped chunk take similar solver steps."""
        return np.ones(max((np.size(v) for v in params.values()), default=1))


#: The model builders by name.
MODELS: Registry[AbstractModelBuilder] = Registry("model builder")
#: Class decorator: register a builder class (instantiated without arguments) under a name.
register_model = MODELS.register_class


def get_model(builder) -> AbstractModelBuilder:
    """The builder registered under the name ``builder``, or ``builder`` itself
    when it is a builder made for one configuration (a circuit)."""
    if isinstance(builder, AbstractModelBuilder):
        return builder
    return MODELS[builder]


model_names = MODELS.names
