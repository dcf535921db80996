"""k-NN voting with tie-breaking by decreasing k, and precision/recall/F1 by hand; eagerly and
under jit (``chex.variants``) against plain-Python references, compiled once per shape
(``chex.assert_max_traces``)."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from absl.testing import parameterized

from hrcjax.primitives import knn, metrics
from hrcjax.primitives.knn import (
    default_k,
    dtw_knn_classify,
    knn_predict,
    knn_vote,
    neighbour_order,
)
from hrcjax.primitives.metrics import (
    classification_report,
    confusion_matrix,
    macro_average,
    precision_recall_f1,
)


def test_default_k_matches_thesis():
    assert default_k(2) == 3 and default_k(3) == 5 and default_k(1) == 1


def test_neighbour_order_breaks_distance_ties_by_index():
    d = np.array([[2.0, 1.0, 1.0, 0.5, 1.0]])
    np.testing.assert_array_equal(np.asarray(neighbour_order(d))[0], [3, 1, 2, 4, 0])


def test_three_class_tie_at_k5_falls_back_to_k4():
    # nearest five by (distance, index): 0,1 -> class 1; 2,3 -> class 2; 4 -> class 0
    d = np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 9.0]])
    labels = np.array([1, 1, 2, 2, 0, 0])
    pred, k_used = knn_predict(d, labels, n_classes=3, return_k=True)
    # k=5: 2-2-1 tie; k=4: 2-2 tie; k=3: class 1 has 2 votes
    assert int(k_used[0]) == 3 and int(pred[0]) == 1


def test_tie_resolved_only_at_k1_and_equal_distance_order():
    # k=3 three-way tie 1-1-1, k=2 tie 1-1, k=1 -> nearest. Distances all equal: the
    # nearest is the lowest train index (index 2, class 2, since 0 and 1 are far).
    d = np.array([[5.0, 5.0, 1.0, 1.0, 1.0]])
    labels = np.array([0, 0, 2, 1, 0])
    pred, k_used = knn_predict(d, labels, n_classes=3, k=3, return_k=True)
    assert int(k_used[0]) == 1 and int(pred[0]) == 2


def test_two_class_majority_and_batch():
    d = np.array(
        [
            [0.1, 0.2, 0.3, 0.4, 0.5],  # first 3: labels 0, 1, 1 -> 1
            [0.5, 0.4, 0.3, 0.2, 0.1],  # first 3 (idx 4, 3, 2): 0, 0, 1 -> 0
            [1.0, 1.0, 1.0, 1.0, 1.0],  # all equal -> idx 0, 1, 2: 0, 1, 1 -> 1
        ]
    )
    labels = np.array([0, 1, 1, 0, 0])
    pred, k_used = knn_predict(d, labels, return_k=True)  # 2 classes -> k = 3
    np.testing.assert_array_equal(np.asarray(pred), [1, 0, 1])
    np.testing.assert_array_equal(np.asarray(k_used), [3, 3, 3])


def test_even_k_two_class_tie():
    d = np.array([[0.1, 0.2, 0.3, 0.4]])
    pred, k_used = knn_predict(d, np.array([1, 0, 0, 1]), n_classes=2, k=2, return_k=True)
    assert int(k_used[0]) == 1 and int(pred[0]) == 1


def test_knn_is_jittable():
    f = jax.jit(lambda d, l: knn_predict(d, l, n_classes=3, k=5))
    d = np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 9.0]], np.float32)
    assert int(f(d, np.array([1, 1, 2, 2, 0, 0]))[0]) == 1


def test_dtw_knn_end_to_end():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, 20)
    protos = np.stack([np.sin(t), np.cos(t), np.sign(np.sin(2 * t))])
    lab = np.repeat(np.arange(3), 4)
    train = protos[lab] + 0.1 * rng.standard_normal((12, 20))
    test = protos + 0.1 * rng.standard_normal((3, 20))
    pred, dist = dtw_knn_classify(test, train, lab, radius=3)
    chex.assert_shape(dist, (3, 12))
    np.testing.assert_array_equal(np.asarray(pred), [0, 1, 2])
    pred_p, dist_p = dtw_knn_classify(test, train, lab, radius=3, prune=True)
    np.testing.assert_array_equal(np.asarray(pred_p), [0, 1, 2])
    chex.assert_shape(dist_p, (3, 5))
    np.testing.assert_allclose(dist_p, np.sort(np.asarray(dist), axis=1)[:, :5], rtol=1e-5)


def test_knn_vote_matches_knn_predict():
    rng = np.random.default_rng(1)
    d = rng.integers(0, 4, (20, 9)).astype(float)  # many equal distances
    labels = rng.integers(0, 3, 9)
    order = np.lexsort((np.broadcast_to(np.arange(9), d.shape), d), axis=1)[:, :5]
    want = knn_predict(d, labels, n_classes=3)
    got, _ = knn_vote(labels[order], 3)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


@pytest.mark.parametrize(
    "args, match",
    [
        ((np.zeros(3), np.zeros(3, int)), "shape"),
        ((np.zeros((2, 3)), np.zeros(4, int)), "shape"),
        ((np.zeros((2, 3)), np.zeros(3)), "integer"),
        ((np.zeros((2, 3)), np.array([0, 1, 5])), r"\[0, 3\)"),
    ],
)
def test_knn_bad_input(args, match):
    kw = {"n_classes": 3} if match.startswith(r"\[") else {}
    with pytest.raises(ValueError, match=match):
        knn_predict(*args, **kw)
    with pytest.raises(ValueError, match="k must"):
        knn_predict(np.zeros((1, 3)), np.array([0, 1, 0]), k=4)


def test_confusion_and_scores_by_hand():
    y_true = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2])
    y_pred = np.array([0, 1, 0, 1, 2, 2, 2, 0, 2])
    cm = np.asarray(confusion_matrix(y_true, y_pred, 3))
    np.testing.assert_array_equal(cm, [[2, 1, 0], [0, 1, 1], [1, 0, 3]])
    p, r, f = (np.asarray(v) for v in precision_recall_f1(cm))
    np.testing.assert_allclose(p, [2 / 3, 1 / 2, 3 / 4])
    np.testing.assert_allclose(r, [2 / 3, 1 / 2, 3 / 4])
    np.testing.assert_allclose(f, [2 / 3, 1 / 2, 3 / 4])
    rep = classification_report(y_true, y_pred, 3)
    np.testing.assert_allclose(rep["macro_f1"], (2 / 3 + 1 / 2 + 3 / 4) / 3, rtol=1e-6)
    np.testing.assert_array_equal(rep["support"], [3, 2, 4])
    assert rep["accuracy"] == pytest.approx(6 / 9)


def test_binary_unbalanced_by_hand():
    # TP=1, FN=2, FP=1, TN=6 for the positive class 1
    y_true = np.array([1, 1, 1, 0, 0, 0, 0, 0, 0, 0])
    y_pred = np.array([1, 0, 0, 1, 0, 0, 0, 0, 0, 0])
    p, r, f = (np.asarray(v) for v in precision_recall_f1(confusion_matrix(y_true, y_pred, 2)))
    np.testing.assert_allclose(p, [6 / 8, 1 / 2])
    np.testing.assert_allclose(r, [6 / 7, 1 / 3])
    np.testing.assert_allclose(f[1], 2 * (1 / 2) * (1 / 3) / (1 / 2 + 1 / 3))


def test_zero_division_reports_zero():
    # class 2 never occurs and is never predicted; class 1 is never predicted
    y_true = np.array([0, 0, 1])
    y_pred = np.array([0, 0, 0])
    p, r, f = (np.asarray(v) for v in precision_recall_f1(confusion_matrix(y_true, y_pred, 3)))
    np.testing.assert_allclose(p, [2 / 3, 0.0, 0.0])
    np.testing.assert_allclose(r, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(f, [0.8, 0.0, 0.0])
    assert float(macro_average(f)) == pytest.approx(0.8 / 3)
    assert np.isfinite(p).all() and np.isfinite(f).all()


def test_metrics_bad_input():
    with pytest.raises(ValueError, match="lie in"):
        confusion_matrix(np.array([0, 3]), np.array([0, 1]), 3)
    with pytest.raises(ValueError, match="shape"):
        confusion_matrix(np.array([0, 1]), np.array([0, 1, 1]), 3)
    with pytest.raises(ValueError, match="square"):
        precision_recall_f1(np.zeros((2, 3)))


# ------------------------------------------------------------------ plain-Python references


def ref_order(row):
    """Train indices by (distance, index)."""
    return sorted(range(len(row)), key=lambda j: (row[j], j))


def ref_knn(row, labels, n_classes, k):
    """Sec 3.4.3: majority of the k nearest; on a tie decrease k until no tie is present."""
    order = ref_order(row)
    for kk in range(k, 0, -1):
        votes = [0] * n_classes
        for j in order[:kk]:
            votes[labels[j]] += 1
        if votes.count(max(votes)) == 1:
            return votes.index(max(votes)), kk
    raise AssertionError("k = 1 cannot tie")


def ref_dtw_abs(a, b):
    """Unbanded DTW with |x_i - y_j| local cost, by a double loop."""
    D = np.full((len(a) + 1, len(b) + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(len(a)):
        for j in range(len(b)):
            D[i + 1, j + 1] = abs(a[i] - b[j]) + min(D[i, j + 1], D[i + 1, j], D[i, j])
    return D[-1, -1]


def ref_scores(y_true, y_pred, n):
    cm = [[sum(1 for t, p in zip(y_true, y_pred, strict=True) if t == a and p == b)
           for b in range(n)] for a in range(n)]
    prec, rec, f1 = [], [], []
    for c in range(n):
        tp, col, row = cm[c][c], sum(cm[a][c] for a in range(n)), sum(cm[c])
        p = tp / col if col else 0.0
        r = tp / row if row else 0.0
        prec.append(p)
        rec.append(r)
        f1.append(2 * p * r / (p + r) if p + r else 0.0)
    return np.array(cm), np.array(prec), np.array(rec), np.array(f1)


class KnnMetricsVariantsTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters((2, 4), (3, 5), (3, 4))
    def test_knn_predict_matches_sorted_list_knn(self, n_classes, k):
        rng = np.random.default_rng(n_classes * 10 + k)
        d = rng.integers(0, 4, (12, 9)).astype(np.float32)  # many equal distances
        labels = rng.integers(0, n_classes, 9)
        f = self.variant(knn_predict, static_argnames=("n_classes", "k", "return_k"))
        got = f(jnp.asarray(d), jnp.asarray(labels), n_classes=n_classes, k=k, return_k=True)
        want = np.array([ref_knn(row, labels, n_classes, k) for row in d]).T
        chex.assert_trees_all_equal(got, (want[0].astype(np.int32), want[1].astype(np.int32)))
        assert (want[1] < k).any()  # some ties were broken

    @chex.variants(with_jit=True, without_jit=True)
    def test_vote_and_neighbour_order(self):
        rng = np.random.default_rng(5)
        d = rng.integers(0, 3, (10, 7)).astype(np.float32)
        chex.assert_trees_all_equal(self.variant(neighbour_order)(jnp.asarray(d)),
                                    np.array([ref_order(r) for r in d], np.int32))
        nearest = rng.integers(0, 3, (10, 5))
        got = self.variant(knn_vote, static_argnames=("n_classes",))(
            jnp.asarray(nearest), n_classes=3)
        want = []
        for row in nearest:  # the labels are already nearest first: distances 0, 1, 2 ...
            want.append(ref_knn(np.arange(5.0), row, 3, 5))
        want = np.array(want, np.int32).T
        chex.assert_trees_all_equal(got, (want[0], want[1]))

    @chex.variants(with_jit=True, without_jit=True)
    def test_dtw_knn_classify(self):
        rng = np.random.default_rng(6)
        train = rng.standard_normal((6, 7))
        test = rng.standard_normal((3, 5))
        lab = np.array([0, 1, 1, 0, 1, 0])
        f = self.variant(dtw_knn_classify,
                         static_argnames=("n_classes", "k", "radius", "cost", "prune"))
        with jax.enable_x64(True):
            pred, dist = f(jnp.asarray(test), jnp.asarray(train), jnp.asarray(lab), n_classes=2,
                           k=3, cost="abs")
        want_d = np.array([[ref_dtw_abs(a, b) for b in train] for a in test])
        np.testing.assert_allclose(dist, want_d, rtol=1e-10)
        np.testing.assert_array_equal(pred, [ref_knn(r, lab, 2, 3)[0] for r in want_d])

    @chex.variants(with_jit=True, without_jit=True)
    def test_confusion_and_scores(self):
        rng = np.random.default_rng(7)
        y_true, y_pred = rng.integers(0, 4, 30), rng.integers(0, 3, 30)  # class 3 never predicted
        cm = self.variant(confusion_matrix, static_argnames=("n_classes",))(
            jnp.asarray(y_true), jnp.asarray(y_pred), n_classes=4)
        want_cm, p, r, f1 = ref_scores(list(y_true), list(y_pred), 4)
        chex.assert_trees_all_equal(cm, want_cm.astype(np.int32))
        got = self.variant(precision_recall_f1)(cm)
        chex.assert_trees_all_close(got, (p, r, f1), rtol=1e-6)
        np.testing.assert_allclose(self.variant(macro_average)(got[2]), np.mean(f1), rtol=1e-6)


def test_knn_and_confusion_compile_once_per_shape(monkeypatch):
    chex.clear_trace_counter()
    monkeypatch.setattr(knn, "knn_jit", jax.jit(chex.assert_max_traces(knn.knn_impl, n=1),
                                                static_argnames=knn.KNN_STATIC))
    monkeypatch.setattr(knn, "vote_jit", jax.jit(chex.assert_max_traces(knn.vote_impl, n=1),
                                                 static_argnames=knn.VOTE_STATIC))
    monkeypatch.setattr(metrics, "confusion_jit",
                        jax.jit(chex.assert_max_traces(metrics.confusion_impl, n=1),
                                static_argnames=metrics.CONFUSION_STATIC))
    rng = np.random.default_rng(8)
    for _ in range(2):  # new values of the same shapes
        d, lab = rng.random((4, 6)).astype(np.float32), rng.integers(0, 3, 6)
        knn_predict(d, lab, n_classes=3, k=3)
        knn_vote(rng.integers(0, 3, (4, 3)), 3)
        confusion_matrix(rng.integers(0, 3, 8), rng.integers(0, 3, 8), 3)
    with pytest.raises(AssertionError, match="traced > 1"):
        knn_predict(d, lab, n_classes=3, k=5)  # a new static k compiles again
    chex.clear_trace_counter()


def test_pruned_classify_is_host_only():
    with pytest.raises(TypeError, match="host-only"):
        jax.jit(lambda u, v, lab: dtw_knn_classify(u, v, lab, n_classes=2, k=1, radius=1,
                                                   prune=True)[0])(
            jnp.zeros((1, 4)), jnp.zeros((2, 4)), jnp.array([0, 1]))
    with pytest.raises(ValueError, match="n_classes"):
        jax.jit(lambda u, v, lab: dtw_knn_classify(u, v, lab)[0])(
            jnp.zeros((1, 4)), jnp.zeros((2, 4)), jnp.array([0, 1]))
