"""``hrcjax.support.fitting``: fitting and scoring on recordings (the library side of ``hrcjax
fit`` / ``hrcjax score``), checked against direct calls, counts by hand and a brute-force
log-likelihood over every hidden-state path, on a three-leaf task."""

from __future__ import annotations

import itertools

import jax
import numpy as np
import pytest

from hrcjax.io.limits import SizeLimitError
from hrcjax.io.recordings import Labels, Recordings
from hrcjax.support.fitting import (
    RecordingsScore,
    fit_from_recordings,
    score_recordings,
)
from hrcjax.support.model import fit_model, model_predictions
from hrcjax.tasks.datasets import make_dataset
from hrcjax.tasks.htm import task_from_dict
from hrcjax.tasks.preference_sets import preferences_from_dict

# (a || b) then c: step 1 is open (a or b), steps 2 and 3 are determined by the past.
TASK = task_from_dict({"name": "abc", "root": {"kind": "sequential", "children": [
    {"kind": "parallel", "children": [{"kind": "leaf", "name": "a"},
                                      {"kind": "leaf", "name": "b"}]},
    {"kind": "leaf", "name": "c"}]}})
PREFS = preferences_from_dict({"name": "p", "behaviours": ["x", "y", "z"],
                               "labels": {"a": ["x"], "b": ["y"], "c": ["z"]}})
WANTS = {"a": (1, 0, 0), "b": (0, 1, 0), "c": (0, 0, 1)}
N, T = 6, 3


@pytest.fixture(scope="module")
def data():
    """Recordings (N, T, 3) of the recorded steps 1..T, labels of the first 4 recordings,
    leaves (N, T)."""
    ds = make_dataset(jax.random.key(0), TASK, "signature", N, PREFS,
                      signature_key=jax.random.key(1), num_features=3)
    rec = Recordings(obs=np.asarray(ds.obs)[:, 1:], mask=np.asarray(ds.mask)[:, 1:],
                     ids=tuple(str(i) for i in range(N)), feature_names=("f1", "f2", "f3"))
    labels = Labels(labels=np.asarray(ds.labels)[:, 1:], labelled=np.arange(N) < 4,
                    behaviour_names=PREFS.behaviours)
    labels = labels.replace(labels=labels.labels * labels.labelled[:, None, None])
    return rec, labels, np.asarray(ds.leaves)


@pytest.fixture(scope="module")
def models(data):
    rec, labels, _ = data
    key = jax.random.key(3)
    return {rule: fit_from_recordings(key, rec, 2, labels=labels, rule=rule, num_iters=5,
                                      task_name="abc").model
            for rule in ("threshold", "single")}


def test_fit_is_fit_model_with_the_second_half_of_the_key(data, models):
    rec, labels, _ = data
    direct = fit_model(jax.random.split(jax.random.key(3))[1], rec.obs, rec.mask, 2,
                       labels=labels.labels, labelled=labels.labelled,
                       feature_names=rec.feature_names, behaviour_names=PREFS.behaviours,
                       task_name="abc", num_iters=5, rule="threshold")
    got = models["threshold"]
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(direct), strict=True):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
    assert got.fit_settings == direct.fit_settings
    assert got.feature_names == ("f1", "f2", "f3") and got.behaviour_names == ("x", "y", "z")
    assert got.labelled and got.start_row and got.rule == "threshold"


def test_fit_auto_takes_the_selected_number_of_states(data):
    rec, _, _ = data
    fit = fit_from_recordings(jax.random.key(3), rec, "auto", candidates=(1, 2), num_folds=2,
                              num_iters=3)
    assert fit.selection is not None
    assert [int(k) for k in fit.selection.candidates] == [1, 2]
    assert fit.model.num_states == int(fit.selection.choice) and not fit.model.labelled
    assert fit_from_recordings(jax.random.key(3), rec, 2, num_iters=3).selection is None


def _hand_counts(model, rec, labels, leaves, dt):
    """Strict, tolerant and lenient errors and scored steps, and strict errors at the
    determined steps, counted step by step from the predictions."""
    probs = np.asarray(model_predictions(model, rec.obs, rec.mask, dt))
    out = {m: [0.0, 0] for m in ("strict", "tolerant", "lenient", "determined")}
    for i in range(N):
        if not labels.labelled[i]:
            continue
        seq = [TASK.leaf_names[j] for j in leaves[i] if j >= 0]
        for s in range(max(dt, 1), len(seq) + 1):  # step s predicted from steps ..s - dt
            p, want = probs[i, s - 1], np.asarray(labels.labels[i, s - 1])
            if model.rule == "threshold":
                chosen = (p > 0.5).astype(float)

                def err(w, chosen=chosen):
                    return float(np.abs(chosen - np.asarray(w)).sum())
            else:
                pick = int(np.argmax(p))

                def err(w, pick=pick):
                    return float(w[pick] == 0)
            strict = err(want)
            enabled = ["a", "b"] if s == 1 else [seq[s - 1]]
            out["strict"][0] += strict
            out["strict"][1] += 1
            if len(enabled) == 1:
                out["determined"][0] += strict
                out["determined"][1] += 1
                tolerant = lenient = strict
            else:
                tolerant = min(err(WANTS[leaf]) for leaf in enabled)
                lenient = 0.0  # a and b want different behaviours; c is wanted by neither
                if model.rule == "threshold":
                    lenient = float(chosen[2])  # only z is wanted by no enabled leaf
            out["tolerant"][0] += tolerant
            out["tolerant"][1] += 1
            out["lenient"][0] += lenient
            out["lenient"][1] += 1
    return out


@pytest.mark.parametrize("rule", ["threshold", "single"])
@pytest.mark.parametrize("dt", [1, 2])
def test_error_counts_equal_counts_by_hand(data, models, rule, dt):
    rec, labels, leaves = data
    model = models[rule]
    score = score_recordings(model, rec, labels, dt=dt, leaves=leaves, task=TASK,
                             preferences=PREFS)
    hand = _hand_counts(model, rec, labels, leaves, dt)
    modes = ["strict", "tolerant"] + (["lenient"] if rule == "threshold" else [])
    assert list(score.errors) == modes
    for mode in modes:
        got = score.errors[mode]
        assert (got.errors, got.scored_steps) == (hand[mode][0], hand[mode][1]), mode
        assert got.errors_per_recording == pytest.approx(hand[mode][0] / 4)
    assert tuple(score.strict_at_determined_steps) == tuple(hand["determined"])
    assert (score.rule, score.dt, score.recordings, score.labelled_recordings) == (rule, dt, N, 4)
    strict_only = score_recordings(model, rec, labels, dt=dt)
    assert list(strict_only.errors) == ["strict"]
    assert strict_only.errors["strict"] == score.errors["strict"]
    assert strict_only.strict_at_determined_steps is None


def test_log_likelihood_equals_the_sum_over_every_state_path(data, models):
    rec, labels, _ = data
    model = models["threshold"]
    pi, a, e = (np.asarray(x, np.float64) for x in model.hmm)
    total = 0.0
    for i in range(N):
        rows = np.concatenate([np.zeros((1, 3)), rec.obs[i][rec.mask[i]]])  # the start row
        emit = np.prod(np.where(rows[:, None, :] == 1, e[None], 1 - e[None]), axis=-1)
        like = sum(pi[h[0]] * emit[0, h[0]]
                   * np.prod([a[h[t - 1], h[t]] * emit[t, h[t]] for t in range(1, len(rows))])
                   for h in itertools.product(range(2), repeat=len(rows)))
        total += np.log(like)
    ll = score_recordings(model, rec, labels).log_likelihood
    steps = int(rec.mask.sum())
    assert ll.steps == steps == N * T
    assert ll.total == pytest.approx(total, rel=1e-5)
    assert ll.per_step == pytest.approx(total / steps, rel=1e-5)


def test_as_dict_is_the_json_layout_of_hrcjax_score(data, models):
    rec, labels, leaves = data
    score = score_recordings(models["threshold"], rec, labels, leaves=leaves, task=TASK,
                             preferences=PREFS)
    assert isinstance(score, RecordingsScore)
    d = score.as_dict()
    assert list(d) == ["rule", "dt", "recordings", "labelled_recordings", "strict",
                       "strict_at_determined_steps", "tolerant", "lenient", "log_likelihood"]
    assert list(d["strict"]) == ["errors", "scored_steps", "errors_per_recording"]
    assert list(d["log_likelihood"]) == ["total", "per_step", "steps"]
    assert d["dt"] == models["threshold"].dt == 1


def test_score_refuses_what_it_cannot_score(data, models):
    rec, labels, leaves = data
    model = models["threshold"]
    unlabelled = fit_from_recordings(jax.random.key(0), rec, 2, num_iters=2).model
    with pytest.raises(ValueError, match="no labelled recordings"):
        score_recordings(unlabelled, rec, labels)
    with pytest.raises(ValueError, match="dt must be >= 0"):
        score_recordings(model, rec, labels, dt=-1)
    with pytest.raises(ValueError, match="need the task and the preference set"):
        score_recordings(model, rec, labels, leaves=leaves, task=TASK)
    other = labels.replace(behaviour_names=("x", "y", "w"))
    with pytest.raises(ValueError, match="the labels have behaviours"):
        score_recordings(model, rec, other)
    renamed = preferences_from_dict({"name": "q", "behaviours": ["x", "y", "w"],
                                     "labels": {"a": ["x"], "b": ["y"], "c": ["w"]}})
    with pytest.raises(ValueError, match="preferences 'q' have behaviours"):
        score_recordings(model, rec, labels, leaves=leaves, task=TASK, preferences=renamed)


def test_a_fit_too_large_for_memory_is_refused_before_it_starts(data, monkeypatch):
    rec = data[0]
    # K = 100000: the (K, K) transition matrix alone is 40 GB of float32
    with pytest.raises(SizeLimitError, match=r"num_states 100000: .* over the limit"):
        fit_from_recordings(jax.random.key(0), rec, 100_000)
    with pytest.raises(SizeLimitError, match=r"candidates \(largest\) 100000"):
        fit_from_recordings(jax.random.key(0), rec, "auto", candidates=(2, 100_000))
    monkeypatch.setenv("HRCJAX_MEMORY_LIMIT", "64")  # a limit the user set: 64 bytes
    with pytest.raises(SizeLimitError, match="num_states 2"):
        fit_from_recordings(jax.random.key(0), rec, 2)
