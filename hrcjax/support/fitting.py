"""Fitting and scoring a supportive-behaviour model on a user's own recordings (thesis Ch 4).

The library side of ``hrcjax fit`` and ``hrcjax score``, for recordings and labels as
:mod:`hrcjax.io.recordings` reads them (:class:`~hrcjax.io.recordings.Recordings`,
:class:`~hrcjax.io.recordings.Labels`):

* :func:`fit_from_recordings` -- the task HMM and (with labels) the Eq 4.1 preferences
  (Secs 4.1.3-4.1.4, :func:`hrcjax.support.model.fit_model`), the number of hidden states
  given or chosen by held-out likelihood (:func:`hrcjax.hmm.selection.select_states`). The same
  key gives the same model as ``hrcjax fit --seed``.
* :func:`score_recordings` -- the predictions of Eqs 4.2-4.4 decided by the model's rule and
  scored against the labels (:func:`hrcjax.support.decisions.step_errors`): strict errors
  (Secs 4.1-4.2), with the recordings' leaves also the parallel-tolerant and (threshold rule)
  lenient counts, and the HMM's log-likelihood of the recordings.

Shapes: N recordings, T recorded steps, D features, B behaviours, L leaves of the task.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax import hmm
from hrcjax.hmm.checks import check_fit_memory
from hrcjax.hmm.selection import DEFAULT_CANDIDATES, StateSelection, select_states
from hrcjax.io.recordings import Labels, Recordings, default_feature_names
from hrcjax.support import decisions, online
from hrcjax.support.fit_inputs import with_start_row
from hrcjax.support.model import SupportModel, fit_model, model_predictions, predicted_steps
from hrcjax.tasks.preference_sets import candidate_labels, compile_preferences
from hrcjax.tasks.resolve import resolve_preferences, resolve_task

__all__ = [
    "RecordingsFit",
    "ErrorCounts",
    "StepErrors",
    "LogLikelihood",
    "RecordingsScore",
    "fit_from_recordings",
    "score_recordings",
]


class RecordingsFit(NamedTuple):
    """What :func:`fit_from_recordings` returns.

    Attributes:
        model: the fitted :class:`~hrcjax.support.model.SupportModel`.
        selection: with ``num_states="auto"``, the held-out likelihood and BIC of every
            candidate (:class:`~hrcjax.hmm.selection.StateSelection`); else None.
    """

    model: SupportModel
    selection: StateSelection | None


class ErrorCounts(NamedTuple):
    """Errors of one scoring mode, summed over the scored steps of the labelled recordings.

    Attributes:
        errors: the errors (false positives plus false negatives under the threshold rule).
        scored_steps: the steps that were scored.
        errors_per_recording: ``errors`` per labelled recording.
    """

    errors: float
    scored_steps: int
    errors_per_recording: float


class StepErrors(NamedTuple):
    """Errors and scored steps of a subset of the steps."""

    errors: float
    scored_steps: int


class LogLikelihood(NamedTuple):
    """The HMM's log-likelihood of the recordings (with the model's start row, if any).

    Attributes:
        total: summed over the recordings.
        per_step: ``total`` per recorded step.
        steps: the recorded steps (the start row not counted).
    """

    total: float
    per_step: float
    steps: int


class RecordingsScore(NamedTuple):
    """What :func:`score_recordings` returns.

    Attributes:
        rule: the model's decision rule.
        dt: the anticipation the predictions were made with.
        recordings: N.
        labelled_recordings: the recordings with labels.
        errors: ``{"strict": ...}``, with leaves also ``"tolerant"`` and, under the threshold
            rule, ``"lenient"`` (in this order), each :class:`ErrorCounts`.
        strict_at_determined_steps: with leaves, the strict errors at the steps where the task
            allows exactly one leaf (:class:`StepErrors`); else None.
        log_likelihood: :class:`LogLikelihood`.
    """

    rule: str
    dt: int
    recordings: int
    labelled_recordings: int
    errors: dict[str, ErrorCounts]
    strict_at_determined_steps: StepErrors | None
    log_likelihood: LogLikelihood

    def as_dict(self) -> dict[str, Any]:
        """The score as JSON-ready nested dicts, in the layout of ``hrcjax score --format
        json`` (without its file names): rule, dt, recordings, labelled_recordings, one entry
        per mode (``strict_at_determined_steps`` right after ``strict``), log_likelihood."""
        out: dict[str, Any] = {"rule": self.rule, "dt": self.dt, "recordings": self.recordings,
                               "labelled_recordings": self.labelled_recordings}
        for mode, counts in self.errors.items():
            out[mode] = counts._asdict()
            if mode == "strict" and self.strict_at_determined_steps is not None:
                out["strict_at_determined_steps"] = self.strict_at_determined_steps._asdict()
        out["log_likelihood"] = self.log_likelihood._asdict()
        return out


def fit_from_recordings(
    key: jax.Array,
    recordings: Recordings,
    num_states: int | Literal["auto"] = 16,
    *,
    labels: Labels | None = None,
    behaviour_names: Sequence[str] | None = None,
    task_name: str = "",
    candidates: Sequence[int] | None = None,
    num_folds: int = 5,
    method: str = "em",
    num_restarts: int = 1,
    num_iters: int = 100,
    tol: float = 1e-6,
    rule: str = "threshold",
    threshold: float = 0.5,
    dt: int = 1,
) -> RecordingsFit:
    """Fits a supportive-behaviour model to recordings, as ``hrcjax fit`` does (Secs 4.1.3-4.1.4).

    ``key`` is split in two: the first key chooses the number of states (``"auto"``), the
    second fits the model (:func:`~hrcjax.support.model.fit_model`, with the start row).

    Args:
        key: ``jax.random`` key.
        recordings: ``obs`` (N, T, D) 0/1 and ``mask`` (N, T); their feature names, else
            ``feature_1``, ... (:func:`~hrcjax.io.recordings.default_feature_names`).
        num_states: K >= 1, or ``"auto"``: the K that
            :func:`~hrcjax.hmm.selection.select_states` chooses among ``candidates`` by the
            held-out likelihood of ``num_folds`` folds (EM with ``num_iters``, ``tol``,
            ``num_restarts``, on the recordings with the start row).
        labels: ``labels`` (N, T, B) of the ``labelled`` (N,) recordings, or None (an
            unlabelled model).
        behaviour_names: B names (default: the labels'); without labels they give an
            unlabelled model with B behaviours.
        task_name: free text.
        candidates: the K of ``"auto"`` (default
            :data:`~hrcjax.hmm.selection.DEFAULT_CANDIDATES`).
        num_folds: folds of ``"auto"``.
        method: ``"em"`` (Baum-Welch) or ``"sgd"`` (minibatch gradients; ``tol`` does not
            apply to its fit).
        num_restarts: random starts. num_iters: EM iterations / SGD epochs. tol: EM tolerance
            per step.
        rule: ``"threshold"`` (Sec 4.2) or ``"single"`` (Sec 4.1). threshold: its cut-off.
        dt: the model's default anticipation in steps.

    Returns:
        :class:`RecordingsFit`: the model and, for ``"auto"``, the state selection.

    Raises:
        ValueError: naming the argument, as :func:`~hrcjax.support.model.fit_model` and
            :func:`~hrcjax.hmm.selection.select_states` do.
    """
    features = recordings.feature_names or default_feature_names(recordings.num_features)
    if behaviour_names is None and labels is not None:
        behaviour_names = labels.behaviour_names
    # refused before anything is allocated: the largest K tried, with its memory and the limit
    if num_states == "auto":
        largest = max(DEFAULT_CANDIDATES if candidates is None else candidates)
        what = "candidates (largest)"
    else:
        largest, what = num_states, "num_states"
    if isinstance(largest, (int, np.integer)) and not isinstance(largest, bool):
        check_fit_memory(int(largest), recordings.num_recordings, recordings.obs.shape[1] + 1,
                         recordings.num_features, num_restarts, what=what)
    k_select, k_fit = jax.random.split(key)
    selection = None
    if num_states == "auto":
        cands = DEFAULT_CANDIDATES if candidates is None else candidates
        obs2, mask2 = with_start_row(recordings.obs, recordings.mask, True)
        selection = select_states(k_select, obs2, mask2, cands, num_folds=num_folds,
                                  num_iters=num_iters, tol=tol, num_restarts=num_restarts)
        num_states = int(selection.choice)
    model = fit_model(
        k_fit, recordings.obs, recordings.mask, num_states,
        labels=None if labels is None else labels.labels,
        labelled=None if labels is None else labels.labelled,
        feature_names=features, behaviour_names=behaviour_names, task_name=task_name,
        method=method, num_restarts=num_restarts, num_iters=num_iters,
        tol=None if method == "sgd" else tol, rule=rule, threshold=threshold, dt=dt,
    )
    return RecordingsFit(model, selection)


def score_recordings(
    model: SupportModel,
    recordings: Recordings,
    labels: Labels,
    *,
    dt: int | None = None,
    leaves: Any = None,
    task: Any = None,
    preferences: Any = None,
) -> RecordingsScore:
    """Error counts and log-likelihood of ``model`` on labelled recordings, as ``hrcjax score``.

    At every step ``t`` the model predicts the behaviours from the recording up to ``t - dt``
    (Eqs 4.2-4.4, :func:`~hrcjax.support.model.model_predictions`), its rule decides
    (:func:`hrcjax.support.online.decide`), and the decision is scored against the labels at
    the steps that hold a prediction (:func:`~hrcjax.support.model.predicted_steps`) of the
    labelled recordings (:func:`hrcjax.support.decisions.step_errors`): ``"strict"`` always;
    with ``leaves`` also ``"tolerant"`` (a decision right for any leaf the task allows at that
    step is right) and, under the threshold rule, ``"lenient"``.

    Args:
        model: a labelled :class:`~hrcjax.support.model.SupportModel`.
        recordings: ``obs`` (N, T, D) and ``mask`` (N, T) with the model's features.
        labels: ``labels`` (N, T, B) in the model's behaviours and ``labelled`` (N,).
        dt: anticipation in steps (default: the model's).
        leaves: int (N, T) leaf of every recorded step
            (:func:`~hrcjax.tasks.recorded_leaves.read_leaves`), or None (strict errors only).
        task: the :class:`~hrcjax.tasks.htm.Task` of ``leaves`` (or a built-in task name or
            a task file's path).
        preferences: the label :class:`~hrcjax.tasks.preference_sets.PreferenceSet` of
            ``leaves`` (the labels of the other leaves the task allows), with the model's
            behaviours (or a built-in name or a preference file's path).

    Returns:
        :class:`RecordingsScore`.

    Raises:
        ValueError: an unlabelled model, ``dt < 0``, labels in other behaviours, ``leaves``
            without ``task`` and ``preferences``, or preferences with other behaviours.
    """
    if not model.labelled:
        raise ValueError("the model has no labelled recordings, so there is nothing to score")
    if tuple(labels.behaviour_names) != tuple(model.behaviour_names):
        raise ValueError(f"the labels have behaviours {list(labels.behaviour_names)}, the "
                         f"model {list(model.behaviour_names)}")
    dt = model.dt if dt is None else dt
    if dt < 0:
        raise ValueError(f"dt must be >= 0, got {dt}")
    allowed = cands = None
    if leaves is not None:
        if task is None or preferences is None:
            raise ValueError("leaves need the task and the preference set")
        task = resolve_task(task)
        preferences = resolve_preferences(preferences, argument="preferences")
        if tuple(preferences.behaviours) != tuple(model.behaviour_names):
            raise ValueError(f"preferences {preferences.name!r} have behaviours "
                             f"{list(preferences.behaviours)}, the model "
                             f"{list(model.behaviour_names)}")
        allowed = decisions.allowed_leaves(task, jnp.asarray(leaves),
                                           jnp.asarray(recordings.mask))
        cands = candidate_labels(compile_preferences(preferences, task), jnp.asarray(leaves),
                                 jnp.asarray(recordings.mask))
    probs = model_predictions(model, recordings.obs, recordings.mask, dt)
    chosen = online.decide(model, probs).astype(jnp.float32)
    valid = predicted_steps(recordings.mask, dt) & jnp.asarray(labels.labelled)[:, None]
    lab = jnp.asarray(labels.labels)
    modes = ["strict"]
    if allowed is not None:
        modes += ["tolerant"] + (["lenient"] if model.rule == "threshold" else [])
    n_lab = int(labels.labelled.sum())
    counts: dict[str, ErrorCounts] = {}
    determined_errors = None
    for mode in modes:
        err, scored = decisions.step_errors(chosen, lab, valid, model.rule, mode, allowed,
                                            cands)
        err, scored = np.asarray(err), np.asarray(scored)
        counts[mode] = ErrorCounts(float(err.sum()), int(scored.sum()),
                                   float(err.sum() / max(n_lab, 1)))
        if mode == "strict" and allowed is not None:
            determined = np.asarray(allowed).sum(-1) == 1
            determined_errors = StepErrors(float(err[determined].sum()),
                                           int(scored[determined].sum()))
    obs2, mask2 = with_start_row(recordings.obs, recordings.mask, model.start_row)
    ll = np.asarray(hmm.log_likelihood(model.hmm, obs2, mask2))
    steps = int(recordings.mask.sum())
    return RecordingsScore(
        rule=model.rule, dt=dt, recordings=recordings.num_recordings, labelled_recordings=n_lab,
        errors=counts, strict_at_determined_steps=determined_errors,
        log_likelihood=LogLikelihood(float(ll.sum()), float(ll.sum() / steps), steps))
