"""Chapter 4 reproductions: error vs number of hidden states, transfer, random baseline.

Modules: :mod:`~hrcjax.experiments.ch4.config` (the config type, the registry of figures, the
readings profiles), :mod:`~hrcjax.experiments.ch4.stages` (one run's traced stages),
:mod:`~hrcjax.experiments.ch4.engine` (the compiled sweeps and background compiling),
:mod:`~hrcjax.experiments.ch4.units` (resumable sweeps of many configurations) and
:mod:`~hrcjax.experiments.ch4.report` (rows, curves, plots and ``hrcjax reproduce ch4``).
"""

from hrcjax.experiments.ch4.config import (
    DEFAULT_PROFILE,
    EXPERIMENTS,
    FIGURES,
    FIT_FIELDS,
    PROFILES,
    READING_FIELDS,
    SCORE_FIELDS,
    TEST_DATA_FIELDS,
    TRAIN_DATA_FIELDS,
    TRAINING_FIELDS,
    Ch4Config,
    Ch4RunConfig,
    apply_profile,
    default_config,
    group_configs,
    quick_config,
    training_key,
)
from hrcjax.experiments.ch4.engine import (
    FIT_RUNS,
    STATE_BUCKETS,
    padded_size,
    precompile_groups,
    run_keys,
    sweep,
    sweep_group_states,
    sweep_states,
)
from hrcjax.experiments.ch4.report import run, run_config, write_evaluation
from hrcjax.experiments.ch4.stages import calibrated_reference
from hrcjax.experiments.ch4.units import run_supportive_configs, supportive_units

__all__ = ["DEFAULT_PROFILE", "EXPERIMENTS", "FIGURES", "FIT_FIELDS", "FIT_RUNS", "PROFILES",
           "READING_FIELDS", "SCORE_FIELDS", "STATE_BUCKETS", "TEST_DATA_FIELDS",
           "TRAINING_FIELDS", "TRAIN_DATA_FIELDS", "Ch4Config", "Ch4RunConfig",
           "apply_profile", "calibrated_reference", "default_config", "group_configs",
           "padded_size", "precompile_groups", "quick_config", "run", "run_config", "run_keys",
           "run_supportive_configs", "supportive_units", "sweep", "sweep_group_states",
           "sweep_states", "training_key", "write_evaluation"]
