"""Metropolis-Hastings moves of the BP-HMM's feature matrix: flips, births and deaths.

Gibbs steps 5 and 6 of the sampler (thesis Sec 3.4.2, the model of Eq 3.1): flips of ``f_ik``
with ``z`` marginalised (:func:`flip_moves`, the ratio of one flip :func:`flip_log_ratio_one`),
and birth / death rounds on slots picked by exactly one recording, with the data-driven birth
proposal over windows of the recording (:func:`birth_windows`, :func:`birth_moves`, the ratio
:func:`birth_death_ratio`). Each runs on full forward passes or on the compact ones of
:mod:`hrcjax.hmm.bphmm.ffbs`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax
from jax.scipy.special import logsumexp

from hrcjax.hmm.bphmm.conjugate import (
    betaln,
    cdf_index,
    emission_posterior,
    log_prior_theta,
    nig_logpdf,
    nig_sample,
    prior_nig,
    sample_log_beta,
    uniforms,
)
from hrcjax.hmm.bphmm.ffbs import (
    Passes,
    batch_logliks,
    emission_logliks,
    loglik_all,
    loglik_one,
)
from hrcjax.hmm.bphmm.model import Array, BPHMMPrior, BPHMMState, NIGPosterior, SamplerData

__all__ = [
    "flip_log_ratio_one",
    "birth_windows",
    "flip_moves",
    "birth_moves",
    "birth_death_ratio",
]

# --------------------------------------------------------------------------------------------
# log ratios and the birth proposal


def flip_log_ratio_one(ll: Array, mask: Array, features: Array, eta: Array, k: Array,
                       log_b: Array, log1m_b: Array, cur: Array) -> tuple[Array, Array]:
    """Log MH ratio of flipping ``f_ik`` (one recording: ll (T, L), mask (T,), features (L,),
    eta (L, L); ``log_b, log1m_b`` (L,); ``cur`` its current marginal log-likelihood); returns
    ``(log_ratio, loglik_new)``; -inf when no primitive would be left."""
    new = features ^ (jnp.arange(features.shape[-1]) == k)
    lik = loglik_one(ll, mask, new, eta)
    on = new[k]
    prior = jnp.where(on, log_b[k] - log1m_b[k], log1m_b[k] - log_b[k])
    ratio = jnp.where(new.any(), lik - cur + prior, -jnp.inf)
    return ratio, lik


def _log_beta_fn_ratio(a: Array, beta: Array, n: int) -> Array:
    """``log B(a + 1, beta + N - 1) - log B(a, beta + N)`` (birth of a slot nobody uses)."""
    return betaln(a + 1.0, beta + n - 1.0) - betaln(a, beta + n)


def birth_windows(x: Array, mask: Array, width: int, prior: BPHMMPrior
                  ) -> tuple[NIGPosterior, Array]:
    """The birth proposal's windows: each recording of x (N, T, D), mask (N, T) cut into
    ``W = ceil(T / width)`` windows of ``width`` steps; returns the NIG posterior of each
    window's steps (fields (N, W, D)) and whether the window has a valid step (N, W) bool."""
    n, t, d = x.shape
    w = -(-t // width)
    pad = w * width - t
    xp = jnp.pad(x, ((0, 0), (0, pad), (0, 0))).reshape(n, w, width, d)
    mp = jnp.pad(mask, ((0, 0), (0, pad))).reshape(n, w, width)
    mf = mp.astype(x.dtype)[..., None]
    cnt = mp.sum(-1).astype(x.dtype)
    post = emission_posterior(cnt, (xp * mf).sum(2), (xp * xp * mf).sum(2), prior)
    return post, cnt > 0


def _log_q(theta_mu: Array, theta_v: Array, post: NIGPosterior, ok: Array, fmask: Array
           ) -> Array:
    """Birth proposal density of one recording: mixture over its windows. theta (D,)."""
    lp = jnp.sum(jnp.where(fmask, nig_logpdf(theta_mu[None], theta_v[None], post), 0.0), -1)
    lp = jnp.where(ok, lp, -jnp.inf)
    return logsumexp(lp) - jnp.log(jnp.maximum(ok.sum(), 1).astype(lp.dtype))


# --------------------------------------------------------------------------------------------
# the sampler's moves (steps 5 and 6)


def flip_moves(key: Array, st: BPHMMState, ll: Array | None, data: SamplerData, lik: Array,
               num_moves: int, plan: Passes) -> tuple[Array, Array, Array, Array]:
    """Step 5: ``num_moves`` MH flips per recording (batched over recordings); ``ll`` (N, T, L)
    for full passes, None for compact ones (``plan.cap < L``). Returns the features, their
    marginal log-likelihoods, the acceptance rate and the number of overflowed passes."""
    n, el = st.features.shape
    u = uniforms(key, (n, el + num_moves), lik.dtype)
    order = jnp.argsort(u[:, :el], -1)[:, :num_moves]  # (N, M) random slots, no repeats
    logu = jnp.log(u[:, el:]).T
    if plan.cap < el:
        return _flip_moves_compact(st, data, lik, order, logu, plan)
    flip = jax.vmap(flip_log_ratio_one, in_axes=(0, 0, 0, 0, 0, None, None, 0))

    def step(carry: tuple[Array, Array, Array], xs: tuple[Array, Array]
             ) -> tuple[tuple[Array, Array, Array], None]:
        f, cur, acc_n = carry
        ks, lu = xs
        ratio, new_lik = flip(ll, data.mask, f, st.eta, ks, st.log_b, st.log1m_b, cur)
        acc = lu < ratio
        f = jnp.where(acc[:, None], f ^ (jnp.arange(el)[None] == ks[:, None]), f)
        return (f, jnp.where(acc, new_lik, cur), acc_n + acc.sum()), None

    (f, lik, acc_n), _ = lax.scan(step, (st.features, lik, jnp.int32(0)), (order.T, logu))
    return f, lik, acc_n.astype(ll.dtype) / max(num_moves * n, 1), jnp.int32(0)


def _flip_moves_compact(st: BPHMMState, data: SamplerData, lik: Array, order: Array,
                        logu: Array, plan: Passes) -> tuple[Array, Array, Array, Array]:
    """:func:`flip_moves` with compact forward passes (the same proposals and ratios)."""
    n, el = st.features.shape
    rows = jnp.arange(n)

    def step(carry: tuple[Array, Array, Array, Array], xs: tuple[Array, Array]
             ) -> tuple[tuple[Array, Array, Array, Array], None]:
        f, cur, acc_n, n_over = carry
        ks, lu = xs
        new = f ^ (jnp.arange(el)[None] == ks[:, None])
        new_lik, over = batch_logliks(data, new, st.eta, st.means, st.variances, plan)
        lb, l1b = st.log_b[ks], st.log1m_b[ks]
        prior = jnp.where(new[rows, ks], lb - l1b, l1b - lb)
        ratio = jnp.where(new.any(-1), new_lik - cur + prior, -jnp.inf)
        acc = lu < ratio
        f = jnp.where(acc[:, None], new, f)
        return (f, jnp.where(acc, new_lik, cur), acc_n + acc.sum(),
                n_over + over.astype(jnp.int32)), None

    init = (st.features, lik, jnp.int32(0), jnp.int32(0))
    (f, lik, acc_n, n_over), _ = lax.scan(step, init, (order.T, logu))
    return f, lik, acc_n.astype(lik.dtype) / max(order.shape[1] * n, 1), n_over


def birth_moves(key: Array, st: BPHMMState, ll: Array | None, data: SamplerData, lik: Array,
                prior: BPHMMPrior, plan: Passes
                ) -> tuple[BPHMMState, Array | None, Array, Array, Array, Array]:
    """Step 6, one round: births / deaths on slots picked by exactly one recording (``ll``
    None with compact passes, ``plan.cap < L``)."""
    n, el = st.features.shape
    ks = jax.random.split(key, 6)
    u = uniforms(ks[0], (3, n), lik.dtype)
    picks = jnp.minimum((u[0] * el).astype(jnp.int32), el - 1)
    claims = jax.ops.segment_sum(jnp.ones((n,), jnp.int32), picks, el)
    alone = claims[picks] == 1
    m = st.features.sum(0)
    f_own = st.features[jnp.arange(n), picks]
    birth = alone & (m[picks] == 0)
    death = alone & (m[picks] == 1) & f_own
    # proposals: birth from a random window's NIG posterior, death from the prior
    w = cdf_index(jnp.cumsum(data.win_ok, -1).astype(lik.dtype), u[1])  # (N,) valid window
    wpost = jax.tree_util.tree_map(lambda a: a[jnp.arange(n), w], data.win_post)  # (N, D)
    both = jax.tree_util.tree_map(lambda w_, p_: jnp.stack([w_, p_]), wpost,
                                  prior_nig(prior, wpost.m.shape))
    (mu_b, mu_d), (v_b, v_d) = nig_sample(ks[2], both)
    mu_new = jnp.where(birth[:, None], mu_b, mu_d)
    v_new = jnp.where(birth[:, None], v_b, v_d)
    ratio, lik_new, col, f_new, onehot, a, over = birth_death_ratio(
        st, ll, data, lik, picks, birth, mu_new, v_new, prior, plan)
    ok = (birth | death) & f_new.any(-1)
    acc = ok & (jnp.log(u[2]) < ratio)
    # b_k of the moved slot from its conditional given the new column of F
    lb, l1b = sample_log_beta(ks[5], jnp.where(birth, a + 1.0, a),
                              jnp.where(birth, st.beta + n - 1.0, st.beta + n))
    tgt = jnp.where(acc, picks, el)  # out of range: dropped
    st = st._replace(
        features=jnp.where(acc[:, None], f_new, st.features),
        means=st.means.at[tgt].set(mu_new, mode="drop"),
        variances=st.variances.at[tgt].set(v_new, mode="drop"),
        log_b=st.log_b.at[tgt].set(lb, mode="drop"),
        log1m_b=st.log1m_b.at[tgt].set(l1b, mode="drop"),
    )
    if ll is not None:
        ll = jnp.where((acc & birth)[:, None, None] & onehot[:, None, :], col[:, :, None], ll)
    lik = jnp.where(acc, lik_new, lik)
    return st, ll, lik, (acc & birth).sum(), (acc & death).sum(), over.astype(jnp.int32)


def birth_death_ratio(st: BPHMMState, ll: Array | None, data: SamplerData, lik: Array,
                      picks: Array, birth: Array, mu_new: Array, v_new: Array,
                      prior: BPHMMPrior, plan: Passes | None = None
                      ) -> tuple[Array, Array, Array | None, Array, Array, Array, Array]:
    """Log acceptance ratio of moving slot ``picks[i]`` in recording ``i`` (a birth where
    ``birth``, else a death) with proposed ``theta' = (mu_new, v_new)`` (N, D); returns
    ``(ratio, new marginal log-likelihoods, the new emission columns (N, T) (None with compact
    passes), new features, one-hot slots, a = gamma beta / L, overflowed)``. Full passes on
    ``ll`` (N, T, L) unless ``plan.cap < L`` (compact passes; ``ll`` unused)."""
    n, el = st.features.shape
    mu_old, v_old = st.means[picks], st.variances[picks]
    log_q = jax.vmap(jax.vmap(_log_q, in_axes=(0, 0, None, None, None)),
                     in_axes=(0, 0, 0, 0, None))
    mus, vs = jnp.stack([mu_new, mu_old], 1), jnp.stack([v_new, v_old], 1)  # (N, 2, D)
    lq_new, lq_old = log_q(mus, vs, data.win_post, data.win_ok, data.fmask).T
    lp_new, lp_old = log_prior_theta(mus, vs, prior, data.fmask).T
    a = st.gamma * st.beta / el
    lbr = _log_beta_fn_ratio(a, st.beta, n)
    onehot = jnp.arange(el)[None] == picks[:, None]  # (N, L)
    f_new = st.features ^ onehot
    if plan is not None and plan.cap < el:
        # the proposed theta' in the slot, per recording
        put = (birth[:, None] & onehot)[..., None]
        lik_new, over = batch_logliks(data, f_new, st.eta,
                                      jnp.where(put, mu_new[:, None], st.means[None]),
                                      jnp.where(put, v_new[:, None], st.variances[None]),
                                      plan)
        col = None
    else:
        # new likelihoods: births replace the emission column of the slot
        def column(mu: Array, v: Array, x: Array) -> Array:
            return emission_logliks(mu[None], v[None], x, data.fmask)[:, 0]

        col = jax.vmap(column)(mu_new, v_new, data.x)  # (N, T)
        ll_new = jnp.where(birth[:, None, None] & onehot[:, None, :], col[:, :, None], ll)
        lik_new = loglik_all(ll_new, data.mask, f_new, st.eta)
        over = jnp.asarray(False)
    ratio = jnp.where(birth, lik_new - lik + lbr + lp_new - lq_new,
                      lik_new - lik - lbr + lq_old - lp_old)
    ratio = jnp.where(f_new.any(-1), ratio, -jnp.inf)
    return ratio, lik_new, col, f_new, onehot, a, over
