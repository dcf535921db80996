"""Gradient-based (minibatch, optax) fitting of the Bernoulli HMM (thesis Sec 4.1.3).

The thesis trains the task model of Chapter 4 by Baum-Welch (:func:`hrcjax.hmm.bernoulli.fit_em`).
This module adds the alternative a deployed system needs when the recordings arrive over time or
do not fit one batch: stochastic gradient ascent on the marginal log-likelihood (the forward
algorithm of :mod:`hrcjax.hmm.core`, differentiated by JAX) plus the same Dirichlet / Beta
log-prior as ``fit_em``'s pseudo-counts (MAP), over minibatches of recordings, with any optax
optimizer. ``init_params=`` accepts a fitted model (or a saved support model, anything with an
``.hmm`` attribute), so a model can be adapted to new recordings instead of refitted.

Parameterisation: unconstrained logits, ``initial = softmax(a)``, ``transition[i] =
softmax(B[i])``, ``emission = sigmoid(C)``. The objective is maximised as a function of the
probabilities (the log-prior carries no Jacobian term), so its maximisers are exactly those of
``fit_em``'s MAP objective and the two objective values are directly comparable. Emission
log-likelihoods are computed from the logits (``log_sigmoid``), so no probability is floored.

The whole fit is one call of a module-level jitted function: ``lax.scan`` over epochs, inside
it a ``lax.scan`` over the minibatches of a fresh ``jax.random.permutation`` of the recordings,
restarts under ``vmap``. Static: ``num_epochs``, ``batch_size``, ``num_restarts``, the optimizer
object, ``full_objective``, ``unroll`` and the shapes N, T, D, K. The learning rate of the
default optimizer is a traced argument (``optax.inject_hyperparams``), so changing it does not
recompile; a user-supplied optimizer is a static argument hashed by identity (pass the same
object to reuse the compilation).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax import lax

from hrcjax.hmm import checks, core
from hrcjax.hmm.bernoulli import BernoulliHMMParams, random_params
from hrcjax.hmm.core import FitResult

Array = jax.Array
ArrayLike = Any

__all__ = ["HMMLogits", "DEFAULT_LEARNING_RATE", "fit_sgd", "to_logits", "from_logits",
           "fit_sgd_impl", "fit_sgd_jit"]

#: Learning rate of the default optimizer (Adam). The loss is the negative objective *per valid
#: step*, so this rate does not depend on the data size.
DEFAULT_LEARNING_RATE = 0.05

# One module-level object, so that the default optimizer never causes a recompilation; its
# learning rate is injected as a traced hyperparameter.
_DEFAULT_OPTIMIZER = optax.inject_hyperparams(optax.adam)(learning_rate=DEFAULT_LEARNING_RATE)


class HMMLogits(NamedTuple):
    """Unconstrained parameters of a Bernoulli HMM (a pytree), see :func:`from_logits`.

    Attributes:
        initial: (K,) logits of ``P(H_1)``.
        transition: (K, K) logits, row i of ``P(H_{t+1} | H_t = i)``.
        emission: (K, D) logits of ``P(y_td = 1 | H_t = k)``.
    """

    initial: Array
    transition: Array
    emission: Array


def from_logits(z: HMMLogits) -> BernoulliHMMParams:
    """Probabilities from logits: softmax rows, sigmoid emissions (any leading batch axes)."""
    return BernoulliHMMParams(
        jax.nn.softmax(z.initial, -1), jax.nn.softmax(z.transition, -1), jax.nn.sigmoid(z.emission)
    )


def to_logits(params: BernoulliHMMParams) -> HMMLogits:
    """Logits of probabilities (inverse of :func:`from_logits` up to the softmax shift).

    Probabilities are clipped to ``[tiny, 1 - eps]`` first, so exact zeros (e.g. from an ML EM
    fit) become very negative but finite logits.
    """
    f = checks.float_dtype()
    tiny, eps = jnp.finfo(f).tiny, jnp.finfo(f).eps
    init = jnp.asarray(params.initial, f)
    trans = jnp.asarray(params.transition, f)
    em = jnp.clip(jnp.asarray(params.emission, f), eps, 1.0 - eps)
    return HMMLogits(
        jnp.log(jnp.maximum(init, tiny)), jnp.log(jnp.maximum(trans, tiny)), jnp.log(em / (1 - em))
    )


def _log_lik(z: HMMLogits, obs: Array) -> Array:
    """(..., D) 0/1 -> (..., K) Bernoulli log-likelihoods from logits (log p - log q = logit)."""
    return obs @ z.emission.T + jax.nn.log_sigmoid(-z.emission).sum(-1)


def _log_prior(z: HMMLogits, prior: tuple[Array, Array, Array, Array]) -> Array:
    """``fit_em``'s unnormalised log prior ``sum a log p`` in terms of the logits."""
    a_init, a_trans, a_em, b_em = prior
    return (
        (a_init * jax.nn.log_softmax(z.initial)).sum()
        + (a_trans * jax.nn.log_softmax(z.transition, -1)).sum()
        + (a_em * jax.nn.log_sigmoid(z.emission)).sum()
        + (b_em * jax.nn.log_sigmoid(-z.emission)).sum()
    )


def _batch_log_likelihood(z: HMMLogits, obs: Array, mask: Array, unroll: int) -> Array:
    """Total log-likelihood of a batch obs (B, T, D), mask (B, T): the forward algorithm."""
    obs_tm = jnp.swapaxes(obs, 0, 1)
    mask_tm = jnp.swapaxes(mask, 0, 1)
    ll, _ = core.forward_filter_time_major(
        _log_lik(z, obs_tm), mask_tm, jax.nn.softmax(z.initial), jax.nn.softmax(z.transition, -1),
        unroll,
    )
    return ll.sum()


def fit_sgd_impl(
    z0: HMMLogits,
    keys: Array,
    obs: Array,
    mask: Array,
    prior: tuple[Array, Array, Array, Array],
    learning_rate: Array,
    *,
    optimizer: Any,
    batch_size: int,
    num_epochs: int,
    full_objective: bool,
    unroll: int,
) -> FitResult:
    """The pure kernel of :func:`fit_sgd` (no checks). z0: stacked logits (R, ...); keys (R,)
    shuffle keys; obs (N, T, D) float; mask (N, T); prior: the four pseudo-count arrays;
    the keyword arguments are static."""
    n = obs.shape[0]
    num_batches = math.ceil(n / batch_size)
    n_pad = num_batches * batch_size - n
    # Padding rows (index n) are length-0 sequences: they add nothing to any likelihood.
    obs_p = jnp.concatenate([obs, jnp.zeros((1, *obs.shape[1:]), obs.dtype)])
    mask_p = jnp.concatenate([mask, jnp.zeros((1, mask.shape[1]), bool)])
    dtype = obs.dtype
    num_steps = jnp.maximum(jnp.sum(mask, dtype=jnp.int32), 1).astype(dtype)
    seq_idx = jnp.concatenate([jnp.arange(n), jnp.full((n_pad,), n)]).reshape(num_batches, -1)

    def objective(z: HMMLogits) -> Array:
        # Full-data objective, one minibatch at a time (bounded memory).
        def body(acc: Array, ix: Array) -> tuple[Array, None]:
            return acc + _batch_log_likelihood(z, obs_p[ix], mask_p[ix], unroll), None

        ll, _ = lax.scan(body, jnp.zeros((), dtype), seq_idx)
        return ll + _log_prior(z, prior)

    def loss(z: HMMLogits, ix: Array) -> Array:
        # Minibatch estimate of -objective / (valid steps); the prior is spread over the batches
        # of an epoch, so the epoch's losses sum to exactly -objective / steps at fixed z.
        ll = _batch_log_likelihood(z, obs_p[ix], mask_p[ix], unroll)
        return -(num_batches * ll + _log_prior(z, prior)) / num_steps

    grad_fn = jax.value_and_grad(loss)

    def run(z: HMMLogits, key: Array) -> tuple[HMMLogits, Array, Array]:
        opt_state = optimizer.init(z)
        if optimizer is _DEFAULT_OPTIMIZER:
            opt_state.hyperparams["learning_rate"] = jnp.asarray(learning_rate, dtype)

        def step(carry: tuple[HMMLogits, Any], ix: Array) -> tuple[tuple[HMMLogits, Any], Array]:
            z, s = carry
            value, g = grad_fn(z, ix)
            updates, s = optimizer.update(g, s, z)
            return (optax.apply_updates(z, updates), s), value

        def epoch(carry: tuple[HMMLogits, Any], k: Array) -> tuple[tuple[HMMLogits, Any], Array]:
            perm = jax.random.permutation(k, n)
            ix = jnp.concatenate([perm, jnp.full((n_pad,), n, perm.dtype)])
            carry, losses = lax.scan(step, carry, ix.reshape(num_batches, batch_size))
            return carry, -losses.sum() * num_steps / num_batches

        def skip(carry: tuple[HMMLogits, Any], k: Array) -> tuple[tuple[HMMLogits, Any], Array]:
            return carry, jnp.zeros((), dtype)

        nan = jnp.full((), jnp.nan, dtype)

        def body(carry: tuple[HMMLogits, Any], xs: tuple[Array, Array]) -> tuple[Any, Any]:
            # E + 1 iterations: the objective of the current parameters, then one epoch (none in
            # the last), so the objective and the epoch are each compiled once.
            e, k = xs
            if full_objective:
                obj = objective(carry[0])
            else:
                obj = lax.cond((e == 0) | (e == num_epochs), objective, lambda _: nan, carry[0])
            carry, running = lax.cond(e < num_epochs, epoch, skip, carry, k)
            return carry, (obj, running)

        steps = (jnp.arange(num_epochs + 1), jax.random.split(key, num_epochs + 1))
        (z, _), (obj, running) = lax.scan(body, (z, opt_state), steps)
        if full_objective:
            curve = obj
        else:
            curve = jnp.concatenate([obj[:1], running[: num_epochs - 1], obj[-1:]])[
                : num_epochs + 1
            ]
        return z, curve, obj[-1]

    z_all, curves, final = jax.vmap(run)(z0, keys)
    params_all = from_logits(z_all)
    best = jnp.argmax(jnp.where(jnp.isnan(final), -jnp.inf, final))
    best_params = jax.tree_util.tree_map(lambda x: x[best], params_all)
    r = keys.shape[0]
    num_updates = jnp.full((r,), num_epochs, jnp.int32)
    return FitResult(best_params, params_all, curves, num_updates, final, best)


#: :func:`fit_sgd_impl` compiled; :func:`fit_sgd` calls it through this module attribute.
fit_sgd_jit = jax.jit(
    fit_sgd_impl,
    static_argnames=("optimizer", "batch_size", "num_epochs", "full_objective", "unroll"),
)


_to_logits_jit = jax.jit(to_logits)


def _broadcast_impl(z: HMMLogits, num_restarts: int) -> HMMLogits:
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (num_restarts, *x.shape)), z)


_broadcast_jit = jax.jit(_broadcast_impl, static_argnames=("num_restarts",))


def _init_logits(
    key: Array, init_params: Any, k: int, d: int, r: int
) -> HMMLogits:
    """Stacked (R, ...) starting logits from ``init_params`` (see :func:`fit_sgd`)."""
    if init_params is None:
        return _to_logits_jit(random_params(key, k, d, r))
    if not isinstance(init_params, BernoulliHMMParams) and hasattr(init_params, "hmm"):
        init_params = init_params.hmm
    if not isinstance(init_params, BernoulliHMMParams):
        raise ValueError(
            "init_params must be a BernoulliHMMParams, an object with a BernoulliHMMParams "
            f"`.hmm` attribute (a saved support model) or None; got {type(init_params).__name__}"
        )
    shapes = tuple(np.shape(x) for x in init_params)
    if shapes == ((k,), (k, k), (k, d)):
        single = BernoulliHMMParams.create(*init_params)
        return _broadcast_jit(_to_logits_jit(single), r)
    if shapes == ((r, k), (r, k, k), (r, k, d)):
        return _to_logits_jit(init_params)
    raise ValueError(
        f"init_params shapes must be (K,), (K, K), (K, D) = ({k},), ({k}, {k}), ({k}, {d}) "
        f"(optionally with a leading R = {r} axis); got {shapes}"
    )


def fit_sgd(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike | None,
    num_states: int,
    *,
    optimizer: optax.GradientTransformation | None = None,
    learning_rate: ArrayLike | None = None,
    batch_size: int = 32,
    num_epochs: int = 100,
    init_params: Any = None,
    emission_pseudocount: ArrayLike | tuple[ArrayLike, ArrayLike] = 0.0,
    transition_pseudocount: ArrayLike = 0.0,
    initial_pseudocount: ArrayLike = 0.0,
    num_restarts: int = 1,
    full_objective: bool = True,
    unroll: int = 1,
) -> FitResult:
    """Minibatch gradient MAP fit of a Bernoulli HMM through unconstrained parameters.

    Maximises ``sum_n log p(y^n) + log prior`` (the objective of :func:`~hrcjax.hmm.fit_em`,
    with the same pseudo-counts) by an optax optimizer on minibatches of ``batch_size``
    recordings, reshuffled every epoch by ``jax.random``; the loss of a minibatch is the
    unbiased estimate ``-(num_batches * log p(batch) + log prior) / S`` (S = valid steps of all
    the data). No early stop: every restart runs ``num_epochs`` epochs of ``ceil(N /
    batch_size)`` updates, and the returned parameters are those after the last epoch.

    Args:
        key: ``jax.random`` key (random start and shuffling).
        obs: (N, T, D) binary observations.
        mask: (N, T) bool prefix mask, or None (all valid).
        num_states: K >= 1 (static).
        optimizer: an optax ``GradientTransformation`` (static, hashed by identity), or None
            for Adam with ``learning_rate``.
        learning_rate: learning rate of the default optimizer (may be traced; default
            :data:`DEFAULT_LEARNING_RATE`; 0 only evaluates the objective); must be None when
            ``optimizer`` is given.
        batch_size: recordings per minibatch B >= 1 (static; clipped to N; the last minibatch
            of an epoch is padded with empty sequences).
        num_epochs: E >= 0 passes over the data (static).
        init_params: starting point: a :class:`BernoulliHMMParams` (K states, D features,
            optionally stacked with a leading R axis), any object with such a ``.hmm``
            attribute (e.g. a saved support model), or None for
            :func:`hrcjax.hmm.bernoulli.random_params`. Zero probabilities become logits of
            about -87 (float32), from which gradients barely move them.
        emission_pseudocount: Beta pseudo-counts ``(a, b)`` (or one value for both),
            broadcastable to (K, D), as in ``fit_em``.
        transition_pseudocount: broadcastable to (K, K). initial_pseudocount: to (K,).
        num_restarts: R >= 1 starts run under vmap (static); the best final objective wins.
        full_objective: True: ``objective[:, e]`` is the exact full-data objective after epoch
            e (one extra forward pass over the data per epoch, about a third of an epoch's
            cost); False: the sum of the epoch's minibatch objectives (free, but measured while
            the parameters move). ``objective[:, 0]`` and ``final_objective`` are always exact.
        unroll: ``lax.scan`` unroll factor of the forward recursion (static).

    Returns:
        :class:`hrcjax.hmm.core.FitResult`: ``objective`` (R, E + 1) is the objective (total
        log-likelihood + log prior, as in ``fit_em``) at the start and after each epoch,
        ``num_updates`` (R,) = E (epochs), ``final_objective`` (R,), ``params`` of the best
        restart and ``all_params`` (R, ...).

    Raises:
        ValueError: on invalid obs / mask, sizes, pseudo-counts, optimizer or init_params.
    """
    k = checks.check_int(num_states, "num_states", 1)
    r = checks.check_int(num_restarts, "num_restarts", 1)
    epochs = checks.check_int(num_epochs, "num_epochs", 0)
    bs = checks.check_int(batch_size, "batch_size", 1)
    unroll = checks.check_int(unroll, "unroll", 1)
    if optimizer is None:
        optimizer = _DEFAULT_OPTIMIZER
        lr = DEFAULT_LEARNING_RATE if learning_rate is None else learning_rate
        if checks.is_concrete(lr) and not (np.ndim(lr) == 0 and np.isfinite(lr) and lr >= 0):
            raise ValueError(f"learning_rate must be a finite number >= 0, got {lr!r}")
    else:
        if not (hasattr(optimizer, "init") and hasattr(optimizer, "update")):
            raise ValueError("optimizer must be an optax GradientTransformation")
        if learning_rate is not None:
            raise ValueError("learning_rate only applies to the default optimizer (None)")
        lr = 0.0
    o, m = checks.check_obs(obs, mask, binary=True)
    n, _, d = o.shape
    bs = min(bs, n)
    k_init, k_shuffle = jax.random.split(key)
    z0 = _init_logits(k_init, init_params, k, d, r)
    if isinstance(emission_pseudocount, tuple | list) and len(emission_pseudocount) == 2:
        em_a, em_b = emission_pseudocount
    else:
        em_a = em_b = emission_pseudocount
    prior = (
        checks.check_pseudocount(initial_pseudocount, (k,), "initial_pseudocount"),
        checks.check_pseudocount(transition_pseudocount, (k, k), "transition_pseudocount"),
        checks.check_pseudocount(em_a, (k, d), "emission_pseudocount"),
        checks.check_pseudocount(em_b, (k, d), "emission_pseudocount"),
    )
    lr = jnp.asarray(lr, checks.float_dtype())
    return fit_sgd_jit(
        z0, jax.random.split(k_shuffle, r), o, m, prior, lr, optimizer=optimizer,
        batch_size=bs, num_epochs=epochs, full_objective=bool(full_objective), unroll=unroll,
    )
