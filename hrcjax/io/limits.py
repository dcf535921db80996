"""Limits checked *before* work starts: the memory of arrays declared in files and of the arrays
a computation would need (e.g. the (K, K) transition matrix and the (N, T, K) posteriors of
``hrcjax fit --states K``), and the range of seeds (:func:`check_seed`). Infrastructure; it
implements no thesis section.

The limit is :data:`DEFAULT_MEMORY_LIMIT` (8 GiB) unless the environment variable
``HRCJAX_MEMORY_LIMIT`` sets another (bytes, or a number with a ``K`` / ``M`` / ``G`` / ``T``
suffix, powers of 1024: ``HRCJAX_MEMORY_LIMIT=64G``).
"""

from __future__ import annotations

import math
import operator
import os
import re
from typing import Any

__all__ = ["DEFAULT_MEMORY_LIMIT", "ENV_VAR", "MAX_SEED", "SizeLimitError", "check_seed",
           "check_size", "format_bytes", "memory_limit"]

DEFAULT_MEMORY_LIMIT = 8 * 2**30
"""The default limit of one array or one computation's working set, in bytes."""

ENV_VAR = "HRCJAX_MEMORY_LIMIT"

_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


class SizeLimitError(ValueError):
    """Refused: an array or computation would need more memory than the limit."""


def format_bytes(n: float) -> str:
    """``n`` bytes in a readable unit (``"37.3 GiB"``)."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} bytes"


def memory_limit() -> int:
    """The limit in bytes: ``$HRCJAX_MEMORY_LIMIT``, else :data:`DEFAULT_MEMORY_LIMIT`.

    Raises:
        ValueError: the variable is set to something other than a size.
    """
    text = os.environ.get(ENV_VAR, "").strip()
    if not text:
        return DEFAULT_MEMORY_LIMIT
    m = re.fullmatch(r"([0-9]+(?:\.[0-9]+)?)\s*([KMGT]?)(?:i?B)?", text, re.IGNORECASE)
    if m is None:
        raise ValueError(f"${ENV_VAR} must be a size such as 16G or 2000000000, got {text!r}")
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


def check_size(nbytes: float, what: str) -> None:
    """Refuses ``what`` (e.g. ``"obs.npz: array 'obs' of shape (10**6, 10**6, 3)"``) when it
    needs more than :func:`memory_limit` bytes.

    Raises:
        SizeLimitError: ``"<what> would need 37.3 GiB, over the limit of 8.0 GiB (set
            HRCJAX_MEMORY_LIMIT, e.g. HRCJAX_MEMORY_LIMIT=64G, to allow more)"``.
    """
    limit = memory_limit()
    if not math.isfinite(nbytes) or nbytes > limit:
        need = format_bytes(nbytes) if math.isfinite(nbytes) else "unbounded memory"
        raise SizeLimitError(f"{what} would need {need}, over the limit of "
                             f"{format_bytes(limit)} (set {ENV_VAR}, e.g. {ENV_VAR}="
                             f"{max(2 * limit, int(nbytes) + 1) // 2**30 + 1}G, to allow more)")


MAX_SEED = 2**32 - 1
"""The largest master seed: ``jax.random.key`` keeps 32 bits of a seed and would wrap a larger
one around (``2**32`` giving the results of ``0``) while its provenance said otherwise, so
every seed that enters hrcjax (``--seed``, ``--signature-seed``, a sweep's ``seed``, the
runners' ``seed``) must lie in ``0 .. MAX_SEED``."""


def check_seed(value: Any, what: str = "seed") -> int:
    """``value`` as a seed: an integer (not a bool) in ``0 .. MAX_SEED``.

    Raises:
        ValueError: ``"<what> must be an integer in 0..4294967295, got <value>"``.
    """
    if isinstance(value, bool):
        raise ValueError(f"{what} must be an integer in 0..{MAX_SEED}, got {value!r}")
    if not isinstance(value, int):
        try:
            value = operator.index(value)  # a NumPy integer
        except TypeError:
            raise ValueError(f"{what} must be an integer in 0..{MAX_SEED}, got {value!r}"
                             ) from None
    if not 0 <= value <= MAX_SEED:
        raise ValueError(f"{what} must be an integer in 0..{MAX_SEED}, got {value}")
    return int(value)
