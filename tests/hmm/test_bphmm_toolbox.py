"""BP-HMM's NPBayesHMM move set (hrcjax.hmm.bphmm.toolbox) against brute force.

The IBP prior against its closed form written out in NumPy and against draws of the Indian
buffet's sequential construction; the shared-feature flips against a naive NumPy chain (one
path-enumerating likelihood per candidate, the same uniforms); the unique-feature reversible
jump's ratio against its terms computed with SciPy densities and path enumeration, and its
stationary law against the closed-form law of a tiny model (many vmapped chains).
"""

from __future__ import annotations

import functools
import itertools
from collections import Counter

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from bphmm_helpers import brute_loglik, random_state
from scipy import special, stats

from hrcjax.hmm import bphmm
from hrcjax.hmm.bphmm import toolbox
from hrcjax.hmm.bphmm.emissions import DIAG
from hrcjax.hmm.bphmm.ffbs import CHAIN_AXIS, Passes, emission_logliks, loglik_all
from hrcjax.hmm.bphmm.model import check_prior
from hrcjax.hmm.bphmm.sampler import make_data


def _data(x, mask, prior):
    return make_data(jnp.asarray(x, jnp.float32), jnp.asarray(mask), jnp.ones(x.shape[-1], bool),
                     prior, 2)


def _chains(fn):
    """``fn(key, *args)`` jitted and vmapped over keys as the sampler's chain axis."""
    return jax.jit(lambda keys, *args: jax.vmap(lambda k: fn(k, *args),
                                                axis_name=CHAIN_AXIS)(keys))


# --------------------------------------------------------------------------------------------
# the IBP prior


def _ibp_reference(f, gamma, c):
    f = f[:, f.any(0)]
    n = f.shape[0]
    m = f.sum(0)
    hist = Counter(tuple(col) for col in f.T.tolist())
    return (f.shape[1] * np.log(gamma * c) - gamma * sum(c / (c + i) for i in range(n))
            + special.betaln(m, n - m + c).sum() - sum(special.gammaln(k + 1)
                                                       for k in hist.values()))


_ibp = jax.jit(toolbox.ibp_log_prob)


def test_ibp_log_prob_equals_the_closed_form():
    rng = np.random.default_rng(0)
    for gamma, c in ((2.0, 1.0), (0.7, 3.5), (5.0, 0.2)):
        for _ in range(4):
            f = rng.uniform(size=(3, 6)) < 0.4
            f[:, 4] = f[:, 1]  # repeated histories
            f[:, 5] = False  # a free slot
            np.testing.assert_allclose(_ibp(f, gamma, c), _ibp_reference(f, gamma, c),
                                       rtol=1e-5, atol=1e-5)
    # the column order is irrelevant
    f = rng.uniform(size=(3, 6)) < 0.5
    np.testing.assert_allclose(_ibp(f, 1.3, 0.9), _ibp(f[:, ::-1], 1.3, 0.9), rtol=1e-6)


def test_ibp_log_prob_is_the_law_of_the_indian_buffet():
    # the two-parameter buffet: customer i takes dish k with probability m_k / (c + i - 1)
    # and Poisson(gamma c / (c + i - 1)) new dishes; classes = multisets of column histories
    rng = np.random.default_rng(1)
    gamma, c, n, draws = 1.2, 0.7, 3, 20000
    seen = Counter()
    for _ in range(draws):
        cols = []
        for i in range(n):
            cols = [col + [int(rng.uniform() < sum(col) / (c + i))] for col in cols]
            cols += [[0] * i + [1] for _ in range(rng.poisson(gamma * c / (c + i)))]
        seen[tuple(sorted(tuple(col) for col in cols))] += 1
    for cls, count in seen.most_common(12):
        f = np.zeros((n, 6), bool)
        f[:, :len(cls)] = np.array(cls, bool).T.reshape(n, -1)
        p = float(np.exp(_ibp(f, gamma, c)))
        se = np.sqrt(p * (1 - p) / draws)
        assert abs(count / draws - p) < 4.5 * se + 1e-4, (cls, count / draws, p)


def test_ibp_conditionals_are_the_moves_prior_odds():
    gamma, c, n = 1.7, 0.8, 3
    lam = gamma * c / (c + n - 1)
    np.testing.assert_allclose(toolbox.unique_rate(gamma, c, n), lam, rtol=1e-6)
    f = np.array([[1, 1, 0, 1, 0, 0], [1, 0, 1, 0, 0, 0], [0, 1, 1, 0, 0, 0]], bool)
    # one more feature unique to recording 0 (which has u = 1): Poisson ratio lam / (u + 1)
    g = f.copy()
    g[0, 4] = True
    np.testing.assert_allclose(_ibp(g, gamma, c) - _ibp(f, gamma, c), np.log(lam / 2),
                               rtol=1e-5)
    # f_ik of a feature others use: odds m / (N + c - 1 - m) in the labelled form
    # (left-ordered probability times prod_h K_h!)
    def labelled(h):
        return float(_ibp(h, gamma, c)) + sum(special.gammaln(k + 1) for k in Counter(
            tuple(col) for col in h[:, h.any(0)].T.tolist()).values())

    for i, k in itertools.product(range(n), range(3)):
        m = f[:, k].sum() - f[i, k]
        if m == 0:
            continue
        on, off = f.copy(), f.copy()
        on[i, k], off[i, k] = True, False
        np.testing.assert_allclose(labelled(on) - labelled(off),
                                   np.log(m / (n + c - 1 - m)), rtol=1e-4, atol=1e-5)


# --------------------------------------------------------------------------------------------
# shared flips


def _naive_shared_flips(draws, x, lengths, feats, st, num):
    """The sequential chain, one brute-force likelihood per candidate."""
    n, el = feats.shape
    c0 = float(st.beta)

    @functools.cache
    def lik(i, f):
        return brute_loglik(x[i, :lengths[i]].astype(np.float64), np.array(f, bool), st, i)

    f = feats.copy()
    acc = prop = 0
    margin = np.inf
    order, slot_u, log_u = (np.asarray(a, np.float64) for a in draws)
    for i in order.astype(int):
        m_oth = f.sum(0) - f[i]
        shared = m_oth > 0
        cand = np.argsort(np.where(shared, slot_u[i], 2.0), kind="stable")[:num]
        for j, k in enumerate(cand):
            if not shared[k]:
                continue
            prop += 1
            new = f[i].copy()
            new[k] = ~new[k]
            if not new.any():
                continue
            odds = np.log(m_oth[k]) - np.log(n + c0 - 1 - m_oth[k])
            r = lik(i, tuple(new)) - lik(i, tuple(f[i])) + (odds if new[k] else -odds)
            margin = min(margin, abs(log_u[i, j] - r))
            if log_u[i, j] < r:
                f[i] = new
                acc += 1
    liks = [lik(i, tuple(f[i])) for i in range(n)]
    return f, np.array(liks), acc / max(prop, 1), margin


def test_shared_flips_equal_the_naive_sequential_chain():
    rng = np.random.default_rng(3)
    n, t, el, num = 3, 4, 4, 3
    feats = np.array([[1, 1, 0, 1], [1, 0, 1, 0], [0, 1, 1, 0]], bool)
    st = random_state(rng, n, el, 1, feats)
    st = st._replace(beta=jnp.float32(0.6))
    x = rng.normal(0, 1.5, (n, t, 1)).astype(np.float32)
    lengths = np.array([4, 3, 4])
    mask = np.arange(t)[None] < lengths[:, None]
    x = np.where(mask[..., None], x, 0.0).astype(np.float32)
    data = _data(x, mask, check_prior(bphmm.BPHMMPrior()))
    lik0 = jnp.asarray([brute_loglik(x[i, :lengths[i]].astype(np.float64), feats[i], st, i)
                        for i in range(n)], jnp.float32)
    keys = jax.random.split(jax.random.key(4), 8)
    plans = (Passes(el), Passes(2, bphmm.length_buckets_of(lengths, 2)))
    runs = [_chains(lambda k, p=p: toolbox.shared_flips(k, st, data, lik0, p,
                                                          max_candidates=num))(keys)
            for p in plans]
    rates = []
    for c, key in enumerate(keys):
        draws = toolbox.shared_flip_draws(key, n, el, num, jnp.float32)
        f_ref, lik_ref, rate_ref, margin = _naive_shared_flips(draws, x, lengths, feats, st,
                                                               num)
        assert margin > 1e-3  # no test decided by rounding
        rates.append(rate_ref)
        for f, lik, rate, _ in runs:
            np.testing.assert_array_equal(f[c], f_ref)
            np.testing.assert_allclose(lik[c], lik_ref, rtol=1e-4)
            np.testing.assert_allclose(rate[c], rate_ref, rtol=1e-5)
    assert 0 < np.mean(rates) < 1  # flips were accepted and rejected
    assert int(np.asarray(runs[0][3]).sum()) == 0
    assert int(np.asarray(runs[1][3]).sum()) > 0  # compact passes over cap 2 did overflow


# --------------------------------------------------------------------------------------------
# unique features: the reversible-jump ratio


def _nig_logpdf(mu, v, m, k, a, b):
    return stats.norm.logpdf(mu, m, np.sqrt(v / k)) + stats.invgamma.logpdf(v, a, scale=b)


def _nig_post(xw, pr):
    n = xw.size
    k = pr.kappa0 + n
    if n == 0:
        return pr.mu0, pr.kappa0, pr.a0, pr.b0
    m = (pr.kappa0 * pr.mu0 + xw.sum()) / k
    b = pr.b0 + 0.5 * ((xw - xw.mean()) ** 2).sum() + pr.kappa0 * n * (
        xw.mean() - pr.mu0) ** 2 / (2 * k)
    return m, k, pr.a0 + n / 2, b


def test_unique_rj_ratio_and_move_equal_brute_force():
    rng = np.random.default_rng(5)
    n, t, el = 2, 4, 4
    feats = np.array([[1, 0, 0, 0], [1, 1, 0, 0]], bool)  # u = 0 and u = 1
    st = random_state(rng, n, el, 1, feats)._replace(gamma=jnp.float32(1.5),
                                                    beta=jnp.float32(0.8))
    pr = bphmm.BPHMMPrior(kappa0=0.5, a0=3.0, b0=0.6)
    prc = check_prior(pr)
    x = rng.normal(0, 1.5, (n, t, 1)).astype(np.float32)
    lengths = np.array([4, 1])
    mask = np.arange(t)[None] < lengths[:, None]
    x = np.where(mask[..., None], x, 0.0).astype(np.float32)
    data = _data(x, mask, prc)
    wl = (2, 3)
    lik0 = loglik_all(emission_logliks(st.means, st.variances, data.x, data.fmask), data.mask,
                      st.features, st.eta)
    keys = jax.random.split(jax.random.key(6), 2000)

    def one(k):  # the proposal, its ratios (full and compact passes) and the move
        p = toolbox.unique_rj_proposal(k, st, data, prc, DIAG, wl)
        ratios = [toolbox.unique_rj_log_ratios(st, data, lik0, p, plan)[0]
                  for plan in (Passes(el), Passes(2))]
        moved = toolbox.unique_rj(k, st, data, lik0, prc, DIAG, plan=Passes(el),
                                  window_lengths=wl)
        return p, ratios, moved[:2]

    props, got, moved = _chains(one)(keys)
    # the window: length uniform on {2, 3} capped at T_i, start uniform among the valid ones
    ln, sn = np.asarray(props.length), np.asarray(props.start)
    assert set(ln[:, 1]) == {1} and set(sn[:, 1]) == {0}
    cells = Counter(zip(ln[:, 0].tolist(), sn[:, 0].tolist(), strict=True))
    want = {(2, s): 1 / 6 for s in range(3)} | {(3, s): 1 / 4 for s in range(2)}
    assert set(cells) == set(want)
    obs = np.array([cells[k] for k in want])
    assert stats.chisquare(obs, np.array(list(want.values())) * len(keys)).pvalue > 1e-3
    # birth / death choice: a death needs a unique feature (recording 1 has one)
    birth = np.asarray(props.birth)
    assert not np.asarray(props.death)[:, 0].any()
    np.testing.assert_array_equal(np.asarray(props.death)[:, 1], ~birth[:, 1])

    lam = 1.5 * 0.8 / (0.8 + n - 1)
    few = jax.tree_util.tree_map(lambda a: a[:12], props)
    x64 = x.astype(np.float64)
    n_acc = 0
    for c in range(12):
        p = jax.tree_util.tree_map(lambda a, c=c: np.asarray(a[c], np.float64), few)
        for i in range(n):
            cur = brute_loglik(x64[i, :lengths[i]], feats[i], st, i)
            xw = x64[i, int(p.start[i]):int(p.start[i] + p.length[i]), 0]
            slot = int(p.slot[i])
            new = feats[i].copy()
            new[slot] = ~new[slot]
            mu, v = p.means[i, 0], p.variances[i, 0]
            lp = _nig_logpdf(mu, v, pr.mu0, pr.kappa0, pr.a0, pr.b0)
            lq = np.logaddexp(lp, _nig_logpdf(mu, v, *_nig_post(xw, pr))) - np.log(2)
            u = feats[i].sum() - 1 if i == 1 else 0
            if p.birth[i]:  # evaluated in the recording's first unused slot
                assert slot == np.flatnonzero(~feats[i])[0]
                eta = np.asarray(st.eta, np.float64).copy()
                eta[i, slot, :] = p.eta_out[i]
                eta[i, :, slot] = p.eta_in[i]
                eta[i, slot, slot] = p.eta_self[i]
                born = st._replace(means=st.means.at[slot, 0].set(mu),
                                   variances=st.variances.at[slot, 0].set(v), eta=eta)
                want = (brute_loglik(x64[i, :lengths[i]], new, born, i) - cur
                        + np.log(lam / (u + 1)) + lp - lq)
            else:  # recording 1: death of its unique slot 1; recording 0: no move
                assert (i == 1 and slot == 1) or not p.death[i]
                want = (brute_loglik(x64[i, :lengths[i]], new, st, i) - cur
                        + np.log(u / lam) + lq - lp) if p.death[i] else -np.inf
            for ratio in got:
                np.testing.assert_allclose(ratio[c, i], want, rtol=1e-4, atol=1e-3)
            # the move: accepted iff log u < ratio; the new state's likelihood is brute force
            accept = p.log_u[i] < want
            n_acc += accept
            f_c = np.asarray(moved[0].features[c])
            if not accept:
                np.testing.assert_array_equal(f_c[i], feats[i])
                continue
            st_c = jax.tree_util.tree_map(lambda a, c=c: a[c], moved[0])
            np.testing.assert_allclose(moved[1][c, i], brute_loglik(x64[i, :lengths[i]],
                                                                   f_c[i], st_c, i),
                                       rtol=1e-4, atol=1e-4)
            if p.birth[i]:  # into a free slot (2 or 3), theta' there
                k = int(np.flatnonzero(f_c[i] & ~feats[i])[0])
                assert k in (2, 3) and f_c.sum(0)[k] == 1
                np.testing.assert_allclose(st_c.means[k, 0], mu, rtol=1e-6)
            else:
                assert not f_c[:, 1].any()
    assert 0 < n_acc < 24


@pytest.mark.parametrize("order", ["birth_first", "death_first"])
def test_unique_rj_round_runs_the_recordings_in_order(monkeypatch, order):
    # L = 4 slots all in use (slot 0 shared, slots 1-3 unique to recordings 0-2); every
    # proposed move is accepted. In order, a birth finds no free slot and is refused unless
    # an earlier recording's death freed one; the death is applied either way.
    rng = np.random.default_rng(3)
    n, el = 3, 4
    feats = np.zeros((n, el), bool)
    feats[:, 0] = True
    feats[[0, 1, 2], [1, 2, 3]] = True
    st = random_state(rng, n, el, 1, feats)
    b, d = (0, 1) if order == "birth_first" else (1, 0)  # the birth's and the death's recording
    birth = np.zeros(n, bool)
    birth[[b, 2]] = True
    death = np.zeros(n, bool)
    death[d] = True
    prop = toolbox.RJProposal(
        birth=jnp.asarray(birth), death=jnp.asarray(death),
        slot=jnp.asarray(np.where(death, [1, 2, 3], el), jnp.int32),
        num_unique=jnp.ones(n, jnp.int32), means=jnp.asarray([[7.0], [8.0], [9.0]]),
        variances=jnp.full((n, 1), 0.5), log_pq=jnp.zeros(n), eta_self=jnp.full(n, 4.0),
        eta_out=jnp.full((n, el), 2.0), eta_in=jnp.full((n, el), 3.0),
        prior_means=jnp.asarray([[-7.0], [-8.0], [-9.0]]), prior_variances=jnp.ones((n, 1)),
        start=jnp.zeros(n, jnp.int32), length=jnp.ones(n, jnp.int32),
        log_u=jnp.full(n, -1.0))
    lik_new = jnp.asarray([-1.0, -2.0, -3.0])
    monkeypatch.setattr(toolbox, "unique_rj_proposal", lambda *a: prop)
    monkeypatch.setattr(toolbox, "unique_rj_log_ratios",
                        lambda *a: (jnp.zeros(n), lik_new, jnp.asarray(False)))
    x = np.zeros((n, 1, 1), np.float32)
    data = _data(x, np.ones((n, 1), bool), check_prior(bphmm.BPHMMPrior()))
    new, lik, births, deaths, refused, _ = toolbox.unique_rj(
        jax.random.key(0), st, data, jnp.zeros(n), check_prior(bphmm.BPHMMPrior()), DIAG,
        plan=Passes(el))
    f = np.asarray(new.features)
    freed = 1 + d  # the slot of recording d's unique feature
    assert not f[d, freed] and int(deaths) == 1
    np.testing.assert_allclose(np.asarray(new.eta)[d, freed, freed], 4.0)
    if order == "birth_first":
        # recording 0's birth finds no slot; recording 2's takes the one recording 1 freed
        assert (int(births), int(refused)) == (1, 1)
        np.testing.assert_array_equal(f[0], feats[0])
        assert f[2, freed] and f[:, freed].sum() == 1
        np.testing.assert_allclose(np.asarray(new.means)[freed], [9.0])
        np.testing.assert_allclose(np.asarray(lik), [0.0, -2.0, -3.0])
    else:
        # recording 1's birth takes the slot recording 0 freed; recording 2's finds none
        assert (int(births), int(refused)) == (1, 1)
        assert f[1, freed] and f[:, freed].sum() == 1
        np.testing.assert_array_equal(f[2], feats[2])
        np.testing.assert_allclose(np.asarray(new.means)[freed], [8.0])
        np.testing.assert_allclose(np.asarray(lik), [-1.0, -2.0, 0.0])
    # every other slot keeps its parameters
    keep = [k for k in range(el) if k != freed]
    np.testing.assert_array_equal(np.asarray(new.means)[keep], np.asarray(st.means)[keep])


# --------------------------------------------------------------------------------------------
# unique features: the stationary law of a tiny model


_STEPS, _CHAINS = 120, 2000


@functools.cache
def _rj_chains():
    def chain(key, st, data, prior):
        lik = loglik_all(emission_logliks(st.means, st.variances, data.x, data.fmask),
                         data.mask, st.features, st.eta)

        def step(carry, k):
            s, lk = carry
            s, lk, b, d, ns, _ = toolbox.unique_rj(k, s, data, lk, prior, DIAG,
                                                   plan=Passes(s.features.shape[1]))
            return (s, lk), jnp.stack([b, d, ns])

        (s, lk), counts = jax.lax.scan(step, (st, lik), jax.random.split(key, _STEPS))
        return s, lk, counts.sum(0)

    return jax.jit(jax.vmap(chain, in_axes=(0, None, None, None), axis_name=CHAIN_AXIS))


def _law(weights):
    """Normalised law over the (u_0, u_1) cells with u_0 + u_1 <= 3."""
    cells = [(a, b) for a in range(4) for b in range(4) if a + b <= 3]
    w = np.array([weights(a, b) for a, b in cells])
    return cells, w / w.sum()


@pytest.mark.integration
def test_unique_rj_leaves_the_model_law_invariant():
    # N = 2, L = 4, T = 1: slot 0 shared by both recordings; the other 3 slots are the
    # capacity for unique features (u_0 + u_1 <= 3, binding, so rounds with too many births
    # are rejected). Likelihood off (no valid step: q = prior): u_i ~ Poisson(lam) jointly
    # truncated. With one step x_i, uniform initial state: p(x_i | u, theta) = (N(x_i;
    # theta_s) + sum_j N(x_i; theta_j)) / (u + 1), whose prior expectation is (a_i + u m_i) /
    # (u + 1) (m_i: the NIG prior predictive density, a Student t), so u has law
    # Poisson(lam) * (a_i + u m_i) / (u + 1), and the data-driven proposal must keep it.
    rng = np.random.default_rng(7)
    n, el = 2, 4
    feats = np.zeros((n, el), bool)
    feats[:, 0] = True
    gamma, c = 3.0, 1.0
    lam = gamma * c / (c + n - 1)
    pr = bphmm.BPHMMPrior(mu0=0.0, kappa0=0.3, a0=2.0, b0=1.0)
    prc = check_prior(pr)
    st = random_state(rng, n, el, 1, feats)._replace(
        gamma=jnp.float32(gamma), beta=jnp.float32(c),
        means=jnp.asarray([[0.8], [0.0], [0.0], [0.0]], jnp.float32),
        variances=jnp.asarray([[0.5], [1.0], [1.0], [1.0]], jnp.float32))
    xs = np.array([[[-1.0]], [[0.5]]], np.float32)
    keys = jax.random.split(jax.random.key(8, impl="rbg"), _CHAINS)
    run = _rj_chains()
    scale = np.sqrt(pr.b0 * (1 + pr.kappa0) / (pr.a0 * pr.kappa0))
    a = stats.norm.pdf(xs[:, 0, 0], 0.8, np.sqrt(0.5))
    m = stats.t.pdf(xs[:, 0, 0], 2 * pr.a0, pr.mu0, scale)
    pois = lambda u: lam ** u / special.factorial(u)  # noqa: E731
    for observed in (False, True):
        data = _data(xs, np.full((n, 1), observed), prc)
        s, lik, counts = run(keys, st, data, prc)
        f = np.asarray(s.features)
        uniq = f & (f.sum(1, keepdims=True) == 1)
        u = uniq.sum(-1)  # (C, N)
        if observed:
            cells, law = _law(lambda u0, u1: pois(u0) * pois(u1) * (a[0] + u0 * m[0]) / (
                u0 + 1) * (a[1] + u1 * m[1]) / (u1 + 1))
        else:
            cells, law = _law(lambda u0, u1: pois(u0) * pois(u1))
        emp = Counter(map(tuple, u.tolist()))
        assert set(emp) <= set(cells)
        obs = np.array([emp[k] for k in cells])
        assert stats.chisquare(obs, law * _CHAINS).pvalue > 1e-3, (observed, obs, law)
        # NPBayesHMM's extra move-choice factor would give lam^u / (u!)^2 per recording
        _, alt = _law(lambda u0, u1: pois(u0) * pois(u1) / special.factorial(u0)
                      / special.factorial(u1))
        if not observed:
            assert stats.chisquare(obs, alt * _CHAINS).pvalue < 1e-8
        counts = np.asarray(counts).sum(0)
        assert counts[1] > 0.05 * _CHAINS * _STEPS  # deaths are accepted
        assert counts[2] > 0  # rounds with more accepted births than free slots happened
        if observed:
            # theta of recording 0's unique feature given u_0 = 1: a_0 p(theta) + m_0
            # p(theta | x_0) normalised, so E mu = (a_0 mu0 + m_0 mu_post) / (a_0 + m_0)
            one = u[:, 0] == 1
            k = np.argmax(uniq[one, 0], -1)
            mus = np.asarray(s.means)[one][np.arange(one.sum()), k, 0]
            mu_post = (pr.kappa0 * pr.mu0 + xs[0, 0, 0]) / (pr.kappa0 + 1)
            want = (a[0] * pr.mu0 + m[0] * mu_post) / (a[0] + m[0])
            assert abs(mus.mean() - want) < 5 * mus.std() / np.sqrt(mus.size)
