"""Model-free learning of supportive behaviours (thesis Ch 5), one idea per module:

- :mod:`hrcjax.rl.env` -- the vectorised HTM environment's state types and its jittable,
  gymnax-style ``reset`` / ``step`` (Secs 5.3-5.5);
- :mod:`hrcjax.rl.builder` -- :func:`build_env`: the reachable task states and dynamics
  tables, built once per task and preference set (Table 5.2);
- :mod:`hrcjax.rl.options` -- the options of Tables 5.4-5.5 (HMAB-RL, Alg 5);
- :mod:`hrcjax.rl.policy` -- Q tables and the greedy robot (Algs 1-5);
- :mod:`hrcjax.rl.configs` -- the algorithms as configurations: Q-learning (Alg 1), MAB-RL
  (Algs 2-4), HMAB-RL (Alg 5) (:class:`AlgoConfig`, :data:`ALGORITHMS`, the reading profiles
  :data:`PROFILES` ``"thesis"`` / ``"previous"``, :func:`make_env`);
- :mod:`hrcjax.rl.paths` -- random HTM trajectories as state paths: the Sec 5.6 test paths and
  the random training start states of Algs 1-5;
- :mod:`hrcjax.rl.steps` -- one learning step (epsilon-greedy choice, step, the Q update of
  Eqs 5.3-5.4), as a reference step and as the equal cached fast step;
- :mod:`hrcjax.rl.rng` -- the training key stream and the written-out threefry;
- :mod:`hrcjax.rl.training` -- the jitted training sweeps through checkpoint budgets
  (:func:`train`, :func:`train_curves`);
- :mod:`hrcjax.rl.evaluation` -- the Sec 5.6 evaluation and greedy rollouts;
- :mod:`hrcjax.rl.gymnax_env` -- the environment as a gymnax ``Environment`` for any JAX
  learner (:class:`HTMGymnaxEnv`, :func:`make_gymnax_env`; needs ``pip install 'hrcjax[gym]'``,
  imported on first use of those names).

Semantics: ``docs/rl_environment.md``.
"""

from hrcjax.rl.builder import build_env
from hrcjax.rl.configs import (
    ALGORITHMS,
    DEFAULT_OBSERVATION,
    DEFAULT_PROFILE,
    LABELS,
    PROFILES,
    AlgoConfig,
    algorithm_config,
    default_observation,
    make_env,
)
from hrcjax.rl.env import EnvParams, EnvState, HTMEnv, reset, step
from hrcjax.rl.evaluation import evaluate, greedy_rollout
from hrcjax.rl.options import OptionSet, chair_options
from hrcjax.rl.policy import Learner, init_learner
from hrcjax.rl.training import compile_curves, train, train_curves

_GYMNAX_NAMES = ("GymnaxParams", "GymnaxState", "HTMGymnaxEnv", "make_gymnax_env",
                 "policy_errors")


def __getattr__(name: str):
    # In-function import: keeps `import hrcjax` free of gymnax, an optional extra
    # (pip install 'hrcjax[gym]'); the adapter loads on first use of one of its names.
    if name in _GYMNAX_NAMES:
        from hrcjax.rl import gymnax_env

        return getattr(gymnax_env, name)
    raise AttributeError(f"module 'hrcjax.rl' has no attribute {name!r}")


__all__ = [
    "ALGORITHMS",
    "DEFAULT_OBSERVATION",
    "DEFAULT_PROFILE",
    "LABELS",
    "PROFILES",
    "AlgoConfig",
    "EnvParams",
    "EnvState",
    "HTMEnv",
    "Learner",
    "OptionSet",
    "algorithm_config",
    "build_env",
    "default_observation",
    "chair_options",
    "evaluate",
    "greedy_rollout",
    "init_learner",
    "make_env",
    "reset",
    "step",
    "train",
    "train_curves",
    "compile_curves",
]
