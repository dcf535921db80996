"""Bernoulli ``hmm.viterbi`` against enumeration of all K^T state paths.

The reference scores every state path of a recording's valid prefix in float64 NumPy
(``log pi + sum log A + sum log p(y | h)``, emissions feature by feature) and takes the best;
nothing of hrcjax is used for it. Several (K, T, D), prefix masks with lengths 0..T, sparse
transition matrices (exact zeros), eager and jitted calls, float32 and float64.
"""

from __future__ import annotations

import itertools

import chex
import jax
import jax.numpy as jnp
import numpy as np
from absl.testing import parameterized
from hmm_oracles import prefix_mask

from hrcjax import hmm


def _path_scores(pi, a, e, y, paths):
    """(P,) float64 log p(h, y) of each path (P, L) for one recording y (L, D)."""
    with np.errstate(divide="ignore"):
        log_pi, log_a = np.log(pi), np.log(a)
        log_p, log_q = np.log(e), np.log1p(-e)
    # log p(y_t | k), feature by feature: (L, K)
    emit = np.array([[np.sum(np.where(y[t] == 1, log_p[k], log_q[k])) for k in range(len(pi))]
                     for t in range(y.shape[0])])
    s = log_pi[paths[:, 0]] + emit[0, paths[:, 0]]
    for t in range(1, paths.shape[1]):
        s = s + log_a[paths[:, t - 1], paths[:, t]] + emit[t, paths[:, t]]
    return s


def _check_against_enumeration(path, pi, a, e, obs, lengths):
    k = len(pi)
    for n, length in enumerate(lengths):
        assert np.all(path[n, length:] == -1), (n, path[n])
        if length == 0:
            continue
        paths = np.array(list(itertools.product(range(k), repeat=int(length))))
        scores = _path_scores(pi, a, e, obs[n, :length], paths)
        order = np.argsort(-scores)
        best, second = scores[order[0]], (scores[order[1]] if len(order) > 1 else -np.inf)
        got = path[n, :length]
        assert np.all((got >= 0) & (got < k))
        got_score = _path_scores(pi, a, e, obs[n, :length], got[None])[0]
        # The decoded path is a most likely one (float32 rounding may only matter at near-ties).
        np.testing.assert_allclose(got_score, best, rtol=1e-5, atol=1e-4)
        if best - second > 1e-3:
            np.testing.assert_array_equal(got, paths[order[0]])


def _random_model(rng, k, d, sparse):
    pi = rng.dirichlet(np.ones(k))
    a = rng.dirichlet(np.ones(k), size=k)
    if sparse and k > 1:
        # Left-to-right with a wrap: each state may only stay or move to the next one.
        allowed = np.eye(k, dtype=bool) | np.roll(np.eye(k, dtype=bool), 1, axis=1)
        a = np.where(allowed, a, 0.0)
        a /= a.sum(-1, keepdims=True)
        pi = np.where(np.arange(k) < 2, pi, 0.0)
        pi /= pi.sum()
    e = rng.uniform(0.05, 0.95, (k, d))
    return pi, a, e


CASES = [  # (K, T, D, sparse)
    (1, 5, 3, False),
    (2, 7, 2, False),
    (3, 5, 4, False),
    (3, 6, 3, True),
    (4, 5, 5, True),
    (5, 4, 3, False),
]


class ViterbiEnumerationTest(chex.TestCase):
    """Eagerly and inside jit, float32."""

    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters(*CASES)
    def test_bernoulli_viterbi_equals_enumeration(self, k, t, d, sparse):
        rng = np.random.default_rng(100 * k + t)
        pi, a, e = _random_model(rng, k, d, sparse)
        lengths = np.array([t, t - 1, 1, 0, max(t - 2, 1), t])
        mask = prefix_mask(lengths, t)
        obs = (rng.random((len(lengths), t, d)) < 0.5).astype(np.float32)
        # Masked steps may hold anything (NaN included): they are ignored.
        obs_garbage = np.where(mask[..., None], obs, np.nan).astype(np.float32)
        params = hmm.BernoulliHMMParams.create(pi, a, e)
        decode = self.variant(hmm.viterbi)
        path = np.asarray(decode(params, obs_garbage, mask))
        assert path.shape == (len(lengths), t) and path.dtype == np.int32
        _check_against_enumeration(path, pi, a, e, obs, lengths)


def test_bernoulli_viterbi_x64_many_sequences_one_compilation():
    """float64, 20 random models of one shape (one compilation), all lengths 0..T."""
    k, t, d = 3, 6, 4
    rng = np.random.default_rng(7)
    lengths = np.arange(t + 1)
    mask = prefix_mask(lengths, t)
    with jax.enable_x64(True):
        for i in range(20):
            pi, a, e = _random_model(rng, k, d, sparse=bool(i % 2))
            obs = (rng.random((len(lengths), t, d)) < 0.4).astype(np.float64)
            path = np.asarray(hmm.viterbi(hmm.BernoulliHMMParams.create(pi, a, e), obs, mask))
            _check_against_enumeration(path, pi, a, e, obs, lengths)


def test_bernoulli_viterbi_padded_states_traced_num_states():
    """K real states inside a padded model (``num_states`` traced under jit) decode as the
    enumeration of the K-state model."""
    k, kp, t, d = 3, 6, 5, 3
    rng = np.random.default_rng(11)
    pi, a, e = _random_model(rng, k, d, sparse=False)
    pi_p = np.concatenate([pi, np.zeros(kp - k)])
    a_p = np.eye(kp)
    a_p[:k, :k] = a
    e_p = np.full((kp, d), 0.5)
    e_p[:k] = e
    lengths = np.array([5, 3, 0, 1])
    mask = prefix_mask(lengths, t)
    obs = (rng.random((len(lengths), t, d)) < 0.5).astype(np.float32)
    padded = hmm.BernoulliHMMParams.create(pi_p, a_p, e_p)
    path = np.asarray(jax.jit(hmm.viterbi)(padded, obs, mask, num_states=jnp.int32(k)))
    _check_against_enumeration(path, pi, a, e, obs, lengths)
