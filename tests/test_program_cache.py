"""The program cache and the output-folder lock, with real processes.

A second process with the same sweep structure loads the stored program (its
log line says so); changing parameter or axis values reuses it and gives the
results of a fresh compilation (``--no-cache``, which leaves the cache folder
as it was); changing the structure compiles a new one; two
processes compiling into one cache at once both succeed; a damaged program
file is ignored; a second process on a folder another one is writing is refused
with the first one named."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hydrajax.faces import cli
from hydrajax.kernel import program_cache
from hydrajax.workflows.sweep import output_lock
from hydrajax.workflows.sweep.store import OWNER, RESULTS, _owner

TINY = Path(__file__).resolve().parent / "fixtures" / "sweeps" / "tiny.toml"


def _env(cache):
    return dict(os.environ, **{program_cache.FOLDER_VARIABLE: str(cache)})


def _start(config, out, cache, *options):
    return subprocess.Popen([sys.executable, "-m", "hydrajax.faces.cli", "run", str(config),
                             "--out", str(out), "--no-figures", *options], env=_env(cache),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc):
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    (line,) = [x for x in stdout.splitlines() if x.startswith("wall time:")]
    return re.search(r"compile [\d.]+ s \(([^)]*)\)", line).group(1)


def _run(config, out, cache, *options):
    return _finish(_start(config, out, cache, *options))


def _files(cache):
    return sorted(p.relative_to(cache) for p in cache.rglob("*") if p.is_file())


def _variant(tmp_path, name, **replace):
    text = TINY.read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_second_process_loads_values_reuse_structure_recompiles(tmp_path):
    cache = tmp_path / "cache"
    assert _run(TINY, tmp_path / "a", cache) == "compiled, now cached"
    assert len(list((cache / "programs").glob("*.jaxexport"))) == 1
    # same structure, other values: an unswept parameter and the axis values
    text = TINY.read_text()
    mass = re.search(r"^mass = .*$", text, re.M).group(0)
    values = re.search(r"^values = \[[^\]]*Hz[^\]]*\]", text, re.M).group(0)
    changed = _variant(tmp_path, "changed", **{mass: 'mass = "35 kg"',
                                               values: 'values = ["20 Hz", "60 Hz"]'})
    assert _run(changed, tmp_path / "b", cache) == "program from the cache"
    assert len(list((cache / "programs").glob("*.jaxexport"))) == 1
    got = xr.open_zarr(tmp_path / "b" / RESULTS).load()
    # --no-cache: compiled afresh, nothing read or written in the cache folder
    stored = _files(cache)
    assert _run(changed, tmp_path / "fresh", cache, "--no-cache") == (
        "compiled, not cached: the cache is off")
    assert _files(cache) == stored
    ref = xr.open_zarr(tmp_path / "fresh" / RESULTS).load()
    first = xr.open_zarr(tmp_path / "a" / RESULTS).load()
    np.testing.assert_array_equal(got["frequency"].values, [20.0, 60.0])
    for name in ref.data_vars:
        # the new values took effect ...
        if name.startswith(("q_", "Q_L")):
            assert not np.allclose(got[name].values, first[name].values), name
        # ... and give what a fresh compilation of the changed file gives
        np.testing.assert_allclose(got[name].values, ref[name].values, rtol=1e-12, atol=0,
                                   err_msg=name)
    # another structure: a different time grid
    ppp = re.search(r"^points_per_period = \d+", text, re.M).group(0)
    other = _variant(tmp_path, "other", **{ppp: "points_per_period = 40"})
    assert _run(other, tmp_path / "c", cache) == "compiled, now cached"
    assert len(list((cache / "programs").glob("*.jaxexport"))) == 2


def test_two_processes_compiling_into_one_cache(tmp_path):
    cache = tmp_path / "cache"
    procs = [_start(TINY, tmp_path / f"out{i}", cache) for i in range(2)]
    sources = [_finish(p) for p in procs]
    assert all(s in ("compiled, now cached", "program from the cache") for s in sources), sources
    (stored,) = (cache / "programs").glob("*.jaxexport")
    assert program_cache._read(stored) is not None
    a, b = (xr.open_zarr(tmp_path / f"out{i}" / RESULTS).load() for i in range(2))
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_a_damaged_program_file_is_ignored(tmp_path):
    path = tmp_path / "p.jaxexport"
    program_cache._write(path, b"payload")
    blob = path.read_bytes()
    path.write_bytes(blob[:-1] + bytes([blob[-1] ^ 1]))  # one bit flipped
    assert program_cache._read(path) is None
    path.write_bytes(blob[: len(blob) // 2])  # truncated
    assert program_cache._read(path) is None
    path.write_bytes(b"something else entirely")
    assert program_cache._read(path) is None


HOLD = """
import sys
from hydrajax.workflows.sweep import output_lock
with output_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.readline()
"""


def _holder(out):
    return subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)


def test_a_second_process_on_a_busy_output_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    with _holder(out) as holder:
        assert holder.stdout.readline().strip() == "locked"
        proc = subprocess.run([sys.executable, "-m", "hydrajax.faces.cli", "run", str(TINY),
                               "--out", str(out), "--no-figures"], env=_env(tmp_path / "cache"),
                              capture_output=True, text=True, timeout=600)
        holder.stdin.write("\n")
        holder.stdin.flush()
    assert proc.returncode == 1
    assert f"{out}: in use by another hydrajax process (pid {holder.pid} on" in proc.stderr
    assert not (out / RESULTS).exists()
    # released by the holder: the folder is free again
    with output_lock(out):  # would raise OutputFolderBusy if it were still held
        assert (out / OWNER).exists()


def test_the_lock_goes_with_a_killed_process(tmp_path):
    out = tmp_path / "out"
    with _holder(out) as holder:
        assert holder.stdout.readline().strip() == "locked"
        holder.kill()
    with output_lock(out):  # would raise OutputFolderBusy if the lock had outlived it
        assert (out / OWNER).exists()


@pytest.mark.parametrize("bad", ["", "nonsense"])
def test_owner_record_missing_or_damaged_still_gives_a_message(tmp_path, bad):
    (tmp_path / OWNER).write_text(bad)
    assert _owner(tmp_path) == "which one is not recorded"


def test_no_cache_in_a_process_that_enabled_the_cache(tmp_path, capsys):
    # a long-lived process (a notebook, a service) enabled the cache before:
    # --no-cache still compiles afresh and leaves the folder as it was
    cache = program_cache.enable(tmp_path / "cache")
    stored = _files(cache)
    assert cli.main(["run", str(TINY), "--out", str(tmp_path / "o"), "--no-figures",
                     "--no-cache"]) == 0
    (line,) = [x for x in capsys.readouterr().out.splitlines() if x.startswith("wall time:")]
    assert "compiled, not cached: the cache is off" in line
    assert program_cache.active_folder() is None
    assert _files(cache) == stored
