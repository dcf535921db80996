"""Test-session settings.

* Hermetic: ``hrcjax`` commands run in-process by the tests do not switch on the persistent
  XLA cache in the user's home (``HRCJAX_CACHE=off``).
* One persistent XLA compilation cache per run: a fresh folder that the controller makes and
  every test process (the xdist workers) shares, removed at the end
  (``HRCJAX_TEST_XLA_CACHE=off`` turns it off; subprocesses that tests start do not use it).
  A program compiled by one test file is read back by the others, also after the in-memory
  caches are cleared below. JAX reports a read-back as a compilation too
  (``/jax/core/compile/backend_compile_duration``), so tests that count compilations count
  it.
* At the end of a run, the compile report (:mod:`compile_report`): the ten test files with
  the most XLA compile time and their count of compilations.
* Quick XLA compilation: the unit tier compiles at LLVM optimisation level 0 with XLA:CPU's
  elemental emitters (the options of :mod:`hrcjax.compile_options`), which compiles two to
  three times faster; the tests compare values with tolerances, not timings. Set
  ``HRCJAX_TEST_XLA_FLAGS`` to override (``HRCJAX_TEST_XLA_FLAGS=`` compiles with XLA's
  defaults, as ``.ci/run`` does for the integration tier). Tests that check the bits of
  XLA's defaults pass :data:`hrcjax.compile_options.XLA_CPU_DEFAULTS` explicitly.
* JAX's in-memory compilation caches are kept from module to module (a program one test file
  compiled serves the next) until the process holds a third of the kernel's memory-mapping
  limit (``vm.max_map_count``; ``HRCJAX_TEST_CLEAR_AT_MAPS`` sets the count, 0 clears after
  every module); then they are cleared after the module. One pytest process that keeps every
  executable the suite compiles runs out of mappings (LLVM "Failed to materialize symbols",
  MemoryError, a segfault inside the compiler).
"""

import gc
import os
import shutil
import tempfile

import jax
import pytest

os.environ["HRCJAX_CACHE"] = "off"

QUICK_XLA_FLAGS = "--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false"

# Read by XLA when its CPU backend starts (after this file is imported); the xdist workers
# inherit it.
_quick = os.environ.setdefault("HRCJAX_TEST_XLA_FLAGS", QUICK_XLA_FLAGS)
if _quick and _quick not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {_quick}".strip()

pytest_plugins = ["compile_report"]  # the compile report at the end of the run

_CACHE_VAR = "HRCJAX_TEST_XLA_CACHE"
_OWNS_CACHE = pytest.StashKey[str]()


def pytest_configure(config: pytest.Config) -> None:
    if os.environ.get(_CACHE_VAR) == "off":
        return
    if not os.environ.get(_CACHE_VAR):  # the controller (or the one process of -n 0)
        os.environ[_CACHE_VAR] = tempfile.mkdtemp(prefix="hrcjax-test-xla-")
        config.stash[_OWNS_CACHE] = os.environ[_CACHE_VAR]
    jax.config.update("jax_compilation_cache_dir", os.environ[_CACHE_VAR])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)


def pytest_unconfigure(config: pytest.Config) -> None:
    folder = config.stash.get(_OWNS_CACHE, None)
    if folder:
        shutil.rmtree(folder, ignore_errors=True)


def _memory_maps() -> int:
    try:
        with open("/proc/self/maps", "rb") as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux: clear after every module
        return _MAX_MAPS


def _max_map_count() -> int:
    try:
        with open("/proc/sys/vm/max_map_count") as f:
            return int(f.read())
    except (OSError, ValueError):
        return 65530


_MAX_MAPS = _max_map_count()
#: Clear JAX's caches after a module once the process holds this many memory mappings.
_CLEAR_AT_MAPS = int(os.environ.get("HRCJAX_TEST_CLEAR_AT_MAPS", _MAX_MAPS // 3))


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_executables():
    yield
    if _memory_maps() >= _CLEAR_AT_MAPS:
        jax.clear_caches()
        gc.collect()
