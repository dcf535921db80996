"""distrax.HMM as an independent oracle for both hrcjax HMMs (float32): log-likelihoods, smoothed
posteriors and Viterbi paths of random models on sequences of different lengths.

distrax handles one fixed-length sequence, so every padded hrcjax row is compared with distrax on
that sequence truncated to its valid length.
"""

from __future__ import annotations

import warnings

import distrax
import jax
import jax.numpy as jnp
import numpy as np
from hmm_oracles import prefix_mask, random_markov

from hrcjax import hmm
from hrcjax.hmm import gaussian as G

K, D, T = 4, 3, 7
LENGTHS = np.array([7, 4, 7, 1, 4])
TOL32 = dict(atol=1e-4, rtol=1e-4)


def _distrax_bernoulli(initial, transition, emission):
    return distrax.HMM(
        distrax.Categorical(probs=initial),
        distrax.Categorical(probs=transition),
        distrax.Independent(distrax.Bernoulli(probs=emission), 1),
    )


def _distrax_gaussian(initial, transition, means, variances):
    return distrax.HMM(
        distrax.Categorical(probs=initial),
        distrax.Categorical(probs=transition),
        distrax.MultivariateNormalDiag(means, jnp.sqrt(variances)),
    )


def _oracle(build):
    """Jitted distrax forward-backward + Viterbi of one sequence (one compile per length)."""

    @jax.jit
    def run(params, y):
        model = build(*params)
        _, _, smoothed, log_prob = model.forward_backward(y)
        return log_prob, smoothed, model.viterbi(y)

    return run


_BERNOULLI = _oracle(_distrax_bernoulli)
_GAUSSIAN = _oracle(_distrax_gaussian)


def _compare(oracle, params, y, ll, smoothed, path):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*int64.*")  # distrax's Viterbi asks for it
        for n, length in enumerate(LENGTHS):
            log_prob, smo, vit = oracle(params, jnp.asarray(y[n, :length], jnp.float32))
            np.testing.assert_allclose(ll[n], log_prob, **TOL32)
            np.testing.assert_allclose(smoothed[n, :length], smo, **TOL32)
            np.testing.assert_array_equal(path[n, :length], vit)
            assert np.all(np.asarray(path[n, length:]) == -1)


def test_bernoulli_hmm_matches_distrax():
    rng = np.random.default_rng(0)
    mask = prefix_mask(LENGTHS, T)
    for _ in range(2):
        pi, a = random_markov(rng, K)
        e = rng.uniform(0.05, 0.95, (K, D))
        params = hmm.BernoulliHMMParams.create(pi, a, e)
        y = (rng.random((len(LENGTHS), T, D)) < 0.5).astype(np.float32)
        post = hmm.posteriors(params, np.where(mask[..., None], y, 7), mask)  # padding ignored
        path = hmm.viterbi(params, y, mask)
        _compare(_BERNOULLI, tuple(params), y, post.log_likelihood, post.smoothed, path)


def test_gaussian_hmm_matches_distrax():
    rng = np.random.default_rng(1)
    mask = prefix_mask(LENGTHS, T)
    for _ in range(2):
        pi, a = random_markov(rng, K)
        mu = rng.normal(0.0, 1.5, (K, D))
        var = rng.uniform(0.3, 2.0, (K, D))
        params = G.GaussianHMMParams.create(pi, a, mu, var)
        y = rng.normal(0.0, 1.5, (len(LENGTHS), T, D)).astype(np.float32)
        post = G.posteriors(params, np.where(mask[..., None], y, np.nan), mask)
        path = G.viterbi(params, y, mask)
        _compare(_GAUSSIAN, tuple(params), y, post.log_likelihood, post.smoothed, path)
