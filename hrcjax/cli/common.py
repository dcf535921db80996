"""What the ``hrcjax`` commands share: the error boundary (a user error is one line naming the
file or option, and exit status 2; a closed pipe ends quietly), the option types that check
what the user typed (seeds, counts, numbers), the persistent compilation cache, and running a
resumable sweep. Command-line infrastructure; it implements no thesis section.

JAX and the engine are imported inside the functions, so that ``hrcjax --help`` starts fast.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hrcjax.io.limits import MAX_SEED, check_seed

__all__ = ["USER_ERRORS", "broken_pipe", "count_arg", "enable_compilation_cache",
           "error_message", "number_arg", "report_error", "resumable", "seed_arg"]

USER_ERRORS = (KeyError, ValueError, OSError)
"""What the command reports as a user error (exit status 2) instead of a traceback: the
library's refusals (``ValueError`` subclasses naming the file, line, key or array: task,
preference, recordings, model and sweep files; options), unknown names (``KeyError``) and files
that cannot be opened or locked (``OSError``). Anything else is a bug and keeps its
traceback."""



def error_message(e: BaseException) -> str:
    """The one-line text of a user error: a KeyError's message without its quotes, an
    OSError's file and reason (``x.json: No such file or directory``), whitespace (a
    parser's multi-line message) folded into single spaces."""
    if isinstance(e, KeyError) and e.args:
        msg = str(e.args[0])
    elif isinstance(e, OSError) and e.filename is not None and e.strerror:
        msg = f"{e.filename}: {e.strerror}"
        if e.filename2 is not None:
            msg += f" (and {e.filename2})"
    else:
        msg = str(e) or type(e).__name__
    return " ".join(msg.split())


def report_error(e: BaseException, where: str = "") -> int:
    """Prints ``hrcjax: error: WHERE MESSAGE`` (one line, :func:`error_message`) for a user
    error and returns the exit status, 2."""
    print(f"hrcjax: error: {where}{error_message(e)}", file=sys.stderr)
    return 2


def broken_pipe() -> int:
    """After a closed standard output (``hrcjax tasks show chair | head``): no message, the
    rest of the output discarded, and the exit status of a process ended by SIGPIPE (141)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the interpreter's last flush must not fail
    except (OSError, ValueError):
        pass
    return 141


_INTEGER = re.compile(r"-?[0-9]+")  # ASCII digits: int() also reads '٣' as 3


def seed_arg(text: str) -> int:
    """A seed option (``--seed``, ``--signature-seed``): ASCII digits, ``0 .. 2**32 - 1``
    (a larger seed would wrap around in ``jax.random.key`` while the provenance recorded it).
    """
    if not _INTEGER.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(f"must be an integer in 0..{MAX_SEED}, got {text!r}")
    try:
        return check_seed(int(text), "")
    except ValueError as e:  # "<what> must be ...": the parser names the option
        raise argparse.ArgumentTypeError(str(e).lstrip()) from None


def count_arg(minimum: int) -> Callable[[str], int]:
    """An integer option ``>= minimum`` (ASCII digits); argparse names the option."""

    def parse(text: str) -> int:
        if not _INTEGER.fullmatch(text.strip()):
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}")
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    parse.__name__ = "integer"
    return parse


def number_arg(lo: float, hi: float = math.inf, lo_open: bool = False) -> Callable[[str], float]:
    """A finite number option in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        if value < lo or (lo_open and value == lo) or value > hi:
            low = "(" if lo_open else "["
            high = f"{hi:g}]" if math.isfinite(hi) else "inf)"
            raise argparse.ArgumentTypeError(f"must lie in {low}{lo:g}, {high}, got {text}")
        return value

    parse.__name__ = "number"
    return parse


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
