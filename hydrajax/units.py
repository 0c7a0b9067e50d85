"""Physical quantities: one pint registry for the whole package, and conversions to SI.

Every place that reads a quantity (configuration files, command-line options,
bench-file headers, figures that show psi or GPM) goes through this module, so
that a unit means the same everywhere. ``GPM`` is the US gallon per minute
(pint's ``gallon``), ``psi`` the pound-force per square inch.
"""

from __future__ import annotations

import functools
import math

import pint


@functools.lru_cache(maxsize=1)
def registry() -> pint.UnitRegistry:
    """The package's unit registry (one per process).

    Parsing pint's unit definitions takes about 0.3 s, a tenth of a short
    ``hydrajax run``; pint keeps the parsed definitions in its per-user cache
    folder, keyed by the definitions' content, and loads them in 0.02 s. Where
    that folder cannot be read or written (or holds a file another process is
    still writing), the definitions are parsed afresh: the same registry."""
    try:
        return pint.UnitRegistry(cache_folder=":auto:")
    except Exception:  # an unwritable folder (OSError) or a partial file (pickle's errors)
        return pint.UnitRegistry()


def same_unit(a: str, b: str) -> bool:
    """Whether units ``a`` and ``b`` are the same unit (``"m^3/(s Pa)"`` and
    ``"m^3/s/Pa"``), not merely of one dimension (``"m"`` and ``"mm"`` are not)."""
    ureg = registry()
    try:
        return abs(float(ureg.Quantity(1.0, a).to(b).magnitude) - 1.0) < 1e-12
    except Exception:  # pint raises several unrelated types (undefined, incompatible)
        return False


class QuantityError(ValueError):
    """A value could not be read as a quantity in the expected unit."""


def to_si(value, unit: str) -> float:
    """``value`` (a number, taken as SI, or a string such as ``"137.9 bar"``) in ``unit``.

    Raises :class:`QuantityError` with what was expected."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise QuantityError(f"expected a number in {unit} or a string with units "
                            f"(got {value!r})")
    if isinstance(value, int | float):
        x = float(value)
    else:
        ureg = registry()
        try:
            q = ureg.Quantity(value)
        except Exception:  # pint raises several unrelated types for bad strings
            raise QuantityError(f"expected a number in {unit} or a string with units "
                                f"(could not read {value!r})") from None
        target = ureg.Unit(unit if unit != "1" else "dimensionless")
        if q.dimensionless and not isinstance(q.magnitude, int | float):
            raise QuantityError(f"could not read {value!r} as a quantity")
        try:
            x = float(q.to(target).magnitude)
        except pint.DimensionalityError:
            raise QuantityError(f"expected a quantity convertible to {unit} "
                                f"(got {value!r}, of dimension {q.dimensionality})") from None
    if not math.isfinite(x):
        raise QuantityError(f"expected a finite number (got {value!r})")
    return x


@functools.lru_cache(maxsize=None)
def factor(unit: str, to: str) -> float:
    """How many ``to`` one ``unit`` is: ``factor("psi", "Pa")`` = 6894.757…;
    ``factor("m^3/s", "gallon/minute")`` converts SI flow to GPM."""
    ureg = registry()
    return float(ureg.Quantity(1.0, unit).to(to).magnitude)


def unit_suffix(unit: str) -> str:
    """`` unit`` for printing after a number, or nothing for a dimensionless one
    (``"1"``, ``"-"`` or ``""``): ``f"{x:.4g}{unit_suffix('Pa')}"`` → ``"1.2e+06 Pa"``."""
    return "" if unit in ("", "1", "-") else f" {unit}"
