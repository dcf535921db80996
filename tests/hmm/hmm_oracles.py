"""Independent float64 references for the HMM tests: brute force over every state path.

Nothing here uses hrcjax: emission log-likelihoods are written feature by feature (NumPy, SciPy)
and the posteriors / most likely paths come from enumerating all K^T state paths of one short
sequence, so they check the scaled recursions and the max-product scan of hrcjax.hmm.core.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import numpy as np
from scipy.special import logsumexp
from scipy.stats import norm


class Brute(NamedTuple):
    log_likelihood: float
    filtered: np.ndarray  # (T, K)
    smoothed: np.ndarray  # (T, K)
    path: np.ndarray  # (T,) most likely state path
    transition_counts: np.ndarray  # (K, K) expected i -> j transitions


def bernoulli_log_lik(emission: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(T, D) binary -> (T, K) ``log p(y_t | k)``, feature by feature."""
    p = np.asarray(emission, np.float64)
    out = np.zeros((y.shape[0], p.shape[0]))
    for t in range(y.shape[0]):
        for k in range(p.shape[0]):
            out[t, k] = np.sum(np.where(y[t] == 1, np.log(p[k]), np.log1p(-p[k])))
    return out


def gaussian_log_lik(means: np.ndarray, variances: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(T, D) -> (T, K) diagonal-Gaussian ``log p(y_t | k)`` with SciPy."""
    k = means.shape[0]
    return np.array(
        [[norm.logpdf(y[t], means[j], np.sqrt(variances[j])).sum() for j in range(k)]
         for t in range(y.shape[0])]
    )


def _path_scores(initial, transition, log_lik, paths):
    with np.errstate(divide="ignore"):
        la, lp = np.log(transition), np.log(initial)
    s = lp[paths[:, 0]] + log_lik[0, paths[:, 0]]
    for t in range(1, paths.shape[1]):
        s = s + la[paths[:, t - 1], paths[:, t]] + log_lik[t, paths[:, t]]
    return s


def brute_force(initial, transition, log_lik) -> Brute:
    """Enumerates all K^T paths of one sequence with per-step log-likelihoods (T, K)."""
    initial = np.asarray(initial, np.float64)
    transition = np.asarray(transition, np.float64)
    log_lik = np.asarray(log_lik, np.float64)
    t_len, k = log_lik.shape
    paths = np.array(list(itertools.product(range(k), repeat=t_len)))
    scores = _path_scores(initial, transition, log_lik, paths)
    total = logsumexp(scores)
    w = np.exp(scores - total)
    smoothed = np.stack([np.bincount(paths[:, t], w, minlength=k) for t in range(t_len)])
    pairs = np.zeros((k, k))
    for t in range(1, t_len):
        np.add.at(pairs, (paths[:, t - 1], paths[:, t]), w)
    filtered = np.zeros((t_len, k))
    for t in range(t_len):
        pre = np.array(list(itertools.product(range(k), repeat=t + 1)))
        s = _path_scores(initial, transition, log_lik[: t + 1], pre)
        filtered[t] = np.bincount(pre[:, -1], np.exp(s - logsumexp(s)), minlength=k)
    return Brute(float(total), filtered, smoothed, paths[int(np.argmax(scores))], pairs)


def random_markov(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    return rng.dirichlet(np.ones(k)), rng.dirichlet(np.ones(k), size=k)


def prefix_mask(lengths, t_max: int) -> np.ndarray:
    return np.arange(t_max)[None, :] < np.asarray(lengths)[:, None]
