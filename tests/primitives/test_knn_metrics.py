"""k-NN voting with tie-breaking by decreasing k, and precision/recall/F1 by hand."""

from __future__ import annotations

import jax
import numpy as np
import pytest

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
    assert dist.shape == (3, 12)
    np.testing.assert_array_equal(np.asarray(pred), [0, 1, 2])
    pred_p, dist_p = dtw_knn_classify(test, train, lab, radius=3, prune=True)
    np.testing.assert_array_equal(np.asarray(pred_p), [0, 1, 2])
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
