"""The input checks both HMM emission models share (hrcjax.hmm.checks): one rule, clear errors
naming the argument and index, host checks skipped for traced inputs."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax import hmm
from hrcjax.hmm import checks
from hrcjax.hmm import gaussian as G

BERN = hmm.BernoulliHMMParams.create([0.5, 0.5], [[0.9, 0.1], [0.2, 0.8]], [[0.1, 0.7], [0.6, 0.2]])
GAUSS = G.GaussianHMMParams.create([0.5, 0.5], [[0.9, 0.1], [0.2, 0.8]], [[0.0, 1.0], [2.0, 0.0]],
                                   [[1.0, 0.5], [0.3, 2.0]])


def test_errors_name_sequence_step_and_feature():
    obs = np.zeros((3, 4, 2))
    obs[1, 2, 1] = 0.5
    with pytest.raises(ValueError, match="binary.*sequence 1, step 2, feature 1"):
        hmm.log_likelihood(BERN, obs)
    obs[1, 2, 1] = np.nan
    for fn, params in ((hmm.log_likelihood, BERN), (G.log_likelihood, GAUSS)):
        with pytest.raises(ValueError, match="NaN.*sequence 1, step 2, feature 1"):
            fn(params, obs)
    mask = np.array([[1, 1, 1, 1], [1, 1, 0, 0], [1, 0, 1, 0]], bool)
    for fn, params in ((hmm.log_likelihood, BERN), (G.log_likelihood, GAUSS)):
        # the NaN sits at a masked step now; the mask's row 2 is not a prefix
        with pytest.raises(ValueError, match="mask rows must be prefixes.*sequence 2"):
            fn(params, obs, mask)
        mask_ok = mask.copy()
        mask_ok[2, 2] = False
        assert np.all(np.isfinite(np.asarray(fn(params, obs, mask_ok))))
    with pytest.raises(ValueError, match=r"obs\[1\].*sequence 0, step 0, feature 0"):
        bad = np.zeros((2, 1, 3, 2))
        bad[1, 0, 0, 0] = np.inf
        G.viterbi_groups(jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), GAUSS), bad,
                         np.ones((1, 3), bool), np.ones((2, 2), bool))


def test_same_rules_for_both_models():
    key = jax.random.key(0)
    # sample: T >= 1 for both, T = 0 rejected by both
    for mod, params in ((hmm, BERN), (G, GAUSS)):
        obs, states = mod.sample(key, params, 2, 1)
        assert obs.shape == (2, 1, 2) and states.shape == (2, 1)
        with pytest.raises(ValueError, match="num_steps"):
            mod.sample(key, params, 2, 0)
        with pytest.raises(ValueError, match="num_sequences"):
            mod.sample(key, params, 0, 3)
    # pseudo-counts, num_iters
    obs = np.zeros((2, 3, 2))
    for fit in (hmm.fit_em, G.fit_em):
        with pytest.raises(ValueError, match="transition_pseudocount must be finite and >= 0"):
            fit(key, obs, None, 2, transition_pseudocount=-1.0)
        with pytest.raises(ValueError, match="initial_pseudocount must broadcast"):
            fit(key, obs, None, 2, initial_pseudocount=np.ones(3))
        with pytest.raises(ValueError, match="num_iters"):
            fit(key, obs, None, 2, num_iters=-1)
        with pytest.raises(ValueError, match="tol must not be NaN"):
            fit(key, obs, None, 2, tol=float("nan"))
    # one fit-result type
    assert G.GaussianFitResult is hmm.FitResult is hmm.core.FitResult
    # create(): the same Markov checks
    for create, em in ((hmm.BernoulliHMMParams.create, ([[0.1], [0.2]],)),
                       (G.GaussianHMMParams.create, ([[0.0], [1.0]], [[1.0], [1.0]]))):
        with pytest.raises(ValueError, match="initial must sum to 1"):
            create([0.5, 0.6], np.eye(2), *em)
        with pytest.raises(ValueError, match="transition rows must sum to 1; row 1"):
            create([0.5, 0.5], [[1.0, 0.0], [0.5, 0.4]], *em)
        with pytest.raises(ValueError, match=r"transition entries must be probabilities in \["):
            create([0.5, 0.5], [[1.5, -0.5], [0.0, 1.0]], *em)


def test_traced_inputs_get_shape_checks_only():
    obs = np.zeros((2, 3, 2))
    mask = np.array([[1, 0, 1], [1, 1, 1]], bool)  # not a prefix: only a concrete mask says so
    with pytest.raises(ValueError, match="prefix"):
        checks.check_mask(mask, 2, 3)
    traced = jax.jit(lambda m: checks.check_mask(m, 2, 3).sum())(mask)
    assert int(traced) == 5
    with pytest.raises(ValueError, match=r"mask must have shape \(N, T\) = \(2, 3\)"):
        jax.jit(lambda m: hmm.log_likelihood(BERN, obs, m))(np.ones((2, 4), bool))
    with pytest.raises(ValueError, match="num_states must be a static"):
        jax.jit(lambda k: hmm.fit_em(jax.random.key(0), obs, None, k))(2)
    # traced create(): no host checks, same numbers as the eager one
    p = jax.jit(hmm.BernoulliHMMParams.create)(*BERN)
    jax.tree_util.tree_map(np.testing.assert_array_equal, p, BERN)
