"""Padding the number of hidden states: a K-state HMM fitted inside a larger compiled
shape must equal the unpadded K-state model, and the Chapter 4 sweep must give the results of a
plain, unpadded run of the protocol."""

from __future__ import annotations

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax import hmm
from hrcjax.experiments import ch4
from hrcjax.experiments.ch4 import engine
from hrcjax.support import decisions
from hrcjax.support.preference_model import fit_preferences, label_mask, predict_behaviours


def _data(n: int = 30, t: int = 10, d: int = 4):
    true = hmm.random_params(jax.random.key(5), 3, d)
    obs, _ = hmm.sample(jax.random.key(1), true, n, t)
    lengths = np.random.default_rng(0).integers(1, t + 1, n)
    return obs, np.arange(t)[None, :] < lengths[:, None]


def test_padded_random_start_is_the_unpadded_draw():
    key = jax.random.key(7)
    start = hmm.random_params(key, 4, 3, num_restarts=2)
    draw = jax.jit(hmm.bernoulli.padded_random_params, static_argnums=(2, 3, 4))
    p = draw(key, jnp.int32(4), 9, 3, 2)
    np.testing.assert_allclose(p.initial[:, :4], start.initial, rtol=1e-6)
    np.testing.assert_allclose(p.transition[:, :4, :4], start.transition, rtol=1e-6)
    np.testing.assert_allclose(p.emission[:, :4], start.emission, rtol=1e-6)
    # Padding states: no initial mass, no transitions in, rows still stochastic.
    assert np.all(np.asarray(p.initial[:, 4:]) == 0)
    assert np.all(np.asarray(p.transition[:, :4, 4:]) == 0)
    np.testing.assert_allclose(p.transition.sum(-1), 1.0, rtol=1e-6)


def test_padded_em_equals_unpadded_em_for_several_k_in_one_compilation():
    obs, mask = _data()
    key = jax.random.key(3)
    kw = dict(num_iters=12, tol=None, num_restarts=2, transition_pseudocount=0.5,
              emission_pseudocount=0.2)

    chex.clear_trace_counter()

    @jax.jit
    @chex.assert_max_traces(n=1)  # K is traced: one compilation for every K <= 11
    def padded(k):
        res = hmm.fit_em(key, obs, mask, k, padded_states=11, **kw)
        return res, hmm.posteriors(res.params, obs, mask, num_states=k)

    for k in (4, 2):
        ref = hmm.fit_em(key, obs, mask, k, **kw)
        pad, b = padded(jnp.int32(k))
        # MAP objective curves (pseudo-counts of padding states must not enter the prior).
        np.testing.assert_allclose(pad.objective, ref.objective, rtol=1e-5)
        assert int(pad.best_restart) == int(ref.best_restart)
        p = pad.params
        np.testing.assert_allclose(p.transition[:k, :k], ref.params.transition, atol=1e-4)
        np.testing.assert_allclose(p.emission[:k], ref.params.emission, atol=1e-4)
        np.testing.assert_allclose(p.initial[:k], ref.params.initial, atol=1e-4)
        assert np.all(np.asarray(p.initial[k:]) == 0)
        assert np.all(np.asarray(p.transition[:k, k:]) == 0)
        # Posteriors with the padding masked equal the unpadded model's; padding states get 0.
        a = hmm.posteriors(ref.params, obs, mask)
        np.testing.assert_allclose(b.log_likelihood, a.log_likelihood, rtol=1e-5)
        np.testing.assert_allclose(b.smoothed[..., :k], a.smoothed, atol=1e-5)
        np.testing.assert_allclose(b.filtered[..., :k], a.filtered, atol=1e-5)
        assert np.all(np.asarray(b.smoothed[..., k:]) == 0)
        assert np.all(np.asarray(b.filtered[..., k:]) == 0)
    # The guard is live: a second trace (here forced by another dtype of K) is refused.
    with pytest.raises(AssertionError, match="traced > 1"):
        padded(jnp.int16(3))
    with pytest.raises(ValueError, match="num_states must lie"):
        hmm.smooth(pad.params, obs, mask, num_states=12)
    with pytest.raises(ValueError, match="num_states must lie"):
        hmm.fit_em(key, obs, mask, 12, padded_states=11)


def test_padded_size():
    assert [ch4.padded_size(k) for k in (1, 2, 16, 17, 64, 65, 256)] == [16, 16, 16, 64, 64, 65,
                                                                          256]
    assert ch4.padded_size(5, ()) == 5 and ch4.padded_size(5, (8, 32)) == 8


# The previous readings (random EM start, random labelled set, leaf 1 scored): the plain run
# below writes exactly those.
_CFG = dataclasses.replace(ch4.apply_profile(ch4.EXPERIMENTS["fig4_12"], "previous"),
                           num_train=24, label_counts=(2, 4), states=(5,), runs=2, num_test=3,
                           em_iters=4)


def _reference_run(key: jax.Array, data: dict, cfg: ch4.Ch4Config, k: int):
    """One run of the protocol written plainly: unpadded EM, smoothing of the whole training
    set, the labelled subsets picked by index, one label count at a time."""
    _, _, k_fit, k_lab, _, _ = jax.random.split(key, 6)
    fit = hmm.fit_em(k_fit, data["train_obs"], data["train_mask"], k, num_iters=cfg.em_iters,
                     tol=None)
    filtered = hmm.filter(fit.params, data["test_obs"], data["test_mask"])
    smoothed = hmm.smooth(fit.params, data["train_obs"], data["train_mask"])
    order = jax.random.permutation(k_lab, cfg.num_train)
    lab_idx = order[: max(cfg.label_counts)]
    np.testing.assert_array_equal(data["lab_obs"], data["train_obs"][lab_idx])
    lab_labels, lab_mask = data["lab_labels"], data["lab_mask"]
    errors = []
    for n in cfg.label_counts:
        pref = fit_preferences(smoothed[order[:n]], lab_labels[:n], label_mask(lab_mask[:n]))
        pred = predict_behaviours(filtered, fit.params.transition, pref, cfg.dt)
        pred, ok = decisions.align_predictions(pred, data["test_mask"], cfg.dt)
        e = decisions.trajectory_errors(pred, data["test_labels"], ok, cfg.rule, cfg.mode,
                                        data["allowed"], data["cands"])
        errors.append(float(e.mean()))
    return np.asarray(errors), float(fit.final_objective[0])


def test_sweep_padded_equals_unpadded_and_a_plain_run():
    keys = jax.random.split(jax.random.key(2), _CFG.runs)
    padded = ch4.sweep_states(_CFG, 5, keys)  # K = 5 inside 16 states
    plain = ch4.sweep_states(_CFG, 5, keys, buckets=())
    np.testing.assert_array_equal(padded["errors"], plain["errors"])
    np.testing.assert_array_equal(padded["baseline"], plain["baseline"])
    # EM on deterministic object features drives emissions to 0/1 and amplifies float
    # rounding (padding changes the order of the sums over states): 2e-7 relative after one
    # update, about 3e-5 after four here. The thesis-size sweeps agree to < 1e-6.
    np.testing.assert_allclose(padded["log_likelihood"], plain["log_likelihood"], rtol=2e-4)
    data = engine.run_data(_CFG, keys)
    for r in range(_CFG.runs):
        run_data = jax.tree.map(lambda x, r=r: x[r], data)
        errors, loglik = _reference_run(keys[r], run_data, _CFG, 5)
        np.testing.assert_allclose(padded["errors"][r], errors, atol=1e-6)
        np.testing.assert_allclose(plain["log_likelihood"][r], loglik, rtol=1e-5)


def test_sweep_with_background_compilation_is_unchanged():
    cfg = dataclasses.replace(_CFG, states=(3, 5))
    a = ch4.sweep(cfg, seed=1, show_progress=False, precompile=True)
    b = ch4.sweep(cfg, seed=1, show_progress=False, precompile=False)
    np.testing.assert_array_equal(a["errors"], b["errors"])
    np.testing.assert_array_equal(a["log_likelihood"], b["log_likelihood"])
