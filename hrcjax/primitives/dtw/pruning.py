"""Exact nearest-neighbour search with LB_Keogh pruning (thesis Sec 3.4.3, k-NN with DTW).

:func:`lb_keogh` is a lower bound of the banded DTW for equal lengths;
:func:`dtw_nearest_neighbours` runs the full DTW only on candidates whose bound can still beat
the current k-th best, in rounds of paired DTW calls (:data:`paired_jit`, the banded kernel of
:mod:`hrcjax.primitives.dtw.kernels` on independent pairs), and returns the same neighbours as
sorting a full :func:`~hrcjax.primitives.dtw.matrix.dtw_distance_matrix` row.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.primitives.dtw.inputs import Cost, as_batch, check_args, check_finite
from hrcjax.primitives.dtw.kernels import banded_block
from hrcjax.primitives.dtw.matrix import dtw_distance_matrix
from hrcjax.primitives.dtw.plan import NSEG, UNROLL, band_plan
from hrcjax.tracing import is_concrete

__all__ = [
    "LB_STATIC",
    "PAIRED_STATIC",
    "dtw_nearest_neighbours",
    "lb_keogh",
    "lb_keogh_impl",
    "lb_keogh_jit",
    "paired_impl",
    "paired_jit",
]


def _envelope(y: jax.Array, radius: int) -> tuple[jax.Array, jax.Array]:
    """Running max / min of y (N, L, C) over windows [j - r, j + r]."""
    pad = ((0, 0), (radius, radius), (0, 0))
    up = jnp.pad(y, pad, constant_values=-jnp.inf)
    dn = jnp.pad(y, pad, constant_values=jnp.inf)
    win = (1, 2 * radius + 1, 1)
    upper = jax.lax.reduce_window(up, -jnp.inf, jax.lax.max, win, (1, 1, 1), "VALID")
    lower = jax.lax.reduce_window(dn, jnp.inf, jax.lax.min, win, (1, 1, 1), "VALID")
    return upper, lower


def lb_keogh_impl(x: jax.Array, y: jax.Array, radius: int, cost: str) -> jax.Array:
    """LB_Keogh bounds (M, N) of x (M, L, C) against y (N, L, C); ``radius`` and ``cost``
    static (:func:`lb_keogh` checks the inputs and calls the jitted :data:`lb_keogh_jit`)."""
    upper, lower = _envelope(y, radius)  # (N, L, C)
    xe = x[:, None]  # (M, 1, L, C)
    excess = jnp.maximum(xe - upper[None], 0.0) + jnp.maximum(lower[None] - xe, 0.0)
    if cost == "abs":
        return jnp.sum(excess, axis=(2, 3))
    return jnp.sqrt(jnp.sum(excess * excess, axis=(2, 3)))


# The jitted kernels are module attributes built from the pure ``*_impl`` functions so that a
# test can rebuild one around ``chex.assert_max_traces`` with the same static arguments.
#: The static arguments of :func:`lb_keogh_impl` (those of :data:`lb_keogh_jit`).
LB_STATIC = ("radius", "cost")
#: :func:`lb_keogh_impl`, jitted; :func:`lb_keogh` calls it.
lb_keogh_jit = jax.jit(lb_keogh_impl, static_argnames=LB_STATIC)


def lb_keogh(
    x: jax.Array | np.ndarray,
    y: jax.Array | np.ndarray,
    *,
    radius: int,
    cost: Cost = "squared",
) -> jax.Array:
    """LB_Keogh lower bound of the banded DTW for equal-length series.

    For each query ``x_m`` and candidate ``y_n`` (shapes as in :func:`dtw_distance_matrix`, same
    length L) with the envelope ``U_j = max y[j-r..j+r]``, ``L_j = min y[j-r..j+r]``:
    ``sum_i e_i`` (``"abs"``) or ``sqrt(sum_i e_i**2)`` (``"squared"``) where
    ``e_i = max(x_i - U_i, 0) + max(L_i - x_i, 0)`` per channel.
    Every warping path of the band visits each row ``i`` at a column within ``r`` of ``i``, so
    the bound never exceeds ``dtw_distance_matrix(x, y, radius=r, cost=cost)``. Returns (M, N).
    ``radius`` and ``cost`` are static; jittable (the NaN/inf check runs on concrete inputs only).
    """
    check_args(radius, cost)
    if radius is None:
        raise ValueError("lb_keogh needs an integer radius")
    xa, ya = as_batch(x, "x"), as_batch(y, "y")
    if xa.shape[1:] != ya.shape[1:]:
        raise ValueError(f"lb_keogh needs equal lengths and channels; got {xa.shape}, {ya.shape}")
    check_finite(xa, "x")
    check_finite(ya, "y")
    dt = jnp.result_type(xa.dtype, ya.dtype)
    return lb_keogh_jit(xa.astype(dt), ya.astype(dt), radius=int(radius), cost=cost)


def dtw_nearest_neighbours(
    x: jax.Array | np.ndarray,
    y: jax.Array | np.ndarray,
    *,
    k: int = 1,
    radius: int | None = None,
    cost: Cost = "squared",
    chunk: int = 64,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Exact k nearest train series (by DTW) of each test series, with LB_Keogh pruning.

    Candidates of all queries are visited in increasing lower-bound order, ``chunk`` at a time
    per query; a query stops once its k-th best exact distance is <= the next lower bound, so
    the result equals sorting a full :func:`dtw_distance_matrix` row by (distance, index)
    (pruning needs equal lengths and an integer radius; otherwise every pair is computed).
    The rounds are a host-side loop over jitted calls, so this function is host-only: it needs
    concrete ``x`` and ``y`` and cannot run inside ``jax.jit`` (use :func:`dtw_distance_matrix`
    there). Its paired DTW calls are padded to a power of two >= 256 pairs, so a search compiles
    at most a few shapes.

    Returns:
      ``(indices (M, k), distances (M, k), n_dtw)`` with neighbours sorted by (distance,
      train index) and ``n_dtw`` the number of full DTW evaluations performed.
    """
    check_args(radius, cost)
    for name, arr in (("x", x), ("y", y)):
        if not is_concrete(arr):
            raise TypeError(
                f"dtw_nearest_neighbours is host-only and needs a concrete {name}; got a traced "
                "value (inside jit use dtw_distance_matrix)"
            )
    xa, ya = as_batch(x, "x"), as_batch(y, "y")
    M, N = xa.shape[0], ya.shape[0]
    if not 1 <= k <= N:
        raise ValueError(f"k must be in [1, N={N}]; got {k}")
    if radius is None or xa.shape[1:] != ya.shape[1:]:
        D = np.asarray(dtw_distance_matrix(xa, ya, radius=radius, cost=cost))
        order = np.lexsort((np.broadcast_to(np.arange(N), D.shape), D), axis=1)[:, :k]
        return order, np.take_along_axis(D, order, axis=1), M * N
    lb = np.asarray(lb_keogh(xa, ya, radius=radius, cost=cost))
    order = np.argsort(lb, axis=1, kind="stable")
    exact = np.full((M, N), np.inf)
    done = np.zeros(M, bool)
    n_dtw = 0
    xn, yn = np.asarray(xa), np.asarray(ya)
    for start in range(0, N, chunk):
        active = np.flatnonzero(~done)
        if active.size == 0:
            break
        cols = order[active, start : start + chunk]  # (A, c)
        # one paired call: every active query against its own next candidates
        qa = np.repeat(active, cols.shape[1])
        qc = cols.reshape(-1)
        d = _paired(xn[qa], yn[qc], radius, cost)
        exact[qa, qc] = d
        n_dtw += qa.size
        nxt = start + chunk
        kth = np.sort(exact[active], axis=1)[:, k - 1]
        if nxt < N:
            bound = lb[active, order[active, nxt]]
            done[active[kth < bound]] = True  # strict: equal distances rank by index
        else:
            done[active] = True
    idx = np.lexsort((np.broadcast_to(np.arange(N), exact.shape), exact), axis=1)[:, :k]
    return idx, np.take_along_axis(exact, idx, axis=1), n_dtw


def _paired(a: np.ndarray, b: np.ndarray, radius: int | None, cost: str) -> np.ndarray:
    """DTW of a[p] vs b[p] for each p (host helper for pruning).

    Pads P to a power of two >= 256 so that only a few shapes are ever compiled.
    """
    P = a.shape[0]
    chunk = 256
    Pp = max(chunk, 1 << math.ceil(math.log2(max(P, 1))))
    ap = np.concatenate([a, np.repeat(a[-1:], Pp - P, 0)])
    bp = np.concatenate([b, np.repeat(b[-1:], Pp - P, 0)])
    aj, bj = jnp.asarray(ap), jnp.asarray(bp)
    out = paired_jit(aj, bj, radius=radius, cost=cost, chunk=chunk)
    return np.asarray(out)[:P]


def paired_impl(
    a: jax.Array, b: jax.Array, radius: int | None, cost: str, chunk: int
) -> jax.Array:
    """DTW of a[p] (L1, C) vs b[p] (L2, C), p < P (a multiple of chunk) -> (P,)."""
    P, L1, C = a.shape
    L2 = b.shape[1]
    plan = band_plan(L1, L2, radius, NSEG, UNROLL)

    def one_chunk(i):
        xb = jax.lax.dynamic_slice_in_dim(a, i * chunk, chunk, axis=0).transpose(1, 2, 0)
        yb = jax.lax.dynamic_slice_in_dim(b, i * chunk, chunk, axis=0).transpose(1, 2, 0)
        return banded_block(xb, yb, plan, cost, UNROLL)

    acc = jax.lax.map(one_chunk, jnp.arange(P // chunk)).reshape(-1)
    return jnp.sqrt(acc) if cost == "squared" else acc


#: The static arguments of :func:`paired_impl` (those of :data:`paired_jit`).
PAIRED_STATIC = ("radius", "cost", "chunk")
#: :func:`paired_impl`, jitted; the pruned search calls it.
paired_jit = jax.jit(paired_impl, static_argnames=PAIRED_STATIC)
