"""The calibrated (Bayes) reference of thesis Chapter 4: exact next-step behaviour probabilities
of a small task, found by enumerating its trajectories, and the errors a perfectly calibrated
predictor makes under the Sec 4.1 / 4.2 decision rules (the floor beside the Ch 4 figures).

Host-only: both functions enumerate the task's trajectories in NumPy (build-time reference
values), so they are not meant for ``jax.jit``; the error counts they call are the jittable
:func:`hrcjax.support.decisions.trajectory_errors`.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.support.decisions import Mode, Rule, allowed_leaves, trajectory_errors
from hrcjax.tasks.htm import Task, enumerate_trajectories, next_leaf_probabilities
from hrcjax.tasks.preference_sets import PreferenceArrays, candidate_labels, label_matrix

__all__ = ["calibrated_errors", "exact_next_step_probabilities"]

# One compiled program per shape instead of some forty eager operations (each its own small
# XLA compilation on a first call: about 0.4 s per reference on 2 CPU cores).
_trajectory_errors = jax.jit(trajectory_errors, static_argnums=(3, 4))


@functools.lru_cache(maxsize=16)
def _enumerated(task: Task, limit: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(leaves, mask, weights)`` of every trajectory of ``task`` (read-only; a task's
    enumeration is shared by all its preference sets and decision rules)."""
    trajs = enumerate_trajectories(task, limit=limit)
    T = max(len(t) for t in trajs)
    leaves = np.full((len(trajs), T), -1, np.int32)
    for n, tr in enumerate(trajs):
        leaves[n, : len(tr)] = tr
    mask = leaves >= 0
    weights = np.ones(len(trajs))
    for n, tr in enumerate(trajs):
        for t, leaf in enumerate(tr):
            weights[n] *= next_leaf_probabilities(task, tr[:t])[task.leaf_names[leaf]]
    for a in (leaves, mask, weights):
        a.flags.writeable = False
    return leaves, mask, weights


def exact_next_step_probabilities(
    task: Task, arrays: PreferenceArrays, limit: int = 20_000
) -> tuple[np.ndarray, ...]:
    """Every trajectory of a small task with its sampler probability, labels and the exact
    (Bayes) one-step-ahead behaviour probabilities given the past leaves.

    The probability of behaviour ``j`` at leaf step ``t`` is the probability-weighted share of
    the trajectories with the same first ``t`` leaves that want ``j`` at step ``t``: what a
    predictor that knows the HTM, the preference set and the past leaves exactly would say.
    Build-time numpy (enumerates the trajectories; refuses tasks with more than ``limit``).

    Args:
        task: the HTM. arrays: :func:`hrcjax.tasks.preference_sets.compile_preferences` for
        ``task``.

    Returns:
        ``(leaves (N, T) int32 with -1 padding, mask (N, T) bool, weights (N,), labels
        (N, T, B), probs (N, T, B))``.
    """
    leaves, mask, weights = _enumerated(task, limit)
    T = leaves.shape[1]
    labels = np.asarray(label_matrix(arrays, jnp.asarray(leaves), jnp.asarray(mask)))[:, 1:]
    probs = np.zeros_like(labels)
    for t in range(T):
        groups: dict[tuple[int, ...], list[int]] = {}
        for n in np.flatnonzero(mask[:, t]):
            groups.setdefault(tuple(leaves[n, :t]), []).append(int(n))
        for idx in groups.values():
            w = weights[idx] / weights[idx].sum()
            probs[idx, t] = (w[:, None] * labels[idx, t]).sum(0)
    return leaves.copy(), mask.copy(), weights.copy(), labels, probs


def calibrated_errors(task: Task, arrays: PreferenceArrays, rule: Rule,
                      mode: Mode = "strict", first_step: int = 1) -> dict[str, float]:
    """Expected errors per trajectory of the exact one-step-ahead probabilities
    (:func:`exact_next_step_probabilities`) under ``rule`` and ``mode``: the score of a
    perfectly calibrated predictor that knows the past leaves. Under ``"threshold"`` it is the
    best any predictor can do in strict mode, but not in tolerant mode, where committing to
    one branch of an open parallel choice can beat hedging below 0.5: at an open choice
    between two equally likely branches the exact probabilities of branch-specific behaviours
    are exactly 0.5, so the threshold rule takes neither branch and pays for it, whereas a
    fitted model's probabilities are never exactly 0.5 and commit to one.

    ``first_step``: the first leaf step scored (1: all; 2: from leaf 2, the thesis's first
    prediction conditioned on an observation, Eq 4.3).

    Returns ``{"mean", "sd"}`` over the trajectories, weighted by their probabilities.
    """
    leaves, mask, w, labels, probs = exact_next_step_probabilities(task, arrays)
    if first_step < 1:
        raise ValueError(f"first_step must be >= 1, got {first_step}")
    allowed = cands = None
    if mode != "strict":
        allowed = allowed_leaves(task, jnp.asarray(leaves), jnp.asarray(mask))
        cands = candidate_labels(arrays, jnp.asarray(leaves), jnp.asarray(mask))
    scored = mask & (np.arange(mask.shape[1]) >= first_step - 1)[None, :]
    e = np.asarray(_trajectory_errors(jnp.asarray(probs), jnp.asarray(labels),
                                      jnp.asarray(scored), rule, mode, allowed, cands),
                   np.float64)
    w = w / w.sum()
    mean = float((w * e).sum())
    return {"mean": mean, "sd": float(np.sqrt((w * (e - mean) ** 2).sum()))}
