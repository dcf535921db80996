"""Test-session settings.

* Hermetic: ``hrcjax`` commands run in-process by the tests do not switch on the persistent
  XLA cache in the user's home (``HRCJAX_CACHE=off``).
* After each test module, JAX's compilation caches are cleared. One pytest process otherwise
  keeps every executable the suite compiles (hundreds of shapes and learners); near the end of
  a full run that exhausted the process's memory mappings (LLVM "Failed to materialize
  symbols", MemoryError, a segfault inside the compiler). Modules share few shapes, so the
  recompilation this costs is small.
"""

import gc
import os

import pytest

os.environ["HRCJAX_CACHE"] = "off"


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_executables():
    yield
    import jax

    jax.clear_caches()
    gc.collect()
