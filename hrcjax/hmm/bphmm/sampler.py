"""The BP-HMM's blocked Gibbs sweep, its chains and :func:`fit` (thesis Sec 3.4.2, Eq 3.1).

One sweep (:mod:`hrcjax.hmm.bphmm` lists its steps) samples the primitive sequences (FFBS,
:mod:`hrcjax.hmm.bphmm.ffbs`), the emissions, transitions and inclusion probabilities
(:mod:`hrcjax.hmm.bphmm.conjugate`), the hyperparameters (:mod:`hrcjax.hmm.bphmm.hyper`) and
the features (:mod:`hrcjax.hmm.bphmm.moves`). A chain is a ``lax.scan`` over sweeps that keeps
the traces and the MAP state; :func:`fit` runs all chains vmapped in one jitted call.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from hrcjax.hmm import checks
from hrcjax.hmm.bphmm.conjugate import (
    cdf_index,
    gamma_draw,
    nig_sample,
    primitive_stats,
    prior_nig,
    sample_emissions,
    sample_log_beta,
    sample_transitions,
    uniforms,
)
from hrcjax.hmm.bphmm.ffbs import (
    CHAIN_AXIS,
    Passes,
    batch_ffbs,
    batch_logliks,
    emission_logliks,
    ffbs_one,
    length_buckets_of,
    loglik_all,
)
from hrcjax.hmm.bphmm.hyper import hyper_step, log_joint_from_likelihoods
from hrcjax.hmm.bphmm.model import (
    RESAMPLABLE,
    Array,
    ArrayLike,
    BPHMMFit,
    BPHMMPrior,
    BPHMMState,
    BPHMMTrace,
    SamplerData,
    check_fmask,
    check_prior,
)
from hrcjax.hmm.bphmm.moves import birth_moves, birth_windows, flip_moves

__all__ = ["make_data", "fit"]

_float = checks.float_dtype


# --------------------------------------------------------------------------------------------
# the sweep and the chains


def _sweep(key: Array, st: BPHMMState, data: SamplerData, prior: BPHMMPrior, *,
           num_flip_moves: int, num_birth_moves: int, resample: tuple[str, ...],
           hyper_steps: int, passes: Passes) -> tuple[BPHMMState, Array, tuple[Array, ...]]:
    n, el = st.features.shape
    compact = passes.cap < el
    ks = jax.random.split(key, 8)
    if compact:
        (lik, z), over = batch_ffbs(jax.random.split(ks[0], n), data, st, passes)
        n_over = over.astype(jnp.int32)
    else:
        ll = emission_logliks(st.means, st.variances, data.x, data.fmask)  # (N, T, L)
        lik, z = jax.vmap(ffbs_one)(jax.random.split(ks[0], n), ll, data.mask, st.features,
                                    st.eta)
        n_over = jnp.int32(0)
    lj = log_joint_from_likelihoods(st, lik, prior, data.fmask, resample)
    # emissions, transitions, b
    cnt, s, ss = primitive_stats(data.x, z, el)
    means, variances = sample_emissions(ks[1], cnt, s, ss, prior)
    pair = jnp.where((z[:, :-1] >= 0) & (z[:, 1:] >= 0), z[:, :-1] * el + z[:, 1:], el * el)
    tc = jax.vmap(lambda p: jax.ops.segment_sum(jnp.ones(p.shape, data.x.dtype), p,
                                                el * el + 1)[:-1].reshape(el, el))(pair)
    eta = jax.vmap(sample_transitions, in_axes=(0, 0, 0, None, None))(
        jax.random.split(ks[2], n), tc, st.features, prior.alpha, st.kappa)
    m = st.features.sum(0).astype(data.x.dtype)
    a = st.gamma * st.beta / el
    log_b, log1m_b = sample_log_beta(ks[3], a + m, st.beta + n - m)
    st = st._replace(means=means, variances=variances, eta=eta, log_b=log_b, log1m_b=log1m_b)
    st = hyper_step(ks[4], st, prior, resample, hyper_steps)
    # features (z marginalised)
    if compact:
        ll = None
        lik, over = batch_logliks(data, st.features, st.eta, st.means, st.variances, passes)
        n_over += over.astype(jnp.int32)
    else:
        ll = emission_logliks(st.means, st.variances, data.x, data.fmask)
        lik = loglik_all(ll, data.mask, st.features, st.eta)
    f, lik, flip_acc, o_ = flip_moves(ks[5], st, ll, data, lik, num_flip_moves, passes)
    st = st._replace(features=f)

    def birth_round(i, carry):
        s_, ll_, lik_, nb, nd, no = carry
        s_, ll_, lik_, b_, d_, o = birth_moves(jax.random.fold_in(ks[6], i), s_, ll_, data,
                                               lik_, prior, passes)
        return s_, ll_, lik_, nb + b_, nd + d_, no + o

    st, _, _, nb, nd, n_over = lax.fori_loop(
        0, num_birth_moves, birth_round,
        (st, ll, lik, jnp.int32(0), jnp.int32(0), n_over + o_))
    return st, lj, (flip_acc, nb, nd, n_over)


def _init_state(key: Array, data: SamplerData, prior: BPHMMPrior, num_primitives: int,
                init_features: int) -> BPHMMState:
    """Slots ``< init_features`` from the NIG posteriors of random windows, used by every
    recording; the other slots from the prior, unused."""
    n, _, d = data.x.shape
    el = num_primitives
    f = _float()
    ks = jax.random.split(key, 6)
    flat_ok = data.win_ok.reshape(-1)
    pick = cdf_index(jnp.broadcast_to(jnp.cumsum(flat_ok).astype(f), (el, flat_ok.shape[0])),
                     uniforms(ks[0], (el,), f))
    post = jax.tree_util.tree_map(lambda a: a.reshape(-1, d)[pick], data.win_post)
    mu_w, v_w = nig_sample(ks[1], post)
    mu_p, v_p = nig_sample(ks[2], prior_nig(prior, (el, d)))
    on = jnp.arange(el) < init_features
    means = jnp.where(on[:, None], mu_w, mu_p)
    variances = jnp.where(on[:, None], v_w, v_p)
    features = jnp.broadcast_to(on[None], (n, el))
    gamma, beta, kappa = (jnp.asarray(v, f) for v in (prior.gamma, prior.beta, prior.kappa))
    m = features.sum(0).astype(f)
    log_b, log1m_b = sample_log_beta(ks[3], gamma * beta / el + m, beta + n - m)
    eta = gamma_draw(ks[4], jnp.broadcast_to(prior.alpha + kappa * jnp.eye(el, dtype=f),
                                               (n, el, el)))
    return BPHMMState(features, log_b, log1m_b, means, variances, eta, gamma, beta, kappa)


def _chain(key: Array, data: SamplerData, prior: BPHMMPrior, num_primitives: int,
           num_sweeps: int, init_features: int, num_flip_moves: int, num_birth_moves: int,
           resample: tuple[str, ...], hyper_steps: int, passes: Passes
           ) -> tuple[BPHMMState, BPHMMState, Array, BPHMMTrace]:
    k_init, k_run = jax.random.split(key)
    st0 = _init_state(k_init, data, prior, num_primitives, init_features)
    kw = dict(num_flip_moves=num_flip_moves, num_birth_moves=num_birth_moves,
              resample=resample, hyper_steps=hyper_steps, passes=passes)
    dtype = data.x.dtype

    def body(carry, k):
        st, best, best_lj = carry
        new, lj, (fa, nb, nd, no) = _sweep(k, st, data, prior, **kw)
        better = lj > best_lj
        best = jax.tree_util.tree_map(lambda a, b: jnp.where(better, a, b), st, best)
        best_lj = jnp.where(better, lj, best_lj)
        used = st.features.any(0).sum().astype(jnp.int32)
        out = BPHMMTrace(lj, used, st.features.sum(-1).astype(jnp.int32), st.gamma, fa, nb, nd,
                         no)
        return (new, best, best_lj), out

    init = (st0, st0, jnp.asarray(-jnp.inf, dtype))
    (last, best, best_lj), trace = lax.scan(body, init, jax.random.split(k_run, num_sweeps))
    return last, best, best_lj, trace


_STATIC = ("num_primitives", "num_sweeps", "init_features", "num_flip_moves",
           "num_birth_moves", "resample", "hyper_steps", "passes")


def _fit_core(keys: Array, data: SamplerData, prior: BPHMMPrior, num_primitives: int,
              num_sweeps: int, init_features: int, num_flip_moves: int, num_birth_moves: int,
              resample: tuple[str, ...], hyper_steps: int, passes: Passes) -> BPHMMFit:
    one = lambda k: _chain(k, data, prior, num_primitives, num_sweeps, init_features,  # noqa
                           num_flip_moves, num_birth_moves, resample, hyper_steps, passes)
    run = jax.vmap(one, axis_name=CHAIN_AXIS)
    last, best, best_lj, trace = run(keys)
    return BPHMMFit(last, best, best_lj, trace, jnp.argmax(best_lj).astype(jnp.int32))


def make_data(x: Array, mask: Array, fmask: Array, prior: BPHMMPrior, width: int
              ) -> SamplerData:
    """The sampler's view of the data: x (N, T, D) (zero at masked steps), mask (N, T), the
    (D,) channel mask and the NIG posteriors of the ``width``-step birth windows
    (:func:`hrcjax.hmm.bphmm.moves.birth_windows`)."""
    post, ok = birth_windows(x, mask, width, prior)
    return SamplerData(x, mask, fmask, post, ok)


def _rbg_key(key: Array) -> Array:
    """A key of JAX's ``"rbg"`` generator (XLA ``RngBitGenerator``) seeded by ``key``: the
    sampler draws all its random numbers from it, because each threefry draw site costs a
    second or more of XLA compile time on CPU and an RBG one a fraction of that. Same key, same
    chain (on a given backend and JAX version; CPU and GPU streams differ)."""
    return jax.random.wrap_key_data(jax.random.bits(key, (4,), jnp.uint32), impl="rbg")


def _fit_entry(keys, x, mask, fmask, prior, birth_window, **static):
    keys = jax.vmap(_rbg_key)(keys)
    return _fit_core(keys, make_data(x, mask, fmask, prior, birth_window), prior, **static)


_fit_jit = jax.jit(_fit_entry, static_argnames=("birth_window",) + _STATIC)


# --------------------------------------------------------------------------------------------
# public API


def fit(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike | None = None,
    *,
    num_primitives: int = 40,
    num_sweeps: int = 200,
    num_chains: int = 1,
    prior: BPHMMPrior | None = None,
    init_features: int = 2,
    num_flip_moves: int = 8,
    num_birth_moves: int = 1,
    birth_window: int = 20,
    resample: tuple[str, ...] = ("gamma",),
    hyper_steps: int = 5,
    feature_mask: ArrayLike | None = None,
    max_active: int | None = None,
    length_buckets: int = 1,
) -> BPHMMFit:
    """Runs ``num_chains`` blocked-Gibbs chains of the BP-HMM (:mod:`hrcjax.hmm.bphmm`), vmapped.

    One jitted call; static: L, the sweep and move counts, ``birth_window``, ``resample``,
    ``hyper_steps``, ``max_active`` (and the shapes). The same key gives the same chains.

    ``max_active`` is a speed setting, not a model change: each forward pass (state sampling,
    flip and birth ratios) then runs over a recording's active primitives only, gathered into
    ``max_active`` slots, instead of over all L (the inactive states have zero probability, so
    the marginal likelihood and the sampled states are the same up to float rounding). A pass
    in which some recording of some chain has more primitives runs, in every chain, over the
    next size of the ladder ``A, 2A, 4A, ...`` (while below 3/4 of L), then L (one branch of a
    ``lax.switch``; counted in ``trace.overflows``; raise ``max_active`` if that is not rare).
    A pass costs about ``T A^2`` per recording instead of ``T L^2``.

    Args:
        key: ``jax.random`` key (split into one key per chain).
        obs: (N, T, D) signals (z-normalised in the thesis). mask: (N, T) prefix mask or None.
        num_primitives: L, the truncation (candidate primitives).
        num_sweeps: S. num_chains: C.
        prior: :class:`BPHMMPrior` (default values when None).
        init_features: primitives every recording starts with (drawn from random windows).
        num_flip_moves: MH flip proposals per recording and sweep (<= L).
        num_birth_moves: birth/death rounds per sweep.
        birth_window: steps per window of the data-driven birth proposal.
        resample: hyperparameters resampled by MH, a subset of :data:`RESAMPLABLE`; the others
            stay at their ``prior`` values.
        hyper_steps: MH steps per resampled hyperparameter and sweep.
        feature_mask: (D,) bool, channels to use (others ignored).
        max_active: compact forward passes over at most this many primitives per recording
            (see above); None or >= L: every pass over all L slots.
        length_buckets: with ``max_active``, compact passes over this many groups of
            recordings of similar length, each scanning only its longest recording's steps
            instead of all T (:func:`length_buckets_of`; the same values, less padding); needs a
            concrete ``mask``; 1: one group.

    Returns:
        :class:`BPHMMFit`.
    """
    o, m = checks.check_obs(obs, mask, binary=False)
    n, t, d = o.shape
    el = checks.check_int(num_primitives, "num_primitives", 1)
    s = checks.check_int(num_sweeps, "num_sweeps", 1)
    c = checks.check_int(num_chains, "num_chains", 1)
    init = checks.check_int(init_features, "init_features", 1)
    if init > el:
        raise ValueError(f"init_features must be <= num_primitives ({el}), got {init}")
    flips = checks.check_int(num_flip_moves, "num_flip_moves", 0)
    if flips > el:
        raise ValueError(f"num_flip_moves must be <= num_primitives ({el}), got {flips}")
    births = checks.check_int(num_birth_moves, "num_birth_moves", 0)
    width = checks.check_int(birth_window, "birth_window", 1)
    hs = checks.check_int(hyper_steps, "hyper_steps", 0)
    cap = el if max_active is None else min(checks.check_int(max_active, "max_active", 1), el)
    nb = checks.check_int(length_buckets, "length_buckets", 1)
    buckets = None
    if cap < el and nb > 1:
        if not checks.is_concrete(m):
            raise ValueError("length_buckets > 1 needs a concrete mask (not traced)")
        buckets = length_buckets_of(np.asarray(m).sum(1), nb)
    resample = tuple(sorted(set(resample)))
    bad = [r for r in resample if r not in RESAMPLABLE]
    if bad:
        raise ValueError(f"resample must name only {RESAMPLABLE}, got {bad}")
    pr = check_prior(BPHMMPrior() if prior is None else prior)
    fm = check_fmask(feature_mask, d)
    keys = jax.random.split(key, c)
    return _fit_jit(keys, o, m, fm, pr, birth_window=width, num_primitives=el, num_sweeps=s,
                    init_features=init, num_flip_moves=flips, num_birth_moves=births,
                    resample=resample, hyper_steps=hs, passes=Passes(cap, buckets))
