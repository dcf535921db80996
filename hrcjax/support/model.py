"""A fitted supportive-behaviour model from a user's own recordings (thesis Secs 4.1.3-4.1.4).

:func:`fit_model` fits the task HMM (Baum-Welch, :func:`hrcjax.hmm.bernoulli.fit_em`, or
minibatch gradients, :func:`hrcjax.hmm.sgd.fit_sgd`) to 0/1 sensor recordings and, when labels
are given, the preference model of Eq 4.1 as its sufficient statistics (numerator and
denominator sums, :func:`hrcjax.support.preference_model.preference_statistics`), into one
:class:`SupportModel` that holds everything a robot needs: the HMM, the preferences, the
feature and behaviour names, the task name, the decision rule and threshold, the anticipation
``dt``, the fit's settings and objective trace, and the hrcjax version. :func:`add_labelled`
grows the preferences with new labelled recordings (equal to the batch estimate on the union),
:func:`model_predictions` predicts every step of whole recordings (the batch path of
:mod:`hrcjax.support.online`), and :mod:`hrcjax.support.model_file` saves and loads it.

Conventions
-----------
* ``obs`` (N, T, D) are the recordings as the sensors give them, steps ``1..T`` (index ``t - 1``
  holds step ``t``); ``mask`` (N, T) is a prefix mask (None: all valid); ``labels`` (N, T, B)
  are aligned with ``obs`` (row ``t`` = behaviours wanted at step ``t``), like the library's
  ``Dataset`` labels without row 0.
* ``start_row=True`` (default) fits as the library's datasets do : an all-zero
  observation row "before the task" is put in front of every recording internally (valid), the
  HMM is fitted on the T+1 rows, and Eq 4.1 sums over the recorded steps (the start row is
  unlabelled). ``start_row=False`` uses the recordings as they are.
* The online belief and its conventions (the empty belief, ``init_belief``, impossible
  observations) are documented in :mod:`hrcjax.support.online`; :func:`model_predictions` runs
  exactly its kernels (:mod:`hrcjax.support.kernels`) under ``lax.scan``, so the batch and the
  online path agree at every step.
* Predictions: ``model_predictions(..., aligned=True)`` (default) puts at row ``t`` the
  probabilities **for** step ``t``, made from the belief after step ``t - dt`` (the belief
  before the first step, :func:`~hrcjax.support.online.init_belief`, for ``t = dt``); rows
  ``t < dt`` and masked rows are 0 (:func:`predicted_steps` gives the rows that hold a
  prediction). Such a row scores directly against ``labels`` with
  :func:`hrcjax.support.decisions.step_errors`. ``aligned=False`` puts at row ``t`` the
  prediction **made** after step ``t``, ``P(U_{t+dt} | y_..t)``, i.e. ``online.predict`` right
  after the ``t``-th ``online.update``.

Static fields (names, rule, threshold, dt, start_row, settings, version) are part of the pytree
structure, hence of every jit cache key. ``fit_settings`` values are JSON-like scalars (None,
bool, int, float, str) or nested tuples of them, so that they hash and round-trip through the
model file; anything else (an optax optimizer) is recorded by its ``repr``.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

import hrcjax
from hrcjax.hmm import bernoulli, checks, sgd
from hrcjax.hmm.bernoulli import BernoulliHMMParams
from hrcjax.support import kernels, preference_model
from hrcjax.support.fit_inputs import (
    METHODS,
    RULES,
    check_labelled,
    check_labels,
    check_names,
    check_rule,
    freeze_setting,
    key_setting,
    with_start_row,
)
from hrcjax.tracing import is_concrete

Array = jax.Array
ArrayLike = Any

__all__ = [
    "SupportModel",
    "check_model",
    "fit_model",
    "add_labelled",
    "model_predictions",
    "predicted_steps",
    "beliefs",
]

@struct.dataclass
class SupportModel:
    """A fitted supportive-behaviour model (thesis Secs 4.1.3-4.1.4, Eqs 4.1-4.4). A pytree.

    Attributes:
        hmm: :class:`~hrcjax.hmm.bernoulli.BernoulliHMMParams`, ``initial`` (K,),
            ``transition`` (K, K), ``emission`` (K, D).
        preference_num: (K, B) Eq 4.1 numerator sums (zeros without labelled steps).
        preference_den: (K,) Eq 4.1 denominator sums.
        log_likelihood_trace: (I,) the fit's objective after 0, 1, ... updates (EM) or
            epochs (SGD) of the best restart; NaN after an early stop.
        feature_names: D names (static).
        behaviour_names: B names, ``()`` for an unlabelled model (static).
        task_name: static.
        rule: ``"single"`` or ``"threshold"`` (:mod:`hrcjax.support.decisions`), static.
        threshold: the threshold rule's cut-off (static).
        dt: the default anticipation, integer >= 0 (static).
        start_row: fitted with an all-zero start row in front (module docstring; static).
        fit_settings: ``((name, value), ...)`` how it was fitted (static).
        version: ``hrcjax.__version__`` at fit time (static).
    """

    hmm: BernoulliHMMParams
    preference_num: Array
    preference_den: Array
    log_likelihood_trace: Array
    feature_names: tuple[str, ...] = struct.field(pytree_node=False)
    behaviour_names: tuple[str, ...] = struct.field(pytree_node=False)
    task_name: str = struct.field(pytree_node=False)
    rule: str = struct.field(pytree_node=False)
    threshold: float = struct.field(pytree_node=False)
    dt: int = struct.field(pytree_node=False)
    start_row: bool = struct.field(pytree_node=False)
    fit_settings: tuple[tuple[str, Any], ...] = struct.field(pytree_node=False)
    version: str = struct.field(pytree_node=False)

    @property
    def num_states(self) -> int:
        """K."""
        return int(self.hmm.initial.shape[-1])

    @property
    def num_features(self) -> int:
        """D."""
        return int(self.hmm.emission.shape[-1])

    @property
    def num_behaviours(self) -> int:
        """B (0 for an unlabelled model)."""
        return int(self.preference_num.shape[-1])

    @property
    def settings(self) -> dict[str, Any]:
        """``fit_settings`` as a dict."""
        return dict(self.fit_settings)

    @property
    def preference_probs(self) -> Array:
        """(K, B) Eq 4.1 from the sums, ``P(U_j = 1 | H = k)``.

        With the settings' ``preference_pseudocount`` (default 0) and ``preference_fallback``
        (default ``"marginal"``: a state without posterior mass gets the marginal label
        frequency), as :func:`hrcjax.support.preference_model.preferences_from_statistics`.
        """
        s = self.settings
        return preference_model.preferences_from_statistics(
            self.preference_num,
            self.preference_den,
            pseudocount=s.get("preference_pseudocount", 0.0),
            fallback=s.get("preference_fallback", "marginal"),
        )

    @property
    def labelled(self) -> bool:
        """True when the model has behaviours and (for concrete sums) at least one labelled
        step; under tracing only the first is known."""
        if self.num_behaviours == 0:
            return False
        if is_concrete(self.preference_den):
            return bool(np.asarray(self.preference_den).sum() > 0)
        return True


# --------------------------------------------------------------------------------------------
# checks


def check_model(model: Any) -> None:
    """Raises ``ValueError`` when ``model`` is not a consistent :class:`SupportModel`.

    Shape checks only (cheap, jit-safe): the HMM's (K,), (K, K), (K, D), the preference sums'
    (K, B) and (K,), and the names' lengths D and B.
    """
    if not isinstance(model, SupportModel):
        raise ValueError(f"model must be a SupportModel, got {type(model).__name__}")
    h = model.hmm
    if not all(hasattr(x, "shape") for x in (*h, model.preference_num, model.preference_den)):
        raise ValueError("model arrays must be arrays (jax.Array or numpy.ndarray)")
    si, st, se = h.initial.shape, h.transition.shape, h.emission.shape
    if len(si) != 1 or len(se) != 2 or si[0] < 1 or st != (si[0], si[0]) or se[0] != si[0]:
        raise ValueError(
            f"model.hmm has inconsistent shapes: initial {si}, transition {st}, emission {se}"
        )
    k, d = se
    if len(model.feature_names) != d:
        raise ValueError(
            f"model has {len(model.feature_names)} feature_names but its emission matrix has "
            f"D = {d} features"
        )
    b = len(model.behaviour_names)
    sn, sd = model.preference_num.shape, model.preference_den.shape
    if sn != (k, b) or sd != (k,):
        raise ValueError(
            f"model.preference_num {sn} and preference_den {sd} must be (K, B) = ({k}, {b}) "
            f"and (K,) = ({k},)"
        )
    if model.rule not in RULES:
        raise ValueError(f"model.rule must be 'single' or 'threshold', got {model.rule!r}")


# --------------------------------------------------------------------------------------------
# statistics


def _statistics(
    params: BernoulliHMMParams, obs2: Array, mask2: Array, labels: Array, lab_mask: Array,
    start_row: bool,
) -> tuple[Array, Array]:
    smoothed = bernoulli.inference.forward_backward_jit(params, obs2, mask2, None).smoothed
    if start_row:
        smoothed = smoothed[:, 1:]
    return preference_model.preference_statistics(smoothed, jnp.asarray(labels),
                                                  jnp.asarray(lab_mask))


def _check_model_obs(model: SupportModel, obs: ArrayLike, mask: ArrayLike | None,
                     ) -> tuple[Array, Array]:
    o, m = checks.check_obs(obs, mask, binary=True)
    if o.shape[-1] != model.num_features:
        raise ValueError(
            f"obs has D = {o.shape[-1]} features but the model has {model.num_features} "
            f"({', '.join(model.feature_names[:5])}{', ...' if model.num_features > 5 else ''})"
        )
    return o, m


# --------------------------------------------------------------------------------------------
# public API


def fit_model(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike | None,
    num_states: int,
    *,
    labels: ArrayLike | None = None,
    labelled: ArrayLike | None = None,
    feature_names: tuple[str, ...] | list[str] | None = None,
    behaviour_names: tuple[str, ...] | list[str] | None = None,
    task_name: str = "",
    method: str = "em",
    num_restarts: int = 1,
    num_iters: int = 100,
    tol: float | None = 1e-6,
    rule: str = "single",
    threshold: float = 0.5,
    dt: int = 1,
    start_row: bool = True,
    preference_pseudocount: float = 0.0,
    preference_fallback: str = "marginal",
    **fit_kwargs: Any,
) -> SupportModel:
    """Fits the task HMM to recordings and (with labels) the Eq 4.1 preferences.

    Args:
        key: ``jax.random`` key of the HMM's random starts (and SGD's shuffling).
        obs: (N, T, D) 0/1 recordings, steps 1..T (module docstring).
        mask: (N, T) bool prefix mask, or None (all steps valid).
        num_states: K >= 1 (static).
        labels: (N, T, B) 0/1 behaviours wanted at each step, or None (unlabelled model).
        labelled: which recordings (N,) or steps (N, T) carry labels (bool); None: all valid
            steps of every recording (when ``labels`` is given).
        feature_names: D names (default ``"feature 0"``, ...).
        behaviour_names: B names (default ``"behaviour 0"``, ...); with ``labels=None`` they
            give an unlabelled model with B behaviours and empty sums (for :func:`add_labelled`).
        task_name: free text.
        method: ``"em"`` (:func:`hrcjax.hmm.bernoulli.fit_em`) or ``"sgd"``
            (:func:`hrcjax.hmm.sgd.fit_sgd`; ``num_iters`` is its ``num_epochs`` unless
            ``num_epochs`` is given, ``tol`` does not apply).
        num_restarts: R >= 1 random starts (static). num_iters: EM updates I (static).
        tol: EM tolerance per valid step (None: no early stop).
        rule: ``"single"`` (Sec 4.1) or ``"threshold"`` (Sec 4.2). threshold: in [0, 1].
        dt: default anticipation, integer >= 0 (static).
        start_row: put an all-zero start row in front of every recording (module docstring).
        preference_pseudocount: Beta pseudo-count of Eq 4.1 towards the marginal (>= 0).
        preference_fallback: ``"marginal"`` or ``"zero"`` for states without posterior mass.
        **fit_kwargs: passed to the fit function (pseudo-counts, ``unroll``, SGD's
            ``optimizer``, ``learning_rate``, ``batch_size``, ...); recorded in
            ``fit_settings``.

    Returns:
        :class:`SupportModel`.

    Raises:
        ValueError: naming the argument on bad data, names, rule, threshold, dt, ...
    """
    if method not in METHODS:
        raise ValueError(f"method must be 'em' or 'sgd', got {method!r}")
    rule, threshold, dt, start_row = check_rule(rule, threshold, dt, start_row)
    if "padded_states" in fit_kwargs:
        raise ValueError("padded_states is not supported by fit_model (a model has K states)")
    if not isinstance(task_name, str):
        raise ValueError(f"task_name must be a string, got {task_name!r}")
    if not is_concrete(preference_pseudocount):
        raise ValueError("preference_pseudocount must be a concrete number (a static setting "
                         "of the model), got a traced value")
    preference_model.check_pseudocount_fallback(preference_pseudocount, preference_fallback)
    k = checks.check_int(num_states, "num_states", 1)
    o, m = checks.check_obs(obs, mask, binary=True)
    n, t, d = o.shape
    features = check_names(feature_names, d, "feature", "feature_names")
    if labels is not None:
        lab = check_labels(labels, o.shape, m)
        behaviours = check_names(behaviour_names, lab.shape[-1], "behaviour", "behaviour_names")
        lab_mask = check_labelled(labelled, m)
    else:
        if labelled is not None:
            raise ValueError("labelled is given but labels is None")
        behaviours = () if behaviour_names is None else check_names(
            behaviour_names, len(tuple(behaviour_names)), "behaviour", "behaviour_names")
    o2, m2 = with_start_row(o, m, start_row)
    settings: dict[str, Any] = {
        "method": method,
        "num_states": k,
        "num_restarts": checks.check_int(num_restarts, "num_restarts", 1),
        "num_iters": checks.check_int(num_iters, "num_iters", 0),
        "tol": freeze_setting(None if tol is None else float(tol) if is_concrete(tol) else tol),
        "key": key_setting(key),
        "num_recordings": n,
        "num_steps": t,
    }
    if method == "em":
        fit = bernoulli.fit_em(key, o2, m2, k, num_iters=settings["num_iters"], tol=tol,
                               num_restarts=settings["num_restarts"], **fit_kwargs)
    else:
        kw = dict(fit_kwargs)
        kw.setdefault("num_epochs", settings["num_iters"])
        settings["tol"] = None
        fit = sgd.fit_sgd(key, o2, m2, k, num_restarts=settings["num_restarts"], **kw)
        fit_kwargs = kw
    settings.update({name: freeze_setting(v) for name, v in sorted(fit_kwargs.items())})
    settings["preference_pseudocount"] = float(preference_pseudocount)
    settings["preference_fallback"] = preference_fallback
    params = BernoulliHMMParams(*fit.params)
    trace = fit.objective[fit.best_restart]
    f = params.transition.dtype
    if labels is not None:
        num, den = _statistics(params, o2, m2, lab, lab_mask, start_row)
    else:
        num, den = jnp.zeros((k, len(behaviours)), f), jnp.zeros((k,), f)
    return SupportModel(
        hmm=params, preference_num=num, preference_den=den, log_likelihood_trace=trace,
        feature_names=features, behaviour_names=behaviours, task_name=task_name, rule=rule,
        threshold=threshold, dt=dt, start_row=start_row,
        fit_settings=tuple(settings.items()), version=hrcjax.__version__,
    )


def add_labelled(
    model: SupportModel,
    obs: ArrayLike,
    mask: ArrayLike | None,
    labels: ArrayLike,
    *,
    labelled: ArrayLike | None = None,
    behaviour_names: tuple[str, ...] | list[str] | None = None,
) -> SupportModel:
    """Eq 4.1's sums grown by new labelled recordings (the HMM stays as it is).

    The smoothed posteriors of the new recordings under ``model.hmm`` (with the start row when
    ``model.start_row``) weight their labels; the sums are added to the model's, so the result
    equals the batch estimate on all labelled recordings seen so far.

    Args:
        model: a :class:`SupportModel`.
        obs: (N, T, D) 0/1 recordings, D = ``model.num_features``. mask: (N, T) or None.
        labels: (N, T, B) 0/1, B = ``model.num_behaviours`` (any B >= 1 for a model without
            behaviours, which then takes ``behaviour_names``).
        labelled: (N,) or (N, T) bool selector, as in :func:`fit_model`.
        behaviour_names: only for a model without behaviours.

    Returns:
        The updated :class:`SupportModel`.
    """
    check_model(model)
    o, m = _check_model_obs(model, obs, mask)
    lab = check_labels(labels, o.shape, m)
    b = lab.shape[-1]
    names = model.behaviour_names
    num, den = model.preference_num, model.preference_den
    if model.num_behaviours == 0:
        names = check_names(behaviour_names, b, "behaviour", "behaviour_names")
        num = jnp.zeros((model.num_states, b), num.dtype)
    elif b != model.num_behaviours:
        raise ValueError(
            f"labels have B = {b} behaviours but the model has {model.num_behaviours} "
            f"({', '.join(model.behaviour_names)})"
        )
    elif behaviour_names is not None and tuple(behaviour_names) != names:
        raise ValueError(f"behaviour_names {tuple(behaviour_names)} differ from the model's "
                         f"{names}")
    o2, m2 = with_start_row(o, m, model.start_row)
    dnum, dden = _statistics(model.hmm, o2, m2, lab, check_labelled(labelled, m),
                             model.start_row)
    return model.replace(preference_num=num + dnum.astype(num.dtype),
                         preference_den=den + dden.astype(den.dtype), behaviour_names=names)


_beliefs_jit = jax.jit(kernels.scan_beliefs)
_predictions_jit = jax.jit(kernels.scan_predictions, static_argnames=("aligned",))


def beliefs(model: SupportModel, obs: ArrayLike, mask: ArrayLike | None = None) -> Array:
    """The online beliefs after every step of whole recordings (the filter), batch path.

    Args:
        model: a :class:`SupportModel`. obs: (N, T, D) 0/1. mask: (N, T) or None.

    Returns:
        (N, T, K): row ``t`` is the belief after step ``t`` (``online.update`` applied ``t``
        times to ``online.init_belief(model)``), 0 at masked steps.
    """
    check_model(model)
    o, m = _check_model_obs(model, obs, mask)
    return _beliefs_jit(model, o, m)[1]


def model_predictions(
    model: SupportModel,
    obs: ArrayLike,
    mask: ArrayLike | None = None,
    dt: int | Array | None = None,
    *,
    aligned: bool = True,
) -> Array:
    """Behaviour probabilities at every step of whole recordings (Eqs 4.2-4.4), batch path.

    One compiled call per shape (``dt`` is traced; ``aligned`` is static).

    Args:
        model: a :class:`SupportModel`.
        obs: (N, T, D) 0/1 recordings, steps 1..T. mask: (N, T) prefix mask or None.
        dt: anticipation >= 0 (None: ``model.dt``).
        aligned: True: row ``t`` = prediction **for** step ``t`` made after step ``t - dt``;
            False: row ``t`` = prediction made after step ``t`` (module docstring).

    Returns:
        (N, T, B) probabilities; 0 at masked rows (and, aligned, at rows ``t < dt``).
    """
    check_model(model)
    o, m = _check_model_obs(model, obs, mask)
    dt = kernels.check_dt(model, dt)
    if not isinstance(aligned, bool):
        raise ValueError(f"aligned must be True or False, got {aligned!r}")
    return _predictions_jit(model, o, m, dt, aligned)


def predicted_steps(mask: ArrayLike, dt: int) -> Array:
    """(N, T) bool: the rows of ``model_predictions(..., aligned=True)`` that hold a prediction
    (valid and ``t >= dt``; steps numbered from 1).

    Args:
        mask: (N, T) prefix mask. dt: anticipation >= 0 (static Python int).
    """
    dt = checks.check_int(dt, "dt", 0)
    m = jnp.asarray(mask, bool)
    if m.ndim != 2:
        raise ValueError(f"mask must have shape (N, T), got {m.shape}")
    return m & (jnp.arange(1, m.shape[1] + 1) >= dt)[None, :]

