"""Inference in the Bernoulli HMM (thesis Sec 4.1.3, Eqs 4.1-4.3).

:func:`log_likelihood`, :func:`filter`, :func:`smooth`, :func:`posteriors` (forward-backward),
:func:`viterbi` and the k-step :func:`predict` of the anticipated state: input checks on the
host, then a module-level jitted kernel on the engine of :mod:`hrcjax.hmm.core` (one compile
per shape). ``num_states=`` masks the padding states of a padded fit.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.hmm import checks, core
from hrcjax.hmm.bernoulli.model import (
    Array,
    ArrayLike,
    BernoulliHMMParams,
    check_obs,
    check_params,
    masked_log_lik,
    state_mask,
)

__all__ = [
    "forward_backward_jit",
    "log_likelihood",
    "filter",
    "smooth",
    "posteriors",
    "viterbi",
    "predict",
]


def _forward_backward_impl(
    params: BernoulliHMMParams,
    obs: Array,
    mask: Array,
    state_mask: Array | None = None,
    unroll: int = 1,
) -> core.ForwardBackwardResult:
    log_lik = masked_log_lik(params.emission, obs, state_mask)
    return core.forward_backward(log_lik, mask, params.initial, params.transition, unroll)


def _forward_impl(
    params: BernoulliHMMParams,
    obs: Array,
    mask: Array,
    state_mask: Array | None = None,
    unroll: int = 1,
) -> tuple[Array, Array]:
    log_lik = masked_log_lik(params.emission, obs, state_mask)
    return core.forward_filter(log_lik, mask, params.initial, params.transition, unroll)


def _viterbi_impl(
    params: BernoulliHMMParams,
    obs: Array,
    mask: Array,
    state_mask: Array | None = None,
    unroll: int = 1,
) -> Array:
    log_lik = masked_log_lik(params.emission, obs, state_mask)
    return core.viterbi(log_lik, mask, params.initial, params.transition, unroll)


# ``unroll`` is static: it changes the compiled scan.
#: The compiled forward-backward on validated inputs: ``forward_backward_jit(params, obs,
#: mask, state_mask=None, unroll=1)`` with obs (N, T, D) float, mask (N, T) bool, state_mask
#: (K,) bool or None -> :class:`hrcjax.hmm.core.ForwardBackwardResult` (what
#: :func:`posteriors` returns, without its input checks).
forward_backward_jit = jax.jit(_forward_backward_impl, static_argnames=("unroll",))
_forward_jit = jax.jit(_forward_impl, static_argnames=("unroll",))
_viterbi_jit = jax.jit(_viterbi_impl, static_argnames=("unroll",))


# --------------------------------------------------------------------------------------------
# public inference functions


def _prepare(
    params: BernoulliHMMParams,
    obs: ArrayLike,
    mask: ArrayLike | None,
    num_states: int | Array | None = None,
) -> tuple[BernoulliHMMParams, Array, Array, Array | None]:
    """Validated (params, obs, mask, state mask or None) for the inference wrappers."""
    o, m = check_obs(obs, mask)
    p = check_params(params, o.shape[-1])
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
    return forward_backward_jit(params, o, m, sm).smoothed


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
    return forward_backward_jit(params, o, m, sm)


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
