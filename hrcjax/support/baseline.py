"""The knowledge-informed random baseline of thesis Sec 4.2 (thesis: 24.68 errors, s.d. 2.84).

The random agent knows how many behaviours are wanted per step (the label-size distribution of
the labelled data) and picks that many distinct behaviours uniformly at random.

Shapes: ``N`` trajectories, ``T`` steps, ``B`` behaviours.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["label_size_distribution", "random_choices"]


def label_size_distribution(labels: jax.Array, mask: jax.Array, max_size: int) -> jax.Array:
    """Empirical distribution of the number of behaviours per labelled step.

    Args: labels ``(N, T, B)``, mask ``(N, T)``, max_size (static).
    Returns: ``(max_size + 1,)`` probabilities of 0, 1, ..., max_size behaviours.
    """
    sizes = jnp.clip(labels.sum(-1).astype(jnp.int32), 0, max_size)
    counts = (jax.nn.one_hot(sizes, max_size + 1) * mask[..., None]).sum(axis=(0, 1))
    return counts / jnp.maximum(counts.sum(), 1.0)


def random_choices(key: jax.Array, size_probs: jax.Array, shape: tuple[int, int],
                   num_behaviours: int) -> jax.Array:
    """The knowledge-informed random baseline of Sec 4.2.

    At every step the number of behaviours is drawn from ``size_probs`` (how often 1, 2, 3 ...
    behaviours are wanted per step, from the labelled data), then that many distinct
    behaviours are drawn uniformly without replacement; steps are independent.

    Args:
        key: PRNG key. size_probs: ``(S,)``. shape: ``(N, T)`` (static).
        num_behaviours: ``B`` (static).

    Returns:
        ``(N, T, B)`` 0/1 choices.
    """
    k_size, k_pick = jax.random.split(key)
    sizes = jax.random.choice(k_size, size_probs.shape[0], shape=shape, p=size_probs)
    scores = jax.random.uniform(k_pick, (*shape, num_behaviours))
    rank = jnp.argsort(jnp.argsort(scores, axis=-1), axis=-1)  # a uniform random order
    return (rank < sizes[..., None]).astype(jnp.float32)
