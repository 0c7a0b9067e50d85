"""On-disk results: a chunk-by-chunk Zarr work store and the final labelled dataset.

Layout of an output folder::

    .hydrajax.lock      held (an OS file lock) while a process writes the folder
    .hydrajax.owner     which process holds it (pid, host, command, start time)
    work/meta.json      digest of the configuration + versions, chunk layout
    work/chunks.zarr    flat per-scenario arrays, one Zarr chunk per sweep chunk
    work/done/NNNNNN    marker written (atomically) after chunk NNNNNN's data
    results.zarr        the labelled dataset (Zarr format 2, consolidated), renamed
                        into place when complete

A chunk counts as finished only when its marker exists, so a run killed mid-way
loses at most the chunks in flight; ``results.zarr`` only ever appears by an
atomic rename of a fully written store, so it never reads as complete early.
Two processes never write one folder at once: :func:`output_lock` refuses the
second, naming the first. The lock is the operating system's (``flock``), so
it goes with the process that held it, however that process ends.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import shutil
import socket
import sys
from pathlib import Path

import filelock
import numpy as np
import zarr

WORK = "work"
RESULTS = "results.zarr"
LOCK = ".hydrajax.lock"
OWNER = ".hydrajax.owner"


class OutputFolderBusy(RuntimeError):
    """Another process is writing the output folder."""


@contextlib.contextmanager
def output_lock(out_dir: Path):
    """Hold ``out_dir``'s lock for the block; raise :class:`OutputFolderBusy`
    (naming the process that holds it) at once if another process holds it."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lock = filelock.FileLock(out_dir / LOCK, timeout=0)
    try:
        lock.acquire()
    except filelock.Timeout:
        raise OutputFolderBusy(f"{out_dir}: in use by another hydrajax process ({_owner(out_dir)}); "
                               "wait for it to finish or choose another output folder") from None
    try:
        _atomic_write(out_dir / OWNER, json.dumps({
            "pid": os.getpid(), "host": socket.gethostname(), "command": " ".join(sys.argv),
            "started": datetime.datetime.now().isoformat(timespec="seconds")}))
        yield
    finally:
        (out_dir / OWNER).unlink(missing_ok=True)
        lock.release()


def _owner(out_dir: Path) -> str:
    try:
        o = json.loads((out_dir / OWNER).read_text())
        return f"pid {o['pid']} on {o['host']}, started {o['started']}: {o['command']}"
    except (OSError, ValueError, KeyError):
        return "which one is not recorded"


class WorkStore:
    """Flat chunked store of one sweep's raw per-scenario results."""

    def __init__(self, out_dir: Path, meta: dict):
        self.root = Path(out_dir) / WORK
        self.meta = meta
        self.done_dir = self.root / "done"

    # -- opening ------------------------------------------------------------
    @classmethod
    def open(cls, out_dir: Path, meta: dict, out_info: dict) -> tuple[WorkStore, bool]:
        """Open a matching store (resume) or create a fresh one.

        Returns ``(store, resumed)``. A store with a different digest or chunk
        layout is discarded together with any stale ``results.zarr``."""
        store = cls(out_dir, meta)
        existing = store.read_meta()
        if existing == meta and store._layout_matches(out_info):
            return store, True
        if store.root.exists():
            shutil.rmtree(store.root)
        results = Path(out_dir) / RESULTS
        if results.exists():
            shutil.rmtree(results)
        store.done_dir.mkdir(parents=True)
        group = zarr.open_group(store.root / "chunks.zarr", mode="w")
        total = meta["n_chunks"] * meta["chunk_size"]
        for name, info in out_info.items():
            shape = (total,) + tuple(info.shape[1:])
            group.create_array(name=name, shape=shape, chunks=(meta["chunk_size"],) + shape[1:],
                               dtype=info.dtype)
        _atomic_write(store.root / "meta.json", json.dumps(meta, indent=1))
        return store, False

    @classmethod
    def finished(cls, out_dir: Path, meta: dict) -> bool:
        """Whether a store with this exact ``meta`` has every chunk done."""
        store = cls(out_dir, meta)
        if store.read_meta() != meta or not store.done_dir.exists():
            return False
        return store.done() >= set(range(meta["n_chunks"]))

    def _layout_matches(self, out_info: dict) -> bool:
        try:
            group = zarr.open_group(self.root / "chunks.zarr", mode="r")
            found = {name: (arr.shape[1:], arr.dtype) for name, arr in group.arrays()}
        except (OSError, ValueError, KeyError, zarr.errors.BaseZarrError):
            return False
        return found == {name: (tuple(i.shape[1:]), np.dtype(i.dtype)) for name, i in out_info.items()}

    def read_meta(self) -> dict | None:
        try:
            return json.loads((self.root / "meta.json").read_text())
        except (OSError, ValueError):
            return None

    # -- chunks ---------------------------------------------------------------
    def done(self) -> set[int]:
        return {int(p.name) for p in self.done_dir.iterdir() if p.name.isdigit()}

    def write_chunk(self, k: int, arrays: dict) -> None:
        group = zarr.open_group(self.root / "chunks.zarr", mode="r+")
        cs = self.meta["chunk_size"]
        for name, value in arrays.items():
            group[name][k * cs:(k + 1) * cs] = np.asarray(value)
        _atomic_write(self.done_dir / f"{k:06d}", "")

    def read_all(self) -> dict[str, np.ndarray]:
        group = zarr.open_group(self.root / "chunks.zarr", mode="r")
        return {name: np.asarray(arr[:]) for name, arr in group.arrays()}


def write_results(out_dir: Path, dataset) -> Path:
    """Write ``dataset`` to ``out_dir/results.zarr`` atomically (tmp + rename)."""
    final = Path(out_dir) / RESULTS
    tmp = Path(out_dir) / (RESULTS + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    dataset.to_zarr(tmp, mode="w", consolidated=True, zarr_format=2)
    if final.exists():
        shutil.rmtree(final)
    os.rename(tmp, final)
    return final


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
