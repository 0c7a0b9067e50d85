"""What the sections of the benchmark suite share: the run's context and the registry.

A section is a function ``run(ctx, out)`` registered with :func:`section`: it reads
the sizes and the :class:`ch3.Grid` from ``ctx`` and writes its results into the
dict ``out`` (the suite's JSON). ``ORDER`` is the order the suite runs them in.
"""

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from hydrajax._registry import Registry

import ch3

#: The suite's sections, in the order they run (``--only`` picks some).
ORDER = ("ch3", "kernel", "lockstep", "levers", "saves", "scaling", "shard", "sweep", "ray",
         "fit", "actuator", "ch5", "diagnose", "circuit")


@dataclass(frozen=True)
class GridRun:
    """The Chapter 3 grid as the ch3 section ran it (for the sections that reuse it).

    Attributes:
        sc: the scenario rows (``ch3.scenarios``).
        steps_full, steps_simple: solver steps per scenario, full and simplified model.
        e_inf: e_∞ per scenario (batch).
        run_full_s, run_simple_s: warm run time of each model's batch [s].
        q_full: Q_L [m³/s] of the full model over the metric window, per scenario.
    """

    sc: dict
    steps_full: np.ndarray
    steps_simple: np.ndarray
    e_inf: np.ndarray
    run_full_s: float
    run_simple_s: float
    q_full: np.ndarray


@dataclass
class Ctx:
    """Configuration of one suite run, and the grid run the ch3 section leaves for
    the sections that need it (``needs=("ch3",)``)."""

    smoke: bool
    grid: ch3.Grid
    sets: tuple
    n_freq: int
    subset_stride: int
    scipy_methods: tuple[str, ...]
    scaling_sizes: tuple[int, ...]
    chunk: int
    shard_devices: tuple[int, ...]
    shard_batch: int
    grid_run: GridRun | None = None

    @classmethod
    def build(cls, smoke: bool) -> "Ctx":
        full = cls(smoke=False, grid=ch3.GRID, sets=ch3.TABLE_3_1, n_freq=48,
                   subset_stride=20,  # every 20th scenario: 24 of 480, all frequencies
                   scipy_methods=("RK45", "LSODA"),
                   scaling_sizes=(10, 100, 1000, 10_000, 100_000), chunk=64,
                   shard_devices=(1, 2, 4), shard_batch=512)
        if not smoke:
            return full
        return replace(full, smoke=True, grid=ch3.Grid(periods=3, metric_periods=1),
                       sets=ch3.TABLE_3_1[:1], n_freq=2, subset_stride=2,
                       scipy_methods=("LSODA",), scaling_sizes=(10,), chunk=2,
                       shard_devices=(1, 2), shard_batch=8)

    def nominal(self) -> GridRun:
        """The ch3 section's grid run; an error if that section did not finish."""
        if self.grid_run is None:
            raise RuntimeError("this section reuses the ch3 section's grid run, which did not "
                               "finish in this suite run")
        return self.grid_run


@dataclass(frozen=True)
class Section:
    """A registered section: ``run(ctx, out)``, run after the sections in ``needs``."""

    name: str
    run: Callable[[Ctx, dict], None]
    needs: tuple[str, ...] = ()


SECTIONS: Registry[Section] = Registry("benchmark section")


def section(name: str, needs: tuple[str, ...] = ()):
    """Decorator: register ``run(ctx, out)`` as the section ``name`` (one of ``ORDER``)."""
    if name not in ORDER:
        raise ValueError(f"benchmark section {name!r} is not in suite.ORDER {ORDER}")

    def deco(run):
        SECTIONS.add(name, Section(name, run, tuple(needs)))
        return run

    return deco


def selected(only) -> list[Section]:
    """The sections named in ``only`` (all when empty) and those they need, in ``ORDER``."""
    names = set(only or ORDER)
    while more := {n for name in names for n in SECTIONS[name].needs} - names:
        names |= more
    return [SECTIONS[name] for name in ORDER if name in names]
