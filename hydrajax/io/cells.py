"""One cell of a CSV record read as a finite number, with the place named on failure."""

from __future__ import annotations

import re

import numpy as np

# a value written by NumPy's repr (``np.float64(0.25)``) is read as its number
_NP_FLOAT = re.compile(r"^\s*np\.float(?:64|32)\((.*)\)\s*$")


def finite_number(text: str, path, line: int, column: str, error: type[Exception]) -> float:
    """``float(text)``, refusing unreadable and non-finite values with ``error``.

    The message names ``path``, ``line`` (1-based, header included) and
    ``column``, the text found and what was expected."""
    m = _NP_FLOAT.match(text)
    body = m.group(1) if m else text
    try:
        value = float(body)
    except ValueError:
        raise error(f"{path}, line {line}, column {column!r}: cannot read {text!r} "
                    "as a number") from None
    if not np.isfinite(value):
        raise error(f"{path}, line {line}, column {column!r}: {text!r} is not a finite "
                    "number (NaN or infinite values are not accepted; remove or repair "
                    "the row)")
    return value
