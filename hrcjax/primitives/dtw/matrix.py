"""The DTW distance matrix and single-pair distance (thesis Sec 3.4.3).

:func:`dtw_distance_matrix` checks its inputs, picks the kernel and pair block
(:mod:`hrcjax.primitives.dtw.plan`), lays the series out time-major and padded to whole
blocks, and runs one jitted call (:data:`matrix_jit`) of the wavefront kernels
(:mod:`hrcjax.primitives.dtw.kernels`); the result is the square root of the accumulated cost
for ``cost="squared"``, the accumulated cost itself for ``"abs"``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.primitives.dtw.inputs import Cost, as_batch, check_args, check_finite
from hrcjax.primitives.dtw.kernels import banded_matrix, pipelined_matrix
from hrcjax.primitives.dtw.plan import NSEG, UNROLL, band_plan, is_pipelined, resolve_blocks

__all__ = ["MATRIX_STATIC", "dtw_distance", "dtw_distance_matrix", "matrix_impl", "matrix_jit"]


def matrix_impl(
    x: jax.Array,
    y: jax.Array,
    one: jax.Array,
    radius: int | None,
    cost: str,
    block: tuple[int, int],
    unroll: int,
    nseg: int,
    swap: bool,
    pipelined: bool,
) -> jax.Array:
    """x (M, L1, C), y (N, L2, C) -> (M, N) distances; ``one`` a traced 1.0 (see
    :func:`pipelined_matrix`), every argument after it static; ``pipelined`` picks the
    no-band kernel (only valid without a band)."""
    if swap:  # DTW is symmetric: put the shorter series along the pipelined wavefront
        x, y = y, x
    M, L1, C = x.shape
    N, L2, _ = y.shape
    bm, bn = block
    Mp, Np = -(-M // bm) * bm, -(-N // bn) * bn
    X = jnp.pad(jnp.transpose(x, (1, 2, 0)), ((0, 0), (0, 0), (0, Mp - M)))
    Y = jnp.pad(jnp.transpose(y, (1, 2, 0)), ((0, 0), (0, 0), (0, Np - N)))
    if pipelined:
        acc = pipelined_matrix(X, Y, one, bm, bn, cost, unroll)
    else:
        plan = band_plan(L1, L2, radius, nseg, unroll)
        acc = banded_matrix(X, Y, bm, bn, plan, cost, unroll)
    acc = acc[:M, :N]
    out = jnp.sqrt(acc) if cost == "squared" else acc
    return out.T if swap else out


# The jitted kernel is a module attribute built from the pure ``matrix_impl`` so that a test
# can rebuild it around ``chex.assert_max_traces`` (``jax.jit(chex.assert_max_traces(impl),
# static_argnames=MATRIX_STATIC)``) and check that it compiles once per shape.
#: The static arguments of :func:`matrix_impl` (those of :data:`matrix_jit`).
MATRIX_STATIC = ("radius", "cost", "block", "unroll", "nseg", "swap", "pipelined")
#: :func:`matrix_impl`, jitted; :func:`dtw_distance_matrix` calls it.
matrix_jit = jax.jit(matrix_impl, static_argnames=MATRIX_STATIC)


def dtw_distance_matrix(
    x: jax.Array | np.ndarray,
    y: jax.Array | np.ndarray | None = None,
    *,
    radius: int | None = None,
    cost: Cost = "squared",
    block: tuple[int, int] | None = None,
    unroll: int = UNROLL,
    nseg: int = NSEG,
) -> jax.Array:
    """DTW distances between every series of ``x`` and every series of ``y``.

    Args:
      x: test batch, shape ``(M, L1)`` (univariate) or ``(M, L1, C)``.
      y: train batch, shape ``(N, L2)`` or ``(N, L2, C)`` (same C); ``None`` means ``x``.
      radius: Sakoe-Chiba radius (static): cells with
        ``min(0, L2-L1) - radius <= j - i <= max(0, L2-L1) + radius``; ``None`` = no band.
        Equals tslearn ``sakoe_chiba_radius=radius`` and dtaidistance ``window=radius + 1``.
      cost: ``"squared"`` (sqrt of the summed squared differences, as tslearn/dtaidistance) or
        ``"abs"`` (summed absolute differences, no root). Static.
      block: ``(bm, bn)`` test x train pairs computed together (static); the default keeps
        one wavefront within 120 kB (banded kernel) or near 1.5 MB (pipelined no-band kernel
        for long series). Only the speed depends on it.
      unroll: wavefront steps per loop iteration (static); 2 or more avoid buffer copies,
        the pipelined kernel needs a multiple of 3 for that
        (:mod:`~hrcjax.primitives.dtw.kernels`). Only the speed depends on it.
      nseg: at most this many scan segments whose widths follow the wavefront lengths near
        the band's corners (or the no-band triangle), static; equal-width segments are
        merged. Only the speed (padding lanes vs. compile size) depends on it.

    Returns:
      ``(M, N)`` array of distances in the inputs' float dtype.

    Works eagerly and inside ``jax.jit`` / ``jax.vmap`` with every keyword argument static
    (they fix the kernel's shapes and schedule); the NaN/inf check runs on concrete inputs
    only. Eagerly, one compilation per (shapes, dtype, static arguments).

    Raises:
      ValueError: wrong ndim, channel mismatch, NaN/inf input, negative radius, bad cost.
    """
    check_args(radius, cost)
    xa = as_batch(x, "x")
    ya = xa if y is None else as_batch(y, "y")
    if xa.shape[2] != ya.shape[2]:
        raise ValueError(f"channel mismatch: x has {xa.shape[2]}, y has {ya.shape[2]}")
    check_finite(xa, "x")
    if y is not None:
        check_finite(ya, "y")
    dt = jnp.result_type(xa.dtype, ya.dtype)
    xa, ya = xa.astype(dt), ya.astype(dt)
    M, L1, _ = xa.shape
    N, L2, _ = ya.shape
    if M == 0 or N == 0:
        return jnp.zeros((M, N), dt)
    unroll, nseg = int(unroll), int(nseg)
    isz = jnp.dtype(dt).itemsize
    swap, bm, bn = resolve_blocks(M, N, L1, L2, radius, block, nseg, unroll, isz)
    return matrix_jit(
        xa,
        ya,
        jnp.ones((), dt),
        radius=radius,
        cost=cost,
        block=(bm, bn),
        unroll=unroll,
        nseg=nseg,
        swap=swap,
        pipelined=is_pipelined(L1, L2, radius, isz),
    )


def dtw_distance(
    a: jax.Array | np.ndarray,
    b: jax.Array | np.ndarray,
    *,
    radius: int | None = None,
    cost: Cost = "squared",
) -> jax.Array:
    """DTW distance of two single series ``a`` (L1,) or (L1, C) and ``b`` (L2,) or (L2, C).

    ``radius`` and ``cost`` are static (as in :func:`dtw_distance_matrix`); jittable.
    """
    a, b = jnp.asarray(a), jnp.asarray(b)
    if a.ndim not in (1, 2) or b.ndim not in (1, 2) or a.ndim != b.ndim:
        raise ValueError(f"expected two series of ndim 1 or 2; got {a.shape} and {b.shape}")
    return dtw_distance_matrix(a[None], b[None], radius=radius, cost=cost)[0, 0]
