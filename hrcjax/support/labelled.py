"""Choosing which training trajectories the user labels (thesis Sec 4.2, "Training the
personalized supportive behavior model").

The thesis labels "a decided-upon set of trajectories ... chosen to cover different
trajectories from our HTM ... although the results are similar when picking these trajectories
at random". :func:`select_labelled` offers both: ``"random"`` (a uniform draw without
replacement) and ``"cover"``, a label-free greedy cover: each pick adds the training trajectory
that contains the most (observation, previous observation) contexts
(:func:`hrcjax.hmm.bernoulli.observation_contexts`) not yet in the chosen set. It reads
observations only, never labels, so it is available before anyone labels anything.

Shapes: ``N`` training trajectories, ``T`` rows, ``D`` features.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
from jax import lax

from hrcjax.hmm import checks
from hrcjax.hmm.bernoulli.starts import contexts_impl

__all__ = ["Strategy", "select_labelled", "select_indices", "context_coverage"]

Strategy = Literal["random", "cover"]


def context_coverage(obs: jax.Array, mask: jax.Array, history: int = 1) -> jax.Array:
    """``(N, N*T)`` bool: trajectory ``n`` contains context ``g`` (columns beyond the number of
    contexts are False). Jittable; ``obs`` (N, T, D) binary, ``mask`` (N, T) bool, ``history``
    static (:func:`hrcjax.hmm.bernoulli.observation_contexts`)."""
    n, t, _ = obs.shape
    gid, _, _ = contexts_impl(obs, mask, history)
    rows = jnp.broadcast_to(jnp.arange(n)[:, None], gid.shape)
    cov = jnp.zeros((n, n * t + 1), bool).at[rows, jnp.where(gid >= 0, gid, n * t)].set(True)
    return cov[:, : n * t]


def select_indices(key: jax.Array, obs: jax.Array, mask: jax.Array, num: int,
                   strategy: str, history: int = 1) -> jax.Array:
    """:func:`select_labelled`'s pure kernel, without its checks: ``(num,)`` indices of the
    trajectories chosen from ``obs`` (N, T, D) 0/1 and ``mask`` (N, T) bool. ``num``,
    ``strategy`` and ``history`` are static under ``jax.jit``."""
    n = obs.shape[0]
    if strategy == "random":
        return jax.random.permutation(key, n)[:num]
    cov = context_coverage(obs, mask, history)
    # Ties between equally good trajectories are broken at random (a fixed draw per call).
    tie = jax.random.uniform(key, (n,), minval=0.0, maxval=0.5)

    def pick(state, _):
        covered, taken = state
        gain = (cov & ~covered[None, :]).sum(-1).astype(jnp.float32) + tie
        gain = jnp.where(taken, -1.0, gain)
        i = jnp.argmax(gain)
        return (covered | cov[i], taken.at[i].set(True)), i.astype(jnp.int32)

    init = (jnp.zeros(cov.shape[1], bool), jnp.zeros(n, bool))
    _, idx = lax.scan(pick, init, None, length=num)
    return idx


_select_jit = jax.jit(select_indices, static_argnames=("num", "strategy", "history"))


def select_labelled(key: jax.Array, obs: jax.Array, mask: jax.Array | None, n: int,
                    strategy: Strategy = "random", history: int = 1) -> jax.Array:
    """Indices of the ``n`` training trajectories to label, in order of choice (nested: the
    first ``m`` of ``n`` are the choice for ``m``).

    Args:
        key: PRNG key (the draw for ``"random"``; tie-breaks for ``"cover"``).
        obs: ``(N, T, D)`` binary observations of the training set. mask: ``(N, T)`` or None.
        n: how many (static, 1 <= n <= N).
        strategy: ``"random"`` (``jax.random.permutation(key, N)[:n]``) or ``"cover"`` (greedy:
            each pick maximises the number of new contexts; never reads labels). Static.
        history: previous observations in a context (static, >= 1; 1: (observation,
            previous observation) pairs; ``T - 1``: whole observation prefixes, i.e. each pick
            is the trajectory that shares the fewest prefixes with those already chosen).

    Returns:
        ``(n,)`` int32 distinct indices. Jittable (``n``, ``strategy`` static); compiles once
        per shape.
    """
    if strategy not in ("random", "cover"):
        raise ValueError(f"strategy must be 'random' or 'cover', got {strategy!r}")
    o, m = checks.check_obs(obs, mask, binary=True)
    num = checks.check_int(n, "n", 1)
    if num > o.shape[0]:
        raise ValueError(f"n must be <= the number of trajectories {o.shape[0]}, got {num}")
    hist = checks.check_int(history, "history", 1)
    return _select_jit(key, o, m, num, strategy, hist).astype(jnp.int32)
