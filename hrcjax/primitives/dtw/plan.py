"""Band geometry and the static schedule of the DTW kernels (thesis Sec 3.4.3).

Everything here runs on the host with Python ints before anything is traced: the Sakoe-Chiba
band's cells (:func:`dtw_cells`), which kernel runs (:func:`is_pipelined`), the banded kernel's
per-wavefront schedule (:func:`band_plan`), the pair block of a call (:func:`resolve_blocks`)
and the lanes it computes (:func:`dtw_visited_cells`). The byte budgets :data:`BAND_BYTES` and
:data:`PIPELINED_BYTES` size the default pair blocks; only the speed depends on them.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BAND_BYTES",
    "NSEG",
    "PIPELINED_BYTES",
    "UNROLL",
    "band_plan",
    "dtw_cells",
    "dtw_visited_cells",
    "is_pipelined",
    "resolve_blocks",
]

# Pair blocks: the banded kernel's default block keeps one wavefront under BAND_BYTES, so the
# step's loop stays below XLA's threshold for splitting a loop over threads (about 128 KiB of
# output) and its few wavefronts stay in the core's L2 cache: its steps are short (microseconds)
# and a thread hand-off per step cost more than the second core gave. The pipelined kernel
# (no band, long series) has longer steps, which XLA splits over the cores.
#: Bytes of one wavefront of the banded kernel's default pair block (at most).
BAND_BYTES = 120_000
#: Bytes of one wavefront of the pipelined kernel's default pair block (about).
PIPELINED_BYTES = 1_500_000
UNROLL = 3  #: wavefront steps per loop iteration (default ``unroll``)
NSEG = 8  #: at most this many scan segments of the banded kernel (default ``nseg``)


def _band_limits(L1: int, L2: int, radius: int | None) -> tuple[int, int]:
    """Allowed range ``[dlo, dhi]`` of ``j - i``."""
    if radius is None:
        return -(L1 - 1), L2 - 1
    return max(min(0, L2 - L1) - radius, -(L1 - 1)), min(max(0, L2 - L1) + radius, L2 - 1)


def _is_full_band(L1: int, L2: int, radius: int | None) -> bool:
    dlo, dhi = _band_limits(L1, L2, radius)
    return dlo == -(L1 - 1) and dhi == L2 - 1


def is_pipelined(L1: int, L2: int, radius: int | None, itemsize: int) -> bool:
    """Whether the pipelined kernel runs: no band, and series too long for a 32-pair block of
    the banded kernel's wavefronts (``min(L1, L2)`` lanes wide) to fit ``BAND_BYTES``.

    ``itemsize`` is the float dtype's bytes (8 for float64, 4 for float32)."""
    width = min(L1, L2) + 2
    return _is_full_band(L1, L2, radius) and width * 32 * itemsize > BAND_BYTES


def dtw_cells(L1: int, L2: int, radius: int | None = None) -> int:
    """Number of DP cells of one ``L1 x L2`` DTW with Sakoe-Chiba ``radius`` (None: all)."""
    dlo, dhi = _band_limits(L1, L2, radius)
    i = np.arange(L1)
    lo = np.maximum(0, i + dlo)
    hi = np.minimum(L2 - 1, i + dhi)
    return int(np.sum(np.maximum(hi - lo + 1, 0)))


def _pipelined_visited(L1: int, L2: int, n_blocks: int, pairs_per_block: int) -> int:
    """Wavefront lanes the pipelined kernel computes (every one a DP cell except the drain's
    new-block half): ``n_blocks`` periods of L2 steps x L1 lanes plus L1 - 1 drain steps."""
    L1, L2 = min(L1, L2), max(L1, L2)
    drain = (L1 - 1) * L1 if L1 >= 2 else 0
    return (n_blocks * L1 * L2 + drain) * pairs_per_block


def band_plan(L1: int, L2: int, radius: int | None, nseg: int, group: int) -> dict:
    """Static schedule: per wavefront k its first row lo_k, cell count, shifts; segments.

    At most ``nseg`` segments (fewer for short scans), inner boundaries on multiples of
    ``group`` so that the ``group``-step loop bodies leave no tail steps.

    Returns a dict of NumPy arrays over the ``L1 + L2 - 1`` wavefronts (``k``, ``lo``,
    ``cnt``, ``s1``, ``s2``), ``segs`` (a list of ``(start, stop, width)`` scan segments),
    ``last`` (the lane of the final cell), ``visited`` (lanes computed per pair) and
    ``cells`` (DP cells per pair).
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


def _even_split(n: int, target: int, grow: bool = True) -> int:
    """Block size near ``target`` (within [target/2, 2 target], or [target/2, target] without
    ``grow``) that pads n the least."""
    target = max(1, min(target, n))
    cands = range(max(1, target // 2), min(n, 2 * target if grow else target) + 1)
    return min(cands, key=lambda b: (-(-n // b) * b - n, abs(b - target)))


def _default_block(
    width: int, M: int, N: int, itemsize: int, pipelined: bool = False
) -> tuple[int, int]:
    """Default ``(bm, bn)`` for wavefronts of ``width`` lanes.

    Banded kernel: 32 train series along the vector axis (``N`` if smaller, split evenly),
    then as many test series as keep one wavefront (``width + 2`` lanes, ``bm x bn`` pairs)
    within ``BAND_BYTES``, then, if every test series fits, a wider train axis.
    Pipelined kernel: about ``PIPELINED_BYTES`` per wavefront, shrunk (down to 32 pairs)
    until the matrix has at least 4 blocks, since that kernel idles one block's worth of
    lanes per call.
    """
    if not pipelined:
        lane_bytes = (max(width, 1) + 2) * itemsize
        bn = _even_split(N, min(32, N), grow=False)
        bm = _even_split(M, int(np.clip(BAND_BYTES // (lane_bytes * bn), 1, M)), grow=False)
        if bm == M and bn < N:
            bn = _even_split(N, int(np.clip(BAND_BYTES // (lane_bytes * bm), bn, N)), False)
        return bm, bn
    pairs = int(np.clip(PIPELINED_BYTES / (max(width, 1) * itemsize), 64, 4096))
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


def resolve_blocks(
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
    """(swap, bm, bn) in the kernel's orientation (after putting the shorter series first).

    ``block`` is the caller's ``(bm, bn)`` (None: the default for the kernel that runs),
    ``itemsize`` the float dtype's bytes; ``swap`` says whether test and train trade places
    (the pipelined kernel wants the shorter series along its wavefront).
    """
    swap = L1 > L2 and is_pipelined(L1, L2, radius, itemsize)
    Ms, Ns, La, Lb = (N, M, L2, L1) if swap else (M, N, L1, L2)
    if block is None:
        pipelined = is_pipelined(La, Lb, radius, itemsize)
        if pipelined:
            width = La
        else:
            width = max(w for _, _, w in band_plan(La, Lb, radius, nseg, unroll)["segs"])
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
    unroll: int = UNROLL,
    nseg: int = NSEG,
    itemsize: int = 8,
) -> int:
    """Wavefront lanes :func:`~hrcjax.primitives.dtw.matrix.dtw_distance_matrix` computes for
    an (M, N) matrix, padding pairs and lanes outside the band included (compare with
    ``M * N * dtw_cells(...)``)."""
    swap, bm, bn = resolve_blocks(M, N, L1, L2, radius, block, nseg, unroll, itemsize)
    Ms, Ns, La, Lb = (N, M, L2, L1) if swap else (M, N, L1, L2)
    nblocks = -(-Ms // bm) * -(-Ns // bn)
    if is_pipelined(La, Lb, radius, itemsize):
        return _pipelined_visited(La, Lb, nblocks, bm * bn)
    return band_plan(La, Lb, radius, nseg, unroll)["visited"] * nblocks * bm * bn

