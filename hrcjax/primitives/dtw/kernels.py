"""The DTW wavefront kernels in pure JAX (thesis Sec 3.4.3), before any square root.

**Algorithm.** The DP runs along anti-diagonals (wavefronts ``k = i + j``) with ``lax.scan``;
each step updates a whole anti-diagonal for a block of ``bm x bn`` (test, train) pairs at
once, the pair block being the trailing (vector) axes. Only allowed cells are computed:

* with a band, and without one for short series (``min(L1, L2)`` up to 466 in float64,
  935 in float32), the wavefront is stored in band coordinates: lane ``p`` is row
  ``lo_k + p``, width about ``r + |L1 - L2| / 2 + 1`` with a band (a wavefront crosses the
  band's ``2r + |L1 - L2| + 1`` diagonals on every other one), up to ``min(L1, L2)``
  without. The scan is cut into at most ``nseg`` segments whose widths follow the wavefront
  lengths near the corners (equal widths are merged, so a narrow band is one loop), so the
  work is the DP's cells plus a few percent with a band, about 25% without (see
  :func:`~hrcjax.primitives.dtw.plan.dtw_cells`,
  :func:`~hrcjax.primitives.dtw.plan.dtw_visited_cells`). The default pair block is small (one
  wavefront at most :data:`~hrcjax.primitives.dtw.plan.BAND_BYTES`, 120 kB): its loop stays on
  one core (XLA splits larger loops over threads, a hand-off per step that cost more than the
  second core gave) with its wavefronts in that core's L2 cache, and the minimum of the three
  predecessors is a compare-and-select (:func:`select_min`) rather than the NaN-propagating
  ``jnp.minimum``; that select also keeps XLA from fusing consecutive steps, so ``unroll``
  steps per iteration rotate the wavefront buffers without copies. Together 1.7-3.4x the
  cells per second of the earlier 1.5 MB blocks (docs/benchmarks.md);
* without a band for longer series the shorter series lies along the wavefront and
  consecutive pair blocks are *pipelined*: the rising half of block ``b + 1``'s DP shares
  each wavefront vector with the falling half of block ``b``'s, so every computed lane is a
  real DP cell (``L1 * L2`` cells per pair, no masked full matrix); only the first period's
  and the final drain's empty halves are idle, one block's worth per call, i.e. a
  ``1 / n_blocks`` overhead. Its blocks are large (1.5 MB wavefronts, split over the cores
  by XLA) and each loop iteration runs three steps, the first two ending in a division by a
  traced 1.0 (exact), which keeps XLA from fusing consecutive steps, so three buffers rotate
  through the two carried wavefronts without copies (see ``_wavefront_scan``). The 1.0
  is an argument of the internal jitted function; called inside an outer ``jax.jit`` it becomes a
  constant that XLA may fold away, which only costs speed.

Both kernels compute ``c + min(up, left, diag)`` with the same local cost, so they return the
same values bit for bit.

The kernels take time-major blocks (``(L, C, pairs)``) and the static schedule of
:mod:`hrcjax.primitives.dtw.plan`; :mod:`hrcjax.primitives.dtw.matrix` lays the inputs out,
picks the kernel and takes the root.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

__all__ = ["banded_block", "banded_matrix", "pipelined_matrix", "select_min"]


def _local_cost(xs, ys, cost: str) -> jax.Array:
    """Summed local cost over channels, one fused elementwise expression.

    ``xs`` and ``ys`` are sequences (one entry per channel) of arrays that broadcast to the
    wavefront shape (W, *pair shape): (W, bm, 1) and (W, 1, bn) for a cross block, (W, P) and
    (W, P) for P independent pairs. Channels are kept as separate contiguous arrays so the
    fused loop reads them without strides.
    """
    total = None
    for xc, yc in zip(xs, ys, strict=True):
        d = xc - yc
        term = jnp.abs(d) if cost == "abs" else d * d
        total = term if total is None else total + term
    return total


def _channels(a: jax.Array, axis: int = 1) -> tuple[jax.Array, ...]:
    """Splits the channel axis into a tuple of arrays (static C)."""
    return tuple(jnp.take(a, c, axis=axis) for c in range(a.shape[axis]))


def select_min(a: jax.Array, b: jax.Array) -> jax.Array:
    """Elementwise minimum of NaN-free arrays.

    ``jnp.minimum`` propagates NaN (``llvm.minimum``: several instructions per vector on x86);
    the DP values are finite or +inf, for which a compare-and-select gives the same value.
    Reading each operand twice also keeps XLA from fusing (and recomputing) the previous
    wavefront step into this one.
    """
    return jnp.where(a < b, a, b)


def _wavefront_scan(step, carry, xs, group: int):
    """``lax.scan`` of ``step(carry, x, fence) -> carry`` with ``group`` steps per iteration.

    The carry holds the last two wavefronts; a one-step body makes XLA copy a wavefront every
    step to rotate them, several steps per body rotate the buffers in place provided XLA keeps
    the steps in separate fused loops. ``fence`` is True for all but the last step of a body,
    for a step that needs to force that (see :func:`pipelined_matrix`). Leftover
    ``n % group`` steps run inline after the loop.
    """
    n = jax.tree_util.tree_leaves(xs)[0].shape[0]
    group = max(1, min(group, n))
    full = (n // group) * group

    def body(c, xg):
        for g in range(group):
            c = step(c, jax.tree_util.tree_map(lambda a, g=g: a[g], xg), g + 1 < group)
        return c, None

    if full:
        head = jax.tree_util.tree_map(lambda a: a[:full].reshape(n // group, group), xs)
        carry, _ = jax.lax.scan(body, carry, head)
    for r in range(full, n):
        carry = step(carry, jax.tree_util.tree_map(lambda a, r=r: a[r], xs), r + 1 < n)
    return carry


# --------------------------------------------------------------------------------------------
# no band: pipelined full wavefronts
# --------------------------------------------------------------------------------------------


def pipelined_matrix(
    X: jax.Array, Y: jax.Array, one: jax.Array, bm: int, bn: int, cost: str, unroll: int
) -> jax.Array:
    """Full DTW (no band) of every pair of blocks; requires L1 <= L2.

    X: (L1, C, Mp) and Y: (L2, C, Np), time-major, Mp = nbm*bm, Np = nbn*bn; ``one`` is a
    traced scalar 1.0 (see ``_wavefront_scan``).
    Returns the accumulated cost (before any sqrt) with shape (Mp, Np).

    Scan step t of block period b (t = 0..L2-1) holds, at lane i (0 <= i < L1), the cell of
    wavefront t of block b when i <= t and the cell of wavefront t + L2 of block b - 1 when
    i > t; both sets are disjoint and together exactly fill the L1 lanes, and all three DP
    neighbours of either kind sit in the previous two vectors at lanes i - 1 and i.
    """
    L1, C, Mp = X.shape
    L2, _, Np = Y.shape
    nbm, nbn = Mp // bm, Np // bn
    nb = nbm * nbn
    dt = X.dtype
    inf = jnp.array(jnp.inf, dt)
    lane = jnp.arange(L1)
    lane3 = lane[:, None, None]
    lane_x = lane[:, None]
    # Final cell (L1-1, L2-1) is wavefront L1+L2-2: at step L1-2 of the next period if L1 >= 2,
    # else at the last step of its own period.
    lag = 1 if L1 >= 2 else 0
    t_split = L1 - 1 if L1 >= 2 else L2  # number of steps before extraction

    def block(b):
        b = jnp.minimum(b, nb - 1)
        bi, bj = b // nbn, b % nbn
        xb = jax.lax.dynamic_slice_in_dim(X, bi * bm, bm, axis=2)
        yb = jax.lax.dynamic_slice_in_dim(Y, bj * bn, bn, axis=2)
        return xb, yb

    def step(carry, t, fence, xn, xo, zrev):
        F1, F2 = carry
        xm = [jnp.where(lane_x <= t, a, b)[:, :, None] for a, b in zip(xn, xo, strict=True)]
        ym = [
            jax.lax.dynamic_slice_in_dim(z, L2 - 1 - t, L1, axis=0)[:, None, :] for z in zrev
        ]  # channel lists of (L1, bm, 1) and (L1, 1, bn)
        c = _local_cost(xm, ym, cost)
        row_inf = jnp.full((1, bm, bn), inf, dt)
        up = jnp.concatenate([row_inf, F1[:-1]], axis=0)
        d0 = jnp.where(t == 0, jnp.zeros((1, bm, bn), dt), row_inf)
        diag = jnp.concatenate([d0, F2[:-1]], axis=0)
        at_edge = lane3 == t  # new block's j = 0 cell: no left / diagonal predecessor
        left = jnp.where(at_edge, inf, F1)
        diag = jnp.where(at_edge & (t > 0), inf, diag)
        new = c + jnp.minimum(up, jnp.minimum(left, diag))
        return (new / one if fence else new, F1)

    def period(carry, b):
        F1, F2, xo, yo = carry
        xn, yn = block(b)
        # lane i at step t reads y_new[t - i] (i <= t) or y_old[t + L2 - i] (i > t); with
        # z = concat(y_old, y_new) both are z[t + L2 - i] = zrev[L2 - 1 - t + i].
        zrev = jnp.concatenate([yo, yn], axis=0)[::-1]
        body = partial(step, xn=_channels(xn), xo=_channels(xo), zrev=_channels(zrev))
        ts = jnp.arange(L2, dtype=jnp.int32)
        F1, F2 = _wavefront_scan(body, (F1, F2), ts[:t_split], unroll)
        out = F1[L1 - 1]
        if t_split < L2:
            F1, F2 = _wavefront_scan(body, (F1, F2), ts[t_split:], unroll)
        return (F1, F2, xn, yn), out

    init = (
        jnp.full((L1, bm, bn), inf, dt),
        jnp.full((L1, bm, bn), inf, dt),
        jnp.zeros((L1, C, bm), dt),
        jnp.zeros((L2, C, bn), dt),
    )
    carry, outs = jax.lax.scan(period, init, jnp.arange(nb, dtype=jnp.int32))
    if lag:
        # drain: only the first L1 - 1 steps of one more period, to finish the last block
        F1, F2, xo, yo = carry
        zrev = jnp.concatenate([yo, yo], axis=0)[::-1]
        body = partial(step, xn=_channels(xo), xo=_channels(xo), zrev=_channels(zrev))
        F1, _ = _wavefront_scan(body, (F1, F2), jnp.arange(t_split, dtype=jnp.int32), unroll)
        outs = jnp.concatenate([outs[1:], F1[None, L1 - 1]], axis=0)
    outs = outs.reshape(nbm, nbn, bm, bn)
    return outs.transpose(0, 2, 1, 3).reshape(Mp, Np)


# --------------------------------------------------------------------------------------------
# wavefronts in band coordinates, segmented widths
# --------------------------------------------------------------------------------------------


def banded_block(
    xb: jax.Array, yb: jax.Array, plan: dict, cost: str, unroll: int
) -> jax.Array:
    """DTW of a block in band coordinates (any band, or none), before any sqrt.

    xb: ``(L1, C, *bx)``, yb: ``(L2, C, *by)`` with bx, by broadcasting to the pair shape B:
    (bm, 1) and (1, bn) for a cross block, (P,) and (P,) for P independent pairs.
    Returns the accumulated cost of shape B.
    """
    L1, C = xb.shape[:2]
    L2 = yb.shape[0]
    B = jnp.broadcast_shapes(xb.shape[2:], yb.shape[2:])
    nb = len(B)
    dt = xb.dtype
    inf = jnp.array(jnp.inf, dt)
    wmax = max(w for _, _, w in plan["segs"])
    tail = ((0, 0),) * (1 + len(xb.shape[2:]))
    xp = _channels(jnp.pad(xb, ((0, wmax),) + tail))
    # yrev[q] = y[L2 - 1 - q], padded by wmax in front: cell j = k - i reads
    # yp[L2 - 1 - k + lo_k + p + wmax] for lane p.
    yp = _channels(jnp.pad(yb[::-1], ((wmax, wmax),) + ((0, 0),) * (1 + len(yb.shape[2:]))))
    # Fronts are kept padded: row 0 and row W+1 are outside the band (inf); lane p is row p+1.
    w0 = plan["segs"][0][2]
    F1 = jnp.full((w0 + 2, *B), inf, dt)
    F2 = F1.at[0].set(0.0)  # D[-1, -1] = 0 for the first cell
    for a, b, w in plan["segs"]:
        cur = F1.shape[0] - 2
        if w > cur:
            padw = ((0, w - cur),) + ((0, 0),) * nb
            F1 = jnp.pad(F1, padw, constant_values=jnp.inf)
            F2 = jnp.pad(F2, padw, constant_values=jnp.inf)
        elif w < cur:
            F1, F2 = F1[: w + 2], F2[: w + 2]
        xs = tuple(jnp.asarray(plan[n][a:b], jnp.int32) for n in ("k", "lo", "cnt", "s1", "s2"))
        lanes = jnp.arange(w).reshape((w,) + (1,) * nb)

        def step(carry, inp, fence, w=w, lanes=lanes):
            del fence  # not needed: select_min keeps XLA from fusing consecutive steps
            F1, F2 = carry
            k, lo, cnt, s1, s2 = inp
            xi = [jax.lax.dynamic_slice_in_dim(a, lo, w, axis=0) for a in xp]
            yj = [jax.lax.dynamic_slice_in_dim(a, L2 - 1 - k + lo + wmax, w, axis=0) for a in yp]
            c = _local_cost(xi, yj, cost)
            up = jax.lax.dynamic_slice_in_dim(F1, s1, w, axis=0)  # (i-1, j)
            left = jax.lax.dynamic_slice_in_dim(F1, s1 + 1, w, axis=0)  # (i, j-1)
            diag = jax.lax.dynamic_slice_in_dim(F2, s1 + s2, w, axis=0)  # (i-1, j-1)
            new = c + select_min(select_min(up, left), diag)
            new = jnp.where(lanes < cnt, new, inf)
            row_inf = jnp.full((1, *B), inf, dt)
            return (jnp.concatenate([row_inf, new, row_inf], axis=0), F1)

        F1, F2 = _wavefront_scan(step, (F1, F2), xs, unroll)
    return F1[plan["last"] + 1]


def banded_matrix(
    X: jax.Array, Y: jax.Array, bm: int, bn: int, plan: dict, cost: str, unroll: int
) -> jax.Array:
    """DTW of every (test, train) pair: X (L1, C, Mp), Y (L2, C, Np), Mp = nbm*bm,
    Np = nbn*bn, one ``bm x bn`` block per ``lax.map`` step. Returns (Mp, Np), before sqrt."""
    L1, C, Mp = X.shape
    L2, _, Np = Y.shape
    nbm, nbn = Mp // bm, Np // bn

    def one_block(b):
        bi, bj = b // nbn, b % nbn
        xb = jax.lax.dynamic_slice_in_dim(X, bi * bm, bm, axis=2)
        yb = jax.lax.dynamic_slice_in_dim(Y, bj * bn, bn, axis=2)
        return banded_block(xb[..., None], yb[:, :, None, :], plan, cost, unroll)

    outs = jax.lax.map(one_block, jnp.arange(nbm * nbn, dtype=jnp.int32))
    return outs.reshape(nbm, nbn, bm, bn).transpose(0, 2, 1, 3).reshape(Mp, Np)

