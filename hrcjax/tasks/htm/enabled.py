"""Which leaves may come next: the enabled-leaf masks of an HTM (thesis Secs 4.1-4.2).

:func:`enabled_mask` is jittable and vmappable over any batch of completed-leaf sets;
:func:`prefix_done` turns recorded trajectories into those sets, step by step;
:func:`enabled_leaves` is the by-name form for one set.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.tasks.htm.nodes import Leaf, Node, Parallel, Sequential, Task

__all__ = ["enabled_mask", "enabled_leaves", "prefix_done"]

def _enabled(node: Node, done: jax.Array, index: Mapping[str, int]):
    """Returns (enabled (..., L), finished (...), started (...)) for ``node``."""
    if isinstance(node, Leaf):
        i = index[node.name]
        d = done[..., i]
        enabled = jnp.zeros_like(done).at[..., i].set(~d)
        return enabled, d, d
    parts = [_enabled(c, done, index) for c in node.children]
    en = [p[0] for p in parts]
    fin = [p[1] for p in parts]
    st = [p[2] for p in parts]
    started = functools.reduce(jnp.logical_or, st)
    if isinstance(node, Sequential):
        # The first unfinished child is the one that may proceed.
        enabled = jnp.zeros_like(done)
        all_before = jnp.ones_like(fin[0])
        for e, f in zip(en, fin, strict=True):
            enabled = enabled | (e & (all_before & ~f)[..., None])
            all_before = all_before & f
        return enabled, all_before, started
    active = [s & ~f for s, f in zip(st, fin, strict=True)]
    any_active = functools.reduce(jnp.logical_or, active)
    if isinstance(node, Parallel):
        # A started, unfinished child must finish first (no interleaving); otherwise any
        # unfinished child may start.
        finished = functools.reduce(jnp.logical_and, fin)
        enabled = jnp.zeros_like(done)
        for e, a, f in zip(en, active, fin, strict=True):
            allowed = jnp.where(any_active, a, ~f)
            enabled = enabled | (e & allowed[..., None])
        return enabled, finished, started
    # Alternative: once a child has started it is the only one; otherwise any child with p > 0.
    finished = functools.reduce(jnp.logical_or, fin)
    enabled = jnp.zeros_like(done)
    for e, s, p in zip(en, st, node.probabilities, strict=True):
        allowed = jnp.where(started, s, p > 0)
        enabled = enabled | (e & allowed[..., None])
    return enabled, finished, started


@functools.partial(jax.jit, static_argnames=("task",))
def _enabled_jit(task: Task, done: jax.Array) -> jax.Array:
    index = {name: i for i, name in enumerate(task.leaf_names)}
    enabled, finished, _ = _enabled(task.root, done, index)
    return enabled & ~finished[..., None]


def enabled_mask(task: Task, done: jax.Array) -> jax.Array:
    """Which leaves may come next, given which are completed. Jittable and vmappable.

    Args:
        task: the task (static).
        done: bool ``(..., L)``; ``done[..., i]`` is True when leaf ``i`` is completed. It must
            be the leaf set of a valid prefix of some trajectory.

    Returns:
        bool ``(..., L)``: the leaves that may be executed next (all False once the task is
        finished).
    """
    done = jnp.asarray(done, dtype=bool)
    if done.shape[-1:] != (task.num_leaves,):
        raise ValueError(
            f"done must have shape (..., {task.num_leaves}) for task {task.name!r}, "
            f"got {done.shape}"
        )
    return _enabled_jit(task, done)


def enabled_leaves(task: Task, completed: Iterable[str | int]) -> frozenset[str]:
    """Names of the leaves that may come next after the leaves in ``completed``.

    ``completed`` holds leaf names or indices (in any order: for an HTM without interleaving,
    the set of completed leaves fixes which subtasks are under way).
    """
    done = np.zeros(task.num_leaves, dtype=bool)
    for c in completed:
        done[task.leaf_index(c) if isinstance(c, str) else int(c)] = True
    mask = np.asarray(enabled_mask(task, done))
    return frozenset(name for name, m in zip(task.leaf_names, mask, strict=True) if m)


def prefix_done(leaves: jax.Array, mask: jax.Array, num_leaves: int) -> jax.Array:
    """``done[n, t, l]``: leaf ``l`` is among the first ``t`` leaves of trajectory ``n``.

    Args: leaves int ``(N, T)``, mask bool ``(N, T)``, num_leaves ``L`` (static).
    Returns: bool ``(N, T, L)``. Jittable.
    """
    if leaves.ndim != 2 or mask.shape != leaves.shape:
        raise ValueError(
            f"expected leaves (N, T) and mask (N, T); got {leaves.shape}, {mask.shape}"
        )
    onehot = jax.nn.one_hot(jnp.where(mask, leaves, -1), num_leaves, dtype=jnp.int32)
    before = jnp.cumsum(onehot, axis=1) - onehot  # exclusive prefix sum
    return before > 0
