"""Chapter 4 reproductions: error vs number of hidden states, transfer, random baseline.

Each figure is a named :class:`Ch4Config` (thesis sizes by default, see :data:`EXPERIMENTS`).
For one number of hidden states ``K`` a whole figure column -- every run and every number of
labelled trajectories -- is computed by four jitted calls vmapped over the runs
(:func:`sweep_states`; ``fit_runs="map"`` runs the fit stage's runs one after another, as fast
or faster on one device from 64 states on, :data:`FIT_RUNS`). Two data stages draw from each
run's key a fresh task instance (leaf signatures), a training set and the labelled subset, then
the test trajectories and the random baseline (they do not depend on ``K``); the fit stage
draws the HMM's random start and trains the task HMM by EM; the score stage fits the preference
model (Eq 4.1) on the labelled trajectories, predicts the test trajectories' behaviours one
step ahead (Eq 4.4) and counts errors for every label count at once
(:mod:`hrcjax.support.decisions`). Each stage is compiled once per setting it reads
(:data:`FIT_FIELDS` etc.) and input shape, so figures that differ elsewhere (tasks, preference
sets) share its compilations. ``K`` sets shapes, so :func:`sweep` loops over it in Python;
``K`` is padded with inert states to a few compiled sizes (:data:`STATE_BUCKETS`) and the
compiled functions are cached (and compiled in the background while earlier ``K`` run). The
runs axis can be sharded over devices (``devices=``, also of several processes), with identical
errors (the log-likelihood's float rounding can depend on the runs per device unless
``runs_per_device`` fixes it; a mapped fit stage's does not).

``hrcjax reproduce ch4 [--quick] [--runs N] [--seed S] [--out DIR]`` runs :func:`run_config`
with the :class:`Ch4RunConfig` that :mod:`hrcjax.experiments.runner` resolves (``--runs``: runs
of every figure; ``--seeds`` does not apply, every run has its own key).

Readings (docs/reproduction.md, Chapter 4). :data:`PROFILES` names two sets, applied by
:class:`Ch4RunConfig` (``profile``, default ``"thesis"``); the :class:`Ch4Config` field defaults
are the ``"previous"`` readings, so library calls with default arguments are unchanged:

- ``first_row``: Eq 4.3 conditions on ``y_1..t``, so the thesis's first prediction is for leaf 2;
  the thesis profile scores from leaf 2 (``first_row = 1``), the previous one also predicted
  leaf 1 from the all-zero row 0.
- ``init``: EM from a random start (previous) or the data-driven start of
  :func:`hrcjax.hmm.bernoulli.data_params` (thesis profile, Sec 4.2 only: it counts exact
  (observation, previous observation) pairs, which identify task states only for the
  noise-free object features, "without introducing noise").
- ``labelled``: labelled trajectories at random (previous) or, for the first ``cover_upto``
  (5), the label-free greedy cover of :func:`hrcjax.support.labelled.select_labelled`
  (thesis profile, Sec 4.2: "When training with three or five, we use a decided-upon set of
  trajectories. These are chosen to cover different trajectories from our HTM"; more than
  five are "pick[ed] at random"). Nested across label counts either way.
- ``objects``: object presence cumulative over the task (both profiles; Chapter 5's "after we
  have brought all the legs and the back, we know that the legs were executed first") or per
  sub-assembly (``"block"``, an option).

Protocol decisions (where the thesis is silent):

- Each run is tested on ``num_test`` fresh trajectories (thesis: 1) and reports their mean.
- EM runs a fixed budget of ``em_iters`` iterations (no tolerance stop, which under ``vmap``
  would not save time); ``restarts > 1`` keeps the best likelihood.
- The random baseline draws, per step, a behaviour count from the label-size distribution of
  the labelled trajectories and that many distinct behaviours uniformly (Sec 4.2); it is
  scored on the same steps as the model (``first_row``).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax import hmm
from hrcjax.compile_options import brief_program
from hrcjax.experiments import runner
from hrcjax.experiments.results import (
    log,
    new_figure,
    progress,
    save_figure,
    summarise,
    write_json,
    write_results,
)
from hrcjax.sharding import shard_runs
from hrcjax.support import baseline, calibrated, decisions
from hrcjax.support.labelled import select_labelled
from hrcjax.support.preference_model import fit_preferences, label_mask, predict_behaviours
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.datasets import generate_dataset
from hrcjax.tasks.htm import Task
from hrcjax.tasks.observations import ObjectArrays, compile_objects, object_model
from hrcjax.tasks.preference_sets import PreferenceArrays, candidate_labels, compile_preferences

__all__ = ["Ch4Config", "Ch4RunConfig", "EXPERIMENTS", "PROFILES", "DEFAULT_PROFILE",
           "STATE_BUCKETS", "FIT_RUNS", "TRAINING_FIELDS", "apply_profile",
           "default_config", "group_configs", "padded_size",
           "precompile_groups", "quick_config", "sweep", "sweep_group_states", "sweep_states",
           "run", "run_config", "training_key"]

_POW2 = tuple(2**i for i in range(1, 9))  # 2 .. 256
_NUM_RULES = 4  # rule arrays padded so preference sets share compilations


@dataclasses.dataclass(frozen=True)
class Ch4Config:
    """One Chapter 4 experiment (one curve family of a figure).

    Attributes:
        name: result-file name, e.g. ``"fig4_12"``.
        title: plot title.
        train_task, test_task: built-in task names (equal unless it is a transfer experiment).
        observation: ``"signature"`` or ``"objects"``.
        preferences: preference set name.
        num_train: unlabelled training trajectories for the HMM.
        label_counts: numbers of labelled trajectories (each <= num_train).
        states: numbers of hidden states K (one compiled sweep each).
        runs: independent runs per (K, label count).
        num_test: test trajectories per run.
        rule, mode: decision rule and error mode (:mod:`hrcjax.support.decisions`).
        em_iters, restarts: EM budget and random restarts.
        em_tol: EM stops early when the mean log-likelihood per step gains less than this
            (None: always ``em_iters`` iterations; under ``vmap`` a stop saves no time).
        em_pseudocounts: EM's Dirichlet / Beta pseudo-counts ``(initial, transition,
            emission)`` (:func:`hrcjax.hmm.fit_em`; 0: maximum likelihood).
        dt: anticipation (Eq 4.2-4.4).
        num_features: signature features n.
        pseudocount: preference-model pseudo-count (0: Eq 4.1 as printed).
        baseline: also compute the random baseline (Sec 4.2).
        init: EM start, ``"random"`` or ``"data"`` (:func:`hrcjax.hmm.bernoulli.data_params`).
        labelled: ``"random"`` or ``"cover"``: how the labelled trajectories are chosen
            (:func:`hrcjax.support.labelled.select_labelled`); with ``"cover"`` the first
            ``cover_upto`` are the greedy cover and any further ones random (Sec 4.2: "When
            training with three or five, we use a decided-upon set ... When training with more
            than five ... we pick these at random").
        cover_upto: how many labelled trajectories the cover chooses.
        cover_history: previous observations in the cover's contexts (1: pairs; >= T: whole
            observation prefixes, i.e. whole trajectories).
        first_row: earliest observation row a scored prediction is made from
            (:func:`hrcjax.support.decisions.align_predictions`): 0 scores leaf 1 from the
            all-zero row 0, 1 scores from leaf 2 (Eq 4.3 conditions on ``y_1..t``).
        objects: object-presence reading, ``"cumulative"`` or ``"block"``
            (:func:`hrcjax.tasks.observations.compile_objects`).
    """

    name: str
    title: str
    train_task: str
    test_task: str
    observation: str
    preferences: str
    num_train: int
    label_counts: tuple[int, ...]
    states: tuple[int, ...]
    runs: int = 10
    num_test: int = 1
    rule: str = "single"
    mode: str = "strict"
    em_iters: int = 50
    restarts: int = 1
    dt: int = 1
    num_features: int = 5
    pseudocount: float = 0.0
    baseline: bool = False
    init: str = "random"
    labelled: str = "random"
    cover_upto: int = 5
    cover_history: int = 1
    first_row: int = 0
    objects: str = "cumulative"
    em_tol: float | None = None
    em_pseudocounts: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def validate(self) -> None:
        if self.observation not in ("signature", "objects"):
            raise ValueError(f"{self.name}: unknown observation {self.observation!r}")
        if self.rule not in ("single", "threshold") or self.mode not in ("strict", "tolerant"):
            raise ValueError(f"{self.name}: bad rule/mode {self.rule!r}/{self.mode!r}")
        if min(self.label_counts) < 1 or max(self.label_counts) > self.num_train:
            raise ValueError(f"{self.name}: label counts must lie in 1..num_train")
        if min(self.states) < 1 or self.runs < 1 or self.num_test < 1 or self.dt < 1:
            raise ValueError(f"{self.name}: states, runs, num_test and dt must be >= 1")
        if self.init not in ("random", "data"):
            raise ValueError(f"{self.name}: init must be 'random' or 'data', got {self.init!r}")
        if self.labelled not in ("random", "cover") or self.cover_upto < 1:
            raise ValueError(f"{self.name}: labelled must be 'random' or 'cover' (cover_upto "
                             f">= 1), got {self.labelled!r}, {self.cover_upto!r}")
        if self.first_row not in (0, 1):
            raise ValueError(f"{self.name}: first_row must be 0 or 1, got {self.first_row!r}")
        if self.em_iters < 1 or self.restarts < 1:
            raise ValueError(f"{self.name}: em_iters and restarts must be >= 1")
        if self.em_tol is not None and not self.em_tol > 0:
            raise ValueError(f"{self.name}: em_tol must be > 0 or None, got {self.em_tol!r}")
        if len(self.em_pseudocounts) != 3 or min(self.em_pseudocounts) < 0:
            raise ValueError(f"{self.name}: em_pseudocounts must be three values >= 0, "
                             f"got {self.em_pseudocounts!r}")
        if self.objects not in ("cumulative", "block"):
            raise ValueError(f"{self.name}: objects must be 'cumulative' or 'block', "
                             f"got {self.objects!r}")


_SEC41 = dict(train_task="chair_simple", test_task="chair_simple", observation="signature",
              num_train=500, states=_POW2, rule="single", mode="strict")

EXPERIMENTS: dict[str, Ch4Config] = {
    "fig4_5": Ch4Config("fig4_5", "Fig 4.5: user 1, noisy signatures", preferences="user1",
                        label_counts=(3, 5, 10, 20), **_SEC41),
    "fig4_6": Ch4Config("fig4_6", "Fig 4.6: user 2, noisy signatures", preferences="user2",
                        label_counts=(3, 5, 10, 20), **_SEC41),
    "fig4_8_transfer": Ch4Config(
        "fig4_8_transfer", "Fig 4.8: trained on task 0, tested on task 1", preferences="user1",
        label_counts=(5,), **{**_SEC41, "test_task": "chair_simple_reversed"}),
    "fig4_8_self": Ch4Config(
        "fig4_8_self", "Fig 4.8 baseline: trained and tested on task 1", preferences="user1",
        label_counts=(5,), **{**_SEC41, "train_task": "chair_simple_reversed",
                              "test_task": "chair_simple_reversed"}),
    "fig4_9_transfer": Ch4Config(
        "fig4_9_transfer", "Fig 4.9: trained on task 0, tested on task 2", preferences="user1",
        label_counts=(5,), **{**_SEC41, "test_task": "chair_simple_parallel"}),
    "fig4_9_self": Ch4Config(
        "fig4_9_self", "Fig 4.9 baseline: trained and tested on task 2", preferences="user1",
        label_counts=(5,), **{**_SEC41, "train_task": "chair_simple_parallel",
                              "test_task": "chair_simple_parallel"}),
    "fig4_12": Ch4Config("fig4_12", "Fig 4.12: SB, object features", "chair", "chair",
                         "objects", "SB", num_train=350, label_counts=(3, 5, 10), states=_POW2,
                         rule="threshold", mode="tolerant", baseline=True),
    "fig4_13_sbprime": Ch4Config("fig4_13_sbprime", "Fig 4.13: SB', object features", "chair",
                                 "chair", "objects", "SB'", num_train=350, label_counts=(5,),
                                 states=(128,), rule="threshold", mode="tolerant"),
}
"""The thesis's Chapter 4 experiments at the thesis's sizes, with the field defaults (the
``"previous"`` readings); :meth:`Ch4RunConfig.figures` applies a :data:`PROFILES` entry."""

#: Named sets of readings (docs/reproduction.md, Chapter 4). ``"thesis"``: scoring from leaf 2
#: (Eq 4.3 conditions on y_1..t) everywhere; in Sec 4.2 (object features) also the data-driven
#: EM start and the covering labelled set ("chosen to cover different trajectories"); object
#: presence stays cumulative (Ch 5 relies on it). ``"previous"``: the readings before,
#: bit-identical to the earlier results.
PROFILES: dict[str, dict[str, dict[str, Any]]] = {
    "thesis": {"signature": {"first_row": 1},
               "objects": {"first_row": 1, "init": "data", "labelled": "cover",
                           "objects": "cumulative"}},
    "previous": {"signature": {}, "objects": {}},
}
DEFAULT_PROFILE = "thesis"


#: The fields a profile sets (the rest of a :class:`Ch4Config` is the experiment's design).
READING_FIELDS: tuple[str, ...] = ("first_row", "init", "labelled", "objects")


def apply_profile(cfg: Ch4Config, profile: str) -> Ch4Config:
    """``cfg`` with the readings of :data:`PROFILES` ``[profile]`` for its observation kind:
    every field of :data:`READING_FIELDS` is first reset to its :class:`Ch4Config` default
    (the previous reading), then the profile's values are set."""
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {sorted(PROFILES)}, got {profile!r}")
    defaults = {f.name: f.default for f in dataclasses.fields(Ch4Config)
                if f.name in READING_FIELDS}
    return dataclasses.replace(cfg, **{**defaults, **PROFILES[profile][cfg.observation]})

_FIGURES = {  # plot name -> (config, legend label) drawn in it; None: one curve per label count
    "fig4_5": (("fig4_5", None),),
    "fig4_6": (("fig4_6", None),),
    "fig4_8": (("fig4_8_transfer", "trained on task 0 (transfer)"),
               ("fig4_8_self", "trained on task 1 itself")),
    "fig4_9": (("fig4_9_transfer", "trained on task 0 (transfer)"),
               ("fig4_9_self", "trained on task 2 itself")),
    "fig4_12": (("fig4_12", None),),
}


def quick_config(cfg: Ch4Config) -> Ch4Config:
    """A small version for smoke runs: 3 runs, 60 training trajectories, 15 EM iterations,
    K in {4, 16} for the main figures and K = 16 for transfer and SB' (fewer compilations)."""
    many = cfg.name in ("fig4_5", "fig4_6", "fig4_12")
    states = tuple(k for k in cfg.states if k in (4, 16)) if many else (16,)
    labels = tuple(n for n in cfg.label_counts if n <= 5) or cfg.label_counts[:1]
    return dataclasses.replace(cfg, num_train=60, states=states, label_counts=labels, runs=3,
                               num_test=4, em_iters=15)


@dataclasses.dataclass(frozen=True)
class Ch4RunConfig:
    """Options of ``hrcjax reproduce ch4`` (every figure of :data:`EXPERIMENTS`).

    Attributes:
        runs: runs per (K, label count) of every figure (``--runs``; None: each figure's own,
            the thesis's 10, quick 3).
        devices: devices (or a mesh) to shard the runs over (Python API only; None:
            :func:`hrcjax.sharding.default_devices`, this process's devices when it has several,
            e.g. the CPU devices ``hrcjax reproduce`` makes with
            :func:`hrcjax.sharding.use_cpu_cores`).
        quick: the ``--quick`` sizes (:func:`quick_config`; set by the runner, not an option).
        profile: the readings, a key of :data:`PROFILES` (``"thesis"`` default, ``"previous"``).
        fresh: discard units that ``out_dir/.units`` holds from a run with other options
            (``--fresh``; otherwise such a cache is refused,
            :class:`hrcjax.experiments.units.StaleUnitsError`).
    """

    runs: int | None = None
    devices: Any = None
    quick: bool = False
    profile: str = DEFAULT_PROFILE
    fresh: bool = False

    def validate(self) -> None:
        """Refuses impossible values (:class:`hrcjax.experiments.runner.InvalidField`)."""
        runner.check(self.runs is None or self.runs >= 1, "runs", "must be >= 1")
        runner.check(self.profile in PROFILES, "profile", f"must be one of {sorted(PROFILES)}")
        for cfg in self.figures().values():
            cfg.validate()

    def figures(self) -> dict[str, Ch4Config]:
        """The figures' configurations, read from the package's sweep configs
        (:data:`hrcjax.experiments.sweep_config.CH4_CONFIGS`, the same code path as ``hrcjax
        sweep``), with these options applied, by name."""
        from hrcjax.experiments.sweep_config import CH4_CONFIGS, load_sweep, shipped

        out = {}
        for cfg in (c for n in CH4_CONFIGS for c in load_sweep(shipped(n)).ch4_configs()):
            name = cfg.name
            cfg = apply_profile(cfg, self.profile)
            if self.quick:
                cfg = quick_config(cfg)
            if self.runs is not None:
                cfg = dataclasses.replace(cfg, runs=self.runs)
            out[name] = cfg
        return out


def default_config(quick: bool = False) -> Ch4RunConfig:
    """Thesis sizes, or the :func:`quick_config` of every figure."""
    return Ch4RunConfig(quick=quick)


# --------------------------------------------------------------------------------------------
# One run, traced


#: Default padding of the number of hidden states: K is fitted inside the smallest of these
#: sizes that holds it (K <= 16 -> 16 states, 16 < K <= 64 -> 64), larger K unpadded. Padding
#: states are exactly inert (:func:`hrcjax.hmm.fit_em`'s ``padded_states``), so results equal
#: the unpadded model's up to float rounding, and the 8 K of a figure need 4 compilations
#: instead of 8 (each is about 2-3 s of XLA time on 2 CPU cores, more than running K <= 64
#: padded costs). Override per call with ``buckets=`` (``()``: no padding).
STATE_BUCKETS: tuple[int, ...] = (16, 64)


def padded_size(num_states: int, buckets: Sequence[int] | None = None) -> int:
    """The compiled number of states for ``num_states``: the smallest bucket >= it, or itself.

    Args:
        num_states: K >= 1.
        buckets: padding sizes (default :data:`STATE_BUCKETS`; empty: no padding).
    """
    k = int(num_states)
    fits = [b for b in (STATE_BUCKETS if buckets is None else buckets) if b >= k]
    return min(fits) if fits else k


def _train_data(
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
    idx = _labelled_indices(k_lab, train.obs, train.mask, cfg)
    return {"train_obs": train.obs, "train_mask": train.mask, "lab_obs": train.obs[idx],
            "lab_labels": train.labels[idx], "lab_mask": train.mask[idx]}


def _test_data(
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


def _labelled_indices(key: jax.Array, obs: jax.Array, mask: jax.Array,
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


def _pad_steps(x: jax.Array, steps: int) -> jax.Array:
    """Pads axis 1 (steps) with zeros / False to ``steps``."""
    pad = [(0, 0)] * x.ndim
    pad[1] = (0, steps - x.shape[1])
    return jnp.pad(x, pad)


def _fit_task_model(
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
                     num_iters=cfg.em_iters, tol=cfg.em_tol, num_restarts=cfg.restarts,
                     padded_states=padded_states, init=cfg.init,
                     initial_pseudocount=cfg.em_pseudocounts[0],
                     transition_pseudocount=cfg.em_pseudocounts[1],
                     emission_pseudocount=cfg.em_pseudocounts[2])
    return fit.params, fit.final_objective[fit.best_restart]


def _score(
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
    obs = jnp.concatenate([_pad_steps(data["test_obs"], steps),
                           _pad_steps(data["lab_obs"], steps)])
    mask = jnp.concatenate([_pad_steps(data["test_mask"], steps),
                            _pad_steps(data["lab_mask"], steps)])
    post = hmm.posteriors(params, obs, mask, num_states=num_states)
    t_test, t_lab = data["test_obs"].shape[1], data["lab_obs"].shape[1]
    filtered = post.filtered[:m_test, :t_test]
    smoothed = post.smoothed[m_test:, :t_lab]
    lab_rows = label_mask(data["lab_mask"])
    counts = jnp.asarray(cfg.label_counts, jnp.int32)
    allowed, cands = data.get("allowed"), data.get("cands")

    lenient = _with_lenient(cfg)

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


def _with_lenient(cfg: Ch4Config) -> bool:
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
        if _with_lenient(cfg):
            out["lenient"] = calibrated.calibrated_errors(task, arrays, cfg.rule, "lenient",
                                                         first)["mean"]
    except ValueError:
        return None
    return out


#: The :class:`Ch4Config` fields each stage reads: the training data (:func:`_train_data`),
#: the test data (:func:`_test_data`), the fit (:func:`_fit_task_model`) and the score
#: (:func:`_score`). Everything else reaches a stage only through its input arrays (the
#: preference set, the object model, the data of the stage before), whose shapes each jitted
#: stage is compiled for: configurations equal in a stage's fields share its compilations
#: (e.g. every Sec 4.1 figure one EM program, whatever its training task).
TRAIN_DATA_FIELDS: tuple[str, ...] = ("train_task", "observation", "num_train",
                                      "num_features", "label_counts", "labelled", "cover_upto",
                                      "cover_history")
TEST_DATA_FIELDS: tuple[str, ...] = ("test_task", "observation", "num_test", "num_features",
                                     "rule", "mode", "dt", "first_row", "baseline")
FIT_FIELDS: tuple[str, ...] = ("em_iters", "em_tol", "restarts", "init", "em_pseudocounts")
SCORE_FIELDS: tuple[str, ...] = ("label_counts", "rule", "mode", "dt", "pseudocount",
                                 "first_row")


def _stage_cfg(cfg: Ch4Config, fields: Sequence[str]) -> Ch4Config:
    """``cfg`` with every field but ``fields`` blanked (the key of a stage's compilations)."""
    blank = dict(name="", title="", train_task="", test_task="", observation="",
                 preferences="", num_train=0, label_counts=(), states=())
    return Ch4Config(**{**blank, **{f: getattr(cfg, f) for f in fields}})


# XLA backend (LLVM) optimisation levels, measured on 2 CPU cores (docs/benchmarks.md): the
# data stages (sampling, a few ms to run) compile in 1.6 s at level 0 instead of 6 s, and
# faster again with the elemental emitters (hrcjax.compile_options), with bit-identical
# output; the model stages (matrix products in library calls) compile about 20%
# faster at level 1 than at the default with the same run time and results. The score stage
# also takes the elemental emitters (same bits, about 1 s less per program); the fit stage
# does not: its log-likelihoods would change in the last bit.
_DATA_COMPILER_OPTIONS = brief_program(level=0)
_FIT_COMPILER_OPTIONS = {"xla_backend_optimization_level": 1}
_SCORE_COMPILER_OPTIONS = brief_program(level=1)


@functools.lru_cache(maxsize=64)
def _compiled_train_data(cfg: Ch4Config):
    """``(keys (R,), prefs, objects) -> training data``, for a :func:`_data_cfgs` key."""
    fn = functools.partial(_train_data, cfg=cfg, train_task=get_task(cfg.train_task))
    return jax.jit(jax.vmap(fn, in_axes=(0, None, None)), compiler_options=_DATA_COMPILER_OPTIONS)


@functools.lru_cache(maxsize=64)
def _compiled_test_data(cfg: Ch4Config):
    """``(keys (R,), labelled subset, prefs, objects) -> test data``."""
    fn = functools.partial(_test_data, cfg=cfg, test_task=get_task(cfg.test_task))
    return jax.jit(jax.vmap(fn, in_axes=(0, 0, None, None)),
                   compiler_options=_DATA_COMPILER_OPTIONS)


def _data_cfgs(cfg: Ch4Config) -> tuple[Ch4Config, Ch4Config]:
    """The keys of ``cfg``'s two data-stage compilations (:data:`TRAIN_DATA_FIELDS`, with
    the label counts reduced to their maximum, and :data:`TEST_DATA_FIELDS`)."""
    train = dataclasses.replace(_stage_cfg(cfg, TRAIN_DATA_FIELDS),
                                label_counts=(max(cfg.label_counts),))
    return train, _stage_cfg(cfg, TEST_DATA_FIELDS)


def _lab_inputs(cfg: Ch4Config, train: dict[str, Any]) -> dict[str, Any]:
    """What the test data stage reads of the training data: the labelled labels and masks
    for the random baseline, nothing otherwise."""
    return {k: train[k] for k in ("lab_labels", "lab_mask")} if cfg.baseline else {}


def _data(cfg: Ch4Config, keys: Any, run: Any = None) -> dict[str, Any]:
    """Every run's data of ``cfg`` (both data stages; ``run(fn, batched)`` calls a stage,
    e.g. sharded; default: a plain call)."""
    run = run or (lambda fn, batched: fn(batched))
    p_train, p_test, o_train, o_test = _arrays(cfg)
    train_cfg, test_cfg = _data_cfgs(cfg)
    train_fn, test_fn = _compiled_train_data(train_cfg), _compiled_test_data(test_cfg)
    train = run(lambda ks: train_fn(ks, p_train, o_train), keys)
    test = run(lambda b: test_fn(*b, p_test, o_test), (keys, _lab_inputs(cfg, train)))
    return {**train, **test}


#: How the fit stage goes over the runs (``fit_runs`` of :func:`sweep` and
#: :func:`sweep_states`): ``"vmap"`` (default) as one batch, ``"map"`` one after another
#: (``lax.map``). Batched, every array of the EM loop has a runs axis ((R, N, T, K)
#: posteriors: 20 MB per array for 10 Fig 4.12 runs at K = 128, 200 MB for 100), streamed
#: through memory at every step; one run at a time stays in cache. Fit stage on 2 CPU cores,
#: vmap time / map time (``benchmarks/bench_ch4.py --fit-runs``, docs/benchmarks.md issue 16
#: section 9): on one device 1.44-1.59 at K = 64-128 with 100 Fig 4.12 runs and 0.96-1.42 at
#: K = 64-256 with 10 runs (at K = 16 0.83-1.32); sharded over the two CPU devices that
#: ``hrcjax reproduce`` makes, 0.65-0.94 at K = 64-256 (the two devices' unbatched products
#: slow each other down). ``"vmap"`` stays the default: it is the faster one where the
#: reproductions run, and the two modes differ in float rounding, which a 256-state EM can
#: carry into an error count, so switching would move the reproductions' results.
FIT_RUNS: tuple[str, ...] = ("vmap", "map")


def _check_fit_runs(fit_runs: str) -> bool:
    """Whether ``fit_runs`` (a :data:`FIT_RUNS` name) maps the runs; ValueError otherwise."""
    if fit_runs not in FIT_RUNS:
        raise ValueError(f"fit_runs must be one of {FIT_RUNS}, got {fit_runs!r}")
    return fit_runs == "map"


@functools.lru_cache(maxsize=64)
def _compiled_fit(fit_cfg: Ch4Config, padded_states: int, mapped: bool):
    """``(keys (R,), train_obs, train_mask, K) -> (params, log_likelihood (R,))``; the runs
    vmapped, or mapped one after another (``mapped``, :data:`FIT_RUNS`; no default, so that
    every caller hits the same cache entry)."""
    fn = functools.partial(_fit_task_model, cfg=fit_cfg, padded_states=padded_states)
    if mapped:
        def over_runs(keys, obs, mask, k):
            return jax.lax.map(lambda run: fn(*run, k), (keys, obs, mask))
    else:
        over_runs = jax.vmap(fn, in_axes=(0, 0, 0, None))
    return jax.jit(over_runs, compiler_options=_FIT_COMPILER_OPTIONS)


@functools.lru_cache(maxsize=64)
def _compiled_score(score_cfg: Ch4Config):
    """``(params, log_likelihood (R,), scored data, K) -> scores`` (:func:`_scored`)."""
    fn = functools.partial(_score, cfg=score_cfg)
    return jax.jit(jax.vmap(fn, in_axes=(0, 0, 0, None)),
                   compiler_options=_SCORE_COMPILER_OPTIONS)


def _scored(data: dict[str, Any]) -> dict[str, Any]:
    """The data-stage outputs the score stage reads (not the training trajectories nor the
    baseline, whose shapes would otherwise key its compilations)."""
    return {k: v for k, v in data.items() if k not in ("train_obs", "train_mask", "baseline")}


#: The :class:`Ch4Config` fields that define the user-independent task model of a run (Sec 4.1:
#: the HMM is trained on unlabelled trajectories; only Eq 4.1 uses a user's labels):
#: configurations equal in these (and in the master seed) share one trained HMM per (K, run).
TRAINING_FIELDS: tuple[str, ...] = ("train_task", "observation", "objects", "num_features",
                                    "num_train", "runs", "em_iters", "em_tol", "restarts",
                                    "init", "em_pseudocounts")


def training_key(cfg: Ch4Config) -> tuple[Any, ...]:
    """The values of :data:`TRAINING_FIELDS`: equal keys, one shared task model."""
    return tuple(getattr(cfg, f) for f in TRAINING_FIELDS)


def group_configs(cfgs: Sequence[Ch4Config]) -> list[tuple[Ch4Config, ...]]:
    """``cfgs`` grouped by :func:`training_key`, groups and members in first-seen order."""
    groups: dict[tuple[Any, ...], list[Ch4Config]] = {}
    for c in cfgs:
        groups.setdefault(training_key(c), []).append(c)
    return [tuple(g) for g in groups.values()]


def _arrays(cfg: Ch4Config) -> tuple[Any, ...]:
    train_task, test_task = get_task(cfg.train_task), get_task(cfg.test_task)
    prefs = get_preferences(cfg.preferences)
    p_train = compile_preferences(prefs, train_task, _NUM_RULES)
    p_test = compile_preferences(prefs, test_task, _NUM_RULES)
    if cfg.observation == "objects":
        o_train = compile_objects(object_model(train_task), train_task, cfg.objects)
        o_test = compile_objects(object_model(test_task), test_task, cfg.objects)
    else:
        o_train = o_test = None
    return p_train, p_test, o_train, o_test


def sweep_states(
    cfg: Ch4Config,
    num_states: int,
    keys: jax.Array,
    devices: Sequence[jax.Device] | jax.sharding.Mesh | None = None,
    *,
    buckets: Sequence[int] | None = None,
    runs_per_device: int | None = None,
    fit_runs: str = "vmap",
) -> dict[str, np.ndarray]:
    """Every run and label count for one number of hidden states: four jitted, vmapped calls.

    The two data stages (compiled once per data setting and shape) draw each run's training
    and test data; the fit stage (compiled once per EM setting, padded number of states,
    :func:`padded_size`, and training data shape) trains the HMMs; the score stage (once per
    scoring setting and data shape) scores them.

    Args:
        cfg: the experiment.
        num_states: K (a traced argument of the compiled stages; its padded size is static).
        keys: ``(R,)`` one PRNG key per run.
        devices: device list or mesh to shard the runs over (default: one device).
        buckets: state padding sizes (default :data:`STATE_BUCKETS`; ``()``: no padding).
        runs_per_device: with ``devices``, runs per device per call
            (:func:`hrcjax.sharding.shard_runs`: fixed, the float rounding of
            ``log_likelihood`` does not depend on the number of devices or processes; the
            errors never do).
        fit_runs: how the fit stage goes over the runs, ``"vmap"`` (default) or ``"map"``
            (:data:`FIT_RUNS`: ``"map"`` is as fast or faster on one device from K = 64 on, slower
            sharded over the CPU devices of one host; its float rounding differs from
            ``"vmap"``'s, and a mapped run's fit does not depend on the runs beside it).

    Returns:
        ``errors`` ``(R, len(label_counts))`` mean errors per test trajectory (for tolerant
        threshold experiments also ``errors_lenient``, the lenient count of
        :mod:`hrcjax.support.decisions`), ``log_likelihood`` ``(R,)`` final EM objective, and
        ``baseline`` ``(R,)`` if asked for.
    """
    return sweep_group_states([cfg], num_states, keys, devices, buckets=buckets,
                              runs_per_device=runs_per_device, fit_runs=fit_runs)[0]


def sweep_group_states(
    cfgs: Sequence[Ch4Config],
    num_states: int,
    keys: jax.Array,
    devices: Sequence[jax.Device] | jax.sharding.Mesh | None = None,
    *,
    buckets: Sequence[int] | None = None,
    runs_per_device: int | None = None,
    fit_runs: str = "vmap",
) -> list[dict[str, np.ndarray]]:
    """:func:`sweep_states` for configurations that share one task model: each run's HMM is
    trained once (on the first member's training trajectories, which every member's data
    stage draws identically from the same run key) and every member (preference set, test
    task, label counts, rule, ...) is scored on it (one data-stage and one score-stage call
    per member, one fit-stage call).

    Args:
        cfgs: configurations with equal :func:`training_key` (else ValueError).
        num_states, keys, devices, buckets, runs_per_device, fit_runs: as
            :func:`sweep_states`.

    Returns:
        One :func:`sweep_states` result per member, in order; for the same keys the errors
        equal those of training each member separately.
    """
    cfgs = tuple(cfgs)
    mapped = _check_fit_runs(fit_runs)
    if not cfgs:
        raise ValueError("sweep_group_states needs at least one configuration")
    for c in cfgs:
        c.validate()
        if training_key(c) != training_key(cfgs[0]):
            diff = [f for f in TRAINING_FIELDS if getattr(c, f) != getattr(cfgs[0], f)]
            raise ValueError(f"{c.name}: cannot share {cfgs[0].name}'s task model, it differs "
                             f"in {', '.join(diff)}")
    k = int(num_states)
    k_arr = jnp.asarray(k, jnp.int32)

    def run(fn: Any, batched: Any) -> Any:
        if devices is None:
            return fn(batched)
        return shard_runs(fn, batched, devices=devices, runs_per_device=runs_per_device)

    datas = [_data(c, keys, run) for c in cfgs]
    fit_fn = _compiled_fit(_stage_cfg(cfgs[0], FIT_FIELDS), padded_size(k, buckets), mapped)
    params, log_lik = run(lambda b: fit_fn(*b, k_arr),
                          (keys, datas[0]["train_obs"], datas[0]["train_mask"]))
    results = []
    for c, data in zip(cfgs, datas, strict=True):
        score_fn = _compiled_score(_stage_cfg(c, SCORE_FIELDS))
        out = run(lambda b, f=score_fn: f(*b, k_arr), (params, log_lik, _scored(data)))
        if "baseline" in data:
            out = {**out, "baseline": data["baseline"]}
        results.append({name: np.asarray(v) for name, v in out.items()})
    return results


def _signature(tree: Any) -> tuple[Any, ...]:
    """A hashable record of a pytree's structure, shapes and dtypes."""
    leaves, treedef = jax.tree.flatten(tree)
    return treedef, tuple((tuple(x.shape), str(x.dtype)) for x in leaves)


def precompile_groups(
    pool: ThreadPoolExecutor,
    plan: Sequence[tuple[Sequence[Ch4Config], int]],
    batch: int,
    buckets: Sequence[int] | None = None,
    fit_runs: str = "vmap",
) -> dict[tuple[Any, ...], list[Future]]:
    """Traces the compiled stages of :func:`sweep_group_states` for every ``(members, K)`` of
    ``plan`` at ``batch`` runs and submits their XLA compilations to ``pool`` (they run while
    earlier units execute; XLA compiles without the GIL, and the later calls find the
    executables in JAX's in-memory cache). Returns ``{(member names, K): futures to wait
    for}``; stages (with their input shapes) already submitted are skipped."""
    keys = jax.ShapeDtypeStruct((batch,), jax.random.key(0).dtype)
    k_shape = jax.ShapeDtypeStruct((), jnp.int32)

    def submit(tag: tuple[Any, ...], fn: Any, *args: Any) -> tuple[Future | None, Any]:
        tag = (*tag, batch, _signature(args))
        fut = None
        if tag not in _SUBMITTED:
            fut = pool.submit(fn.trace(*args).lower().compile)
            _SUBMITTED.add(tag)
        return fut, jax.eval_shape(fn, *args)

    mapped = _check_fit_runs(fit_runs)
    ready: dict[tuple[Any, ...], list[Future]] = {}
    for members, k in plan:
        members = tuple(members)
        futs, datas = [], []
        for c in members:
            p_train, p_test, o_train, o_test = _arrays(c)
            train_cfg, test_cfg = _data_cfgs(c)
            fut, train = submit(("train", train_cfg), _compiled_train_data(train_cfg), keys,
                                p_train, o_train)
            fut2, test = submit(("test", test_cfg), _compiled_test_data(test_cfg), keys,
                                _lab_inputs(c, train), p_test, o_test)
            futs += [fut, fut2]
            datas.append({**train, **test})
        fit_cfg, kp = _stage_cfg(members[0], FIT_FIELDS), padded_size(k, buckets)
        fut, (params, log_lik) = submit(("fit", fit_cfg, kp, mapped),
                                        _compiled_fit(fit_cfg, kp, mapped), keys,
                                        datas[0]["train_obs"], datas[0]["train_mask"], k_shape)
        futs.append(fut)
        for c, data in zip(members, datas, strict=True):
            score_cfg = _stage_cfg(c, SCORE_FIELDS)
            futs.append(submit(("score", score_cfg), _compiled_score(score_cfg), params,
                               log_lik, _scored(data), k_shape)[0])
        ready[(tuple(c.name for c in members), k)] = [f for f in futs if f is not None]
    return ready


def sweep(
    cfg: Ch4Config,
    seed: int = 0,
    devices: Sequence[jax.Device] | jax.sharding.Mesh | None = None,
    show_progress: bool = True,
    *,
    buckets: Sequence[int] | None = None,
    precompile: bool = True,
    fit_runs: str = "vmap",
) -> dict[str, Any]:
    """The whole experiment: every K of ``cfg.states``, ``cfg.runs`` runs each.

    Runs use keys ``split(fold_in(key(seed), K), runs)``, so a K's results do not depend on
    which other K are swept (nor, beyond float rounding, on the state padding ``buckets``, see
    :func:`sweep_states`). With ``precompile`` (and no ``devices``), every compiled shape is
    traced up front and compiled on two background threads while the earlier K run.
    ``fit_runs``: as :func:`sweep_states` (``"map"``: as fast or faster on one device from
    K = 64 on).

    Returns:
        ``{"errors": (S, R, C), "log_likelihood": (S, R), ["baseline": (S, R)], "seconds": (S,)}``
        for ``S`` states, ``R`` runs, ``C`` label counts.
    """
    cfg.validate()
    _check_fit_runs(fit_runs)
    master = jax.random.key(seed)
    results: dict[str, list] = {}
    items = progress(cfg.states, cfg.name) if show_progress else cfg.states
    pool = ThreadPoolExecutor(max_workers=2) if precompile and devices is None else None
    try:
        ready = (precompile_groups(pool, [((cfg,), k) for k in cfg.states], cfg.runs, buckets,
                                   fit_runs) if pool is not None else {})
        for k in items:
            keys = jax.random.split(jax.random.fold_in(master, k), cfg.runs)
            t0 = time.perf_counter()
            for fut in ready.pop(((cfg.name,), k), ()):
                fut.result()  # wait for (and re-raise errors of) its background compilation
            out = sweep_states(cfg, k, keys, devices, buckets=buckets, fit_runs=fit_runs)
            results.setdefault("seconds", []).append(time.perf_counter() - t0)
            for name, v in out.items():
                results.setdefault(name, []).append(v)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return {k: np.asarray(v) for k, v in results.items()}


_SUBMITTED: set[tuple[Any, ...]] = set()  # shapes already compiled in background


# --------------------------------------------------------------------------------------------
# Files, plots, CLI


def _rows(cfg: Ch4Config, res: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for i, k in enumerate(cfg.states):
        for j, n in enumerate(cfg.label_counts):
            rows.append({"curve": f"{n} labelled", "states": k, "labels": n,
                         "values": res["errors"][i, :, j]})
            if "errors_lenient" in res:
                rows.append({"curve": f"{n} labelled, lenient count", "states": k, "labels": n,
                             "values": res["errors_lenient"][i, :, j]})
        if "baseline" in res:
            rows.append({"curve": "random baseline", "states": k, "labels": 0,
                         "values": res["baseline"][i]})
    return rows


def _plot(path: Path, title: str, curves: list[tuple[str, list[int], np.ndarray, np.ndarray]],
          ylabel: str) -> None:
    fig, ax = new_figure((6.4, 4.2))
    all_states = sorted({k for _, ks, _, _ in curves for k in ks})
    pos = {k: i for i, k in enumerate(all_states)}  # equidistant, as in the thesis
    for label, ks, mean, sd in curves:
        if label.startswith("calibrated"):  # a reference level, not a measured curve
            ax.plot([pos[k] for k in ks], mean, ls="--", color="0.4", label=label)
            continue
        ax.errorbar([pos[k] for k in ks], mean, yerr=sd, marker="o", capsize=3, label=label)
    ax.set_xticks(range(len(all_states)), [str(k) for k in all_states])
    ax.set_xlabel("number of hidden states")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    save_figure(fig, path, dpi=120)


def _bar_plot(path: Path, bars: list[tuple[str, float, float]]) -> None:
    fig, ax = new_figure((6.4, 4.2))
    names = [b[0] for b in bars]
    ax.bar(range(len(bars)), [b[1] for b in bars], yerr=[b[2] for b in bars], capsize=4,
           color=["C0", "C1", "C2", "C7"][: len(bars)])
    ax.set_xticks(range(len(bars)), names, fontsize=8)
    ax.set_ylabel("errors per trajectory")
    ax.set_title("Fig 4.13: SB, SB', human (thesis) and random baseline")
    ax.grid(alpha=0.3, axis="y")
    save_figure(fig, path, dpi=120)


def run(out_dir: Path, quick: bool = False, seed: int = 0, **options: Any) -> dict[str, Any]:
    """``hrcjax reproduce ch4``: every Chapter 4 figure, result files and plots in ``out_dir``.

    Args:
        out_dir: output folder. quick: small sizes (CI smoke run). seed: master seed.
        options: :class:`Ch4RunConfig` fields (``runs``, ``devices``), validated before any
            work (:func:`hrcjax.experiments.runner.resolve`).

    Returns:
        A summary ``{config name: {"states": [...], "mean": [[...]]}}``.
    """
    return runner.run("ch4", out_dir, quick, seed, **options)


def run_config(out_dir: Path, run_cfg: Ch4RunConfig, seed: int = 0) -> dict[str, Any]:
    """The work of :func:`run` for a resolved, validated ``run_cfg``."""
    from hrcjax import __version__
    from hrcjax.experiments import sweep as sweeps
    from hrcjax.experiments.units import UnitStore

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = run_cfg.figures()
    digest = sweeps.config_digest({"ch4": [dataclasses.asdict(c) for c in figures.values()],
                                   "seed": seed, "hrcjax": __version__})
    store = UnitStore(out_dir, digest, fresh=run_cfg.fresh,
                      meta={"reproduce": "ch4", "profile": run_cfg.profile, "seed": seed})
    t0 = time.perf_counter()
    from hrcjax.sharding import default_devices

    devices = run_cfg.devices if run_cfg.devices is not None else default_devices()
    # The calibrated references (host-side enumeration, a few s) are computed beside the
    # sweeps, which mostly wait for XLA compilations.
    with ThreadPoolExecutor(max_workers=1) as pool:
        refs = pool.submit(lambda: {n: calibrated_reference(c) for n, c in figures.items()})
        swept = sweeps.run_supportive_configs(list(figures.values()), seed, store,
                                              devices=devices)
        refs = refs.result()
    summary: dict[str, Any] = {}
    results: dict[str, tuple[Ch4Config, dict[str, Any]]] = {}
    for name, cfg in figures.items():
        res = swept[name]
        ref = refs[name]
        write_results(out_dir, name, _rows(cfg, res),
                      {**dataclasses.asdict(cfg), "calibrated_reference": ref}, seed,
                      created=False)  # a resumed run writes byte-identical files
        results[name] = (cfg, {**res, "calibrated": ref})
        mean = res["errors"].mean(axis=1)
        summary[name] = {"states": list(cfg.states), "label_counts": list(cfg.label_counts),
                         "mean": mean.tolist(), "calibrated_reference": ref}
        best = np.unravel_index(np.argmin(mean), mean.shape)
        log("ch4", f"{name}: best mean {mean[best]:.2f} errors at K={cfg.states[best[0]]}, "
            f"{cfg.label_counts[best[1]]} labelled")
    log("ch4", f"all figures in {time.perf_counter() - t0:.1f} s (units already in "
        f"{store.root} are not recomputed)")
    ylabel = {"single": "errors per trajectory", "threshold": "errors per trajectory (FP + FN)"}
    for fig, members in _FIGURES.items():
        curves = []
        for name, legend in members:
            cfg, res = results[name]
            for j, n in enumerate(cfg.label_counts):
                e = res["errors"][:, :, j]
                label = legend or f"{n} labelled"
                curves.append((label, list(cfg.states), e.mean(1), e.std(1)))
            if "baseline" in res:
                curves.append(("random baseline", list(cfg.states), res["baseline"].mean(1),
                               res["baseline"].std(1)))
        cfg0, res0 = results[members[0][0]]
        if res0["calibrated"] is not None:
            flat = np.full(len(cfg0.states), res0["calibrated"]["mean"])
            curves.append(("calibrated predictor (exact probabilities)", list(cfg0.states), flat,
                           np.zeros_like(flat)))
        first = cfg0
        _plot(out_dir / f"{fig}.png", first.title, curves, ylabel[first.rule])
    # Fig 4.13: SB and SB' at the chosen model (K = 128, 5 labels), human level, random.
    cfg12, res12 = results["fig4_12"]
    cfg13, res13 = results["fig4_13_sbprime"]
    k_idx = cfg12.states.index(128) if 128 in cfg12.states else len(cfg12.states) - 1
    l_idx = cfg12.label_counts.index(5) if 5 in cfg12.label_counts else 0
    sb = summarise(res12["errors"][k_idx, :, l_idx])
    sbp = summarise(res13["errors"][-1, :, 0])
    rnd = summarise(res12["baseline"][k_idx])
    bars = [(f"SB (K={cfg12.states[k_idx]})", sb["mean"], sb["sd"]),
            (f"SB' (K={cfg13.states[-1]})", sbp["mean"], sbp["sd"]),
            ("human (thesis)", 0.97, 1.12), ("random baseline", rnd["mean"], rnd["sd"])]
    _bar_plot(out_dir / "fig4_13.png", bars)
    write_json(out_dir / "fig4_13.json",
               {"bars": [{"name": b[0], "mean": b[1], "sd": b[2]} for b in bars],
                "note": "human level is the thesis's measured value (user study), not simulated"})
    return summary
