"""Test configuration: XLA's CPU settings of the hystjax command, float64 throughout, compiled
programs dropped after each module (an optional persistent compilation cache for the session),
tests/ importable, shared fixtures."""

import atexit
import gc
import os
import shutil
import sys
import tempfile
from pathlib import Path

from hystjax.xla_cpu import prefer_cpu_flags

# The tests run the programs the hystjax command runs (hystjax.xla_cpu); set before JAX's first
# computation, and inherited by the command-line and notebook runs the tests start.
prefer_cpu_flags()

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
# the CLI keeps a persistent compilation cache in the user's cache folder; tests leave it alone
os.environ.setdefault("HYSTJAX_NO_CACHE", "1")
# JAX's in-memory cache holds a program per function object, so two tests that compile the same
# program through two lambdas compile it twice; a persistent cache, kept in a temporary folder
# for this session only, compiles it once. HYSTJAX_TEST_COMPILE_CACHE=1 turns it on. It is off
# by default: it saved about a minute of the suite's 14 (822 s against 882 s, two workers), and
# a full run once crashed (a segmentation fault inside JAX's write of an executable to that
# cache, jax/_src/compilation_cache.py, put_executable_and_time) late in the session, which the
# same test alone did not repeat.
if os.environ.get("HYSTJAX_TEST_COMPILE_CACHE", "0") == "1":
    # one folder for the session: pytest-xdist's workers use their parent's, which the parent
    # (or a run without workers) removes when it exits
    _WORKER = "PYTEST_XDIST_WORKER" in os.environ
    _CACHE = os.path.join(tempfile.gettempdir(),
                          f"hystjax-tests-jax-cache-{os.getppid() if _WORKER else os.getpid()}")
    os.makedirs(_CACHE, exist_ok=True)
    if not _WORKER:
        atexit.register(shutil.rmtree, _CACHE, True)
    jax.config.update("jax_compilation_cache_dir", _CACHE)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.1)

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))

import pytest  # noqa: E402

from analytic_loop import AnalyticLoop, analytic_table, make_curves  # noqa: E402
from helpers import scenario  # noqa: E402

#: ../shared beside the project (reference material; absent in a user's clone).
SHARED = TESTS.parent.parent / "shared"


@pytest.fixture(scope="module", autouse=True)
def _release_compiled_programs():
    """After each test module, drop JAX's compiled programs (``jax.clear_caches``). Every XLA
    CPU executable holds a few memory mappings (3.3 each measured for small ones) until its
    cache entry goes, and the suite compiles thousands: kept to the end, they approach the
    kernel's limit of 65,530 mappings per process (``vm.max_map_count``), and two full runs of
    the suite died late, inside XLA's compile and cache write, once this session's models
    added their programs. A module's programs are its own, so nothing is compiled twice."""
    yield
    jax.clear_caches()
    gc.collect()


@pytest.fixture(scope="session")
def curves():
    """The analytic 11-curve test table (Oe, G)."""
    return make_curves()


@pytest.fixture(scope="session")
def loop():
    """The analytic loop the test table was fitted to."""
    return AnalyticLoop()


@pytest.fixture(scope="session")
def table_reversal_fields():
    """Beginning fields (Oe) of curves 1..10 of the analytic table."""
    return analytic_table()[1]


@pytest.fixture(scope="session")
def nwl():
    """The nwl preset built (:class:`hystjax.presets.Scenario`)."""
    return scenario("nwl")


@pytest.fixture(scope="session")
def quetzal1():
    """The quetzal1 preset built (:class:`hystjax.presets.Scenario`)."""
    return scenario("quetzal1")


def shared_path(*parts):
    """A path under ../shared, or skip the test with a reason when it is absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is absent (../shared is reference material beside the project, "
                    "not part of a clone)")
    return path
