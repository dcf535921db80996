"""Preference sets compiled against a task, and the label matrices they give a trajectory.

Label matrices follow the observation layout: a trajectory of ``T`` leaves gives ``T+1`` rows;
row 0 ("before the task") is all zero and is not a labelled step; row ``t`` holds the behaviours
wanted during leaf ``t`` (thesis Secs 4.1-4.2). All label functions are jittable and vmapped
over trajectories. :func:`joint_pair_table` is the Chapter 5 counterpart (Table 5.2).
"""

from __future__ import annotations

import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrcjax.tasks.htm import Task
from hrcjax.tasks.preference_sets.builtin_sets import PreferencesLike, resolve_preferences
from hrcjax.tasks.preference_sets.sets import JointPreferenceSet, PreferenceSet

__all__ = [
    "PreferenceArrays",
    "compile_preferences",
    "label_matrix",
    "candidate_labels",
    "labels_to_names",
    "joint_pair_table",
]

class PreferenceArrays(struct.PyTreeNode):
    """A :class:`PreferenceSet` compiled against one task (a pytree of arrays).

    Shapes: ``L`` leaves, ``B`` behaviours, ``R`` rules (at least one; unused rules are inert).
    """

    base: jax.Array  # (L, B) float32: behaviours always wanted at each leaf
    rule_add: jax.Array  # (R, B) float32
    rule_at: jax.Array  # (R, L) bool
    rule_group: jax.Array  # (R, L) bool
    rule_rank: jax.Array  # (R,) int32, 1-based; 0 disables the rule
    rule_ref: jax.Array  # (R,) int32 leaf index, -1 for "the labelled leaf itself"
    no_action: jax.Array  # (B,) float32 one-hot of the no-action behaviour (all zero if none)


def compile_preferences(
    prefs: PreferencesLike, task: Task, num_rules: int | None = None
) -> PreferenceArrays:
    """Turns ``prefs`` (a :class:`PreferenceSet`, a built-in name or a preference file's
    path) into arrays over ``task``'s leaves. Unknown leaf names raise.

    ``num_rules`` pads the rule arrays to that many rules (inert padding), so that preference
    sets with different rule counts share one compiled sweep.
    """
    prefs = resolve_preferences(prefs)
    if not isinstance(prefs, PreferenceSet):
        raise TypeError(f"expected a PreferenceSet, got {type(prefs).__name__}")
    unknown = sorted(prefs.leaves_named() - set(task.leaf_names))
    if unknown:
        raise ValueError(
            f"preference set {prefs.name!r} names leaves that task {task.name!r} does not "
            f"have: {unknown}"
        )
    L, B = task.num_leaves, prefs.num_behaviours
    bi = {b: i for i, b in enumerate(prefs.behaviours)}
    base = np.zeros((L, B), np.float32)
    for leaf, labs in prefs.labels.items():
        for b in labs:
            base[task.leaf_index(leaf), bi[b]] = 1.0
    if num_rules is not None and num_rules < len(prefs.rules):
        raise ValueError(f"num_rules={num_rules} is less than the set's {len(prefs.rules)} rules")
    R = max(1, len(prefs.rules), num_rules or 0)
    add = np.zeros((R, B), np.float32)
    at = np.zeros((R, L), bool)
    group = np.zeros((R, L), bool)
    rank = np.zeros(R, np.int32)
    ref = np.full(R, -1, np.int32)
    for r, rule in enumerate(prefs.rules):
        for b in rule.add:
            add[r, bi[b]] = 1.0
        at[r, [task.leaf_index(x) for x in rule.at]] = True
        group[r, [task.leaf_index(x) for x in rule.group]] = True
        rank[r] = rule.rank
        if rule.ref is not None:
            ref[r] = task.leaf_index(rule.ref)
    no_action = np.zeros(B, np.float32)
    if prefs.no_action is not None:
        no_action[bi[prefs.no_action]] = 1.0
    return PreferenceArrays(
        base=jnp.asarray(base),
        rule_add=jnp.asarray(add),
        rule_at=jnp.asarray(at),
        rule_group=jnp.asarray(group),
        rule_rank=jnp.asarray(rank),
        rule_ref=jnp.asarray(ref),
        no_action=jnp.asarray(no_action),
    )


_NEVER = jnp.iinfo(jnp.int32).max


def _leaf_labels(arrays: PreferenceArrays, pos: jax.Array) -> jax.Array:
    """Labels each leaf would carry given every leaf's execution position.

    ``pos``: (L,) int32 position of each leaf (``_NEVER`` if it is not executed). Returns (L, B).
    """
    L = pos.shape[0]
    present = pos < _NEVER
    earlier = pos[None, :] < pos[:, None]  # earlier[l, g]: g ran before l
    # rank[r, l]: 1 + number of group members that ran before l
    group = arrays.rule_group.astype(jnp.int32)
    rank = 1 + jnp.einsum("lg,rg->rl", earlier.astype(jnp.int32), group)
    in_rank = arrays.rule_group & present[None, :] & (rank == arrays.rule_rank[:, None])  # (R, L)
    ref = jnp.clip(arrays.rule_ref, 0, L - 1)
    ref_ok = jnp.take_along_axis(in_rank, ref[:, None], axis=1)  # (R, 1)
    cond = arrays.rule_at & jnp.where(arrays.rule_ref[:, None] >= 0, ref_ok, in_rank)
    labels = arrays.base + cond.astype(jnp.float32).T @ arrays.rule_add
    labels = jnp.minimum(labels, 1.0) * (1.0 - arrays.no_action)
    empty = labels.sum(axis=-1, keepdims=True) == 0
    return jnp.where(empty, arrays.no_action, labels)


def _positions(leaves: jax.Array, valid: jax.Array, num_leaves: int) -> jax.Array:
    T = leaves.shape[0]
    target = jnp.where(valid, leaves, num_leaves)
    return jnp.full(num_leaves, _NEVER, jnp.int32).at[target].set(
        jnp.arange(T, dtype=jnp.int32), mode="drop"
    )


def _label_one(arrays: PreferenceArrays, leaves: jax.Array, valid: jax.Array) -> jax.Array:
    L = arrays.base.shape[0]
    per_leaf = _leaf_labels(arrays, _positions(leaves, valid, L))
    rows = jnp.where(valid[:, None], per_leaf[jnp.clip(leaves, 0, L - 1)], 0.0)
    return jnp.concatenate([jnp.zeros((1, rows.shape[1]), rows.dtype), rows], axis=0)


@jax.jit
def label_matrix(arrays: PreferenceArrays, leaves: jax.Array, mask: jax.Array) -> jax.Array:
    """Label matrices of a batch of trajectories.

    Args:
        arrays: :func:`compile_preferences` output for the trajectories' task.
        leaves: int ``(N, T)`` leaf indices (``-1`` padding).
        mask: bool ``(N, T)``, True on valid steps.

    Returns:
        float32 ``(N, T+1, B)`` of 0/1: row 0 and padded rows all zero, row ``t`` the
        behaviours wanted during leaf ``t``.
    """
    return jax.vmap(_label_one, in_axes=(None, 0, 0))(arrays, leaves, mask)


def _candidates_one(arrays: PreferenceArrays, leaves: jax.Array, valid: jax.Array) -> jax.Array:
    L = arrays.base.shape[0]
    T = leaves.shape[0]
    full = _positions(leaves, valid, L)

    def at_step(t):
        prior = full < t
        def for_leaf(c):
            pos = jnp.where(prior, full, jnp.where(jnp.arange(L) == c, t, _NEVER))
            return _leaf_labels(arrays, pos)[c]
        return jax.vmap(for_leaf)(jnp.arange(L))

    return jax.vmap(at_step)(jnp.arange(T, dtype=jnp.int32))


@jax.jit
def candidate_labels(arrays: PreferenceArrays, leaves: jax.Array, mask: jax.Array) -> jax.Array:
    """Labels every leaf would get if it were executed at step ``t`` after the trajectory's
    first ``t`` leaves (for the parallel-tolerant error count).

    Rules whose reference leaf has not run by step ``t`` do not fire.

    Args:
        arrays: compiled preferences; leaves: int ``(N, T)``; mask: bool ``(N, T)``.

    Returns:
        float32 ``(N, T, L, B)``: entry ``[n, t, l]`` is the label vector of leaf ``l`` at step
        ``t`` (0-based leaf step, i.e. observation row ``t+1``). Combine with
        :func:`hrcjax.tasks.htm.enabled_mask` to keep only the leaves the HTM allows there.
    """
    return jax.vmap(_candidates_one, in_axes=(None, 0, 0))(arrays, leaves, mask)


def labels_to_names(prefs: PreferencesLike, row: Any) -> list[str]:
    """The behaviour names of ``prefs`` (a set, a built-in name or a file's path) that are on
    in one label row ``(B,)``."""
    prefs = resolve_preferences(prefs)
    row = np.asarray(row)
    return [b for b, v in zip(prefs.behaviours, row, strict=True) if v > 0.5]


def joint_pair_table(prefs: JointPreferenceSet | str | os.PathLike,
                     task: Task) -> tuple[np.ndarray, np.ndarray]:
    """Chapter 5 preferences (a :class:`JointPreferenceSet`, a built-in name or a file's path)
    as arrays over ``task``'s leaves.

    Returns:
        ``pairs``: int32 ``(L, P, 2)`` (robot action index, human action index) per leaf and
        step within the leaf, ``-1`` padded; ``counts``: int32 ``(L,)`` pairs per leaf. Leaves
        with no entry get one (no action, no action) pair.
    """
    prefs = resolve_preferences(prefs)
    if not isinstance(prefs, JointPreferenceSet):
        raise TypeError(f"expected a JointPreferenceSet, got {type(prefs).__name__}")
    unknown = sorted(set(prefs.pairs) - set(task.leaf_names))
    if unknown:
        raise ValueError(
            f"joint preference set {prefs.name!r} names leaves that task {task.name!r} does "
            f"not have: {unknown}"
        )
    ri = {a: i for i, a in enumerate(prefs.robot_actions)}
    hi = {a: i for i, a in enumerate(prefs.human_actions)}
    default = ((prefs.no_action_robot, prefs.no_action_human),)
    per_leaf = [prefs.pairs.get(name, default) for name in task.leaf_names]
    P = max(len(p) for p in per_leaf)
    table = np.full((task.num_leaves, P, 2), -1, np.int32)
    counts = np.zeros(task.num_leaves, np.int32)
    for leaf, ps in enumerate(per_leaf):
        counts[leaf] = len(ps)
        for k, (r, h) in enumerate(ps):
            table[leaf, k] = (ri[r], hi[h])
    return table, counts
