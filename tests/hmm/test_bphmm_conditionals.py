"""BP-HMM (hrcjax.hmm.bphmm), its conditionals: closed forms and brute force on tiny models.

Every check is against something computed independently of the module: textbook conjugate
formulas and SciPy densities, enumeration of all state paths of a tiny model, and a
forward-backward on the model with the inactive primitives removed. The sampler on planted
data is in ``test_bphmm_sampler.py``, the Chapter 3 use in ``test_bphmm_granularity.py``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from bphmm_helpers import brute_loglik, random_state
from scipy import special, stats

from hrcjax.hmm import bphmm, core
from hrcjax.hmm.bphmm.conjugate import log_gamma_draw
from hrcjax.hmm.bphmm.ffbs import (
    CHAIN_AXIS,
    Passes,
    batch_ffbs,
    batch_logliks,
    cap_ladder,
    emission_logliks,
    ffbs_one,
    loglik_all,
)
from hrcjax.hmm.bphmm.model import check_prior
from hrcjax.hmm.bphmm.moves import birth_death_ratio
from hrcjax.hmm.bphmm.sampler import make_data

PRIOR = bphmm.BPHMMPrior()


# --------------------------------------------------------------------------------------------
# conjugate conditionals


def test_emission_posterior_equals_textbook_nig():
    rng = np.random.default_rng(0)
    x = rng.normal(0.7, 0.5, (13, 2))
    pr = bphmm.BPHMMPrior(mu0=0.2, kappa0=0.5, a0=3.0, b0=0.4)
    post = bphmm.emission_posterior(jnp.float32(13), jnp.asarray(x.sum(0), jnp.float32),
                                    jnp.asarray((x * x).sum(0), jnp.float32), pr)
    n, xbar = 13, x.mean(0)
    k_n = pr.kappa0 + n
    m_n = (pr.kappa0 * pr.mu0 + n * xbar) / k_n
    a_n = pr.a0 + n / 2
    b_n = pr.b0 + 0.5 * ((x - xbar) ** 2).sum(0) + pr.kappa0 * n * (xbar - pr.mu0) ** 2 / (
        2 * k_n)
    np.testing.assert_allclose(post.m, m_n, rtol=1e-5)
    np.testing.assert_allclose(post.k, [k_n, k_n], rtol=1e-6)
    np.testing.assert_allclose(post.a, [a_n, a_n], rtol=1e-6)
    np.testing.assert_allclose(post.b, b_n, rtol=1e-4)

    # posterior density / (prior density x likelihood) is the same at every (mu, v)
    def nig_logpdf(mu, v, m, k, a, b):
        return stats.norm.logpdf(mu, m, np.sqrt(v / k)) + stats.invgamma.logpdf(v, a, scale=b)

    pts = [(0.1, 0.2), (0.9, 0.3), (0.6, 0.5), (-0.3, 1.1)]
    diffs = [nig_logpdf(mu, v, m_n[0], k_n, a_n, b_n[0])
             - nig_logpdf(mu, v, pr.mu0, pr.kappa0, pr.a0, pr.b0)
             - stats.norm.logpdf(x[:, 0], mu, np.sqrt(v)).sum() for mu, v in pts]
    np.testing.assert_allclose(diffs, diffs[0], atol=1e-8)

    # Gibbs draws have the NIG moments: E mu = m, E v = b / (a - 1), Var mu = b / ((a-1) k)
    keys = jax.random.split(jax.random.key(1), 20000)
    mus, vs = jax.vmap(lambda kk: bphmm.sample_emissions(
        kk, jnp.float32(13), jnp.asarray(x.sum(0), jnp.float32),
        jnp.asarray((x * x).sum(0), jnp.float32), pr))(keys)
    mus, vs = np.asarray(mus, np.float64), np.asarray(vs, np.float64)
    ev = b_n / (a_n - 1)
    sd_v = ev / np.sqrt(a_n - 2) / np.sqrt(len(keys))
    assert np.all(np.abs(vs.mean(0) - ev) < 5 * sd_v)
    assert np.all(np.abs(mus.mean(0) - m_n) < 5 * np.sqrt(ev / k_n / len(keys)))
    np.testing.assert_allclose(mus.var(0), ev / k_n, rtol=0.05)


def test_unused_primitive_draws_come_from_the_prior():
    keys = jax.random.split(jax.random.key(2), 20000)
    zero = jnp.zeros((1,), jnp.float32)
    mus, vs = jax.vmap(lambda kk: bphmm.sample_emissions(kk, jnp.float32(0), zero, zero,
                                                         PRIOR))(keys)
    v = np.asarray(vs)[:, 0]
    assert stats.kstest(v, stats.invgamma(PRIOR.a0, scale=PRIOR.b0).cdf).pvalue > 1e-3
    # mu | v ~ N(mu0, v / kappa0): the standardised draws are N(0, 1)
    zs = (np.asarray(mus)[:, 0] - PRIOR.mu0) / np.sqrt(v / PRIOR.kappa0)
    assert stats.kstest(zs, stats.norm.cdf).pvalue > 1e-3


@pytest.mark.parametrize("shape", [0.03, 0.6, 3.0, 150.0])
def test_gamma_draws_follow_the_gamma_law(shape):
    g = np.asarray(log_gamma_draw(jax.random.key(3), jnp.full((20000,), shape, jnp.float32)),
                   np.float64)
    # log of a Gamma(a) variable: E = digamma(a), Var = trigamma(a)
    se = np.sqrt(special.polygamma(1, shape) / g.size)
    assert abs(g.mean() - special.digamma(shape)) < 5 * se
    assert stats.kstest(np.exp(g), stats.gamma(shape).cdf).pvalue > 1e-3


def test_transition_conditional_equals_dirichlet_closed_form():
    el = 4
    feats = np.array([True, False, True, True])
    counts = np.zeros((el, el), np.float32)
    counts[0, 0], counts[0, 2], counts[2, 3], counts[3, 3], counts[3, 0] = 9, 2, 3, 6, 1
    alpha, kappa = 1.0, 4.0
    dirich, scale = bphmm.transition_posterior(jnp.asarray(counts), jnp.asarray(feats), alpha,
                                               kappa)
    want = alpha + kappa * np.eye(el) + counts
    np.testing.assert_allclose(dirich, want)
    np.testing.assert_allclose(scale, [(alpha * 3 + kappa * f) for f in feats])
    keys = jax.random.split(jax.random.key(4), 20000)
    eta = np.asarray(jax.vmap(lambda kk: bphmm.sample_transitions(
        kk, jnp.asarray(counts), jnp.asarray(feats), alpha, kappa))(keys), np.float64)
    act = np.flatnonzero(feats)
    pi = eta[:, :, act] / eta[:, :, act].sum(-1, keepdims=True)  # (S, L, A)
    c = want[:, act]
    mean = c / c.sum(1, keepdims=True)
    var = mean * (1 - mean) / (c.sum(1, keepdims=True) + 1)
    np.testing.assert_allclose(pi.mean(0), mean, atol=5 * np.sqrt(var.max() / len(keys)))
    np.testing.assert_allclose(pi.var(0), var, rtol=0.07)
    # the active row sums follow the prior Gamma(sum of the prior shapes); inactive entries
    # are prior Gamma(alpha + kappa [j = k]) draws
    sums = eta[:, :, act].sum(-1)
    np.testing.assert_allclose(sums.mean(0), np.asarray(scale), rtol=0.03)
    np.testing.assert_allclose(eta[:, :, 1].mean(0), alpha + kappa * (np.arange(el) == 1),
                               rtol=0.05)


# --------------------------------------------------------------------------------------------
# forward passes


def test_masked_forward_backward_equals_model_without_inactive_states():
    rng = np.random.default_rng(5)
    n, t, el, d = 3, 9, 5, 2
    feats = np.array([[1, 0, 1, 1, 0], [0, 1, 0, 0, 0], [1, 1, 1, 0, 1]], bool)
    st = random_state(rng, n, el, d, feats)
    x = rng.normal(0, 1.5, (n, t, d)).astype(np.float32)
    mask = np.arange(t)[None] < np.array([9, 6, 7])[:, None]
    got = bphmm.masked_posteriors(st, x, mask)
    for i in range(n):
        act = np.flatnonzero(feats[i])
        eta = np.asarray(st.eta[i])[np.ix_(act, act)]
        trans = eta / eta.sum(1, keepdims=True)
        init = np.full(act.size, 1.0 / act.size)
        mu, var = np.asarray(st.means)[act], np.asarray(st.variances)[act]
        ll = stats.norm.logpdf(x[i][:, None], mu[None], np.sqrt(var)[None]).sum(-1)
        ref = core.forward_backward(jnp.asarray(ll[None], jnp.float32), mask[i][None],
                                    jnp.asarray(init, jnp.float32),
                                    jnp.asarray(trans, jnp.float32))
        np.testing.assert_allclose(got.log_likelihood[i], ref.log_likelihood[0], rtol=1e-5)
        np.testing.assert_allclose(np.asarray(got.smoothed[i])[:, act], ref.smoothed[0],
                                   atol=1e-5)
        np.testing.assert_allclose(np.asarray(got.filtered[i])[:, act], ref.filtered[0],
                                   atol=1e-5)
        inactive = np.setdiff1d(np.arange(el), act)
        assert np.all(np.asarray(got.smoothed[i])[:, inactive] == 0)


def test_ffbs_draws_match_smoothed_marginals():
    rng = np.random.default_rng(6)
    el, t = 4, 6
    feats = np.array([[1, 1, 0, 1]], bool)
    st = random_state(rng, 1, el, 1, feats)
    x = rng.normal(0, 1.5, (1, t, 1)).astype(np.float32)
    mask = np.arange(t)[None] < 5
    smoothed = np.asarray(bphmm.masked_posteriors(st, x, mask).smoothed[0])
    ll = emission_logliks(st.means, st.variances, jnp.asarray(x[0]), jnp.ones(1, bool))
    draws = jax.vmap(lambda kk: ffbs_one(kk, ll, jnp.asarray(mask[0]), st.features[0],
                                         st.eta[0])[1])(
        jax.random.split(jax.random.key(7), 20000))
    draws = np.asarray(draws)
    assert np.all(draws[:, 5:] == -1)
    freq = np.stack([(draws == k).mean(0) for k in range(el)], -1)
    np.testing.assert_allclose(freq[:5], smoothed[:5], atol=0.015)


def test_flip_log_ratios_equal_brute_force_marginal_likelihoods():
    rng = np.random.default_rng(8)
    n, t, el = 2, 4, 3
    feats = np.array([[1, 0, 1], [0, 1, 0]], bool)
    st = random_state(rng, n, el, 1, feats)
    x = rng.normal(0, 1.5, (n, t, 1)).astype(np.float32)
    got = np.asarray(bphmm.flip_log_ratios(st, x))
    lb, l1b = np.asarray(st.log_b, np.float64), np.asarray(st.log1m_b, np.float64)
    for i in range(n):
        cur = brute_loglik(x[i].astype(np.float64), feats[i], st, i)
        np.testing.assert_allclose(bphmm.marginal_log_likelihoods(st, x)[i], cur, rtol=1e-5)
        for k in range(el):
            new = feats[i].copy()
            new[k] = ~new[k]
            if not new.any():
                assert got[i, k] == -np.inf
                continue
            prior = lb[k] - l1b[k] if new[k] else l1b[k] - lb[k]
            want = brute_loglik(x[i].astype(np.float64), new, st, i) - cur + prior
            np.testing.assert_allclose(got[i, k], want, rtol=1e-4, atol=1e-4)


def test_birth_and_death_ratios_equal_brute_force():
    rng = np.random.default_rng(9)
    n, t, el, width = 2, 6, 3, 3
    feats = np.array([[1, 0, 0], [1, 1, 0]], bool)  # slot 2 unused, slot 1 only in recording 1
    st = random_state(rng, n, el, 1, feats)
    x = rng.normal(0, 1.5, (n, t, 1)).astype(np.float32)
    pr = bphmm.BPHMMPrior(kappa0=0.5, a0=3.0, b0=0.6)
    theta_new = np.array([[0.4], [0.0]]), np.array([[0.8], [1.0]])
    got = np.asarray(bphmm.birth_death_log_ratios(st, x, None, np.array([2, 1]), *theta_new,
                                                  prior=pr, birth_window=width))
    a = float(st.gamma * st.beta / el)
    beta = float(st.beta)
    lbr = (special.betaln(a + 1, beta + n - 1) - special.betaln(a, beta + n))

    def log_prior(mu, v):
        return (stats.norm.logpdf(mu, pr.mu0, np.sqrt(v / pr.kappa0))
                + stats.invgamma.logpdf(v, pr.a0, scale=pr.b0))

    def log_q(i, mu, v):  # mixture over the recording's windows of the window NIG posteriors
        dens = []
        for w in range(t // width):
            xw = x[i, w * width:(w + 1) * width, 0].astype(np.float64)
            k = pr.kappa0 + width
            m = (pr.kappa0 * pr.mu0 + xw.sum()) / k
            b = pr.b0 + 0.5 * ((xw - xw.mean()) ** 2).sum() + pr.kappa0 * width * (
                xw.mean() - pr.mu0) ** 2 / (2 * k)
            dens.append(stats.norm.logpdf(mu, m, np.sqrt(v / k))
                        + stats.invgamma.logpdf(v, pr.a0 + width / 2, scale=b))
        return special.logsumexp(dens) - np.log(len(dens))

    # birth of slot 2 in recording 0 with theta'
    mu_b, v_b = theta_new[0][0, 0], theta_new[1][0, 0]
    born = st._replace(means=st.means.at[2, 0].set(mu_b), variances=st.variances.at[2, 0].set(v_b))
    x0 = x[0].astype(np.float64)
    want_birth = (brute_loglik(x0, np.array([1, 0, 1], bool), born, 0)
                  - brute_loglik(x0, feats[0], st, 0) + lbr + log_prior(mu_b, v_b)
                  - log_q(0, mu_b, v_b))
    np.testing.assert_allclose(got[0], want_birth, rtol=1e-4, atol=1e-3)
    # death of slot 1 in recording 1 (its only user)
    mu_o, v_o = float(st.means[1, 0]), float(st.variances[1, 0])
    x1 = x[1].astype(np.float64)
    want_death = (brute_loglik(x1, np.array([1, 0, 0], bool), st, 1)
                  - brute_loglik(x1, feats[1], st, 1) - lbr + log_q(1, mu_o, v_o)
                  - log_prior(mu_o, v_o))
    np.testing.assert_allclose(got[1], want_death, rtol=1e-4, atol=1e-3)
    # a slot used by another recording is neither a birth nor a death
    other = bphmm.birth_death_log_ratios(st, x, None, np.array([1, 0]), *theta_new, prior=pr,
                                         birth_window=width)
    assert np.isnan(np.asarray(other)[0])


# --------------------------------------------------------------------------------------------
# compact passes (max_active): each recording's forward pass over its active primitives only


def _in_chain(fn):
    """Runs ``fn`` as fit does (jitted), inside the vmapped chain axis (here of size 1)."""
    @jax.jit
    def run(*args):
        out = jax.vmap(lambda _: fn(*args), axis_name=CHAIN_AXIS)(jnp.zeros(1))
        return jax.tree_util.tree_map(lambda a: a[0], out)
    return run


def _data(x, mask=None):
    mask = np.ones(x.shape[:2], bool) if mask is None else mask
    return make_data(jnp.asarray(x), jnp.asarray(mask), jnp.ones(x.shape[-1], bool),
                     check_prior(PRIOR), 2)


def test_compact_marginal_likelihoods_equal_brute_force():
    rng = np.random.default_rng(21)
    n, t, el = 3, 4, 5
    feats = np.array([[1, 0, 1, 0, 0], [0, 0, 0, 1, 0], [1, 1, 0, 0, 1]], bool)
    st = random_state(rng, n, el, 1, feats)
    x = rng.normal(0, 1.5, (n, t, 1)).astype(np.float32)
    want = [brute_loglik(x[i].astype(np.float64), feats[i], st, i) for i in range(n)]
    data = _data(x)
    for cap, overflow in ((3, False), (4, False), (2, True), (1, True)):
        lik, over = _in_chain(lambda f, cap=cap: batch_logliks(
            data, f, st.eta, st.means, st.variances, Passes(cap)))(st.features)
        assert bool(over) == overflow, cap
        np.testing.assert_allclose(lik, want, rtol=1e-5)
    # the ladder of pass sizes: with at most 2 primitives and A = 1 the middle size (2) runs
    assert cap_ladder(1, el) == (1, 2, el)
    assert cap_ladder(48, 100) == (48, 100)
    assert cap_ladder(48, 200) == (48, 96, 200)
    f_two = st.features.at[2, 0].set(False)
    lik, over = _in_chain(lambda f: batch_logliks(
        data, f, st.eta, st.means, st.variances, Passes(1)))(f_two)
    assert bool(over)
    np.testing.assert_allclose(
        lik, [brute_loglik(x[i].astype(np.float64), np.asarray(f_two[i]), st, i)
              for i in range(n)], rtol=1e-5)
    # per-recording emission tables (a proposed birth): recording 2's slot 3 replaced
    means = jnp.broadcast_to(st.means, (n, el, 1)).at[2, 3, 0].set(-0.7)
    var = jnp.broadcast_to(st.variances, (n, el, 1)).at[2, 3, 0].set(0.5)
    f2 = st.features.at[2, 3].set(True)
    lik, over = _in_chain(lambda: batch_logliks(data, f2, st.eta, means, var, Passes(4)))()
    born = st._replace(means=st.means.at[3, 0].set(-0.7), variances=st.variances.at[3, 0].set(0.5))
    want2 = brute_loglik(x[2].astype(np.float64), np.asarray(f2[2]), born, 2)
    assert not bool(over)
    np.testing.assert_allclose(lik[2], want2, rtol=1e-5)
    np.testing.assert_allclose(lik[:2], want[:2], rtol=1e-5)
    # ragged recordings in length buckets: each scans only its bucket's steps
    lengths = np.array([4, 2, 3])
    mask = np.arange(t)[None] < lengths[:, None]
    data = _data(np.where(mask[..., None], x, 0.0), mask)
    want3 = [brute_loglik(x[i, :lengths[i]].astype(np.float64), feats[i], st, i)
             for i in range(n)]
    for buckets in (1, 2, 3):
        plan = Passes(3, bphmm.length_buckets_of(lengths, buckets))
        lik, _ = _in_chain(lambda plan=plan: batch_logliks(
            data, st.features, st.eta, st.means, st.variances, plan))()
        np.testing.assert_allclose(lik, want3, rtol=1e-5)


def test_compact_ffbs_draws_match_smoothed_marginals():
    rng = np.random.default_rng(6)
    el, t = 6, 6
    feats = np.array([[1, 0, 1, 0, 0, 1]], bool)
    st = random_state(rng, 1, el, 1, feats)
    x = rng.normal(0, 1.5, (1, t, 1)).astype(np.float32)
    mask = np.arange(t)[None] < 5
    smoothed = np.asarray(bphmm.masked_posteriors(st, x, mask).smoothed[0])
    data = _data(x, mask)
    draw = _in_chain(lambda k: batch_ffbs(k[None], data, st, Passes(3)))
    (lik, z), over = jax.vmap(draw)(jax.random.split(jax.random.key(7), 20000))
    z = np.asarray(z)[:, 0]
    assert not np.asarray(over).any()
    np.testing.assert_allclose(np.asarray(lik)[:, 0],
                               bphmm.marginal_log_likelihoods(st, x, mask)[0], rtol=1e-5)
    assert np.all(z[:, 5:] == -1) and np.all(np.isin(z[:, :5], np.flatnonzero(feats[0])))
    freq = np.stack([(z == k).mean(0) for k in range(el)], -1)
    np.testing.assert_allclose(freq[:5], smoothed[:5], atol=0.015)


def test_compact_birth_and_death_ratios_equal_the_full_ones():
    # the full-pass ratios are checked against brute force above
    rng = np.random.default_rng(9)
    n, t, el = 4, 12, 6
    feats = rng.uniform(size=(n, el)) < 0.4
    feats[:, 0] = True
    feats[:, 5] = False  # an unused slot: births there
    st = random_state(rng, n, el, 2, feats)
    x = rng.normal(0, 1.5, (n, t, 2)).astype(np.float32)
    data = _data(x)
    picks = jnp.asarray([5, 1, 2, 5])
    birth = jnp.asarray([True, False, False, False])
    mu_new = jnp.asarray(rng.normal(size=(n, 2)), jnp.float32)
    v_new = jnp.asarray(rng.uniform(0.5, 1.5, (n, 2)), jnp.float32)
    ll = emission_logliks(st.means, st.variances, data.x, data.fmask)
    lik = loglik_all(ll, data.mask, st.features, st.eta)
    pr = check_prior(PRIOR)
    full = birth_death_ratio(st, ll, data, lik, picks, birth, mu_new, v_new, pr)
    for cap in (el - 1, 3):
        got = _in_chain(lambda cap=cap: birth_death_ratio(
            st, None, data, lik, picks, birth, mu_new, v_new, pr, Passes(cap)))()
        np.testing.assert_allclose(got[0], full[0], rtol=1e-5, atol=1e-4)  # the ratios
        np.testing.assert_allclose(got[1], full[1], rtol=1e-5)  # the new likelihoods
        assert bool(got[-1]) == (int(np.asarray(full[3]).sum(-1).max()) > cap)



def test_length_buckets_partition_the_recordings_by_length():
    lengths = np.array([30, 5, 17, 30, 2, 9, 25])
    for nb in (1, 2, 3, 7, 10):
        buckets = bphmm.length_buckets_of(lengths, nb)
        assert len(buckets) == min(nb, lengths.size)
        members = np.concatenate([np.asarray(idx) for idx, _ in buckets])
        np.testing.assert_array_equal(np.sort(members), np.arange(lengths.size))
        sizes = [len(idx) for idx, _ in buckets]
        assert max(sizes) - min(sizes) <= 1
        for idx, steps in buckets:
            assert steps == lengths[list(idx)].max()
        # shorter recordings in earlier buckets
        tops = [steps for _, steps in buckets]
        assert tops == sorted(tops)
    assert bphmm.length_buckets_of(lengths, 3)[0] == ((1, 4, 5), 9)



@pytest.mark.parametrize("d", [1, 3, 6])
def test_npbayeshmm_prior_is_the_inverse_wishart_variance_marginal(d):
    # NPBayesHMM's Gaussian prior: Sigma ~ IW(nu = max(3, D + 2), I); each diagonal entry of
    # such a matrix is InvGamma((nu - D + 1) / 2, 1 / 2), which the per-channel prior must equal
    pr = bphmm.NPBAYESHMM_PRIOR
    nu = max(3, d + 2)
    draws = stats.invwishart(df=nu, scale=np.eye(d)).rvs(20000, random_state=1)
    diag = np.asarray(draws).reshape(20000, d, d)[:, 0, 0]
    assert stats.kstest(diag, stats.invgamma(pr.a0, scale=pr.b0).cdf).pvalue > 1e-3
    assert (pr.mu0, pr.kappa0, pr.gamma, pr.beta, pr.alpha, pr.kappa) == (0, 1, 5, 1, 1, 25)
    assert set(bphmm.NPBAYESHMM_RESAMPLE) <= set(bphmm.RESAMPLABLE)

