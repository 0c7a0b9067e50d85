"""Configuration and model files: one way to read and check them (TOML, pydantic, pint).

Every file hydrajax reads as configuration — a sweep, a fit configuration, an
actuator study, a rig, a fitted or diagnosed ``model.toml`` — is a TOML file
checked against a pydantic model built from :class:`Strict` and
:func:`Quantity`. Every problem becomes one line of a :class:`ConfigError`:

    FILE: key.path: what was expected (got what was found)

Quantities are numbers (SI) or strings with units (``"2980 psi"``), converted to
SI with pint (:mod:`hydrajax.units`) before any range check.
"""

from __future__ import annotations

import enum
import functools
import tomllib
import typing
from pathlib import Path, PurePath
from typing import Annotated

import numpy as np
import pydantic
import tomli_w
from pydantic import ConfigDict

from ..units import QuantityError, to_si


class ConfigError(ValueError):
    """An invalid configuration or model file; each line names the file, the key path
    and what was expected."""


class Strict(pydantic.BaseModel):
    """Base of every file schema: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _quantity(unit, gt, ge, lt, le, value):
    try:
        x = to_si(value, unit)
    except QuantityError as err:
        raise ValueError(str(err)) from None
    shown = "1" if unit == "1" else unit
    for op, bound, ok in ((">", gt, lambda a, b: a > b), (">=", ge, lambda a, b: a >= b),
                          ("<", lt, lambda a, b: a < b), ("<=", le, lambda a, b: a <= b)):
        if bound is not None and not ok(x, bound):
            raise ValueError(f"expected {op} {bound:g} {shown} (got {value!r})")
    return x


def Quantity(unit: str, *, gt: float | None = None, ge: float | None = None,  # noqa: N802
             lt: float | None = None, le: float | None = None):
    """A float field given in SI or as a string with units, stored in SI ``unit``,
    with optional bounds (in ``unit``)."""
    check = functools.partial(_quantity, unit, gt, ge, lt, le)
    return Annotated[float, pydantic.BeforeValidator(check),
                     pydantic.WithJsonSchema({"type": ["number", "string"], "unit": unit})]


def read_toml(path) -> dict:
    """The parsed TOML file, or :class:`ConfigError` naming the file."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the file ({err.strerror})") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (expected TOML)") from None


def write_toml(path, data: dict, comment: str = "") -> Path:
    """Write ``data`` (numbers, arrays, strings, nested tables) as TOML, after
    ``comment`` lines (each written as ``# …``); NumPy values become plain ones."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    head = "".join(f"# {line}\n".replace("# \n", "#\n") for line in comment.splitlines())
    path.write_text(head + tomli_w.dumps(_toml_plain(data)))
    return path


def _toml_plain(x):
    """TOML types for ``x``: NumPy/JAX values as plain numbers or lists (NaN and inf
    kept: TOML has them), ``None`` entries of tables left out."""
    if isinstance(x, dict):
        return {str(k): _toml_plain(v) for k, v in x.items() if v is not None}
    if isinstance(x, list | tuple):
        return [_toml_plain(v) for v in x]
    if isinstance(x, bool | str | int | float):
        return x
    if isinstance(x, enum.Enum):
        return x.name
    if isinstance(x, PurePath):
        return str(x)
    if hasattr(x, "__array__") or isinstance(x, np.generic):
        a = np.asarray(x)
        return _toml_plain(a.item() if a.ndim == 0 else a.tolist())
    raise TypeError(f"cannot write {type(x).__name__} to TOML: {x!r}")


def format_loc(loc: tuple, root: type[pydantic.BaseModel]) -> tuple[str, type | None]:
    """``("axes", 0, "name")`` -> ``"axes[0].name"``, and the model class that holds the
    last key (to list the allowed keys); discriminator tags are dropped."""
    text = ""
    cls = root
    holder = None
    pending = None  # annotation awaiting a key/index/tag
    for part in loc:
        if pending is not None:
            origin = typing.get_origin(pending)
            args = [a for a in typing.get_args(pending) if a is not type(None)]
            if origin is Annotated:
                pending = args[0]
                origin = typing.get_origin(pending)
                args = [a for a in typing.get_args(pending) if a is not type(None)]
            if origin in (list, dict):
                text += f"[{part}]" if isinstance(part, int) else f".{part}"
                pending = args[-1]
                continue
            members = [a for a in args if isinstance(a, type) and issubclass(a, pydantic.BaseModel)]
            if len(members) > 1:  # tagged union: this part is the tag
                tagged = [m for m in members
                          if part in typing.get_args(m.model_fields["kind"].annotation)]
                cls = tagged[0] if tagged else None
                pending = None
                continue
            cls = members[0] if members else (pending if isinstance(pending, type)
                                              and issubclass(pending, pydantic.BaseModel) else None)
            pending = None
        holder = cls
        text += f".{part}" if text else str(part)
        if cls is None or not isinstance(part, str) or part not in cls.model_fields:
            cls = None
            continue
        pending = cls.model_fields[part].annotation
        cls = None
    return text, holder


def error_lines(err: pydantic.ValidationError, root: type[pydantic.BaseModel], file,
                prefix: str = "", also_allowed: tuple[str, ...] = ()) -> list[str]:
    """One ``FILE: key.path: message`` line per problem in ``err`` (``root`` validated the
    table at ``prefix``; ``also_allowed`` are keys of that table read elsewhere)."""
    lines = []
    for e in err.errors():
        loc, holder = format_loc(e["loc"], root)
        loc = prefix + loc if loc else prefix.rstrip(".") or "(top level)"
        if e["type"] == "extra_forbidden":
            allowed = sorted(holder.model_fields) if holder is not None else []
            if holder is root:
                allowed = sorted(set(allowed) | set(also_allowed))
            msg = "unknown key" + (f"; expected one of: {', '.join(allowed)}" if allowed else "")
        elif e["type"] == "missing":
            msg = "required key missing"
        elif e["type"] == "value_error":
            msg = e["msg"].removeprefix("Value error, ")
        else:
            msg = f"{e['msg']} (got {e['input']!r})"
        lines.append(f"{file}: {loc}: {msg}")
    return lines


M = typing.TypeVar("M", bound=pydantic.BaseModel)


def validate(schema: type[M], raw: dict, file, *, context: dict | None = None) -> M:
    """``raw`` checked against ``schema``, or one :class:`ConfigError` listing every
    problem as ``FILE: key.path: message``."""
    try:
        return schema.model_validate(raw, context=context)
    except pydantic.ValidationError as err:
        raise ConfigError("\n".join(error_lines(err, schema, file))) from None


def load(schema: type[M], path, *, context: dict | None = None) -> M:
    """:func:`read_toml` then :func:`validate`."""
    return validate(schema, read_toml(path), path, context=context)
