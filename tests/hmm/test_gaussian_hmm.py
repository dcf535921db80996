"""Gaussian-emission HMM: brute-force likelihood and Viterbi, EM monotonicity, recovery."""

from __future__ import annotations

import itertools

import jax
import numpy as np
import pytest
from scipy.stats import norm

from hrcjax.hmm import gaussian as G


def _tiny_model(rng: np.random.Generator, k: int, d: int):
    init = rng.dirichlet(np.ones(k))
    trans = rng.dirichlet(np.ones(k), size=k)
    means = rng.normal(0, 1.5, (k, d))
    var = rng.uniform(0.3, 2.0, (k, d))
    return init, trans, means, var


def _brute(init, trans, means, var, y, fmask=None):
    """log p(y) and the best path by enumerating all K^T state paths (float64, SciPy)."""
    k = len(init)
    t = y.shape[0]
    fm = np.ones(y.shape[1], bool) if fmask is None else fmask
    le = np.array([[norm.logpdf(y[s, fm], means[j, fm], np.sqrt(var[j, fm])).sum()
                    for j in range(k)] for s in range(t)])
    scores = {}
    for path in itertools.product(range(k), repeat=t):
        lp = np.log(init[path[0]]) + le[0, path[0]]
        for s in range(1, t):
            lp += np.log(trans[path[s - 1], path[s]]) + le[s, path[s]]
        scores[path] = lp
    vals = np.array(list(scores.values()))
    best = max(scores, key=scores.get)
    return np.logaddexp.reduce(vals), np.array(best)


def test_log_likelihood_and_viterbi_match_brute_force():
    rng = np.random.default_rng(0)
    with jax.enable_x64(True):
        for k, d, t in ((2, 2, 6), (3, 1, 5)):
            init, trans, means, var = _tiny_model(rng, k, d)
            p = G.GaussianHMMParams.create(init, trans, means, var)
            y = rng.normal(0, 1.5, (2, t, d))
            lengths = np.array([t, t - 2])
            mask = np.arange(t)[None] < lengths[:, None]
            y_nan = np.where(mask[..., None], y, np.nan)  # masked steps may hold NaN
            ll = np.asarray(G.log_likelihood(p, y_nan, mask))
            path = np.asarray(G.viterbi(p, y_nan, mask))
            for n in range(2):
                ref_ll, ref_path = _brute(init, trans, means, var, y[n, : lengths[n]])
                np.testing.assert_allclose(ll[n], ref_ll, rtol=1e-10, atol=1e-10)
                np.testing.assert_array_equal(path[n, : lengths[n]], ref_path)
                assert np.all(path[n, lengths[n]:] == -1)


def test_feature_mask_drops_channels():
    rng = np.random.default_rng(1)
    with jax.enable_x64(True):
        init, trans, means, var = _tiny_model(rng, 2, 3)
        p = G.GaussianHMMParams.create(init, trans, means, var)
        y = rng.normal(size=(1, 5, 3))
        fm = np.array([True, False, True])
        ll = float(G.log_likelihood(p, y, None, feature_mask=fm)[0])
        ref, _ = _brute(init, trans, means, var, y[0], fm)
        np.testing.assert_allclose(ll, ref, rtol=1e-10)


def _planted():
    return G.GaussianHMMParams.create(
        [0.6, 0.2, 0.2],
        [[0.95, 0.03, 0.02], [0.04, 0.92, 0.04], [0.03, 0.02, 0.95]],
        [[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]],
        [[0.5, 0.4], [0.3, 0.6], [0.8, 0.2]],
    )


# Both EM tests use the same shapes and static settings, so the fit compiles once.
_N, _T, _ITERS = 16, 250, 40


def test_em_objective_never_decreases_and_floor_holds():
    truth = _planted()
    obs, _ = G.sample(jax.random.key(0), truth, _N, _T)
    obs = np.asarray(obs)
    mask = np.arange(_T)[None] < np.linspace(150, _T, _N).astype(int)[:, None]
    fit = G.fit_em(jax.random.key(3), obs, mask, 3, num_iters=_ITERS, tol=None, num_restarts=2,
                   var_floor=0.05, transition_pseudocount=0.5)
    obj = np.asarray(fit.objective, np.float64)
    assert np.all(np.isfinite(obj))
    # float32: once converged, the summed log normalisers (4000 steps) fluctuate by ~1e-6
    # relative; any real decrease is far larger
    assert np.all(np.diff(obj, axis=1) >= -5e-6 * np.abs(obj[:, 1:]))
    assert obj[0, -1] > obj[0, 0]
    assert np.all(np.asarray(fit.params.variances) >= 0.05 * (1 - 1e-6))
    # the objective is the log-likelihood plus the Dirichlet log prior
    best = fit.params
    ll = float(np.asarray(G.log_likelihood(best, obs, mask)).sum())
    prior = float(np.sum(0.5 * np.log(np.asarray(best.transition))))
    np.testing.assert_allclose(fit.final_objective[fit.best_restart], ll + prior, rtol=1e-5)


def test_planted_model_recovery():
    truth = _planted()
    obs, states = G.sample(jax.random.key(1), truth, _N, _T)
    fit = G.fit_em(jax.random.key(2), obs, None, 3, num_iters=_ITERS, num_restarts=2)
    m_hat = np.asarray(fit.params.means)
    m_true = np.asarray(truth.means)
    perm = min(itertools.permutations(range(3)),
               key=lambda pp: np.abs(m_hat[list(pp)] - m_true).sum())
    perm = list(perm)
    np.testing.assert_allclose(m_hat[perm], m_true, atol=0.1)
    np.testing.assert_allclose(np.asarray(fit.params.variances)[perm],
                               np.asarray(truth.variances), rtol=0.15)
    a_hat = np.asarray(fit.params.transition)[np.ix_(perm, perm)]
    np.testing.assert_allclose(a_hat, np.asarray(truth.transition), atol=0.03)
    inv = np.argsort(perm)
    for method in ("viterbi", "posterior"):
        dec = np.asarray(G.decode(fit.params, obs, None, method=method))
        assert np.mean(inv[dec] == np.asarray(states)) > 0.97


def test_validation_errors():
    with pytest.raises(ValueError, match="rows must sum"):
        G.GaussianHMMParams.create([1.0, 0.0], [[0.5, 0.4], [0.5, 0.5]], [[0.0], [1.0]],
                                   [[1.0], [1.0]])
    with pytest.raises(ValueError, match="variances must be > 0"):
        G.GaussianHMMParams.create([1.0], [[1.0]], [[0.0]], [[0.0]])
    p = _planted()
    with pytest.raises(ValueError, match="NaN"):
        G.log_likelihood(p, np.full((1, 3, 2), np.nan))
    with pytest.raises(ValueError, match="shape"):
        G.log_likelihood(p, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="prefixes"):
        G.viterbi(p, np.zeros((1, 3, 2)), np.array([[True, False, True]]))
    with pytest.raises(ValueError, match="do not match"):
        G.log_likelihood(p, np.zeros((1, 3, 5)))
    with pytest.raises(ValueError, match="method"):
        G.decode(p, np.zeros((1, 3, 2)), method="nope")
    with pytest.raises(ValueError, match="num_states"):
        G.fit_em(jax.random.key(0), np.zeros((1, 5, 2)), None, 0)


@pytest.mark.slow
def test_fit_em_groups_monotone_and_shapes():
    truth = _planted()
    obs, _ = G.sample(jax.random.key(4), truth, 6, 150)
    obs = np.asarray(obs)
    stacked = np.stack([np.concatenate([obs, np.zeros_like(obs)], -1),
                        np.concatenate([obs, obs[..., ::-1]], -1)])  # (G=2, N, T, 4)
    fmask = np.array([[True, True, False, False], [True, True, True, True]])
    fit = G.fit_em_groups(jax.random.key(5), stacked, np.ones((6, 150), bool), fmask, 3,
                          num_iters=15, tol=None)
    assert fit.params.means.shape == (2, 3, 4)
    obj = np.asarray(fit.objective)
    assert np.all(np.diff(obj, axis=-1) >= -1e-4 * np.abs(obj[..., 1:]))
    # group 0 ignores its switched-off channels: same likelihood as the 2-channel model
    p0 = jax.tree_util.tree_map(lambda a: a[0], fit.params)
    ll4 = G.log_likelihood(p0, stacked[0], None, feature_mask=fmask[0])
    p2 = G.GaussianHMMParams(p0.initial, p0.transition, p0.means[:, :2], p0.variances[:, :2])
    np.testing.assert_allclose(ll4, G.log_likelihood(p2, obs), rtol=1e-5)
    paths = G.viterbi_groups(fit.params, stacked, np.ones((6, 150), bool), fmask)
    assert paths.shape == (2, 6, 150)
