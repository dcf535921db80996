"""Bernoulli hidden Markov model (thesis Sec 4.1.3): inference, sampling and Baum-Welch EM.

The task model of thesis Chapter 4 is an HMM whose observation at each step is a vector of D
independent binary features, ``p(y_t | H_t = k) = prod_d p_kd^y_td (1 - p_kd)^(1 - y_td)``.
This module supplies the Bernoulli part (parameters, emission log-likelihoods as one matrix
product, emission M-step, sampling) on top of the emission-agnostic engine in
:mod:`hrcjax.hmm.core` (recursions, Viterbi, EM driver, :class:`~hrcjax.hmm.core.FitResult`)
and the shared input checks of :mod:`hrcjax.hmm.checks`. :func:`fit_em` starts from random
parameters (default) or from the data-driven start of :func:`data_params` (``init="data"``:
one state per (observation, previous observation) context, :func:`observation_contexts`),
which the Sec 4.2 reproduction uses for its noise-free object features.

Shapes: N sequences, T steps, D binary features, K hidden states. ``obs`` is (N, T, D) with
values 0/1 (any numeric or bool dtype), ``mask`` is (N, T) bool with the valid steps of every row
forming a prefix (None means all steps valid). Observations at masked steps are ignored (they
may hold any value, NaN included). Every public function works eagerly and under
``jit``/``vmap``: concrete inputs are validated on the host (``ValueError`` naming the argument
and the bad sequence/step/feature), traced ones only by shape. The compiled kernels are
module-level ``jax.jit`` functions of pure ``_*_impl`` functions, so each shape compiles once per
process.

Precision: computations run in JAX's default float type (float32, or float64 inside
``jax.enable_x64(True)``). Emission probabilities of exactly 0 or 1 are floored at the float
type's smallest normal number inside the logarithms, so log-likelihoods stay finite.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.scipy.special import xlogy

from hrcjax.hmm import checks, core
from hrcjax.hmm.core import FitResult

Array = jax.Array
ArrayLike = Any

__all__ = [
    "BernoulliHMMParams",
    "FitResult",
    "emission_log_likelihoods",
    "log_likelihood",
    "filter",
    "smooth",
    "posteriors",
    "viterbi",
    "predict",
    "sample",
    "random_params",
    "state_mask",
    "fit_em",
    "observation_contexts",
    "data_params",
]

_float = checks.float_dtype


class BernoulliHMMParams(NamedTuple):
    """Parameters of a Bernoulli HMM (a pytree).

    Attributes:
        initial: (K,) ``P(H_1 = k)``.
        transition: (K, K) ``transition[i, j] = P(H_{t+1} = j | H_t = i)``, rows sum to 1.
        emission: (K, D) ``emission[k, d] = P(y_td = 1 | H_t = k)``.

    Construct with :meth:`create` to validate; the bare constructor does no checks (use it inside
    traced code).
    """

    initial: Array
    transition: Array
    emission: Array

    @property
    def num_states(self) -> int:
        """K."""
        return int(self.initial.shape[-1])

    @property
    def num_features(self) -> int:
        """D."""
        return int(self.emission.shape[-1])

    @classmethod
    def create(
        cls, initial: ArrayLike, transition: ArrayLike, emission: ArrayLike, atol: float = 1e-4
    ) -> BernoulliHMMParams:
        """Validated constructor (jit-safe: traced arguments get shape checks only).

        Args:
            initial: (K,) probabilities summing to 1.
            transition: (K, K) rows summing to 1.
            emission: (K, D) probabilities in [0, 1].
            atol: tolerance on the row sums.

        Raises:
            ValueError: on wrong shapes, NaN/inf, negative or > 1 entries, or rows not summing
                to 1.
        """
        init, trans = checks.check_markov(initial, transition, atol)
        em = checks.check_matrix(emission, "emission", init.shape[0], probabilities=True)
        f = _float()
        return cls(jnp.asarray(init, f), jnp.asarray(trans, f), jnp.asarray(em, f))


# --------------------------------------------------------------------------------------------
# validation (host checks on concrete inputs only, see hrcjax.hmm.checks)


def _check_obs(obs: ArrayLike, mask: ArrayLike | None) -> tuple[Array, Array]:
    """Validate obs (N, T, D) binary at valid steps; returns float obs (zeros at masked) + mask."""
    return checks.check_obs(obs, mask, binary=True)


def _check_params(params: BernoulliHMMParams, d: int | None = None) -> BernoulliHMMParams:
    if not isinstance(params, BernoulliHMMParams):
        raise ValueError("params must be a BernoulliHMMParams")
    k = params.initial.shape[-1]
    if params.transition.shape != (k, k) or params.emission.shape[0] != k:
        raise ValueError(
            "inconsistent parameter shapes: initial "
            f"{params.initial.shape}, transition {params.transition.shape}, emission "
            f"{params.emission.shape}"
        )
    if d is not None and params.emission.shape[1] != d:
        raise ValueError(
            f"obs has D = {d} features but the emission matrix has {params.emission.shape[1]}"
        )
    f = _float()
    return BernoulliHMMParams(*(jnp.asarray(x, f) for x in params))


# --------------------------------------------------------------------------------------------
# kernels


def emission_log_likelihoods(emission: Array, obs: Array) -> Array:
    """Bernoulli log-likelihoods ``log p(y | H = k)`` as one matrix product.

    ``obs @ log(p).T + (1 - obs) @ log(1 - p).T``, written as
    ``obs @ (log p - log(1 - p)).T + sum_d log(1 - p)``.

    Args:
        emission: (K, D) probabilities. obs: (..., D) 0/1 floats.

    Returns:
        (..., K) log-likelihoods.
    """
    tiny = jnp.finfo(emission.dtype).tiny
    log_p = jnp.log(jnp.maximum(emission, tiny))
    log_q = jnp.log(jnp.maximum(1.0 - emission, tiny))
    return obs @ (log_p - log_q).T + log_q.sum(-1)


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


def _masked_log_lik(emission: Array, obs: Array, state_mask: Array | None) -> Array:
    """Emission log-likelihoods (..., K), ``-inf`` for padding states (``state_mask`` False).

    A padding state then gets ``b = 0`` in the scaled recursions of :mod:`hrcjax.hmm.core`
    (exactly zero forward, smoothed and filtered mass, no share in the per-step maximum), so the
    real states' results equal those of the unpadded model up to float rounding.
    """
    log_lik = emission_log_likelihoods(emission, obs)
    if state_mask is None:
        return log_lik
    return jnp.where(state_mask, log_lik, -jnp.inf)


def _forward_backward_impl(
    params: BernoulliHMMParams,
    obs: Array,
    mask: Array,
    state_mask: Array | None = None,
    unroll: int = 1,
) -> core.ForwardBackwardResult:
    log_lik = _masked_log_lik(params.emission, obs, state_mask)
    return core.forward_backward(log_lik, mask, params.initial, params.transition, unroll)


def _forward_impl(
    params: BernoulliHMMParams,
    obs: Array,
    mask: Array,
    state_mask: Array | None = None,
    unroll: int = 1,
) -> tuple[Array, Array]:
    log_lik = _masked_log_lik(params.emission, obs, state_mask)
    return core.forward_filter(log_lik, mask, params.initial, params.transition, unroll)


def _viterbi_impl(
    params: BernoulliHMMParams,
    obs: Array,
    mask: Array,
    state_mask: Array | None = None,
    unroll: int = 1,
) -> Array:
    log_lik = _masked_log_lik(params.emission, obs, state_mask)
    return core.viterbi(log_lik, mask, params.initial, params.transition, unroll)


# ``unroll`` is static: it changes the compiled scan.
_forward_backward_jit = jax.jit(_forward_backward_impl, static_argnames=("unroll",))
_forward_jit = jax.jit(_forward_impl, static_argnames=("unroll",))
_viterbi_jit = jax.jit(_viterbi_impl, static_argnames=("unroll",))


def state_mask(num_states: int | Array, padded_states: int) -> Array:
    """``(padded_states,)`` bool, True for the ``num_states`` real states (the leading ones).

    Args:
        num_states: number of real states K (Python int or traced int32 scalar).
        padded_states: the padded size K_pad >= K (static).
    """
    return jnp.arange(padded_states) < jnp.asarray(num_states, jnp.int32)


def _prepare(
    params: BernoulliHMMParams,
    obs: ArrayLike,
    mask: ArrayLike | None,
    num_states: int | Array | None = None,
) -> tuple[BernoulliHMMParams, Array, Array, Array | None]:
    """Validated (params, obs, mask, state mask or None) for the inference wrappers."""
    o, m = _check_obs(obs, mask)
    p = _check_params(params, o.shape[-1])
    if num_states is None:
        return p, o, m, None
    kp = p.initial.shape[-1]
    if checks.is_concrete(num_states) and not 1 <= int(num_states) <= kp:
        raise ValueError(f"num_states must lie in 1..{kp} (the parameters' K), got {num_states}")
    return p, o, m, state_mask(num_states, kp)


def log_likelihood(
    params: BernoulliHMMParams,
    obs: ArrayLike,
    mask: ArrayLike | None = None,
    *,
    num_states: int | Array | None = None,
) -> Array:
    """Log-likelihood ``log p(y_1..y_{L_n})`` of each sequence.

    Args:
        params: :class:`BernoulliHMMParams` with K states, D features.
        obs: (N, T, D) binary observations.
        mask: (N, T) bool prefix mask or None (all valid).
        num_states: for padded parameters (see :func:`fit_em`'s ``padded_states``), the
            number of real states; the others get zero mass. None: all K states are real.

    Returns:
        (N,) log-likelihoods (0 for an empty sequence).
    """
    params, o, m, sm = _prepare(params, obs, mask, num_states)
    return _forward_jit(params, o, m, sm)[0]


def filter(
    params: BernoulliHMMParams,
    obs: ArrayLike,
    mask: ArrayLike | None = None,
    *,
    num_states: int | Array | None = None,
) -> Array:
    """Filtered posteriors ``P(H_t = k | y_1..t)``.

    Args:
        params: :class:`BernoulliHMMParams`. obs: (N, T, D) binary. mask: (N, T) or None.
        num_states: for padded parameters (see :func:`fit_em`'s ``padded_states``), the
            number of real states; the others get zero mass. None: all K states are real.

    Returns:
        (N, T, K), rows summing to 1 at valid steps, zeros at masked steps.
    """
    params, o, m, sm = _prepare(params, obs, mask, num_states)
    return _forward_jit(params, o, m, sm)[1]


def smooth(
    params: BernoulliHMMParams,
    obs: ArrayLike,
    mask: ArrayLike | None = None,
    *,
    num_states: int | Array | None = None,
) -> Array:
    """Smoothed posteriors ``P(H_t = k | y_1..L_n)`` (the "soft Viterbi" decoding of Eq 4.1).

    Args:
        params: :class:`BernoulliHMMParams`. obs: (N, T, D) binary. mask: (N, T) or None.
        num_states: for padded parameters (see :func:`fit_em`'s ``padded_states``), the
            number of real states; the others get zero mass. None: all K states are real.

    Returns:
        (N, T, K), rows summing to 1 at valid steps, zeros at masked steps.
    """
    params, o, m, sm = _prepare(params, obs, mask, num_states)
    return _forward_backward_jit(params, o, m, sm).smoothed


def posteriors(
    params: BernoulliHMMParams,
    obs: ArrayLike,
    mask: ArrayLike | None = None,
    *,
    num_states: int | Array | None = None,
) -> core.ForwardBackwardResult:
    """Log-likelihoods, filtered and smoothed posteriors in one forward-backward pass.

    Args:
        params: :class:`BernoulliHMMParams`. obs: (N, T, D) binary. mask: (N, T) or None.
        num_states: for padded parameters (see :func:`fit_em`'s ``padded_states``), the
            number of real states; the others get zero mass. None: all K states are real.

    Returns:
        :class:`hrcjax.hmm.core.ForwardBackwardResult`: ``log_likelihood`` (N,), ``filtered``
        (N, T, K) and ``smoothed`` (N, T, K), zeros at masked steps.
    """
    params, o, m, sm = _prepare(params, obs, mask, num_states)
    return _forward_backward_jit(params, o, m, sm)


def viterbi(
    params: BernoulliHMMParams,
    obs: ArrayLike,
    mask: ArrayLike | None = None,
    *,
    num_states: int | Array | None = None,
) -> Array:
    """Most likely state path of each sequence (Viterbi, the "hard" decoding of Eq 4.1).

    Args:
        params: :class:`BernoulliHMMParams`. obs: (N, T, D) binary. mask: (N, T) or None.
        num_states: for padded parameters (see :func:`fit_em`'s ``padded_states``), the
            number of real states; padding states are never on the path. None: all K real.

    Returns:
        (N, T) int32 state indices, -1 at masked steps.
    """
    params, o, m, sm = _prepare(params, obs, mask, num_states)
    return _viterbi_jit(params, o, m, sm)


def predict(filtered: ArrayLike, params: BernoulliHMMParams, dt: int | Array = 1) -> Array:
    """Anticipated state distribution (thesis Eqs 4.2-4.3): ``P(H_{t+dt} | y_1..t)``.

    ``filtered @ A^dt``, with ``A^dt`` by repeated squaring (O(log dt) products; ``dt`` may be a
    traced integer under jit).

    Args:
        filtered: (..., K) filtered posteriors, e.g. the output of :func:`filter`.
        params: :class:`BernoulliHMMParams` (only ``transition`` is used).
        dt: integer anticipation >= 0.

    Returns:
        (..., K) predicted distributions.
    """
    if checks.is_concrete(dt):
        dt_np = np.asarray(dt)
        if dt_np.ndim != 0 or not np.issubdtype(dt_np.dtype, np.integer) or dt_np < 0:
            raise ValueError(f"dt must be an integer >= 0, got {dt!r}")
    filtered = jnp.asarray(filtered)
    if filtered.shape[-1] != params.transition.shape[-1]:
        raise ValueError(
            f"filtered has {filtered.shape[-1]} states, transition has {params.transition.shape}"
        )
    return core.predict_states(filtered, jnp.asarray(params.transition, filtered.dtype), dt)


def _sample_impl(
    key: Array, params: BernoulliHMMParams, num_sequences: int, num_steps: int
) -> tuple[Array, Array]:
    k0, k_tr, k_em = jax.random.split(key, 3)
    log_a = jnp.log(params.transition)
    h0 = jax.random.categorical(k0, jnp.log(params.initial), shape=(num_sequences,))

    def step(h: Array, k: Array) -> tuple[Array, Array]:
        h = jax.random.categorical(k, log_a[h])
        return h, h

    _, hs = lax.scan(step, h0, jax.random.split(k_tr, num_steps - 1))
    states = jnp.concatenate([h0[None], hs], axis=0).T.astype(jnp.int32)
    obs = jax.random.bernoulli(k_em, params.emission[states]).astype(jnp.int32)
    return obs, states


# The sizes set the output shapes, hence static.
_sample_jit = jax.jit(_sample_impl, static_argnames=("num_sequences", "num_steps"))


def sample(
    key: Array, params: BernoulliHMMParams, num_sequences: int, num_steps: int
) -> tuple[Array, Array]:
    """Draw sequences from the HMM.

    Args:
        key: a ``jax.random`` key.
        params: :class:`BernoulliHMMParams` with K states and D features.
        num_sequences: N (static: sets the compiled shape).
        num_steps: T >= 1 (static).

    Returns:
        ``(obs, states)``: obs (N, T, D) int32 in {0, 1}, states (N, T) int32 in [0, K).
    """
    n, t = checks.check_sample_sizes(num_sequences, num_steps)
    return _sample_jit(key, _check_params(params), n, t)


def _random_params_impl(
    key: Array, num_states: int, num_features: int, num_restarts: int
) -> BernoulliHMMParams:
    f = _float()
    r, k, d = num_restarts, num_states, num_features
    # One uniform draw for everything: Dirichlet(1, ..., 1) rows are normalised Exp(1) draws
    # (-log U), which compiles far smaller than jax.random.dirichlet's gamma rejection loops.
    u = jax.random.uniform(key, (r, k + k * k + k * d), f, minval=jnp.finfo(f).tiny, maxval=1.0)
    e_init = -jnp.log(u[:, :k])
    e_trans = -jnp.log(u[:, k : k + k * k]).reshape(r, k, k)
    initial = e_init / e_init.sum(-1, keepdims=True)
    transition = e_trans / e_trans.sum(-1, keepdims=True)
    emission = 0.01 + 0.98 * u[:, k + k * k :].reshape(r, k, d)
    return BernoulliHMMParams(initial, transition, emission)


_random_params_jit = jax.jit(
    _random_params_impl, static_argnames=("num_states", "num_features", "num_restarts")
)


def _padded_random_params(
    key: Array, num_states: Array, padded_states: int, num_features: int, num_restarts: int
) -> BernoulliHMMParams:
    """:func:`_random_params_impl`'s draw for a traced K, padded to ``padded_states`` states.

    The real K-state parameters are the same numbers as the unpadded draw: the threefry bits of
    a flat ``uniform`` draw depend only on the element's flat index (``jax_threefry_partitionable``,
    JAX's default), so the (R, K + K^2 + K D) draw is gathered out of one draw of the padded
    size. Padding states get initial probability 0, no transitions in (a self-loop out) and
    emission 0.5.
    """
    f = _float()
    kp, d, r = padded_states, num_features, num_restarts
    k = jnp.asarray(num_states, jnp.int32)
    n_max = kp + kp * kp + kp * d
    u = jax.random.uniform(key, (r * n_max,), f, minval=jnp.finfo(f).tiny, maxval=1.0)
    i = jnp.arange(kp, dtype=jnp.int32)
    real = i < k
    base = jnp.arange(r, dtype=jnp.int32)[:, None, None] * (k + k * k + k * d)  # (R, 1, 1)

    def take(idx: Array, valid: Array) -> Array:
        return jnp.where(valid, u[jnp.clip(idx, 0, r * n_max - 1)], 1.0)

    e_init = jnp.where(real, -jnp.log(take(base[:, 0] + i, real)), 0.0)  # (R, Kp)
    both = real[:, None] & real[None, :]
    e_trans = jnp.where(both, -jnp.log(take(base + k + i[:, None] * k + i, both)), 0.0)
    initial = e_init / e_init.sum(-1, keepdims=True)
    rows = e_trans.sum(-1, keepdims=True)
    eye = jnp.eye(kp, dtype=f)
    transition = jnp.where(real[:, None], e_trans / jnp.where(real[:, None], rows, 1.0), eye)
    em_idx = base + k + k * k + i[:, None] * d + jnp.arange(d, dtype=jnp.int32)
    emission = jnp.where(real[:, None], 0.01 + 0.98 * take(em_idx, real[:, None]), 0.5)
    return BernoulliHMMParams(initial, transition, emission)


def random_params(
    key: Array, num_states: int, num_features: int, num_restarts: int | None = None
) -> BernoulliHMMParams:
    """Random starting parameters (the initialisation :func:`fit_em` uses).

    ``initial`` and every transition row ~ Dirichlet(1, ..., 1); emissions ~ Uniform(0.01, 0.99).

    Args:
        key: a ``jax.random`` key.
        num_states: K >= 1 (static). num_features: D >= 1 (static).
        num_restarts: R (static) for a stacked (R, ...) batch, or None for a single set.

    Returns:
        :class:`BernoulliHMMParams` with shapes (K,), (K, K), (K, D) (leading R if given).
    """
    k = checks.check_int(num_states, "num_states", 1)
    d = checks.check_int(num_features, "num_features", 1)
    r = 1 if num_restarts is None else checks.check_int(num_restarts, "num_restarts", 1)
    p = _random_params_jit(key, k, d, r)
    if num_restarts is None:
        return jax.tree_util.tree_map(lambda x: x[0], p)
    return p


def _fit_em_impl(
    init: BernoulliHMMParams,
    obs: Array,
    mask: Array,
    prior: tuple[Array, Array, Array, Array],
    tol: Array,
    state_mask: Array | None,
    num_iters: int,
    unroll: int,
) -> FitResult:
    """Batched EM over restarts. init: stacked (R, ...); obs (N, T, D); mask (N, T);
    tol: per valid step (-inf: no early stop); state_mask (K,) bool or None (padding False)."""
    k = init.initial.shape[-1]
    d = obs.shape[-1]
    # Time-major layout once, outside the loop.
    obs_tm = jnp.swapaxes(obs, 0, 1)  # (T, N, D)
    mask_tm = jnp.swapaxes(mask, 0, 1)  # (T, N)
    obs_flat = obs_tm.reshape(-1, d)
    a_init, a_trans, a_em, b_em = prior

    def e_step(p: BernoulliHMMParams) -> tuple[Array, tuple[core.PosteriorStats, Array]]:
        log_lik = _masked_log_lik(p.emission, obs_tm, state_mask)  # (T, N, K)
        st = core.posterior_stats_time_major(log_lik, mask_tm, p.initial, p.transition, unroll)
        objective = st.log_likelihood.sum() + _log_prior(p, prior)
        return objective, st

    def m_step(st: core.PosteriorStats, p: BernoulliHMMParams) -> BernoulliHMMParams:
        initial, transition = core.markov_m_step(
            st.initial_counts, st.transition_counts, p.initial, p.transition, a_init, a_trans
        )
        emission = _emission_m_step(st.smoothed.reshape(-1, k), obs_flat, p.emission, a_em, b_em)
        return BernoulliHMMParams(initial, transition, emission)

    tol_total = core.em_tolerance(tol, mask)

    def run(p0: BernoulliHMMParams) -> core.EMTrace:
        return core.em_loop(e_step, m_step, p0, num_iters, tol_total)

    return core.best_of_restarts(jax.vmap(run)(init))


# num_iters sets the length of the objective curve, unroll the compiled scans: static.
_fit_em_jit = jax.jit(_fit_em_impl, static_argnames=("num_iters", "unroll"))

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
    a call under ``jit`` (traced mask) stops at the same iteration as an eager one.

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
            states with ``fold_in(key, r)``) or a :class:`BernoulliHMMParams` (same as
            ``init_params``).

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
    o, m = _check_obs(obs, mask)
    d = o.shape[-1]
    if isinstance(init, BernoulliHMMParams):
        if init_params is not None:
            raise ValueError("give the starting parameters as init or init_params, not both")
        init_params, init = init, "random"
    elif init not in ("random", "data"):
        raise ValueError(f"init must be 'random', 'data' or a BernoulliHMMParams, got {init!r}")
    if init_params is None and init == "data":
        if not traced_k:
            num_states = int(num_states)
        keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(r))
        init = jax.vmap(lambda kk: data_params(kk, o, m, num_states, padded_states=k))(keys)
    elif init_params is None and padded_states is None:
        init = _random_params_jit(key, k, d, r)
    elif init_params is None:
        init = _padded_random_params(key, num_states, k, d, r)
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
    return _fit_em_jit(init, o, m, prior, tol, real, iters, unroll)


# --------------------------------------------------------------------------------------------
# data-driven start (thesis Sec 4.2 reproduction issue; see :func:`data_params`)


def _pack_bits(bits: Array) -> Array:
    """(M, C) 0/1 -> (M, ceil(C / 30)) int32 codes, 30 bits per code (exact, no hashing)."""
    m, c = bits.shape
    chunks = -(-c // 30)
    padded = jnp.pad(bits.astype(jnp.int32), ((0, 0), (0, chunks * 30 - c)))
    weights = (2 ** jnp.arange(30, dtype=jnp.int32))
    return (padded.reshape(m, chunks, 30) * weights).sum(-1)


def _contexts_impl(obs: Array, mask: Array, history: int = 1) -> tuple[Array, Array, Array]:
    n, t, d = obs.shape
    y = obs > 0.5
    parts = [y]
    for h in range(1, history + 1):  # static, small: the h-th previous row and its presence
        prev = jnp.concatenate([jnp.zeros((n, min(h, t), d), bool), y[:, : max(t - h, 0)]], 1)
        parts += [prev, jnp.broadcast_to((jnp.arange(t) < h)[None, :, None], (n, t, 1))]
    bits = jnp.concatenate(parts, -1)
    codes = _pack_bits(bits.reshape(n * t, bits.shape[-1]))
    valid = mask.reshape(-1)
    # lexsort: last key is primary; invalid rows sort last.
    keys = [codes[:, i] for i in range(codes.shape[1] - 1, -1, -1)] + [~valid]
    order = jnp.lexsort(keys)
    sc, sv = codes[order], valid[order]
    new = jnp.concatenate([jnp.ones((1,), bool), jnp.any(sc[1:] != sc[:-1], axis=-1)]) & sv
    gid_sorted = jnp.cumsum(new) - 1
    gid = jnp.zeros(n * t, jnp.int32).at[order].set(gid_sorted.astype(jnp.int32))
    gid = jnp.where(valid, gid, -1).reshape(n, t)
    counts = jax.ops.segment_sum(valid.astype(jnp.int32), jnp.where(valid, gid.reshape(-1), 0),
                                 num_segments=n * t)
    return gid, new.sum().astype(jnp.int32), counts


_contexts_jit = jax.jit(_contexts_impl, static_argnames=("history",))


def observation_contexts(obs: ArrayLike, mask: ArrayLike | None = None,
                         history: int = 1) -> tuple[Array, Array, Array]:
    """Ids of the (observation, previous observation) pairs of every valid step.

    A step's *context* is its observation together with the previous step's (the first step of
    a sequence has its own "no previous observation" context). A context's bits
    ``[y_t, y_{t-1}, first]`` (2D + 1) are packed 30 to an integer (bit j of a chunk weighs
    2^j) and contexts are numbered 0..G-1 in increasing order of these codes (first chunk
    first), so the numbering depends only on which pairs occur.

    With ``history = h`` a context is the observation with the h previous ones (each with a
    "present" bit); ``h >= T - 1`` numbers whole observation prefixes.

    Args:
        obs: (N, T, D) binary observations. mask: (N, T) bool prefix mask or None.
        history: h >= 1 previous observations in a context (static; default 1: pairs).

    Returns:
        ``(ids, num_contexts, counts)``: ids (N, T) int32 (-1 at masked steps), G () int32, and
        counts (N*T,) int32, the number of valid steps in context g at index g (0 beyond G).
        Jittable; one compilation per shape.
    """
    o, m = _check_obs(obs, mask)
    return _contexts_jit(o, m, checks.check_int(history, "history", 1))


def _data_params_impl(
    key: Array,
    obs: Array,
    mask: Array,
    num_states: Array,
    padded_states: int,
    smoothing: Array,
    jitter: Array,
    copy_weight: Array,
) -> BernoulliHMMParams:
    f = _float()
    n, t, d = obs.shape
    kp = padded_states
    gid, g, counts = _contexts_impl(obs, mask)
    k = jnp.asarray(num_states, jnp.int32)
    m_rows = n * t
    # Contexts by decreasing frequency, ties by context id (their lexicographic order).
    cid = jnp.arange(m_rows, dtype=jnp.int32)
    by_freq = jnp.lexsort((cid, -counts))  # by_freq[r]: context of frequency rank r
    rank = jnp.zeros(m_rows, jnp.int32).at[by_freq].set(cid)
    i = jnp.arange(kp, dtype=jnp.int32)
    real = i < k
    used = jnp.minimum(k, g)  # contexts that get a state
    prim = jnp.where(real, i % jnp.maximum(g, 1), 0)  # the frequency rank state i copies
    copies = jnp.where(prim < used, (k - 1 - prim) // jnp.maximum(g, 1) + 1, 1).astype(f)
    # Share of a context's incoming mass for each of its states: 1 for the first, copy_weight
    # for each copy, normalised.
    dup = (i >= g)[:, None]
    share = jnp.where(dup[:, 0], copy_weight, 1.0) / (1.0 + (copies - 1.0) * copy_weight)
    # One representative observation per context.
    flat_obs = obs.reshape(m_rows, d)
    flat_gid = gid.reshape(-1)
    rep = jnp.zeros((m_rows, d), f).at[jnp.where(flat_gid >= 0, flat_gid, m_rows)].set(
        flat_obs.astype(f), mode="drop")
    y = rep[by_freq[prim]]  # (Kp, D)
    u = jax.random.uniform(key, (kp, d), f)
    y = jnp.where(dup, (1.0 - jitter) * y + jitter * u, y)
    eps = 0.01
    emission = jnp.where(real[:, None], eps + (1.0 - 2 * eps) * y, 0.5)
    # Empirical counts between frequency ranks (only ranks < used have a state).
    st = jnp.where(gid >= 0, rank[jnp.maximum(gid, 0)], kp)  # (N, T) rank, kp if masked
    st = jnp.where(st < used, st, kp)
    a, b = st[:, :-1].reshape(-1), st[:, 1:].reshape(-1)
    ok = (a < kp) & (b < kp)
    pc = jnp.zeros((kp + 1, kp + 1), f).at[jnp.where(ok, a, kp), jnp.where(ok, b, kp)].add(1.0)
    pc = pc[:kp, :kp]
    c0 = jnp.zeros(kp + 1, f).at[st[:, 0]].add(1.0)[:kp]
    both = real[:, None] & real[None, :]
    trans = jnp.where(both, pc[prim[:, None], prim[None, :]] * share[None, :], 0.0)
    kf = k.astype(f)
    uniform = jnp.where(both, 1.0 / kf, 0.0)
    rows = trans.sum(-1, keepdims=True)
    emp = jnp.where(rows > 0, trans / jnp.where(rows > 0, rows, 1.0), uniform)
    transition = jnp.where(real[:, None], (1.0 - smoothing) * emp + smoothing * uniform,
                           jnp.eye(kp, dtype=f))
    init = jnp.where(real, c0[prim] * share, 0.0)
    init_emp = jnp.where(init.sum() > 0, init / jnp.maximum(init.sum(), 1e-30),
                         jnp.where(real, 1.0 / kf, 0.0))
    initial = jnp.where(real, (1.0 - smoothing) * init_emp + smoothing / kf, 0.0)
    return BernoulliHMMParams(initial, transition, emission)


_data_params_jit = jax.jit(_data_params_impl, static_argnames=("padded_states",))


def data_params(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike | None,
    num_states: int | Array,
    *,
    padded_states: int | None = None,
    smoothing: float | Array = 0.01,
    jitter: float | Array = 0.1,
    copy_weight: float | Array = 1.0,
) -> BernoulliHMMParams:
    """Data-driven starting parameters: one hidden state per observed context.

    The statistics are the (observation, previous observation) pairs of the valid steps
    (:func:`observation_contexts`) and the counts of consecutive pairs:

    - contexts are ranked by how many valid steps they cover (ties: lower context id of
      :func:`observation_contexts` first; no randomness);
    - **K <= G** (G distinct contexts): state r is the context of rank r; the G - K rarest
      contexts get no state (EM then explains them with the nearest states);
    - **K > G**: states G, G+1, ... copy contexts 0, 1, ... again (state i copies rank
      ``i mod G``); a context's incoming counts (and first-step counts) are split among its
      states in the ratio 1 : ``copy_weight`` : ``copy_weight`` ... (1: equally), and copies
      get their emissions mixed with ``jitter`` of a uniform draw from ``key`` (the only use
      of the key) so EM can tell them apart;
    - emission of a state: its context's observation mapped to ``0.01 + 0.98 y``;
    - transition row: the empirical successor frequencies, ``(1 - smoothing) * empirical +
      smoothing * uniform`` over the K states (a row without successors, e.g. a last step, is
      uniform); initial: the first steps' contexts, smoothed the same way.

    Args:
        key: ``jax.random`` key (jitter of duplicate states only).
        obs: (N, T, D) binary observations. mask: (N, T) bool prefix mask or None.
        num_states: K >= 1 (static unless ``padded_states`` is given).
        padded_states: K_pad >= K (static) for a padded model whose states >= K are inert
            (initial 0, self-loop, emission 0.5, as in :func:`fit_em`), or None.
        smoothing: weight in [0, 1] of the uniform part of the initial and transition rows.
        jitter: weight in [0, 1] of the uniform draw in duplicate states' emissions.
        copy_weight: weight in [0, 1] of each duplicate state's share of its context's counts
            relative to the first state of that context (1: equal shares).

    Returns:
        :class:`BernoulliHMMParams` with K (or K_pad) states. Jittable; compiles once per shape.
    """
    o, m = _check_obs(obs, mask)
    if padded_states is None:
        if not checks.is_concrete(num_states):
            raise ValueError("num_states must be a static integer unless padded_states is given")
        kp = checks.check_int(num_states, "num_states", 1)
    else:
        kp = checks.check_int(padded_states, "padded_states", 1)
        if checks.is_concrete(num_states) and not 1 <= int(num_states) <= kp:
            raise ValueError(f"num_states must lie in 1..padded_states, got {num_states!r}")
    for name, v in (("smoothing", smoothing), ("jitter", jitter), ("copy_weight", copy_weight)):
        if checks.is_concrete(v) and not 0.0 <= float(v) <= 1.0:
            raise ValueError(f"{name} must lie in [0, 1], got {v!r}")
    f = _float()
    return _data_params_jit(key, o, m, jnp.asarray(num_states, jnp.int32), kp,
                            jnp.asarray(smoothing, f), jnp.asarray(jitter, f),
                            jnp.asarray(copy_weight, f))
