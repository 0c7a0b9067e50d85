"""Grid expansion: axes → scenarios (full product of axes, zipped within an axis)."""

from __future__ import annotations

import dataclasses

import numpy as np

from .spec import SweepSpec


@dataclasses.dataclass(frozen=True)
class Grid:
    """The expanded scenario grid.

    Attributes:
        shape: size of each axis, in axis order (C order: the last axis varies fastest).
        values: per swept path, the SI value of every scenario, shape (n,).
        index: per axis name, the axis index of every scenario, shape (n,).
    """

    shape: tuple[int, ...]
    values: dict
    index: dict

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=int))


def expand(spec: SweepSpec) -> Grid:
    """Expand ``spec.axes`` into per-scenario parameter values."""
    shape = tuple(a.size for a in spec.axes)
    grids = np.meshgrid(*[np.arange(s) for s in shape], indexing="ij") if shape else []
    values, index = {}, {}
    for axis, idx in zip(spec.axes, grids):
        flat = idx.ravel()
        index[axis.name] = flat
        for path, vals in zip(axis.paths, axis.values):
            values[path] = np.asarray(vals, float)[flat]
    return Grid(shape=shape, values=values, index=index)
