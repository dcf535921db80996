"""BP-HMM full-covariance emissions (hrcjax.hmm.bphmm.niw): Normal-Inverse-Wishart pieces.

Every check is against something computed independently of the module: the textbook conjugate
update in NumPy float64, SciPy's Inverse-Wishart, Gaussian and multivariate-t densities (on the
explicitly sliced kept block where a channel is off), and Monte-Carlo moments and
Kolmogorov-Smirnov tests of the draws against the known marginals.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from scipy import integrate, stats

from hrcjax.hmm.bphmm import emissions, ffbs, niw
from hrcjax.hmm.bphmm.model import BPHMMPrior, EmissionStats

PRIOR = BPHMMPrior(mu0=0.2, kappa0=0.5, a0=2.5, b0=0.7)  # nu0 = 2 a0 + D - 1, Psi0 = 1.4 I
ALL = np.ones(3, bool)
OFF1 = np.array([True, False, True])  # channel 1 off
KEPT = [0, 2]

# one compiled program per function, reused across cases (same shapes, fmask traced)
_stats = jax.jit(niw.stats_by_label, static_argnums=2)
_weighted = jax.jit(niw.stats_weighted)
_post = jax.jit(niw.posterior)
_logd = jax.jit(niw.log_density)
_lml = jax.jit(niw.log_marginal)
_ll = jax.jit(niw.emission_logliks)
_sample = jax.jit(niw.sample)

PSI = np.array([[2.0, 0.6, -0.3], [0.6, 1.0, 0.2], [-0.3, 0.2, 1.5]])


def _f32(a):
    return jnp.asarray(a, jnp.float32)


def _textbook(x, prior, d):
    """NIW posterior (m, k, nu, Psi) of rows x (n, d), NumPy float64 (centred form)."""
    n = x.shape[0]
    nu0, psi0, mu0 = 2 * prior.a0 + d - 1, 2 * prior.b0 * np.eye(d), np.full(d, prior.mu0)
    if n == 0:
        return mu0, prior.kappa0, nu0, psi0
    xbar = x.mean(0)
    k = prior.kappa0 + n
    m = (prior.kappa0 * mu0 + n * xbar) / k
    scat = (x - xbar).T @ (x - xbar)
    psi = psi0 + scat + prior.kappa0 * n / k * np.outer(xbar - mu0, xbar - mu0)
    return m, k, nu0 + n, psi


def _niw_logpdf(mu, sig, m, k, nu, psi):
    return (stats.invwishart.logpdf(sig, nu, psi)
            + stats.multivariate_normal.logpdf(mu, m, sig / k))


def _data(seed=0, n=9, d=3):
    rng = np.random.default_rng(seed)
    x = rng.normal(0.4, 1.0, (1, n, d)) @ np.linalg.cholesky(PSI / 1.5).T
    z = np.array([[0, 1, 0, -1, 0, 1, 0, 0, 1]])[:, :n]
    return x, z


# --------------------------------------------------------------------------------------------
# sufficient statistics and the conjugate update


def test_stats_and_posterior_equal_textbook_niw():
    x, z = _data()
    st = _stats(_f32(x), jnp.asarray(z, jnp.int32), 3)
    xs = [x[0][z[0] == j] for j in range(3)]  # label 2 unused: the prior
    np.testing.assert_allclose(st.count, [len(v) for v in xs])
    np.testing.assert_allclose(st.second[0], xs[0].T @ xs[0], rtol=1e-5)
    w = np.stack([(z == j).astype(float) * 0.5 for j in range(2)])  # weighted, batch (2,)
    sw = _weighted(_f32(x), _f32(w))
    np.testing.assert_allclose(sw.count, [0.5 * len(v) for v in xs[:2]], rtol=1e-6)
    np.testing.assert_allclose(sw.total[1], 0.5 * xs[1].sum(0), rtol=1e-5)
    np.testing.assert_allclose(sw.second[1], 0.5 * xs[1].T @ xs[1], rtol=1e-5)

    post = _post(st, PRIOR, ALL)
    for j in range(3):
        m, k, nu, psi = _textbook(xs[j], PRIOR, 3)
        np.testing.assert_allclose(post.m[j], m, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(post.k[j], k, rtol=1e-6)
        np.testing.assert_allclose(post.nu[j], nu, rtol=1e-6)
        np.testing.assert_allclose(post.psi[j], psi, rtol=1e-4, atol=1e-5)

    # posterior / (prior x likelihood) is the same at every (mu, Sigma)
    p0 = (np.full(3, PRIOR.mu0), PRIOR.kappa0, 2 * PRIOR.a0 + 2, 2 * PRIOR.b0 * np.eye(3))
    pj = [np.asarray(v[0], float) for v in post]
    pj[1], pj[2] = float(pj[1]), float(pj[2])
    rng = np.random.default_rng(1)
    ratios = []
    for i in range(5):
        sig = stats.invwishart.rvs(8, PSI, random_state=i)
        mu = rng.normal(0.3, 0.5, 3)
        lik = stats.multivariate_normal.logpdf(xs[0], mu, sig).sum()
        ratios.append(_niw_logpdf(mu, sig, *pj) - _niw_logpdf(mu, sig, *p0) - lik)
    assert np.ptp(ratios) < 1e-3, ratios

    # channel 1 off: the kept block is the posterior of the kept channels alone
    post_off = _post(st, PRIOR, OFF1)
    m, k, nu, psi = _textbook(xs[0][:, KEPT], PRIOR, 2)
    np.testing.assert_allclose(post_off.m[0, KEPT], m, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(post_off.nu[0] - 1, nu, rtol=1e-6)
    np.testing.assert_allclose(post_off.psi[0][np.ix_(KEPT, KEPT)], psi, rtol=1e-4, atol=1e-5)
    # and the whole (D, D) posterior is that of the data with the off channel zeroed
    m, k, nu, psi = _textbook(xs[0] * OFF1, PRIOR, 3)
    np.testing.assert_allclose(post_off.m[0], m, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(post_off.psi[0], psi, rtol=1e-4, atol=1e-5)


def test_prior_params_are_the_npbayeshmm_reading():
    pr = BPHMMPrior(mu0=0.0, kappa0=1.0, a0=1.5, b0=0.5)  # NPBAYESHMM_PRIOR's emission part
    p = niw.prior_params(pr, (2,), 4, np.ones(4, bool))
    np.testing.assert_allclose(p.nu, [6.0, 6.0])  # max(3, D + 2)
    np.testing.assert_allclose(p.psi[1], np.eye(4))
    np.testing.assert_allclose(p.k, [1.0, 1.0])
    np.testing.assert_allclose(p.m, np.zeros((2, 4)))
    # one diagonal entry of IW(nu0, Psi0) is the diagonal family's InvGamma(a0, b0)
    draws = stats.invwishart.rvs(6, np.eye(4), size=4000, random_state=0)[:, 2, 2]
    assert stats.kstest(draws, stats.invgamma(1.5, scale=0.5).cdf).pvalue > 1e-3


# --------------------------------------------------------------------------------------------
# densities


def _points(d, seed):
    rng = np.random.default_rng(seed)
    psi = PSI[:d, :d] * rng.uniform(0.5, 2.0)
    nu = d + 1.5 + rng.uniform(0, 5)
    sig = stats.invwishart.rvs(nu + 2, psi, random_state=seed).reshape(d, d)
    return rng.normal(size=d), sig, rng.normal(size=d), rng.uniform(0.3, 3.0), nu, psi


def test_log_density_equals_scipy_kept_block():
    for d, fms in ((3, (ALL, OFF1)), (1, (np.ones(1, bool),))):
        pts = [_points(d, s) for s in range(2)]  # batch (2,)
        mu, sig, m, k, nu, psi = (np.stack([p[i] for p in pts]) for i in range(6))
        post = niw.NIWPosterior(_f32(m), _f32(k), _f32(nu), _f32(psi))
        for fm in fms:
            got = _logd(_f32(mu), _f32(sig), post, fm)
            kk = np.flatnonzero(fm)
            off = d - kk.size
            ref = [_niw_logpdf(mu[b, kk], sig[b][np.ix_(kk, kk)], m[b, kk], k[b], nu[b] - off,
                               psi[b][np.ix_(kk, kk)]) for b in range(2)]
            np.testing.assert_allclose(got, ref, rtol=2e-5, atol=2e-4)


def test_emission_logliks_equal_scipy_and_ffbs_dispatches():
    rng = np.random.default_rng(3)
    means = rng.normal(size=(2, 3))
    covs = np.stack([PSI, stats.invwishart.rvs(6, np.eye(3), random_state=4)])
    x = rng.normal(size=(2, 4, 3))
    for fm in (ALL, OFF1):
        got = _ll(_f32(means), _f32(covs), _f32(x), fm)
        assert got.shape == (2, 4, 2)
        kk = np.flatnonzero(fm)
        ref = np.stack([stats.multivariate_normal.logpdf(x[..., kk], means[j, kk],
                                                         covs[j][np.ix_(kk, kk)])
                        for j in range(2)], -1)
        np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-4)
    # ffbs.emission_logliks: (L, D, D) -> full covariances, (L, D) -> diagonal
    got = ffbs.emission_logliks(_f32(means), _f32(covs), _f32(x[0]), ALL)
    ref = np.stack([stats.multivariate_normal.logpdf(x[0], means[j], covs[j])
                    for j in range(2)], -1)
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-4)
    v = np.array([[1.0, 2.0, 0.5], [0.3, 1.0, 1.0]])
    got = ffbs.emission_logliks(_f32(means), _f32(v), _f32(x[0]), ALL)
    ref = np.stack([stats.norm.logpdf(x[0], means[j], np.sqrt(v[j])).sum(-1)
                    for j in range(2)], -1)
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-4)


def _mvt_chain(x, prior, d):
    """log p(x_1..x_n) by the chain rule of multivariate-t predictives (NumPy / SciPy)."""
    out = 0.0
    for i in range(x.shape[0]):
        m, k, nu, psi = _textbook(x[:i], prior, d)
        df = nu - d + 1
        out += stats.multivariate_t.logpdf(x[i], m, psi * (k + 1) / (k * df), df)
    return out


def test_log_marginal_equals_predictive_chain():
    x, _ = _data(5, n=6)
    x = x[0]
    sel = [np.arange(6), np.array([], int), np.array([1, 4])]  # batch (3,), one empty
    st = EmissionStats(_f32([len(s) for s in sel]), _f32([x[s].sum(0) for s in sel]),
                       _f32([x[s].T @ x[s] for s in sel]))
    for fm in (ALL, OFF1):
        kk = np.flatnonzero(fm)
        got = _lml(st, PRIOR, fm)
        ref = [_mvt_chain(x[s][:, kk], PRIOR, kk.size) for s in sel]
        np.testing.assert_allclose(got, ref, rtol=1e-5, atol=2e-4)
    # D = 1: against numerical integration over (mu, v)
    x1 = x[:3, :1]
    st1 = EmissionStats(_f32([3]), _f32([x1.sum(0)]), _f32([x1.T @ x1]))
    a0, b0, k0, mu0 = PRIOR.a0, PRIOR.b0, PRIOR.kappa0, PRIOR.mu0

    mu = np.linspace(-6.0, 6.0, 1201)[:, None]
    lv = np.linspace(np.log(1e-3), np.log(60.0), 1500)[None, :]
    v = np.exp(lv)
    logj = (stats.invgamma.logpdf(v, a0, scale=b0) + stats.norm.logpdf(mu, mu0, np.sqrt(v / k0))
            + sum(stats.norm.logpdf(xi, mu, np.sqrt(v)) for xi in x1[:, 0]) + lv)  # d v = v dlv
    val = integrate.trapezoid(integrate.trapezoid(np.exp(logj), lv[0], axis=1), mu[:, 0])
    np.testing.assert_allclose(jax.jit(niw.log_marginal)(st1, PRIOR, np.ones(1, bool)),
                               [np.log(val)], rtol=1e-4)


# --------------------------------------------------------------------------------------------
# draws


def test_sample_moments_marginals_and_kept_block():
    n, nu, k = 4000, 9.0, 2.0
    m = np.array([0.3, -1.0, 0.5])
    post = niw.NIWPosterior(_f32(np.tile(m, (n, 1))), _f32(np.full(n, k)),
                            _f32(np.full(n, nu)), _f32(np.tile(PSI, (n, 1, 1))))
    mu, cov = map(np.asarray, _sample(jax.random.key(0), post))
    assert np.array_equal(cov, np.swapaxes(cov, 1, 2))
    assert np.linalg.eigvalsh(cov).min() > 0
    # E Sigma = Psi / (nu - D - 1), E mu = m, within 5 Monte-Carlo standard errors
    se = cov.std(0) / np.sqrt(n)
    assert np.all(np.abs(cov.mean(0) - PSI / (nu - 4)) < 5 * se)
    assert np.all(np.abs(mu.mean(0) - m) < 5 * mu.std(0) / np.sqrt(n))
    # Cov(mu) = E Sigma / k
    np.testing.assert_allclose(np.cov(mu.T), PSI / (nu - 4) / k, atol=0.03)
    # each diagonal entry: InvGamma((nu - D + 1) / 2, psi_dd / 2)
    for d in range(3):
        ig = stats.invgamma((nu - 2) / 2, scale=PSI[d, d] / 2)
        assert stats.kstest(cov[:, d, d], ig.cdf).pvalue > 1e-3, d
    # the kept block (channels 0, 2) is IW(nu - 1, Psi_kept): its log determinant
    ref = stats.invwishart.rvs(nu - 1, PSI[np.ix_(KEPT, KEPT)], size=n, random_state=1)
    got = np.linalg.slogdet(cov[:, KEPT][:, :, KEPT])[1]
    assert stats.ks_2samp(got, np.linalg.slogdet(ref)[1]).pvalue > 1e-3
    # and mu_kept | Sigma ~ N(m_kept, Sigma_kept / k): whitened residuals are standard normal
    c = np.linalg.cholesky(cov[:, KEPT][:, :, KEPT])
    r = np.linalg.solve(c, (mu[:, KEPT] - m[KEPT])[..., None])[..., 0] * np.sqrt(k)
    assert stats.kstest(r.ravel(), "norm").pvalue > 1e-3


def test_family_full_posterior_draws_are_positive_definite():
    fam = emissions.family("full")
    assert fam is emissions.FULL and fam.name == "full"
    # z-normalised, strongly correlated 9-channel data, one channel off
    rng = np.random.default_rng(7)
    base = rng.normal(size=(1, 3000, 3))
    x = np.concatenate([base, base + 0.05 * rng.normal(size=(1, 3000, 3)),
                        base[..., :1] - base[..., 1:2] + 0.01 * rng.normal(size=(1, 3000, 3))],
                       -1)
    x = (x - x.mean((0, 1))) / x.std((0, 1))
    z = rng.integers(-1, 3, (1, 3000))
    z[0, :5] = 3  # a primitive with five steps
    fm = np.ones(9, bool)
    fm[4] = False

    @jax.jit
    def draws(key, x, z, prior, fm):
        post = fam.posterior(fam.stats_by_label(x, z, 5), prior, fm)  # label 4 unused
        big = jax.tree.map(lambda a: jnp.repeat(a, 40, 0), post)
        mu, cov = fam.sample(key, big)
        return mu, cov, fam.log_density(mu, cov, big, fm), big

    mu, cov, logd, big = draws(jax.random.key(1), _f32(x), jnp.asarray(z, jnp.int32),
                               PRIOR, fm)
    assert np.all(np.isfinite(np.asarray(logd)))
    assert np.linalg.eigvalsh(np.asarray(cov, float)).min() > 0
    assert np.all(np.isfinite(np.asarray(jnp.linalg.cholesky(cov))))
    # the family's log density of one draw against SciPy on the kept block
    kk = np.flatnonzero(fm)
    b = 3 * 40  # primitive 3 (five steps; the float32 terms of the others are ~1e4)
    ref = _niw_logpdf(np.asarray(mu[b], float)[kk], np.asarray(cov[b], float)[np.ix_(kk, kk)],
                      np.asarray(big.m[b], float)[kk], float(big.k[b]), float(big.nu[b]) - 1,
                      np.asarray(big.psi[b], float)[np.ix_(kk, kk)])
    np.testing.assert_allclose(logd[b], ref, rtol=1e-4)


def test_no_lapack_kernels_in_the_compiled_programs():
    # XLA:CPU's batched LAPACK kernels (Cholesky, triangular solve) wait on the intra-op pool
    # for their parts; two of them in parallel branches of the sampler deadlocked a two-core
    # machine, so the NIW pieces use elementwise forward substitution instead
    d, el = 3, 4
    fm = jnp.ones((d,), bool)
    means = jnp.zeros((el, d), jnp.float32)
    covs = jnp.broadcast_to(jnp.eye(d, dtype=jnp.float32), (el, d, d))
    post = niw.prior_params(BPHMMPrior(a0=1.5, b0=0.5), (el,), d, fm)
    x = jnp.zeros((2, 5, d), jnp.float32)
    for fn, args in ((niw.emission_logliks, (means, covs, x, fm)),
                     (niw.log_density, (means, covs, post, fm)),
                     (niw.sample, (jax.random.key(0), post))):
        text = jax.jit(fn).lower(*args).as_text()
        assert "lapack" not in text.lower() and "custom_call" not in text, fn.__name__
