"""JSON as every hydrajax file writes it: strict (NaN and ±inf as ``null``), NumPy and
JAX numbers as plain numbers, arrays as lists, enums by name, paths as text."""

from __future__ import annotations

import enum
import json
import math
from pathlib import Path, PurePath

import numpy as np


def plain(x):
    """``x`` with every number, array, enum and path turned into JSON types
    (recursively); non-finite floats become ``None``."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    if isinstance(x, bool | str) or x is None:
        return x
    if isinstance(x, enum.Enum):
        return x.name
    if isinstance(x, PurePath):
        return str(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.bool_):
        return bool(x)
    if hasattr(x, "__array__"):  # NumPy and JAX arrays
        a = np.asarray(x)
        return plain(a.item() if a.ndim == 0 else a.tolist())
    raise TypeError(f"cannot write {type(x).__name__} to JSON: {x!r}")


def dumps(obj, indent: int = 1) -> str:
    """Strict JSON text of ``obj`` (see :func:`plain`), UTF-8 characters kept."""
    return json.dumps(plain(obj), indent=indent, ensure_ascii=False, allow_nan=False)


def write_json(path, obj, indent: int = 1) -> Path:
    """Write :func:`dumps` of ``obj`` (with a final newline) to ``path``; return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(obj, indent) + "\n")
    return path
