"""The Ch 5 HTM environment (thesis Secs 5.3-5.6) as a gymnax ``Environment``, so that
any JAX RL agent written against gymnax (PureJaxRL-style ``train(rng)``) can learn on it.

:class:`HTMGymnaxEnv` wraps a built :class:`hrcjax.rl.env.HTMEnv` (any task: built-in, a
:class:`~hrcjax.tasks.htm.Task` or a task file; a label preference set or joint pairs, as
objects, built-in names or files) and an :class:`~hrcjax.rl.configs.AlgoConfig` whose rewards
it pays; :func:`make_gymnax_env` builds both from names, as ``gymnax.make`` does (it returns
``(env, env_params)``).

- ``reset_env(key, params)`` is the training loop's episode reset
  (:func:`hrcjax.rl.rng.episode_reset` of ``key``) from the start state of ``start``:
  ``"initial"`` by default (whole-task episodes, what an outside learner is evaluated on);
  ``start="path"`` is the thesis's Ch 5 training start (part-way through a random HTM
  trajectory, the ``"thesis"`` profile's ``AlgoConfig.start``), ``start=None`` the
  algorithm's own ``cfg.start``. ``step_env(key, state, action, params)`` is
  :func:`hrcjax.rl.env.step` with the same ``key``, so trajectories equal hrcjax's own
  environment step for step. ``step`` (gymnax 1.x, six values) splits its key into (step,
  reset) keys and auto-resets; ``terminated`` is the task's end, ``truncated`` the episode
  cap (``params.max_steps_in_episode``, default ``env.max_steps``): together hrcjax's
  ``done``. Learners written for the five-value ``step`` of gymnax 0.x use gymnax's
  ``gymnax.wrappers.LegacyStepAPIWrapper`` (``done = terminated | truncated``).
- Rewards are those of :func:`hrcjax.rl.steps.update` for the algorithm (Algorithms 1-5:
  final, invalid, step, option, ordering-preference bonus, and Alg 4's communicative reward
  from the human-action counts of the Q row), times ``params.reward_scale`` (1: the thesis's
  values). They sit in :class:`GymnaxParams` (so they can be changed or vmapped); Alg 4's
  counts sit in the state (``GymnaxState.freq``) and carry over auto-resets, as the learner's
  table does over episodes.
- ``info`` holds only scalars a learner logs per step (the :class:`hrcjax.rl.env.StepInfo`
  fields and ``x``, plus gymnax's ``terminated``, ``truncated`` and ``final_observation``):
  under 1 KB a step for every algorithm, whatever the state holds.
- Actions (``actions``, static): ``"robot"``: ``Discrete(R + num_comm + OR)`` (primitives,
  communicative actions, robot options, as :func:`hrcjax.rl.env.step`); ``"joint"``:
  ``Discrete(R * H)``, the agent picks the joint action ``(r, h) = divmod(a, H)`` (no human
  draw; schemes human watch and robot watch without options). An action outside
  ``[0, num_actions)`` is refused (``ValueError``) when it is concrete; traced (under
  ``jit``, ``vmap``, inside a learner) it is an invalid step: the task state and the human's
  pending action stay, the decision epoch counts (so the cap still truncates),
  ``info["valid"]`` is False, the reward is ``r_invalid`` and Alg 4's counts are not touched.
- Observations (``view``, static): a float32 0/1 (or probability) vector in ``Box(0, 1)``:
  ``"env"`` the built environment's own features (``env.observation``: object presence,
  ``+`` the last joint action, or the one-hot task state), ``"state"`` the one-hot task
  state, ``"leaves"`` the completed leaves (``L``, the fraction of the state's hypotheses
  that completed each) and the pair index within the current leaf (one-hot, index 0 between
  leaves), ``"signatures"`` the noisy leaf signatures of Sec 4.1 (Bernoulli draws of the
  current leaf type's signature vector, all zero between leaves; noise keyed by
  ``fold_in(key, OBS_TAG)``). Robot watch and communicative append the shown human action
  (one-hot over ``H + 1``, slot 0: none), as ``Obs.human``.

:func:`policy_errors` scores a policy on observations with the Sec 5.6 metric of
:func:`hrcjax.rl.evaluation.evaluate` (same test paths for the same key), so a deep agent's
errors-vs-episodes curve sits beside the tabular learners' (``scripts/ppo_chair.py``).

gymnax is an optional extra: ``pip install 'hrcjax[gym]'``; ``import hrcjax`` does not need it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

try:
    from gymnax.environments import environment as gx_environment
    from gymnax.environments import spaces as gx_spaces
except ImportError as _e:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "hrcjax.rl.gymnax_env needs gymnax; install the extra: pip install 'hrcjax[gym]'"
    ) from _e

from hrcjax.rl.configs import (
    DEFAULT_PROFILE,
    AlgoConfig,
    algorithm_config,
    make_env,
    reward_defaults,
    reward_values,
)
from hrcjax.rl.env import OBSERVATIONS, EnvState, HTMEnv
from hrcjax.rl.env import step as env_step
from hrcjax.rl.options import OptionSet
from hrcjax.rl.paths import STARTS, test_paths
from hrcjax.rl.rng import episode_reset
from hrcjax.tasks.observations import draw_signatures
from hrcjax.tasks.resolve import PreferencesLike, TaskLike
from hrcjax.tracing import is_concrete

__all__ = ["VIEWS", "ACTIONS", "OBS_TAG", "DEFAULT_START", "GymnaxParams", "GymnaxState",
           "HTMGymnaxEnv", "make_gymnax_env", "policy_errors"]

VIEWS = ("env", "state", "leaves", "signatures")
ACTIONS = ("robot", "joint")
OBS_TAG = 0x0B5E
"""``fold_in`` data of the observation-noise key (``"signatures"``) derived from a step's or
reset's key; the dynamics use the key itself."""
DEFAULT_START = "initial"
"""Where the adapter's episodes start unless told: the task's start state (whole-task
episodes). The thesis's Ch 5 training start is ``start="path"``."""


def _with_reward_fields(cls: type) -> type:
    """Declares the reward fields of :class:`~hrcjax.rl.configs.AlgoConfig`
    (:data:`hrcjax.rl.configs.REWARD_FIELDS`) on ``cls``, after its own fields, as floats
    with AlgoConfig's defaults: the rewards are declared once, in the config."""
    for name, default in reward_defaults().items():
        cls.__annotations__[name] = "float"
        setattr(cls, name, default)
    return cls


@struct.dataclass
@_with_reward_fields
class GymnaxParams(gx_environment.EnvParams):
    """gymnax environment parameters (a flax struct; every field a pytree leaf).

    Attributes:
        max_steps_in_episode: the episode cap (truncation), default ``env.max_steps``.
        tables: the dynamics tables :class:`hrcjax.rl.env.EnvParams`.
        obs_table: ``(S, D0)`` float32: each state's observation vector (``"signatures"``:
            the Bernoulli probabilities).
        reward_scale: every paid reward is multiplied by it (default 1: the thesis's values,
            e.g. Human Watch -1..10, Communicative and HMAB-RL -100 for an invalid step).
        r_final, r_invalid, r_step, r_pref, r_option, r_comm_uncertain, r_comm_certain: the
            algorithm's rewards, the fields :data:`hrcjax.rl.configs.REWARD_FIELDS` of
            :class:`~hrcjax.rl.configs.AlgoConfig` with its defaults (declared from it).
    """

    tables: Any = None
    obs_table: Any = None
    reward_scale: float = 1.0


@struct.dataclass
class GymnaxState(gx_environment.EnvState):
    """gymnax state: ``time`` (decision epochs of the episode), ``env_state``
    (:class:`hrcjax.rl.env.EnvState`) and ``freq`` (``(Xq, H)`` float32 Alg 4 counts of the
    human's action per Q row, carried over resets; ``(1, 1)`` zeros for other schemes)."""

    env_state: Any = None
    freq: Any = None


def _view_table(env: HTMEnv, view: str, signatures: np.ndarray | None) -> np.ndarray:
    """``(S, D0)`` float32 observation vector of each task state for ``view``."""
    S = env.num_states
    if view == "env":
        return np.asarray(env.obs_features, np.float32)[np.asarray(env.tables.obs)]
    if view == "state":
        return np.eye(S, dtype=np.float32)
    L = env.task.num_leaves
    if view == "leaves":
        K = 1 + max(k for _, _, k in env.hyps)
        out = np.zeros((S, L + K), np.float32)
        for s, hyps in enumerate(env.states):
            for done, _cur, k in hyps:
                out[s, list(done)] += 1.0 / len(hyps)
                out[s, L + k] += 1.0 / len(hyps)
        return out
    out = np.zeros((S, signatures.shape[1]), np.float32)  # "signatures"
    for s, hyps in enumerate(env.states):
        for _done, cur, _k in hyps:
            if cur >= 0:
                out[s] += signatures[cur] / len(hyps)
    return out


class HTMGymnaxEnv(gx_environment.Environment):
    """An :class:`hrcjax.rl.env.HTMEnv` as a gymnax ``Environment`` (module docstring).

    Args:
        env: the built environment (:func:`hrcjax.rl.configs.make_env` or
            :func:`hrcjax.rl.builder.build_env`).
        cfg: the algorithm whose rewards the adapter pays; its ``scheme`` must be
            ``env.scheme``.
        view: the observation (static): one of :data:`VIEWS` (default ``"env"``).
        actions: ``"robot"`` (default) or ``"joint"`` (static).
        start: where episodes start (:data:`hrcjax.rl.paths.STARTS`). Default
            ``"initial"`` (:data:`DEFAULT_START`): every episode is the whole task from its
            start state, which is what a learned policy is used on and what a learner
            written for gymnax expects. ``"path"`` is the thesis's Ch 5 training start (a
            uniform position of a random HTM trajectory, so an episode is often only the
            rest of the task: 7.6 steps on average on the chair); ``None`` takes
            ``cfg.start``, the algorithm's profile reading (``"path"`` in the ``"thesis"``
            profile, ``"initial"`` in ``"previous"``).
        reward_scale: the default ``params.reward_scale`` (1: the thesis's rewards).
        signature_seed: the signature key's seed (``"signatures"``; static).
        num_signature_features: signature length ``n`` (``"signatures"``; static).
    """

    def __init__(self, env: HTMEnv, cfg: AlgoConfig, *, view: str = "env",
                 actions: str = "robot", start: str | None = DEFAULT_START,
                 reward_scale: float = 1.0, signature_seed: int = 0,
                 num_signature_features: int = 5) -> None:
        if not isinstance(env, HTMEnv):
            raise TypeError(f"env must be an HTMEnv, got {type(env).__name__}")
        if not isinstance(cfg, AlgoConfig):
            raise TypeError(f"cfg must be an AlgoConfig, got {type(cfg).__name__}")
        if cfg.scheme != env.scheme:
            raise ValueError(f"cfg's scheme {cfg.scheme!r} is not env's scheme {env.scheme!r}")
        if view not in VIEWS:
            raise ValueError(f"view must be one of {VIEWS}, got {view!r}")
        if actions not in ACTIONS:
            raise ValueError(f"actions must be one of {ACTIONS}, got {actions!r}")
        if actions == "joint" and (env.scheme == "communicative" or env.has_options):
            raise ValueError("actions='joint' needs a human-watch or robot-watch env without "
                             "options")
        start = cfg.start if start is None else start
        if start not in STARTS:
            raise ValueError(f"start must be one of {STARTS}, got {start!r}")
        self.env, self.cfg, self.view, self.actions, self.start = env, cfg, view, actions, start
        # the joint variant executes the chosen (r, h): robot watch's step with h forced
        self._step_env = (dataclasses.replace(env, scheme="robot_watch") if actions == "joint"
                          else env)
        self._shows_human = actions == "robot" and env.scheme != "human_watch"
        self.signatures = None
        if view == "signatures":
            self.signatures = np.asarray(draw_signatures(
                jax.random.key(signature_seed), env.task.leaf_types, num_signature_features))
        self._obs_table = _view_table(env, view, self.signatures)
        X, H = env.num_obs, env.H
        self._freq_shape = (X * (H + 1), H) if env.scheme == "communicative" else (1, 1)
        # device_put: the tables as env.params() gives them, without the one small program
        # per table shape that jnp.asarray of a NumPy array compiles
        self._default = GymnaxParams(
            max_steps_in_episode=int(env.max_steps), tables=jax.device_put(env.tables),
            obs_table=jax.device_put(self._obs_table), reward_scale=float(reward_scale),
            **reward_values(cfg))

    # ---------------------------------------------------------------------------------------
    # Metadata and spaces

    @property
    def name(self) -> str:
        return f"HTM-{self.env.task.name}-{self.env.scheme}"

    @property
    def default_params(self) -> GymnaxParams:
        return self._default

    @property
    def num_actions(self) -> int:
        """``R + num_comm + OR`` (robot actions) or ``R * H`` (joint actions)."""
        e = self.env
        if self.actions == "joint":
            return e.R * e.H
        return e.R + e.num_comm + e.num_robot_options

    @property
    def obs_dim(self) -> int:
        """Length ``D`` of an observation vector."""
        return self._obs_table.shape[1] + (self.env.H + 1 if self._shows_human else 0)

    def action_space(self, params: GymnaxParams | None = None) -> gx_spaces.Discrete:
        """``Discrete(num_actions)``."""
        return gx_spaces.Discrete(self.num_actions)

    def observation_space(self, params: GymnaxParams | None = None) -> gx_spaces.Box:
        """``Box(0, 1, (D,), float32)``."""
        return gx_spaces.Box(0.0, 1.0, (self.obs_dim,), jnp.float32)

    def action_name(self, a: int) -> str:
        """The name of action ``a`` (``"robot / human"`` for joint actions)."""
        e = self.env
        if self.actions == "joint":
            r, h = divmod(int(a), e.H)
            return f"{e.robot_actions[r]} / {e.human_actions[h]}"
        names = (*e.robot_actions, *(f"ask {i}" for i in range(e.num_comm)), *e.robot_options)
        return names[int(a)]

    # ---------------------------------------------------------------------------------------
    # Run time

    def _human(self, st: EnvState) -> jax.Array:
        return st.h if self.env.scheme == "robot_watch" else st.reply

    def observe_state(self, key: jax.Array, st: EnvState, params: GymnaxParams) -> jax.Array:
        """The observation ``(D,)`` float32 of hrcjax state ``st``; ``key``: the step's or
        reset's key (only ``"signatures"`` draws from ``fold_in(key, OBS_TAG)``)."""
        base = params.obs_table[st.s]
        if self.view == "signatures":
            noise = jax.random.fold_in(key, OBS_TAG)
            base = jax.random.bernoulli(noise, base).astype(jnp.float32)
        if not self._shows_human:
            return base
        onehot = jax.nn.one_hot(self._human(st) + 1, self.env.H + 1, dtype=jnp.float32)
        return jnp.concatenate([base, onehot])

    def reset_env(self, key: jax.Array,
                  params: GymnaxParams) -> tuple[jax.Array, GymnaxState]:
        """The training loop's reset of the episode keyed ``key``. Returns ``(obs (D,),
        state)``."""
        _, st = episode_reset(key, self.env, params.tables, self.start)
        state = GymnaxState(time=st.t, env_state=st,
                            freq=jnp.zeros(self._freq_shape, jnp.float32))
        return self.observe_state(key, st, params), state

    def _row(self, st: EnvState, params: GymnaxParams) -> jax.Array:
        """The Q row of ``st`` (:func:`hrcjax.rl.policy.row_index`)."""
        x = params.tables.obs[st.s]
        if self.env.scheme == "communicative":
            return x * (self.env.H + 1) + st.reply + 1
        return x

    def _reward(self, params: GymnaxParams, freq: jax.Array, row: jax.Array, info: Any,
                in_range: jax.Array) -> tuple[jax.Array, jax.Array]:
        """The reward of :func:`hrcjax.rl.steps.update` from the step's info (times
        ``params.reward_scale``), and the counts after it (Alg 4; an out-of-range action
        counts nothing)."""
        reward = jnp.where(
            ~info.valid, params.r_invalid,
            jnp.where(info.final, params.r_final,
                      jnp.where(info.option, params.r_option,
                                params.r_step + info.bonus * params.r_pref)))
        reward = jnp.asarray(reward, jnp.float32)
        if self.env.scheme == "communicative":
            h = jnp.clip(info.h, 0, self.env.H - 1)
            counts = info.communicated if self.cfg.frequency == "asked" else jnp.bool_(True)
            inc = (counts & in_range).astype(jnp.float32)
            f_row = freq[row]
            f_new = f_row[h] + inc
            certainty = f_new / jnp.maximum(f_row.sum() + inc, 1.0)
            r_comm = jnp.where(certainty < 1.0, params.r_comm_uncertain, params.r_comm_certain)
            reward = jnp.where(info.communicated, r_comm, reward).astype(jnp.float32)
            freq = freq.at[row, h].set(f_new)
        return (reward * params.reward_scale).astype(jnp.float32), freq

    def _check_action(self, action: Any) -> None:
        """Refuses a concrete action outside ``[0, num_actions)`` (a traced one is an invalid
        step, :meth:`step_env`)."""
        if is_concrete(action):
            a = np.asarray(action)
            if a.shape != () or not 0 <= int(a) < self.num_actions:
                raise ValueError(f"action must be a scalar in [0, {self.num_actions}), got "
                                 f"{action!r}")

    def step_env(self, key: jax.Array, state: GymnaxState, action: int | jax.Array,
                 params: GymnaxParams) -> tuple[jax.Array, GymnaxState, jax.Array, jax.Array,
                                                dict[str, jax.Array]]:
        """One decision epoch, :func:`hrcjax.rl.env.step` with ``key`` (no reset, no cap).

        Returns ``(obs (D,), state', reward (), terminated (), info)``; ``info`` holds the
        :class:`hrcjax.rl.env.StepInfo` fields and ``x`` (the next Q row's observation
        index), all scalars. A traced action outside ``[0, num_actions)`` is an invalid step
        (module docstring); a concrete one raises ``ValueError``."""
        self._check_action(action)
        action = jnp.asarray(action, jnp.int32)
        in_range = (action >= 0) & (action < self.num_actions)
        action = jnp.where(in_range, action, 0)
        st = state.env_state
        if self.actions == "joint":
            r, h = action // self.env.H, action % self.env.H
            _, st2, _, info = env_step(key, self._step_env, st.replace(h=h), r, params.tables)
        else:
            _, st2, _, info = env_step(key, self.env, st, action, params.tables)
        # out of range: nothing executed, the epoch counted (the cap still applies)
        st2 = _where(in_range, st2, st.replace(reply=jnp.int32(-1), t=st.t + 1))
        info = _where(in_range, info, info._replace(
            s_next=st.s, h=st.h, valid=jnp.bool_(False), final=jnp.bool_(False),
            communicated=jnp.bool_(False), option=jnp.bool_(False),
            primitive_steps=jnp.int32(1), bonus=jnp.float32(0.0)))
        reward, freq = self._reward(params, state.freq, self._row(st, params), info, in_range)
        terminated = params.tables.terminal[st2.s]
        out = dict(info._asdict())
        out["x"] = params.tables.obs[st2.s]
        new = GymnaxState(time=st2.t, env_state=st2, freq=freq)
        return self.observe_state(key, st2, params), new, reward, terminated, out

    def step(self, key: jax.Array, state: GymnaxState, action: int | jax.Array,
             params: GymnaxParams | None = None):
        """gymnax's auto-resetting ``step``: ``(obs, state, reward, terminated, truncated,
        info)`` (jitted); Alg 4's counts carry over the reset. A concrete action outside
        ``[0, num_actions)`` raises ``ValueError``; a traced one is an invalid step."""
        self._check_action(action)
        return self._auto_reset_step(key, state, action,
                                     self.default_params if params is None else params)

    @partial(jax.jit, static_argnames=("self",))
    def _auto_reset_step(self, key: jax.Array, state: GymnaxState, action: jax.Array,
                         params: GymnaxParams):
        """gymnax 1.x's ``Environment.step`` (split key, step, cap, reset, select), with the
        reset state's counts replaced by the stepped state's."""
        key_step, key_reset = jax.random.split(key)
        obs_st, state_st, reward, terminated, info = self.step_env(key_step, state, action,
                                                                   params)
        truncated = self.is_truncated(state_st, params)
        done = terminated | truncated
        obs_re, state_re = self.reset_env(key_reset, params)
        state_re = state_re.replace(freq=state_st.freq)
        new = jax.tree.map(lambda x, y: jax.lax.select(done, x, y), state_re, state_st)
        obs = jax.lax.select(done, obs_re, obs_st)
        info = {**info, "terminated": terminated, "truncated": truncated,
                "final_observation": obs_st}
        return obs, new, reward, terminated, truncated, info


def _where(c: jax.Array, a: Any, b: Any) -> Any:
    return jax.tree.map(lambda x, y: jnp.where(c, x, y), a, b)


def make_gymnax_env(
    algorithm: str | AlgoConfig = "human_watch",
    task: TaskLike = "chair",
    prefs: PreferencesLike | None = None,
    *,
    observation: str | None = None,
    actions: str = "robot",
    profile: str = DEFAULT_PROFILE,
    start: str | None = DEFAULT_START,
    reward_scale: float = 1.0,
    options: OptionSet | None = None,
    max_steps: int | None = None,
    signature_seed: int = 0,
    num_signature_features: int = 5,
) -> tuple[HTMGymnaxEnv, GymnaxParams]:
    """``(env, env_params)`` of an algorithm on a task, as ``gymnax.make`` returns.

    Args:
        algorithm: a name of :data:`hrcjax.rl.configs.ALGORITHMS` (under ``profile``) or an
            :class:`AlgoConfig`; gives the scheme, the preference set (unless ``prefs``), the
            options (HMAB-RL: derived from the task's sequential sub-tasks unless ``options``,
            :func:`hrcjax.rl.options.default_options`) and the rewards.
        task: a built-in task name, a :class:`~hrcjax.tasks.htm.Task` or a task file's path.
        prefs: a preference set or joint pairs, a built-in preference-set name or a
            preference file's path (default: the algorithm's).
        observation: ``"objects+last"``, ``"objects"``, ``"state"`` (the environment is
            built with it and observed as built), ``"leaves"`` or ``"signatures"`` (built with
            :func:`hrcjax.rl.configs.default_observation`); default: the built environment's
            default observation (object features plus last joint action with an object model,
            the one-hot task state without).
        actions, start, reward_scale, signature_seed, num_signature_features: see
            :class:`HTMGymnaxEnv` (``start``: ``"initial"``, whole-task episodes, by default;
            ``"path"`` for the thesis's Ch 5 training start).
        options, max_steps: see :func:`hrcjax.rl.configs.make_env`.
    """
    cfg = (algorithm if isinstance(algorithm, AlgoConfig)
           else algorithm_config(algorithm, profile=profile))
    allowed = OBSERVATIONS + ("leaves", "signatures")
    if observation is not None and observation not in allowed:
        raise ValueError(f"observation must be one of {allowed}, got {observation!r}")
    built = observation if observation in OBSERVATIONS else None
    env = make_env(cfg, task, prefs, options=options, max_steps=max_steps, observation=built)
    view = observation if observation in ("leaves", "signatures") else "env"
    genv = HTMGymnaxEnv(env, cfg, view=view, actions=actions, start=start,
                        reward_scale=reward_scale, signature_seed=signature_seed,
                        num_signature_features=num_signature_features)
    return genv, genv.default_params


def policy_errors(key: jax.Array, genv: HTMGymnaxEnv, params: GymnaxParams,
                  policy: Callable[[jax.Array], jax.Array], n_test: int = 5) -> jax.Array:
    """Sec 5.6 errors per test trajectory ``(n_test,)`` int32 of a deterministic policy on
    observations, ``policy(obs (P, D)) -> actions (P,)`` (batched over a path's states).

    The test paths are :func:`hrcjax.rl.evaluation.evaluate`'s for the same ``key``
    (``split(key, 3)[0]``), and the errors its scheme's: human watch (single agent too), an
    error when no human action makes the robot's action valid; robot watch, when ``(r, h)``
    is invalid for the path's ``h`` (shown in the observation); joint actions, when the
    chosen ``(r, h)`` is not a valid pair. Communicative and option environments are not
    supported. ``genv``, ``policy`` and ``n_test`` are static under jit."""
    e = genv.env
    if e.scheme == "communicative" or e.has_options:
        raise ValueError("policy_errors supports human-watch and robot-watch envs without "
                         "options")
    if n_test < 1:
        raise ValueError(f"n_test must be >= 1, got {n_test}")
    tables = params.tables
    k_paths, k_obs, _ = jax.random.split(key, 3)
    states, pairs, live = test_paths(k_paths, e, tables, n_test)  # (n, P) ...

    def one(k, s, pr, lv):
        h = pr[:, 1]
        st = EnvState(s=s, h=jnp.where(lv, h, 0), reply=jnp.full_like(s, -1),
                      t=jnp.zeros_like(s))
        keys = jax.random.split(k, s.shape[0])
        obs = jax.vmap(lambda kk, ss: genv.observe_state(kk, ss, params))(keys, st)
        a = jnp.asarray(policy(obs), jnp.int32)
        if genv.actions == "joint":
            r, hh = a // e.H, a % e.H
            err = ~tables.valid[s, jnp.clip(r, 0, e.R - 1), jnp.clip(hh, 0, e.H - 1)]
        elif e.scheme == "robot_watch":
            err = ~tables.valid[s, jnp.clip(a, 0, e.R - 1), jnp.clip(h, 0, e.H - 1)]
        else:
            err = ~tables.robot_valid[s, jnp.clip(a, 0, e.R - 1)]
        return jnp.sum((err & lv).astype(jnp.int32))

    return jax.vmap(one)(jax.random.split(k_obs, n_test), states, pairs, live)
