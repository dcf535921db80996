"""Viterbi (most likely state path, hrcjax.hmm.core.viterbi) against brute force over all paths."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from hmm_oracles import bernoulli_log_lik, brute_force, prefix_mask, random_markov

from hrcjax import hmm
from hrcjax.hmm import core

K, T = 3, 4


def test_core_viterbi_matches_brute_force_with_variable_lengths():
    rng = np.random.default_rng(0)
    lengths = np.array([4, 3, 1, 0, 2])
    mask = prefix_mask(lengths, T)
    for _ in range(3):  # same shapes: one compilation
        pi, a = random_markov(rng, K)
        log_lik = rng.normal(0.0, 2.0, (len(lengths), T, K))
        garbage = np.where(mask[..., None], log_lik, np.nan)  # masked entries are ignored
        path = np.asarray(
            jax.jit(core.viterbi)(jnp.asarray(garbage, jnp.float32), mask, pi.astype(np.float32),
                                  a.astype(np.float32))
        )
        assert path.dtype == np.int32 and path.shape == (len(lengths), T)
        for n, length in enumerate(lengths):
            assert np.all(path[n, length:] == -1)
            if length:
                ref = brute_force(pi, a, log_lik[n, :length]).path
                np.testing.assert_array_equal(path[n, :length], ref)


def test_zero_probabilities_are_impossible_not_floored():
    """A left-to-right chain: the emissions favour state 2 by 500 nats at the start, but the
    chain must start in state 0 and cannot jump 0 -> 2. A floored log(0) (about -87 in float32)
    would pick the impossible path."""
    pi = np.array([1.0, 0.0, 0.0])
    a = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]])
    log_lik = np.array([[-500.0, -500.0, 0.0]] * 2 + [[0.0, 0.0, 0.0]] * 2)[None]
    ref = brute_force(pi, a, log_lik[0]).path
    assert ref[0] == 0 and ref[1] in (0, 1)
    path = core.viterbi(jnp.asarray(log_lik, jnp.float32), None, jnp.asarray(pi, jnp.float32),
                        jnp.asarray(a, jnp.float32))
    np.testing.assert_array_equal(np.asarray(path)[0], ref)


def test_bernoulli_viterbi_brute_force_x64_and_padding_states():
    rng = np.random.default_rng(1)
    pi, a = random_markov(rng, K)
    e = rng.uniform(0.05, 0.95, (K, 3))
    lengths = np.array([4, 2, 3])
    mask = prefix_mask(lengths, T)
    obs = (rng.random((3, T, 3)) < 0.5).astype(np.float64)
    with jax.enable_x64(True):
        params = hmm.BernoulliHMMParams.create(pi, a, e)
        path = np.asarray(hmm.viterbi(params, obs, mask))
    for n, length in enumerate(lengths):
        ref = brute_force(pi, a, bernoulli_log_lik(e, obs[n, :length])).path
        np.testing.assert_array_equal(path[n, :length], ref)
        assert np.all(path[n, length:] == -1)
    # The same model inside 5 states (inert padding states, as fit_em(padded_states=) makes).
    kp = 5
    pi_p = np.concatenate([pi, np.zeros(kp - K)])
    a_p = np.eye(kp)
    a_p[:K, :K] = a
    e_p = np.full((kp, 3), 0.5)
    e_p[:K] = e
    padded = hmm.BernoulliHMMParams.create(pi_p, a_p, e_p)
    path_p = np.asarray(jax.jit(hmm.viterbi)(padded, obs, mask, num_states=jnp.int32(K)))
    np.testing.assert_array_equal(path_p, path)
