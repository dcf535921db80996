"""Sweeps of anyone's experiment from a config file (``hrcjax sweep CONFIG``): the thesis's
Chapter 4 and Chapter 5 experiments, and variations of them, as YAML or JSON files.

:func:`load_sweep` reads a config file, checks every key, type, file and value before any JAX
work, and returns a frozen, resolved description of the sweep (:class:`SupportiveSweep`, whose
evaluations are :class:`~hrcjax.experiments.ch4.config.Ch4Config` values, or
:class:`LearningSweep`, whose learners hold :class:`hrcjax.rl.AlgoConfig` values);
:func:`run_sweep` runs it resumably (:mod:`hrcjax.experiments.sweeps.run`). Every problem raises
:class:`SweepConfigError`, whose message reads ``<file>: <key>: <problem>`` with the key as a
dotted path (``evaluations[1].label_counts``, ``algorithms[0].alpha``, ``em.iters``).

Two kinds of sweep (top-level ``kind``, required), both with ``name`` (default: the file's
stem; a file-safe name, ``[A-Za-z0-9_.'-]+``) and ``seed`` (master seed, default 0):

**supportive** (Chapter 4: learning supportive behaviours from a task HMM). One task model is
trained per number of hidden states ``K`` and run; every *evaluation* (a preference set and a
test task) is scored on it::

    kind: supportive
    task: chair_simple          # training task: a built-in name or a task file (.json/.yaml)
    observation: signature      # signature | objects (objects: every task needs an object model)
    objects: cumulative         # object-presence reading: cumulative | block
    num_features: 5             # signature features
    num_train: 500              # unlabelled training trajectories
    states: [2, 4, 8, 16]       # the K grid
    runs: 10                    # runs per K
    runs_per_unit: null         # runs of one K per work unit (null: all)
    em: {iters: 50, tol: null, restarts: 1, init: random,   # init: random | data | hmmlearn
         pseudocounts: {initial: 0, transition: 0, emission: 0}}
    label_counts: [3, 5, 10]    # default of every evaluation (below), like the keys after it
    rule: single                # single | threshold
    mode: strict                # strict | tolerant
    evaluations:
      - {name: fig_a, preferences: user1, title: "..."}
      - {name: fig_b, preferences: prefs/me.yaml, test_task: chair_simple_reversed,
         label_counts: [5], states: [16]}

The per-evaluation keys are ``name``, ``title``, ``preferences`` (required), ``test_task``
(default: the training task), ``states`` (a subset of the grid; default all), and the keys
``label_counts`` (required, here or at top level), ``rule``, ``mode``, ``baseline`` (false),
``dt`` (1), ``first_row`` (1: scored from leaf 2), ``pseudocount`` (0), ``labelled``
(random | cover), ``cover_upto`` (5), ``cover_history`` (1) and ``num_test`` (1), each of which
may also be given at top level as the default of every evaluation. Instead of ``evaluations``
the shorthand ``preferences: NAME | [NAMES]`` and ``test_task: NAME | [NAMES]`` gives one
evaluation per (preference set, test task) pair, named ``<name>`` for a single pair and
``<name>_<preferences>_<test task>`` otherwise (file stems for files). Every key is the
:class:`~hrcjax.experiments.ch4.config.Ch4Config` field of that name (``em.iters`` ->
``em_iters``, ``em.restarts`` -> ``restarts``, ``em.init`` -> ``init``, ``task`` ->
``train_task``), with that field's default.

**learning** (Chapter 5: model-free learners)::

    kind: learning
    task: chair                 # a built-in name or a task file
    preferences: null           # null: each algorithm's own (joint, or SB for the single agent)
    observation: null           # null: the task's default; else objects+last | objects | state
    profile: thesis             # default readings profile of every algorithm (thesis | previous)
    algorithms:                 # names of hrcjax.rl.ALGORITHMS, or mappings with overrides
      - human_watch
      - {name: hmab, label: hmab_fast, profile: previous, alpha: 0.5}
    budgets: [1, 10, 100]       # training episodes, strictly increasing
    seeds: 100
    n_test: 5                   # test trajectories per seed
    protocol: checkpoint        # checkpoint (one run per seed) | independent (one per budget)
    seeds_per_unit: null        # seeds of one (algorithm, protocol) per work unit (null: all)

In a mapping, every key besides ``name``, ``label`` and ``profile`` is a field of
:class:`hrcjax.rl.AlgoConfig` with a value of that field's type.

Task and preference files are given by path, relative to the config file's folder; they are
resolved to absolute paths and loaded (and checked against each other) while validating.
:func:`sweep_digest` identifies a sweep by its resolved values and the bytes of the files it
reads, not by where the config file lies. :data:`SHIPPED` are the thesis reproductions as
config files (:data:`CH4_CONFIGS` describe :data:`hrcjax.experiments.ch4.EXPERIMENTS` under
the ``"thesis"`` profile, ``ch5_learning`` the Chapter 5 learners); :func:`example` prints a
commented starting config (``hrcjax sweep --example supportive|learning``, the files of
``hrcjax/experiments/configs/examples/``).
"""

from __future__ import annotations

from hrcjax.experiments.sweeps.documents import (
    CH4_CONFIGS,
    SHIPPED,
    example,
    shipped,
    sweep_digest,
    to_document,
)
from hrcjax.experiments.sweeps.load import load_sweep, parse_sweep
from hrcjax.experiments.sweeps.reader import SweepConfigError
from hrcjax.experiments.sweeps.run import run_learning, run_sweep
from hrcjax.experiments.sweeps.schema import (
    KINDS,
    PROTOCOLS,
    Algorithm,
    LearningSweep,
    SupportiveSweep,
    Sweep,
)

__all__ = ["CH4_CONFIGS", "KINDS", "PROTOCOLS", "SHIPPED", "Algorithm", "LearningSweep",
           "SupportiveSweep", "Sweep", "SweepConfigError", "example", "load_sweep",
           "parse_sweep", "run_learning", "run_sweep", "shipped", "sweep_digest", "to_document"]
