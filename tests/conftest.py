import os
import shutil
import tempfile

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import pytest  # noqa: E402

import hydrajax  # noqa: E402,F401  (sets float64 for the package)
from hydrajax.kernel import program_cache  # noqa: E402

# Commands run by the tests (in this process or in subprocesses) keep their
# compiled programs in a folder of their own, never in the user's cache.
_TEST_CACHE = tempfile.mkdtemp(prefix="hydrajax-test-cache-")
os.environ[program_cache.FOLDER_VARIABLE] = _TEST_CACHE


@pytest.fixture(autouse=True)
def _program_cache_off():
    """A command run in this process enables the program cache for the rest of the
    process; switch it off again so that every test starts without it."""
    yield
    if program_cache.active_folder() is not None:
        program_cache.disable()


def pytest_unconfigure(config):
    """Each process (an xdist worker, or the controller) removes the folder it made."""
    shutil.rmtree(_TEST_CACHE, ignore_errors=True)
