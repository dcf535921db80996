"""Decision rules, error counts and the random baseline, eagerly and under jit
(``chex.variants``), against plain-Python counts written from the definitions of Sec 4.1-4.2,
and one compilation per shape (``chex.assert_max_traces``)."""

from __future__ import annotations

import functools

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from absl.testing import parameterized

from hrcjax.support.baseline import label_size_distribution, random_choices
from hrcjax.support.decisions import (
    align_predictions,
    allowed_leaves,
    prefix_done,
    step_errors,
    trajectory_errors,
)
from hrcjax.tasks.htm import Leaf, Parallel, Sequential, Task


def ref_step_errors(chosen, labels, valid, rule, mode, allowed=None, cands=None):
    """Sec 4.1-4.2 by loops. Single: an error when the taken behaviour is not wanted, a step with no
    wanted behaviour is not scored; threshold: FP + FN. Tolerant: at a step with > 1 enabled
    leaf the smallest error over the enabled leaves' labels (leaves whose step would not be
    scored are skipped). Lenient: FP only if no enabled leaf wants it, FN only if all do."""
    N, T, B = chosen.shape
    err, scored = np.zeros((N, T)), np.zeros((N, T), bool)

    def against(c, lab):
        if rule == "single":
            if lab.sum() == 0:
                return 0.0, False
            return float(not any(c[b] and lab[b] for b in range(B))), True
        return float(sum(abs(c[b] - lab[b]) for b in range(B))), True

    for n in range(N):
        for t in range(T):
            c = chosen[n, t]
            e, s = against(c, labels[n, t])
            enabled = [] if mode == "strict" else list(np.flatnonzero(allowed[n, t]))
            if len(enabled) > 1 and mode == "tolerant":
                opts = [against(c, cands[n, t, l]) for l in enabled]
                usable = [o[0] for o in opts if o[1]]
                if usable:
                    e, s = min(usable), True
            elif len(enabled) > 1 and mode == "lenient":
                e = float(sum((c[b] and not any(cands[n, t, l, b] for l in enabled))
                              or (not c[b] and all(cands[n, t, l, b] for l in enabled))
                              for b in range(B)))
            scored[n, t] = s and valid[n, t]
            err[n, t] = e if scored[n, t] else 0.0
    return err, scored


def _decision_case(seed, N=3, T=4, L=3, B=3):
    rng = np.random.default_rng(seed)
    probs = rng.random((N, T, B)).astype(np.float32)
    labels = (rng.random((N, T, B)) < 0.4).astype(np.float32)
    labels[0, 0] = 0.0  # a step with no wanted behaviour
    valid = rng.random((N, T)) < 0.8
    allowed = rng.random((N, T, L)) < 0.6
    allowed[0, 1] = True  # an ambiguous step
    allowed[1, 2] = [True, False, False]  # a determined step
    cands = (rng.random((N, T, L, B)) < 0.5).astype(np.float32)
    cands[0, 1, 0] = 0.0  # a candidate that the single rule does not score
    return probs, labels, valid, allowed, cands


_SIZE_PROBS = (0.0, 0.5, 0.25, 0.25)


@functools.cache
def _eager_choices() -> np.ndarray:
    """The eager draw, computed once for both variants (eager op compilation is slow)."""
    return np.asarray(random_choices(jax.random.key(3), jnp.array(_SIZE_PROBS), (100, 20), 5))


RULE_MODES = [("single", "strict"), ("threshold", "strict"), ("single", "tolerant"),
              ("threshold", "tolerant"), ("threshold", "lenient")]


class DecisionsVariantsTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters(*RULE_MODES)
    def test_step_errors_match_loops(self, rule, mode):
        probs, labels, valid, allowed, cands = _decision_case(0)
        chosen = (probs > 0.5).astype(np.float32)
        f = self.variant(step_errors, static_argnames=("rule", "mode"))
        extra = {} if mode == "strict" else {"allowed": allowed, "candidates": cands}
        got = f(jnp.asarray(chosen), jnp.asarray(labels), jnp.asarray(valid), rule=rule,
                mode=mode, **extra)
        want = ref_step_errors(chosen, labels, valid, rule, mode, allowed, cands)
        chex.assert_trees_all_close(got, want)

    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters(*RULE_MODES)
    def test_trajectory_errors_match_loops(self, rule, mode):
        probs, labels, valid, allowed, cands = _decision_case(1)
        if rule == "single":  # the robot takes the one most probable behaviour
            chosen = np.eye(probs.shape[-1], dtype=np.float32)[probs.argmax(-1)]
        else:  # every behaviour above 0.5
            chosen = (probs > 0.5).astype(np.float32)
        f = self.variant(trajectory_errors, static_argnames=("rule", "mode"))
        extra = {} if mode == "strict" else {"allowed": allowed, "candidates": cands}
        got = f(jnp.asarray(probs), jnp.asarray(labels), jnp.asarray(valid), rule=rule,
                mode=mode, **extra)
        err, _ = ref_step_errors(chosen, labels, valid, rule, mode, allowed, cands)
        chex.assert_shape(got, (3,))
        np.testing.assert_allclose(got, err.sum(-1))

    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters(1, 2, 6)
    def test_align_predictions_shifts_by_dt(self, dt):
        rng = np.random.default_rng(2)
        N, rows, B = 2, 5, 2
        pred = rng.random((N, rows, B)).astype(np.float32)
        mask = np.ones((N, rows), bool)
        mask[1, 3:] = False
        want = np.zeros((N, rows - 1, B), np.float32)
        want_ok = np.zeros((N, rows - 1), bool)
        for s in range(1, rows):  # leaf row s is predicted at row s - dt
            if s - dt >= 0:
                want[:, s - 1] = pred[:, s - dt]
            want_ok[:, s - 1] = mask[:, s] & (s >= dt)
        got = self.variant(align_predictions, static_argnames=("dt",))(
            jnp.asarray(pred), jnp.asarray(mask), dt=dt)
        chex.assert_trees_all_close(got, (want, want_ok))

    @chex.variants(with_jit=True, without_jit=True)
    def test_prefix_done_is_the_set_of_earlier_leaves(self):
        leaves = np.array([[2, 0, 1, 3], [1, 3, 0, 0]])
        mask = np.array([[True] * 4, [True, True, False, False]])
        want = np.zeros((2, 4, 4), bool)
        for n in range(2):
            for t in range(4):
                for s in range(t):
                    if mask[n, s]:
                        want[n, t, leaves[n, s]] = True
        got = self.variant(prefix_done, static_argnames=("num_leaves",))(
            jnp.asarray(leaves), jnp.asarray(mask), num_leaves=4)
        chex.assert_trees_all_equal(got, want)

    @chex.variants(with_jit=True, without_jit=True)
    def test_allowed_leaves_by_hand(self):
        # (a || b) then c; leaf indices a=0, b=1, c=2; the last trajectory is padded
        task = Task("par", Sequential((Parallel((Leaf("a"), Leaf("b"))), Leaf("c"))))
        leaves = np.array([[0, 1, 2], [1, 0, 2], [1, 0, -1]])
        mask = np.array([[True] * 3, [True] * 3, [True, True, False]])
        want = np.array([
            [[1, 1, 0], [0, 1, 0], [0, 0, 1]],  # {a, b}, then b, then c
            [[1, 1, 0], [1, 0, 0], [0, 0, 1]],
            [[1, 1, 0], [1, 0, 0], [0, 0, 0]],  # padded step: nothing
        ], bool)
        got = self.variant(lambda lv, m: allowed_leaves(task, lv, m))(
            jnp.asarray(leaves), jnp.asarray(mask))
        chex.assert_trees_all_equal(got, want)

    @chex.variants(with_jit=True, without_jit=True)
    def test_label_size_distribution_counts_labelled_steps(self):
        labels = np.zeros((2, 3, 4), np.float32)
        labels[0, 0, :2] = 1  # size 2
        labels[0, 1, :] = 1  # size 4 -> clipped to max_size 3
        labels[1, 0, 3] = 1  # size 1
        labels[1, 2, :3] = 1  # size 3, but not labelled
        mask = np.array([[True, True, True], [True, True, False]])
        sizes = [2, 4, 0, 1, 0]  # labelled steps, row by row
        want = np.bincount(np.minimum(sizes, 3), minlength=4) / len(sizes)
        got = self.variant(label_size_distribution, static_argnames=("max_size",))(
            jnp.asarray(labels), jnp.asarray(mask), max_size=3)
        np.testing.assert_allclose(got, want, rtol=1e-6)

    @chex.variants(with_jit=True, without_jit=True)
    def test_random_choices_draw_sizes_then_distinct_behaviours(self):
        size_probs = jnp.array(_SIZE_PROBS)
        f = self.variant(random_choices, static_argnames=("shape", "num_behaviours"))
        got = np.asarray(f(jax.random.key(3), size_probs, shape=(100, 20), num_behaviours=5))
        chex.assert_shape(got, (100, 20, 5))
        # the same key gives the same choices eagerly and under jit (reproducibility)
        np.testing.assert_array_equal(got, _eager_choices())
        assert set(np.unique(got)) <= {0.0, 1.0}
        freq = np.bincount(got.sum(-1).astype(int).ravel(), minlength=4) / 2000
        np.testing.assert_allclose(freq, size_probs, atol=0.04)  # s.d. about 0.011
        # behaviours are exchangeable: each is taken with probability E[size] / B = 0.35
        np.testing.assert_allclose(got.mean(axis=(0, 1)), 0.35, atol=0.05)


def test_error_counts_compile_once_per_shape():
    chex.clear_trace_counter()
    f = jax.jit(chex.assert_max_traces(step_errors, n=1), static_argnames=("rule", "mode"))
    for seed in (0, 1):
        probs, labels, valid, allowed, cands = _decision_case(seed)
        f((probs > 0.5).astype(np.float32), labels, valid, rule="threshold", mode="tolerant",
          allowed=allowed, candidates=cands)
    with pytest.raises(AssertionError, match="traced > 1"):
        f(labels[:1], labels[:1], valid[:1], rule="threshold", mode="tolerant",
          allowed=allowed[:1], candidates=cands[:1])
    chex.clear_trace_counter()


@pytest.mark.parametrize(
    "call, exc, match",
    [
        (lambda: align_predictions(jnp.ones((1, 3, 2)), jnp.ones((1, 3), bool), 0),
         ValueError, "dt"),
        (lambda: jax.jit(align_predictions)(jnp.ones((1, 3, 2)), jnp.ones((1, 3), bool), 1),
         TypeError, "dt must be a static"),
        (lambda: align_predictions(jnp.ones((1, 3, 2)), jnp.ones((1, 4), bool), 1),
         ValueError, "mask"),
        (lambda: step_errors(jnp.ones((1, 2, 2)), jnp.ones((1, 2, 2)), jnp.ones((1, 2), bool),
                             "top"), ValueError, "rule"),
        (lambda: step_errors(jnp.ones((1, 2, 2)), jnp.ones((1, 2, 2)), jnp.ones((1, 2), bool),
                             "single", "loose"), ValueError, "mode"),
        (lambda: step_errors(jnp.ones((1, 2, 2)), jnp.ones((1, 2, 3)), jnp.ones((1, 2), bool),
                             "single"), ValueError, "labels"),
        (lambda: step_errors(jnp.ones((1, 2, 2)), jnp.ones((1, 2, 2)), jnp.ones((1, 2), bool),
                             "threshold", "tolerant", jnp.ones((1, 2, 3), bool),
                             jnp.ones((1, 2, 3, 3))), ValueError, "candidates"),
        (lambda: trajectory_errors(jnp.ones((1, 2, 2)), jnp.ones((1, 2, 2)),
                                   jnp.ones((1, 2), bool), "max"), ValueError, "rule"),
        (lambda: prefix_done(jnp.ones((1, 2), int), jnp.ones((1, 3), bool), 3),
         ValueError, "mask"),
        (lambda: label_size_distribution(jnp.ones((1, 2, 2)), jnp.ones((1, 2), bool), -1),
         ValueError, "max_size"),
        (lambda: random_choices(jax.random.key(0), jnp.ones((2, 2)), (1, 2), 3),
         ValueError, "size_probs"),
    ],
)
def test_bad_input_names_the_argument(call, exc, match):
    with pytest.raises(exc, match=match):
        call()


def test_align_predictions_first_row_by_hand():
    """first_row = 1: a prediction made from row 0 (before any observation) is not scored, so
    with dt = 1 leaf 1 drops out and leaf s is predicted from row s - 1 >= 1 (Eq 4.3)."""
    pred = jnp.arange(1 * 4 * 1, dtype=jnp.float32).reshape(1, 4, 1)  # rows 0..3
    mask = jnp.array([[True, True, True, False]])
    shifted, ok0 = align_predictions(pred, mask, 1)
    _, ok1 = align_predictions(pred, mask, 1, first_row=1)
    np.testing.assert_array_equal(shifted[0, :, 0], [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(ok0, [[True, True, False]])
    np.testing.assert_array_equal(ok1, [[False, True, False]])
    _, ok2 = align_predictions(jnp.zeros((1, 5, 1)), jnp.ones((1, 5), bool), 2, first_row=1)
    np.testing.assert_array_equal(ok2, [[False, False, True, True]])
    with pytest.raises(ValueError, match="first_row"):
        align_predictions(pred, mask, 1, first_row=-1)


def test_step_two_scoring_with_both_counts_by_hand():
    """Task (a || b) -> c with a: {x}, b: {y}, c: {z}; trajectory a, b, c. Predictions (rows
    0, 1, 2) for leaves 1, 2, 3: leaf 1 {x, y} (a hedge at the open choice), leaf 2 {} (b is
    then determined), leaf 3 {z}. Hand counts per leaf (tolerant, lenient): leaf 1 (1, 0):
    {x, y} against a's {x} has 1 FP, against b's {y} 1 FP, lenient forgives both; leaf 2
    (1, 1): misses y; leaf 3 (0, 0). Scored from leaf 1: 2 / 1; from leaf 2: 1 / 1."""
    task = Task("par", Sequential((Parallel((Leaf("a"), Leaf("b"))), Leaf("c"))))
    from hrcjax.tasks.preference_sets import PreferenceSet, candidate_labels, compile_preferences

    arrays = compile_preferences(
        PreferenceSet("p", ("x", "y", "z"), {"a": ("x",), "b": ("y",), "c": ("z",)}), task)
    leaves = jnp.array([[task.leaf_index("a"), task.leaf_index("b"), task.leaf_index("c")]])
    lmask = jnp.ones((1, 3), bool)
    allowed, cands = allowed_leaves(task, leaves, lmask), candidate_labels(arrays, leaves, lmask)
    labels = jnp.array([[[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]])
    rows = jnp.array([[[0.9, 0.9, 0.0], [0.1, 0.2, 0.0], [0.0, 0.0, 0.8], [0.0, 0, 0]]])
    rmask = jnp.ones((1, 4), bool)
    expect = {(0, "tolerant"): 2.0, (0, "lenient"): 1.0, (1, "tolerant"): 1.0,
              (1, "lenient"): 1.0, (0, "strict"): 2.0, (1, "strict"): 1.0}
    for (first, mode), want in expect.items():
        pred, ok = align_predictions(rows, rmask, 1, first_row=first)
        got = trajectory_errors(pred, labels, ok, "threshold", mode, allowed, cands)
        assert float(got[0]) == want, (first, mode)
