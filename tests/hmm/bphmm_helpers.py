"""Shared helpers of the BP-HMM tests: a random sampler state, the brute-force likelihood of a
tiny model (every state path enumerated), planted recordings and Hungarian matching."""

from __future__ import annotations

import itertools

import jax.numpy as jnp
import numpy as np
from scipy import special, stats
from scipy.optimize import linear_sum_assignment

from hrcjax.hmm import bphmm

__all__ = ["brute_loglik", "match", "planted", "random_state"]

def random_state(rng: np.random.Generator, n: int, el: int, d: int, features: np.ndarray
                  ) -> bphmm.BPHMMState:
    b = rng.uniform(0.1, 0.9, el)
    return bphmm.BPHMMState(
        features=jnp.asarray(features, bool),
        log_b=jnp.asarray(np.log(b), jnp.float32),
        log1m_b=jnp.asarray(np.log1p(-b), jnp.float32),
        means=jnp.asarray(rng.normal(0, 1.5, (el, d)), jnp.float32),
        variances=jnp.asarray(rng.uniform(0.3, 1.5, (el, d)), jnp.float32),
        eta=jnp.asarray(rng.gamma(1.0, 1.0, (n, el, el)) + 3 * np.eye(el), jnp.float32),
        gamma=jnp.float32(2.0), beta=jnp.float32(1.0), kappa=jnp.float32(5.0))


def brute_loglik(x: np.ndarray, f: np.ndarray, st: bphmm.BPHMMState, i: int) -> float:
    """log p(x_i | f, theta, eta_i) by enumerating every path over the active primitives."""
    act = np.flatnonzero(f)
    if act.size == 0:
        return -np.inf
    eta = np.asarray(st.eta[i], np.float64)[np.ix_(act, act)]
    trans = eta / eta.sum(1, keepdims=True)
    mu = np.asarray(st.means, np.float64)[act]
    var = np.asarray(st.variances, np.float64)[act]
    emis = stats.norm.logpdf(x[:, None, :], mu[None], np.sqrt(var)[None]).sum(-1)  # (T, A)
    t = x.shape[0]
    total = []
    for path in itertools.product(range(act.size), repeat=t):
        lp = -np.log(act.size) + emis[0, path[0]]
        for s in range(1, t):
            lp += np.log(trans[path[s - 1], path[s]]) + emis[s, path[s]]
        total.append(lp)
    return float(special.logsumexp(total))


def planted(seed: int, n: int = 6, t: int = 200, k: int = 5):
    """N recordings, each a sticky walk over its own subset of K shared 2-D Gaussians."""
    rng = np.random.default_rng(seed)
    ang = np.arange(k) * 2 * np.pi / k
    mu = np.stack([2.0 * np.cos(ang), 2.0 * np.sin(ang)], 1)
    sub = np.zeros((n, k), bool)
    for i in range(n):
        sub[i, rng.choice(k, size=rng.integers(2, 4), replace=False)] = True
    sub[np.arange(n), np.arange(n) % k] = True  # every primitive is used somewhere
    z = np.zeros((n, t), int)
    for i in range(n):
        act = np.flatnonzero(sub[i])
        s, tt = rng.choice(act), 0
        while tt < t:
            ln = rng.integers(15, 40)
            z[i, tt:tt + ln] = s
            tt += ln
            others = act[act != s]
            s = rng.choice(others) if others.size else s
    x = mu[z] + 0.3 * rng.standard_normal((n, t, 2))
    feats = np.stack([np.isin(np.arange(k), np.unique(zi)) for zi in z])  # what is used
    return x.astype(np.float32), z, feats, mu


def match(z_true: np.ndarray, z_est: np.ndarray, k: int, el: int) -> tuple[float, np.ndarray]:
    """Hamming distance after Hungarian matching and the matched slot of each true primitive."""
    conf = np.zeros((k, el))
    np.add.at(conf, (z_true.ravel(), z_est.ravel()), 1)
    rows, cols = linear_sum_assignment(-conf)
    return 1.0 - conf[rows, cols].sum() / z_true.size, cols[np.argsort(rows)]
