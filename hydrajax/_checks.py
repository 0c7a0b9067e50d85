"""Construction-time parameter checks.

Every component validates its parameters once, when it is built, and names the
class, the parameter, its value, its unit and the allowed range in the error.
Checks are skipped for traced values (inside ``jit``/``vmap``/``grad``), where
the object is being rebuilt from already-validated leaves.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import numpy as np


class ParameterError(ValueError):
    """A component parameter is outside its physical range."""


def _concrete(value) -> np.ndarray | None:
    if isinstance(value, jax.core.Tracer):
        return None
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


def check(
    owner: str,
    name: str,
    value,
    unit: str,
    ok: Callable[[np.ndarray], np.ndarray],
    allowed: str,
) -> None:
    """Raise :class:`ParameterError` unless ``ok(value)`` holds elementwise.

    ``owner`` is the class name, ``allowed`` a human description of the range
    (e.g. ``"> 0"``). Arrays are checked elementwise (batched parameters)."""
    arr = _concrete(value)
    if arr is None:
        return
    if not np.all(np.isfinite(arr)):
        raise ParameterError(
            f"{owner}({name}={_fmt(arr)}): {name} [{unit}] must be finite and {allowed}"
        )
    try:
        good = np.all(ok(arr))
    except jax.errors.TracerArrayConversionError:
        return  # the bound itself is traced: checked when built concretely
    if not good:
        raise ParameterError(
            f"{owner}({name}={_fmt(arr)}): {name} [{unit}] must be {allowed}"
        )


def positive(owner: str, name: str, value, unit: str) -> None:
    check(owner, name, value, unit, lambda a: a > 0, "> 0")


def nonnegative(owner: str, name: str, value, unit: str) -> None:
    check(owner, name, value, unit, lambda a: a >= 0, ">= 0")


def check_fields(module, *, positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = (),
                 pairs: tuple[str, ...] = (), pair_order: str = "(port 1, port 2)") -> None:
    """Sign and shape checks of an equinox module's fields, named after its class.

    Units come from the module's ``units`` table, so the message and the
    documented unit cannot drift apart. ``pairs`` are stacked two-element
    fields (``shape (..., 2)``) whose entries follow ``pair_order``."""
    owner = type(module).__name__
    units = module.units
    for field in positive:
        check(owner, field, getattr(module, field), units[field], lambda a: a > 0, "> 0")
    for field in nonnegative:
        check(owner, field, getattr(module, field), units[field], lambda a: a >= 0, ">= 0")
    for field in pairs:
        check(owner, field, getattr(module, field), units[field],
              lambda a: a.shape[-1:] == (2,), f"an array of shape (..., 2): {pair_order}")


def _fmt(arr: np.ndarray) -> str:
    if arr.ndim == 0:
        return f"{float(arr):.6g}"
    flat = arr.ravel()
    body = ", ".join(f"{v:.6g}" for v in flat[:6])
    return f"[{body}{', ...' if flat.size > 6 else ''}]"
