"""The Bernoulli HMM of the task model (thesis Sec 4.1.3): parameters, emissions, sampling.

``p(y_t | H_t = k) = prod_d p_kd^y_td (1 - p_kd)^(1 - y_td)``: :class:`BernoulliHMMParams`, the
emission log-likelihoods as one matrix product (:func:`emission_log_likelihoods`, with padding
states masked out by :func:`masked_log_lik` / :func:`state_mask`), :func:`sample` and the input
checks every Bernoulli function runs first.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from hrcjax.hmm import checks

Array = jax.Array
ArrayLike = Any

__all__ = [
    "BernoulliHMMParams",
    "check_obs",
    "check_params",
    "emission_log_likelihoods",
    "masked_log_lik",
    "state_mask",
    "sample",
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


# --------------------------------------------------------------------------------------------
# validation (host checks on concrete inputs only, see hrcjax.hmm.checks)


def check_obs(obs: ArrayLike, mask: ArrayLike | None) -> tuple[Array, Array]:
    """Validate obs (N, T, D) binary at valid steps; returns float obs (zeros at masked) + mask."""
    return checks.check_obs(obs, mask, binary=True)


def check_params(params: BernoulliHMMParams, d: int | None = None) -> BernoulliHMMParams:
    """``params`` with consistent (K,), (K, K), (K, D) shapes (D = ``d`` unless None), cast to
    the default float type; ``ValueError`` otherwise."""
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
# emissions and sampling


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


def masked_log_lik(emission: Array, obs: Array, state_mask: Array | None) -> Array:
    """Emission log-likelihoods (..., K), ``-inf`` for padding states (``state_mask`` False).

    A padding state then gets ``b = 0`` in the scaled recursions of :mod:`hrcjax.hmm.core`
    (exactly zero forward, smoothed and filtered mass, no share in the per-step maximum), so the
    real states' results equal those of the unpadded model up to float rounding.
    """
    log_lik = emission_log_likelihoods(emission, obs)
    if state_mask is None:
        return log_lik
    return jnp.where(state_mask, log_lik, -jnp.inf)


def state_mask(num_states: int | Array, padded_states: int) -> Array:
    """``(padded_states,)`` bool, True for the ``num_states`` real states (the leading ones).

    Args:
        num_states: number of real states K (Python int or traced int32 scalar).
        padded_states: the padded size K_pad >= K (static).
    """
    return jnp.arange(padded_states) < jnp.asarray(num_states, jnp.int32)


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
    return _sample_jit(key, check_params(params), n, t)
