"""The exact (Bayes) next-step probabilities and the calibrated predictor's error counts,
against hand computation on tiny tasks."""

from __future__ import annotations

import numpy as np
import pytest

from hrcjax.behaviours import PreferenceSet, compile_preferences
from hrcjax.decisions import calibrated_errors, exact_next_step_probabilities
from hrcjax.htm import Alternative, Leaf, Parallel, Sequential, Task


def _par_task():
    # a and b in either order, then c
    task = Task("par", Sequential((Parallel((Leaf("a"), Leaf("b"))), Leaf("c"))))
    prefs = PreferenceSet("p", ("x", "y", "z"), {"a": ("x",), "b": ("y",), "c": ("z",)})
    return task, compile_preferences(prefs, task)


def test_exact_probabilities_on_a_parallel_pair():
    task, arrays = _par_task()
    leaves, mask, w, labels, probs = exact_next_step_probabilities(task, arrays)
    assert leaves.shape == (2, 3) and mask.all()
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
