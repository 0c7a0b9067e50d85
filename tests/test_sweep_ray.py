"""Chunks as Ray tasks on a local 2-worker cluster: a worker killed mid-sweep
changes nothing in the final results (skipped when ray is not installed)."""

from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from hydrajax.faces.config import load_config  # noqa: E402
from hydrajax.workflows.sweep import plan_sweep, run_sweep  # noqa: E402
from hydrajax.workflows.sweep.ray_backend import run_sweep_ray  # noqa: E402

# Ray starts its processes with fork + exec; JAX warns about any fork in a process
# that has started its thread pool. The child execs at once, so the warning does
# not apply here.
pytestmark = [
    pytest.mark.filterwarnings(r"ignore:os\.fork\(\) was called:RuntimeWarning"),
    pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning"),
]

TINY = Path(__file__).resolve().parent / "fixtures" / "sweeps" / "tiny.toml"


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    yield
    ray.shutdown()


@pytest.mark.slow
def test_killed_worker_changes_nothing(cluster, tmp_path):
    plan = plan_sweep(load_config(TINY).spec, chunk_size=2)
    kill = tmp_path / "kill-once"
    kill.touch()
    outcome = run_sweep_ray(plan, tmp_path / "ray", kill_once=kill)
    assert not kill.exists()  # the worker running chunk 0 was killed (and the task retried)
    assert outcome.summary["backend"] == "ray"
    assert outcome.summary["chunks"]["computed"] == 2
    plain = run_sweep(plan, tmp_path / "plain").dataset
    for name in plain.data_vars:
        np.testing.assert_array_equal(outcome.dataset[name].values, plain[name].values, err_msg=name)
    # the store is shared with local runs: a local re-run finds it complete
    again = run_sweep(plan, tmp_path / "ray")
    assert again.summary["chunks"]["computed"] == 0
