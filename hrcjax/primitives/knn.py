"""k-nearest-neighbour classification on a precomputed distance matrix (thesis Sec 3.4.3).

The thesis classifies time-series windows with k-NN and DTW, ``k = 3`` for the 2-class and
``k = 5`` for the 3-class tasks, and on a tie "decreases k until no tie is present". This
module implements exactly that, jittable and vmapped over test items:

* **Neighbour order.** Train items are ranked by ``(distance, train index)``: a stable sort
  of each distance row, so equal distances are resolved by the lower train index and the
  result never depends on sort internals. NaN distances rank last.
* **Vote.** Among the first ``k`` neighbours each class gets one vote per neighbour. If two
  or more classes share the highest count, the vote is repeated with ``k - 1``, ``k - 2``,
  ... neighbours; ``k = 1`` can never tie, so the loop always ends.
* **Default k.** ``default_k(n_classes) = 2 * n_classes - 1``: 3 for 2 classes and 5 for 3
  classes (the thesis values), 1 for one class, continuing the pattern for more classes.
  Any ``k`` can be passed instead.

Labels are integers in ``[0, n_classes)``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.primitives.dtw import Cost, dtw_distance_matrix, dtw_nearest_neighbours
from hrcjax.tracing import is_concrete

__all__ = [
    "default_k",
    "neighbour_order",
    "knn_predict",
    "knn_vote",
    "dtw_knn_classify",
    "KNN_STATIC",
    "VOTE_STATIC",
    "knn_impl",
    "knn_jit",
    "vote_impl",
    "vote_jit",
]


def default_k(n_classes: int) -> int:
    """Thesis k: 3 for 2 classes, 5 for 3 classes; ``2 * n_classes - 1`` in general."""
    if n_classes < 1:
        raise ValueError(f"n_classes must be >= 1; got {n_classes}")
    return 2 * int(n_classes) - 1


def neighbour_order(distances: jax.Array) -> jax.Array:
    """Train indices sorted by (distance, index) for each row of ``distances`` (M, N).

    Jittable (a stable argsort; NaN ranks last)."""
    return jnp.argsort(distances, axis=-1, stable=True)


def _vote_sorted(nearest_labels: jax.Array, n_classes: int):
    """Prediction and k used from the labels of the k nearest, nearest first (k,)."""
    k = nearest_labels.shape[0]
    onehot = jax.nn.one_hot(nearest_labels, n_classes, dtype=jnp.int32)  # (k, n_classes)
    counts = jnp.cumsum(onehot, axis=0)  # counts[kk - 1] = votes among the first kk
    top = jnp.max(counts, axis=1, keepdims=True)
    tied = jnp.sum(counts == top, axis=1) > 1  # (k,)
    kk = jnp.arange(1, k + 1)
    k_used = jnp.max(jnp.where(tied, 0, kk))  # largest untied k (k = 1 never ties)
    pred = jnp.argmax(counts[k_used - 1])
    return pred.astype(jnp.int32), k_used.astype(jnp.int32)


def _vote_one(row: jax.Array, labels: jax.Array, n_classes: int, k: int):
    """Prediction and k actually used for one distance row (N,)."""
    nearest = jnp.argsort(row, stable=True)[:k]
    return _vote_sorted(labels[nearest], n_classes)


def knn_impl(distances: jax.Array, labels: jax.Array, n_classes: int, k: int):
    """Predictions and k used (M,) int32 of each distance row (M, N) with train ``labels``
    (N,) int32; ``n_classes`` and ``k`` static, inputs unchecked (:func:`knn_predict` checks
    them and calls the jitted :data:`knn_jit`)."""
    return jax.vmap(_vote_one, in_axes=(0, None, None, None))(distances, labels, n_classes, k)


def vote_impl(nearest_labels: jax.Array, n_classes: int):
    """Predictions and k used (M,) int32 from the labels (M, k) int32 of each test item's k
    nearest; ``n_classes`` static, inputs unchecked (:func:`knn_vote` checks them and calls
    the jitted :data:`vote_jit`)."""
    return jax.vmap(_vote_sorted, in_axes=(0, None))(nearest_labels, n_classes)


# Jitted kernels built from the pure ``*_impl`` functions, so that a test can rebuild one
# around ``chex.assert_max_traces`` with the same static arguments.
#: The static arguments of :func:`knn_impl` (those of :data:`knn_jit`).
KNN_STATIC = ("n_classes", "k")
#: The static arguments of :func:`vote_impl` (those of :data:`vote_jit`).
VOTE_STATIC = ("n_classes",)
#: :func:`knn_impl`, jitted; :func:`knn_predict` calls it.
knn_jit = jax.jit(knn_impl, static_argnames=KNN_STATIC)
#: :func:`vote_impl`, jitted; :func:`knn_vote` calls it.
vote_jit = jax.jit(vote_impl, static_argnames=VOTE_STATIC)


def knn_vote(nearest_labels: jax.Array | np.ndarray, n_classes: int) -> tuple[jax.Array, jax.Array]:
    """Vote with tie-breaking by decreasing k on the labels of each test item's k nearest
    train items, nearest first: (M, k) int -> (predictions (M,), k used (M,)).

    ``n_classes`` is static; jittable, one compilation per (M, k, n_classes).
    """
    lab = jnp.asarray(nearest_labels)
    if lab.ndim != 2 or lab.shape[1] < 1:
        raise ValueError(f"nearest_labels must have shape (M, k >= 1); got {lab.shape}")
    return vote_jit(lab.astype(jnp.int32), n_classes=int(n_classes))


def knn_predict(
    distances: jax.Array | np.ndarray,
    train_labels: jax.Array | np.ndarray,
    *,
    n_classes: int | None = None,
    k: int | None = None,
    return_k: bool = False,
) -> jax.Array | tuple[jax.Array, jax.Array]:
    """k-NN labels of the test items from their distances to the train items.

    Args:
      distances: (M, N) test x train distances (e.g.
        :func:`hrcjax.primitives.dtw.dtw_distance_matrix`).
      train_labels: (N,) integer labels in ``[0, n_classes)``.
      n_classes: number of classes (static); default ``max(train_labels) + 1``.
      k: neighbours (static, 1 <= k <= N); default :func:`default_k` of ``n_classes``,
        clipped to N.
      return_k: also return the (M,) k actually used after tie-breaking.

    Returns:
      (M,) int32 predicted labels (and the k used when ``return_k``).

    Jittable with ``n_classes``, ``k`` and ``return_k`` static; under ``jit`` ``n_classes`` must
    be given (it cannot be read from traced labels) and the label range is checked only on
    concrete labels. One compilation per (M, N, n_classes, k).
    """
    dist = jnp.asarray(distances)
    labels = jnp.asarray(train_labels)
    if dist.ndim != 2:
        raise ValueError(f"distances must have shape (M, N); got {dist.shape}")
    if labels.ndim != 1 or labels.shape[0] != dist.shape[1]:
        raise ValueError(
            f"train_labels must have shape (N,) with N={dist.shape[1]}; got {labels.shape}"
        )
    if dist.shape[1] == 0:
        raise ValueError("need at least one train item")
    if not jnp.issubdtype(labels.dtype, jnp.integer):
        raise ValueError(f"train_labels must be integers; got dtype {labels.dtype}")
    traced = not is_concrete(labels)
    if n_classes is None:
        if traced:
            raise ValueError("n_classes is required when train_labels are traced (inside jit)")
        n_classes = int(np.max(np.asarray(labels))) + 1
    if not traced:
        lab = np.asarray(labels)
        if lab.min() < 0 or lab.max() >= n_classes:
            raise ValueError(
                f"train_labels must lie in [0, {n_classes}); got [{lab.min()}, {lab.max()}]"
            )
    if k is None:
        k = min(default_k(n_classes), dist.shape[1])
    if not 1 <= k <= dist.shape[1]:
        raise ValueError(f"k must be in [1, N={dist.shape[1]}]; got {k}")
    pred, k_used = knn_jit(dist, labels.astype(jnp.int32), n_classes=int(n_classes), k=int(k))
    return (pred, k_used) if return_k else pred


def dtw_knn_classify(
    x_test: jax.Array | np.ndarray,
    x_train: jax.Array | np.ndarray,
    train_labels: jax.Array | np.ndarray,
    *,
    n_classes: int | None = None,
    k: int | None = None,
    radius: int | None = None,
    cost: Cost = "squared",
    prune: bool = False,
) -> tuple[jax.Array, jax.Array | np.ndarray]:
    """DTW k-NN: shapes as :func:`hrcjax.primitives.dtw.dtw_distance_matrix`.

    With ``prune=False`` returns ``(labels (M,), distances (M, N))``. With ``prune=True``
    (needs an integer ``radius`` and equal lengths to prune) the k nearest are found exactly
    with LB_Keogh pruning (:func:`hrcjax.primitives.dtw.dtw_nearest_neighbours`) and the second
    value is the (M, k) distances of those neighbours (NumPy). Both give the same labels.

    ``n_classes``, ``k``, ``radius``, ``cost`` and ``prune`` are static. With ``prune=False`` it
    is jittable (under ``jit`` ``n_classes`` must be given); ``prune=True`` is host-only (a
    host-side search loop) and needs concrete inputs.
    """
    lab = jnp.asarray(train_labels)
    if lab.ndim != 1 or not jnp.issubdtype(lab.dtype, jnp.integer):
        raise ValueError(f"train_labels must be 1-D integers; got {lab.shape} {lab.dtype}")
    traced = not is_concrete(lab)
    if n_classes is None:
        if traced:
            raise ValueError("n_classes is required when train_labels are traced (inside jit)")
        n_classes = int(np.max(np.asarray(lab))) + 1
    if not prune:
        dist = dtw_distance_matrix(x_test, x_train, radius=radius, cost=cost)
        return knn_predict(dist, lab, n_classes=n_classes, k=k), dist
    if traced:
        raise TypeError("dtw_knn_classify(prune=True) is host-only and needs concrete "
                        "train_labels; got a traced value (use prune=False inside jit)")
    lab = np.asarray(lab)
    if k is None:
        k = min(default_k(n_classes), lab.shape[0])
    idx, dist, _ = dtw_nearest_neighbours(x_test, x_train, k=k, radius=radius, cost=cost)
    pred, _ = knn_vote(lab[idx], n_classes)
    return pred, dist
