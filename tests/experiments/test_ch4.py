"""Chapter 4: preference model (Eqs 4.1, 4.4), decision rules, errors, baseline, sweeps."""

from __future__ import annotations

import dataclasses
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from host_devices import run_with_host_devices

from hrcjax import hmm
from hrcjax.support import baseline, decisions
from hrcjax.support.preference_model import fit_preferences, label_mask, predict_behaviours
from hrcjax.tasks.htm import Leaf, Parallel, Sequential, Task
from hrcjax.tasks.preference_sets import PreferenceSet, compile_preferences, label_matrix

# ------------------------------------------------------------------ Eq 4.1 / 4.4 by hand


def test_eq_4_1_two_states_by_hand():
    # One trajectory, 3 rows; posteriors and labels chosen so the sums are easy by hand.
    smoothed = jnp.array([[[1.0, 0.0], [0.25, 0.75], [0.5, 0.5]]])
    labels = jnp.array([[[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]])
    mask = jnp.array([[True, True, True]])
    p = np.asarray(fit_preferences(smoothed, labels, mask))
    # state 0: weights 1, .25, .5 (sum 1.75); behaviour 0 on at rows 0, 1 -> 1.25 / 1.75
    # state 1: weights 0, .75, .5 (sum 1.25); behaviour 0 -> .75 / 1.25; behaviour 1 -> 1.25/1.25
    np.testing.assert_allclose(p, [[1.25 / 1.75, 0.75 / 1.75], [0.75 / 1.25, 1.0]], rtol=1e-6)
    # Row 0 masked out (label_mask): state 0 keeps weights .25, .5.
    p0 = np.asarray(fit_preferences(smoothed, labels, label_mask(mask)))
    np.testing.assert_allclose(p0[0], [0.25 / 0.75, 0.75 / 0.75], rtol=1e-6)


def test_eq_4_1_state_without_mass_gets_the_marginal():
    smoothed = jnp.array([[[1.0, 0.0], [1.0, 0.0]]])
    labels = jnp.array([[[1.0, 0.0], [0.0, 0.0]]])
    mask = jnp.ones((1, 2), bool)
    p = np.asarray(fit_preferences(smoothed, labels, mask))
    np.testing.assert_allclose(p[1], [0.5, 0.0])  # marginal of the labelled steps
    z = np.asarray(fit_preferences(smoothed, labels, mask, fallback="zero"))
    np.testing.assert_allclose(z[1], [0.0, 0.0])
    with pytest.raises(ValueError, match="share"):
        fit_preferences(smoothed, labels[:, :1], mask)


def test_eq_4_4_by_hand():
    filtered = jnp.array([0.2, 0.8])
    a = jnp.array([[0.9, 0.1], [0.3, 0.7]])
    pref = jnp.array([[1.0, 0.0], [0.5, 0.25]])
    # one step: [.2*.9 + .8*.3, .2*.1 + .8*.7] = [.42, .58]
    np.testing.assert_allclose(predict_behaviours(filtered, a, pref, 1),
                               [0.42 + 0.58 * 0.5, 0.58 * 0.25], rtol=1e-6)
    # two steps: [.42*.9 + .58*.3, .42*.1 + .58*.7] = [.552, .448]
    np.testing.assert_allclose(predict_behaviours(filtered, a, pref, 2),
                               [0.552 + 0.448 * 0.5, 0.448 * 0.25], rtol=1e-6)
    np.testing.assert_allclose(predict_behaviours(filtered, a, pref, 0),
                               [0.2 + 0.4, 0.2], rtol=1e-6)


# ------------------------------------------------------------------ a perfect model


def test_one_state_per_leaf_gives_zero_strict_errors():
    # Sequential task a, b, c, d; state 0 = "before the task", state i = leaf i.
    task = Task("seq", Sequential(tuple(Leaf(x) for x in "abcd")))
    prefs = PreferenceSet("p", ("u", "v", "w"),
                          {"a": ("u",), "b": ("v", "w"), "c": ("w",), "d": ("u", "w")})
    k, d = 5, 5
    initial = jnp.eye(k)[0]
    transition = jnp.eye(k, k=1).at[k - 1, k - 1].set(1.0)
    emission = jnp.full((k, d), 0.02).at[jnp.arange(1, k), jnp.arange(1, k)].set(0.98)
    params = hmm.BernoulliHMMParams(initial, transition, emission)
    leaves = jnp.tile(jnp.arange(4), (6, 1))
    lmask = jnp.ones((6, 4), bool)
    labels = label_matrix(compile_preferences(prefs, task), leaves, lmask)
    obs = jnp.zeros((6, 5, d)).at[:, jnp.arange(1, 5), jnp.arange(1, 5)].set(1.0)
    mask = jnp.ones((6, 5), bool)
    pref = fit_preferences(hmm.smooth(params, obs, mask)[:3], labels[:3], label_mask(mask[:3]))
    pred = predict_behaviours(hmm.filter(params, obs[3:], mask[3:]), transition, pref, 1)
    pred, ok = decisions.align_predictions(pred, mask[3:], 1)
    for rule in ("single", "threshold"):
        e = decisions.trajectory_errors(pred, labels[3:, 1:], ok, rule, "strict")
        np.testing.assert_array_equal(e, 0.0)
    # Sanity: the same model with shuffled preferences does make errors.
    bad = decisions.trajectory_errors(pred[:, ::-1], labels[3:, 1:], ok, "threshold", "strict")
    assert (np.asarray(bad) > 0).all()


# ------------------------------------------------------------------ decision rules


def test_error_counts_on_crafted_predictions():
    labels = jnp.array([[[1, 0, 0], [0, 1, 1], [0, 0, 0]]], jnp.float32)
    probs = jnp.array([[[0.9, 0.6, 0.1], [0.2, 0.4, 0.7], [0.3, 0.2, 0.1]]])
    valid = jnp.ones((1, 3), bool)
    # threshold: step 1 FP on b (1); step 2 FN on b (1); step 3 nothing -> 2
    assert float(decisions.trajectory_errors(probs, labels, valid, "threshold")[0]) == 2.0
    # single: picks a (ok), c (ok), a at an empty step (not scored) -> 0
    assert float(decisions.trajectory_errors(probs, labels, valid, "single")[0]) == 0.0
    probs2 = probs.at[0, 1].set(jnp.array([0.9, 0.0, 0.0]))
    assert float(decisions.trajectory_errors(probs2, labels, valid, "single")[0]) == 1.0


def test_tolerant_mode_accepts_any_enabled_leaf():
    # Step 1: two leaves enabled (x with labels [1,0], y with [0,1]); trajectory did x.
    labels = jnp.array([[[1, 0], [0, 1]]], jnp.float32)
    allowed = jnp.array([[[True, True], [False, True]]])
    cands = jnp.array([[[[1, 0], [0, 1]], [[1, 0], [0, 1]]]], jnp.float32)
    chosen = jnp.array([[[0, 1], [1, 0]]], jnp.float32)  # predicted y's labels, then wrong
    valid = jnp.ones((1, 2), bool)
    strict, _ = decisions.step_errors(chosen, labels, valid, "threshold", "strict")
    tol, _ = decisions.step_errors(chosen, labels, valid, "threshold", "tolerant", allowed, cands)
    np.testing.assert_array_equal(strict, [[2.0, 2.0]])
    np.testing.assert_array_equal(tol, [[0.0, 2.0]])  # step 2 is determined: strict applies
    with pytest.raises(ValueError, match="tolerant mode needs"):
        decisions.step_errors(chosen, labels, valid, "threshold", "tolerant")


def test_allowed_leaves_on_a_parallel_task():
    task = Task("p", Parallel((Leaf("a"), Sequential((Leaf("b"), Leaf("c"))))))
    leaves = jnp.array([[1, 2, 0]])
    allowed = np.asarray(decisions.allowed_leaves(task, leaves, jnp.ones((1, 3), bool)))
    np.testing.assert_array_equal(allowed[0], [[1, 1, 0], [0, 0, 1], [1, 0, 0]])


def test_align_predictions():
    pred = jnp.arange(4.0).reshape(1, 4, 1)  # rows 0..3
    mask = jnp.array([[True, True, True, False]])
    out, ok = decisions.align_predictions(pred, mask, 1)
    np.testing.assert_array_equal(out[0, :, 0], [0.0, 1.0, 2.0])  # row s <- row s-1
    np.testing.assert_array_equal(ok[0], [True, True, False])
    out2, ok2 = decisions.align_predictions(pred, jnp.ones((1, 4), bool), 2)
    np.testing.assert_array_equal(out2[0, 1:, 0], [0.0, 1.0])
    np.testing.assert_array_equal(ok2[0], [False, True, True])


def test_random_baseline_matches_closed_form():
    b = 10
    size_probs = jnp.array([0.0, 0.3, 0.6, 0.1])  # P(1, 2, 3 behaviours)
    n, t = 4000, 10
    labels = jnp.zeros((n, t, b)).at[:, :, :2].set(1.0)  # every step wants 2 behaviours
    chosen = baseline.random_choices(jax.random.key(0), size_probs, (n, t), b)
    counts = np.asarray(chosen.sum(-1))
    np.testing.assert_allclose(np.bincount(counts.ravel().astype(int), minlength=4) / (n * t),
                               size_probs, atol=0.01)
    err, _ = decisions.step_errors(chosen, labels, jnp.ones((n, t), bool), "threshold")
    mean_c = float((size_probs * jnp.arange(4)).sum())  # 1.8
    s = 2
    expected = t * (mean_c + s - 2 * mean_c * s / b)  # E[FP + FN] per trajectory = 29.52
    assert abs(float(err.sum(-1).mean()) - expected) < 0.15
    sizes = baseline.label_size_distribution(labels, jnp.ones((n, t), bool), 3)
    np.testing.assert_allclose(sizes, [0, 0, 1, 0])


# ------------------------------------------------------------------ sweeps

SHARD_SCRIPT = textwrap.dedent("""
    import dataclasses, jax, numpy as np
    from hrcjax.experiments.ch4 import EXPERIMENTS, sweep_states
    assert len(jax.devices()) == 3
    cfg = dataclasses.replace(EXPERIMENTS["fig4_12"], num_train=20, label_counts=(2, 3),
                              runs=5, num_test=2, em_iters=3)
    keys = jax.random.split(jax.random.key(1), 5)
    one = sweep_states(cfg, 4, keys)
    many = sweep_states(cfg, 4, keys, devices=jax.devices())
    np.testing.assert_array_equal(one["errors"], many["errors"])
    np.testing.assert_array_equal(one["baseline"], many["baseline"])
    np.testing.assert_allclose(one["log_likelihood"], many["log_likelihood"], rtol=1e-5)
    print("OK", one["errors"].shape)
""")


@pytest.mark.integration
def test_sharded_sweep_equals_single_device():
    res = run_with_host_devices(SHARD_SCRIPT, 3)
    assert res.returncode == 0 and "OK (5, 2)" in res.stdout, res.stderr[-3000:]


def test_sweep_is_deterministic_and_validates():
    from hrcjax.experiments.ch4 import EXPERIMENTS, sweep

    cfg = dataclasses.replace(EXPERIMENTS["fig4_5"], num_train=20, label_counts=(2,),
                              states=(3,), runs=2, num_test=2, em_iters=3)
    a = sweep(cfg, seed=3, show_progress=False)
    b = sweep(cfg, seed=3, show_progress=False)
    np.testing.assert_array_equal(a["errors"], b["errors"])
    assert a["errors"].shape == (1, 2, 1)
    # Single-choice errors per 12-step trajectory lie in 0..10 (2 steps have no label).
    assert ((a["errors"] >= 0) & (a["errors"] <= 10)).all()
    with pytest.raises(ValueError, match="label_counts"):
        sweep(dataclasses.replace(cfg, label_counts=(50,)), show_progress=False)
