"""Classification metrics of thesis Table 3.2: confusion matrix, precision, recall, F1.

Definitions per class ``c`` (the thesis's "standard way"):

* precision = TP / (TP + FP), recall = TP / (TP + FN),
  F1 = 2 * precision * recall / (precision + recall);
* **0/0 convention:** a ratio whose denominator is 0 is reported as 0 (a class never
  predicted has precision 0, a class absent from ``y_true`` has recall 0, and F1 is 0 when
  precision + recall = 0). This matches scikit-learn's ``zero_division=0``.
* macro averages are the unweighted means over all ``n_classes`` classes (including classes
  with no support, which then count as 0).

The confusion matrix has true classes as rows and predicted classes as columns. Labels are
integers in ``[0, n_classes)``; the functions are jittable with ``n_classes`` static.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.tracing import is_concrete

__all__ = [
    "confusion_matrix",
    "precision_recall_f1",
    "macro_average",
    "classification_report",
    "CONFUSION_STATIC",
    "confusion_impl",
    "confusion_jit",
]


def _check_labels(y: jax.Array, name: str, n_classes: int) -> None:
    if y.ndim != 1:
        raise ValueError(f"{name} must be 1-D; got shape {y.shape}")
    if not jnp.issubdtype(y.dtype, jnp.integer):
        raise ValueError(f"{name} must be integer labels; got dtype {y.dtype}")
    if not is_concrete(y) or y.size == 0:
        return
    a = np.asarray(y)
    if a.min() < 0 or a.max() >= n_classes:
        raise ValueError(f"{name} must lie in [0, {n_classes}); got [{a.min()}, {a.max()}]")


def confusion_impl(y_true: jax.Array, y_pred: jax.Array, n_classes: int) -> jax.Array:
    """(n_classes, n_classes) int32 counts of the (M,) labels, ``n_classes`` static, labels
    unchecked (:func:`confusion_matrix` checks them and calls the jitted :data:`confusion_jit`).
    """
    idx = y_true.astype(jnp.int32) * n_classes + y_pred.astype(jnp.int32)
    counts = jnp.zeros(n_classes * n_classes, jnp.int32).at[idx].add(1)
    return counts.reshape(n_classes, n_classes)


# built from the pure ``confusion_impl`` so that a test can rebuild it around
# ``chex.assert_max_traces`` with the same static argument
#: The static argument of :func:`confusion_impl` (that of :data:`confusion_jit`).
CONFUSION_STATIC = ("n_classes",)
#: :func:`confusion_impl`, jitted; :func:`confusion_matrix` calls it.
confusion_jit = jax.jit(confusion_impl, static_argnames=CONFUSION_STATIC)


def confusion_matrix(
    y_true: jax.Array | np.ndarray, y_pred: jax.Array | np.ndarray, n_classes: int
) -> jax.Array:
    """(n_classes, n_classes) int32 counts; ``cm[t, p]`` = items of class t predicted p.

    ``n_classes`` is static; jittable (the label range is checked on concrete labels only).
    """
    if n_classes < 1:
        raise ValueError(f"n_classes must be >= 1; got {n_classes}")
    yt, yp = jnp.asarray(y_true), jnp.asarray(y_pred)
    _check_labels(yt, "y_true", n_classes)
    _check_labels(yp, "y_pred", n_classes)
    if yt.shape != yp.shape:
        raise ValueError(f"y_true and y_pred differ in shape: {yt.shape} vs {yp.shape}")
    return confusion_jit(yt, yp, n_classes=int(n_classes))


def _safe_div(num: jax.Array, den: jax.Array) -> jax.Array:
    """num / den with 0 where den == 0 (the documented 0/0 convention)."""
    den_f = den.astype(jnp.result_type(float))
    return jnp.where(den > 0, num / jnp.where(den > 0, den_f, 1.0), 0.0)


def precision_recall_f1(cm: jax.Array | np.ndarray) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Per-class precision, recall and F1 from a confusion matrix (rows true, cols predicted).

    Returns three (n_classes,) float arrays; 0/0 is reported as 0. Jittable.
    """
    cm = jnp.asarray(cm)
    if cm.ndim != 2 or cm.shape[0] != cm.shape[1]:
        raise ValueError(f"confusion matrix must be square; got shape {cm.shape}")
    tp = jnp.diagonal(cm)
    precision = _safe_div(tp, jnp.sum(cm, axis=0))
    recall = _safe_div(tp, jnp.sum(cm, axis=1))
    f1 = _safe_div(2.0 * precision * recall, precision + recall)
    return precision, recall, f1


def macro_average(values: jax.Array) -> jax.Array:
    """Unweighted mean over classes (the last axis). Jittable."""
    return jnp.mean(jnp.asarray(values), axis=-1)


def classification_report(
    y_true: jax.Array | np.ndarray, y_pred: jax.Array | np.ndarray, n_classes: int
) -> dict[str, np.ndarray | float]:
    """Confusion matrix, per-class precision/recall/F1/support, macro averages and accuracy.

    Returns a dict of NumPy values: ``confusion`` (n, n), ``precision``, ``recall``, ``f1``,
    ``support`` (n,), ``macro_precision``, ``macro_recall``, ``macro_f1``, ``accuracy``.
    Host-only (it returns Python floats); inside ``jit`` use :func:`confusion_matrix` and
    :func:`precision_recall_f1`.
    """
    cm = confusion_matrix(y_true, y_pred, n_classes)
    p, r, f = precision_recall_f1(cm)
    total = int(jnp.sum(cm))
    return {
        "confusion": np.asarray(cm),
        "precision": np.asarray(p),
        "recall": np.asarray(r),
        "f1": np.asarray(f),
        "support": np.asarray(jnp.sum(cm, axis=1)),
        "macro_precision": float(macro_average(p)),
        "macro_recall": float(macro_average(r)),
        "macro_f1": float(macro_average(f)),
        "accuracy": float(jnp.trace(cm)) / total if total else 0.0,
    }
