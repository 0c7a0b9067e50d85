"""Parameters of a system addressed by path (``elements.valve.command.value``)."""

from __future__ import annotations

import equinox as eqx


def _step(obj, key: str):
    if isinstance(obj, dict):
        if key not in obj:
            raise KeyError(f"no {key!r} here; expected one of: {', '.join(obj)}")
        return obj[key]
    if not hasattr(obj, key):
        fields = [f for f in getattr(obj, "__dataclass_fields__", {})]
        raise KeyError(f"{type(obj).__name__} has no {key!r}; expected one of: "
                       f"{', '.join(fields)}")
    return getattr(obj, key)


def get_path(system, path: str):
    """The leaf of ``system`` at ``path`` (attributes and dict keys, dot-separated)."""
    obj = system
    for i, key in enumerate(path.split(".")):
        try:
            obj = _step(obj, key)
        except KeyError as err:
            done = ".".join(path.split(".")[:i]) or "the system"
            raise KeyError(f"path {path!r}: at {done}: {err.args[0]}") from None
    return obj


def set_path(system, path: str, value):
    """``system`` with the leaf at ``path`` replaced by ``value``."""
    get_path(system, path)  # a clear error for a bad path
    keys = path.split(".")

    def where(s):
        obj = s
        for key in keys:
            obj = obj[key] if isinstance(obj, dict) else getattr(obj, key)
        return obj

    return eqx.tree_at(where, system, value)
