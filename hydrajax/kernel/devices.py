"""Devices the batched programs run on.

On a machine without an accelerator XLA shows one CPU device, however many
cores there are, and a vmapped batch then keeps roughly one core busy (its
threads help little on programs made of many small operations). Giving the
CPU platform one device per usable core lets the sweep engine shard a chunk's
scenarios over them (``shard_map``), one core each. On a GPU machine the
default backend's devices are the GPUs and this setting changes nothing they
run.
"""

from __future__ import annotations

import os

import jax

#: XLA flag that fixes the host device count itself (left alone when set).
HOST_DEVICE_FLAG = "--xla_force_host_platform_device_count"


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def use_host_cores(count: int | None = None) -> int | None:
    """Give the CPU platform ``count`` devices (default :func:`usable_cores`), if JAX
    has not started its backends yet and neither ``XLA_FLAGS`` nor the
    ``jax_num_cpu_devices`` setting chose a count already.

    Returns the count set, or ``None`` when nothing was changed."""
    if HOST_DEVICE_FLAG in os.environ.get("XLA_FLAGS", ""):
        return None
    if jax.config.jax_num_cpu_devices > 0:
        return None
    count = usable_cores() if count is None else int(count)
    try:
        jax.config.update("jax_num_cpu_devices", count)
    except RuntimeError:  # the backends are running already: too late for this process
        return None
    return count
