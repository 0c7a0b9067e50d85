"""The sections of the benchmark suite, one module each; importing this package
registers every one of them in ``suite.SECTIONS``."""

from sections import (  # noqa: F401  (each import registers its section)
    actuator, ch3_grid, ch5, circuit, diagnose, fit, kernel, levers, lockstep, ray_overhead, saves,
    scaling, shard, sweep)
from suite import ORDER, SECTIONS

if SECTIONS.names() != sorted(ORDER):
    raise RuntimeError(f"registered sections {SECTIONS.names()} differ from suite.ORDER {ORDER}")
