"""The exact (Bayes) next-step probabilities and the calibrated predictor's error counts,
against hand computation on tiny tasks."""

from __future__ import annotations

import chex
import numpy as np
import pytest

from hrcjax.support.calibrated import calibrated_errors, exact_next_step_probabilities
from hrcjax.tasks.htm import Alternative, Leaf, Parallel, Sequential, Task
from hrcjax.tasks.preference_sets import PreferenceSet, compile_preferences


def _par_task():
    # a and b in either order, then c
    task = Task("par", Sequential((Parallel((Leaf("a"), Leaf("b"))), Leaf("c"))))
    prefs = PreferenceSet("p", ("x", "y", "z"), {"a": ("x",), "b": ("y",), "c": ("z",)})
    return task, compile_preferences(prefs, task)


def test_exact_probabilities_on_a_parallel_pair():
    task, arrays = _par_task()
    leaves, mask, w, labels, probs = exact_next_step_probabilities(task, arrays)
    chex.assert_shape([leaves, mask, labels[..., 0], probs[..., 0]], (2, 3))
    assert mask.all()
    np.testing.assert_allclose(w, [0.5, 0.5])
    np.testing.assert_allclose(probs[:, 0], [[0.5, 0.5, 0.0]] * 2)  # a or b first
    for n in range(2):  # after the first leaf the rest is determined
        np.testing.assert_allclose(probs[n, 1:], labels[n, 1:])


def test_calibrated_errors_by_hand():
    task, arrays = _par_task()
    # > 0.5 at step 0 takes nothing: one missed behaviour whatever leaf comes, in both modes
    assert calibrated_errors(task, arrays, "threshold", "strict")["mean"] == pytest.approx(1.0)
    assert calibrated_errors(task, arrays, "threshold", "tolerant")["mean"] == pytest.approx(1.0)
    # the single most probable (x on the tie) is right when a comes first: half the time;
    # tolerant: x is right for the allowed leaf a, so never an error
    single = calibrated_errors(task, arrays, "single", "strict")
    assert single["mean"] == pytest.approx(0.5) and single["sd"] == pytest.approx(0.5)
    assert calibrated_errors(task, arrays, "single", "tolerant")["mean"] == pytest.approx(0.0)


def test_alternative_weights_enter_the_probabilities():
    task = Task("alt", Sequential((Alternative((Leaf("a"), Leaf("b")), probabilities=(0.8, 0.2)),
                                   Leaf("c"))))
    arrays = compile_preferences(
        PreferenceSet("p", ("x", "y"), {"a": ("x",), "b": ("y",), "c": ()}), task)
    _, _, w, _, probs = exact_next_step_probabilities(task, arrays)
    np.testing.assert_allclose(sorted(w), [0.2, 0.8])
    np.testing.assert_allclose(probs[:, 0, :2], [[0.8, 0.2]] * 2)
    # > 0.5 takes x at step 0: wrong (1 FP + 1 FN) with probability 0.2
    got = calibrated_errors(task, arrays, "threshold", "strict")
    assert got["mean"] == pytest.approx(0.4)


def test_lenient_mode_counts_against_union_and_intersection():
    import jax.numpy as jnp

    from hrcjax.support.decisions import step_errors

    # one ambiguous step, two enabled leaves wanting {x, z} and {y, z}; one determined step
    cands = jnp.zeros((1, 2, 3, 3)).at[0, 0, 0].set(jnp.array([1.0, 0, 1])).at[0, 0, 1].set(
        jnp.array([0.0, 1, 1]))
    allowed = jnp.array([[[True, True, False], [False, False, True]]])
    labels = jnp.array([[[1.0, 0, 1], [0, 0, 1]]])
    valid = jnp.ones((1, 2), bool)
    cases = [  # chosen at step 0 -> (tolerant, lenient) errors at step 0
        ([0, 0, 1], 1, 0),  # hedge: misses x for leaf 0 / y for leaf 1; z is in both
        ([0, 0, 0], 2, 1),  # misses z, which every leaf wants
        ([1, 1, 1], 1, 0),  # x and y each wanted by some leaf
        ([1, 0, 1], 0, 0),
    ]
    for c, tol, len_ in cases:
        chosen = jnp.array([[c, [0, 0, 1]]], jnp.float32)
        e_t, _ = step_errors(chosen, labels, valid, "threshold", "tolerant", allowed, cands)
        e_l, _ = step_errors(chosen, labels, valid, "threshold", "lenient", allowed, cands)
        assert (float(e_t[0, 0]), float(e_l[0, 0])) == (tol, len_), c
        assert float(e_t[0, 1]) == float(e_l[0, 1]) == 0.0  # determined step: as strict
    chosen = jnp.array([[[0, 0, 1], [1, 0, 0]]], jnp.float32)
    e_l, _ = step_errors(chosen, labels, valid, "threshold", "lenient", allowed, cands)
    assert float(e_l[0, 1]) == 2.0  # determined step counts FP + FN against its labels
    with pytest.raises(ValueError, match="threshold rule only"):
        step_errors(chosen, labels, valid, "single", "lenient", allowed, cands)


def test_calibrated_predictor_on_the_chair_under_each_count():
    """Fig 4.11 chair, SB: hedging at the open choices costs 13/6 errors per trajectory in
    tolerant mode and nothing in lenient mode. The first step alone costs one error in every
    trajectory (legs or back first are equally likely, so no bracket reaches p > 0.5, and
    every enabled leaf wants one), which bounds the tolerant value from below."""
    from hrcjax.tasks import get_preferences, get_task

    task = get_task("chair")
    arrays = compile_preferences(get_preferences("SB"), task)
    assert calibrated_errors(task, arrays, "threshold", "lenient")["mean"] == pytest.approx(0.0)
    tol = calibrated_errors(task, arrays, "threshold", "tolerant")
    assert tol["mean"] >= 1.0 and tol["mean"] == pytest.approx(13 / 6)


def test_counts_are_ordered_lenient_tolerant_strict_on_random_predictions():
    import jax
    import jax.numpy as jnp

    from hrcjax.support.decisions import allowed_leaves, step_errors
    from hrcjax.tasks import get_preferences, get_task
    from hrcjax.tasks.htm import sample_trajectories
    from hrcjax.tasks.preference_sets import candidate_labels, label_matrix

    task = get_task("chair")
    arrays = compile_preferences(get_preferences("SB"), task)
    leaves, mask = sample_trajectories(jax.random.key(0), task, 64)
    labels = label_matrix(arrays, leaves, mask)[:, 1:]
    allowed = allowed_leaves(task, leaves, mask)
    cands = candidate_labels(arrays, leaves, mask)
    chosen = jax.random.bernoulli(jax.random.key(1), 0.3, labels.shape).astype(jnp.float32)
    e = {m: np.asarray(step_errors(chosen, labels, mask, "threshold", m, allowed, cands)[0])
         for m in ("strict", "tolerant", "lenient")}
    assert (e["lenient"] <= e["tolerant"]).all() and (e["tolerant"] <= e["strict"]).all()
    assert (e["lenient"] < e["tolerant"]).any() and (e["tolerant"] < e["strict"]).any()


def test_scoring_from_step_two_drops_the_first_prediction():
    """Eq 4.3 conditions on y_1..t: the first prediction is for leaf 2. On the parallel pair
    the only error of the calibrated threshold predictor is at leaf 1 (the 0.5 tie), so
    from leaf 2 it makes none; on the chair the first step's one error goes: 13/6 - 1."""
    from hrcjax.tasks import get_preferences, get_task

    task, arrays = _par_task()
    for mode in ("strict", "tolerant"):
        assert calibrated_errors(task, arrays, "threshold", mode, 2)["mean"] == 0.0
    # single rule, strict: x is taken at the tie and wrong half the time, only at leaf 1
    assert calibrated_errors(task, arrays, "single", "strict", 2)["mean"] == 0.0
    chair = get_task("chair")
    sb = compile_preferences(get_preferences("SB"), chair)
    got = calibrated_errors(chair, sb, "threshold", "tolerant", 2)["mean"]
    assert got == pytest.approx(13 / 6 - 1)
    with pytest.raises(ValueError, match="first_step"):
        calibrated_errors(task, arrays, "threshold", "strict", 0)


def test_exact_ties_take_neither_branch_but_a_broken_tie_commits():
    """The calibrated floor comes from exact 0.5 ties: at the open first step of the parallel
    pair (a wants x, b wants y), p = (0.5, 0.5) takes nothing and pays 1 in tolerant mode; any
    perturbation that puts one branch above 0.5 commits to it and pays 0 (tolerant) -- by
    hand, against :func:`step_errors`."""
    import jax.numpy as jnp

    from hrcjax.support.decisions import allowed_leaves, trajectory_errors
    from hrcjax.tasks.preference_sets import candidate_labels

    task, arrays = _par_task()
    leaves, mask, _, labels, probs = exact_next_step_probabilities(task, arrays)
    lv, mk = jnp.asarray(leaves), jnp.asarray(mask)
    allowed, cands = allowed_leaves(task, lv, mk), candidate_labels(arrays, lv, mk)
    tied = trajectory_errors(jnp.asarray(probs), jnp.asarray(labels), mk, "threshold",
                             "tolerant", allowed, cands)
    broken = jnp.asarray(probs).at[:, 0, 0].add(0.01)
    commit = trajectory_errors(broken, jnp.asarray(labels), mk, "threshold", "tolerant",
                               allowed, cands)
    np.testing.assert_array_equal(tied, [1.0, 1.0])
    np.testing.assert_array_equal(commit, [0.0, 0.0])
