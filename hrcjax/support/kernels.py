"""The pure, jit-friendly kernels of the supportive-behaviour model's prediction path (thesis
Sec 4.1.3, "Predicting supportive behaviors"; Eqs 4.2-4.4).

One normalised filtering step (:func:`update`), the belief ``dt`` steps ahead (:func:`ahead`),
the behaviour probabilities (:func:`predict`), the decision rule (:func:`decide`), the three
fused (:func:`step`), and their ``lax.scan`` over whole recordings (:func:`scan_beliefs`,
:func:`scan_predictions`). The validating robot-loop API :mod:`hrcjax.support.online` and the
batch path of :mod:`hrcjax.support.model` (``model_predictions``, ``beliefs``) both run these
functions, so the two agree at every step. The conventions (the empty all-zero belief, the
start row, impossible observations) are documented in :mod:`hrcjax.support.online`.

Nothing here validates its arguments (:func:`check_dt` is the one check shared by both
callers) and nothing is jitted: each function traces under the caller's ``jax.jit``. Most take
an :class:`OnlineModel` (:func:`prepare` makes one from a fitted model); those that say so take
a fitted model (a :class:`~hrcjax.support.model.SupportModel`, read through the
:class:`FittedModel` protocol) or an :class:`OnlineModel`.

Shapes: K hidden states, D features, B behaviours; leading batch axes ``...`` broadcast.
"""

from __future__ import annotations

from typing import Any, Protocol

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax import lax

from hrcjax.hmm import core as hmm_core
from hrcjax.hmm.bernoulli import BernoulliHMMParams
from hrcjax.support import decisions
from hrcjax.tracing import is_concrete

Array = jax.Array

_UNROLL_MAX = 16  # a static dt up to this is unrolled (no while loop in the compiled step)

__all__ = [
    "FittedModel",
    "OnlineModel",
    "prepare",
    "as_online",
    "is_empty",
    "update",
    "init_belief",
    "ahead",
    "predict",
    "predict_default",
    "decide",
    "step",
    "step_default",
    "check_dt",
    "scan_beliefs",
    "scan_predictions",
]


class FittedModel(Protocol):
    """What the kernels read of a fitted model: the fields and properties of
    :class:`hrcjax.support.model.SupportModel` they use."""

    hmm: BernoulliHMMParams
    feature_names: tuple[str, ...]
    behaviour_names: tuple[str, ...]
    rule: str
    threshold: float
    dt: int
    start_row: bool

    @property
    def num_states(self) -> int: ...

    @property
    def preference_probs(self) -> Array: ...


# --------------------------------------------------------------------------------------------
# the prepared model


class OnlineModel(struct.PyTreeNode):
    """What the robot loop needs of a :class:`~hrcjax.support.model.SupportModel`, with the
    per-step constants computed once (:func:`hrcjax.support.online.prepare`). A pytree; the
    names, rule, threshold, ``dt`` and ``start_row`` are static.

    Attributes:
        initial: (K,). transition: (K, K).
        log_odds: (D, K) ``log p - log(1 - p)`` of the emissions (floored as
            :func:`hrcjax.hmm.bernoulli.emission_log_likelihoods`), transposed.
        log_off: (K,) ``sum_d log(1 - p_kd)``: ``log p(y | k) = y @ log_odds + log_off``.
        preference_probs: (K, B) Eq 4.1.
        ahead_probs: (K, B) ``A^dt @ preference_probs`` for the model's ``dt``, so that
            ``predict(belief)`` is one (K,) @ (K, B) product.
        empty_probs: (B,) the empty belief's prediction for step ``dt``.
    """

    initial: Array
    transition: Array
    log_odds: Array
    log_off: Array
    preference_probs: Array
    ahead_probs: Array
    empty_probs: Array
    feature_names: tuple[str, ...] = struct.field(pytree_node=False)
    behaviour_names: tuple[str, ...] = struct.field(pytree_node=False)
    rule: str = struct.field(pytree_node=False)
    threshold: float = struct.field(pytree_node=False)
    dt: int = struct.field(pytree_node=False)
    start_row: bool = struct.field(pytree_node=False)

    @property
    def num_states(self) -> int:
        """K."""
        return int(self.initial.shape[-1])

    @property
    def num_features(self) -> int:
        """D."""
        return len(self.feature_names)

    @property
    def num_behaviours(self) -> int:
        """B."""
        return len(self.behaviour_names)


def prepare(model: FittedModel) -> OnlineModel:
    """The :class:`OnlineModel` of a fitted model (no checks; the validating, jitted form is
    :func:`hrcjax.support.online.prepare`).

    Args:
        model: a fitted model: ``hmm`` with ``initial`` (K,), ``transition`` (K, K),
            ``emission`` (K, D); ``preference_probs`` (K, B).

    Returns:
        :class:`OnlineModel` with ``log_odds`` (D, K), ``log_off`` (K,), ``ahead_probs``
        (K, B) and ``empty_probs`` (B,) for ``model.dt``.
    """
    em = model.hmm.emission
    tiny = jnp.finfo(em.dtype).tiny
    log_p = jnp.log(jnp.maximum(em, tiny))
    log_q = jnp.log(jnp.maximum(1.0 - em, tiny))
    a, prefs = model.hmm.transition, model.preference_probs.astype(em.dtype)
    dt = model.dt
    if dt == 0:
        ahead_p, empty = prefs, jnp.zeros(prefs.shape[-1:], prefs.dtype)
    else:  # A^(dt-1) P, then the empty belief's initial @ A^(dt-1) P and A^dt P
        before = prefs
        if dt - 1 <= _UNROLL_MAX:
            for _ in range(dt - 1):
                before = a @ before
        else:
            before = hmm_core.transition_power(a, dt - 1) @ before
        ahead_p, empty = a @ before, model.hmm.initial @ before
    return OnlineModel(
        initial=model.hmm.initial, transition=a, log_odds=(log_p - log_q).T,
        log_off=log_q.sum(-1), preference_probs=prefs, ahead_probs=ahead_p,
        empty_probs=empty,
        feature_names=model.feature_names, behaviour_names=model.behaviour_names,
        rule=model.rule, threshold=model.threshold, dt=model.dt, start_row=model.start_row)


def as_online(model: FittedModel | OnlineModel) -> OnlineModel:
    """``model`` itself when it is an :class:`OnlineModel`, else :func:`prepare` of it."""
    return model if isinstance(model, OnlineModel) else prepare(model)


# --------------------------------------------------------------------------------------------
# one step


def is_empty(belief: Array) -> Array:
    """(..., 1) True for the empty (all-zero) belief of a (..., K) belief."""
    return belief.sum(-1, keepdims=True) <= 0


def update(om: OnlineModel, belief: Array, obs_t: Array) -> Array:
    """One normalised forward (filtering) step, ``normalise((belief @ A) * p(y_t | H))``.

    ``initial`` replaces ``belief @ A`` for the empty belief; an observation impossible in
    every state the prior allows leaves the prior ``belief @ A``.

    Args:
        om: the prepared model. belief: (..., K). obs_t: (..., D) 0/1.

    Returns:
        (..., K) the new belief.
    """
    f = om.transition.dtype
    log_lik = obs_t.astype(f) @ om.log_odds + om.log_off  # (..., K)
    b = jnp.exp(log_lik - jnp.max(log_lik, axis=-1, keepdims=True))
    prior = jnp.where(is_empty(belief), om.initial, belief @ om.transition)
    u = prior * b
    c = u.sum(-1, keepdims=True)
    ok = c > jnp.finfo(f).tiny
    return jnp.where(ok, u / jnp.where(ok, c, 1.0), prior)


def init_belief(om: OnlineModel) -> Array:
    """(K,) the belief before the first recorded step: with ``om.start_row`` the filter after
    the all-zero start row, else the empty belief (zeros)."""
    d, k = om.log_odds.shape
    empty = jnp.zeros((k,), om.transition.dtype)
    if not om.start_row:
        return empty
    return update(om, empty, jnp.zeros((d,), om.transition.dtype))


def ahead(om: OnlineModel, belief: Array, dt: int | Array) -> Array:
    """``P(H_{t+dt} | y_..t)`` (..., K) by ``dt`` vector-matrix products (Eqs 4.2-4.3).

    Products with the vector, not a matrix power: ``dt`` K^2 flops instead of ``log dt`` K^3,
    far cheaper for the small ``dt`` of a robot loop. A Python-int ``dt`` (the model's static
    default) is unrolled; a traced one runs a ``fori_loop``.

    Args:
        om: the prepared model. belief: (..., K). dt: anticipation >= 0 (int or traced).
    """
    a = om.transition
    empty = is_empty(belief)
    if isinstance(dt, int) and dt <= _UNROLL_MAX:
        if dt == 0:
            return jnp.where(empty, 0.0, belief)
        v = jnp.where(empty, om.initial, belief @ a)  # the empty belief: initial first
        for _ in range(dt - 1):
            v = v @ a
        return v
    dt = jnp.asarray(dt, jnp.int32)
    v0 = jnp.where(empty, om.initial, belief)
    steps = jnp.where(empty, dt - 1, dt)

    def body(i: Array, v: Array) -> Array:
        return jnp.where(i < steps, v @ a, v)

    v = lax.fori_loop(0, dt, body, v0)
    return jnp.where(steps < 0, 0.0, v)


def predict(om: OnlineModel, belief: Array, dt: int | Array) -> Array:
    """Eqs 4.2-4.4: (..., B) ``P(U_{t+dt, j} = 1 | y_..t)`` from a (..., K) belief."""
    return ahead(om, belief, dt) @ om.preference_probs.astype(belief.dtype)


def predict_default(model: FittedModel | OnlineModel, belief: Array) -> Array:
    """:func:`predict` (..., B) with the model's own ``dt``; an :class:`OnlineModel` uses its
    prepared ``A^dt P`` (one product), a fitted model the vector products of :func:`ahead`."""
    if not isinstance(model, OnlineModel):  # a SupportModel: vector products are cheaper
        return predict(prepare(model), belief, model.dt)
    dtype = belief.dtype
    return jnp.where(is_empty(belief), model.empty_probs.astype(dtype),
                     belief @ model.ahead_probs.astype(dtype))


def decide(om: OnlineModel, probs: Array) -> Array:
    """The model's decision rule: (..., B) probabilities -> (..., B) bool actions.

    ``"single"``: the one most probable behaviour (:func:`hrcjax.support.decisions.decide`);
    ``"threshold"``: every behaviour with probability ``> om.threshold``.
    """
    if probs.shape[-1] == 0:
        return jnp.zeros(probs.shape, bool)
    if om.rule == "single":
        return decisions.decide(probs, "single") > 0
    return probs > jnp.asarray(om.threshold, probs.dtype)


def step(
    om: OnlineModel, belief: Array, obs_t: Array, dt: int | Array
) -> tuple[Array, Array, Array]:
    """:func:`update`, :func:`predict` and :func:`decide` in one:
    ``(belief (..., K), probs (..., B), actions (..., B) bool)``."""
    belief = update(om, belief, obs_t)
    probs = predict(om, belief, dt)
    return belief, probs, decide(om, probs)


def step_default(
    model: FittedModel | OnlineModel, belief: Array, obs_t: Array
) -> tuple[Array, Array, Array]:
    """:func:`step` with the model's own ``dt`` (:func:`predict_default`), for a fitted model
    or an :class:`OnlineModel`."""
    om = as_online(model)
    belief = update(om, belief, obs_t)
    probs = predict_default(model, belief)
    return belief, probs, decide(om, probs)


def check_dt(model: FittedModel | OnlineModel, dt: Any) -> Any:
    """The anticipation to use: ``model.dt`` for None, else ``dt`` (checked to be an integer
    >= 0 when concrete; a traced ``dt`` passes as it is).

    Raises:
        ValueError: a concrete ``dt`` that is not a scalar integer >= 0.
    """
    if dt is None:
        return model.dt
    if is_concrete(dt):
        d = np.asarray(dt)
        if d.ndim != 0 or not np.issubdtype(d.dtype, np.integer) or d < 0:
            raise ValueError(f"dt must be an integer >= 0, got {dt!r}")
    return dt


# --------------------------------------------------------------------------------------------
# whole recordings


def scan_beliefs(model: FittedModel, obs: Array, mask: Array) -> tuple[Array, Array]:
    """:func:`update` over whole recordings (``lax.scan`` over steps).

    Args:
        model: a fitted model. obs: (N, T, D) 0/1. mask: (N, T) bool.

    Returns:
        ``(b0, after)``: the belief before step 1 (N, K) (:func:`init_belief`) and the beliefs
        after every step (N, T, K), 0 at masked steps.
    """
    n = obs.shape[0]
    om = prepare(model)
    b0 = jnp.broadcast_to(init_belief(om), (n, model.num_states))

    def body(b: Array, xs: tuple[Array, Array]) -> tuple[Array, Array]:
        o_t, m_t = xs
        new = jnp.where(m_t[:, None], update(om, b, o_t), b)
        return new, jnp.where(m_t[:, None], new, 0.0)

    _, out = lax.scan(body, b0, (jnp.swapaxes(obs, 0, 1), jnp.swapaxes(mask, 0, 1)))
    return b0, jnp.swapaxes(out, 0, 1)


def scan_predictions(model: FittedModel, obs: Array, mask: Array, dt: Array,
                     aligned: bool) -> Array:
    """:func:`predict` at every step of whole recordings.

    Args:
        model: a fitted model. obs: (N, T, D) 0/1. mask: (N, T) bool.
        dt: anticipation >= 0 (may be traced). aligned: static; True: row ``t`` holds the
            prediction **for** step ``t`` made after step ``t - dt``; False: the prediction
            made after step ``t``.

    Returns:
        (N, T, B) probabilities, 0 at masked rows (and, aligned, at rows ``t < dt``).
    """
    b0, after = scan_beliefs(model, obs, mask)
    om = prepare(model)
    dt = jnp.asarray(dt, jnp.int32)
    t = obs.shape[1]
    if aligned:
        full = jnp.concatenate([b0[:, None], after], axis=1)  # beliefs after steps 0..T
        src = jnp.arange(1, t + 1) - dt
        valid = mask & (src >= 0)[None, :]
        probs = predict(om, full[:, jnp.clip(src, 0, t)], dt)
    else:
        valid = mask
        probs = predict(om, after, dt)
    return jnp.where(valid[..., None], probs, 0.0)
