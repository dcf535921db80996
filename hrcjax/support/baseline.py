"""The knowledge-informed random baseline of thesis Sec 4.2 (thesis: 24.68 errors, s.d. 2.84).

The random agent knows how many behaviours are wanted per step (the label-size distribution of
the labelled data) and picks that many distinct behaviours uniformly at random.

Shapes: ``N`` trajectories, ``T`` steps, ``B`` behaviours.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["label_size_distribution", "random_choices"]


def label_size_distribution(labels: jax.Array, mask: jax.Array, max_size: int) -> jax.Array:
    """Empirical distribution of the number of behaviours per labelled step.

    Args: labels ``(N, T, B)``, mask ``(N, T)``, max_size (static int >= 0; sets the output
    shape). Sizes above ``max_size`` count as ``max_size``.
    Returns: ``(max_size + 1,)`` probabilities of 0, 1, ..., max_size behaviours (all 0 when
    no step is labelled). Jittable.
    """
    if labels.ndim != 3 or mask.shape != labels.shape[:2]:
        raise ValueError(
            f"expected labels (N, T, B) and mask (N, T); got {labels.shape}, {mask.shape}"
        )
    if isinstance(max_size, bool) or not isinstance(max_size, int | np.integer) or max_size < 0:
        raise ValueError(f"max_size must be a static int >= 0, got {max_size!r}")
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
        key: PRNG key. size_probs: ``(S,)`` probabilities of 0 .. S-1 behaviours (sizes above
            ``B`` take all ``B``). shape: ``(N, T)`` (static). num_behaviours: ``B`` (static).

    Returns:
        ``(N, T, B)`` float32 0/1 choices. Jittable with ``shape`` and ``num_behaviours``
        static; the same key gives the same choices eagerly and under ``jit``.
    """
    if size_probs.ndim != 1 or size_probs.shape[0] < 1:
        raise ValueError(f"size_probs must have shape (S,) with S >= 1; got {size_probs.shape}")
    if len(shape) != 2:
        raise ValueError(f"shape must be (N, T); got {shape!r}")
    k_size, k_pick = jax.random.split(key)
    sizes = jax.random.choice(k_size, size_probs.shape[0], shape=shape, p=size_probs)
    scores = jax.random.uniform(k_pick, (*shape, num_behaviours))
    rank = jnp.argsort(jnp.argsort(scores, axis=-1), axis=-1)  # a uniform random order
    return (rank < sizes[..., None]).astype(jnp.float32)
