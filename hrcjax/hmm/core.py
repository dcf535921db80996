"""Emission-agnostic hidden-Markov-model engine: scaled forward-backward, E-step counts, EM loop.

Everything here works on a per-step *log emission likelihood* array ``log_lik`` of shape
(N, T, K) (``log p(y_t | H_t = k)`` for N sequences of T steps and K hidden states), a boolean
mask (N, T) and the Markov parameters ``initial`` (K,) and ``transition`` (K, K). Any emission
model (the Bernoulli task model of thesis Secs 4.1.2-4.1.3, the Gaussian motion-primitive
model of Sec 3.4.2) only has to produce ``log_lik`` and its own M-step; the recursions, the expected
initial/transition counts, Viterbi decoding, the k-step prediction (Eqs 4.2-4.3), the jitted
``lax.while_loop`` EM driver with its per-step tolerance, and the fit-result type are shared.

Conventions
-----------
* ``transition[i, j] = P(H_{t+1} = j | H_t = i)``; rows sum to 1.
* Mask semantics: ``mask[n, t]`` is True for a valid step. The valid steps of every row form a
  prefix (a sequence of length L_n has ``mask[n, :L_n]`` True and the rest False); the public
  functions of the emission models validate this (:mod:`hrcjax.hmm.checks`). Masked steps do
  not affect anything: their emission likelihood is replaced by 1 (marginalised out), they add
  nothing to the log-likelihood or to the expected counts, and their filtered / smoothed
  posteriors are returned as zeros. A sequence of length 0 has log-likelihood 0.
* Numerics: the recursions are the *scaled* (normalised) forward-backward of Rabiner (1989).
  Each step's emission likelihoods are shifted by their maximum over states before
  exponentiation and the forward variable is renormalised at every step; the log-likelihood is
  the sum of the per-step log normalisers. Nothing underflows for long sequences (T = 10,000)
  or many features (D = 100).
* Speed: at every step the forward and the backward recursion are one batched matrix product
  over all sequences, ``(N, K) @ (K, K)``; in the E-step the expected transition counts are
  accumulated in the backward scan, one ``(K, N) @ (N, K)`` product per step (no transpose of
  the whole forward array). The flop count of one E-step is about ``6 N T K^2``.
* Internally the arrays are time-major, (T, N, K), so that ``lax.scan`` runs over the leading
  axis without transposes inside the loop; the ``*_time_major`` functions expose that layout to
  callers (such as an EM loop) that can transpose their data once, outside the loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax
from jax.scipy.special import xlogy

Array = jax.Array

__all__ = [
    "ForwardBackwardResult",
    "PosteriorStats",
    "EMTrace",
    "FitResult",
    "forward_filter",
    "forward_backward",
    "posterior_stats",
    "forward_filter_time_major",
    "posterior_stats_time_major",
    "transition_power",
    "predict_states",
    "markov_m_step",
    "markov_log_prior",
    "em_loop",
    "em_tolerance",
    "best_of_restarts",
    "viterbi",
    "viterbi_time_major",
]


class ForwardBackwardResult(NamedTuple):
    """Output of :func:`forward_backward`.

    Attributes:
        log_likelihood: (N,) ``log p(y_1..y_{L_n})`` of each sequence.
        filtered: (N, T, K) ``P(H_t | y_1..t)``; zeros at masked steps.
        smoothed: (N, T, K) ``P(H_t | y_1..L_n)``; zeros at masked steps.
    """

    log_likelihood: Array
    filtered: Array
    smoothed: Array


class PosteriorStats(NamedTuple):
    """E-step output of :func:`posterior_stats` (expected sufficient statistics).

    Attributes:
        log_likelihood: (N,) log-likelihood of each sequence under the current parameters.
        smoothed: (N, T, K) smoothed posteriors ``gamma``, zeros at masked steps (time-major
            (T, N, K) when returned by :func:`posterior_stats_time_major`). An emission M-step
            uses it, e.g. ``gamma.reshape(-1, K).T @ obs.reshape(-1, D)``.
        initial_counts: (K,) expected number of sequences starting in each state.
        transition_counts: (K, K) expected number of ``i -> j`` transitions over all valid
            (sequence, step) pairs.
    """

    log_likelihood: Array
    smoothed: Array
    initial_counts: Array
    transition_counts: Array


def _tiny(dtype: Any) -> Array:
    return jnp.asarray(jnp.finfo(dtype).tiny, dtype)


def _scaled_emissions(log_lik: Array, mask: Array) -> tuple[Array, Array]:
    """Shift log-likelihoods by their per-step maximum: returns ``b`` (T,N,K) and ``m`` (T,N).

    ``log_lik[t, n] = log b[t, n] + m[t, n]``; masked steps get ``b = 1`` and ``m = 0``. A valid
    step whose log-likelihood is -inf in every state (an impossible observation) gets ``m = 0``
    and ``b = 0``; the forward normaliser is then floored at the smallest normal float, so the
    log-likelihood stays finite (about -87 per such step in float32) instead of NaN.
    """
    m = jnp.max(log_lik, axis=-1)
    m = jnp.where(mask & jnp.isfinite(m), m, 0.0)
    b = jnp.where(mask[..., None], jnp.exp(log_lik - m[..., None]), 1.0)
    return b, m


def _forward_scaled(
    b: Array, initial: Array, transition: Array, unroll: int
) -> tuple[Array, Array]:
    """Normalised forward pass on time-major scaled emissions ``b`` (T, N, K).

    Returns ``alpha`` (T, N, K), rows summing to 1, and the normalisers ``c`` (T, N).
    """
    tiny = _tiny(b.dtype)
    a0 = initial[None, :] * b[0]
    c0 = jnp.maximum(a0.sum(-1), tiny)
    alpha0 = a0 / c0[:, None]

    def step(alpha: Array, b_t: Array) -> tuple[Array, tuple[Array, Array]]:
        u = (alpha @ transition) * b_t
        c = jnp.maximum(u.sum(-1), tiny)
        alpha = u / c[:, None]
        return alpha, (alpha, c)

    _, (alphas, cs) = lax.scan(step, alpha0, b[1:], unroll=unroll)
    alpha = jnp.concatenate([alpha0[None], alphas], axis=0)
    c = jnp.concatenate([c0[None], cs], axis=0)
    return alpha, c


def forward_filter_time_major(
    log_lik: Array, mask: Array, initial: Array, transition: Array, unroll: int = 1
) -> tuple[Array, Array]:
    """Forward (filtering) pass, time-major layout.

    Args:
        log_lik: (T, N, K) per-step log emission likelihoods.
        mask: (T, N) bool, True at valid steps (prefix of each sequence).
        initial: (K,) initial state distribution.
        transition: (K, K) row-stochastic transition matrix.
        unroll: ``lax.scan`` unroll factor (static).

    Returns:
        ``(log_likelihood (N,), filtered (T, N, K))``; filtered is zero at masked steps.
    """
    b, m = _scaled_emissions(log_lik, mask)
    alpha, c = _forward_scaled(b, initial, transition, unroll)
    loglik = jnp.where(mask, jnp.log(c) + m, 0.0).sum(0)
    return loglik, alpha * mask[..., None]


def _forward_backward_tm(
    log_lik: Array, mask: Array, initial: Array, transition: Array, unroll: int
) -> tuple[Array, Array, Array, Array, Array]:
    """Scaled forward-backward, time-major. Returns loglik, alpha, gamma, r and the mask.

    ``r[t] = b_{t+1} * beta_{t+1} / c_{t+1}`` (T-1, N, K), zeroed where step t+1 is masked, so
    that ``xi_t(i, j) = alpha_t(i) A(i, j) r_t(j)``.
    """
    b, m = _scaled_emissions(log_lik, mask)
    alpha, c = _forward_scaled(b, initial, transition, unroll)
    loglik = jnp.where(mask, jnp.log(c) + m, 0.0).sum(0)
    transition_t = transition.T

    def step(beta: Array, xs: tuple[Array, Array, Array]) -> tuple[Array, tuple[Array, Array]]:
        b_next, c_next, alpha_t = xs
        r = b_next * beta / c_next[:, None]
        beta_t = r @ transition_t
        return beta_t, (alpha_t * beta_t, r)

    beta_last = jnp.ones_like(alpha[0])
    _, (gammas, rs) = lax.scan(
        step, beta_last, (b[1:], c[1:], alpha[:-1]), reverse=True, unroll=unroll
    )
    maskf = mask[..., None].astype(alpha.dtype)
    gamma = jnp.concatenate([gammas, alpha[-1:]], axis=0) * maskf
    rs = rs * maskf[1:]
    return loglik, alpha * maskf, gamma, rs, maskf


def posterior_stats_time_major(
    log_lik: Array, mask: Array, initial: Array, transition: Array, unroll: int = 1
) -> PosteriorStats:
    """E-step in the time-major layout (see :func:`posterior_stats`).

    Args:
        log_lik: (T, N, K) per-step log emission likelihoods.
        mask: (T, N) bool, True at valid steps.
        initial: (K,); transition: (K, K).
        unroll: ``lax.scan`` unroll factor (static).

    Returns:
        :class:`PosteriorStats` with ``smoothed`` time-major (T, N, K).
    """
    b, m = _scaled_emissions(log_lik, mask)
    alpha, c = _forward_scaled(b, initial, transition, unroll)
    loglik = jnp.where(mask, jnp.log(c) + m, 0.0).sum(0)
    transition_t = transition.T
    maskf = mask[..., None].astype(alpha.dtype)
    k = transition.shape[-1]

    # The expected transition counts are accumulated inside the backward scan, one
    # (K, N) @ (N, K) product per step: sum_t alpha_t^T r_t with r_t = b_{t+1} beta_{t+1} /
    # c_{t+1}, zero unless steps t and t+1 are both valid, times A. A single
    # (K, N(T-1)) @ (N(T-1), K) product over all pairs has the same flops but makes XLA
    # transpose the whole (T-1, N, K) alpha array in memory every E-step, which cost more than
    # the product (measured in docs/benchmarks.md). The summation order differs from that single
    # product, so the counts agree with it to float rounding, not bit for bit.
    def step(
        carry: tuple[Array, Array], xs: tuple[Array, Array, Array, Array]
    ) -> tuple[tuple[Array, Array], Array]:
        beta, xi = carry
        b_next, c_next, alpha_t, m_pair = xs
        r = b_next * beta / c_next[:, None]
        beta_t = r @ transition_t
        xi = xi + alpha_t.T @ (r * m_pair)
        return (beta_t, xi), alpha_t * beta_t

    init = (jnp.ones_like(alpha[0]), jnp.zeros((k, k), alpha.dtype))
    (_, xi), gammas = lax.scan(
        step, init, (b[1:], c[1:], alpha[:-1], maskf[:-1] * maskf[1:]), reverse=True, unroll=unroll
    )
    gamma = jnp.concatenate([gammas, alpha[-1:]], axis=0) * maskf
    return PosteriorStats(loglik, gamma, gamma[0].sum(0), transition * xi)


def _to_time_major(log_lik: Array, mask: Array | None) -> tuple[Array, Array]:
    log_lik = jnp.asarray(log_lik)
    if mask is None:
        mask = jnp.ones(log_lik.shape[:2], bool)
    return jnp.swapaxes(log_lik, 0, 1), jnp.swapaxes(jnp.asarray(mask, bool), 0, 1)


def forward_filter(
    log_lik: Array, mask: Array | None, initial: Array, transition: Array, unroll: int = 1
) -> tuple[Array, Array]:
    """Forward pass: log-likelihoods and filtered posteriors ``P(H_t | y_1..t)``.

    Args:
        log_lik: (N, T, K) log emission likelihoods ``log p(y_t | H_t = k)``.
        mask: (N, T) bool or None (all valid); valid steps are a prefix of each row.
        initial: (K,) initial distribution. transition: (K, K) row-stochastic.
        unroll: ``lax.scan`` unroll factor (static under jit).

    Returns:
        ``(log_likelihood (N,), filtered (N, T, K))``, filtered zero at masked steps.
    """
    ll_tm, mask_tm = _to_time_major(log_lik, mask)
    loglik, alpha = forward_filter_time_major(ll_tm, mask_tm, initial, transition, unroll)
    return loglik, jnp.swapaxes(alpha, 0, 1)


def forward_backward(
    log_lik: Array, mask: Array | None, initial: Array, transition: Array, unroll: int = 1
) -> ForwardBackwardResult:
    """Scaled forward-backward on a generic per-step log emission likelihood array.

    Args:
        log_lik: (N, T, K) log emission likelihoods ``log p(y_t | H_t = k)``.
        mask: (N, T) bool or None (all valid); valid steps are a prefix of each row.
        initial: (K,) initial distribution. transition: (K, K) row-stochastic.
        unroll: ``lax.scan`` unroll factor (static under jit).

    Returns:
        :class:`ForwardBackwardResult`: log_likelihood (N,), filtered (N, T, K),
        smoothed (N, T, K) (zeros at masked steps).
    """
    ll_tm, mask_tm = _to_time_major(log_lik, mask)
    loglik, alpha, gamma, _, _ = _forward_backward_tm(ll_tm, mask_tm, initial, transition, unroll)
    return ForwardBackwardResult(loglik, jnp.swapaxes(alpha, 0, 1), jnp.swapaxes(gamma, 0, 1))


def posterior_stats(
    log_lik: Array, mask: Array | None, initial: Array, transition: Array, unroll: int = 1
) -> PosteriorStats:
    """E-step: smoothed posteriors and expected initial / transition counts.

    Args:
        log_lik: (N, T, K) log emission likelihoods ``log p(y_t | H_t = k)``.
        mask: (N, T) bool or None (all valid); valid steps are a prefix of each row.
        initial: (K,) initial distribution. transition: (K, K) row-stochastic.
        unroll: ``lax.scan`` unroll factor (static under jit).

    Returns:
        :class:`PosteriorStats` with ``smoothed`` (N, T, K), ``initial_counts`` (K,),
        ``transition_counts`` (K, K) and per-sequence ``log_likelihood`` (N,).
    """
    ll_tm, mask_tm = _to_time_major(log_lik, mask)
    st = posterior_stats_time_major(ll_tm, mask_tm, initial, transition, unroll)
    return st._replace(smoothed=jnp.swapaxes(st.smoothed, 0, 1))


def transition_power(transition: Array, dt: int | Array) -> Array:
    """``transition ** dt`` (matrix power) by repeated squaring, jittable for traced ``dt``.

    Args:
        transition: (K, K) matrix.
        dt: integer >= 0 (Python int or scalar integer array; may be traced).

    Returns:
        (K, K) matrix ``A^dt`` (identity for dt = 0), computed with O(log dt) products.
    """
    k = transition.shape[-1]
    dt = jnp.asarray(dt, jnp.int32)

    def cond(s: tuple[Array, Array, Array]) -> Array:
        return s[0] > 0

    def body(s: tuple[Array, Array, Array]) -> tuple[Array, Array, Array]:
        n, result, base = s
        result = jnp.where(n % 2 == 1, result @ base, result)
        return n // 2, result, base @ base

    eye = jnp.eye(k, dtype=transition.dtype)
    _, result, _ = lax.while_loop(cond, body, (dt, eye, transition))
    return result


@jax.jit
def predict_states(filtered: Array, transition: Array, dt: int | Array) -> Array:
    """k-step state prediction (thesis Eqs 4.2-4.3): ``P(H_{t+dt} | y_1..t) = filtered @ A^dt``.

    Args:
        filtered: (..., K) filtered posteriors ``P(H_t | y_1..t)`` (any leading shape).
        transition: (K, K) row-stochastic transition matrix.
        dt: integer anticipation >= 0 (may be traced).

    Returns:
        (..., K) predicted state distribution.

    Jitted with ``dt`` traced, so eager calls compile once per shape of ``filtered`` and every
    ``dt`` shares that compilation (an eager ``while_loop`` would be retraced on every call).
    """
    return filtered @ transition_power(transition, dt)


def markov_m_step(
    initial_counts: Array,
    transition_counts: Array,
    prev_initial: Array,
    prev_transition: Array,
    initial_pseudocount: Array | float = 0.0,
    transition_pseudocount: Array | float = 0.0,
) -> tuple[Array, Array]:
    """M-step for the Markov chain: normalised (pseudo-)counts, MAP under Dirichlet priors.

    The pseudo-counts are ``concentration - 1`` of Dirichlet priors on ``initial`` and on each
    transition row (0 gives maximum likelihood). A row whose total count is 0 keeps its previous
    value.

    Args:
        initial_counts: (K,). transition_counts: (K, K). prev_initial: (K,).
        prev_transition: (K, K). initial_pseudocount: broadcastable to (K,), >= 0.
        transition_pseudocount: broadcastable to (K, K), >= 0.

    Returns:
        ``(initial (K,), transition (K, K))``.
    """
    num_i = initial_counts + initial_pseudocount
    den_i = num_i.sum()
    initial = jnp.where(den_i > 0, num_i / jnp.where(den_i > 0, den_i, 1.0), prev_initial)
    num_t = transition_counts + transition_pseudocount
    den_t = num_t.sum(-1, keepdims=True)
    transition = jnp.where(den_t > 0, num_t / jnp.where(den_t > 0, den_t, 1.0), prev_transition)
    return initial, transition


def markov_log_prior(
    initial: Array,
    transition: Array,
    initial_pseudocount: Array | float = 0.0,
    transition_pseudocount: Array | float = 0.0,
) -> Array:
    """Unnormalised Dirichlet log-prior ``sum a log p`` of the Markov parameters (scalar).

    Args:
        initial: (K,). transition: (K, K). Pseudo-counts as in :func:`markov_m_step`.
    """
    return (
        xlogy(initial_pseudocount, initial).sum() + xlogy(transition_pseudocount, transition).sum()
    )


class EMTrace(NamedTuple):
    """Result of :func:`em_loop` for one start.

    Attributes:
        params: the final parameters (pytree). Their objective is ``objective[num_updates]``.
        objective: (num_iters + 1,) objective after 0, 1, ... updates; entries after the stop
            are NaN.
        num_updates: int32 scalar, number of M-step updates applied.
    """

    params: Any
    objective: Array
    num_updates: Array


def em_loop(
    e_step: Callable[[Any], tuple[Array, Any]],
    m_step: Callable[[Any, Any], Any],
    params: Any,
    num_iters: int,
    tol: Array | float,
) -> EMTrace:
    """Generic EM driver in one ``lax.while_loop`` (call it inside ``jit``; vmap it for restarts).

    Iteration ``i`` runs ``objective_i, stats = e_step(params_i)``; it stops (without updating)
    when ``i == num_iters`` or when ``i > 0`` and ``objective_i - objective_{i-1} < tol``
    (``tol = -inf`` disables the early stop); otherwise ``params_{i+1} = m_step(stats,
    params_i)``. So ``num_iters`` updates cost ``num_iters + 1`` E-steps and the returned
    parameters always come with their exact objective.

    Args:
        e_step: params -> (scalar objective, stats).
        m_step: (stats, params) -> params (same pytree structure and dtypes).
        params: initial parameters (pytree of arrays).
        num_iters: maximum number of updates (static: sets the length of the curve).
        tol: scalar tolerance on the objective increase.

    Returns:
        :class:`EMTrace`.
    """
    obj_dtype = jax.tree_util.tree_leaves(params)[0].dtype
    curve0 = jnp.full((num_iters + 1,), jnp.nan, obj_dtype)
    tol = jnp.asarray(tol, obj_dtype)

    def cond(s: tuple[Any, Array, Array, Array, Array]) -> Array:
        return jnp.logical_not(s[4])

    def body(s: tuple[Any, Array, Array, Array, Array]) -> tuple[Any, Array, Array, Array, Array]:
        p, prev_obj, curve, it, _ = s
        obj, stats = e_step(p)
        obj = obj.astype(obj_dtype)
        curve = curve.at[it].set(obj)
        converged = (it > 0) & (obj - prev_obj < tol)
        stop = converged | (it >= num_iters)
        new_p = m_step(stats, p)
        p = jax.tree_util.tree_map(lambda new, old: jnp.where(stop, old, new), new_p, p)
        return p, obj, curve, it + jnp.where(stop, 0, 1).astype(it.dtype), stop

    init = (params, jnp.asarray(-jnp.inf, obj_dtype), curve0, jnp.int32(0), jnp.bool_(False))
    p, _, curve, it, _ = lax.while_loop(cond, body, init)
    return EMTrace(p, curve, it)


def em_tolerance(tol: Array | float, mask: Array) -> Array:
    """Total tolerance for :func:`em_loop`: ``tol`` per valid step, ``tol * max(sum(mask), 1)``.

    Computed in the graph from the (possibly traced) mask, so a jitted fit and an eager one stop
    at the same iteration. ``tol = -inf`` (no early stop) stays ``-inf``.

    Args:
        tol: scalar tolerance per valid step (may be traced). mask: bool array of valid steps.

    Returns:
        Scalar in the default float type.
    """
    dtype = jnp.result_type(float)
    num_valid = jnp.maximum(jnp.sum(mask, dtype=jnp.int32), 1).astype(dtype)
    return jnp.asarray(tol, dtype) * num_valid


class FitResult(NamedTuple):
    """Result of an emission model's ``fit_em`` (a pytree). R = restarts, I = ``num_iters``.

    Attributes:
        params: the parameters of the best restart (highest final objective), e.g. a
            :class:`hrcjax.hmm.bernoulli.BernoulliHMMParams`.
        all_params: the parameters of every restart, leading axis R.
        objective: (R, I + 1) objective after 0, 1, ..., I updates: total log-likelihood (ML),
            or log-likelihood plus the unnormalised log prior (MAP). Entries after a restart
            stopped are NaN. ``objective[r, num_updates[r]]`` is the objective of
            ``all_params[r]``.
        num_updates: (R,) int32, number of EM updates each restart applied (<= I).
        final_objective: (R,) objective of each restart's final parameters.
        best_restart: int scalar, index of the best restart.
    """

    params: Any
    all_params: Any
    objective: Array
    num_updates: Array
    final_objective: Array
    best_restart: Array


def best_of_restarts(trace: EMTrace) -> FitResult:
    """:class:`FitResult` of a vmapped :func:`em_loop` (every leaf with a leading R axis).

    The best restart has the highest final objective (NaN counts as -inf).
    """
    final = jnp.take_along_axis(trace.objective, trace.num_updates[:, None], axis=1)[:, 0]
    best = jnp.argmax(jnp.where(jnp.isnan(final), -jnp.inf, final))
    best_params = jax.tree_util.tree_map(lambda x: x[best], trace.params)
    return FitResult(best_params, trace.params, trace.objective, trace.num_updates, final, best)


def viterbi_time_major(
    log_lik: Array, mask: Array, initial: Array, transition: Array, unroll: int = 1
) -> Array:
    """Most likely state path (max-product in log space), time-major layout.

    Args:
        log_lik: (T, N, K) per-step log emission likelihoods (``-inf`` allowed, e.g. for
            padding states). mask: (T, N) bool prefix mask.
        initial: (K,); transition: (K, K); zero probabilities are exactly impossible.
        unroll: ``lax.scan`` unroll factor (static).

    Returns:
        (T, N) int32 state indices, -1 at masked steps. Ties go to the lowest state index.
    """
    k = initial.shape[-1]
    ll = jnp.where(mask[..., None], log_lik, 0.0)
    log_a = jnp.log(transition)
    ptr_dtype = jnp.int8 if k <= 127 else jnp.int32

    def shift(x: Array) -> Array:
        # Keep the scores bounded; a row that is -inf everywhere is left as it is.
        mx = jnp.max(x, axis=-1, keepdims=True)
        return x - jnp.where(jnp.isfinite(mx), mx, 0.0)

    delta0 = shift(jnp.log(initial)[None] + ll[0])
    ident = jnp.broadcast_to(jnp.arange(k, dtype=ptr_dtype), delta0.shape)

    def fwd(delta: Array, xs: tuple[Array, Array]) -> tuple[Array, Array]:
        ll_t, m_t = xs
        scores = delta[:, :, None] + log_a[None]  # (N, K_from, K_to)
        new = shift(jnp.max(scores, axis=1) + ll_t)
        ptr = jnp.argmax(scores, axis=1).astype(ptr_dtype)
        # Masked steps: freeze the scores and point every state at itself.
        return jnp.where(m_t[:, None], new, delta), jnp.where(m_t[:, None], ptr, ident)

    delta, ptrs = lax.scan(fwd, delta0, (ll[1:], mask[1:]), unroll=unroll)
    last = jnp.argmax(delta, axis=1).astype(jnp.int32)

    def back(state: Array, ptr_t: Array) -> tuple[Array, Array]:
        prev = jnp.take_along_axis(ptr_t, state[:, None], axis=1)[:, 0].astype(jnp.int32)
        return prev, state

    first, states = lax.scan(back, last, ptrs, reverse=True, unroll=unroll)
    path = jnp.concatenate([first[None], states], axis=0)
    return jnp.where(mask, path, -1)


def viterbi(
    log_lik: Array, mask: Array | None, initial: Array, transition: Array, unroll: int = 1
) -> Array:
    """Most likely state path of each sequence (Viterbi) on a generic log-emission array.

    Args:
        log_lik: (N, T, K) log emission likelihoods ``log p(y_t | H_t = k)``.
        mask: (N, T) bool or None (all valid); valid steps are a prefix of each row.
        initial: (K,) initial distribution. transition: (K, K) row-stochastic.
        unroll: ``lax.scan`` unroll factor (static under jit).

    Returns:
        (N, T) int32 ``argmax_h p(h_1..L_n, y_1..L_n)`` of each sequence, -1 at masked steps.
    """
    ll_tm, mask_tm = _to_time_major(log_lik, mask)
    return jnp.swapaxes(viterbi_time_major(ll_tm, mask_tm, initial, transition, unroll), 0, 1)
