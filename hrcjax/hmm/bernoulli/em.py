"""Baum-Welch (EM) fitting of the Bernoulli HMM with restarts (thesis Sec 4.1.3, Sec 4.2).

:func:`fit_em`: maximum likelihood or, with pseudo-counts, MAP under Dirichlet / Beta priors;
all restarts vmapped and all iterations (with the per-valid-step tolerance stop) in one call of
a module-level jitted kernel (:func:`fit_em_impl`, compiled as :data:`fit_em_jit`) on the EM
driver of :mod:`hrcjax.hmm.core`. Starts: random, data-driven, hmmlearn's or given
(:mod:`hrcjax.hmm.bernoulli.starts`); the tolerance is per valid step or, as hmmlearn's, on the
total log-likelihood (``tol_scale``); ``padded_states=`` fits K real states inside a larger
compiled shape.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import xlogy

from hrcjax.hmm import checks, core
from hrcjax.hmm.bernoulli import starts
from hrcjax.hmm.bernoulli.model import (
    Array,
    ArrayLike,
    BernoulliHMMParams,
    check_obs,
    masked_log_lik,
    state_mask,
)
from hrcjax.hmm.core import FitResult

__all__ = ["fit_em_impl", "fit_em_jit", "fit_em"]

_float = checks.float_dtype


# --------------------------------------------------------------------------------------------
# the Bernoulli M-step and log-prior


def _emission_m_step(
    gamma_flat: Array, obs_flat: Array, prev: Array, alpha: Array, beta: Array
) -> Array:
    """Beta-MAP emission update: (sum gamma y + a) / (sum gamma + a + b)."""
    # obs.T is the same every iteration (XLA hoists its transpose); gamma.T would be rebuilt.
    num = (obs_flat.T @ gamma_flat).T + alpha
    den = gamma_flat.sum(0)[:, None] + alpha + beta
    # Clipped: float32 rounding can give 1 + 1 ulp, which the model file's check refuses.
    return jnp.where(den > 0, jnp.clip(num / jnp.where(den > 0, den, 1.0), 0.0, 1.0), prev)


def _log_prior(p: BernoulliHMMParams, prior: tuple[Array, Array, Array, Array]) -> Array:
    a_init, a_trans, a_em, b_em = prior
    return (
        core.markov_log_prior(p.initial, p.transition, a_init, a_trans)
        + xlogy(a_em, p.emission).sum()
        + xlogy(b_em, 1.0 - p.emission).sum()
    )


# --------------------------------------------------------------------------------------------
# the EM fit


def fit_em_impl(
    init: BernoulliHMMParams,
    obs: Array,
    mask: Array,
    prior: tuple[Array, Array, Array, Array],
    tol: Array,
    state_mask: Array | None,
    num_iters: int,
    unroll: int,
    tol_per_step: Array | bool = True,
) -> FitResult:
    """The pure kernel of :func:`fit_em` (no checks): batched EM over restarts. init: stacked
    (R, ...); obs (N, T, D); mask (N, T); prior: the four pseudo-count arrays (K,), (K, K),
    (K, D), (K, D); tol: per valid step (-inf: no early stop); state_mask (K,) bool or None
    (padding False); ``num_iters`` and ``unroll`` static; ``tol_per_step`` a (possibly traced)
    bool (False: ``tol`` is on the total objective, hmmlearn's rule)."""
    k = init.initial.shape[-1]
    d = obs.shape[-1]
    # Time-major layout once, outside the loop.
    obs_tm = jnp.swapaxes(obs, 0, 1)  # (T, N, D)
    mask_tm = jnp.swapaxes(mask, 0, 1)  # (T, N)
    obs_flat = obs_tm.reshape(-1, d)
    a_init, a_trans, a_em, b_em = prior

    def e_step(p: BernoulliHMMParams) -> tuple[Array, tuple[core.PosteriorStats, Array]]:
        log_lik = masked_log_lik(p.emission, obs_tm, state_mask)  # (T, N, K)
        st = core.posterior_stats_time_major(log_lik, mask_tm, p.initial, p.transition, unroll)
        objective = st.log_likelihood.sum() + _log_prior(p, prior)
        return objective, st

    def m_step(st: core.PosteriorStats, p: BernoulliHMMParams) -> BernoulliHMMParams:
        initial, transition = core.markov_m_step(
            st.initial_counts, st.transition_counts, p.initial, p.transition, a_init, a_trans
        )
        emission = _emission_m_step(st.smoothed.reshape(-1, k), obs_flat, p.emission, a_em, b_em)
        return BernoulliHMMParams(initial, transition, emission)

    tol_total = jnp.where(tol_per_step, core.em_tolerance(tol, mask),
                          jnp.asarray(tol, jnp.result_type(float)))

    def run(p0: BernoulliHMMParams) -> core.EMTrace:
        return core.em_loop(e_step, m_step, p0, num_iters, tol_total)

    return core.best_of_restarts(jax.vmap(run)(init))


# num_iters sets the length of the objective curve, unroll the compiled scans: static.
#: :func:`fit_em_impl` compiled; :func:`fit_em` calls it through this module attribute.
fit_em_jit = jax.jit(fit_em_impl, static_argnames=("num_iters", "unroll"))

_pseudo = checks.check_pseudocount


def fit_em(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike | None,
    num_states: int | Array,
    *,
    num_iters: int = 100,
    tol: float | None = 1e-6,
    num_restarts: int = 1,
    initial_pseudocount: ArrayLike = 0.0,
    transition_pseudocount: ArrayLike = 0.0,
    emission_pseudocount: ArrayLike | tuple[ArrayLike, ArrayLike] = 0.0,
    init_params: BernoulliHMMParams | None = None,
    unroll: int = 1,
    padded_states: int | None = None,
    init: str | BernoulliHMMParams = "random",
    tol_scale: str = "step",
) -> FitResult:
    """Baum-Welch (EM) for the Bernoulli HMM, with random restarts run together under vmap.

    Maximum likelihood by default; positive pseudo-counts give the MAP estimate under Dirichlet
    priors on ``initial`` and on each transition row (concentration = 1 + pseudo-count) and
    Beta priors on each emission probability, which stops rows and states from collapsing. The
    whole fit (all restarts, all iterations, the tolerance stop) is one call of a module-level
    jitted function whose static arguments are ``num_iters`` and ``unroll`` (plus the array
    shapes N, T, D, K, R), so a second call with new data, key, tolerance or pseudo-counts of
    the same shapes reuses the compiled code.

    Each restart runs at most ``num_iters`` updates and stops earlier when its objective grows by
    less than ``tol`` per valid time step (see :func:`hrcjax.hmm.core.em_loop`). The number of
    valid steps is counted inside the compiled graph (:func:`hrcjax.hmm.core.em_tolerance`), so
    a call under ``jit`` (traced mask) stops at the same iteration as an eager one. With
    ``tol_scale="total"`` the stop is hmmlearn's (``ConvergenceMonitor``, tags 0.2.0 / 0.2.1):
    the gain of the total log-likelihood, summed over all sequences, below ``tol``. hmmlearn
    applies the M-step before it checks, so where it stops early it returns one update more
    than this loop (which keeps the parameters whose gain fell below ``tol``, with their exact
    objective); without an early stop both return the ``num_iters``-th update.

    **Padding** (``padded_states = K_pad``): the model is fitted with K_pad states of which only
    the first ``num_states`` are real, so that several K share one compiled shape (K may then be
    a traced integer). The random start draws the real K-state parameters exactly as the
    unpadded fit does (same key, same numbers) and pads them; padding states get log emission
    likelihood ``-inf`` (zero posterior mass), initial probability 0, no transitions in, no
    pseudo-counts, so they stay inert and the fit equals the unpadded K-state fit up to float
    rounding. Use ``num_states=K`` in :func:`filter`, :func:`smooth`, ... with the result.

    Args:
        key: ``jax.random`` key for the random initialisation (:func:`random_params`).
        obs: (N, T, D) binary observations.
        mask: (N, T) bool prefix mask, or None (all steps valid).
        num_states: K >= 1 (static; may be traced when ``padded_states`` is given).
        num_iters: maximum number of EM updates I >= 0 (static).
        tol: tolerance on the objective increase per valid step (may be traced); None disables
            the early stop.
        num_restarts: R >= 1 random starts (static), run under vmap.
        initial_pseudocount: Dirichlet pseudo-counts for ``initial``, broadcastable to (K,).
        transition_pseudocount: pseudo-counts for the transition rows, broadcastable to (K, K)
            (e.g. a larger diagonal for sticky states).
        emission_pseudocount: Beta pseudo-counts ``(a, b)`` added to the expected numbers of
            ones and zeros, each broadcastable to (K, D); a single value is used for both.
        init_params: optional starting parameters instead of the random ones: a single
            :class:`BernoulliHMMParams` (used for every restart) or one stacked with a leading
            R axis. ``key`` is then unused.
        unroll: ``lax.scan`` unroll factor of the forward/backward recursions (static).
        padded_states: K_pad >= K (static) to fit a padded model, or None. Pseudo-counts and
            ``init_params`` then have K_pad states (pseudo-counts of padding states are ignored).
        init: the start: ``"random"`` (default, :func:`random_params`), ``"data"`` (the
            data-driven start of :func:`data_params` on ``obs``; restart r jitters duplicate
            states with ``fold_in(key, r)``), ``"hmmlearn"`` (hmmlearn's start,
            :func:`hmmlearn_params`: uniform initial and transition rows, normalised uniform
            emissions) or a :class:`BernoulliHMMParams` (same as ``init_params``).
        tol_scale: ``"step"`` (default): ``tol`` per valid time step; ``"total"``: on the
            total objective (hmmlearn's ``tol``, default there 1e-2); either way one
            compilation.

    Returns:
        :class:`FitResult`; with padding, parameters of K_pad states (the padding ones inert).

    Raises:
        ValueError: on invalid obs/mask, num_states < 1, negative pseudo-counts, etc.
    """
    traced_k = not checks.is_concrete(num_states)
    if padded_states is not None:
        k = checks.check_int(padded_states, "padded_states", 1)
        if not traced_k and not 1 <= int(num_states) <= k:
            raise ValueError(f"num_states must lie in 1..padded_states, got {num_states!r}")
    else:
        if traced_k:
            raise ValueError("num_states must be a static integer unless padded_states is given")
        k = checks.check_int(num_states, "num_states", 1)
    r = checks.check_int(num_restarts, "num_restarts", 1)
    iters = checks.check_int(num_iters, "num_iters", 0)
    unroll = checks.check_int(unroll, "unroll", 1)
    if tol is None:
        tol = -np.inf
    elif checks.is_concrete(tol) and np.isnan(tol):
        raise ValueError("tol must not be NaN")
    o, m = check_obs(obs, mask)
    d = o.shape[-1]
    if isinstance(init, BernoulliHMMParams):
        if init_params is not None:
            raise ValueError("give the starting parameters as init or init_params, not both")
        init_params, init = init, "random"
    elif init not in ("random", "data", "hmmlearn"):
        raise ValueError("init must be 'random', 'data', 'hmmlearn' or a BernoulliHMMParams, "
                         f"got {init!r}")
    if tol_scale not in ("step", "total"):
        raise ValueError(f"tol_scale must be 'step' or 'total', got {tol_scale!r}")
    if init_params is None and init == "data":
        if not traced_k:
            num_states = int(num_states)
        keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(r))
        init = jax.vmap(lambda kk: starts.data_params(kk, o, m, num_states,
                                                     padded_states=k))(keys)
    elif init_params is None and init == "hmmlearn":
        init = starts.hmmlearn_params(key, num_states, d, r, padded_states=k)
    elif init_params is None and padded_states is None:
        init = starts.random_params_jit(key, k, d, r)
    elif init_params is None:
        init = starts.padded_random_params(key, num_states, k, d, r)
    else:
        if not isinstance(init_params, BernoulliHMMParams):
            raise ValueError("init_params must be a BernoulliHMMParams")
        if init_params.initial.ndim == 1:
            single = BernoulliHMMParams.create(*init_params)
            init = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (r, *x.shape)), single)
        else:
            init = BernoulliHMMParams(*(jnp.asarray(x, _float()) for x in init_params))
        if (
            init.initial.shape != (r, k)
            or init.transition.shape != (r, k, k)
            or (init.emission.shape != (r, k, d))
        ):
            raise ValueError(
                f"init_params shapes must be (K,), (K, K), (K, D) = ({k},), ({k}, {k}), "
                f"({k}, {d}) (optionally with a leading R = {r} axis); got "
                f"{init_params.initial.shape}, {init_params.transition.shape}, "
                f"{init_params.emission.shape}"
            )
    if isinstance(emission_pseudocount, tuple | list) and len(emission_pseudocount) == 2:
        em_a, em_b = emission_pseudocount
    else:
        em_a = em_b = emission_pseudocount
    prior = (
        _pseudo(initial_pseudocount, (k,), "initial_pseudocount"),
        _pseudo(transition_pseudocount, (k, k), "transition_pseudocount"),
        _pseudo(em_a, (k, d), "emission_pseudocount"),
        _pseudo(em_b, (k, d), "emission_pseudocount"),
    )
    real = None
    if padded_states is not None:
        real = state_mask(num_states, k)
        a_i, a_t, a_e, b_e = prior
        prior = (a_i * real, a_t * (real[:, None] & real), a_e * real[:, None], b_e * real[:, None])
    tol = jnp.asarray(tol, _float()) if not checks.is_concrete(tol) else np.asarray(tol, _float())
    return fit_em_jit(init, o, m, prior, tol, real, iters, unroll, np.bool_(tol_scale == "step"))
