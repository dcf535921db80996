"""fit_model / add_labelled / model_predictions (hrcjax.support.model): Eq 4.1's sums against a
brute-force enumeration of hidden paths in float64, the start-row convention against
``fit_em`` on the padded data, batch predictions against the Ch 4 scoring chain and a float64
filter, and the bad-input messages."""

from __future__ import annotations

import itertools

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from compile_events import compilations

import hrcjax
from hrcjax.hmm import bernoulli
from hrcjax.support import decisions, online
from hrcjax.support.model import (
    SupportModel,
    add_labelled,
    beliefs,
    fit_model,
    model_predictions,
    predicted_steps,
)
from hrcjax.support.preference_model import predict_behaviours


def data(seed, N=3, T=4, D=3, B=2):
    rng = np.random.default_rng(seed)
    obs = rng.integers(0, 2, (N, T, D))
    labels = rng.integers(0, 2, (N, T, B))
    mask = np.ones((N, T), bool)
    mask[-1, T - 1:] = False
    return obs, labels, mask


def brute_force_sums(model, obs, labels, mask):
    """Eq 4.1 numerator / denominator by summing over every hidden path (float64)."""
    init = np.asarray(model.hmm.initial, np.float64)
    A = np.asarray(model.hmm.transition, np.float64)
    E = np.asarray(model.hmm.emission, np.float64)
    K, B = A.shape[0], labels.shape[-1]
    num, den = np.zeros((K, B)), np.zeros(K)
    for n in range(obs.shape[0]):
        L = int(mask[n].sum())
        y = obs[n, :L].astype(np.float64)
        off = 0
        if model.start_row:  # the zero row in front, unlabelled
            y, off = np.concatenate([np.zeros((1, y.shape[1])), y]), 1
        post = np.zeros((len(y), K))
        for path in itertools.product(range(K), repeat=len(y)):
            p = init[path[0]]
            for t, h in enumerate(path):
                if t:
                    p *= A[path[t - 1], h]
                p *= np.prod(E[h] ** y[t] * (1 - E[h]) ** (1 - y[t]))
            for t, h in enumerate(path):
                post[t, h] += p
        post /= post.sum(1, keepdims=True)
        g = post[off:]
        num += g.T @ labels[n, :L]
        den += g.sum(0)
    return num, den


@pytest.mark.parametrize("start_row", [True, False])
def test_eq_4_1_sums_are_the_brute_force_posterior_sums(start_row):
    obs, labels, mask = data(0)
    m = fit_model(jax.random.key(0), obs, mask, 2, labels=labels, num_iters=3,
                  start_row=start_row)
    num, den = brute_force_sums(m, obs, labels, mask)
    np.testing.assert_allclose(m.preference_num, num, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(m.preference_den, den, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(m.preference_probs, num / den[:, None], rtol=1e-4, atol=1e-6)
    assert den.sum() == pytest.approx(mask.sum())  # one unit of mass per labelled step
    assert m.labelled and m.num_behaviours == 2 and m.num_states == 2 and m.num_features == 3


def test_add_labelled_grows_the_sums_to_the_batch_estimate_on_the_union():
    obs, labels, mask = data(1)
    m0 = fit_model(jax.random.key(1), obs, mask, 2, num_iters=3,
                   behaviour_names=("hold", "bring"))
    assert not m0.labelled
    np.testing.assert_array_equal(m0.preference_den, 0.0)
    m1 = add_labelled(m0, obs[:1], mask[:1], labels[:1])
    m2 = add_labelled(m1, obs[1:], mask[1:], labels[1:])
    num, den = brute_force_sums(m0, obs, labels, mask)
    np.testing.assert_allclose(m2.preference_num, num, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(m2.preference_den, den, rtol=1e-4, atol=1e-6)
    chex.assert_trees_all_equal(m2.hmm, m0.hmm)
    # only recordings 0 and 2 labelled
    m3 = add_labelled(m0, obs, mask, labels, labelled=np.array([True, False, True]))
    num13, den13 = brute_force_sums(m0, obs[[0, 2]], labels[[0, 2]], mask[[0, 2]])
    np.testing.assert_allclose(m3.preference_num, num13, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(m3.preference_den, den13, rtol=1e-4, atol=1e-6)


def test_add_labelled_names_an_unlabelled_model_and_runs_under_jit():
    obs, labels, mask = data(2)
    m0 = fit_model(jax.random.key(2), obs, mask, 2, num_iters=3)
    assert m0.behaviour_names == () and m0.preference_probs.shape == (2, 0)
    m1 = add_labelled(m0, obs, mask, labels, behaviour_names=["a", "b"])
    assert m1.behaviour_names == ("a", "b")
    jitted = jax.jit(add_labelled)(m0.replace(preference_num=jnp.zeros((2, 2)),
                                              behaviour_names=("a", "b")), obs, mask, labels)
    chex.assert_trees_all_close(jitted, m1, rtol=1e-6)


@pytest.mark.parametrize("start_row", [True, False])
def test_hmm_is_fit_em_on_the_recordings_with_or_without_the_start_row(start_row):
    obs, _, mask = data(3)
    m = fit_model(jax.random.key(3), obs, mask, 2, num_iters=3, tol=None,
                  transition_pseudocount=0.5, start_row=start_row)
    o, mk = obs, mask
    if start_row:
        o = np.concatenate([np.zeros((3, 1, 3)), obs], 1)
        mk = np.concatenate([np.ones((3, 1), bool), mask], 1)
    fit = bernoulli.fit_em(jax.random.key(3), o, mk, 2, num_iters=3, tol=None,
                           transition_pseudocount=0.5)
    chex.assert_trees_all_close(m.hmm, fit.params, rtol=1e-6)
    np.testing.assert_allclose(m.log_likelihood_trace, fit.objective[fit.best_restart],
                               rtol=1e-6)
    s = m.settings
    assert s["method"] == "em" and s["num_states"] == 2 and s["num_restarts"] == 1
    assert s["num_iters"] == 3 and s["tol"] is None and s["transition_pseudocount"] == 0.5
    assert s["key"] == (0, 3) and m.version == hrcjax.__version__ and m.start_row is start_row


@pytest.mark.slow  # compiles fit_sgd (about 10 s); the SGD fit itself is tested in tests/hmm
def test_sgd_method_records_its_settings():
    obs, labels, mask = data(4)
    m = fit_model(jax.random.key(4), obs, mask, 2, labels=labels, method="sgd", num_iters=3,
                  batch_size=2)
    assert m.settings["method"] == "sgd" and m.settings["num_epochs"] == 3
    assert m.log_likelihood_trace.shape == (4,) and np.isfinite(m.log_likelihood_trace).all()


def test_aligned_predictions_are_the_ch4_scoring_chain():
    """start_row=True: row t of model_predictions = decisions.align_predictions of Eq 4.4 on
    the filter of the zero-row-padded recording (the library's Ch 4 path); and a float64
    reference."""
    obs, labels, mask = data(5)
    m = fit_model(jax.random.key(5), obs, mask, 2, labels=labels, num_iters=3)
    o = np.concatenate([np.zeros((3, 1, 3)), obs], 1)
    mk = np.concatenate([np.ones((3, 1), bool), mask], 1)
    filt = bernoulli.filter(m.hmm, o, mk)
    np.testing.assert_allclose(beliefs(m, obs, mask), filt[:, 1:], rtol=1e-5, atol=1e-7)
    A = np.asarray(m.hmm.transition, np.float64)
    for dt in (1, 2):
        pred = predict_behaviours(filt, m.hmm.transition, m.preference_probs, dt)
        want, ok = decisions.align_predictions(pred, mk, dt)
        got = model_predictions(m, obs, mask, dt)
        np.testing.assert_allclose(np.where(ok[..., None], got, 0),
                                   np.where(ok[..., None], want, 0), rtol=1e-5, atol=1e-7)
        np.testing.assert_array_equal(predicted_steps(mask, dt), ok)
        np.testing.assert_array_equal(np.asarray(got)[~np.asarray(ok)], 0.0)
        # float64: P(U_{t+dt} | y_0..t) = filter @ A^dt @ P
        ref = np.asarray(filt, np.float64)[:, 1:] @ np.linalg.matrix_power(A, dt) @ np.asarray(
            m.preference_probs, np.float64)
        made = model_predictions(m, obs, mask, dt, aligned=False)
        np.testing.assert_allclose(np.where(mask[..., None], made, 0),
                                   np.where(mask[..., None], ref, 0), rtol=1e-5, atol=1e-7)


def test_model_predictions_jit_and_compile_once():
    obs, labels, mask = data(6)
    m = fit_model(jax.random.key(6), obs, mask, 2, labels=labels, num_iters=3)
    eager = model_predictions(m, obs, mask, 2)
    jitted = jax.jit(model_predictions)(m, obs, mask, 2)  # dt traced
    np.testing.assert_allclose(jitted, eager, rtol=1e-6)
    with compilations() as compiled:
        for dt in (0, 1, 3):
            model_predictions(m, obs[::-1], mask, dt)
    assert compiled == [], compiled
    first = online.predict(m, online.init_belief(m))  # for step 1 (dt = 1)
    np.testing.assert_allclose(model_predictions(m, obs, mask)[:, 0], np.tile(first, (3, 1)),
                               rtol=1e-6)


def test_unlabelled_model_predicts_no_behaviours():
    obs, _, mask = data(7)
    m = fit_model(jax.random.key(7), obs, mask, 2, num_iters=3, feature_names=["x", "y", "z"],
                  task_name="stool", rule="threshold", threshold=0.7, dt=2)
    assert isinstance(m, SupportModel) and m.feature_names == ("x", "y", "z")
    assert (m.task_name, m.rule, m.threshold, m.dt) == ("stool", "threshold", 0.7, 2)
    assert model_predictions(m, obs, mask).shape == (3, 4, 0)
    assert online.decide(m, online.predict(m, online.init_belief(m))).shape == (0,)


def _fit(**kw):
    obs, labels, mask = data(8)
    args = {"labels": labels, "num_iters": 1} | kw
    return fit_model(jax.random.key(8), args.pop("obs", obs), args.pop("mask", mask), 2, **args)


@pytest.mark.parametrize("kw, match", [
    ({"labels": np.ones((3, 4, 2)) * 2}, r"labels must be 0/1 .*sequence 0, step 0, behaviour 0"),
    ({"labels": np.ones((3, 5, 2))}, r"labels must have shape \(N, T, B\) = \(3, 4, B\)"),
    ({"feature_names": ["a", "b"]}, "feature_names has 2 names but the data have 3 features"),
    ({"behaviour_names": ["a", "a"]}, "behaviour_names must be unique"),
    ({"rule": "max"}, "rule must be"),
    ({"threshold": 1.5}, "threshold must be"),
    ({"dt": -1}, "dt must be an integer"),
    ({"method": "gibbs"}, "method must be"),
    ({"obs": np.full((3, 4, 3), 2)}, "obs must be binary"),
    ({"labelled": np.ones(2, bool)}, r"labelled must have shape \(N,\)"),
    ({"labels": None, "labelled": np.ones(3, bool)}, "labelled is given but labels is None"),
    ({"padded_states": 4}, "padded_states"),
    ({"preference_fallback": "mean"}, "fallback"),
])
def test_bad_fit_input_names_the_problem(kw, match):
    with pytest.raises(ValueError, match=match):
        _fit(**kw)


def test_model_data_mismatch_names_the_problem():
    obs, labels, mask = data(9)
    m = fit_model(jax.random.key(9), obs, mask, 2, labels=labels, num_iters=3)
    with pytest.raises(ValueError, match="obs has D = 4 features but the model has 3"):
        model_predictions(m, np.zeros((1, 2, 4)), None)
    with pytest.raises(ValueError, match="labels have B = 3 behaviours but the model has 2"):
        add_labelled(m, obs, mask, np.zeros((3, 4, 3)))
    with pytest.raises(ValueError, match="mask must have shape"):
        model_predictions(m, obs, mask[:, :2])


def test_fit_model_runs_under_vmap():
    obs, labels, mask = data(10)
    eager = fit_model(jax.random.key(10), obs, mask, 2, labels=labels, num_iters=3)
    keys = jnp.stack([jax.random.key_data(jax.random.key(10))] * 2)
    both = jax.vmap(lambda k: fit_model(jax.random.wrap_key_data(k), obs, mask, 2,
                                        labels=labels, num_iters=3))(keys)
    chex.assert_shape(both.preference_num, (2, 2, 2))
    np.testing.assert_allclose(both.preference_num[1], eager.preference_num, rtol=1e-5)
    chex.assert_trees_all_close(jax.tree.map(lambda x: x[0], both.hmm), eager.hmm, rtol=1e-5)
    assert both.settings["key"] is None and eager.settings["key"] == (0, 10)  # traced key
