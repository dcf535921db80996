"""The traced stages of one Chapter 4 run (Secs 4.1-4.2), pure functions of a run key.

:func:`train_data` draws a task instance (leaf signatures), the unlabelled training
trajectories and the labelled subset; :func:`test_data` the test trajectories, the
tolerant-mode candidates and the random baseline (Sec 4.2); :func:`fit_task_model` trains the
task HMM by EM (Sec 4.1.3); :func:`score` fits the preference model (Eq 4.1) on the labelled
trajectories, predicts the test trajectories' behaviours (Eq 4.4) and counts errors for every
label count at once (:mod:`hrcjax.support.decisions`). :mod:`hrcjax.experiments.ch4.engine`
compiles them, vmapped over runs. :func:`calibrated_reference` is the exact-probability
(Bayes) level drawn beside the curves.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from hrcjax import hmm
from hrcjax.experiments.ch4.config import Ch4Config
from hrcjax.support import baseline, calibrated, decisions
from hrcjax.support.labelled import select_labelled
from hrcjax.support.preference_model import fit_preferences, label_mask, predict_behaviours
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.datasets import generate_dataset
from hrcjax.tasks.htm import Task
from hrcjax.tasks.observations import ObjectArrays, compile_objects, object_model
from hrcjax.tasks.preference_sets import PreferenceArrays, candidate_labels, compile_preferences

__all__ = ["NUM_RULES", "calibrated_reference", "fit_task_model", "labelled_indices",
           "pad_steps", "score", "stage_inputs", "test_data", "train_data", "with_lenient"]

NUM_RULES = 4  # rule arrays padded so preference sets share compilations


def train_data(
    key: jax.Array,
    prefs_train: PreferenceArrays,
    objs_train: ObjectArrays | None,
    *,
    cfg: Ch4Config,
    train_task: Task,
) -> dict[str, jax.Array]:
    """The training half of one run's data (compiled once per training shape for all K): the
    training trajectories and the labelled subset (the first L = max(label_counts) of a
    random order or the cover, nested across label counts).

    Returns ``train_obs`` (N, T+1, D), ``train_mask`` (N, T+1), ``lab_obs``, ``lab_labels``,
    ``lab_mask`` (L, T+1, ...).
    """
    k_sig, k_train, _, k_lab, _, _ = jax.random.split(key, 6)
    train = generate_dataset(k_train, k_sig, train_task, cfg.num_train, cfg.observation,
                             prefs_train, objs_train, cfg.num_features)
    idx = labelled_indices(k_lab, train.obs, train.mask, cfg)
    return {"train_obs": train.obs, "train_mask": train.mask, "lab_obs": train.obs[idx],
            "lab_labels": train.labels[idx], "lab_mask": train.mask[idx]}


def test_data(
    key: jax.Array,
    lab: dict[str, jax.Array],
    prefs_test: PreferenceArrays,
    objs_test: ObjectArrays | None,
    *,
    cfg: Ch4Config,
    test_task: Task,
) -> dict[str, jax.Array]:
    """The test half of one run's data: the test trajectories, tolerant-mode candidates and
    the random baseline (from the labelled subset ``lab``'s ``lab_labels`` and ``lab_mask``,
    empty unless ``cfg.baseline``).

    Returns ``test_obs``, ``test_mask`` (M, T'+1, ...), ``test_labels`` (M, T', B),
    [``allowed``, ``cands``], [``baseline`` ()].
    """
    k_sig, _, _, _, k_test, k_rand = jax.random.split(key, 6)
    test = generate_dataset(k_test, k_sig, test_task, cfg.num_test, cfg.observation, prefs_test,
                            objs_test, cfg.num_features)
    test_labels = test.labels[:, 1:]
    leaf_mask = test.mask[:, 1:]
    out = {"test_obs": test.obs, "test_mask": test.mask, "test_labels": test_labels}
    allowed = cands = None
    if cfg.mode == "tolerant":
        allowed = out["allowed"] = decisions.allowed_leaves(test_task, test.leaves, leaf_mask)
        cands = out["cands"] = candidate_labels(prefs_test, test.leaves, leaf_mask)
    if cfg.baseline:
        lab_mask = label_mask(lab["lab_mask"])[:, 1:]
        sizes = baseline.label_size_distribution(lab["lab_labels"][:, 1:], lab_mask,
                                                  lab["lab_labels"].shape[-1])
        chosen = baseline.random_choices(k_rand, sizes, leaf_mask.shape, test_labels.shape[-1])
        _, ok = decisions.align_predictions(test.labels, test.mask, cfg.dt, cfg.first_row)
        err, _ = decisions.step_errors(chosen, test_labels, ok, cfg.rule, cfg.mode, allowed,
                                       cands)
        out["baseline"] = err.sum(-1).mean()
    return out


def labelled_indices(key: jax.Array, obs: jax.Array, mask: jax.Array,
                      cfg: Ch4Config) -> jax.Array:
    """The labelled trajectories, nested across label counts: a random order, or the greedy
    cover for the first ``cover_upto`` followed by the rest of the random order."""
    n_lab = max(cfg.label_counts)
    perm = jax.random.permutation(key, cfg.num_train)
    if cfg.labelled == "random":
        return perm[:n_lab]
    m = min(cfg.cover_upto, n_lab)
    cover = select_labelled(key, obs, mask, m, "cover", cfg.cover_history)
    chosen = jnp.zeros(cfg.num_train, bool).at[cover].set(True)
    rest = perm[jnp.argsort(chosen[perm], stable=True)][: n_lab - m]  # unchosen, random order
    return jnp.concatenate([cover, rest])


def pad_steps(x: jax.Array, steps: int) -> jax.Array:
    """Pads axis 1 (steps) with zeros / False to ``steps``."""
    pad = [(0, 0)] * x.ndim
    pad[1] = (0, steps - x.shape[1])
    return jnp.pad(x, pad)


def fit_task_model(
    key: jax.Array,
    train_obs: jax.Array,
    train_mask: jax.Array,
    num_states: jax.Array,
    *,
    cfg: Ch4Config,
    padded_states: int,
) -> tuple[Any, jax.Array]:
    """EM on one run's unlabelled training trajectories (K real states in ``padded_states``):
    the user-independent task model, shared by every preference set and test task scored on
    it (:func:`training_key`). Returns the best restart's parameters and final objective."""
    k_fit = jax.random.split(key, 6)[2]
    fit = hmm.fit_em(k_fit, train_obs, train_mask, num_states,
                     num_iters=cfg.em_iters, tol=cfg.em_tol, tol_scale=cfg.em_tol_scale,
                     num_restarts=cfg.restarts,
                     padded_states=padded_states, init=cfg.init,
                     initial_pseudocount=cfg.em_pseudocounts[0],
                     transition_pseudocount=cfg.em_pseudocounts[1],
                     emission_pseudocount=cfg.em_pseudocounts[2])
    return fit.params, fit.final_objective[fit.best_restart]


def score(
    params: Any,
    log_likelihood: jax.Array,
    data: dict[str, jax.Array],
    num_states: jax.Array,
    *,
    cfg: Ch4Config,
) -> dict[str, jax.Array]:
    """One forward-backward pass of the task model over the test and the labelled trajectories,
    Eq 4.1 for every label count (vectorised, nested subsets as masks), Eq 4.4 and the errors.

    Returns ``errors`` (C,), [``errors_lenient`` (C,)] and ``log_likelihood`` ().
    """
    # Filtered test posteriors and smoothed labelled posteriors from one batched pass.
    m_test, n_lab = data["test_obs"].shape[0], data["lab_obs"].shape[0]
    steps = max(data["test_obs"].shape[1], data["lab_obs"].shape[1])
    obs = jnp.concatenate([pad_steps(data["test_obs"], steps),
                           pad_steps(data["lab_obs"], steps)])
    mask = jnp.concatenate([pad_steps(data["test_mask"], steps),
                            pad_steps(data["lab_mask"], steps)])
    post = hmm.posteriors(params, obs, mask, num_states=num_states)
    t_test, t_lab = data["test_obs"].shape[1], data["lab_obs"].shape[1]
    filtered = post.filtered[:m_test, :t_test]
    smoothed = post.smoothed[m_test:, :t_lab]
    lab_rows = label_mask(data["lab_mask"])
    counts = jnp.asarray(cfg.label_counts, jnp.int32)
    allowed, cands = data.get("allowed"), data.get("cands")

    lenient = with_lenient(cfg)

    def errors_for(count: jax.Array) -> dict[str, jax.Array]:
        used = lab_rows & (jnp.arange(n_lab) < count)[:, None]  # the first `count` labelled
        pref = fit_preferences(smoothed, data["lab_labels"], used, pseudocount=cfg.pseudocount)
        pred = predict_behaviours(filtered, params.transition, pref, cfg.dt)
        pred, ok = decisions.align_predictions(pred, data["test_mask"], cfg.dt, cfg.first_row)
        e = decisions.trajectory_errors(pred, data["test_labels"], ok, cfg.rule, cfg.mode,
                                        allowed, cands)
        out = {"errors": e.mean()}
        if lenient:
            out["errors_lenient"] = decisions.trajectory_errors(
                pred, data["test_labels"], ok, cfg.rule, "lenient", allowed, cands).mean()
        return out

    return {**jax.vmap(errors_for)(counts), "log_likelihood": log_likelihood}


def with_lenient(cfg: Ch4Config) -> bool:
    """Tolerant threshold experiments also report the lenient count (docs/reproduction.md)."""
    return cfg.rule == "threshold" and cfg.mode == "tolerant"


def calibrated_reference(cfg: Ch4Config) -> dict[str, float] | None:
    """Errors per trajectory of the exact (Bayes) next-step probabilities on ``cfg``'s test
    task under its rule and mode (:func:`hrcjax.support.calibrated.calibrated_errors`), with the
    lenient
    count where it applies; None when the task is too large to enumerate."""
    task = get_task(cfg.test_task)
    arrays = compile_preferences(get_preferences(cfg.preferences), task)
    try:
        first = cfg.first_row + cfg.dt
        out = {"mean": calibrated.calibrated_errors(task, arrays, cfg.rule, cfg.mode,
                                                    first)["mean"]}
        if with_lenient(cfg):
            out["lenient"] = calibrated.calibrated_errors(task, arrays, cfg.rule, "lenient",
                                                         first)["mean"]
    except ValueError:
        return None
    return out



def stage_inputs(cfg: Ch4Config) -> tuple[Any, ...]:
    """The stages' non-key inputs of ``cfg``: the compiled preference set of its training and
    test task (rule arrays padded to :data:`NUM_RULES`) and, for object features, their
    compiled object models (``(p_train, p_test, o_train, o_test)``; None for signatures)."""
    train_task, test_task = get_task(cfg.train_task), get_task(cfg.test_task)
    prefs = get_preferences(cfg.preferences)
    p_train = compile_preferences(prefs, train_task, NUM_RULES)
    p_test = compile_preferences(prefs, test_task, NUM_RULES)
    if cfg.observation == "objects":
        o_train = compile_objects(object_model(train_task), train_task, cfg.objects)
        o_test = compile_objects(object_model(test_task), test_task, cfg.objects)
    else:
        o_train = o_test = None
    return p_train, p_test, o_train, o_test
