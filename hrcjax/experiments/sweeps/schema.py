"""The resolved sweeps of ``hrcjax sweep CONFIG``: Chapter 4 and Chapter 5 configs with the
sweep's own settings (name, seed, units).

A :class:`SupportiveSweep` holds one :class:`~hrcjax.experiments.ch4.config.Ch4Config` per
evaluation (the task-model fields are equal across them); a :class:`LearningSweep` one
:class:`hrcjax.rl.AlgoConfig` per learner (:class:`Algorithm`). The file format is described in
:mod:`hrcjax.experiments.sweeps` and read by :func:`hrcjax.experiments.sweeps.load_sweep`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from hrcjax.experiments.ch4.config import Ch4Config
from hrcjax.io.limits import MAX_SEED
from hrcjax.rl.configs import AlgoConfig

__all__ = ["KINDS", "MAX_SEED", "PROTOCOLS", "Algorithm", "LearningSweep", "SupportiveSweep",
           "Sweep"]

KINDS = ("supportive", "learning")
PROTOCOLS = ("checkpoint", "independent")


@dataclasses.dataclass(frozen=True)
class SupportiveSweep:
    """A Chapter 4 sweep: one task model per (K, run), scored by every evaluation.

    Attributes:
        source: the config file's path as given (``"<example>"`` for the built-in examples).
        name: the sweep's name. seed: master seed.
        states: the K grid (each evaluation's ``states`` is a subset of it).
        runs_per_unit: runs of one K per work unit (None: all runs of one K form one unit).
        evaluations: one Chapter 4 config per preference set / test task scored, equal in
            :data:`~hrcjax.experiments.ch4.config.TRAINING_FIELDS` (one shared task model);
            task and preference files as absolute paths.
        kind: ``"supportive"``.

    The task model's settings read from the first evaluation: ``task`` (training task),
    ``observation``, ``objects``, ``num_features``, ``num_train``, ``runs``, and EM's
    ``em_iters``, ``em_tol``, ``em_tol_scale``, ``em_restarts``, ``em_init``,
    ``em_pseudocounts``.
    """

    source: str
    name: str
    seed: int
    states: tuple[int, ...]
    runs_per_unit: int | None
    evaluations: tuple[Ch4Config, ...]
    kind: str = "supportive"

    def ch4_configs(self) -> tuple[Ch4Config, ...]:
        """The evaluations' configs, in order."""
        return self.evaluations

    @property
    def _model(self) -> Ch4Config:
        return self.evaluations[0]

    @property
    def task(self) -> str:
        return self._model.train_task

    @property
    def observation(self) -> str:
        return self._model.observation

    @property
    def objects(self) -> str:
        return self._model.objects

    @property
    def num_features(self) -> int:
        return self._model.num_features

    @property
    def num_train(self) -> int:
        return self._model.num_train

    @property
    def runs(self) -> int:
        return self._model.runs

    @property
    def em_iters(self) -> int:
        return self._model.em_iters

    @property
    def em_tol(self) -> float | None:
        return self._model.em_tol

    @property
    def em_tol_scale(self) -> str:
        return self._model.em_tol_scale

    @property
    def em_restarts(self) -> int:
        return self._model.restarts

    @property
    def em_init(self) -> str:
        return self._model.init

    @property
    def em_pseudocounts(self) -> tuple[float, float, float]:
        return self._model.em_pseudocounts


@dataclasses.dataclass(frozen=True)
class Algorithm:
    """One learner of a learning sweep.

    Attributes:
        label: its name in the results, unique within the sweep (default: the algorithm name).
        name: a key of :data:`hrcjax.rl.configs.ALGORITHMS`.
        profile: a key of :data:`hrcjax.rl.configs.PROFILES`.
        overrides: sorted ``(AlgoConfig field, value)`` pairs applied last (a ``preferences``
            file is an absolute path).
        config: the resolved :class:`hrcjax.rl.AlgoConfig` (the profile's values with the
            overrides applied).
    """

    label: str
    name: str
    profile: str
    overrides: tuple[tuple[str, Any], ...]
    config: AlgoConfig

    def algo_config(self) -> AlgoConfig:
        """The learner's config: ``hrcjax.rl.algorithm_config(name, profile=profile,
        **overrides)``."""
        return self.config


@dataclasses.dataclass(frozen=True)
class LearningSweep:
    """A Chapter 5 sweep: every algorithm trained for every seed and evaluated at every budget.

    Attributes:
        source: the config file's path as given. name: the sweep's name. seed: master seed.
        task: built-in task name or absolute path of a task file.
        preferences: None (each algorithm's own ``AlgoConfig.preferences``), or a built-in
            name or absolute path used by every algorithm.
        observation: None (:func:`hrcjax.rl.make_env`'s default for the task) or one of
            :data:`hrcjax.rl.env.OBSERVATIONS`.
        algorithms: the learners. budgets: training episodes, strictly increasing, >= 1.
        seeds: seeds per algorithm. n_test: test trajectories per seed (and budget).
        protocol: ``"checkpoint"`` (one long run per seed, evaluated at every budget) or
            ``"independent"`` (one run per seed and budget).
        seeds_per_unit: seeds per work unit (None: all seeds of one (algorithm, protocol)).
        kind: ``"learning"``.
    """

    source: str
    name: str
    seed: int
    task: str
    preferences: str | None
    observation: str | None
    algorithms: tuple[Algorithm, ...]
    budgets: tuple[int, ...]
    seeds: int
    n_test: int
    protocol: str
    seeds_per_unit: int | None
    kind: str = "learning"


Sweep = SupportiveSweep | LearningSweep
