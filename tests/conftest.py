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
* After each test module, JAX's in-memory compilation caches are cleared. One pytest process
  otherwise keeps every executable the suite compiles (hundreds of shapes and learners); near
  the end of a full run that exhausted the process's memory mappings (LLVM "Failed to
  materialize symbols", MemoryError, a segfault inside the compiler).
"""

import gc
import os
import shutil
import tempfile

import jax
import pytest

os.environ["HRCJAX_CACHE"] = "off"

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


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_executables():
    yield
    jax.clear_caches()
    gc.collect()
