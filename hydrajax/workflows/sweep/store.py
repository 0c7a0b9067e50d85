"""On-disk results: a chunk-by-chunk Zarr work store and the final labelled dataset.

Layout of an output folder::

    work/meta.json      digest of the configuration + versions, chunk layout
    work/chunks.zarr    flat per-scenario arrays, one Zarr chunk per sweep chunk
    work/done/NNNNNN    marker written (atomically) after chunk NNNNNN's data
    results.zarr        the labelled dataset (Zarr format 2, consolidated), renamed
                        into place when complete

A chunk counts as finished only when its marker exists, so a run killed mid-way
loses at most the chunks in flight; ``results.zarr`` only ever appears by an
atomic rename of a fully written store, so it never reads as complete early.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import zarr

WORK = "work"
RESULTS = "results.zarr"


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
