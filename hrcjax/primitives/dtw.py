"""Dynamic time warping (DTW) distance matrices in pure JAX.

The thesis (Sec 3.4.3) classifies windows of learned-primitive time series with k-NN and DTW.
This module computes the full test x train DTW distance matrix in one jitted call:

* ``x`` of shape ``(M, L1)`` or ``(M, L1, C)`` (test) against ``y`` of shape ``(N, L2)`` or
  ``(N, L2, C)`` (train), lengths and channel count static; the result has shape ``(M, N)``.
* **Recurrence.** ``D[-1, -1] = 0``, ``D[i, -1] = D[-1, j] = inf`` and
  ``D[i, j] = c(x_i, y_j) + min(D[i-1, j], D[i, j-1], D[i-1, j-1])``.
* **Local cost** ``cost="squared"`` (default): ``c = sum_ch (x_i - y_j)**2`` and the returned
  distance is ``sqrt(D[L1-1, L2-1])``. This is exactly what tslearn ``cdist_dtw`` and
  dtaidistance ``distance_matrix_fast`` (default ``inner_dist="squared euclidean"``, also
  ``dtw_ndim``) return: the square root of the summed squares along the optimal path.
  ``cost="abs"``: ``c = sum_ch |x_i - y_j|`` and the distance is ``D[L1-1, L2-1]`` itself (no
  root). For univariate series it equals dtaidistance with ``inner_dist="euclidean"``; for
  several channels it is the L1 (Manhattan) sum over channels, which neither peer offers.
* **Sakoe-Chiba band** ``radius=r`` (``None``: no band). Cell ``(i, j)`` is allowed when
  ``min(0, L2 - L1) - r <= j - i <= max(0, L2 - L1) + r``. For equal lengths that is
  ``|i - j| <= r``; for unequal lengths the band is the strip between the diagonal from
  ``(0, 0)`` and the diagonal into ``(L1-1, L2-1)``, widened by ``r`` on both sides, so
  ``(L1-1, L2-1)`` is always reachable (this is not a band around the scaled diagonal
  ``j = i * L2 / L1``). This is the same set of cells as tslearn
  ``sakoe_chiba_radius=r`` and dtaidistance ``window=r + 1`` (dtaidistance keeps
  ``|i - j| < window``, widened by the length difference in the same way). ``radius=0`` with
  equal lengths is the Euclidean (``"squared"``) or Manhattan (``"abs"``) distance.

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
  :func:`dtw_cells`, :func:`dtw_visited_cells`). The default pair block is small (one
  wavefront at most ``_BAND_BYTES``, 120 kB): its loop stays on one core (XLA splits larger
  loops over threads, a hand-off per step that cost more than the second core gave) with its
  wavefronts in that core's L2 cache, and the minimum of the three predecessors is a
  compare-and-select (``_min``) rather than the NaN-propagating ``jnp.minimum``; that
  select also keeps XLA from fusing consecutive steps, so ``unroll`` steps per iteration
  rotate the wavefront buffers without copies. Together 1.7-3.4x the cells per second of the
  earlier 1.5 MB blocks (docs/benchmarks.md, issue 16);
* without a band for longer series the shorter series lies along the wavefront and
  consecutive pair blocks are *pipelined*: the rising half of block ``b + 1``'s DP shares
  each wavefront vector with the falling half of block ``b``'s, so every computed lane is a
  real DP cell (``L1 * L2`` cells per pair, no masked full matrix); only the first period's
  and the final drain's empty halves are idle, one block's worth per call, i.e. a
  ``1 / n_blocks`` overhead. Its blocks are large (1.5 MB wavefronts, split over the cores
  by XLA) and each loop iteration runs three steps, the first two ending in a division by a
  traced 1.0 (exact), which keeps XLA from fusing consecutive steps, so three buffers rotate
  through the two carried wavefronts without copies (see ``_wavefront_scan``). The 1.0 is an
  argument of the internal jitted function; called inside an outer ``jax.jit`` it becomes a
  constant that XLA may fold away, which only costs speed.

Both kernels compute ``c + min(up, left, diag)`` with the same local cost, so they return the
same values bit for bit.

Memory is bounded by the pair block (a few wavefronts of ``width x bm x bn``) plus the inputs
and the ``(M, N)`` output, so thousands x thousands of pairs fit; the blocks are iterated inside
the jitted call (``lax.scan`` / ``lax.map``), one block shape per call. ``M`` and ``N`` are
padded up to whole blocks (padding pairs are computed and dropped).

Dtype: computations use the inputs' floating dtype (float32 or float64; float64 needs
``jax.enable_x64``, otherwise JAX stores it as float32). Integer input is cast to the default
float dtype.

Optional exact pruning for nearest-neighbour search: :func:`lb_keogh` (a lower bound of the
banded DTW for equal lengths) and :func:`dtw_nearest_neighbours`, which only runs the full DTW
on candidates whose bound can still beat the current k-th best.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.tracing import is_concrete

__all__ = [
    "Cost",
    "dtw_distance_matrix",
    "dtw_distance",
    "dtw_cells",
    "dtw_visited_cells",
    "lb_keogh",
    "dtw_nearest_neighbours",
]

Cost = Literal["abs", "squared"]

_COSTS = ("abs", "squared")


# --------------------------------------------------------------------------------------------
# input handling
# --------------------------------------------------------------------------------------------


def _as_batch(a: jax.Array | np.ndarray, name: str) -> jax.Array:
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


def _check_finite(arr: jax.Array, name: str) -> None:
    if not is_concrete(arr):
        return
    if not bool(jnp.all(jnp.isfinite(arr))):
        raise ValueError(f"{name} contains NaN or inf values")


def _check_args(radius: int | None, cost: str) -> None:
    if cost not in _COSTS:
        raise ValueError(f"cost must be one of {_COSTS}; got {cost!r}")
    if radius is not None:
        if isinstance(radius, bool) or not isinstance(radius, int | np.integer):
            raise ValueError(f"radius must be a non-negative int or None; got {radius!r}")
        if radius < 0:
            raise ValueError(f"radius must be >= 0 (or None for no band); got {radius}")


def _band_limits(L1: int, L2: int, radius: int | None) -> tuple[int, int]:
    """Allowed range ``[dlo, dhi]`` of ``j - i``."""
    if radius is None:
        return -(L1 - 1), L2 - 1
    return max(min(0, L2 - L1) - radius, -(L1 - 1)), min(max(0, L2 - L1) + radius, L2 - 1)


def _is_full_band(L1: int, L2: int, radius: int | None) -> bool:
    dlo, dhi = _band_limits(L1, L2, radius)
    return dlo == -(L1 - 1) and dhi == L2 - 1


def _pipelined(L1: int, L2: int, radius: int | None, itemsize: int) -> bool:
    """Whether the pipelined kernel runs: no band, and series too long for a 32-pair block of
    the banded kernel's wavefronts (``min(L1, L2)`` lanes wide) to fit ``_BAND_BYTES``."""
    width = min(L1, L2) + 2
    return _is_full_band(L1, L2, radius) and width * 32 * itemsize > _BAND_BYTES


def dtw_cells(L1: int, L2: int, radius: int | None = None) -> int:
    """Number of DP cells of one ``L1 x L2`` DTW with Sakoe-Chiba ``radius`` (None: all)."""
    dlo, dhi = _band_limits(L1, L2, radius)
    i = np.arange(L1)
    lo = np.maximum(0, i + dlo)
    hi = np.minimum(L2 - 1, i + dhi)
    return int(np.sum(np.maximum(hi - lo + 1, 0)))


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


def _min(a: jax.Array, b: jax.Array) -> jax.Array:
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
    for a step that needs to force that (see :func:`_pipelined_matrix`). Leftover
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


def _pipelined_matrix(
    X: jax.Array, Y: jax.Array, one: jax.Array, bm: int, bn: int, cost: str, unroll: int
) -> jax.Array:
    """Full DTW (no band) of every pair of blocks; requires L1 <= L2.

    X: (L1, C, Mp) and Y: (L2, C, Np), time-major, Mp = nbm*bm, Np = nbn*bn; ``one`` is a
    traced scalar 1.0 (see :func:`_wavefront_scan`).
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


def _pipelined_visited(L1: int, L2: int, n_blocks: int, pairs_per_block: int) -> int:
    """Wavefront lanes the pipelined kernel computes (every one a DP cell except the drain's
    new-block half): ``n_blocks`` periods of L2 steps x L1 lanes plus L1 - 1 drain steps."""
    L1, L2 = min(L1, L2), max(L1, L2)
    drain = (L1 - 1) * L1 if L1 >= 2 else 0
    return (n_blocks * L1 * L2 + drain) * pairs_per_block


# --------------------------------------------------------------------------------------------
# wavefronts in band coordinates, segmented widths
# --------------------------------------------------------------------------------------------


def _band_plan(L1: int, L2: int, radius: int | None, nseg: int, group: int) -> dict:
    """Static schedule: per wavefront k its first row lo_k, cell count, shifts; segments.

    At most ``nseg`` segments (fewer for short scans), inner boundaries on multiples of
    ``group`` so that the ``group``-step loop bodies leave no tail steps.
    """
    dlo, dhi = _band_limits(L1, L2, radius)
    k = np.arange(L1 + L2 - 1)
    lo = np.maximum.reduce([np.zeros_like(k), k - L2 + 1, -((dhi - k) // 2)])
    hi = np.minimum.reduce([np.full_like(k, L1 - 1), k, (k - dlo) // 2])
    cnt = hi - lo + 1
    lo_prev = np.concatenate([[0, 0], lo[:-1]])  # lo_{k-1} with lo_{-1} = lo_{-2} = 0
    s1 = lo - lo_prev[1:]
    s2 = lo_prev[1:] - lo_prev[:-1]
    # short scans: fewer segments (compile time matters more than a few padded lanes)
    nseg = max(1, min(nseg, len(k) // 64))
    g = max(1, group)
    inner = g * np.round(np.linspace(0, len(k), nseg + 1)[1:-1] / g).astype(int)
    bounds = np.unique(np.concatenate([[0], inner, [len(k)]]))
    segs: list[tuple[int, int, int]] = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        w = int(cnt[a:b].max())
        if segs and segs[-1][2] == w:  # same width: one loop (less to compile)
            segs[-1] = (segs[-1][0], int(b), w)
        else:
            segs.append((int(a), int(b), w))
    return dict(
        k=k,
        lo=lo,
        cnt=cnt,
        s1=s1,
        s2=s2,
        segs=segs,
        last=int(L1 - 1 - lo[-1]),
        visited=int(sum((b - a) * w for a, b, w in segs)),
        cells=int(cnt.sum()),
    )


def _banded_block(
    xb: jax.Array, yb: jax.Array, plan: dict, cost: str, unroll: int
) -> jax.Array:
    """DTW of a block in band coordinates (any band, or none), before any sqrt.

    xb: (L1, C, *bx), yb: (L2, C, *by) with bx, by broadcasting to the pair shape B:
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
            del fence  # not needed: _min keeps XLA from fusing consecutive steps
            F1, F2 = carry
            k, lo, cnt, s1, s2 = inp
            xi = [jax.lax.dynamic_slice_in_dim(a, lo, w, axis=0) for a in xp]
            yj = [jax.lax.dynamic_slice_in_dim(a, L2 - 1 - k + lo + wmax, w, axis=0) for a in yp]
            c = _local_cost(xi, yj, cost)
            up = jax.lax.dynamic_slice_in_dim(F1, s1, w, axis=0)  # (i-1, j)
            left = jax.lax.dynamic_slice_in_dim(F1, s1 + 1, w, axis=0)  # (i, j-1)
            diag = jax.lax.dynamic_slice_in_dim(F2, s1 + s2, w, axis=0)  # (i-1, j-1)
            new = c + _min(_min(up, left), diag)
            new = jnp.where(lanes < cnt, new, inf)
            row_inf = jnp.full((1, *B), inf, dt)
            return (jnp.concatenate([row_inf, new, row_inf], axis=0), F1)

        F1, F2 = _wavefront_scan(step, (F1, F2), xs, unroll)
    return F1[plan["last"] + 1]


def _banded_matrix(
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
        return _banded_block(xb[..., None], yb[:, :, None, :], plan, cost, unroll)

    outs = jax.lax.map(one_block, jnp.arange(nbm * nbn, dtype=jnp.int32))
    return outs.reshape(nbm, nbn, bm, bn).transpose(0, 2, 1, 3).reshape(Mp, Np)


# --------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------


def _even_split(n: int, target: int, grow: bool = True) -> int:
    """Block size near ``target`` (within [target/2, 2 target], or [target/2, target] without
    ``grow``) that pads n the least."""
    target = max(1, min(target, n))
    cands = range(max(1, target // 2), min(n, 2 * target if grow else target) + 1)
    return min(cands, key=lambda b: (-(-n // b) * b - n, abs(b - target)))


# Pair blocks: the banded kernel's default block keeps one wavefront under _BAND_BYTES, so the
# step's loop stays below XLA's threshold for splitting a loop over threads (about 128 KiB of
# output) and its few wavefronts stay in the core's L2 cache: its steps are short (microseconds)
# and a thread hand-off per step cost more than the second core gave. The pipelined kernel
# (no band, long series) has longer steps, which XLA splits over the cores.
_BAND_BYTES = 120_000
_PIPELINED_BYTES = 1_500_000
_UNROLL = 3  # wavefront steps per loop iteration
_NSEG = 8  # at most this many scan segments of the banded kernel


def _default_block(
    width: int, M: int, N: int, itemsize: int, pipelined: bool = False
) -> tuple[int, int]:
    """Default ``(bm, bn)`` for wavefronts of ``width`` lanes.

    Banded kernel: 32 train series along the vector axis (``N`` if smaller, split evenly),
    then as many test series as keep one wavefront (``width + 2`` lanes, ``bm x bn`` pairs)
    within ``_BAND_BYTES``, then, if every test series fits, a wider train axis.
    Pipelined kernel: about ``_PIPELINED_BYTES`` per wavefront, shrunk (down to 32 pairs)
    until the matrix has at least 4 blocks, since that kernel idles one block's worth of
    lanes per call.
    """
    if not pipelined:
        lane_bytes = (max(width, 1) + 2) * itemsize
        bn = _even_split(N, min(32, N), grow=False)
        bm = _even_split(M, int(np.clip(_BAND_BYTES // (lane_bytes * bn), 1, M)), grow=False)
        if bm == M and bn < N:
            bn = _even_split(N, int(np.clip(_BAND_BYTES // (lane_bytes * bm), bn, N)), False)
        return bm, bn
    pairs = int(np.clip(_PIPELINED_BYTES / (max(width, 1) * itemsize), 64, 4096))
    bn = int(min(32 if itemsize == 8 else 64, N))
    bm = int(max(1, min(M, pairs // max(bn, 1))))
    if bm * bn < pairs and bn < N:  # few test items: widen the train axis instead
        bn = int(min(N, max(bn, pairs // bm)))
    bm, bn = _even_split(M, bm), _even_split(N, bn)
    while -(-M // bm) * -(-N // bn) < 4 and bm * bn >= 64:
        if bm > 1:
            bm = _even_split(M, -(-bm // 2))
        else:
            bn = _even_split(N, -(-bn // 2))
    return bm, bn


def _matrix_impl(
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
    :func:`_pipelined_matrix`), every argument after it static; ``pipelined`` picks the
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
        acc = _pipelined_matrix(X, Y, one, bm, bn, cost, unroll)
    else:
        plan = _band_plan(L1, L2, radius, nseg, unroll)
        acc = _banded_matrix(X, Y, bm, bn, plan, cost, unroll)
    acc = acc[:M, :N]
    out = jnp.sqrt(acc) if cost == "squared" else acc
    return out.T if swap else out


# The jitted kernels are module attributes built from pure ``_*_impl`` functions so that a test
# can rebuild one around ``chex.assert_max_traces`` (``jax.jit(chex.assert_max_traces(impl),
# static_argnames=_*_STATIC)``) and check that it compiles once per shape.
_MATRIX_STATIC = ("radius", "cost", "block", "unroll", "nseg", "swap", "pipelined")
_matrix_jit = jax.jit(_matrix_impl, static_argnames=_MATRIX_STATIC)


def _resolve_blocks(
    M: int,
    N: int,
    L1: int,
    L2: int,
    radius: int | None,
    block: tuple[int, int] | None,
    nseg: int,
    unroll: int,
    itemsize: int,
) -> tuple[bool, int, int]:
    """(swap, bm, bn) in the kernel's orientation (after putting the shorter series first)."""
    swap = L1 > L2 and _pipelined(L1, L2, radius, itemsize)
    Ms, Ns, La, Lb = (N, M, L2, L1) if swap else (M, N, L1, L2)
    if block is None:
        pipelined = _pipelined(La, Lb, radius, itemsize)
        if pipelined:
            width = La
        else:
            width = max(w for _, _, w in _band_plan(La, Lb, radius, nseg, unroll)["segs"])
        block = _default_block(width, Ms, Ns, itemsize, pipelined)
    elif swap:
        block = (block[1], block[0])
    bm, bn = int(block[0]), int(block[1])
    if bm < 1 or bn < 1:
        raise ValueError(f"block sizes must be >= 1; got {block}")
    return swap, min(bm, Ms), min(bn, Ns)


def dtw_visited_cells(
    M: int,
    N: int,
    L1: int,
    L2: int,
    *,
    radius: int | None = None,
    block: tuple[int, int] | None = None,
    unroll: int = _UNROLL,
    nseg: int = _NSEG,
    itemsize: int = 8,
) -> int:
    """Wavefront lanes :func:`dtw_distance_matrix` computes for an (M, N) matrix, padding
    pairs and lanes outside the band included (compare with ``M * N * dtw_cells(...)``)."""
    swap, bm, bn = _resolve_blocks(M, N, L1, L2, radius, block, nseg, unroll, itemsize)
    Ms, Ns, La, Lb = (N, M, L2, L1) if swap else (M, N, L1, L2)
    nblocks = -(-Ms // bm) * -(-Ns // bn)
    if _pipelined(La, Lb, radius, itemsize):
        return _pipelined_visited(La, Lb, nblocks, bm * bn)
    return _band_plan(La, Lb, radius, nseg, unroll)["visited"] * nblocks * bm * bn


def dtw_distance_matrix(
    x: jax.Array | np.ndarray,
    y: jax.Array | np.ndarray | None = None,
    *,
    radius: int | None = None,
    cost: Cost = "squared",
    block: tuple[int, int] | None = None,
    unroll: int = _UNROLL,
    nseg: int = _NSEG,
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
        the pipelined kernel needs a multiple of 3 for that (see ``_wavefront_scan``). Only
        the speed depends on it.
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
    _check_args(radius, cost)
    xa = _as_batch(x, "x")
    ya = xa if y is None else _as_batch(y, "y")
    if xa.shape[2] != ya.shape[2]:
        raise ValueError(f"channel mismatch: x has {xa.shape[2]}, y has {ya.shape[2]}")
    _check_finite(xa, "x")
    if y is not None:
        _check_finite(ya, "y")
    dt = jnp.result_type(xa.dtype, ya.dtype)
    xa, ya = xa.astype(dt), ya.astype(dt)
    M, L1, _ = xa.shape
    N, L2, _ = ya.shape
    if M == 0 or N == 0:
        return jnp.zeros((M, N), dt)
    unroll, nseg = int(unroll), int(nseg)
    isz = jnp.dtype(dt).itemsize
    swap, bm, bn = _resolve_blocks(M, N, L1, L2, radius, block, nseg, unroll, isz)
    return _matrix_jit(
        xa,
        ya,
        jnp.ones((), dt),
        radius=radius,
        cost=cost,
        block=(bm, bn),
        unroll=unroll,
        nseg=nseg,
        swap=swap,
        pipelined=_pipelined(L1, L2, radius, isz),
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


# --------------------------------------------------------------------------------------------
# LB_Keogh pruning for nearest-neighbour search
# --------------------------------------------------------------------------------------------


def _envelope(y: jax.Array, radius: int) -> tuple[jax.Array, jax.Array]:
    """Running max / min of y (N, L, C) over windows [j - r, j + r]."""
    pad = ((0, 0), (radius, radius), (0, 0))
    up = jnp.pad(y, pad, constant_values=-jnp.inf)
    dn = jnp.pad(y, pad, constant_values=jnp.inf)
    win = (1, 2 * radius + 1, 1)
    upper = jax.lax.reduce_window(up, -jnp.inf, jax.lax.max, win, (1, 1, 1), "VALID")
    lower = jax.lax.reduce_window(dn, jnp.inf, jax.lax.min, win, (1, 1, 1), "VALID")
    return upper, lower


def _lb_keogh_impl(x: jax.Array, y: jax.Array, radius: int, cost: str) -> jax.Array:
    upper, lower = _envelope(y, radius)  # (N, L, C)
    xe = x[:, None]  # (M, 1, L, C)
    excess = jnp.maximum(xe - upper[None], 0.0) + jnp.maximum(lower[None] - xe, 0.0)
    if cost == "abs":
        return jnp.sum(excess, axis=(2, 3))
    return jnp.sqrt(jnp.sum(excess * excess, axis=(2, 3)))


_LB_STATIC = ("radius", "cost")
_lb_keogh_jit = jax.jit(_lb_keogh_impl, static_argnames=_LB_STATIC)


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
    _check_args(radius, cost)
    if radius is None:
        raise ValueError("lb_keogh needs an integer radius")
    xa, ya = _as_batch(x, "x"), _as_batch(y, "y")
    if xa.shape[1:] != ya.shape[1:]:
        raise ValueError(f"lb_keogh needs equal lengths and channels; got {xa.shape}, {ya.shape}")
    _check_finite(xa, "x")
    _check_finite(ya, "y")
    dt = jnp.result_type(xa.dtype, ya.dtype)
    return _lb_keogh_jit(xa.astype(dt), ya.astype(dt), radius=int(radius), cost=cost)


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
    _check_args(radius, cost)
    for name, arr in (("x", x), ("y", y)):
        if not is_concrete(arr):
            raise TypeError(
                f"dtw_nearest_neighbours is host-only and needs a concrete {name}; got a traced "
                "value (inside jit use dtw_distance_matrix)"
            )
    xa, ya = _as_batch(x, "x"), _as_batch(y, "y")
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
    out = _paired_jit(aj, bj, radius=radius, cost=cost, chunk=chunk)
    return np.asarray(out)[:P]


def _paired_impl(
    a: jax.Array, b: jax.Array, radius: int | None, cost: str, chunk: int
) -> jax.Array:
    """DTW of a[p] (L1, C) vs b[p] (L2, C), p < P (a multiple of chunk) -> (P,)."""
    P, L1, C = a.shape
    L2 = b.shape[1]
    plan = _band_plan(L1, L2, radius, _NSEG, _UNROLL)

    def one_chunk(i):
        xb = jax.lax.dynamic_slice_in_dim(a, i * chunk, chunk, axis=0).transpose(1, 2, 0)
        yb = jax.lax.dynamic_slice_in_dim(b, i * chunk, chunk, axis=0).transpose(1, 2, 0)
        return _banded_block(xb, yb, plan, cost, _UNROLL)

    acc = jax.lax.map(one_chunk, jnp.arange(P // chunk)).reshape(-1)
    return jnp.sqrt(acc) if cost == "squared" else acc


_PAIRED_STATIC = ("radius", "cost", "chunk")
_paired_jit = jax.jit(_paired_impl, static_argnames=_PAIRED_STATIC)
