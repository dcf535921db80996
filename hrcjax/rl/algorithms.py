"""Q-learning (Alg 1), MAB-RL Human Watch / Robot Watch / Communicative (Algs 2-4) and
HMAB-RL Human Watch (Alg 5) as jitted sweeps.

Every algorithm is friend-or-foe Q-learning (friend) over joint actions:
``Q(x, a_r, a_h) <- (1 - alpha) Q(x, a_r, a_h) + alpha (r + gamma * max_{a'} Q(x', a'))``
(``max`` over all joint actions of the next observation row; 0 at a terminal state), with
70 % greedy / 30 % uniformly random robot actions. Rewards and ``alpha``, ``gamma`` default to
the values printed in Algorithms 1-5 (:data:`ALGORITHMS`); every one is a field of
:class:`AlgoConfig`.

Training is one jitted call: ``lax.scan`` over checkpoint budgets, a ``fori_loop`` over the
episodes between checkpoints, and per episode a bounded ``while_loop`` (or a fixed-length
``lax.scan`` with done-masking, ``inner="scan"``) over decision epochs capped at
``env.max_steps``; :func:`train_curves` vmaps over seeds and shards them across devices. The
Q tables are evaluated (Sec 5.6, :mod:`hrcjax.rl.evaluation`) at every budget of one long run;
``protocol="independent"`` trains a fresh run per budget instead (the thesis's protocol).
The default flat loop (``inner="while"``, ``unvisited="robot"``) keeps, beside the tables, each
row's robot-action values (:class:`_RowValues`), so a step reads ``A`` cached values for the
greedy choice and the Nash value instead of two ``A x H`` table rows, and draws its uniforms
with a written-out threefry (:func:`_threefry2x32`); both give bit-identical results.

Key stream (so that checkpointed and independent runs agree for shared keys): a seed key
splits into ``(k_train, k_eval)``; episode ``e`` (0-based) uses ``fold_in(k_train, e)``, its
step ``t`` ``fold_in(episode_key, t)``; the evaluation at budget ``B`` uses
``fold_in(k_eval, B)``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.rl import evaluation
from hrcjax.rl.env import HTMEnv, build_env, reset, reset_u, step_u
from hrcjax.rl.options import chair_options
from hrcjax.rl.policy import (
    Learner,
    argmax_tie,
    check_unvisited,
    greedy_action,
    init_learner,
    nash_value,
    robot_values,
    row_index,
)

__all__ = [
    "ALGORITHMS",
    "AlgoConfig",
    "algorithm_config",
    "make_env",
    "EpisodeStats",
    "run_episode",
    "run_episodes",
    "update",
    "select_action",
    "select_action_u",
    "step_uniforms",
    "train",
    "train_curves",
]


@dataclasses.dataclass(frozen=True)
class AlgoConfig:
    """Hyperparameters of one algorithm (hashable: a static argument).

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
        nash: HMAB-RL bootstrap: ``"own"`` (the table being updated, Alg 5) or ``"combined"``
            (max over primitives and options).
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
    nash: str = "own"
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
        if self.nash not in ("own", "combined"):
            raise ValueError(f"nash must be 'own' or 'combined', got {self.nash!r}")
        if self.scheme == "communicative" and self.num_comm < 1:
            raise ValueError("the communicative algorithm needs num_comm >= 1")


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


def algorithm_config(name: str, **overrides: Any) -> AlgoConfig:
    """The thesis configuration of algorithm ``name`` with ``overrides`` applied."""
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; expected one of {tuple(ALGORITHMS)}")
    fields = {f.name for f in dataclasses.fields(AlgoConfig)}
    bad = set(overrides) - fields
    if bad:
        raise ValueError(f"unknown hyperparameters {sorted(bad)}; known: {sorted(fields)}")
    return AlgoConfig(name=name, **{**ALGORITHMS[name], **overrides})


@functools.lru_cache(maxsize=32)
def _cached_env(cfg: AlgoConfig, task_name: str, max_steps: int | None) -> HTMEnv:
    from hrcjax.tasks import get_preferences, get_task

    return build_env(
        get_task(task_name), get_preferences(cfg.preferences), cfg.scheme,
        num_comm=cfg.num_comm, options=chair_options() if cfg.options else None,
        order_preference=cfg.order_preference, max_steps=max_steps,
    )


def make_env(cfg: AlgoConfig, task: Any = "chair", prefs: Any = None, *, options: Any = None,
             max_steps: int | None = None) -> HTMEnv:
    """The environment of algorithm ``cfg`` (built-in task by name is cached)."""
    if isinstance(task, str) and prefs is None and options is None:
        return _cached_env(cfg, task, max_steps)
    from hrcjax.tasks import get_preferences, get_task

    t = get_task(task) if isinstance(task, str) else task
    p = get_preferences(cfg.preferences) if prefs is None else prefs
    opts = options if options is not None else (chair_options() if cfg.options else None)
    return build_env(t, p, cfg.scheme, num_comm=cfg.num_comm, options=opts,
                     order_preference=cfg.order_preference, max_steps=max_steps)


class EpisodeStats(NamedTuple):
    """Per-episode counts (int32): decision epochs, primitive steps, invalid actions, whether
    the task was completed; and the return (float32)."""

    decisions: jax.Array
    primitive_steps: jax.Array
    invalid: jax.Array
    completed: jax.Array
    ret: jax.Array


def select_action(env: HTMEnv, cfg: AlgoConfig, learner: Learner, obs, key: jax.Array):
    """Epsilon-greedy robot action: greedy with probability ``cfg.greedy``."""
    return select_action_u(env, cfg, learner, obs, jax.random.uniform(key, (3,)))


def select_action_u(env: HTMEnv, cfg: AlgoConfig, learner: Learner, obs, u: jax.Array):
    """:func:`select_action` driven by three uniforms ``u (3,)`` (explore, random action,
    tie-break)."""
    u_explore, u_action, u_tie = u[0], u[1], u[2]
    n_actions = env.R + env.num_comm + env.num_robot_options
    g = greedy_action(env, learner, obs.x, obs.human, u_tie, cfg.tie_break, cfg.unvisited)
    rnd = jnp.minimum(jnp.floor(u_action * n_actions), n_actions - 1).astype(jnp.int32)
    return jnp.where(u_explore < cfg.greedy, g, rnd)


class _Entries(NamedTuple):
    row: jax.Array
    a: jax.Array
    h: jax.Array
    new: jax.Array
    write: jax.Array
    xo: jax.Array
    o: jax.Array
    oh: jax.Array
    new_o: jax.Array
    write_o: jax.Array
    freq_new: jax.Array


def _update_entries(env: HTMEnv, cfg: AlgoConfig, params, learner: Learner, obs, action, info,
                    obs_next, active, nash_next=None) -> tuple[_Entries, jax.Array]:
    """The table entries one step writes (index, new value, whether to write) and its reward;
    reading the tables only (the writes are applied by :func:`_apply`). ``nash_next``: the
    friend Nash values ``(primitives, options)`` of the next observation's rows if already
    known (the training loop's row-value cache), else computed from the tables."""
    R = env.R
    active = jnp.asarray(active)
    row = row_index(env, obs.x, obs.human)
    row_next = row_index(env, obs_next.x, obs_next.human)
    terminal_next = params.terminal[info.s_next]
    reward = jnp.where(
        ~info.valid, cfg.r_invalid,
        jnp.where(info.final, cfg.r_final,
                  jnp.where(info.option, cfg.r_option, cfg.r_step + info.bonus * cfg.r_pref)),
    ).astype(jnp.float32)
    h = jnp.clip(info.h, 0, env.H - 1)
    freq_new = jnp.float32(0.0)
    if env.scheme == "communicative":
        inc = (info.communicated & active).astype(jnp.float32)
        f_row = learner.freq[row]
        freq_new = f_row[h] + inc
        certainty = freq_new / jnp.maximum(f_row.sum() + inc, 1.0)
        r_comm = jnp.where(certainty < 1.0, cfg.r_comm_uncertain, cfg.r_comm_certain)
        reward = jnp.where(info.communicated, r_comm, reward).astype(jnp.float32)
    if nash_next is None:
        nash_prim = nash_value(learner.q[row_next], cfg.unvisited,
                               joint=env.scheme == "robot_watch")
    else:
        nash_prim = nash_next[0]
    o = jnp.int32(0)
    oh = jnp.int32(0)
    new_o = jnp.float32(0.0)
    write_o = jnp.bool_(False)
    if env.has_options:
        nash_opt = (nash_value(learner.q_opt[obs_next.x], cfg.unvisited) if nash_next is None
                    else nash_next[1])
        if cfg.nash == "combined":
            nash_prim = nash_opt = jnp.maximum(nash_prim, nash_opt)
        o = jnp.clip(action - R, 0, env.num_robot_options - 1)
        oh = jnp.clip(info.h, 0, env.num_human_options - 1)
        target_o = reward + cfg.gamma * jnp.where(terminal_next, 0.0, nash_opt)
        old_o = jnp.nan_to_num(learner.q_opt[obs.x, o, oh], nan=0.0)
        new_o = (1 - cfg.alpha) * old_o + cfg.alpha * target_o
        write_o = info.option & active
    a = jnp.clip(action, 0, learner.q.shape[1] - 1)
    target = reward + cfg.gamma * jnp.where(terminal_next, 0.0, nash_prim)
    old = jnp.nan_to_num(learner.q[row, a, h], nan=0.0)
    new = (1 - cfg.alpha) * old + cfg.alpha * target
    write = ~info.option & active
    e = _Entries(row=row, a=a, h=h, new=new, write=write, xo=obs.x, o=o, oh=oh, new_o=new_o,
                 write_o=write_o, freq_new=freq_new)
    return e, reward


def _apply(env: HTMEnv, learner: Learner, e: _Entries, batch: bool) -> Learner:
    """Writes the entries (one seed, or with ``batch`` a leading seeds axis on both). The
    batched form scatters into the stacked tables directly, so that XLA updates them in
    place."""
    lead = (jnp.arange(e.row.shape[0]),) if batch else ()
    q = learner.q
    idx = (*lead, e.row, e.a, e.h)
    q = q.at[idx].set(jnp.where(e.write, e.new, q[idx]))
    q_opt, freq = learner.q_opt, learner.freq
    if env.has_options:
        io = (*lead, e.xo, e.o, e.oh)
        q_opt = q_opt.at[io].set(jnp.where(e.write_o, e.new_o, q_opt[io]))
    if env.scheme == "communicative":  # set, not add: the write then follows the read
        freq = freq.at[(*lead, e.row, e.h)].set(e.freq_new)
    return Learner(q=q, q_opt=q_opt, freq=freq)


def update(env: HTMEnv, cfg: AlgoConfig, params, learner: Learner, obs, action, info,
           obs_next, active: jax.Array | bool = True) -> tuple[Learner, jax.Array]:
    """The reward of one step and the Q update (Eq. 5.3 with the friend Nash value 5.4) for
    one seed. With ``active`` False nothing changes (done-masking, applied to the updated
    entries only so that no table is copied).

    Returns (learner', reward)."""
    e, reward = _update_entries(env, cfg, params, learner, obs, action, info, obs_next, active)
    return _apply(env, learner, e, batch=False), reward


def _batch_update(env, cfg, params, learner, obs, action, info, obs_next, active):
    e, reward = jax.vmap(
        lambda lrn, o, a, i, o2, act: _update_entries(env, cfg, params, lrn, o, a, i, o2, act)
    )(learner, obs, action, info, obs_next, active)
    lrn = jax.vmap(lambda lr, ee: _apply(env, lr, ee, batch=False))(learner, e)
    return lrn, reward


def _masked(done, new, old):
    return jax.tree.map(
        lambda n, o: jnp.where(done.reshape(done.shape + (1,) * (n.ndim - done.ndim)), o, n),
        new, old)


def _batch_step(env: HTMEnv, cfg: AlgoConfig, params, carry, t, ep_keys):
    """One decision epoch of a batch of seeds (leading axis ``N`` on every carry leaf)."""
    obs, st, learner, stats, done = carry
    u = jax.vmap(lambda k: step_uniforms(k, t))(ep_keys)
    action = jax.vmap(lambda lrn, o, uu: select_action_u(env, cfg, lrn, o, uu))(
        learner, obs, u[:, :3])
    obs2, st2, done2, info = jax.vmap(lambda uu, s, a: step_u(uu, env, s, a, params))(
        u[:, 3:], st, action)
    learner2, reward = _batch_update(env, cfg, params, learner, obs, action, info, obs2, ~done)
    live = (~done).astype(jnp.int32)
    stats2 = EpisodeStats(
        decisions=stats.decisions + live,
        primitive_steps=stats.primitive_steps + live * info.primitive_steps,
        invalid=stats.invalid + live * (~info.valid).astype(jnp.int32),
        completed=stats.completed | (live * info.final.astype(jnp.int32)),
        ret=stats.ret + jnp.where(done, 0.0, reward),
    )
    obs2, st2 = _masked(done, (obs2, st2), (obs, st))
    return (obs2, st2, learner2, stats2, done | done2)


def run_episodes(
    keys: jax.Array, env: HTMEnv, cfg: AlgoConfig, params, learner: Learner,
    inner: str = "while",
) -> tuple[Learner, EpisodeStats]:
    """One training episode for each of ``N`` seeds (``keys (N,)``, ``learner`` with leading
    axis ``N``), at most ``env.max_steps`` decision epochs each.

    ``env``, ``cfg`` and ``inner`` are static. ``inner="while"`` stops when every seed's
    episode has ended, ``"scan"`` always runs ``max_steps`` steps; steps after a seed's
    episode ended are masked out (only the touched table entries are masked, never whole
    tables), so both give identical results.
    """
    N = keys.shape[0]
    ep_keys = keys
    obs, st = jax.vmap(lambda k: reset(k, env, params))(keys)
    zero = jnp.zeros(N, jnp.int32)
    stats = EpisodeStats(zero, zero, zero, zero, jnp.zeros(N, jnp.float32))
    carry = (obs, st, learner, stats, jnp.zeros(N, bool))
    if inner == "scan":
        carry, _ = jax.lax.scan(
            lambda c, t: (_batch_step(env, cfg, params, c, t, ep_keys), None), carry,
            jnp.arange(env.max_steps))
    elif inner == "while":
        def body(c):
            t, inner_c = c
            return t + 1, _batch_step(env, cfg, params, inner_c, t, ep_keys)

        _, carry = jax.lax.while_loop(lambda c: ~jnp.all(c[1][4]), body, (jnp.int32(0), carry))
    else:
        raise ValueError(f"inner must be 'while' or 'scan', got {inner!r}")
    return carry[2], carry[3]


def run_episode(key: jax.Array, env: HTMEnv, cfg: AlgoConfig, params, learner: Learner,
                inner: str = "while") -> tuple[Learner, EpisodeStats]:
    """One training episode of one seed (see :func:`run_episodes`)."""
    lrn, st = run_episodes(key[None], env, cfg, params, jax.tree.map(lambda a: a[None], learner),
                           inner)
    return jax.tree.map(lambda a: a[0], lrn), jax.tree.map(lambda a: a[0], st)


def _check_budgets(budgets: Sequence[int]) -> np.ndarray:
    b = np.asarray(budgets, dtype=np.int64).reshape(-1)
    if b.size == 0:
        raise ValueError("budgets must not be empty")
    if np.any(b < 0) or np.any(np.diff(b) <= 0):
        raise ValueError(f"budgets must be non-negative and strictly increasing, got {list(b)}")
    return b.astype(np.int32)


def step_uniforms(episode_key: jax.Array, t: jax.Array) -> jax.Array:
    """The six uniforms of decision epoch ``t`` of an episode: three for the robot's choice
    (:func:`select_action_u`), three for the human (:func:`hrcjax.rl.env.step_u`)."""
    return jax.random.uniform(jax.random.fold_in(episode_key, t), (6,))


# Threefry-2x32 written out in plain jnp ops, bit-identical to ``jax.random`` with the default
# threefry key (``fold_in``, and ``uniform`` with ``jax_threefry_partitionable``, the default).
# On CPU jax lowers each threefry call to a rolled 5-iteration while loop of small kernels;
# written out, XLA fuses the hash into one kernel. The training loop uses it on raw key data
# when the keys are threefry keys (:func:`_raw_threefry`), and jax.random otherwise.
_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def _threefry2x32(k1, k2, x1, x2):
    ks = (k1, k2, k1 ^ k2 ^ jnp.uint32(0x1BD11BDA))
    x1, x2 = x1 + ks[0], x2 + ks[1]
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x1 = x1 + x2
            x2 = x1 ^ ((x2 << jnp.uint32(r)) | (x2 >> jnp.uint32(32 - r)))
        x1 = x1 + ks[(i + 1) % 3]
        x2 = x2 + ks[(i + 2) % 3] + jnp.uint32(i + 1)
    return x1, x2


def _raw_threefry(keys: jax.Array) -> bool:
    """Whether :func:`_threefry2x32` reproduces ``jax.random`` for ``keys``."""
    return (str(jax.random.key_impl(keys)) == "threefry2x32"
            and bool(jax.config.jax_threefry_partitionable))


class _RawRNG(NamedTuple):
    """``fold_in`` and ``uniform`` of one raw key ``kd = key_data(key) (2,)``."""

    impl: Any  # None: the written-out threefry

    def fold_in(self, kd: jax.Array, data: jax.Array) -> jax.Array:
        d = jnp.asarray(data).astype(jnp.uint32)
        if self.impl is not None:
            return jax.random.key_data(
                jax.random.fold_in(jax.random.wrap_key_data(kd, impl=self.impl), d))
        o1, o2 = _threefry2x32(kd[0], kd[1], jnp.uint32(0), d)
        return jnp.stack([o1, o2])

    def uniform(self, kd: jax.Array, n: int) -> jax.Array:
        if self.impl is not None:
            return jax.random.uniform(jax.random.wrap_key_data(kd, impl=self.impl), (n,))
        c = jnp.arange(n, dtype=jnp.uint32)
        o1, o2 = _threefry2x32(kd[0], kd[1], jnp.zeros_like(c), c)
        bits = (o1 ^ o2) >> jnp.uint32(9) | jnp.uint32(0x3F800000)
        return jax.lax.bitcast_convert_type(bits, jnp.float32) - jnp.float32(1.0)

    def step_uniforms(self, kd: jax.Array, t: jax.Array) -> jax.Array:
        """:func:`step_uniforms` of a raw episode key."""
        return self.uniform(self.fold_in(kd, t), 6)

    def episode_start(self, env: HTMEnv, params, kd_train: jax.Array, e):
        """:func:`_episode_start` of a raw key; the episode key comes back raw."""
        ek = self.fold_in(kd_train, e)
        obs, st = reset_u(self.uniform(ek, 1)[0], env, params)
        return obs, st, ek


def _episode_start(env: HTMEnv, params, k_train, e):
    """(obs, env state, episode key) of episode ``e`` of one seed; the reset uses
    ``uniform(episode_key)``, step ``t`` :func:`step_uniforms`."""
    ek = jax.random.fold_in(k_train, e)
    obs, st = reset(ek, env, params)
    return obs, st, ek


class _RowValues(NamedTuple):
    """Caches of the flat training loop (``unvisited="robot"``), derived from the tables: ``v
    (N, Xq, A)`` the value of each robot action in each Q row (:func:`robot_values`; robot
    watch, whose Nash value is over joint entries: the best joint entry, never-met ones at 0)
    and ``vo (N, X, OR)`` the same for options. A row's greedy choice (human watch,
    communicative) and its Nash value (the max) read ``A`` cached values instead of the ``A x
    H`` row of the table; a step's write updates one cached value from the written ``(row,
    a)`` entries."""

    v: jax.Array
    vo: jax.Array


def _action_value(env: HTMEnv, values: jax.Array) -> jax.Array:
    """``values (..., H)`` of one robot action -> its cached value (see :class:`_RowValues`)."""
    if env.scheme == "robot_watch":
        return jnp.max(jnp.nan_to_num(values, nan=0.0), axis=-1)
    return robot_values(values)


def _init_row_values(env: HTMEnv, N: int) -> _RowValues:
    """The caches of untouched (NaN) tables: every value is 0."""
    X, H = env.num_obs, env.H
    Xq = X * (H + 1) if env.scheme == "communicative" else X
    v = jnp.zeros((N, Xq, env.R + env.num_comm), jnp.float32)
    vo = (jnp.zeros((N, X, env.num_robot_options), jnp.float32) if env.has_options
          else jnp.zeros((N, 1, 1), jnp.float32))
    return _RowValues(v=v, vo=vo)


def _fast_step(env: HTMEnv, cfg: AlgoConfig, params, learner: Learner, rv: _RowValues, obs, st,
               u, active):
    """One decision epoch of a batch of seeds with the row-value cache (``unvisited="robot"``):
    the same action, transition and table writes as :func:`select_action_u`,
    :func:`hrcjax.rl.env.step_u` and :func:`update`."""
    N = obs.x.shape[0]
    n = jnp.arange(N)
    R, H = env.R, env.H
    tie = jax.vmap(lambda v, uu: argmax_tie(v, uu, cfg.tie_break))
    row = row_index(env, obs.x, obs.human)
    v_row = rv.v[n, row]  # (N, A)
    u_tie = u[:, 2]
    if env.scheme == "robot_watch":
        g = tie(jnp.nan_to_num(learner.q[n, obs.x, :, obs.human], nan=0.0), u_tie)
    elif env.scheme == "communicative":
        joint = tie(v_row, u_tie)
        col = learner.q[n, row, :, jnp.maximum(obs.human, 0)]
        g = jnp.where(obs.human >= 0, tie(jnp.nan_to_num(col, nan=0.0), u_tie), joint)
    elif env.has_options:
        g = tie(jnp.concatenate([v_row, rv.vo[n, obs.x]], axis=-1), u_tie)
    else:
        g = tie(v_row, u_tie)
    n_actions = R + env.num_comm + env.num_robot_options
    rnd = jnp.minimum(jnp.floor(u[:, 1] * n_actions), n_actions - 1).astype(jnp.int32)
    action = jnp.where(u[:, 0] < cfg.greedy, g, rnd)
    obs2, st2, done, info = jax.vmap(lambda uu, s, a: step_u(uu, env, s, a, params))(
        u[:, 3:], st, action)
    row_next = row_index(env, obs2.x, obs2.human)
    nash_prim = jnp.max(rv.v[n, row_next], axis=-1)
    nash_opt = jnp.max(rv.vo[n, obs2.x], axis=-1) if env.has_options else nash_prim
    e, _ = jax.vmap(
        lambda lrn, o, a, i, o2, act, nn: _update_entries(env, cfg, params, lrn, o, a, i, o2,
                                                          act, nn)
    )(learner, obs, action, info, obs2, active, (nash_prim, nash_opt))
    # The written action's entries after the write (row == e.row) give its new cached value.
    # Every table write takes its old value from these gathers, so that XLA reads before it
    # writes and updates the tables in place (no copy).
    at_h = jnp.arange(H) == e.h[:, None]
    qa_old = learner.q[n, e.row, e.a]  # (N, H)
    qa = jnp.where(at_h, e.new[:, None], qa_old)
    old_q = jnp.take_along_axis(qa_old, e.h[:, None], axis=1)[:, 0]
    q = learner.q.at[n, e.row, e.a, e.h].set(jnp.where(e.write, e.new, old_q))
    old_v = jnp.take_along_axis(v_row, e.a[:, None], axis=1)[:, 0]
    v = rv.v.at[n, e.row, e.a].set(jnp.where(e.write, _action_value(env, qa), old_v))
    q_opt, vo, freq = learner.q_opt, rv.vo, learner.freq
    if env.has_options:
        OH = env.num_human_options
        at_oh = jnp.arange(OH) == e.oh[:, None]
        qo_old = q_opt[n, e.xo, e.o]  # (N, OH)
        qo = jnp.where(at_oh, e.new_o[:, None], qo_old)
        old_qo = jnp.take_along_axis(qo_old, e.oh[:, None], axis=1)[:, 0]
        q_opt = q_opt.at[n, e.xo, e.o, e.oh].set(jnp.where(e.write_o, e.new_o, old_qo))
        idx = (n, e.xo, e.o)
        vo = vo.at[idx].set(jnp.where(e.write_o, robot_values(qo), vo[idx]))
    if env.scheme == "communicative":
        freq = freq.at[n, e.row, e.h].set(e.freq_new)
    learner = Learner(q=q, q_opt=q_opt, freq=freq)
    return learner, _RowValues(v=v, vo=vo), obs2, st2, done, info


def _train_impl(keys, budgets, env: HTMEnv, cfg: AlgoConfig, n_test: int, inner: str):
    """A batch of seeds ``keys (N,)``: train through the budgets, evaluating at each.

    ``inner="while"``: one flat loop of decision epochs per budget segment in which every seed
    runs its own episodes back to back (auto-reset) until it has completed the segment's
    episodes, the loop ending when every seed has; ``inner="scan"``: a ``fori_loop`` over the
    episodes of :func:`run_episodes`. Both give identical results (same keys per episode and
    step, masked steps change nothing).
    """
    params = env.params()
    N = keys.shape[0]
    ks = jax.vmap(jax.random.split)(keys)
    k_train, k_eval = ks[:, 0], ks[:, 1]
    learner0 = jax.tree.map(lambda a: jnp.broadcast_to(a, (N,) + a.shape),
                            init_learner(env, cfg.unvisited))
    zero = jnp.zeros(N, jnp.int32)
    totals0 = (zero, zero, zero)

    def evaluate_all(learner, b):
        return jax.vmap(lambda k, lrn: evaluation.evaluate(
            jax.random.fold_in(k, b), env, cfg.tie_break, params, lrn, n_test, cfg.unvisited,
            cfg.test_ties, cfg.option_mismatch)
        )(k_eval, learner)

    if inner == "scan":
        def episode(e, c):
            learner, totals = c
            ep_keys = jax.vmap(lambda k: jax.random.fold_in(k, e))(k_train)
            learner, st = run_episodes(ep_keys, env, cfg, params, learner, "scan")
            return learner, (totals[0] + st.decisions, totals[1] + st.primitive_steps,
                             totals[2] + st.completed)

        def segment(c, b):
            learner, e0, totals = c
            learner, totals = jax.lax.fori_loop(e0, b, episode, (learner, totals))
            return (learner, b, totals), (evaluate_all(learner, b), totals)

        (learner, _, _), (ev, totals) = jax.lax.scan(
            segment, (learner0, jnp.int32(0), totals0), jnp.asarray(budgets))
    elif inner == "while":
        rng = _RawRNG(None if _raw_threefry(keys) else jax.random.key_impl(keys))
        kd_train = jax.random.key_data(k_train)
        obs0, st0, sk0 = jax.vmap(lambda k: rng.episode_start(env, params, k, 0))(kd_train)
        fast = cfg.unvisited == "robot"
        # per seed: episode index in ep; the uniforms of the coming step are carried (computed
        # at the end of the previous iteration) so that XLA materialises them once
        run0 = (obs0, st0, sk0, zero, totals0, jax.vmap(rng.step_uniforms)(sk0, st0.t))
        learner0 = (learner0, _init_row_values(env, N) if fast else None)

        def body(c, b):
            (learner, rv), (obs, st, sk, ep, totals, u) = c
            active = ep < b
            if fast:
                learner, rv, obs2, st2, done, info = _fast_step(env, cfg, params, learner, rv,
                                                                obs, st, u, active)
            else:
                action = jax.vmap(lambda lrn, o, uu: select_action_u(env, cfg, lrn, o, uu))(
                    learner, obs, u[:, :3])
                obs2, st2, done, info = jax.vmap(
                    lambda uu, s, a: step_u(uu, env, s, a, params))(u[:, 3:], st, action)
                learner, _ = _batch_update(env, cfg, params, learner, obs, action, info, obs2,
                                           active)
            live = active.astype(jnp.int32)
            totals = (totals[0] + live, totals[1] + live * info.primitive_steps,
                      totals[2] + live * info.final.astype(jnp.int32))
            ended = done & active
            ep2 = ep + ended.astype(jnp.int32)
            nobs, nst, nsk = jax.vmap(lambda k, e: rng.episode_start(env, params, k, e))(
                kd_train, ep2)
            obs2, st2, sk2 = _masked(~ended, (nobs, nst, nsk), (obs2, st2, sk))
            obs2, st2 = _masked(~active, (obs2, st2), (obs, st))
            u2 = jax.vmap(rng.step_uniforms)(sk2, st2.t)
            return (learner, rv), (obs2, st2, sk2, ep2, totals, u2)

        def segment(c, b):
            lrn, run = jax.lax.while_loop(lambda c: jnp.any(c[1][3] < b),
                                          lambda c: body(c, b), c)
            return (lrn, run), (evaluate_all(lrn[0], b), run[4])

        ((learner, _), _), (ev, totals) = jax.lax.scan(segment, (learner0, run0),
                                                       jnp.asarray(budgets))
    else:
        raise ValueError(f"inner must be 'while' or 'scan', got {inner!r}")
    outs = {"errors": ev["errors"], "asks": ev["asks"], "order_ok": ev["order_ok"],
            "decisions": totals[0], "primitive_steps": totals[1], "completed": totals[2]}
    outs = jax.tree.map(lambda a: jnp.swapaxes(a, 0, 1), outs)  # (N, K, ...)
    return outs, learner


_train_batch = jax.jit(_train_impl, static_argnames=("env", "cfg", "n_test", "inner"))


def train(key: jax.Array, env: HTMEnv, cfg: AlgoConfig, budgets: Sequence[int],
          n_test: int = 5, inner: str = "while") -> tuple[dict, Learner]:
    """One seed: returns (curve dict of ``(K, ...)`` arrays, learner after the last budget)."""
    b = _check_budgets(budgets)
    outs, learner = _train_batch(key[None], jnp.asarray(b), env, cfg, int(n_test), inner)
    return jax.tree.map(lambda a: a[0], outs), jax.tree.map(lambda a: a[0], learner)


def train_curves(
    key: jax.Array,
    env: HTMEnv,
    cfg: AlgoConfig,
    budgets: Sequence[int],
    n_seeds: int,
    n_test: int = 5,
    protocol: str = "checkpoint",
    inner: str = "while",
    devices: Any = None,
    return_learner: bool = False,
) -> dict[str, np.ndarray]:
    """Errors-vs-episodes curves of ``n_seeds`` seeds in one jitted call.

    Args:
        key: master key; seed ``i`` uses ``fold_in(key, i)``.
        env, cfg: environment and algorithm (static).
        budgets: strictly increasing episode budgets ``(K,)``.
        n_seeds: number of independent training runs.
        n_test: random test trajectories per trained table (Sec 5.6: 5).
        protocol: ``"checkpoint"`` (evaluate one long run at every budget, SPEC §5) or
            ``"independent"`` (a fresh run per budget, the thesis's protocol; seed ``i`` at
            budget ``B`` uses ``fold_in(fold_in(key, i), B)``).
        inner: ``"while"`` or ``"scan"`` (see :func:`run_episodes`).
        devices: a device list or mesh to shard the seeds across (None: default device).

    Returns:
        numpy arrays: ``errors (n_seeds, K, n_test)`` errors per test trajectory, ``asks``
        (same shape, communicative actions at test time), ``order_ok (n_seeds, K)``,
        ``decisions``, ``primitive_steps``, ``completed`` ``(n_seeds, K)`` cumulative over the
        training episodes; with ``return_learner`` also ``learner`` (tables after the last
        budget, leading axis ``n_seeds``).
    """
    b = _check_budgets(budgets)
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be >= 1, got {n_seeds}")
    if n_test < 1:
        raise ValueError(f"n_test must be >= 1, got {n_test}")
    if protocol not in ("checkpoint", "independent"):
        raise ValueError(f"protocol must be 'checkpoint' or 'independent', got {protocol!r}")
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(n_seeds))

    def call(ks, bud):
        bud = jnp.asarray(bud)
        if devices is None:
            return _train_batch(ks, bud, env, cfg, int(n_test), inner)
        from hrcjax.sharding import shard_runs

        return shard_runs(lambda kk: _train_impl(kk, bud, env, cfg, int(n_test), inner), ks,
                          devices=devices)

    if protocol == "checkpoint":
        outs, learner = call(keys, b)
        res = {k: np.asarray(v) for k, v in outs.items()}
    else:
        parts = []
        for B in b:
            kb = jax.vmap(lambda k, B=B: jax.random.fold_in(k, int(B)))(keys)
            outs, learner = call(kb, np.array([B], np.int32))
            parts.append({k: np.asarray(v) for k, v in outs.items()})
        res = {k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[0]}
    if return_learner:
        res["learner"] = jax.tree.map(np.asarray, learner)
    return res
