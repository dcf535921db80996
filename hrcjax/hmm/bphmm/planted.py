"""Planted recordings for the BP-HMM: known primitives, features and state sequences.

A check of thesis Sec 3.4.2's claim that the beta-process HMM finds the number of primitives
from the data: recordings drawn from a BP-HMM-like process with a known set of full-covariance
Gaussian primitives, so that a fit's primitive count, feature matrix and segmentation can be
compared with the truth (:func:`planted_recordings`). The primitives are chosen to be hard in
the ways motion data are:

* **correlated**: every covariance is a rotated, strongly anisotropic ellipsoid (channel
  correlations up to about 0.9), which a diagonal Gaussian covers only with several primitives;
* **duplicated**: recordings come in pairs that use the same primitives (identical feature
  histories), as repeated trials of one participant do;
* **rare**: one primitive is used by a single recording only and one by two recordings for one
  short segment each.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Planted", "planted_recordings"]


class Planted(NamedTuple):
    """Recordings with known primitives (NumPy arrays).

    Attributes:
        x: (N, T, D) float32 signals. z: (N, T) int true primitive of every step.
        features: (N, K) bool, the primitives each recording uses.
        means: (K, D). covariances: (K, D, D).
    """

    x: np.ndarray
    z: np.ndarray
    features: np.ndarray
    means: np.ndarray
    covariances: np.ndarray


def _rotation(rng: np.random.Generator, d: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((d, d)))
    return q * np.sign(np.diag(r))


def planted_recordings(seed: int, num_pairs: int = 6, num_steps: int = 200, dim: int = 3,
                       num_shared: int = 6, segment: tuple[int, int] = (15, 40)) -> Planted:
    """``2 num_pairs`` recordings over ``num_shared + 2`` planted primitives (module docstring).

    Every pair of recordings uses the same 3-5 of the ``num_shared`` shared primitives, and a
    recording walks over its primitives in segments of ``segment`` steps (uniform lengths),
    visiting each of them in every round of a random order. Primitive ``num_shared`` is used
    by recording 0 only; primitive ``num_shared + 1`` by recordings 2 and 4, one short segment
    each. The means are spread over [-3, 3]^D (greedy farthest points), several of the widest
    standard deviations (0.45) apart.

    Args:
        seed: NumPy seed. num_pairs: pairs of recordings (N = 2 num_pairs >= 6).
        num_steps: T. dim: D >= 2. num_shared: shared primitives (>= 5).
        segment: (shortest, longest) segment length in steps.

    Returns:
        :class:`Planted` (K = ``num_shared + 2``).
    """
    if num_pairs < 3 or dim < 2 or num_shared < 5 or num_steps < 5 * segment[1]:
        raise ValueError("planted_recordings needs num_pairs >= 3, dim >= 2, num_shared >= 5 "
                         "and num_steps >= 5 * longest segment")
    rng = np.random.default_rng(seed)
    k = num_shared + 2
    n = 2 * num_pairs
    # means: a well-spread random design (greedy farthest points of a candidate cloud)
    cloud = rng.uniform(-3.0, 3.0, (400, dim))
    means = [cloud[0]]
    for _ in range(k - 1):
        dist = np.min(np.linalg.norm(cloud[:, None] - np.asarray(means)[None], axis=-1), 1)
        means.append(cloud[np.argmax(dist)])
    means = np.asarray(means)
    scales = np.array([0.45, 0.12] + [0.08] * (dim - 2))
    covs = np.stack([(r := _rotation(rng, dim)) @ np.diag(scales ** 2) @ r.T for _ in range(k)])
    features = np.zeros((n, k), bool)
    for p in range(num_pairs):
        use = rng.choice(num_shared, size=rng.integers(3, 6), replace=False)
        features[2 * p:2 * p + 2, use] = True
        features[2 * p:2 * p + 2, p % num_shared] = True  # every shared one is used
    features[0, num_shared] = True
    features[[2, 4], num_shared + 1] = True
    z = np.zeros((n, num_steps), int)
    for i in range(n):
        act = np.flatnonzero(features[i, :num_shared + 1])
        # visits every primitive of the recording, in random rounds, never twice in a row
        order, s, t = [rng.permutation(act)], -1, 0
        while t < num_steps:
            if not order[-1].size:
                nxt = rng.permutation(act)
                if nxt[0] == s:
                    nxt = np.roll(nxt, -1)
                order.append(nxt)
            s, order[-1] = order[-1][0], order[-1][1:]
            ln = rng.integers(segment[0], segment[1] + 1)
            z[i, t:t + ln] = s
            t += ln
        if features[i, num_shared + 1]:  # the rare one: one short segment in the middle
            mid = num_steps // 2
            z[i, mid:mid + segment[0]] = num_shared + 1
    chol = np.linalg.cholesky(covs)
    noise = np.einsum("ntde,nte->ntd", chol[z], rng.standard_normal((n, num_steps, dim)))
    x = means[z] + noise
    used = np.stack([np.isin(np.arange(k), np.unique(zi)) for zi in z])
    return Planted(x.astype(np.float32), z, used, means, covs)
