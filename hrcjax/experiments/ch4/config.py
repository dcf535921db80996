"""Chapter 4's experiments as data: the config type, the registry of figures, the readings.

Each figure of Sec 4.1-4.2 is a named :class:`Ch4Config` (:data:`EXPERIMENTS`, thesis sizes).
:data:`PROFILES` names three sets of readings as config values, applied by
:func:`apply_profile`; the registry holds the default ``"thesis"`` one:

- EM (``init``, ``em_iters``, ``em_tol``, ``em_tol_scale``, ``em_pseudocounts``): the thesis
  profile takes the library the thesis names, "implemented on top of the Python hmm_learn
  library" (Sec 4.1.3), at its defaults of tags 0.2.0 / 0.2.1: hmmlearn's start
  (:func:`hrcjax.hmm.bernoulli.hmmlearn_params`), 10 iterations, a stop at a gain of the total
  log-likelihood below 1e-2, no pseudo-counts. ``"data-start"`` and ``"previous"``: 50 updates,
  no stop, from a random start or (``"data-start"``, Sec 4.2 only) the data-driven start of
  :func:`hrcjax.hmm.bernoulli.data_params`, which counts exact (observation, previous
  observation) pairs of the noise-free object features.
- ``first_row``: Eq 4.3 conditions on ``y_1..t``, so the thesis's first prediction is for leaf 2;
  the thesis and data-start profiles score from leaf 2 (``first_row = 1``, the field default),
  the previous one also predicted leaf 1 from the all-zero row 0.
- ``labelled``: labelled trajectories at random (previous) or, for the first ``cover_upto``
  (5), the label-free greedy cover of :func:`hrcjax.support.labelled.select_labelled`
  (thesis and data-start profiles, Sec 4.2: "When training with three or five, we use a
  decided-upon set of trajectories. These are chosen to cover different trajectories from our
  HTM"; more than five are "pick[ed] at random"). Nested across label counts either way.
- ``objects``: object presence cumulative over the task (every profile; Chapter 5's "after we
  have brought all the legs and the back, we know that the legs were executed first") or per
  sub-assembly (``"block"``, an option).

Protocol decisions (where the thesis is silent):

- Each run is tested on ``num_test`` fresh trajectories (thesis: 1) and reports their mean.
- EM runs at most ``em_iters`` iterations; under ``vmap`` a tolerance stop saves no time (the
  thesis profile's 1e-2 on the total log-likelihood of 350 trajectories did not stop Fig 4.12's
  fits before the tenth); ``restarts > 1`` keeps the best likelihood.
- The random baseline draws, per step, a behaviour count from the label-size distribution of
  the labelled trajectories and that many distinct behaviours uniformly (Sec 4.2); it is
  scored on the same steps as the model (``first_row``).

The stage field tuples (:data:`TRAIN_DATA_FIELDS` etc.) say which fields each compiled stage of
:mod:`hrcjax.experiments.ch4.engine` reads; :data:`TRAINING_FIELDS` which define a shared task
model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from hrcjax.experiments.configuration import check

__all__ = ["Ch4Config", "Ch4RunConfig", "DEFAULT_PROFILE", "EXPERIMENTS", "FIGURES",
           "FIT_FIELDS", "PROFILES", "READING_FIELDS", "SCORE_FIELDS", "TEST_DATA_FIELDS",
           "TRAINING_FIELDS", "TRAIN_DATA_FIELDS", "apply_profile", "default_config",
           "group_configs", "quick_config", "stage_config", "training_key"]

_POW2 = tuple(2**i for i in range(1, 9))  # 2 .. 256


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
        em_tol: EM stops early when the log-likelihood gains less than this, per valid step
            or in total (``em_tol_scale``) (None: always ``em_iters`` iterations).
        em_tol_scale: ``"step"`` (``em_tol`` per valid training step) or ``"total"`` (on the
            total log-likelihood summed over the training trajectories, hmmlearn's ``tol``;
            :func:`hrcjax.hmm.fit_em`'s ``tol_scale``).
        em_pseudocounts: EM's Dirichlet / Beta pseudo-counts ``(initial, transition,
            emission)`` (:func:`hrcjax.hmm.fit_em`; 0: maximum likelihood).
        dt: anticipation (Eq 4.2-4.4).
        num_features: signature features n.
        pseudocount: preference-model pseudo-count (0: Eq 4.1 as printed).
        baseline: also compute the random baseline (Sec 4.2).
        init: EM start, ``"random"``, ``"data"`` (:func:`hrcjax.hmm.bernoulli.data_params`) or
            ``"hmmlearn"`` (:func:`hrcjax.hmm.bernoulli.hmmlearn_params`: uniform initial and
            transition rows, normalised uniform emissions).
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
            all-zero row 0, 1 (default) scores from leaf 2 (Eq 4.3 conditions on ``y_1..t``).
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
    first_row: int = 1
    objects: str = "cumulative"
    em_tol: float | None = None
    em_pseudocounts: tuple[float, float, float] = (0.0, 0.0, 0.0)
    em_tol_scale: str = "step"

    def validate(self) -> None:
        """Refuses impossible values (:class:`~hrcjax.experiments.configuration.InvalidField`
        naming the field and this config's ``name``)."""
        def ok(cond: bool, field: str, problem: str) -> None:
            check(cond, field, problem, self.name)

        ok(self.observation in ("signature", "objects"), "observation",
           f"must be 'signature' or 'objects', got {self.observation!r}")
        ok(self.rule in ("single", "threshold"), "rule",
           f"must be 'single' or 'threshold', got {self.rule!r}")
        ok(self.mode in ("strict", "tolerant"), "mode",
           f"must be 'strict' or 'tolerant', got {self.mode!r}")
        ok(bool(self.label_counts) and min(self.label_counts) >= 1
           and max(self.label_counts) <= self.num_train, "label_counts",
           f"each must lie in 1..num_train ({self.num_train}), got {list(self.label_counts)}")
        ok(bool(self.states) and min(self.states) >= 1, "states",
           f"must be >= 1, got {list(self.states)}")
        for name in ("runs", "num_test", "dt", "em_iters", "restarts", "cover_upto"):
            ok(getattr(self, name) >= 1, name, f"must be >= 1, got {getattr(self, name)!r}")
        ok(self.init in ("random", "data", "hmmlearn"), "init",
           f"must be 'random', 'data' or 'hmmlearn', got {self.init!r}")
        ok(self.em_tol_scale in ("step", "total"), "em_tol_scale",
           f"must be 'step' or 'total', got {self.em_tol_scale!r}")
        ok(self.labelled in ("random", "cover"), "labelled",
           f"must be 'random' or 'cover', got {self.labelled!r}")
        ok(self.first_row in (0, 1), "first_row", f"must be 0 or 1, got {self.first_row!r}")
        ok(self.em_tol is None or self.em_tol > 0, "em_tol",
           f"must be > 0 or None, got {self.em_tol!r}")
        ok(len(self.em_pseudocounts) == 3 and min(self.em_pseudocounts) >= 0,
           "em_pseudocounts", f"must be three values >= 0, got {self.em_pseudocounts!r}")
        ok(self.objects in ("cumulative", "block"), "objects",
           f"must be 'cumulative' or 'block', got {self.objects!r}")


_SEC41 = dict(train_task="chair_simple", test_task="chair_simple", observation="signature",
              num_train=500, states=_POW2, rule="single", mode="strict")

_DESIGNS: tuple[Ch4Config, ...] = (
    Ch4Config("fig4_5", "Fig 4.5: user 1, noisy signatures", preferences="user1",
              label_counts=(3, 5, 10, 20), **_SEC41),
    Ch4Config("fig4_6", "Fig 4.6: user 2, noisy signatures", preferences="user2",
              label_counts=(3, 5, 10, 20), **_SEC41),
    Ch4Config(
        "fig4_8_transfer", "Fig 4.8: trained on task 0, tested on task 1", preferences="user1",
        label_counts=(5,), **{**_SEC41, "test_task": "chair_simple_reversed"}),
    Ch4Config(
        "fig4_9_transfer", "Fig 4.9: trained on task 0, tested on task 2", preferences="user1",
        label_counts=(5,), **{**_SEC41, "test_task": "chair_simple_parallel"}),
    Ch4Config(
        "fig4_8_self", "Fig 4.8 baseline: trained and tested on task 1", preferences="user1",
        label_counts=(5,), **{**_SEC41, "train_task": "chair_simple_reversed",
                              "test_task": "chair_simple_reversed"}),
    Ch4Config(
        "fig4_9_self", "Fig 4.9 baseline: trained and tested on task 2", preferences="user1",
        label_counts=(5,), **{**_SEC41, "train_task": "chair_simple_parallel",
                              "test_task": "chair_simple_parallel"}),
    Ch4Config("fig4_12", "Fig 4.12: SB, object features", "chair", "chair", "objects", "SB",
              num_train=350, label_counts=(3, 5, 10), states=_POW2, rule="threshold",
              mode="tolerant", baseline=True),
    Ch4Config("fig4_13_sbprime", "Fig 4.13: SB', object features", "chair", "chair", "objects",
              "SB'", num_train=350, label_counts=(5,), states=(128,), rule="threshold",
              mode="tolerant"),
)
"""The designs of the thesis's Chapter 4 experiments at the thesis's sizes (readings not yet
applied), in the order of the shipped sweep configs."""


#: Named sets of readings (docs/reproduction.md, Chapter 4), per observation kind: every field of
#: :data:`READING_FIELDS` with its value. ``"thesis"`` (the default): the EM of the library the
#: thesis names ("We train the model with the Baum-Welch algorithm, implemented on top of the
#: Python hmm_learn library", Sec 4.1.3) at its defaults of tags 0.2.0 / 0.2.1: uniform initial
#: and transition rows with normalised uniform emissions (``init="hmmlearn"``), ``n_iter = 10``,
#: ``tol = 1e-2`` on the total log-likelihood, priors 1.0 (no pseudo-counts); scoring from leaf
#: 2 (Eq 4.3 conditions on y_1..t) everywhere; in Sec 4.2 (object features) the covering
#: labelled set ("chosen to cover different trajectories"); object presence cumulative (Ch 5
#: relies on it). ``"data-start"``: the same readings with hrcjax's own EM choices, 50 updates
#: without a tolerance stop from the data-driven start in Sec 4.2 and from a random start in
#: Sec 4.1. ``"previous"``: the earliest readings (leaf 1 scored from the all-zero row 0, a
#: random EM start of 50 updates and random labelled trajectories).
_EM_OWN: dict[str, Any] = {"em_iters": 50, "em_tol": None, "em_tol_scale": "step",
                           "em_pseudocounts": (0.0, 0.0, 0.0)}
_EM_HMMLEARN: dict[str, Any] = {"init": "hmmlearn", "em_iters": 10, "em_tol": 1e-2,
                                "em_tol_scale": "total", "em_pseudocounts": (0.0, 0.0, 0.0)}
PROFILES: dict[str, dict[str, dict[str, Any]]] = {
    "thesis": {"signature": {"first_row": 1, "labelled": "random", "objects": "cumulative",
                             **_EM_HMMLEARN},
               "objects": {"first_row": 1, "labelled": "cover", "objects": "cumulative",
                           **_EM_HMMLEARN}},
    "data-start": {"signature": {"first_row": 1, "init": "random", "labelled": "random",
                                 "objects": "cumulative", **_EM_OWN},
                   "objects": {"first_row": 1, "init": "data", "labelled": "cover",
                               "objects": "cumulative", **_EM_OWN}},
    "previous": {"signature": {"first_row": 0, "init": "random", "labelled": "random",
                               "objects": "cumulative", **_EM_OWN},
                 "objects": {"first_row": 0, "init": "random", "labelled": "random",
                             "objects": "cumulative", **_EM_OWN}},
}
DEFAULT_PROFILE = "thesis"


#: The fields a profile sets (the rest of a :class:`Ch4Config` is the experiment's design).
READING_FIELDS: tuple[str, ...] = ("first_row", "init", "labelled", "objects", "em_iters",
                                   "em_tol", "em_tol_scale", "em_pseudocounts")


def apply_profile(cfg: Ch4Config, profile: str) -> Ch4Config:
    """``cfg`` with the readings of :data:`PROFILES` ``[profile]`` for its observation kind
    (every field of :data:`READING_FIELDS`)."""
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {sorted(PROFILES)}, got {profile!r}")
    return dataclasses.replace(cfg, **PROFILES[profile][cfg.observation])


#: The thesis's Chapter 4 experiments by name, at the thesis's sizes, under the default
#: (``"thesis"``) readings of :data:`PROFILES`; :func:`apply_profile` gives another profile.
#: The shipped sweep configs ``experiments/configs/ch4_*.yaml`` describe the same
#: configurations (``tests/experiments/test_sweep_config.py`` holds them equal).
EXPERIMENTS: dict[str, Ch4Config] = {c.name: apply_profile(c, DEFAULT_PROFILE) for c in _DESIGNS}

#: Plot name -> the (configuration, legend label) pairs drawn in it (None: one curve per label
#: count).
FIGURES: dict[str, tuple[tuple[str, str | None], ...]] = {
    "fig4_5": (("fig4_5", None),),
    "fig4_6": (("fig4_6", None),),
    "fig4_8": (("fig4_8_transfer", "trained on task 0 (transfer)"),
               ("fig4_8_self", "trained on task 1 itself")),
    "fig4_9": (("fig4_9_transfer", "trained on task 0 (transfer)"),
               ("fig4_9_self", "trained on task 2 itself")),
    "fig4_12": (("fig4_12", None),),
}


def quick_config(cfg: Ch4Config) -> Ch4Config:
    """A small version for smoke runs: 3 runs, 60 training trajectories, at most 15 EM updates,
    K in {4, 16} for the main figures and K = 16 for transfer and SB' (fewer compilations)."""
    many = cfg.name in ("fig4_5", "fig4_6", "fig4_12")
    states = tuple(k for k in cfg.states if k in (4, 16)) if many else (16,)
    labels = tuple(n for n in cfg.label_counts if n <= 5) or cfg.label_counts[:1]
    return dataclasses.replace(cfg, num_train=60, states=states, label_counts=labels, runs=3,
                               num_test=4, em_iters=min(cfg.em_iters, 15))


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
        profile: the readings, a key of :data:`PROFILES` (``"thesis"`` default, ``"data-start"``,
            ``"previous"``).
        fresh: discard units that ``out_dir/.units`` holds from a run with other options
            (``--fresh``; otherwise such a cache is refused,
            :class:`hrcjax.io.units.StaleUnitsError`).
    """

    runs: int | None = None
    devices: Any = None
    quick: bool = False
    profile: str = DEFAULT_PROFILE
    fresh: bool = False

    def validate(self) -> None:
        """Refuses impossible values (:class:`~hrcjax.experiments.configuration.InvalidField`)."""
        check(self.runs is None or self.runs >= 1, "runs", "must be >= 1")
        check(self.profile in PROFILES, "profile", f"must be one of {sorted(PROFILES)}")
        for cfg in self.figures().values():
            cfg.validate()

    def figures(self) -> dict[str, Ch4Config]:
        """Every configuration of :data:`EXPERIMENTS` with these options applied, by name."""
        out = {}
        for name, cfg in EXPERIMENTS.items():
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


#: The :class:`Ch4Config` fields each stage of :mod:`hrcjax.experiments.ch4.stages` reads: the
#: training data (``train_data``), the test data (``test_data``), the fit (``fit_task_model``)
#: and the score (``score``). Everything else reaches a stage only through its input arrays (the
#: preference set, the object model, the data of the stage before), whose shapes each jitted
#: stage is compiled for: configurations equal in a stage's fields share its compilations
#: (e.g. every Sec 4.1 figure one EM program, whatever its training task).
TRAIN_DATA_FIELDS: tuple[str, ...] = ("train_task", "observation", "num_train",
                                      "num_features", "label_counts", "labelled", "cover_upto",
                                      "cover_history")
TEST_DATA_FIELDS: tuple[str, ...] = ("test_task", "observation", "num_test", "num_features",
                                     "rule", "mode", "dt", "first_row", "baseline")
FIT_FIELDS: tuple[str, ...] = ("em_iters", "em_tol", "em_tol_scale", "restarts", "init",
                               "em_pseudocounts")
SCORE_FIELDS: tuple[str, ...] = ("label_counts", "rule", "mode", "dt", "pseudocount",
                                 "first_row")


def stage_config(cfg: Ch4Config, fields: Sequence[str]) -> Ch4Config:
    """``cfg`` with every field but ``fields`` blanked (the key of a stage's compilations)."""
    blank = dict(name="", title="", train_task="", test_task="", observation="",
                 preferences="", num_train=0, label_counts=(), states=())
    return Ch4Config(**{**blank, **{f: getattr(cfg, f) for f in fields}})


#: The :class:`Ch4Config` fields that define the user-independent task model of a run (Sec 4.1:
#: the HMM is trained on unlabelled trajectories; only Eq 4.1 uses a user's labels):
#: configurations equal in these (and in the master seed) share one trained HMM per (K, run).
TRAINING_FIELDS: tuple[str, ...] = ("train_task", "observation", "objects", "num_features",
                                    "num_train", "runs", "em_iters", "em_tol", "em_tol_scale",
                                    "restarts", "init", "em_pseudocounts")


def training_key(cfg: Ch4Config) -> tuple[Any, ...]:
    """The values of :data:`TRAINING_FIELDS`: equal keys, one shared task model."""
    return tuple(getattr(cfg, f) for f in TRAINING_FIELDS)


def group_configs(cfgs: Sequence[Ch4Config]) -> list[tuple[Ch4Config, ...]]:
    """``cfgs`` grouped by :func:`training_key`, groups and members in first-seen order."""
    groups: dict[tuple[Any, ...], list[Ch4Config]] = {}
    for c in cfgs:
        groups.setdefault(training_key(c), []).append(c)
    return [tuple(g) for g in groups.values()]
