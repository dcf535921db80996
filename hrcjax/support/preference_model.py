"""The personalised supportive-behaviour model of thesis Sec 4.1.3 (Eqs 4.1 and 4.4).

Given a trained task HMM, a user's preferences are a Bernoulli distribution per hidden state
and behaviour, ``P(U_j = 1 | H = k)``, estimated from a few labelled trajectories by Eq 4.1: the
smoothed posteriors ``P(H_t = k | y_1..T)`` of those trajectories weight their labels, as in an
M-step. Prediction (Eq 4.4) pushes the filtered posterior ``dt`` steps ahead with the transition
matrix (Eqs 4.2-4.3) and mixes the per-state preference probabilities.

**States with no posterior mass.** With many hidden states and few labelled trajectories, some
states receive (almost) no posterior mass in Eq 4.1, which is then 0/0. hrcjax gives such a
state the *marginal* label frequency of the labelled steps: what the user asked for on average
(``fallback="marginal"``, the default). ``fallback="zero"`` predicts no behaviour there instead.
An optional ``pseudocount`` ``a`` blends every state towards that marginal,
``(num + a * marginal) / (den + a)`` (a Beta prior; 0 is the thesis's estimator).

**Sufficient statistics.** Eq 4.1 is a ratio of two sums over labelled steps, the numerator
``num[k, j] = sum gamma_tk u_tj`` (K, B) and the denominator ``den[k] = sum gamma_tk`` (K,).
:func:`preference_statistics` computes them, they add up over recordings (the smoothed
posteriors of one recording do not depend on another), and :func:`preferences_from_statistics`
turns them into probabilities, so a model's preferences grow with every labelled recording
and equal the batch estimate on the union. There the marginal label frequency of the fallback
is ``num.sum(0) / den.sum()`` (the smoothed posteriors of a step sum to 1), equal to
:func:`fit_preferences`'s up to float rounding.

Shapes: ``N`` trajectories, ``T`` observation rows, ``K`` hidden states, ``B`` behaviours.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.hmm import core as hmm_core
from hrcjax.tracing import is_concrete

__all__ = [
    "fit_preferences",
    "predict_behaviours",
    "label_mask",
    "preference_statistics",
    "preferences_from_statistics",
    "check_pseudocount_fallback",
]

Fallback = Literal["marginal", "zero"]

_EMPTY = 1e-8  # a state's total posterior mass below this counts as "no mass"


def _check_shapes(smoothed: jax.Array, labels: jax.Array, mask: jax.Array) -> None:
    if smoothed.ndim != 3 or labels.ndim != 3 or mask.ndim != 2:
        raise ValueError(
            "expected smoothed (N, T, K), labels (N, T, B), mask (N, T); got "
            f"{smoothed.shape}, {labels.shape}, {mask.shape}"
        )
    if smoothed.shape[:2] != labels.shape[:2] or smoothed.shape[:2] != mask.shape:
        raise ValueError(
            f"smoothed {smoothed.shape}, labels {labels.shape} and mask {mask.shape} must share "
            "(N, T)"
        )


def label_mask(mask: jax.Array) -> jax.Array:
    """The labelled rows of an observation mask ``(N, T+1)``: every valid row but row 0.

    Jittable."""
    if mask.ndim != 2:
        raise ValueError(f"mask must have shape (N, T+1); got {mask.shape}")
    return mask.at[:, 0].set(False)


def fit_preferences(
    smoothed: jax.Array,
    labels: jax.Array,
    mask: jax.Array,
    *,
    pseudocount: float | jax.Array = 0.0,
    fallback: Fallback = "marginal",
) -> jax.Array:
    """Eq 4.1: ``P(U_j = 1 | H = k)`` from labelled trajectories. Jittable.

    Args:
        smoothed: ``(N, T, K)`` smoothed posteriors of the labelled trajectories.
        labels: ``(N, T, B)`` 0/1 labels.
        mask: ``(N, T)`` bool, True on labelled rows (use :func:`label_mask` to drop row 0).
        pseudocount: Beta pseudo-count towards the marginal label frequency (>= 0; may be
            traced, checked only when concrete).
        fallback: what a state with no posterior mass gets (static): ``"marginal"`` or
            ``"zero"``.

    Returns:
        ``(K, B)`` probabilities in [0, 1]. Under ``jit`` (``fallback`` static) one compilation
        per (N, T, K, B) and dtypes.
    """
    if fallback not in ("marginal", "zero"):
        raise ValueError(f"fallback must be 'marginal' or 'zero', got {fallback!r}")
    if is_concrete(pseudocount):
        pc = np.asarray(pseudocount)
        if pc.ndim != 0 or not bool(pc >= 0):
            raise ValueError(f"pseudocount must be a scalar >= 0, got {pseudocount!r}")
    _check_shapes(smoothed, labels, mask)
    m = mask.astype(smoothed.dtype)
    w = smoothed * m[..., None]
    num = jnp.einsum("ntk,ntb->kb", w, labels.astype(smoothed.dtype))
    den = w.sum(axis=(0, 1))
    marginal = (labels * m[..., None]).sum(axis=(0, 1)) / jnp.maximum(m.sum(), 1.0)
    a = jnp.asarray(pseudocount, smoothed.dtype)
    probs = (num + a * marginal) / jnp.maximum(den + a, _EMPTY)[:, None]
    default = marginal if fallback == "marginal" else jnp.zeros_like(marginal)
    probs = jnp.where((den + a)[:, None] > _EMPTY, probs, default[None, :])
    return jnp.clip(probs, 0.0, 1.0)


def predict_behaviours(
    filtered: jax.Array, transition: jax.Array, preference_probs: jax.Array, dt: int = 1
) -> jax.Array:
    """Eq 4.4: ``P(U_{t+dt, j} = 1 | y_0..t)`` for every row ``t``. Jittable.

    Args:
        filtered: ``(..., K)`` filtered posteriors ``P(H_t | y_0..t)``.
        transition: ``(K, K)`` HMM transition matrix.
        preference_probs: ``(K, B)`` from :func:`fit_preferences`.
        dt: anticipation, integer >= 0 (may be traced: one compilation serves every ``dt``).

    Returns:
        ``(..., B)`` behaviour probabilities.
    """
    K = transition.shape[-1]
    if (transition.shape != (K, K) or filtered.shape[-1:] != (K,)
            or preference_probs.shape[:1] != (K,) or preference_probs.ndim != 2):
        raise ValueError(
            "expected filtered (..., K), transition (K, K), preference_probs (K, B); got "
            f"{filtered.shape}, {transition.shape}, {preference_probs.shape}"
        )
    ahead = hmm_core.predict_states(filtered, transition.astype(filtered.dtype), dt)
    return ahead @ preference_probs.astype(filtered.dtype)


def check_pseudocount_fallback(pseudocount: float | jax.Array, fallback: str) -> None:
    """Raises ``ValueError`` unless ``fallback`` is ``"marginal"`` or ``"zero"`` and a concrete
    ``pseudocount`` is a scalar >= 0 (a traced one passes), as Eq 4.1's settings need."""
    if fallback not in ("marginal", "zero"):
        raise ValueError(f"fallback must be 'marginal' or 'zero', got {fallback!r}")
    if is_concrete(pseudocount):
        pc = np.asarray(pseudocount)
        if pc.ndim != 0 or not bool(pc >= 0):
            raise ValueError(f"pseudocount must be a scalar >= 0, got {pseudocount!r}")


def preference_statistics(
    smoothed: jax.Array, labels: jax.Array, mask: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Eq 4.1's sufficient statistics: the numerator and denominator sums. Jittable.

    Args:
        smoothed: ``(N, T, K)`` smoothed posteriors of the labelled trajectories.
        labels: ``(N, T, B)`` 0/1 labels.
        mask: ``(N, T)`` bool, True on labelled rows.

    Returns:
        ``(num (K, B), den (K,))`` with ``num[k, j] = sum_{n,t labelled} gamma_ntk u_ntj`` and
        ``den[k] = sum_{n,t labelled} gamma_ntk``, in the dtype of ``smoothed``. Statistics of
        disjoint sets of recordings add up.
    """
    _check_shapes(smoothed, labels, mask)
    w = smoothed * mask.astype(smoothed.dtype)[..., None]
    # Labels at unlabelled rows may hold anything (NaN included): zero them, not just weight them.
    u = jnp.where(mask[..., None], labels, 0).astype(smoothed.dtype)
    return jnp.einsum("ntk,ntb->kb", w, u), w.sum(axis=(0, 1))


def preferences_from_statistics(
    num: jax.Array,
    den: jax.Array,
    *,
    pseudocount: float | jax.Array = 0.0,
    fallback: Fallback = "marginal",
) -> jax.Array:
    """Eq 4.1 from its sums: ``P(U_j = 1 | H = k)`` ``(K, B)``. Jittable (``fallback`` static).

    Args:
        num: ``(..., K, B)`` numerator sums (:func:`preference_statistics`).
        den: ``(..., K)`` denominator sums.
        pseudocount: Beta pseudo-count ``a`` towards the marginal label frequency (>= 0).
        fallback: ``"marginal"`` or ``"zero"``: what a state with no posterior mass gets.

    Returns:
        ``(..., K, B)`` probabilities in [0, 1]: ``(num + a m) / (den + a)`` with the marginal
        ``m = num.sum(K) / den.sum()`` (0 with no labelled step at all); a state with
        ``den + a <= 1e-8`` gets the fallback, as in :func:`fit_preferences`.
    """
    check_pseudocount_fallback(pseudocount, fallback)
    if num.ndim < 2 or den.shape != num.shape[:-1]:
        raise ValueError(f"expected num (K, B) and den (K,); got {num.shape}, {den.shape}")
    total = den.sum(-1, keepdims=True)
    marginal = num.sum(-2) / jnp.where(total > 0, total, 1.0)
    a = jnp.asarray(pseudocount, num.dtype)
    probs = (num + a * marginal[..., None, :]) / jnp.maximum(den + a, _EMPTY)[..., None]
    default = marginal if fallback == "marginal" else jnp.zeros_like(marginal)
    probs = jnp.where((den + a)[..., None] > _EMPTY, probs, default[..., None, :])
    return jnp.clip(probs, 0.0, 1.0)
