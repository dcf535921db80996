"""The data-driven EM start (:func:`hrcjax.hmm.bernoulli.data_params`, ``fit_em(init="data")``)
against statistics counted by hand-written Python loops on tiny data sets, EM from it never
lowering the likelihood, padding, jit/vmap and one trace per shape; hmmlearn's start
(:func:`hrcjax.hmm.bernoulli.hmmlearn_params`) against a numpy reference of hmmlearn's rule and
the stop on the total log-likelihood (``tol_scale="total"``)."""

from __future__ import annotations

import collections

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax.hmm import bernoulli as hb
from hrcjax.hmm.bernoulli.starts import data_params_impl

OBS = np.array([[[0, 0], [1, 0], [1, 1]],
                [[0, 0], [1, 0], [0, 1]],
                [[0, 0], [0, 1], [0, 0]]], np.float32)
MASK = np.array([[1, 1, 1], [1, 1, 1], [1, 1, 0]], bool)


def ref_contexts(obs, mask):
    """Contexts by loops: (y_t, y_{t-1}, first) as a bit code (bit j weighs 2^j)."""
    n, t, d = obs.shape
    ctx = {}
    for i in range(n):
        for s in range(t):
            if mask[i, s]:
                prev = obs[i, s - 1] if s > 0 else np.zeros(d)
                bits = list(obs[i, s]) + list(prev) + [s == 0]
                ctx[(i, s)] = sum(int(b) << j for j, b in enumerate(bits))
    return ctx


def ref_data_params(obs, mask, k, smoothing=0.01):
    """Expected start for K <= G by loops (no duplicates)."""
    ctx = ref_contexts(obs, mask)
    counts = collections.Counter(ctx.values())
    ranked = sorted(counts, key=lambda c: (-counts[c], c))[:k]
    state = {c: r for r, c in enumerate(ranked)}
    d = obs.shape[2]
    em = np.zeros((k, d))
    for (i, s), c in ctx.items():
        if c in state:
            em[state[c]] = 0.01 + 0.98 * obs[i, s]
    tc = np.zeros((k, k))
    c0 = np.zeros(k)
    for (i, s), c in ctx.items():
        if s == 0 and c in state:
            c0[state[c]] += 1
        nxt = ctx.get((i, s + 1))
        if c in state and nxt in state:
            tc[state[c], state[nxt]] += 1
    trans = np.where(tc.sum(1, keepdims=True) > 0, tc / np.maximum(tc.sum(1, keepdims=True), 1),
                     1.0 / k)
    trans = (1 - smoothing) * trans + smoothing / k
    init = (1 - smoothing) * c0 / c0.sum() + smoothing / k
    return init, trans, em


def test_contexts_hand_counted():
    ids, g, counts = hb.observation_contexts(OBS, MASK)
    ref = ref_contexts(OBS, MASK)
    codes = sorted(set(ref.values()))
    assert int(g) == len(codes) == 5
    for (i, s), c in ref.items():
        assert int(ids[i, s]) == codes.index(c)
    assert int(ids[2, 2]) == -1
    np.testing.assert_array_equal(np.asarray(counts)[:5],
                                  [list(ref.values()).count(c) for c in codes])


@pytest.mark.parametrize("k", [2, 4, 5])
def test_data_params_match_loops(k):
    # padded to 5 states: one compilation for every K
    p = hb.data_params(jax.random.key(0), OBS, MASK, k, padded_states=5)
    init, trans, em = ref_data_params(OBS, MASK, k)
    np.testing.assert_allclose(p.initial[:k], init, atol=1e-6)
    np.testing.assert_allclose(p.transition[:k, :k], trans, atol=1e-6)
    np.testing.assert_allclose(p.emission[:k], em, atol=1e-6)


def test_history_contexts_number_prefixes():
    """history = T - 1: two steps share a context iff their whole observation prefixes agree."""
    ids, g, _ = hb.observation_contexts(OBS, MASK, history=2)
    ref = {}
    for i in range(3):
        for s in range(3):
            if MASK[i, s]:
                ref[(i, s)] = tuple(map(tuple, OBS[i, : s + 1]))
    assert int(g) == len(set(ref.values()))
    for a in ref:
        for b in ref:
            assert (ids[a] == ids[b]) == (ref[a] == ref[b])


def test_hand_computed_two_states():
    # The 3 first steps share one context (rank 0); "y=(1,0) after (0,0)" covers 2 steps
    # (rank 1). Rank 0 -> rank 1 twice (the third successor's context has no state).
    p = hb.data_params(jax.random.key(0), OBS, MASK, 2)
    np.testing.assert_allclose(p.initial, [0.99 + 0.005, 0.005], atol=1e-6)
    np.testing.assert_allclose(p.transition, [[0.005, 0.995], [0.5, 0.5]], atol=1e-6)
    np.testing.assert_allclose(p.emission, [[0.01, 0.01], [0.99, 0.01]], atol=1e-6)


def test_more_states_than_contexts_split_counts():
    k = 8  # G = 5: states 5, 6, 7 copy ranks 0, 1, 2
    p = hb.data_params(jax.random.key(1), OBS, MASK, k)
    t = np.asarray(p.transition)
    np.testing.assert_allclose(t.sum(1), 1.0, atol=1e-6)
    np.testing.assert_allclose(t[5], t[0], atol=1e-6)  # a copy leaves like its original
    # rank 0 -> rank 1 (2 counts) split over rank 1's two copies (states 1 and 6).
    np.testing.assert_allclose(t[0, 1], t[0, 6], atol=1e-6)
    np.testing.assert_allclose(t[0, 1] + t[0, 6], 0.99 * 2 / 3 + 2 * 0.01 / k, atol=1e-6)
    np.testing.assert_allclose(p.initial[0], p.initial[5], atol=1e-6)
    e = np.asarray(p.emission)
    assert np.all((e > 0) & (e < 1))
    assert not np.allclose(e[5], e[0])  # jittered copy
    np.testing.assert_allclose(e[5], e[0], atol=0.1)


def test_padded_equals_unpadded():
    p = hb.data_params(jax.random.key(2), OBS, MASK, 3)
    q = hb.data_params(jax.random.key(2), OBS, MASK, 3, padded_states=6)
    np.testing.assert_allclose(q.initial[:3], p.initial, atol=1e-6)
    np.testing.assert_allclose(q.transition[:3, :3], p.transition, atol=1e-6)
    np.testing.assert_allclose(q.emission[:3], p.emission, atol=1e-6)
    np.testing.assert_array_equal(q.initial[3:], 0.0)
    np.testing.assert_array_equal(q.transition[3:, 3:], np.eye(3))
    np.testing.assert_array_equal(q.emission[3:], 0.5)


def _chain_data(seed=0, n=30, t=8, d=4):
    rng = np.random.default_rng(seed)
    obs = (rng.random((n, t, d)) < 0.3).astype(np.float32)
    obs[:, 1::2, 0] = 1.0  # some structure
    mask = np.ones((n, t), bool)
    mask[::4, 5:] = False
    return obs, mask


@pytest.mark.parametrize("k", [24])  # more states than contexts: copies included
def test_em_from_data_start_never_lowers_likelihood(k):
    obs, mask = _chain_data(n=12, t=6, d=2)
    assert int(hb.observation_contexts(obs, mask)[1]) < k
    res = hb.fit_em(jax.random.key(3), obs, mask, k, num_iters=20, tol=None, init="data")
    curve = np.asarray(res.objective[0], np.float64)
    assert np.all(np.isfinite(curve))
    assert np.all(np.diff(curve) >= -1e-4 * np.abs(curve[:-1]))
    start = hb.data_params(jax.random.fold_in(jax.random.key(3), 0), obs, mask, k)
    np.testing.assert_allclose(curve[0], hb.log_likelihood(start, obs, mask).sum(), rtol=1e-5)


def test_init_keyword_and_default_unchanged():
    obs, mask = _chain_data(1)
    kw = dict(num_iters=5, tol=None)
    a = hb.fit_em(jax.random.key(4), obs, mask, 3, **kw)
    b = hb.fit_em(jax.random.key(4), obs, mask, 3, init="random", **kw)
    c = hb.fit_em(jax.random.key(4), obs, mask, 3, init_params=hb.random_params(
        jax.random.key(4), 3, 4, 1), **kw)
    chex.assert_trees_all_equal(a.params, b.params)
    chex.assert_trees_all_close(a.params, c.params, atol=1e-6)
    start = hb.data_params(jax.random.key(5), obs, mask, 3)
    d = hb.fit_em(jax.random.key(9), obs, mask, 3, init=start, **kw)
    e = hb.fit_em(jax.random.key(9), obs, mask, 3, init_params=start, **kw)
    chex.assert_trees_all_equal(d.params, e.params)
    with pytest.raises(ValueError, match="init"):
        hb.fit_em(jax.random.key(4), obs, mask, 3, init="kmeans")


def test_padded_fit_from_data_start_matches_unpadded():
    obs, mask = _chain_data(2, n=10, t=5, d=3)
    kw = dict(num_iters=5, tol=None, init="data")
    a = hb.fit_em(jax.random.key(6), obs, mask, 5, **kw)
    b = hb.fit_em(jax.random.key(6), obs, mask, 5, padded_states=8, **kw)
    np.testing.assert_allclose(b.final_objective, a.final_objective, rtol=1e-4)
    np.testing.assert_allclose(b.params.emission[:5], a.params.emission, atol=1e-3)
    np.testing.assert_array_equal(b.params.emission[5:], 0.5)


class DataParamsVariants(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    def test_jit_and_eager_agree(self):
        fn = self.variant(lambda key, o, m, k: hb.data_params(key, o, m, k, padded_states=6))
        p = fn(jax.random.key(0), OBS, MASK, 4)
        init, trans, em = ref_data_params(OBS, MASK, 4)
        np.testing.assert_allclose(p.transition[:4, :4], trans, atol=1e-6)
        np.testing.assert_allclose(p.emission[:4], em, atol=1e-6)

    def test_vmap_over_keys_and_one_trace(self):
        chex.clear_trace_counter()
        impl = chex.assert_max_traces(data_params_impl, n=1)
        jitted = jax.jit(impl, static_argnames=("padded_states",))
        args = (jnp.asarray(OBS), jnp.asarray(MASK))
        for k in (2, 3, 5):  # K traced inside a padded shape: one trace
            jitted(jax.random.key(k), *args, jnp.int32(k), 6, jnp.float32(0.01), jnp.float32(0.1),
                   jnp.float32(1.0))
        keys = jax.random.split(jax.random.key(0), 3)
        out = jax.vmap(lambda kk: hb.data_params(kk, OBS, MASK, 8))(keys)
        assert out.emission.shape == (3, 8, 2)


def test_errors_name_arguments():
    with pytest.raises(ValueError, match="num_states"):
        hb.data_params(jax.random.key(0), OBS, MASK, 0)
    with pytest.raises(ValueError, match="smoothing"):
        hb.data_params(jax.random.key(0), OBS, MASK, 2, smoothing=2.0)
    with pytest.raises(ValueError, match="num_states"):
        hb.data_params(jax.random.key(0), OBS, MASK, 7, padded_states=4)


def test_fit_em_data_start_under_jit_with_traced_k():
    obs, mask = _chain_data(3, n=8, t=5, d=3)

    @jax.jit
    def fit(o, k):
        return hb.fit_em(jax.random.key(0), o, mask, k, num_iters=3, tol=None, init="data",
                         padded_states=6).final_objective

    eager = hb.fit_em(jax.random.key(0), obs, mask, 4, num_iters=3, tol=None, init="data")
    np.testing.assert_allclose(fit(obs, 4), eager.final_objective, rtol=1e-4)


# --------------------------------------------------------------------------------------------
# hmmlearn's start and stop


def ref_hmmlearn_params(key, k, d, r):
    """hmmlearn's rule in numpy on the same uniform numbers: 1/K start and transition rows;
    MultinomialHMM's ``rand(K, symbols)`` normalised per row, for the two symbols (0, 1) of
    each feature (flat order restart, state, feature, symbol)."""
    u = np.asarray(jax.random.uniform(key, (r * k * d * 2,)), np.float64).reshape(r, k, d, 2)
    emission = u[..., 1] / u.sum(-1)
    return np.full((r, k), 1.0 / k), np.full((r, k, k), 1.0 / k), emission


def test_hmmlearn_params_match_numpy_reference():
    key = jax.random.key(11)
    p = hb.hmmlearn_params(key, 3, 4, 2)
    chex.assert_shape((p.initial, p.transition, p.emission), [(2, 3), (2, 3, 3), (2, 3, 4)])
    init, trans, em = ref_hmmlearn_params(key, 3, 4, 2)
    np.testing.assert_allclose(p.initial, init, rtol=1e-6)
    np.testing.assert_allclose(p.transition, trans, rtol=1e-6)
    np.testing.assert_allclose(p.emission, em, rtol=1e-5)
    assert 0.0 < float(p.emission.min()) and float(p.emission.max()) < 1.0
    one = hb.hmmlearn_params(key, 3, 4)  # single set: restart 0 of the stack
    chex.assert_trees_all_close(one, jax.tree_util.tree_map(lambda x: x[0], p), atol=1e-7)
    # padded: the real states are the unpadded numbers, the padding inert
    q = hb.hmmlearn_params(key, 3, 4, 2, padded_states=5)
    np.testing.assert_allclose(q.emission[:, :3], p.emission, rtol=1e-6)
    np.testing.assert_allclose(q.initial[:, :3], init, rtol=1e-6)
    np.testing.assert_array_equal(q.initial[:, 3:], 0.0)
    np.testing.assert_allclose(q.transition[:, :3, :3], trans, rtol=1e-6)
    np.testing.assert_array_equal(q.transition[:, :3, 3:], 0.0)
    np.testing.assert_array_equal(q.transition[:, 3:, 3:], np.broadcast_to(np.eye(2), (2, 2, 2)))
    np.testing.assert_array_equal(q.emission[:, 3:], 0.5)
    with pytest.raises(ValueError, match="num_states"):
        hb.hmmlearn_params(key, 6, 4, padded_states=5)


def test_total_tolerance_stops_where_the_total_gain_falls_below_it():
    obs, mask = _chain_data(1)  # the shapes of test_init_keyword_and_default_unchanged
    key = jax.random.key(4)
    kw = dict(num_iters=5, init="hmmlearn")
    full = hb.fit_em(key, obs, mask, 3, tol=None, **kw)
    curve = np.asarray(full.objective[0], np.float64)
    start = hb.hmmlearn_params(key, 3, 4)
    np.testing.assert_allclose(curve[0], float(hb.log_likelihood(start, obs, mask).sum()),
                               rtol=1e-5)
    gains = np.diff(curve)
    tol = float(np.sort(gains)[1:3].mean())  # between two gains: stops early, not at update 1
    expect = next((i for i in range(1, 6) if curve[i] - curve[i - 1] < tol), 5)
    assert 1 <= expect < 5
    total = hb.fit_em(key, obs, mask, 3, tol=tol, tol_scale="total", **kw)
    assert int(total.num_updates[0]) == expect
    np.testing.assert_allclose(total.objective[0, : expect + 1], curve[: expect + 1], rtol=1e-6)
    assert np.all(np.isnan(np.asarray(total.objective[0, expect + 1:])))
    # the per-step tolerance is the same rule with tol * (valid steps)
    step = hb.fit_em(key, obs, mask, 3, tol=tol / mask.sum(), tol_scale="step", **kw)
    assert int(step.num_updates[0]) == expect
    with pytest.raises(ValueError, match="tol_scale"):
        hb.fit_em(key, obs, mask, 3, tol=tol, tol_scale="mean", **kw)
