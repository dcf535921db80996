"""DTW distance matrices against an independent float64 dynamic-programming reference,
eagerly and under jit (``chex.variants``), compiled once per shape (``chex.assert_max_traces``)."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from absl.testing import parameterized

from hrcjax.primitives.dtw import (
    dtw_cells,
    dtw_distance,
    dtw_distance_matrix,
    dtw_nearest_neighbours,
    lb_keogh,
    matrix,
    plan,
    pruning,
)
from hrcjax.primitives.dtw.kernels import select_min


def in_band(i: int, j: int, L1: int, L2: int, radius: int | None) -> bool:
    """Sakoe-Chiba band written the way tslearn builds its mask (row/column loops)."""
    if radius is None:
        return True
    if L1 <= L2:  # row i allows columns max(0, i - r) .. i + (L2 - L1) + r
        return max(0, i - radius) <= j <= i + (L2 - L1) + radius
    return max(0, j - radius) <= i <= j + (L1 - L2) + radius


def ref_dtw(a: np.ndarray, b: np.ndarray, radius: int | None, cost: str) -> float:
    """Plain float64 DP: D[i, j] = c(a_i, b_j) + min(D[i-1, j], D[i, j-1], D[i-1, j-1])."""
    a = np.asarray(a, np.float64).reshape(len(a), -1)
    b = np.asarray(b, np.float64).reshape(len(b), -1)
    L1, L2 = len(a), len(b)
    D = np.full((L1 + 1, L2 + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(L1):
        for j in range(L2):
            if not in_band(i, j, L1, L2, radius):
                continue
            d = a[i] - b[j]
            c = np.sum(np.abs(d)) if cost == "abs" else np.sum(d * d)
            D[i + 1, j + 1] = c + min(D[i, j + 1], D[i + 1, j], D[i, j])
    return float(D[L1, L2] if cost == "abs" else np.sqrt(D[L1, L2]))


def ref_matrix(x, y, radius, cost):
    return np.array([[ref_dtw(a, b, radius, cost) for b in y] for a in x])


CASES = [
    # (M, N, L1, L2, C, radius, cost); C None = univariate (M, L) input
    (3, 4, 9, 9, None, None, "squared"),  # no band
    (3, 4, 9, 9, None, None, "abs"),
    (4, 3, 9, 9, 2, 2, "squared"),  # multivariate, band
    (4, 3, 10, 10, 3, 3, "abs"),
    (3, 5, 7, 12, None, None, "abs"),  # unequal, shorter first
    (5, 3, 12, 7, 3, None, "squared"),  # unequal, longer first (internally swapped)
    (3, 4, 11, 6, None, 1, "squared"),  # unequal with band
    (4, 3, 6, 11, 2, 0, "abs"),  # unequal, radius 0 (band = length difference)
    (2, 3, 1, 5, None, None, "squared"),  # length-1 series
    (3, 2, 5, 1, 2, 0, "abs"),
]


@pytest.mark.parametrize("case", CASES)
def test_matches_reference_dp(case):
    M, N, L1, L2, C, radius, cost = case
    rng = np.random.default_rng(CASES.index(case))
    shape_x = (M, L1) if C is None else (M, L1, C)
    shape_y = (N, L2) if C is None else (N, L2, C)
    x, y = rng.standard_normal(shape_x), rng.standard_normal(shape_y)
    with jax.enable_x64(True):
        got = np.asarray(dtw_distance_matrix(x, y, radius=radius, cost=cost))
        assert got.dtype == np.float64
    np.testing.assert_allclose(got, ref_matrix(x, y, radius, cost), rtol=1e-10, atol=1e-12)


NO_BAND_CASES = [c for c in CASES if c[5] is None]


@pytest.mark.parametrize("case", NO_BAND_CASES)
@pytest.mark.parametrize("pipelined", [False, True])
def test_no_band_kernels_match_reference_dp(monkeypatch, case, pipelined):
    """No band: the band-coordinate kernel (short series) and the pipelined kernel (long
    series; forced here with a zero byte budget), in both orientations and with tiling."""
    if pipelined:
        monkeypatch.setattr(plan, "BAND_BYTES", 0)
    M, N, L1, L2, C, radius, cost = case
    assert plan.is_pipelined(L1, L2, radius, 8) == pipelined
    rng = np.random.default_rng(20 + CASES.index(case))
    shape_x = (M, L1) if C is None else (M, L1, C)
    shape_y = (N, L2) if C is None else (N, L2, C)
    x, y = rng.standard_normal(shape_x), rng.standard_normal(shape_y)
    want = ref_matrix(x, y, radius, cost)
    with jax.enable_x64(True):
        for block in [None, (2, 1)]:
            got = np.asarray(dtw_distance_matrix(x, y, radius=radius, cost=cost, block=block))
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


def test_long_series_without_band_use_the_pipelined_kernel():
    assert plan.is_pipelined(1200, 1200, None, 8) and plan.is_pipelined(1200, 1200, None, 4)
    assert not plan.is_pipelined(400, 400, None, 8) and not plan.is_pipelined(400, 400, None, 4)
    assert not plan.is_pipelined(1200, 1200, 120, 8)


@pytest.mark.parametrize("radius", [None, 2])
def test_tiling_does_not_change_result(radius):
    """Blocks that do not divide M, N (padding pairs, pipelined block periods)."""
    rng = np.random.default_rng(7)
    x, y = rng.standard_normal((7, 10)), rng.standard_normal((5, 10))
    want = ref_matrix(x, y, radius, "squared")
    with jax.enable_x64(True):
        for block in [(1, 1), (3, 2)]:
            got = np.asarray(dtw_distance_matrix(x, y, radius=radius, block=block))
            np.testing.assert_allclose(got, want, rtol=1e-10)


@pytest.mark.parametrize(
    "M, N, budget",
    [
        (13, 7, 2000),  # several test blocks, padded: bm = 2 for 13 test series
        (2, 40, 4000),  # every test series in one block: the train axis is widened
        (9, 11, plan.BAND_BYTES),  # the default budget: one block
    ],
)
def test_default_band_blocks_fit_budget_and_match_reference(monkeypatch, M, N, budget):
    """The banded kernel's default block keeps a wavefront within the byte budget."""
    monkeypatch.setattr(plan, "BAND_BYTES", budget)
    rng = np.random.default_rng(M * 100 + N)
    L, radius = 40, 3
    x, y = rng.standard_normal((M, L, 2)), rng.standard_normal((N, L, 2))
    swap, bm, bn = plan.resolve_blocks(M, N, L, L, radius, None, 8, 3, 8)
    width = max(w for _, _, w in plan.band_plan(L, L, radius, 8, 3)["segs"])
    assert not swap and (width + 2) * bm * bn * 8 <= budget
    if budget == 2000:
        assert (bm, bn) == (2, 7)
    elif budget == 4000:
        assert (bm, bn) == (2, 40)
    with jax.enable_x64(True):
        got = np.asarray(dtw_distance_matrix(x, y, radius=radius))
    want = ref_matrix(x, y, radius, "squared")
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    got32 = dtw_distance_matrix(x.astype(np.float32), y.astype(np.float32), radius=radius)
    np.testing.assert_allclose(np.asarray(got32), want, rtol=1e-5)


def test_band_min_matches_jnp_minimum_with_ties_and_inf():
    """``select_min`` (compare-and-select) equals ``jnp.minimum`` on the DP's values."""
    a = jnp.array([0.0, 1.0, jnp.inf, 2.0, jnp.inf, 3.0])
    b = jnp.array([0.0, 2.0, 1.0, jnp.inf, jnp.inf, 3.0])
    np.testing.assert_array_equal(np.asarray(select_min(a, b)), np.asarray(jnp.minimum(a, b)))


def test_symmetric_with_zero_self_distance():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((6, 10, 2))
    with jax.enable_x64(True):
        for radius in [None, 2]:
            D = np.asarray(dtw_distance_matrix(x, radius=radius))
            np.testing.assert_allclose(D, D.T, rtol=1e-12)
            np.testing.assert_allclose(np.diag(D), 0.0, atol=1e-12)
            assert (D[~np.eye(6, dtype=bool)] > 0).all()


def test_radius_zero_is_euclidean_and_manhattan():
    rng = np.random.default_rng(4)
    x, y = rng.standard_normal((4, 10, 3)), rng.standard_normal((5, 10, 3))
    diff = x[:, None] - y[None]
    with jax.enable_x64(True):
        sq = np.asarray(dtw_distance_matrix(x, y, radius=0, cost="squared"))
        ab = np.asarray(dtw_distance_matrix(x, y, radius=0, cost="abs"))
    np.testing.assert_allclose(sq, np.sqrt((diff**2).sum(axis=(2, 3))), rtol=1e-12)
    np.testing.assert_allclose(ab, np.abs(diff).sum(axis=(2, 3)), rtol=1e-12)


def test_wide_band_equals_no_band_and_float32():
    rng = np.random.default_rng(5)
    x, y = rng.standard_normal((3, 9)), rng.standard_normal((4, 9))
    want = ref_matrix(x, y, None, "squared")
    with jax.enable_x64(True):
        wide = np.asarray(dtw_distance_matrix(x, y, radius=50))
    np.testing.assert_allclose(wide, want, rtol=1e-10)
    got32 = dtw_distance_matrix(x.astype(np.float32), y.astype(np.float32))
    assert got32.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(got32), want, rtol=1e-5)


def test_single_pair():
    """(inside jit: DtwVariantsTest)"""
    rng = np.random.default_rng(6)
    a, b = rng.standard_normal(8), rng.standard_normal(6)
    with jax.enable_x64(True):
        np.testing.assert_allclose(
            float(dtw_distance(a, b, radius=1, cost="abs")), ref_dtw(a, b, 1, "abs"), rtol=1e-12
        )


def test_cell_counts():
    for L1, L2, r in [(10, 10, None), (10, 10, 0), (10, 10, 2), (7, 12, 1), (12, 7, 3)]:
        brute = sum(in_band(i, j, L1, L2, r) for i in range(L1) for j in range(L2))
        assert dtw_cells(L1, L2, r) == brute
    assert dtw_cells(400, 400, 40) * 4 < dtw_cells(400, 400)


def test_lb_keogh_bounds_and_pruned_search_is_exact():
    rng = np.random.default_rng(8)
    base = rng.standard_normal((4, 16)).cumsum(axis=1)
    y = base[rng.integers(0, 4, 30)] + 0.3 * rng.standard_normal((30, 16))
    x = base[rng.integers(0, 4, 5)] + 0.3 * rng.standard_normal((5, 16))
    with jax.enable_x64(True):
        for cost in ["squared", "abs"]:
            D = np.asarray(dtw_distance_matrix(x, y, radius=2, cost=cost))
            lb = np.asarray(lb_keogh(x, y, radius=2, cost=cost))
            assert (lb <= D + 1e-12).all()
            idx, dist, n_dtw = dtw_nearest_neighbours(x, y, k=3, radius=2, cost=cost, chunk=4)
            order = np.lexsort((np.broadcast_to(np.arange(30), D.shape), D), axis=1)[:, :3]
            np.testing.assert_array_equal(idx, order)
            np.testing.assert_allclose(dist, np.take_along_axis(D, order, 1), rtol=1e-12)
            assert n_dtw < 5 * 30  # clustered data: the bound prunes


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(x=np.zeros((2, 3, 4, 1)), y=np.zeros((2, 3))), "ndim"),
        (dict(x=np.zeros(5), y=np.zeros((2, 5))), "ndim"),
        (dict(x=np.zeros((2, 5, 2)), y=np.zeros((2, 5, 3))), "channel"),
        (dict(x=np.array([[0.0, np.nan]]), y=np.zeros((1, 2))), "NaN"),
        (dict(x=np.zeros((1, 2)), y=np.array([[np.inf, 0.0]])), "NaN"),
        (dict(x=np.zeros((1, 2)), y=np.zeros((1, 2)), radius=-1), "radius"),
        (dict(x=np.zeros((1, 2)), y=np.zeros((1, 2)), radius=1.5), "radius"),
        (dict(x=np.zeros((1, 2)), y=np.zeros((1, 2)), cost="l2"), "cost"),
        (dict(x=np.zeros((1, 0)), y=np.zeros((1, 2))), "length"),
    ],
)
def test_bad_input_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dtw_distance_matrix(**kwargs)


def ref_lb_keogh(x, y, radius, cost):
    """LB_Keogh by loops: envelope of y over [j - r, j + r], excess of x outside it."""
    x = np.asarray(x, np.float64).reshape(len(x), x.shape[1], -1)
    y = np.asarray(y, np.float64).reshape(len(y), y.shape[1], -1)
    L = x.shape[1]
    out = np.zeros((len(x), len(y)))
    for m in range(len(x)):
        for n in range(len(y)):
            tot = 0.0
            for i in range(L):
                win = y[n, max(0, i - radius): i + radius + 1]
                e = np.maximum(x[m, i] - win.max(0), 0) + np.maximum(win.min(0) - x[m, i], 0)
                tot += np.sum(e) if cost == "abs" else np.sum(e * e)
            out[m, n] = tot if cost == "abs" else np.sqrt(tot)
    return out


class DtwVariantsTest(chex.TestCase):
    """The public entry points give the reference DP's values eagerly and inside jit."""

    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters(
        (8, 5, None, None, "squared"),  # no band, longer first (pipelined kernel, swapped)
        (8, 5, 2, 2, "abs"),  # unequal lengths, band, two channels
    )
    def test_distance_matrix(self, L1, L2, C, radius, cost):
        rng = np.random.default_rng(L1 * 10 + L2)
        x = rng.standard_normal((3, L1) if C is None else (3, L1, C))
        y = rng.standard_normal((2, L2) if C is None else (2, L2, C))
        f = self.variant(dtw_distance_matrix, static_argnames=("radius", "cost", "block"))
        with jax.enable_x64(True):
            got = np.asarray(f(jnp.asarray(x), jnp.asarray(y), radius=radius, cost=cost,
                               block=(2, 1)))
        assert got.dtype == np.float64
        np.testing.assert_allclose(got, ref_matrix(x, y, radius, cost), rtol=1e-10, atol=1e-12)

    @chex.variants(with_jit=True, without_jit=True)
    def test_single_pair_and_lb_keogh(self):
        rng = np.random.default_rng(11)
        a, b = rng.standard_normal(6), rng.standard_normal(9)
        x, y = rng.standard_normal((2, 8, 2)), rng.standard_normal((3, 8, 2))
        pair = self.variant(dtw_distance, static_argnames=("radius", "cost"))
        lb = self.variant(lb_keogh, static_argnames=("radius", "cost"))
        with jax.enable_x64(True):
            d = pair(jnp.asarray(a), jnp.asarray(b), radius=1, cost="squared")
            chex.assert_shape(d, ())
            np.testing.assert_allclose(d, ref_dtw(a, b, 1, "squared"), rtol=1e-10)
            for cost in ("squared", "abs"):
                got = np.asarray(lb(jnp.asarray(x), jnp.asarray(y), radius=2, cost=cost))
                np.testing.assert_allclose(got, ref_lb_keogh(x, y, 2, cost), rtol=1e-10)
                assert (got <= ref_matrix(x, y, 2, cost) + 1e-12).all()


def _traced_once(monkeypatch, module, name: str, impl, static) -> None:
    """Replaces ``module``'s jitted kernel ``name`` by one that fails on a second trace."""
    monkeypatch.setattr(module, name, jax.jit(chex.assert_max_traces(impl, n=1),
                                              static_argnames=static))


def test_kernels_compile_once_per_shape(monkeypatch):
    chex.clear_trace_counter()
    _traced_once(monkeypatch, matrix, "matrix_jit", matrix.matrix_impl, matrix.MATRIX_STATIC)
    _traced_once(monkeypatch, pruning, "lb_keogh_jit", pruning.lb_keogh_impl, pruning.LB_STATIC)
    rng = np.random.default_rng(12)
    for _ in range(2):  # new values, same shapes and static arguments
        x, y = rng.standard_normal((3, 6)), rng.standard_normal((4, 6))
        dtw_distance_matrix(x.astype(np.float32), y.astype(np.float32), radius=1)
        lb_keogh(x.astype(np.float32), y.astype(np.float32), radius=1)
    with pytest.raises(AssertionError, match="traced > 1"):  # a new shape does trace again
        dtw_distance_matrix(x[:2].astype(np.float32), y.astype(np.float32), radius=1)
    chex.clear_trace_counter()


def test_pruned_search_compiles_one_paired_shape(monkeypatch):
    """Rounds of different sizes (30 then fewer active pairs) pad to one shape of 256 pairs."""
    chex.clear_trace_counter()
    _traced_once(monkeypatch, pruning, "paired_jit", pruning.paired_impl, pruning.PAIRED_STATIC)
    rng = np.random.default_rng(13)
    base = rng.standard_normal((2, 10)).cumsum(axis=1)
    y = base[rng.integers(0, 2, 20)] + 0.2 * rng.standard_normal((20, 10))
    x = base[[0, 1, 0]] + 0.2 * rng.standard_normal((3, 10))
    with jax.enable_x64(True):
        idx, dist, n_dtw = dtw_nearest_neighbours(x, y, k=2, radius=1, chunk=5)
        want = ref_matrix(x, y, 1, "squared")
    order = np.lexsort((np.broadcast_to(np.arange(20), want.shape), want), axis=1)[:, :2]
    np.testing.assert_array_equal(idx, order)
    np.testing.assert_allclose(dist, np.take_along_axis(want, order, 1), rtol=1e-10)
    assert n_dtw > 15  # more than one round ran
    chex.clear_trace_counter()


def test_nearest_neighbours_is_host_only():
    with pytest.raises(TypeError, match="host-only"):
        jax.jit(lambda u, v: dtw_nearest_neighbours(u, v, k=1, radius=1)[1])(
            jnp.zeros((1, 4)), jnp.zeros((2, 4)))
