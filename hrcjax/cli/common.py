"""What the ``hrcjax`` commands share: the report of a user error and its exit status, the
persistent compilation cache, and running a resumable sweep. Command-line infrastructure; it
implements no thesis section.

JAX and the engine are imported inside the functions, so that ``hrcjax --help`` starts fast.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["USER_ERRORS", "enable_compilation_cache", "report_error", "resumable"]

USER_ERRORS = (KeyError, ValueError, OSError)
"""What the command reports as a user error (exit status 2) instead of a traceback."""


def report_error(e: Exception, where: str = "") -> int:
    """Prints ``hrcjax: error: WHERE MESSAGE`` for a user error (a KeyError's message without
    its quotes) and returns the exit status, 2."""
    msg = e.args[0] if isinstance(e, KeyError) and e.args else e
    print(f"hrcjax: error: {where}{msg}", file=sys.stderr)
    return 2


def enable_compilation_cache() -> None:
    """Persist compiled sweeps across runs (``$HRCJAX_CACHE``, default ~/.cache/hrcjax/xla);
    a repeated reproduction then skips most of its compile time. ``HRCJAX_CACHE=off`` disables."""
    import jax  # here, not at the top: keeps ``hrcjax --help`` fast

    where = os.environ.get("HRCJAX_CACHE", str(Path.home() / ".cache" / "hrcjax" / "xla"))
    if where.lower() in ("off", "0", "none", ""):
        return
    jax.config.update("jax_compilation_cache_dir", where)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def resumable(work: Any) -> int:
    """Runs ``work()`` (a resumable sweep); 130 after a stop request (Ctrl-C / SIGTERM, the
    units done are kept), 2 for a unit cache of another configuration, else 0."""
    from hrcjax.io.units import Interrupted, StaleUnitsError  # here: keeps --help fast

    try:
        work()
    except Interrupted as e:
        print(f"hrcjax: {e}", file=sys.stderr)
        return 130
    except StaleUnitsError as e:
        print(f"hrcjax: error: {e}", file=sys.stderr)
        return 2
    return 0
