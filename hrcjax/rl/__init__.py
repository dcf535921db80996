"""Model-free learning of supportive behaviours (thesis Ch 5).

- :mod:`hrcjax.rl.env` -- the vectorised HTM environment (build-time tables, gymnax-style
  ``reset`` / ``step``);
- :mod:`hrcjax.rl.options` -- the options of Tables 5.4-5.5 (HMAB-RL);
- :mod:`hrcjax.rl.policy` -- Q tables and the greedy / epsilon-greedy robot;
- :mod:`hrcjax.rl.algorithms` -- Q-learning (Alg 1), MAB-RL (Algs 2-4), HMAB-RL (Alg 5) and the
  jitted training sweeps (:func:`train_curves`);
- :mod:`hrcjax.rl.evaluation` -- the Sec 5.6 evaluation and greedy rollouts.

Semantics: ``docs/rl_environment.md``.
"""

from hrcjax.rl.algorithms import (
    ALGORITHMS,
    AlgoConfig,
    algorithm_config,
    make_env,
    train,
    train_curves,
)
from hrcjax.rl.env import EnvParams, EnvState, HTMEnv, build_env, reset, step
from hrcjax.rl.evaluation import evaluate, greedy_rollout
from hrcjax.rl.options import OptionSet, chair_options
from hrcjax.rl.policy import Learner, init_learner

__all__ = [
    "ALGORITHMS",
    "AlgoConfig",
    "EnvParams",
    "EnvState",
    "HTMEnv",
    "Learner",
    "OptionSet",
    "algorithm_config",
    "build_env",
    "chair_options",
    "evaluate",
    "greedy_rollout",
    "init_learner",
    "make_env",
    "reset",
    "step",
    "train",
    "train_curves",
]
