"""hrcjax's Bernoulli EM under the hmmlearn reading (``init="hmmlearn"``, ``tol_scale="total"``)
against hmmlearn itself.

The thesis trains its Bernoulli HMM "with the Baum-Welch algorithm, implemented on top of the
Python hmm_learn library" (Sec 4.1.3). hmmlearn has no Bernoulli emission, so the oracle is one
written here on hmmlearn's own ``BaseHMM`` (the ``bench`` extra's hmmlearn 0.3.3): hmmlearn's
forward-backward, transition counts, start / transition M-step, convergence monitor and fit
loop, with the Bernoulli emission's log-likelihood, counts and M-step. From the same start it
must give the same log-likelihood after each of 10 EM iterations as :func:`hrcjax.hmm.fit_em`,
and stop at the same iteration under a tolerance on the total log-likelihood (hmmlearn updates
once more before it checks). Skipped without hmmlearn (``pip install -e '.[bench]'``).
"""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hrcjax.hmm import bernoulli as hb

hmmlearn_base = pytest.importorskip("hmmlearn.base")

K, D, N_ITER = 3, 4, 10
LENGTHS = (5, 8, 6, 7)


class BernoulliOracle(hmmlearn_base.BaseHMM):
    """D independent Bernoulli features per state, ``emissionprob_[k, d] = P(y_d = 1 | k)``,
    on hmmlearn's BaseHMM (the parameter letter of the emissions is ``e``)."""

    def _get_n_fit_scalars_per_param(self):
        k, d = self.n_components, self.n_features
        return {"s": k - 1, "t": k * (k - 1), "e": k * d}

    def _init(self, X, lengths=None):
        super()._init(X, lengths)  # startprob_ / transmat_ given: init_params=""

    def _check(self):
        super()._check()
        p = np.asarray(self.emissionprob_, float)
        if p.shape != (self.n_components, self.n_features):
            raise ValueError("emissionprob_ must have shape (n_components, n_features)")
        self.emissionprob_ = p

    def _compute_log_likelihood(self, X):
        p = self.emissionprob_
        return X @ np.log(p).T + (1.0 - X) @ np.log1p(-p).T

    def _compute_likelihood(self, X):
        return np.exp(self._compute_log_likelihood(X))

    def _initialize_sufficient_statistics(self):
        stats = super()._initialize_sufficient_statistics()
        stats["post"] = np.zeros(self.n_components)
        stats["ones"] = np.zeros((self.n_components, self.n_features))
        return stats

    def _accumulate_sufficient_statistics(self, stats, X, lattice, posteriors, fwdlattice,
                                          bwdlattice):
        super()._accumulate_sufficient_statistics(stats, X, lattice, posteriors, fwdlattice,
                                                  bwdlattice)
        if "e" in self.params:
            stats["post"] += posteriors.sum(0)
            stats["ones"] += posteriors.T @ X

    def _do_mstep(self, stats):
        super()._do_mstep(stats)
        if "e" in self.params:
            self.emissionprob_ = stats["ones"] / stats["post"][:, None]


@pytest.fixture(scope="module")
def data():
    """Four sequences of lengths 5-8, D = 4 features with some state structure."""
    rng = np.random.default_rng(7)
    probs = np.array([[0.9, 0.1, 0.2, 0.7], [0.1, 0.8, 0.3, 0.2], [0.5, 0.5, 0.9, 0.1]])
    t_max = max(LENGTHS)
    obs = np.zeros((len(LENGTHS), t_max, D), np.float32)
    mask = np.zeros((len(LENGTHS), t_max), bool)
    for i, n in enumerate(LENGTHS):
        states = np.arange(n) % K
        obs[i, :n] = rng.random((n, D)) < probs[states]
        mask[i, :n] = True
    flat = np.concatenate([obs[i, :n] for i, n in enumerate(LENGTHS)]).astype(np.float64)
    return obs, mask, flat


@pytest.fixture(scope="module")
def hrcjax_curve(data):
    """hrcjax's fit from hmmlearn's start, no early stop (one compile, shared)."""
    obs, mask, _ = data
    key = jax.random.key(0)
    fit = hb.fit_em(key, obs, mask, K, num_iters=N_ITER, tol=None, init="hmmlearn",
                    tol_scale="total")
    return hb.hmmlearn_params(key, K, D), fit


def oracle(start, tol):
    m = BernoulliOracle(n_components=K, n_iter=N_ITER, tol=tol, params="ste", init_params="")
    m.startprob_ = np.asarray(start.initial, np.float64)
    m.transmat_ = np.asarray(start.transition, np.float64)
    m.emissionprob_ = np.asarray(start.emission, np.float64)
    return m


def test_log_likelihood_after_each_of_ten_iterations(data, hrcjax_curve):
    _, _, flat = data
    start, fit = hrcjax_curve
    np.testing.assert_allclose(start.initial, 1.0 / K)  # hmmlearn's uniform start
    np.testing.assert_allclose(start.transition, 1.0 / K)
    m = oracle(start, tol=-np.inf).fit(flat, LENGTHS)
    history = np.asarray(m.monitor_.history)  # log-likelihood before update 1, ..., 10
    assert len(history) == N_ITER and m.monitor_.iter == N_ITER
    curve = np.asarray(fit.objective[0], np.float64)
    assert int(fit.num_updates[0]) == N_ITER
    np.testing.assert_allclose(curve[:N_ITER], history, rtol=1e-5)
    np.testing.assert_allclose(curve[N_ITER], m.score(flat, LENGTHS), rtol=1e-5)
    assert np.ptp(history) > 1.0  # the fit moved: the comparison is not of a fixed point
    np.testing.assert_allclose(fit.params.emission, m.emissionprob_, atol=2e-4)
    np.testing.assert_allclose(fit.params.transition, m.transmat_, atol=2e-4)
    np.testing.assert_allclose(fit.params.initial, m.startprob_, atol=2e-4)


def test_total_tolerance_stops_at_hmmlearns_iteration(data, hrcjax_curve):
    obs, mask, flat = data
    start, full = hrcjax_curve
    gains = np.diff(np.asarray(full.objective[0], np.float64))
    tol = float(np.sort(gains)[3:5].mean())  # between two gains: an early stop
    m = oracle(start, tol=tol).fit(flat, LENGTHS)
    history = np.asarray(m.monitor_.history)
    assert m.monitor_.iter < N_ITER
    fit = hb.fit_em(jax.random.key(0), obs, mask, K, num_iters=N_ITER, tol=tol,
                    init="hmmlearn", tol_scale="total")
    # hmmlearn applies the update before its check: one update more than hrcjax keeps
    assert int(fit.num_updates[0]) + 1 == m.monitor_.iter
    np.testing.assert_allclose(np.asarray(fit.objective[0, : m.monitor_.iter]), history,
                               rtol=1e-5)
