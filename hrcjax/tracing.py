"""Concrete or traced: the one test every public function uses before host-side input checks.

Public functions of every subpackage validate *concrete* inputs (values, NaN, ranges) with
errors that name the argument, and skip those checks for inputs traced under ``jit``/``vmap``,
where only shapes are known. Infrastructure shared by all chapters; no thesis section.
"""

from __future__ import annotations

from typing import Any

import jax

__all__ = ["is_concrete"]


def is_concrete(*xs: Any) -> bool:
    """True when no leaf of ``xs`` is a tracer (so host checks may read the values)."""
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(xs))
