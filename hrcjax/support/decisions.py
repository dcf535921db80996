"""Decision rules and error counts of thesis Chapter 4 (Secs 4.1, 4.2).

The random baseline is :mod:`hrcjax.support.baseline`, the calibrated (Bayes) reference
:mod:`hrcjax.support.calibrated`.

Two rules turn predicted behaviour probabilities ``P(U_{t,j} = 1 | y_0..t-1)`` into actions:

- ``"single"`` (Sec 4.1): the robot takes the one most probable behaviour; the step is an
  error when that behaviour is not labelled 1. A step whose label set is empty is not scored
  (the robot must name a behaviour, so it could never be right there).
- ``"threshold"`` (Sec 4.2): the robot takes every behaviour with probability > 0.5; the step's
  errors are false positives plus false negatives.

Error modes:

- ``"strict"``: against the test trajectory's own labels;
- ``"tolerant"`` (parallel-tolerant, Sec 4.2): at a step whose next leaf is not determined by
  the past (more than one leaf enabled by the HTM), a prediction counts as correct for any
  enabled leaf: the step's error is the smallest over the enabled leaves, each with the labels
  it would carry there (:func:`hrcjax.tasks.preference_sets.candidate_labels`). At determined
  steps it equals strict.
- ``"lenient"`` (threshold rule only; a looser reading of Sec 4.2's "either choice the agent
  performs is correct"): at such a step a behaviour taken is a false positive only if no
  enabled leaf wants it, and one not taken is a false negative only if every enabled leaf
  wants it, so hedging at an open choice costs nothing. Reported beside the tolerant count
  because the thesis's Sec 4.2 numbers are below what any calibrated predictor reaches under
  it (:func:`hrcjax.support.calibrated.calibrated_errors`).

Alignment: observation rows are ``0..T`` (row 0 before the task); the behaviours of leaf row
``s`` (``1..T``) are predicted from the filtered posterior of row ``s - dt``. Rows ``s < dt``
are not scored, nor rows ``s < dt + first_row`` (``first_row = 1``: only predictions
conditioned on an observation, Eq 4.3's ``y_1..t``; :func:`align_predictions`).

Which count is the thesis's: Sec 4.2 says "For any parallel nodes (e.g., we can either start
the assembly with the back or with the legs), either choice the agent performs is correct".
The agent performs *one choice* (one set of behaviours) and it is correct if it is right for
*either* branch: that is ``"tolerant"`` (the smallest error over the enabled leaves).
``"lenient"`` also forgives a mixture of the branches that is right for neither, which the
sentence does not say; it is reported beside the tolerant count, not instead of it.

Shapes: ``N`` trajectories, ``T`` leaves (``T+1`` rows), ``L`` leaves of the task, ``B``
behaviours.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.tasks.htm import Task, enabled_mask, prefix_done
from hrcjax.tracing import is_concrete

__all__ = [
    "Rule",
    "Mode",
    "align_predictions",
    "decide",
    "prefix_done",
    "allowed_leaves",
    "step_errors",
    "trajectory_errors",
]

Rule = Literal["single", "threshold"]
Mode = Literal["strict", "tolerant", "lenient"]

_RULES = ("single", "threshold")
_MODES = ("strict", "tolerant", "lenient")


def _is_static_int(v: object) -> bool:
    return is_concrete(v) and not isinstance(v, bool) and isinstance(v, int | np.integer)


def _check_rule_mode(rule: str, mode: str) -> None:
    if rule not in _RULES:
        raise ValueError(f"rule must be 'single' or 'threshold', got {rule!r}")
    if mode not in _MODES:
        raise ValueError(f"mode must be 'strict', 'tolerant' or 'lenient', got {mode!r}")


def align_predictions(predicted: jax.Array, mask: jax.Array, dt: int = 1,
                      first_row: int = 0) -> tuple[jax.Array, jax.Array]:
    """Shifts row-wise predictions so row ``s`` holds the prediction made at row ``s - dt``.

    Args:
        predicted: ``(N, T+1, B)`` ``P(U_{t+dt} | y_0..t)`` at every row ``t``.
        mask: ``(N, T+1)`` valid rows.
        dt: anticipation (static Python int >= 1: it sets the shift; mark it static under
            ``jit``).
        first_row: the earliest row a scored prediction may be made from (static int >= 0).
            0 (default) scores leaf 1 from the all-zero row 0; 1 scores only predictions
            conditioned on at least one observation, as Eq 4.3 (``P(h_{t+dt} | y_1..t)``, t >= 1)
            reads: with ``dt = 1`` the first scored leaf is leaf 2.

    Returns:
        ``(N, T, B)`` predictions for leaf rows ``1..T`` and a ``(N, T)`` mask of the rows that
        are valid and have a prediction (all False when ``dt > T``).
    """
    if not _is_static_int(dt):
        raise TypeError(f"dt must be a static Python int (mark it static under jit), got {dt!r}")
    if dt < 1:
        raise ValueError(f"dt must be >= 1 to predict a later step, got {dt}")
    if not _is_static_int(first_row) or first_row < 0:
        raise ValueError(f"first_row must be a static int >= 0, got {first_row!r}")
    if predicted.ndim != 3 or mask.shape != predicted.shape[:2]:
        raise ValueError(
            f"expected predicted (N, T+1, B) and mask (N, T+1); got {predicted.shape}, "
            f"{mask.shape}"
        )
    n, rows, b = predicted.shape
    shifted = jnp.concatenate(
        [jnp.zeros((n, dt, b), predicted.dtype), predicted[:, : max(rows - dt, 0)]], axis=1
    )[:, 1:rows]
    ok = mask[:, 1:] & (jnp.arange(1, rows) >= dt + first_row)[None, :]
    return shifted, ok


def allowed_leaves(task: Task, leaves: jax.Array, mask: jax.Array) -> jax.Array:
    """Leaves the HTM allows at each step given the trajectory's past: bool ``(N, T, L)``.

    ``leaves`` and ``mask`` as in :func:`prefix_done`. ``task`` is a static structure: under
    ``jit`` close over it (or pass it as a static argument); one compilation per (task, N, T).
    """
    return enabled_mask(task, prefix_done(leaves, mask, task.num_leaves)) & mask[..., None]


def decide(probs: jax.Array, rule: Rule) -> jax.Array:
    """The behaviours a rule offers: ``(..., B)`` probabilities -> ``(..., B)`` 0/1 (probs' dtype).

    ``"single"``: the one most probable behaviour (Sec 4.1; ties: the lowest index);
    ``"threshold"``: every behaviour with probability above 0.5 (Sec 4.2). Jittable.
    """
    if rule not in _RULES:
        raise ValueError(f"rule must be one of {_RULES}, got {rule!r}")
    return _decide(probs, rule)


def _decide(probs: jax.Array, rule: Rule) -> jax.Array:
    if rule == "single":
        return jax.nn.one_hot(jnp.argmax(probs, axis=-1), probs.shape[-1], dtype=probs.dtype)
    return (probs > 0.5).astype(probs.dtype)


def _errors_against(chosen: jax.Array, labels: jax.Array, rule: Rule) -> tuple[jax.Array,
                                                                               jax.Array]:
    """(errors, scored) of chosen actions against label vectors, broadcasting over leading axes."""
    labels = labels.astype(chosen.dtype)
    if rule == "single":
        hit = (chosen * labels).sum(-1) > 0
        scored = labels.sum(-1) > 0
        return jnp.where(scored, (~hit).astype(chosen.dtype), 0.0), scored
    return jnp.abs(chosen - labels).sum(-1), jnp.ones(labels.shape[:-1], bool)


def step_errors(
    chosen: jax.Array,
    labels: jax.Array,
    valid: jax.Array,
    rule: Rule,
    mode: Mode = "strict",
    allowed: jax.Array | None = None,
    candidates: jax.Array | None = None,
) -> tuple[jax.Array, jax.Array]:
    """Errors of chosen actions at every leaf step. Jittable (``rule``, ``mode`` static).

    Args:
        chosen: ``(N, T, B)`` 0/1 actions taken at leaf rows ``1..T``.
        labels: ``(N, T, B)`` the trajectory's labels at those rows.
        valid: ``(N, T)`` rows to score.
        rule: ``"single"`` or ``"threshold"``.
        mode: ``"strict"``, ``"tolerant"`` or ``"lenient"``; the last two need ``allowed``
            ``(N, T, L)`` and ``candidates`` ``(N, T, L, B)`` (ignored in strict mode).

    Returns:
        ``errors`` ``(N, T)`` float and ``scored`` ``(N, T)`` bool.
    """
    _check_rule_mode(rule, mode)
    if chosen.ndim != 3 or labels.shape != chosen.shape or valid.shape != chosen.shape[:2]:
        raise ValueError(
            "expected chosen (N, T, B), labels (N, T, B) and valid (N, T); got "
            f"{chosen.shape}, {labels.shape}, {valid.shape}"
        )
    err, scored = _errors_against(chosen, labels, rule)
    if mode in ("tolerant", "lenient"):
        if allowed is None or candidates is None:
            raise ValueError(f"{mode} mode needs 'allowed' and 'candidates'")
        if (allowed.ndim != 3 or allowed.shape[:2] != chosen.shape[:2]
                or candidates.shape != (*allowed.shape, chosen.shape[-1])):
            raise ValueError(
                "expected allowed (N, T, L) and candidates (N, T, L, B) with chosen "
                f"{chosen.shape}; got allowed {allowed.shape}, candidates {candidates.shape}"
            )
        ambiguous = allowed.sum(-1) > 1
        if mode == "lenient":
            if rule != "threshold":
                raise ValueError("lenient mode applies to the threshold rule only")
            cands = candidates.astype(chosen.dtype)
            union = jnp.max(jnp.where(allowed[..., None], cands, 0.0), axis=-2)
            inter = jnp.min(jnp.where(allowed[..., None], cands, 1.0), axis=-2)
            loose = (chosen * (1.0 - union) + (1.0 - chosen) * inter).sum(-1)
            err = jnp.where(ambiguous, loose, err)
        else:
            cand_err, cand_scored = _errors_against(chosen[:, :, None, :], candidates, rule)
            usable = allowed & cand_scored
            best = jnp.min(jnp.where(usable, cand_err, jnp.inf), axis=-1)
            any_usable = usable.any(-1)
            err = jnp.where(ambiguous & any_usable, best, err)
            scored = jnp.where(ambiguous, any_usable | scored, scored)
    scored = scored & valid
    return jnp.where(scored, err, 0.0), scored


def trajectory_errors(
    probs: jax.Array,
    labels: jax.Array,
    valid: jax.Array,
    rule: Rule,
    mode: Mode = "strict",
    allowed: jax.Array | None = None,
    candidates: jax.Array | None = None,
) -> jax.Array:
    """Errors per trajectory ``(N,)`` of the decision ``rule`` applied to ``probs`` ``(N, T, B)``
    (arguments as in :func:`step_errors`; ``rule`` and ``mode`` static). Jittable."""
    _check_rule_mode(rule, mode)
    chosen = _decide(probs, rule)
    err, _ = step_errors(chosen, labels, valid, rule, mode, allowed, candidates)
    return err.sum(axis=-1)
