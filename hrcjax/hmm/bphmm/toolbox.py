"""NPBayesHMM's feature moves for the BP-HMM: the collapsed beta process, no truncation.

Thesis Sec 3.4.2 learns the motion primitives with the BP-HMM ("We used the implementation made
available online by [94]"): M. C. Hughes's NPBayesHMM sampler. There the inclusion
probabilities ``b`` are integrated out, so the feature matrix F follows the two-parameter
Indian buffet process (IBP) with mass ``gamma`` and concentration ``c`` (the state's ``beta``),
and nothing truncates the number of primitives. Here ``L`` is only the capacity of the arrays:
a slot used by no recording (``m_k = 0``) is free, and the law of F up to the order of its
columns is the IBP given at most ``L`` used columns. This module is that move set, as pure
jittable functions:

* :func:`ibp_log_prob` -- ``log p(F | gamma, c)`` (the target of the gamma / c moves);
* :func:`shared_flips` -- NPBayesHMM's ``sampleSharedFeats``: Metropolis-Hastings flips of
  ``f_ik`` for the features other recordings also use, prior odds ``m_-ik / (N + c - 1 -
  m_-ik)``, ``z`` marginalised; recordings one after the other (the collapsed prior couples
  them), each with its candidate flips speculatively batched (:func:`shared_flips`);
* :func:`unique_rj` -- ``sampleUniqueFeats``: a reversible-jump birth or death of a feature
  only this recording uses, in all recordings at once (given the shared features their unique
  ones are independent: ``Poisson(gamma c / (c + N - 1))`` many each, :func:`unique_rate`).

The moves hold ``theta`` (the state's ``means`` / ``variances``, diagonal (L, D) or full
(L, D, D)) and ``eta`` fixed except in the slot a birth or death changes; they neither read
nor write ``log_b`` / ``log1m_b``. All functions that run compact forward passes (``plan.cap
< L``, :class:`~hrcjax.hmm.bphmm.ffbs.Passes`) must run inside a ``vmap`` over
:data:`~hrcjax.hmm.bphmm.ffbs.CHAIN_AXIS`.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from hrcjax.hmm import checks
from hrcjax.hmm.bphmm.conjugate import betaln, cdf_index, gamma_draw, uniforms
from hrcjax.hmm.bphmm.emissions import EmissionFamily
from hrcjax.hmm.bphmm.ffbs import (
    CHAIN_AXIS,
    Passes,
    active_slots,
    batch_logliks,
    emission_logliks,
    loglik_all,
    loglik_one,
    switch_caps,
)
from hrcjax.hmm.bphmm.model import Array, ArrayLike, BPHMMPrior, BPHMMState, SamplerData

__all__ = [
    "ibp_log_prob",
    "unique_rate",
    "FlipDraws",
    "shared_flip_draws",
    "shared_flips",
    "RJProposal",
    "unique_rj_proposal",
    "unique_rj_log_ratios",
    "unique_rj",
]


def _lead(x: Array, like: Array) -> Array:
    """``x`` (N,) or (N, L) reshaped to broadcast against ``like`` along its leading axes."""
    return x.reshape(x.shape + (1,) * (like.ndim - x.ndim))


# --------------------------------------------------------------------------------------------
# the prior of F


def ibp_log_prob(features: ArrayLike, gamma: ArrayLike, c: ArrayLike) -> Array:
    """``log p(F | gamma, c)`` of the two-parameter Indian buffet process, left-ordered form.

    ``K+ log(gamma c) - gamma sum_{i=1..N} c / (c + i - 1) + sum_{k used} log B(m_k, N - m_k +
    c) - sum_h log K_h!`` with ``K+`` used columns, ``m_k`` recordings using column k and
    ``K_h`` the number of used columns with history (column) ``h``; free columns are ignored.

    Args:
        features: (N, L) bool. gamma: mass. c: concentration (scalars, may be traced).

    Returns:
        Scalar.
    """
    f = jnp.asarray(features).astype(bool)
    n, el = f.shape
    dt = checks.float_dtype()
    gamma, c = jnp.asarray(gamma, dt), jnp.asarray(c, dt)
    ff = f.astype(dt)
    m = ff.sum(0)
    used = m > 0
    harm = jnp.sum(c / (c + jnp.arange(n, dtype=dt)))
    same = (ff.T @ ff + (1.0 - ff).T @ (1.0 - ff)) == n  # (L, L) identical columns
    # sum_h log K_h! = sum over used columns of log(their rank among the identical ones)
    rank = jnp.sum(same & jnp.tril(jnp.ones((el, el), bool)) & used[None, :], -1)
    log_kh = jnp.sum(jnp.where(used, jnp.log(jnp.maximum(rank, 1).astype(dt)), 0.0))
    lb = jnp.where(used, betaln(jnp.maximum(m, 1.0), n - m + c), 0.0)
    return used.sum().astype(dt) * jnp.log(gamma * c) - gamma * harm + lb.sum() - log_kh


def unique_rate(gamma: ArrayLike, c: ArrayLike, n: int) -> Array:
    """``lambda = gamma c / (c + N - 1)``: the Poisson mean of the number of features only one
    recording uses, given the other recordings (the IBP's new dishes of the last customer)."""
    return jnp.asarray(gamma) * c / (c + n - 1.0)


# --------------------------------------------------------------------------------------------
# shared features: sequential MH flips, speculatively batched


class FlipDraws(NamedTuple):
    """The random numbers of one :func:`shared_flips` sweep: ``order`` (N,) int32 the order in
    which the recordings are visited, ``slot_u`` (N, L) uniforms ranking each recording's
    candidate slots (ascending), ``log_u`` (N, C) the log uniforms of its C MH tests."""

    order: Array
    slot_u: Array
    log_u: Array


def shared_flip_draws(key: Array, n: int, el: int, num_candidates: int, dtype) -> FlipDraws:
    """The :class:`FlipDraws` that :func:`shared_flips` draws from ``key`` (one draw)."""
    u = uniforms(key, (n, el + num_candidates + 1), dtype)
    return FlipDraws(jnp.argsort(u[:, -1]).astype(jnp.int32), u[:, :el],
                     jnp.log(u[:, el:el + num_candidates]))


def _bucket_steps(plan: Passes, n: int) -> tuple[tuple[int, ...] | None, np.ndarray | None]:
    """The distinct step counts of ``plan.buckets`` ascending and each recording's index in
    them (None, None without buckets)."""
    if plan.buckets is None:
        return None, None
    steps = tuple(sorted({s for _, s in plan.buckets}))
    rank = np.full(n, -1)
    for idx, s in plan.buckets:
        rank[list(idx)] = steps.index(s)
    if (rank < 0).any() or sum(len(idx) for idx, _ in plan.buckets) != n:
        raise ValueError("plan.buckets must hold every recording exactly once")
    return steps, rank


def _variant_pass(ll_i: Array, mask_i: Array, eta_i: Array, plan: Passes,
                  steps: tuple[int, ...] | None, step_idx: Array | None
                  ) -> Callable[[Array], tuple[Array, Array]]:
    """``fs (C, L) -> (log p(x_i | fs[j], theta, eta_i) (C,), overflowed)`` for one recording
    from its emission log-likelihoods ``ll_i`` (T, L): full masked passes when ``plan.cap >=
    L``, else compact passes over the active slots (:func:`~hrcjax.hmm.bphmm.ffbs.switch_caps`)
    scanning the longest of the chains' current buckets (``steps[step_idx]``)."""
    el = ll_i.shape[-1]
    if plan.cap >= el:
        def full(fs: Array) -> tuple[Array, Array]:
            liks = jax.vmap(loglik_one, in_axes=(None, None, 0, None))(ll_i, mask_i, fs, eta_i)
            return liks, jnp.asarray(False)
        return full

    def compact(fs: Array) -> tuple[Array, Array]:
        def at_cap(cap: int, _: None) -> Array:
            def run(t: int | None) -> Array:
                def one(f: Array) -> Array:
                    idx, ok = active_slots(f, cap)
                    return loglik_one(ll_i[:t][:, idx], mask_i[:t], ok,
                                      eta_i[idx[:, None], idx[None, :]])
                return jax.vmap(one)(fs)
            if steps is None:
                return run(None)
            return lax.switch(step_idx, [partial(run, t) for t in steps])
        return switch_caps(at_cap, fs, plan)
    return compact


def shared_flips(key: Array, st: BPHMMState, data: SamplerData, lik: Array, plan: Passes, *,
                 max_candidates: int | None = None) -> tuple[Array, Array, Array, Array]:
    """NPBayesHMM's shared-feature Metropolis-Hastings sweep over F (thesis Sec 3.4.2).

    The recordings are visited one after the other in a random order (``lax.scan``: the
    collapsed IBP couples them). Recording ``i`` takes up to ``C = max_candidates`` slots that
    another recording uses (``m_-ik > 0``), in a random order drawn without looking at ``f_i``,
    and proposes to flip each once: accepted with probability ``min(1, p(x_i | f_i') / p(x_i |
    f_i) * odds)``, ``odds = m_-ik / (N + c - 1 - m_-ik)`` for switching on and its inverse for
    off (``z`` marginalised by forward passes, ``theta``, ``eta_i`` fixed); a flip that would
    leave the recording without features is rejected. The chain of ``C`` proposals is run
    speculatively: one batched forward pass gives the likelihoods of all ``C`` flips of the
    current ``f_i``; the candidates are tested in order against pre-drawn uniforms and the first
    accepted one is applied, after which the batch is recomputed for the candidates after it
    (a ``lax.while_loop``) -- the same chain as one pass per candidate, in ``1 +`` (accepted
    flips) batched passes.

    Args:
        key: PRNG key. st: :class:`~hrcjax.hmm.bphmm.model.BPHMMState` (``beta`` is ``c``).
        data: :class:`~hrcjax.hmm.bphmm.model.SamplerData`. lik: (N,) the recordings'
            current ``log p(x_i | f_i, theta, eta_i)``.
        plan: static :class:`~hrcjax.hmm.bphmm.ffbs.Passes`; ``plan.cap < L``: compact
            passes (inside a ``vmap`` over ``CHAIN_AXIS``; a bucketed recording's pass scans
            the longest of the chains' current buckets).
        max_candidates: static C, at most L (None: L).

    Returns:
        ``(features (N, L), lik (N,), accept_rate, overflowed)``: the accepted fraction of
        the proposals made (candidates used by another recording) and the number of batched
        passes that ran over more than ``plan.cap`` slots (int32).
    """
    n, el = st.features.shape
    num = el if max_candidates is None else int(max_candidates)
    if not 1 <= num <= el:
        raise ValueError(f"max_candidates must be in [1, L = {el}], got {max_candidates}")
    dt = lik.dtype
    draws = shared_flip_draws(key, n, el, num, dt)
    steps, rank = _bucket_steps(plan, n) if plan.cap < el else (None, None)
    cn = jnp.asarray(n, dt) + st.beta - 1.0
    ar = jnp.arange(num)
    slots = jnp.arange(el)

    def visit(carry: tuple[Array, ...], i: Array) -> tuple[tuple[Array, ...], None]:
        f_all, lik_all, n_acc, n_prop, n_over = carry
        m_oth = f_all.sum(0, dtype=jnp.int32) - f_all[i]
        shared = m_oth > 0
        cand = jnp.argsort(jnp.where(shared, draws.slot_u[i], 2.0))[:num]
        valid = shared[cand]
        mo = m_oth[cand].astype(dt)
        log_on = jnp.log(mo) - jnp.log(cn - mo)  # (C,) prior log odds of switching on
        onehot = cand[:, None] == slots[None]  # (C, L)
        ll_i = emission_logliks(st.means, st.variances, data.x[i], data.fmask)  # (T, L)
        step_idx = None if steps is None else lax.pmax(jnp.asarray(rank)[i], CHAIN_AXIS)
        passes = _variant_pass(ll_i, data.mask[i], st.eta[i], plan, steps, step_idx)
        log_u = draws.log_u[i]

        def body(c: tuple[Array, ...]) -> tuple[Array, ...]:
            f, cur, p, acc_n, over_n = c
            fs = f[None] ^ onehot
            liks, over = passes(fs)
            ratio = liks - cur + jnp.where(fs[ar, cand], log_on, -log_on)
            acc = valid & fs.any(-1) & (ar >= p) & (log_u < ratio)
            hit = acc.any()
            j = jnp.argmax(acc).astype(jnp.int32)
            return (jnp.where(hit, fs[j], f), jnp.where(hit, liks[j], cur),
                    jnp.where(hit, j + 1, num).astype(jnp.int32), acc_n + hit,
                    over_n + over.astype(jnp.int32))

        start = jnp.where(valid.any(), 0, num).astype(jnp.int32)
        f_i, lik_i, _, a, o = lax.while_loop(
            lambda c: c[2] < num, body,
            (f_all[i], lik_all[i], start, jnp.int32(0), jnp.int32(0)))
        return (f_all.at[i].set(f_i), lik_all.at[i].set(lik_i), n_acc + a,
                n_prop + valid.sum(dtype=jnp.int32), n_over + o), None

    init = (st.features, lik, jnp.int32(0), jnp.int32(0), jnp.int32(0))
    (f, lik, n_acc, n_prop, n_over), _ = lax.scan(visit, init, draws.order)
    return f, lik, n_acc.astype(dt) / jnp.maximum(n_prop, 1).astype(dt), n_over


# --------------------------------------------------------------------------------------------
# unique features: reversible-jump births and deaths, all recordings at once


class RJProposal(NamedTuple):
    """One round of :func:`unique_rj` proposals, one per recording (leading axis N).

    Attributes:
        birth: (N,) bool, a birth is proposed. death: (N,) bool, a death is proposed (the
            recording has a unique feature).
        slot: (N,) int32; death: the unique slot to kill; birth: the slot the ratio puts
            the new feature in (the recording's first unused slot, L if it uses all; the
            likelihood does not depend on which).
        num_unique: (N,) int32, ``u_i`` (features only recording ``i`` uses).
        means, variances: (N, D) and (N, D) or (N, D, D); birth: ``theta'``; death: the
            killed feature's ``theta_k``.
        log_pq: (N,) birth: ``log p(theta') - log q(theta')``; death: ``log q(theta_k) - log
            p(theta_k)``.
        eta_self, eta_out, eta_in: (N,), (N, L), (N, L) prior transition weights for the
            new feature's (or the killed slot's) self weight, row and column.
        prior_means, prior_variances: prior draws for a killed slot.
        start, length: (N,) int32, the window of the data-driven proposal.
        log_u: (N,) log uniforms of the acceptance tests.
    """

    birth: Array
    death: Array
    slot: Array
    num_unique: Array
    means: Array
    variances: Array
    log_pq: Array
    eta_self: Array
    eta_out: Array
    eta_in: Array
    prior_means: Array
    prior_variances: Array
    start: Array
    length: Array
    log_u: Array


def unique_rj_proposal(key: Array, st: BPHMMState, data: SamplerData, prior: BPHMMPrior,
                       family: EmissionFamily,
                       window_lengths: tuple[int, int] = (15, 100)) -> RJProposal:
    """The proposals of one :func:`unique_rj` round (thesis Sec 3.4.2).

    Per recording: a birth with probability 1/2, else the death of one of its ``u_i`` unique
    features chosen uniformly (none if ``u_i = 0``). A window of the recording is drawn
    (length uniform on ``window_lengths`` = (lo, hi) capped at the recording's length ``T_i``
    -- the whole recording if ``T_i < lo`` -- and start uniform among the valid ones) and
    ``q = 1/2 prior + 1/2 posterior given the window's steps``; a birth draws ``theta' ~ q``,
    a death evaluates ``q(theta_k)`` (the window is drawn independently of the state, so
    either is a valid proposal). ``family``: the static
    :class:`~hrcjax.hmm.bphmm.emissions.EmissionFamily`; ``window_lengths``: static.
    """
    lo, hi = (int(v) for v in window_lengths)
    if not 1 <= lo <= hi:
        raise ValueError(f"window_lengths must be (lo, hi) with 1 <= lo <= hi, got "
                         f"{window_lengths}")
    n, el = st.features.shape
    t, d = data.x.shape[1:]
    dt = data.x.dtype
    ks = jax.random.split(key, 3)
    u = uniforms(ks[0], (6, n), dt)
    f = st.features
    uniq = f & (f.sum(0) == 1)[None]
    nu = uniq.sum(-1, dtype=jnp.int32)
    birth = u[0] < 0.5
    death = ~birth & (nu > 0)
    k_death = cdf_index(jnp.cumsum(uniq, -1).astype(dt), u[1])
    k_birth = jnp.where(f.all(-1), el, jnp.argmin(f, -1)).astype(jnp.int32)
    # the window: length uniform on [lo, min(hi, T_i)] (T_i if T_i < lo), start uniform
    t_i = data.mask.sum(-1, dtype=jnp.int32)
    span = jnp.minimum(hi, t_i) - lo + 1
    length = jnp.where(t_i >= lo, lo + jnp.minimum((u[2] * span).astype(jnp.int32), span - 1),
                       t_i)
    starts = t_i - length + 1
    start = jnp.minimum((u[3] * starts).astype(jnp.int32), starts - 1)
    tt = jnp.arange(t)[None]
    w = ((tt >= start[:, None]) & (tt < (start + length)[:, None]) & data.mask).astype(dt)
    stats = jax.vmap(lambda x, wi: family.stats_weighted(x[None], wi[None]))(data.x, w)
    post = family.posterior(stats, prior, data.fmask)
    pri = family.prior_params(prior, (n,), d, data.fmask)
    use_post = u[4] < 0.5
    mix = jax.tree_util.tree_map(lambda a, b: jnp.where(_lead(use_post, a), a, b), post, pri)
    both = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), mix, pri)
    mus, vs = family.sample(ks[1], both)  # (2, N, ...): theta' and a prior draw
    mu = jnp.where(_lead(birth, mus[0]), mus[0], st.means[k_death])
    var = jnp.where(_lead(birth, vs[0]), vs[0], st.variances[k_death])
    lp = family.log_density(mu, var, pri, data.fmask)
    lq = jnp.logaddexp(lp, family.log_density(mu, var, post, data.fmask)) - jnp.log(2.0)
    # prior transition weights of the new (or killed) slot: self, row, column
    a = jnp.full((n, 2 * el + 1), prior.alpha, dt).at[:, 0].add(st.kappa)
    g = gamma_draw(ks[2], a)
    return RJProposal(birth, death, jnp.where(birth, k_birth, k_death).astype(jnp.int32), nu,
                      mu, var, jnp.where(birth, lp - lq, lq - lp), g[:, 0], g[:, 1:el + 1],
                      g[:, el + 1:], mus[1], vs[1], start, length, jnp.log(u[5]))


def _put_eta(eta_i: Array, k: Array, self_w: Array, out: Array, inn: Array) -> Array:
    """``eta_i`` (L, L) with row k set to ``out``, column k to ``inn`` and ``eta_kk`` to
    ``self_w`` (unchanged when k = L)."""
    eta_i = eta_i.at[k, :].set(out, mode="drop").at[:, k].set(inn, mode="drop")
    return eta_i.at[k, k].set(self_w, mode="drop")


def unique_rj_log_ratios(st: BPHMMState, data: SamplerData, lik: Array, prop: RJProposal,
                         plan: Passes) -> tuple[Array, Array, Array]:
    """Log acceptance ratios of the :class:`RJProposal` s (N,), the proposed states' marginal
    log-likelihoods (N,) and whether the compact pass overflowed (thesis Sec 3.4.2).

    Birth: ``log p(x_i | f', theta', eta') - log p(x_i | f, theta, eta) + log lambda - log(u_i
    + 1) + log p(theta') - log q(theta')``, with the new feature in ``prop.slot`` and its
    transition weights ``eta'`` (row, column, self weight) prior draws; death: the inverse
    with ``q(theta_k)``; ``-inf`` where no move is proposed or none is possible (a birth in a
    recording that uses all L slots, a death of its last feature). ``lambda``:
    :func:`unique_rate`. Why this is the ratio: see :func:`unique_rj`.
    """
    n, el = st.features.shape
    dt = lik.dtype
    ok_birth = prop.birth & (prop.slot < el)
    move = ok_birth | prop.death
    onehot = (jnp.arange(el)[None] == prop.slot[:, None]) & move[:, None]
    f_new = st.features ^ onehot
    put = onehot & ok_birth[:, None]  # (N, L) the new feature's slot
    eta = jnp.where(ok_birth[:, None, None],
                    jax.vmap(_put_eta)(st.eta, prop.slot, prop.eta_self, prop.eta_out,
                                       prop.eta_in), st.eta)
    if plan.cap < el:
        means = jnp.where(_lead(put, st.means[None]), prop.means[:, None], st.means[None])
        var = jnp.where(_lead(put, st.variances[None]), prop.variances[:, None],
                        st.variances[None])
        lik_new, over = batch_logliks(data, f_new, eta, means, var, plan)
    else:
        ll = emission_logliks(st.means, st.variances, data.x, data.fmask)  # (N, T, L)
        col = jax.vmap(lambda mu, v, x: emission_logliks(mu[None], v[None], x,
                                                         data.fmask)[:, 0])(
            prop.means, prop.variances, data.x)  # (N, T)
        ll = jnp.where(put[:, None, :], col[:, :, None], ll)
        lik_new, over = loglik_all(ll, data.mask, f_new, eta), jnp.asarray(False)
    u = prop.num_unique.astype(dt)
    log_lam = jnp.log(unique_rate(st.gamma, st.beta, n)).astype(dt)
    log_prior = jnp.where(prop.birth, log_lam - jnp.log(u + 1.0),
                          jnp.log(jnp.maximum(u, 1.0)) - log_lam)
    ratio = lik_new - lik + log_prior + prop.log_pq
    return jnp.where(move & f_new.any(-1), ratio, -jnp.inf), lik_new, over


def unique_rj(key: Array, st: BPHMMState, data: SamplerData, lik: Array, prior: BPHMMPrior,
              family: EmissionFamily, *, plan: Passes,
              window_lengths: tuple[int, int] = (15, 100)
              ) -> tuple[BPHMMState, Array, Array, Array, Array, Array]:
    """NPBayesHMM's unique-feature reversible jump, one round (thesis Sec 3.4.2).

    Every recording proposes a birth or a death of a feature only it uses
    (:func:`unique_rj_proposal`), accepted with probability ``min(1, exp(ratio))``
    (:func:`unique_rj_log_ratios`), all recordings at once. An accepted birth takes a free slot
    (``m_k = 0``, or freed by an earlier recording's death in the round) with ``f_ik = 1``,
    ``theta' `` and its prior transition weights; an accepted death sets ``f_ik = 0``
    and redraws the slot's ``theta`` and recording ``i``'s transition weights of it from the
    prior. The round is the recordings' moves one after the other in recording order: a
    death always frees its slot, a birth is rejected when no slot is free at its turn
    (counted in ``no_slot``; raise L if this is not rare).

    Why these ratios leave the model's law invariant: given the features other recordings
    use, the number of features only recording ``i`` uses is ``Poisson(lambda)`` and their
    ``theta`` i.i.d. prior draws, independently across recordings; a birth proposes
    ``theta' ~ q`` (and fresh prior ``eta``), a death picks one of ``u_i + 1`` features, so
    the Green ratio of a birth is ``lik ratio * lambda / (u_i + 1) * p(theta') / q(theta')``
    -- the Poisson ratio ``lambda / (u_i + 1)`` and the move choice ``(1/2) / (1/2)``.
    NPBayesHMM's ``sampleSingleFeatEntry_UniqueRJ.m`` multiplies this by a further
    move-choice factor ``1 / (u_i + 1)``, under which the count of unique features would be
    ``~ lambda^u / (u!)^2`` instead of Poisson (the brute-force tests check which). Because a
    birth's likelihood uses fresh transition weights, it does not depend on the slot, and no
    recording's proposal or ratio depends on another's unique features, so computing them
    all at once and then applying them in order is the sequential chain of the recordings'
    moves; rejecting a birth when no slot is free restricts each move to the capacity L, so
    the round is exact up to it. (Rejecting every move of a round with more births than free
    slots is exact too, but at the capacity it rejects nearly every round of a large data
    set, deaths included, and the count stays at L.)

    Args:
        key: PRNG key. st, data: state and data. lik: (N,) current marginal
            log-likelihoods. prior: :class:`~hrcjax.hmm.bphmm.model.BPHMMPrior` (emission
            prior, ``alpha``). family: static emission family. plan: static
            :class:`~hrcjax.hmm.bphmm.ffbs.Passes` (``plan.cap < L``: compact passes, inside
            a ``vmap`` over ``CHAIN_AXIS``). window_lengths: static (lo, hi).

    Returns:
        ``(state, lik (N,), births, deaths, no_slot, overflowed)``: the accepted births and
        deaths and the accepted births refused for want of a free slot (all int32), and
        whether the compact pass overflowed (bool).
    """
    n, el = st.features.shape
    prop = unique_rj_proposal(key, st, data, prior, family, window_lengths)
    ratio, lik_new, over = unique_rj_log_ratios(st, data, lik, prop, plan)
    acc = prop.log_u < ratio
    acc_d = acc & prop.death
    free = st.features.sum(0) == 0

    def turn(avail, move):  # free slots at recording i's turn
        birth, death = move
        ok = birth & (avail > 0)
        return avail - ok + death, ok

    _, acc_b = jax.lax.scan(turn, free.sum(dtype=jnp.int32), (acc & prop.birth, acc_d))
    refused = (acc & prop.birth & ~acc_b).sum(dtype=jnp.int32)
    acc = acc_b | acc_d
    # births take the slots free at the start (in slot order), then those the deaths free;
    # slots are exchangeable, so which free slot a birth takes does not matter
    d_slot = jnp.where(acc_d, prop.slot, el)
    died = jnp.zeros(el, bool).at[d_slot].set(True, mode="drop")
    pool = jnp.argsort(jnp.where(free, 0, jnp.where(died, 1, 2)), stable=True).astype(jnp.int32)
    rank = jnp.clip(jnp.cumsum(acc_b) - 1, 0, el - 1)
    b_slot = jnp.where(acc_b, pool[rank], el)
    tgt = jnp.where(acc_b, b_slot, d_slot)  # el: no change
    rows = jnp.arange(n)
    st = st._replace(  # deaths first: a slot a death frees may be taken by a later birth
        features=st.features.at[rows, d_slot].set(False, mode="drop")
        .at[rows, b_slot].set(True, mode="drop"),
        means=st.means.at[d_slot].set(prop.prior_means, mode="drop")
        .at[b_slot].set(prop.means, mode="drop"),
        variances=st.variances.at[d_slot].set(prop.prior_variances, mode="drop")
        .at[b_slot].set(prop.variances, mode="drop"),
        eta=jax.vmap(_put_eta)(st.eta, tgt, prop.eta_self, prop.eta_out, prop.eta_in))
    return (st, jnp.where(acc, lik_new, lik), acc_b.sum(dtype=jnp.int32),
            acc_d.sum(dtype=jnp.int32), refused, over)
