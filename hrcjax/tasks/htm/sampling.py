"""A jittable sampler of HTM trajectories that needs no enumeration.

Every parallel node draws a uniform random order of its children, every alternative node one
child by its probability (thesis Sec 4.1's simulated users; the Chapter 5 learners draw one
trajectory per episode through :func:`sample_leaves`). All uniforms of a trajectory come from
one draw of :func:`num_draws` values, so the compiled sampler stays small.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.tasks.htm.nodes import (
    Alternative,
    Leaf,
    Node,
    Parallel,
    Task,
    _as_task,
    _max_len,
    _min_len,
)

__all__ = ["num_draws", "sample_leaves", "sample_trajectories"]

def _place(
    seqs: Sequence[jax.Array], lens: Sequence[jax.Array], offsets: Sequence[jax.Array], size: int
) -> jax.Array:
    """Writes each padded child sequence at its offset in an array of ``size`` (-1 padded)."""
    if size * sum(int(s.shape[0]) for s in seqs) <= _PLACE_COMPARE_MAX:
        # Entry p is the child entry k with off + k == p (k < n; the children's spans are
        # disjoint), found by comparisons: one fused kernel instead of a scatter per child.
        p = jnp.arange(size)[:, None]
        out = jnp.zeros((size,), jnp.int32)
        for seq, n, off in zip(seqs, lens, offsets, strict=True):
            k = jnp.arange(seq.shape[0])[None, :]
            hit = (p == off + k) & (k < n)
            out = out + jnp.sum(jnp.where(hit, seq[None, :] + 1, 0), axis=1, dtype=jnp.int32)
        return out - 1
    out = jnp.full((size,), -1, dtype=jnp.int32)
    for seq, n, off in zip(seqs, lens, offsets, strict=True):
        pos = jnp.arange(seq.shape[0])
        target = jnp.where(pos < n, off + pos, size)  # out-of-range targets are dropped
        out = out.at[target].set(seq, mode="drop")
    return out


def num_draws(node: Node) -> int:
    """Uniform draws the sampler needs for one trajectory of ``node``: one per child of every
    parallel / alternative node (``max(1, num_draws(task.root))`` is the row length that
    :func:`sample_leaves` takes)."""
    if isinstance(node, Leaf):
        return 0
    own = len(node.children) if isinstance(node, Parallel | Alternative) else 0
    return own + sum(num_draws(c) for c in node.children)


_PLACE_COMPARE_MAX = 1024  # size x child entries up to which _place compares instead of scattering
_COMPARE_MAX = 16  # parallel nodes up to this many children order by comparisons, not a sort


def _stable_order(d: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(argsort(d), rank)`` of a vector ``d (n,)``, stable (ties by index, as ``jnp.argsort``).

    Up to ``_COMPARE_MAX`` entries from ``n x n`` comparisons: XLA's CPU sort of many tiny rows
    costs about 1 us per row and more compile time (the Chapter 5 learners draw a trajectory per
    episode); longer vectors by ``jnp.argsort``.
    """
    n = d.shape[0]
    if n > _COMPARE_MAX:
        order = jnp.argsort(d)
        return order, jnp.argsort(order)
    i = jnp.arange(n)
    before = (d[None, :] < d[:, None]) | ((d[None, :] == d[:, None]) & (i[None, :] < i[:, None]))
    rank = jnp.sum(before, axis=1, dtype=jnp.int32)  # rank[i]: position of entry i
    order = jnp.sum(jnp.where(rank[None, :] == i[:, None], i[None, :], 0), axis=1,
                    dtype=jnp.int32)
    return order, rank


def _sample_node(
    u: jax.Array, offset: list[int], node: Node, index: Mapping[str, int]
) -> tuple[jax.Array, jax.Array]:
    """Returns (leaf indices padded to the node's max length, number of valid entries).

    ``u`` holds all the uniform draws of one trajectory; ``offset`` is a static cursor into it.
    One threefry call per trajectory keeps the compiled sampler small.
    """
    if isinstance(node, Leaf):
        return jnp.array([index[node.name]], dtype=jnp.int32), jnp.int32(1)
    n = len(node.children)
    draws = None
    if isinstance(node, Parallel | Alternative):
        draws = u[offset[0] : offset[0] + n]
        offset[0] += n
    parts = [_sample_node(u, offset, c, index) for c in node.children]
    seqs = [p[0] for p in parts]
    lens = jnp.stack([p[1] for p in parts])
    size = _max_len(node)
    if isinstance(node, Alternative):
        edges = jnp.asarray(np.cumsum(node.probabilities)[:-1], dtype=draws.dtype)
        choice = jnp.sum(draws[0] >= edges)  # child i with probability p_i
        padded = jnp.stack([jnp.pad(s, (0, size - s.shape[0]), constant_values=-1) for s in seqs])
        return padded[choice], lens[choice]
    if isinstance(node, Parallel):
        # A uniform random order: the order of uniform draws (ties: by child index).
        order, rank = _stable_order(draws)  # rank[i]: position of child i
        fixed = {(_min_len(c), _max_len(c)) for c in node.children}
        if len(fixed) == 1 and next(iter(fixed))[0] == next(iter(fixed))[1]:
            # Children of one fixed length: the trajectory is a gather of the stacked blocks.
            return jnp.stack(seqs)[order].reshape(-1), lens.sum()
        before = rank[None, :] < rank[:, None]  # before[i, j]: child j runs before child i
        offsets = (before * lens[None, :]).sum(axis=1)
    else:
        offsets = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(lens)[:-1]])
    return _place(seqs, list(lens), list(offsets), size), lens.sum()


def sample_leaves(draws: jax.Array, task: Task) -> jax.Array:
    """The leaf sequence ``(T_max,)`` (-1 padded) of one trajectory, from its uniform draws
    ``draws (max(1, num_draws(task.root)),)``: what :func:`sample_trajectories` makes of each
    row of its draws, for callers that draw the uniforms themselves (the Chapter 5 learners)."""
    index = {name: i for i, name in enumerate(task.leaf_names)}
    return _sample_node(draws, [0], task.root, index)[0]


@functools.partial(jax.jit, static_argnames=("task", "n"))
def _sample_jit(key: jax.Array, task: Task, n: int) -> tuple[jax.Array, jax.Array]:
    index = {name: i for i, name in enumerate(task.leaf_names)}
    u = jax.random.uniform(key, (n, max(1, num_draws(task.root))))
    seqs, lens = jax.vmap(lambda row: _sample_node(row, [0], task.root, index))(u)
    mask = jnp.arange(task.max_length)[None, :] < lens[:, None]
    return seqs, mask


def sample_trajectories(key: jax.Array, task: Task | Node, n: int) -> tuple[jax.Array, jax.Array]:
    """Samples ``n`` trajectories without enumerating them.

    At every parallel node the order of the children is a uniform random permutation; at every
    alternative node one child is drawn by its probability. Without alternative nodes every
    trajectory is equally likely.

    Args:
        key: a ``jax.random`` key.
        task: the task; static (hashable), so one compilation per task and ``n``.
        n: number of trajectories; static.

    Returns:
        ``leaves``: int32 ``(n, T_max)`` leaf indices, ``-1`` after the end of a trajectory;
        ``mask``: bool ``(n, T_max)``, True on the valid (leading) entries.
        ``T_max = task.max_length``; every mask row is all True when the task has no
        alternative nodes.
    """
    if not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    return _sample_jit(key, _as_task(task), int(n))
