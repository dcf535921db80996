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
from hrcjax.hmm.bphmm import toolbox
from hrcjax.hmm.bphmm.conjugate import (
    cdf_index,
    gamma_draw,
    nig_sample,
    prior_nig,
    sample_log_beta,
    sample_transitions,
    uniforms,
)
from hrcjax.hmm.bphmm.emissions import EmissionFamily
from hrcjax.hmm.bphmm.emissions import family as emission_family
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
           hyper_steps: int, passes: Passes, moves: str, family: EmissionFamily,
           window_lengths: tuple[int, int], max_candidates: int
           ) -> tuple[BPHMMState, Array, tuple[Array, ...]]:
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
    lj = log_joint_from_likelihoods(st, lik, prior, data.fmask, resample, moves)
    # emissions, transitions, b
    stats = family.stats_by_label(data.x, z, el)
    means, variances = family.sample(ks[1], family.posterior(stats, prior, data.fmask))
    pair = jnp.where((z[:, :-1] >= 0) & (z[:, 1:] >= 0), z[:, :-1] * el + z[:, 1:], el * el)
    tc = jax.vmap(lambda p: jax.ops.segment_sum(jnp.ones(p.shape, data.x.dtype), p,
                                                el * el + 1)[:-1].reshape(el, el))(pair)
    eta = jax.vmap(sample_transitions, in_axes=(0, 0, 0, None, None))(
        jax.random.split(ks[2], n), tc, st.features, prior.alpha, st.kappa)
    m = st.features.sum(0).astype(data.x.dtype)
    if moves == "toolbox":
        # b integrated out; reported: the posterior Beta(m_k, N - m_k + c) of each used atom
        log_b, log1m_b = sample_log_beta(ks[3], jnp.maximum(m, 1.0), st.beta + n - m)
        log_b, log1m_b = jnp.where(m > 0, log_b, -jnp.inf), jnp.where(m > 0, log1m_b, 0.0)
    else:
        a = st.gamma * st.beta / el
        log_b, log1m_b = sample_log_beta(ks[3], a + m, st.beta + n - m)
    st = st._replace(means=means, variances=variances, eta=eta, log_b=log_b, log1m_b=log1m_b)
    st = hyper_step(ks[4], st, prior, resample, hyper_steps, moves)
    # features (z marginalised)
    if compact:
        ll = None
        lik, over = batch_logliks(data, st.features, st.eta, st.means, st.variances, passes)
        n_over += over.astype(jnp.int32)
    else:
        ll = emission_logliks(st.means, st.variances, data.x, data.fmask)
        lik = loglik_all(ll, data.mask, st.features, st.eta)
    if moves == "toolbox":
        return _toolbox_features(ks, st, data, lik, prior, lj, n_over, family=family,
                                 num_birth_moves=num_birth_moves, passes=passes,
                                 window_lengths=window_lengths, max_candidates=max_candidates)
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
    return st, lj, (flip_acc, nb, nd, n_over, jnp.int32(0))


def _toolbox_features(ks: Array, st: BPHMMState, data: SamplerData, lik: Array,
                      prior: BPHMMPrior, lj: Array, n_over: Array, *, family: EmissionFamily,
                      num_birth_moves: int, passes: Passes, window_lengths: tuple[int, int],
                      max_candidates: int) -> tuple[BPHMMState, Array, tuple[Array, ...]]:
    """NPBayesHMM's feature moves: shared-feature flips, then unique-feature reversible jumps
    (:mod:`hrcjax.hmm.bphmm.toolbox`)."""
    f, lik, flip_acc, o_ = toolbox.shared_flips(ks[5], st, data, lik, passes,
                                                max_candidates=max_candidates)
    st = st._replace(features=f)

    def rj_round(i, carry):
        s_, lik_, nb, nd, ns, no = carry
        s_, lik_, b_, d_, ns_, o = toolbox.unique_rj(
            jax.random.fold_in(ks[6], i), s_, data, lik_, prior, family,
            window_lengths=window_lengths, plan=passes)
        return s_, lik_, nb + b_, nd + d_, ns + ns_, no + o

    zero = jnp.int32(0)
    st, _, nb, nd, ns, n_over = lax.fori_loop(0, num_birth_moves, rj_round,
                                              (st, lik, zero, zero, zero, n_over + o_))
    return st, lj, (flip_acc, nb, nd, n_over, ns)


def _init_state(key: Array, data: SamplerData, prior: BPHMMPrior, num_primitives: int,
                init_features: int, full: bool) -> BPHMMState:
    """Slots ``< init_features`` from the NIG posteriors of random windows, used by every
    recording; the other slots from the prior, unused. ``full``: the covariances are the
    diagonal matrices of those variances (any starting state is valid)."""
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
    if full:
        variances = variances[:, :, None] * jnp.eye(d, dtype=f)
    features = jnp.broadcast_to(on[None], (n, el))
    gamma, beta, kappa = (jnp.asarray(v, f) for v in (prior.gamma, prior.beta, prior.kappa))
    m = features.sum(0).astype(f)
    log_b, log1m_b = sample_log_beta(ks[3], gamma * beta / el + m, beta + n - m)
    eta = gamma_draw(ks[4], jnp.broadcast_to(prior.alpha + kappa * jnp.eye(el, dtype=f),
                                               (n, el, el)))
    return BPHMMState(features, log_b, log1m_b, means, variances, eta, gamma, beta, kappa)


def _chain(key: Array, data: SamplerData, prior: BPHMMPrior, num_primitives: int,
           num_sweeps: int, init_features: int, num_flip_moves: int, num_birth_moves: int,
           resample: tuple[str, ...], hyper_steps: int, passes: Passes, moves: str,
           emission: str, window_lengths: tuple[int, int], max_candidates: int
           ) -> tuple[BPHMMState, BPHMMState, Array, BPHMMTrace]:
    k_init, k_run = jax.random.split(key)
    st0 = _init_state(k_init, data, prior, num_primitives, init_features, emission == "full")
    kw = dict(num_flip_moves=num_flip_moves, num_birth_moves=num_birth_moves,
              resample=resample, hyper_steps=hyper_steps, passes=passes, moves=moves,
              family=emission_family(emission), window_lengths=window_lengths,
              max_candidates=max_candidates)
    dtype = data.x.dtype

    def body(carry, k):
        st, best, best_lj = carry
        new, lj, (fa, nb, nd, no, ns) = _sweep(k, st, data, prior, **kw)
        better = lj > best_lj
        best = jax.tree_util.tree_map(lambda a, b: jnp.where(better, a, b), st, best)
        best_lj = jnp.where(better, lj, best_lj)
        used = st.features.any(0).sum().astype(jnp.int32)
        out = BPHMMTrace(lj, used, st.features.sum(-1).astype(jnp.int32), st.gamma, fa, nb, nd,
                         no, ns)
        return (new, best, best_lj), out

    init = (st0, st0, jnp.asarray(-jnp.inf, dtype))
    (last, best, best_lj), trace = lax.scan(body, init, jax.random.split(k_run, num_sweeps))
    return last, best, best_lj, trace


_STATIC = ("num_primitives", "num_sweeps", "init_features", "num_flip_moves",
           "num_birth_moves", "resample", "hyper_steps", "passes", "moves", "emission",
           "window_lengths", "max_candidates")


def _fit_core(keys: Array, data: SamplerData, prior: BPHMMPrior, **static) -> BPHMMFit:
    one = lambda k: _chain(k, data, prior, **static)  # noqa: E731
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
    moves: str = "truncated",
    emission: str = "diag",
    window_lengths: tuple[int, int] = (15, 100),
    max_candidates: int | None = None,
) -> BPHMMFit:
    """Runs ``num_chains`` blocked-Gibbs chains of the BP-HMM (:mod:`hrcjax.hmm.bphmm`), vmapped.

    One jitted call; static: L, the sweep and move counts, ``birth_window``, ``resample``,
    ``hyper_steps``, ``max_active``, ``moves``, ``emission``, ``window_lengths``,
    ``max_candidates`` (and the shapes). The same key gives the same chains.

    Two move sets for the features (``moves``): ``"truncated"`` -- the truncated beta process
    of :mod:`hrcjax.hmm.bphmm` (explicit ``b_k``, flips of any slot, births and deaths on
    one-length windows); ``"toolbox"`` -- NPBayesHMM's moves on the untruncated beta process
    (``b`` integrated out; flips of the features other recordings use with the collapsed odds,
    unique features born and killed by reversible jump under their Poisson prior, proposals
    from windows of ``window_lengths`` steps mixed with the prior;
    :mod:`hrcjax.hmm.bphmm.toolbox`), where L is only the capacity: a birth with no free slot
    is rejected and counted in ``trace.no_slot``.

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
        moves: ``"truncated"`` or ``"toolbox"`` (above); with ``"toolbox"``,
            ``num_flip_moves`` and ``birth_window`` set only the initial windows and
            ``num_birth_moves`` is the number of reversible-jump rounds per sweep.
        emission: ``"diag"`` (Normal-Inverse-Gamma per channel; ``variances`` (L, D)) or
            ``"full"`` (full covariances under the Normal-Inverse-Wishart prior,
            :mod:`hrcjax.hmm.bphmm.niw`; ``variances`` (L, D, D); needs ``moves="toolbox"``).
        window_lengths: (shortest, longest) window of the toolbox's birth proposal, steps.
        max_candidates: toolbox shared flips proposed per recording and sweep, at most (None:
            L, every feature another recording uses).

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
    if moves not in ("truncated", "toolbox"):
        raise ValueError(f"moves must be 'truncated' or 'toolbox', got {moves!r}")
    if emission not in ("diag", "full"):
        raise ValueError(f"emission must be 'diag' or 'full', got {emission!r}")
    if emission == "full" and moves != "toolbox":
        raise ValueError("emission='full' needs moves='toolbox' (the truncated move set's "
                         "birth proposal is per channel)")
    wl = tuple(window_lengths) if isinstance(window_lengths, (tuple, list)) else ()
    if len(wl) != 2:
        raise ValueError(f"window_lengths must be (shortest, longest), got {window_lengths!r}")
    lo = checks.check_int(wl[0], "window_lengths[0]", 1)
    hi = checks.check_int(wl[1], "window_lengths[1]", lo)
    mc = el if max_candidates is None else min(
        checks.check_int(max_candidates, "max_candidates", 1), el)
    resample = tuple(sorted(set(resample)))
    bad = [r for r in resample if r not in RESAMPLABLE]
    if bad:
        raise ValueError(f"resample must name only {RESAMPLABLE}, got {bad}")
    pr = check_prior(BPHMMPrior() if prior is None else prior)
    fm = check_fmask(feature_mask, d)
    keys = jax.random.split(key, c)
    return _fit_jit(keys, o, m, fm, pr, birth_window=width, num_primitives=el, num_sweeps=s,
                    init_features=init, num_flip_moves=flips, num_birth_moves=births,
                    resample=resample, hyper_steps=hs, passes=Passes(cap, buckets),
                    moves=moves, emission=emission, window_lengths=(lo, hi),
                    max_candidates=mc)
