"""The algorithms of thesis Ch 5 as configurations: Q-learning (Alg 1), MAB-RL Human Watch /
Robot Watch / Communicative (Algs 2-4) and HMAB-RL Human Watch (Alg 5).

:class:`AlgoConfig` holds every hyperparameter of one algorithm (rewards, ``alpha``,
``gamma``, the exploration rate and the readings where the thesis leaves a choice);
:data:`ALGORITHMS` the values printed in Algorithms 1-5; :data:`PROFILES` two named sets of
readings: ``"thesis"`` (the training start state of Algs 1-5, the Sec 5.6 test inside options
and the Sec 5.5.2 visit counter as the text argues them, the default) and ``"previous"`` (the
readings before, kept bit-identical); :func:`algorithm_config` one algorithm under a profile
with overrides; :func:`make_env` the environment an algorithm runs on (any task: a built-in,
a :class:`Task` or a task file; a task without an object model observes its states exactly,
:func:`default_observation`). The learning rule is in
:mod:`hrcjax.rl.steps`, the training loops in :mod:`hrcjax.rl.training`.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from typing import Any

from hrcjax.rl.builder import build_env
from hrcjax.rl.env import HTMEnv
from hrcjax.rl.options import OptionSet, default_options
from hrcjax.rl.paths import STARTS
from hrcjax.rl.policy import check_unvisited
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.htm import Task
from hrcjax.tasks.resolve import PreferencesLike, TaskLike, resolve_preferences, resolve_task

__all__ = ["ALGORITHMS", "LABELS", "PROFILES", "DEFAULT_PROFILE", "DEFAULT_OBSERVATION",
           "NO_OBJECTS_OBSERVATION", "REWARD_FIELDS", "AlgoConfig", "algorithm_config",
           "default_observation", "make_env", "reward_defaults", "reward_values"]

OPTION_TESTS = ("executed", "skip")
FREQUENCIES = ("asked", "visits")


@dataclasses.dataclass(frozen=True)
class AlgoConfig:
    """Hyperparameters of one algorithm (hashable: a static argument). The field defaults
    of the three readings ``start``, ``option_test`` and ``frequency`` are the previous
    profile's; :func:`algorithm_config` applies a profile (the thesis profile by default).

    Attributes:
        name: algorithm name (a key of :data:`ALGORITHMS`).
        scheme: ``human_watch`` / ``robot_watch`` / ``communicative``.
        alpha, gamma: learning rate and discount, in [0, 1].
        greedy: probability of the greedy action (0.7); otherwise a uniformly random robot
            action (primitives, communicative actions and robot options alike).
        r_final, r_invalid, r_step: reward of the step completing the task, of an invalid joint
            action, of any other valid step.
        r_pref: ordering-preference bonus (Alg 1, once per episode).
        r_option: reward of a valid non-final option (Alg 5).
        r_comm_uncertain, r_comm_certain: reward of a communicative action when the reply's
            relative frequency in that state is < 1 / = 1 (Alg 4).
        tie_break: ``"random"`` or ``"first"``.
        unvisited: how never-experienced entries count: ``"robot"`` (a robot action never
            tried in a row is worth 0, a tried one its best experienced value), ``"exclude"``
            (greedy choice and Nash value over experienced joint entries only) or ``"zero"``
            (all joint entries start at 0), see :mod:`hrcjax.rl.policy`.
        test_ties: the test-time greedy policy (Sec 5.6 evaluation, greedy episodes):
            ``"tried"`` (among equally valued actions the robot executes one it has tried;
            only matters with ``unvisited="robot"``) or ``"train"`` (ties as in training).
        option_mismatch: HMAB-RL evaluation when the greedy option is executable but not
            the test path's: ``"step"`` (the path moves on one step) or ``"follow"`` (to the
            end of the joint option the path runs there), see :mod:`hrcjax.rl.evaluation`.
        option_test: HMAB-RL evaluation of the test path's options (Sec 5.6): ``"executed"``
            (only a greedy option that coincides with the path skips its inner states; the
            rest by ``option_mismatch``) or ``"skip"`` (wherever the test path begins a joint
            option the greedy action is scored once and the path continues at the option's
            end: the states inside its span are never tested).
        nash: HMAB-RL bootstrap: ``"own"`` (the table being updated, Alg 5) or ``"combined"``
            (max over primitives and options).
        start: where each training episode starts (Algs 1-5, "Start in state s"):
            ``"initial"`` (the task's start state), ``"path"`` (a uniformly chosen position
            of a random HTM trajectory, the completed prefix as the state) or ``"uniform"``
            (uniform over the non-terminal task states), see :mod:`hrcjax.rl.paths`.
        frequency: the communicative algorithm's human-action counter (Alg 4, Sec 5.5.2):
            ``"asked"`` (the reply is counted when the robot asks) or ``"visits"`` (the
            human's action is counted on every visit of the state).
        order_preference: ``"legs_first"``, ``"back_first"`` or None (Alg 1).
        num_comm: communicative robot actions (Alg 4).
        options: use the options of Tables 5.4-5.5 (Alg 5).
        preferences: ``"joint"`` (Table 5.2) or ``"SB"`` (single agent).
    """

    name: str
    scheme: str = "human_watch"
    alpha: float = 0.2
    gamma: float = 0.9
    greedy: float = 0.7
    r_final: float = 10.0
    r_invalid: float = -1.0
    r_step: float = 0.0
    r_pref: float = 0.0
    r_option: float = 0.0
    r_comm_uncertain: float = 15.0
    r_comm_certain: float = -0.002
    tie_break: str = "random"
    unvisited: str = "robot"
    test_ties: str = "tried"
    option_mismatch: str = "step"
    option_test: str = "executed"
    nash: str = "own"
    start: str = "initial"
    frequency: str = "asked"
    order_preference: str | None = None
    num_comm: int = 0
    options: bool = False
    preferences: str = "joint"

    def __post_init__(self) -> None:
        for f in ("alpha", "gamma", "greedy"):
            v = getattr(self, f)
            if not (isinstance(v, int | float) and 0.0 <= v <= 1.0):
                raise ValueError(f"{f} must be in [0, 1], got {v!r}")
        if self.tie_break not in ("random", "first"):
            raise ValueError(f"tie_break must be 'random' or 'first', got {self.tie_break!r}")
        check_unvisited(self.unvisited)
        if self.test_ties not in ("tried", "train"):
            raise ValueError(f"test_ties must be 'tried' or 'train', got {self.test_ties!r}")
        if self.option_mismatch not in ("step", "follow"):
            raise ValueError("option_mismatch must be 'step' or 'follow', got "
                             f"{self.option_mismatch!r}")
        for f, allowed in (("option_test", OPTION_TESTS), ("start", STARTS),
                           ("frequency", FREQUENCIES)):
            if getattr(self, f) not in allowed:
                raise ValueError(f"{f} must be one of {allowed}, got {getattr(self, f)!r}")
        if self.nash not in ("own", "combined"):
            raise ValueError(f"nash must be 'own' or 'combined', got {self.nash!r}")
        if self.scheme == "communicative" and self.num_comm < 1:
            raise ValueError("the communicative algorithm needs num_comm >= 1")


REWARD_FIELDS = ("r_final", "r_invalid", "r_step", "r_pref", "r_option", "r_comm_uncertain",
                 "r_comm_certain")
"""The reward fields of :class:`AlgoConfig` (Algorithms 1-5), in their order there; the gymnax
adapter's parameters (:class:`hrcjax.rl.gymnax_env.GymnaxParams`) hold the same fields."""


def reward_defaults() -> dict[str, float]:
    """``{field: default}`` of :data:`REWARD_FIELDS` as :class:`AlgoConfig` declares them."""
    defaults = {f.name: f.default for f in dataclasses.fields(AlgoConfig)}
    return {name: defaults[name] for name in REWARD_FIELDS}


def reward_values(cfg: AlgoConfig) -> dict[str, float]:
    """``{field: value}`` of :data:`REWARD_FIELDS` in ``cfg``."""
    return {name: getattr(cfg, name) for name in REWARD_FIELDS}


ALGORITHMS: dict[str, dict[str, Any]] = {
    # Alg 1: alpha = 1 (deterministic single agent), final 10, invalid -1, else 0.
    "single": dict(scheme="human_watch", alpha=1.0, r_final=10.0, r_invalid=-1.0, r_step=0.0,
                   preferences="SB"),
    "single_pref": dict(scheme="human_watch", alpha=1.0, r_final=10.0, r_invalid=-1.0,
                        r_step=0.0, r_pref=5.0, order_preference="legs_first",
                        preferences="SB"),
    # Algs 2, 3: alpha 0.2, final 10, invalid -1, else 0.
    "human_watch": dict(scheme="human_watch", r_final=10.0, r_invalid=-1.0, r_step=0.0),
    "robot_watch": dict(scheme="robot_watch", r_final=10.0, r_invalid=-1.0, r_step=0.0),
    # Alg 4: final 10, invalid -100, else 1; communicative 15 / -0.002.
    "communicative": dict(scheme="communicative", r_final=10.0, r_invalid=-100.0, r_step=1.0,
                          num_comm=1),
    # Alg 5: final 20, invalid -100, option 5, else 1.
    "hmab": dict(scheme="human_watch", r_final=20.0, r_invalid=-100.0, r_step=1.0,
                 r_option=5.0, options=True),
}
"""Thesis defaults of each algorithm (fields of :class:`AlgoConfig`)."""

LABELS = {
    "single": "Single-agent Q-learning",
    "single_pref": "Single-agent Q-learning + ordering preference",
    "human_watch": "MAB-RL Human Watch",
    "robot_watch": "MAB-RL Robot Watch",
    "communicative": "MAB-RL Robot Communicative Actions",
    "hmab": "HMAB-RL Human Watch",
}


PROFILES: dict[str, dict[str, Any]] = {
    # The readings the thesis's text decides (docs/rl_environment.md, "Profiles"):
    # Algs 1-5 "Start in state s ∈ S" (BEST_PATH alone starts at start_state); Sec 5.6 "in
    # different intermediate states where options apply overall ... Testing knowledge of
    # primitives in this case would go against the goal"; Sec 5.5.2 "For each state we visit,
    # we keep track of the frequency ... for the action the person is taking".
    "thesis": dict(start="path", option_test="skip", frequency="visits"),
    # The earlier readings (every episode from the start state, inner option states
    # tested unless the greedy option matched, replies counted when asked); bit-identical to
    # the results of that time for the same seeds.
    "previous": dict(start="initial", option_test="executed", frequency="asked"),
}
"""Named sets of readings (fields of :class:`AlgoConfig`) applied on top of :data:`ALGORITHMS`."""

DEFAULT_PROFILE = "thesis"
"""The profile of :func:`algorithm_config` (and of ``hrcjax reproduce ch5``) by default."""


def algorithm_config(name: str, *, profile: str = DEFAULT_PROFILE,
                     **overrides: Any) -> AlgoConfig:
    """The thesis configuration of algorithm ``name`` (:data:`ALGORITHMS`) under the readings
    of ``profile`` (:data:`PROFILES`: ``"thesis"`` or ``"previous"``), with ``overrides``
    applied last."""
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; expected one of {tuple(ALGORITHMS)}")
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; expected one of {tuple(PROFILES)}")
    fields = {f.name for f in dataclasses.fields(AlgoConfig)}
    bad = set(overrides) - fields
    if bad:
        raise ValueError(f"unknown hyperparameters {sorted(bad)}; known: {sorted(fields)}")
    return AlgoConfig(name=name, **{**ALGORITHMS[name], **PROFILES[profile], **overrides})


DEFAULT_OBSERVATION = "objects+last"
"""The observation :func:`make_env` builds for a task with an object model
(``metadata["objects"]``); a task without one gets :data:`NO_OBJECTS_OBSERVATION`."""

NO_OBJECTS_OBSERVATION = "state"
"""The observation :func:`make_env` builds for a task without an object model: every task
state observed exactly (no object-presence features can be computed)."""


def default_observation(task: Task) -> str:
    """The observation :func:`make_env` uses for ``task`` unless told: ``"objects+last"``
    (:data:`DEFAULT_OBSERVATION`) when the task carries an object model in
    ``metadata["objects"]``, else ``"state"`` (:data:`NO_OBJECTS_OBSERVATION`)."""
    has_objects = bool(task.metadata) and task.metadata.get("objects") is not None
    return DEFAULT_OBSERVATION if has_objects else NO_OBJECTS_OBSERVATION


@functools.lru_cache(maxsize=32)
def _cached_env(cfg: AlgoConfig, task_name: str, max_steps: int | None,
                observation: str) -> HTMEnv:
    task, prefs = get_task(task_name), get_preferences(cfg.preferences)
    return build_env(
        task, prefs, cfg.scheme, observation=observation, num_comm=cfg.num_comm,
        options=default_options(task, prefs) if cfg.options else None,
        order_preference=cfg.order_preference, max_steps=max_steps,
    )


def make_env(cfg: AlgoConfig, task: TaskLike = "chair", prefs: PreferencesLike | None = None,
             *, options: OptionSet | None = None, max_steps: int | None = None,
             observation: str | None = None) -> HTMEnv:
    """The environment of algorithm ``cfg``: its scheme, preference set (``cfg.preferences``
    unless ``prefs``), options (when ``cfg.options``, unless ``options``:
    :func:`hrcjax.rl.options.default_options`, the task's sequential sub-tasks, which on the
    chair are Tables 5.4-5.5), communicative actions and ordering preference, on ``task``: a
    :class:`Task`, a built-in task by name (the chair by default; cached by name) or a task
    file's path (``.json``, ``.yaml``, ``.yml``; read on every call). ``prefs``: a
    (joint) preference set, a built-in name or a preference file's path
    (:func:`hrcjax.tasks.resolve.resolve_preferences`).

    ``observation`` is one of :data:`hrcjax.rl.env.OBSERVATIONS`; by default
    :func:`default_observation`: ``"objects+last"`` for a task with an object model
    (``metadata["objects"]``), ``"state"`` (every task state observed exactly) for a task
    without one. A task without an object model has no object features, so it needs
    ``prefs`` of its own leaves unless they are the chair's.

    Raises:
        ValueError: an unknown task or preference-set name, a missing file, or HMAB-RL
            (``cfg.options``) on a task whose options cannot be derived (a label preference
            set, no sequential sub-task of two or more steps): the message says to pass
            ``options=``."""
    if (isinstance(task, str) and not os.path.isfile(task) and prefs is None
            and options is None):
        t = resolve_task(task)  # a built-in name: the environment is cached by it
        obs = default_observation(t) if observation is None else observation
        return _cached_env(cfg, task, max_steps, obs)
    t = resolve_task(task)
    obs = default_observation(t) if observation is None else observation
    p = get_preferences(cfg.preferences) if prefs is None else resolve_preferences(prefs)
    opts = options if options is not None else (default_options(t, p) if cfg.options else None)
    return build_env(t, p, cfg.scheme, observation=obs, num_comm=cfg.num_comm, options=opts,
                     order_preference=cfg.order_preference, max_steps=max_steps)
