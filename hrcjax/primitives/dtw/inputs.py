"""Input checks of the DTW functions (thesis Sec 3.4.3): batches, costs, band radius.

Every public DTW function takes a batch of shape ``(batch, length)`` or
``(batch, length, channels)``, a Sakoe-Chiba ``radius`` (a non-negative int or None) and a
local ``cost``; these helpers turn the batch into ``(batch, length, channels)`` floats and
reject what the kernels cannot compute.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.tracing import is_concrete

__all__ = ["COSTS", "Cost", "as_batch", "check_args", "check_finite"]

Cost = Literal["abs", "squared"]

#: The local costs :func:`check_args` accepts.
COSTS = ("abs", "squared")


def as_batch(a: jax.Array | np.ndarray, name: str) -> jax.Array:
    """Returns ``a`` as a float array of shape (batch, length, channels)."""
    arr = jnp.asarray(a)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    elif arr.ndim != 3:
        raise ValueError(
            f"{name} must have shape (batch, length) or (batch, length, channels); "
            f"got ndim={arr.ndim} shape={arr.shape}"
        )
    if not jnp.issubdtype(arr.dtype, jnp.floating):
        arr = arr.astype(jnp.result_type(float))
    if arr.shape[1] < 1 or arr.shape[2] < 1:
        raise ValueError(f"{name} needs length >= 1 and channels >= 1; got shape {arr.shape}")
    return arr


def check_finite(arr: jax.Array, name: str) -> None:
    """Raises ValueError when a concrete ``arr`` (any shape) holds NaN or inf; a traced one
    (inside ``jax.jit``) is not checked."""
    if not is_concrete(arr):
        return
    if not bool(jnp.all(jnp.isfinite(arr))):
        raise ValueError(f"{name} contains NaN or inf values")


def check_args(radius: int | None, cost: str) -> None:
    """Raises ValueError unless ``cost`` is one of :data:`COSTS` and ``radius`` is None or a
    non-negative int."""
    if cost not in COSTS:
        raise ValueError(f"cost must be one of {COSTS}; got {cost!r}")
    if radius is not None:
        if isinstance(radius, bool) or not isinstance(radius, int | np.integer):
            raise ValueError(f"radius must be a non-negative int or None; got {radius!r}")
        if radius < 0:
            raise ValueError(f"radius must be >= 0 (or None for no band); got {radius}")

