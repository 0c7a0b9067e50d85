"""Compiled programs that outlive the process: a cache keyed by model structure.

    program_cache.enable()                   # default folder, see default_folder()
    program = compile_program(key_parts, jitted, *example_args)
    program.call(*args); program.source      # "cache", "compiled" or "compiled, not cached: …"

Two layers share one folder (:func:`default_folder`; ``HYDRAJAX_CACHE_DIR``
overrides it):

* ``programs/`` — traced programs serialised with :mod:`jax.export`, one file
  per key. The key is a digest of what fixes the program's *structure* (the
  caller's ``key_parts``: model builders, time grid, tolerances, metrics, batch
  shape, …) together with the package's source code, the versions of the
  numerical stack, the platform and the device count. Parameter values are not
  in it: callers pass them as program inputs, so changing a value never
  recompiles. A hit skips tracing.
* ``xla/`` — JAX's persistent compilation cache (machine code keyed by JAX on
  the lowered program). A hit skips XLA compilation. Every program the package
  compiles (fits, diagnoses, predictions too) goes through it once the cache is
  enabled; :class:`CacheUse` counts its hits and misses over a block of code.

Programs with host callbacks cannot be stored by either layer. The only
callbacks in the package's programs are equinox's runtime checks, which diffrax
puts on the save times and the initial step; importing :mod:`hydrajax` sets
``EQX_ON_ERROR=nan`` (unless the environment sets it, or equinox was imported
first) so that a failing check returns NaN, which the kernel reports as a
``non_finite`` status, instead of calling back to Python.

Sharing: two processes may use one folder at once. Program files are written to
a temporary file and renamed into place (a reader sees a whole file or none); a
file whose checksum does not match is ignored and rewritten. The XLA layer is
given a size limit, which makes JAX take a file lock around every read and write.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import diffrax
import equinox
import jax
import jaxlib
from jax.experimental.compilation_cache import compilation_cache

#: Environment variable naming the cache folder.
FOLDER_VARIABLE = "HYDRAJAX_CACHE_DIR"
#: Size limit of the XLA layer [bytes]; least recently used entries are evicted.
XLA_CACHE_MAX_BYTES = 4 * 2**30
#: Programs whose XLA compilation takes less than this [s] are not stored. Zero: a fit
#: or a diagnosis compiles well over a hundred small programs (eager array operations,
#: 0.01–0.1 s each), which together cost seconds; loading one takes milliseconds.
XLA_MIN_COMPILE_SECONDS = 0.0
#: First bytes of a stored program file (format version 1).
_MAGIC = b"hydrajax-program-1\n"

_state = {"folder": None}


def default_folder() -> Path:
    """``$HYDRAJAX_CACHE_DIR``, else ``$XDG_CACHE_HOME/hydrajax``, else ``~/.cache/hydrajax``."""
    if os.environ.get(FOLDER_VARIABLE):
        return Path(os.environ[FOLDER_VARIABLE]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "hydrajax"


def enable(folder: str | Path | None = None) -> Path:
    """Use ``folder`` (default :func:`default_folder`) for both layers from now on
    in this process; returns the folder."""
    folder = Path(folder) if folder is not None else default_folder()
    (folder / "programs").mkdir(parents=True, exist_ok=True)
    (folder / "xla").mkdir(parents=True, exist_ok=True)
    _set_xla_cache(str(folder / "xla"))
    _state["folder"] = folder
    return folder


def disable() -> None:
    """Compile everything afresh in this process (both layers off)."""
    _set_xla_cache(None)
    _state["folder"] = None


def active_folder() -> Path | None:
    """The folder in use, or ``None`` when the cache is off."""
    return _state["folder"]


def _set_xla_cache(path: str | None) -> None:
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_compilation_cache_max_size", XLA_CACHE_MAX_BYTES if path else -1)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", XLA_MIN_COMPILE_SECONDS)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    compilation_cache.reset_cache()  # re-read the settings at the next compilation


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 over the package's Python source files (a code change is a new structure)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def program_key(key_parts: dict) -> str:
    """The cache key of a program: ``key_parts`` (JSON-serialisable) with the code
    digest, the stack's versions, the backend, its devices and the numerical settings."""
    devices = jax.local_devices()
    blob = {
        "parts": key_parts,
        "code": code_digest(),
        "versions": {"jax": jax.__version__, "jaxlib": jaxlib.__version__,
                     "diffrax": diffrax.__version__, "equinox": equinox.__version__},
        "backend": jax.default_backend(),
        "devices": [d.device_kind for d in devices],
        "x64": bool(jax.config.jax_enable_x64),
        "rank_promotion": jax.config.jax_numpy_rank_promotion,
        "on_error": os.environ.get("EQX_ON_ERROR", "raise"),
    }
    return hashlib.sha256(json.dumps(blob, sort_keys=True, default=str).encode()).hexdigest()


@dataclasses.dataclass
class Program:
    """A compiled program and where it came from.

    Attributes:
        call: the compiled function (same arguments as the example given).
        out_info: ``jax.ShapeDtypeStruct`` pytree of the outputs.
        source: ``"cache"`` (the stored program, tracing and compilation skipped),
            ``"cache (recompiled)"`` (the stored program, compiled again: the XLA
            layer missed), ``"compiled"`` (traced and compiled, now stored), or
            ``"compiled, not cached: <why>"``.
        seconds: wall time to get ``call`` [s].
        key: the cache key (``None`` with the cache off).
        traced: whether the Python function was traced in this process.
    """

    call: Callable
    out_info: object
    source: str
    seconds: float
    key: str | None
    traced: bool

    @property
    def from_cache(self) -> bool:
        return self.source.startswith("cache")


def compile_program(key_parts: dict, jitted, *example_args, in_shardings=None,
                    out_shardings=None) -> Program:
    """Compile ``jitted`` (a ``jax.jit`` function) for ``example_args``
    (``jax.ShapeDtypeStruct`` pytrees), through the cache when it is enabled.

    ``key_parts`` must name everything that changes the traced program other than
    the package's code and the stack (see :func:`program_key`); shardings, if the
    function has any, go in ``in_shardings``/``out_shardings`` too (for the call
    of a stored program)."""
    start = time.perf_counter()
    folder = active_folder()
    if folder is None:
        traced = jitted.trace(*example_args)
        compiled = traced.lower().compile()
        return Program(compiled, traced.out_info, "compiled, not cached: the cache is off",
                       time.perf_counter() - start, None, True)
    key = program_key(key_parts)
    path = folder / "programs" / f"{key}.jaxexport"
    exported = _read(path)
    loaded = exported is not None
    if not loaded:
        try:
            exported = jax.export.export(jitted)(*example_args)
            payload = exported.serialize()
        except Exception as err:  # e.g. a host callback: compile without storing
            traced = jitted.trace(*example_args)
            compiled = traced.lower().compile()
            reason = str(err).strip().splitlines()[0][:200]
            return Program(compiled, traced.out_info, f"compiled, not cached: {reason}",
                           time.perf_counter() - start, key, True)
        _write(path, payload)
    kwargs = {}
    if in_shardings is not None:
        kwargs.update(in_shardings=in_shardings, out_shardings=out_shardings)
    with CacheUse() as use:
        compiled = jax.jit(exported.call, **kwargs).lower(*example_args).compile()
    out_info = jax.tree.unflatten(exported.out_tree, [jax.ShapeDtypeStruct(a.shape, a.dtype)
                                                      for a in exported.out_avals])
    if loaded:
        source = "cache" if use.hits else "cache (recompiled)"
    else:
        source = "compiled"
    return Program(compiled, out_info, source, time.perf_counter() - start, key, not loaded)


def _read(path: Path):
    """The stored program at ``path``, or ``None`` (absent, foreign or damaged)."""
    try:
        blob = path.read_bytes()
    except OSError:
        return None
    head = len(_MAGIC) + 32
    if not blob.startswith(_MAGIC) or len(blob) < head:
        return None
    digest, payload = blob[len(_MAGIC):head], blob[head:]
    if hashlib.sha256(payload).digest() != digest:
        return None
    try:
        return jax.export.deserialize(bytearray(payload))
    except Exception:
        return None


def _write(path: Path, payload: bytes) -> None:
    """Write atomically: a temporary file in the same folder renamed over ``path``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".jaxexport")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(_MAGIC + hashlib.sha256(payload).digest() + payload)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


_COUNTS = {"hits": 0, "requests": 0}
_EVENTS = {"/jax/compilation_cache/cache_hits": "hits",
           "/jax/compilation_cache/compile_requests_use_cache": "requests"}
_LOCK = threading.Lock()


def _listen(event: str, **kwargs) -> None:
    name = _EVENTS.get(event)
    if name is not None:
        with _LOCK:
            _COUNTS[name] += 1


jax.monitoring.register_event_listener(_listen)


class CacheUse:
    """Counts the XLA layer's hits and misses inside a ``with`` block (all threads).

    Attributes (after the block, or live inside it): ``hits``, ``misses``."""

    def __enter__(self):
        self._start = dict(_COUNTS)
        return self

    def __exit__(self, *exc):
        self._end = dict(_COUNTS)
        return False

    def _count(self, name):
        end = getattr(self, "_end", _COUNTS)
        return end[name] - self._start[name]

    @property
    def hits(self) -> int:
        return self._count("hits")

    @property
    def misses(self) -> int:
        return self._count("requests") - self._count("hits")

    def describe(self) -> str:
        """``"3 programs from the cache, 1 compiled"``-style summary."""
        if not self.hits and not self.misses:
            return "no programs through the cache"
        return (f"{self.hits} program{'s' * (self.hits != 1)} from the cache, "
                f"{self.misses} compiled")
