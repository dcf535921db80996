"""Online prediction for a robot loop: one filtering step, Eq 4.2-4.4, the decision rule.

Thesis Sec 4.1.3 ("Predicting supportive behaviors"): the robot keeps the filtered posterior
``P(H_t | y_..t)`` of a fitted :class:`~hrcjax.support.model.SupportModel`, pushes it ``dt``
steps ahead with the transition matrix (Eqs 4.2-4.3), mixes the per-state preference
probabilities (Eq 4.4) and applies the model's decision rule (Sec 4.1 "single" or Sec 4.2
"threshold")::

    model = prepare(model)                    # once: per-step constants (optional)
    belief = init_belief(model)               # (K,) before the first recorded step
    for obs_t in sensor_stream:               # (D,) 0/1, steps 1, 2, ...
        belief = update(model, belief, obs_t) # filtered posterior after step t
        probs = predict(model, belief)        # (B,) P(U_{t+dt} = 1 | y_..t)
        actions = decide(model, probs)        # (B,) bool

Conventions (shared exactly by :func:`hrcjax.support.model.model_predictions`):

* **The belief** is the filtered posterior after the last step seen, a (K,) probability vector.
  The **all-zero vector** is the *empty* belief: nothing seen yet, not even a start row. Its
  :func:`update` uses the HMM's ``initial`` distribution in place of ``belief @ transition``,
  so the first update gives the filter at step 1, ``P(H_1 | y_1)``; its :func:`predict` with
  ``dt >= 1`` is the prediction for step ``dt`` from no observation, ``initial @ A^(dt-1)``
  (with ``dt = 0``: zeros).
* ``model.start_row = True`` (the library's datasets): the model was fitted with an
  all-zero observation row 0 "before the task" in front of every recording, so
  ``init_belief(model)`` is the filter after that row, ``update(model, empty, zeros(D))``, and
  ``predict(model, init_belief(model))`` predicts step 1 from it. ``start_row = False``:
  ``init_belief(model)`` is the empty belief.
* Either way, after ``t`` updates the belief equals ``hrcjax.hmm.bernoulli.filter`` of the
  recording (with the zero row in front when ``start_row``) at step ``t``, and the prediction
  for step ``s`` is ``predict`` of the belief after step ``s - dt`` (``s >= dt``).
* **Impossible observations.** The recursion is normalised at every step (and emission
  log-likelihoods are shifted by their maximum), so long recordings (T = 10,000) neither
  underflow nor overflow. An observation whose probability underflows to 0 in every state the
  belief allows (possible with fitted emission probabilities of exactly 0 or 1) is skipped: the
  belief becomes the one-step prediction ``belief @ A``. The whole-sequence
  ``hrcjax.hmm.bernoulli.filter`` returns zeros from such a step on instead; everywhere else
  the two agree.

Compilation and latency: the public functions are thin validating wrappers around
module-level ``jax.jit`` functions of the pure kernels of :mod:`hrcjax.support.kernels`, so
eager calls run compiled code, one compilation per model structure and shape, never one per
step. The model's static fields (names, rule,
threshold, ``dt``, ``start_row``; for a ``SupportModel`` also the task name, fit settings and
version) are part of the jit cache key: a model with other static fields compiles again, a
model with new array values (another user's preferences) does not. ``dt=None`` uses the
model's own static ``dt``, unrolled in the compiled code; an explicit ``dt`` is traced (one
compilation serves every anticipation). For a robot loop, :func:`prepare` the model once (an
:class:`OnlineModel` holds the emission log-odds and Eq 4.1's probabilities, which a
``SupportModel`` recomputes in every call); :func:`step` fuses update + predict + decide into
one compiled call. Beliefs and probabilities that are ``jax.Array`` s (the outputs of these
functions) are not value-checked, so no call waits for a device-to-host copy; NumPy arrays
and lists are. All functions take leading batch axes (``belief (..., K)``, ``obs_t (..., D)``)
and work under ``jax.vmap`` and inside a user's ``jax.jit`` (value checks are then skipped).

Shapes: K hidden states, D features, B behaviours.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.support import kernels
from hrcjax.support.kernels import OnlineModel
from hrcjax.support.model import SupportModel, check_model
from hrcjax.tracing import is_concrete

Array = jax.Array

__all__ = [
    "OnlineModel",
    "prepare",
    "init_belief",
    "update",
    "predict",
    "decide",
    "step",
    "empty_belief",
]


# Entry points: any model kind (a SupportModel is prepared inside the compiled call);
# dt=None uses the model's static dt (already part of the cache key), a given dt is traced.
_prepare_jit = jax.jit(kernels.prepare)
_init_belief_jit = jax.jit(lambda m: kernels.init_belief(kernels.as_online(m)))
_update_jit = jax.jit(lambda m, b, o: kernels.update(kernels.as_online(m), b, o))
_predict_jit = jax.jit(lambda m, b, dt: kernels.predict(kernels.as_online(m), b, dt))
_predict_default_jit = jax.jit(kernels.predict_default)
_decide_jit = jax.jit(lambda m, p: kernels.decide(kernels.as_online(m), p))
_step_jit = jax.jit(lambda m, b, o, dt: kernels.step(kernels.as_online(m), b, o, dt))
_step_default_jit = jax.jit(kernels.step_default)


# --------------------------------------------------------------------------------------------
# validation (cheap: shapes always; values only of concrete host arrays)


def _dtype(model: SupportModel | OnlineModel) -> Any:
    return model.transition.dtype if isinstance(model, OnlineModel) else (
        model.hmm.transition.dtype)


def _shape(x: Any) -> tuple[int, ...]:
    """``x.shape`` (``np.shape`` costs a microsecond more on a ``jax.Array``)."""
    shape = getattr(x, "shape", None)
    return tuple(shape) if shape is not None else np.shape(x)


def _check_last_axis(x: Any, name: str, n: int, axis: str, what: str) -> None:
    """Raises naming ``name`` unless ``x`` has shape ``(..., n)``."""
    shape = _shape(x)
    if len(shape) < 1 or shape[-1] != n:
        raise ValueError(
            f"{name} must have shape (..., {axis}) with {axis} = {n} {what}, got {tuple(shape)}"
        )


def _check_model(model: Any) -> None:
    if isinstance(model, OnlineModel):
        k = model.initial.shape
        if (len(k) != 1 or model.transition.shape != (k[0], k[0])
                or model.log_odds.shape != (model.num_features, k[0])
                or model.preference_probs.shape != (k[0], model.num_behaviours)
                or model.ahead_probs.shape != (k[0], model.num_behaviours)):
            raise ValueError("model (an OnlineModel) has inconsistent shapes")
        return
    check_model(model)


def _check_belief(model: SupportModel | OnlineModel, belief: Any) -> Array:
    _check_last_axis(belief, "belief", model.num_states, "K", "states")
    if isinstance(belief, np.ndarray | list | tuple):
        # Beliefs made by init_belief / update are trusted; hand-made ones are checked.
        b = np.asarray(belief, np.float64)
        if not np.all(np.isfinite(b)) or np.any(b < 0):
            raise ValueError("belief must hold finite probabilities >= 0")
        s = b.sum(-1)
        if np.any((s != 0) & (np.abs(s - 1.0) > 1e-3)):
            raise ValueError("belief must sum to 1 (or be all zero: the empty belief)")
        return np.asarray(b, _dtype(model))
    return belief


def _check_obs_t(model: SupportModel | OnlineModel, obs_t: Any) -> Any:
    _check_last_axis(obs_t, "obs_t", model.num_features, "D",
                     "features (the model's feature_names)")
    if not is_concrete(obs_t):
        return obs_t
    o = np.asarray(obs_t)
    kind = o.dtype.kind
    if kind == "b":
        return o
    # Fast path for the usual integer readings: x & ~1 is non-zero exactly when x is not 0/1.
    if kind in "iu" and not (o & ~1).any():
        return o
    if kind not in "iuf":
        raise ValueError(f"obs_t must be numeric, got dtype {o.dtype}")
    bad = (o != 0) & (o != 1)
    if np.any(bad):
        idx = tuple(int(i) for i in np.unravel_index(int(np.argmax(bad)), bad.shape))
        name = model.feature_names[idx[-1]]
        raise ValueError(
            f"obs_t must be binary (0/1); feature {idx[-1]} ({name!r}) holds {o[idx]!r}"
        )
    return o


def _check_probs(model: SupportModel | OnlineModel, probs: Any) -> Any:
    _check_last_axis(probs, "probs", model.num_behaviours, "B", "behaviours")
    if isinstance(probs, np.ndarray | list | tuple):  # predict's own output is trusted
        p = np.asarray(probs)
        if not np.all(np.isfinite(p)):
            raise ValueError("probs must be finite")
    return probs


# --------------------------------------------------------------------------------------------
# public API


def empty_belief(model: SupportModel | OnlineModel) -> Array:
    """The empty belief: (K,) zeros, nothing observed yet (see the module docstring)."""
    _check_model(model)
    return jnp.zeros((model.num_states,), _dtype(model))


def prepare(model: SupportModel) -> OnlineModel:
    """The model with its per-step constants computed once, for the lowest latency.

    Every function here accepts a :class:`~hrcjax.support.model.SupportModel` or its
    :class:`OnlineModel`, with equal results; with a ``SupportModel`` each call recomputes the
    emission logarithms (2 K D logs) and Eq 4.1 inside the compiled step.

    Args:
        model: a fitted :class:`~hrcjax.support.model.SupportModel`.

    Returns:
        :class:`OnlineModel`.
    """
    _check_model(model)
    if isinstance(model, OnlineModel):
        return model
    return _prepare_jit(model)


def init_belief(model: SupportModel | OnlineModel) -> Array:
    """The belief before the first recorded step.

    Args:
        model: a fitted :class:`~hrcjax.support.model.SupportModel` (or its
            :class:`OnlineModel`).

    Returns:
        (K,): with ``model.start_row`` the filtered posterior after the all-zero start row,
        otherwise the empty belief (zeros), whose first :func:`update` gives ``P(H_1 | y_1)``.
    """
    _check_model(model)
    return _init_belief_jit(model)


def update(model: SupportModel | OnlineModel, belief: Array, obs_t: Array) -> Array:
    """One normalised forward (filtering) step: ``P(H_t | y_..t)`` from ``P(H_{t-1} | y_..t-1)``.

    ``normalise((belief @ A) * p(y_t | H))`` (``initial`` in place of ``belief @ A`` for the empty
    belief). Jitted; vmappable.

    Args:
        model: a fitted :class:`~hrcjax.support.model.SupportModel` (or its
            :class:`OnlineModel`).
        belief: (..., K) the previous belief (from :func:`init_belief` or :func:`update`).
        obs_t: (..., D) the 0/1 observation of the new step.

    Returns:
        (..., K) the new belief, summing to 1.

    Raises:
        ValueError: naming ``belief`` or ``obs_t`` on a wrong last axis, a non-binary
            observation (naming the feature) or a hand-made belief that is not a distribution.
    """
    _check_model(model)
    return _update_jit(model, _check_belief(model, belief), _check_obs_t(model, obs_t))


def predict(
    model: SupportModel | OnlineModel, belief: Array, dt: int | Array | None = None
) -> Array:
    """Eqs 4.2-4.4: behaviour probabilities ``P(U_{t+dt, j} = 1 | y_..t)``. Jitted; vmappable.

    Args:
        model: a fitted :class:`~hrcjax.support.model.SupportModel` (or its
            :class:`OnlineModel`).
        belief: (..., K) the belief after step t.
        dt: anticipation >= 0 (None: ``model.dt``); may be traced, one compilation for all.

    Returns:
        (..., B) probabilities (B = 0 for an unlabelled model).
    """
    _check_model(model)
    if dt is None:
        return _predict_default_jit(model, _check_belief(model, belief))
    return _predict_jit(model, _check_belief(model, belief), kernels.check_dt(model, dt))


def decide(model: SupportModel | OnlineModel, probs: Array) -> Array:
    """The model's decision rule (:mod:`hrcjax.support.decisions`) on behaviour probabilities.

    ``"single"``: the one most probable behaviour (the lowest index on ties), as
    ``decisions``; ``"threshold"``: every behaviour with probability ``> model.threshold``
    (0.5 is Sec 4.2's rule). Jitted; vmappable.

    Args:
        model: a fitted :class:`~hrcjax.support.model.SupportModel` (or its
            :class:`OnlineModel`).
        probs: (..., B) behaviour probabilities from :func:`predict`.

    Returns:
        (..., B) bool actions.
    """
    _check_model(model)
    return _decide_jit(model, _check_probs(model, probs))


def step(
    model: SupportModel | OnlineModel, belief: Array, obs_t: Array,
    dt: int | Array | None = None,
) -> tuple[Array, Array, Array]:
    """:func:`update`, :func:`predict` and :func:`decide` in one compiled call.

    Args:
        model: a fitted :class:`~hrcjax.support.model.SupportModel` (or its
            :class:`OnlineModel`).
        belief: (..., K). obs_t: (..., D) 0/1. dt: anticipation >= 0 (None: ``model.dt``).

    Returns:
        ``(belief (..., K), probs (..., B), actions (..., B) bool)``.
    """
    _check_model(model)
    belief, obs_t = _check_belief(model, belief), _check_obs_t(model, obs_t)
    if dt is None:
        return _step_default_jit(model, belief, obs_t)
    return _step_jit(model, belief, obs_t, kernels.check_dt(model, dt))
