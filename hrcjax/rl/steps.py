"""One learning step of the Ch 5 algorithms (Algs 1-5): the robot's epsilon-greedy choice,
the environment step and the Q update, in two forms that give bit-identical results.

Every algorithm is friend-or-foe Q-learning (friend) over joint actions (Eq. 5.3 with the
friend Nash value 5.4):
``Q(x, a_r, a_h) <- (1 - alpha) Q(x, a_r, a_h) + alpha (r + gamma * max_{a'} Q(x', a'))``
(``max`` over all joint actions of the next observation row; 0 at a terminal state), with
70 % greedy / 30 % uniformly random robot actions. Rewards and ``alpha``, ``gamma`` are the
fields of :class:`hrcjax.rl.configs.AlgoConfig` (defaults: Algorithms 1-5).

- :func:`reference_step`: :func:`select_action_u`, :func:`hrcjax.rl.env.step_u` and
  :func:`update` of a batch of seeds, reading the Q tables (any ``unvisited``);
- :func:`cached_step`: the same step with ``unvisited="robot"`` reading, beside the tables,
  each row's robot-action values (:class:`RowValues`): ``A`` cached values for the greedy
  choice and the Nash value instead of two ``A x H`` table rows.

Both share ``_update_entries`` (what a step writes); ``tests/rl/test_rl_steps.py`` checks
them equal write by write, ``tests/rl/test_rl_algorithms.py`` both training loops against a
plain Python reference.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from hrcjax.rl.configs import AlgoConfig
from hrcjax.rl.env import EnvParams, EnvState, HTMEnv, Obs, StepInfo, step_u
from hrcjax.rl.policy import (
    Learner,
    _hash_noise,
    greedy_action,
    nash_value,
    robot_values,
    row_index,
)

__all__ = ["select_action", "select_action_u", "update", "reference_step", "RowValues",
           "init_row_values", "cached_step", "row_max", "argmax_tie_rows"]


# --------------------------------------------------------------------------------------------
# The robot's choice


def select_action(env: HTMEnv, cfg: AlgoConfig, learner: Learner, obs: Obs,
                  key: jax.Array) -> jax.Array:
    """Epsilon-greedy robot action: greedy with probability ``cfg.greedy``."""
    return select_action_u(env, cfg, learner, obs, jax.random.uniform(key, (3,)))


def select_action_u(env: HTMEnv, cfg: AlgoConfig, learner: Learner, obs: Obs,
                    u: jax.Array) -> jax.Array:
    """:func:`select_action` driven by three uniforms ``u (3,)`` (explore, random action,
    tie-break)."""
    u_explore, u_action, u_tie = u[0], u[1], u[2]
    n_actions = env.R + env.num_comm + env.num_robot_options
    g = greedy_action(env, learner, obs.x, obs.human, u_tie, tie_break=cfg.tie_break,
                      unvisited=cfg.unvisited)
    rnd = jnp.minimum(jnp.floor(u_action * n_actions), n_actions - 1).astype(jnp.int32)
    return jnp.where(u_explore < cfg.greedy, g, rnd)


# --------------------------------------------------------------------------------------------
# The Q update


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


def _reward(env: HTMEnv, cfg: AlgoConfig, learner: Learner, row: jax.Array, h: jax.Array,
            info: StepInfo, active: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The step's reward (Algorithms 1-5) and, communicative scheme, the count ``freq[row,
    h]`` after it (Alg 4's certainty is the relative frequency of the human's action ``h``
    in the row). ``cfg.frequency``: ``"asked"`` counts ``h`` when the robot asks,
    ``"visits"`` on every step taken in the row (Sec 5.5.2)."""
    reward = jnp.where(
        ~info.valid, cfg.r_invalid,
        jnp.where(info.final, cfg.r_final,
                  jnp.where(info.option, cfg.r_option, cfg.r_step + info.bonus * cfg.r_pref)),
    ).astype(jnp.float32)
    freq_new = jnp.float32(0.0)
    if env.scheme == "communicative":
        counts = info.communicated if cfg.frequency == "asked" else jnp.bool_(True)
        inc = (counts & active).astype(jnp.float32)
        f_row = learner.freq[row]
        freq_new = f_row[h] + inc
        certainty = freq_new / jnp.maximum(f_row.sum() + inc, 1.0)
        r_comm = jnp.where(certainty < 1.0, cfg.r_comm_uncertain, cfg.r_comm_certain)
        reward = jnp.where(info.communicated, r_comm, reward).astype(jnp.float32)
    return reward, freq_new


def _update_entries(env: HTMEnv, cfg: AlgoConfig, params: EnvParams, learner: Learner, obs: Obs,
                    action: jax.Array, info: StepInfo, obs_next: Obs, active: jax.Array | bool,
                    nash_next: tuple[jax.Array, jax.Array] | None = None,
                    rows: tuple[jax.Array, jax.Array] | None = None,
                    ) -> tuple[_Entries, jax.Array]:
    """The table entries one step writes (index, new value, whether to write) and its reward;
    reading the tables only (the writes are applied by ``_apply``). ``nash_next``: the
    friend Nash values ``(primitives, options)`` of the next observation's rows if already
    known (the training loop's row-value cache), else computed from the tables. ``rows``: the
    written entries' rows ``(q[row, a, :] (H,), q_opt[x, o, :] (OH,))`` if already read, else
    the old values are read from the tables."""
    R = env.R
    active = jnp.asarray(active)
    row = row_index(env, obs.x, obs.human)
    row_next = row_index(env, obs_next.x, obs_next.human)
    terminal_next = params.terminal[info.s_next]
    h = jnp.clip(info.h, 0, env.H - 1)
    reward, freq_new = _reward(env, cfg, learner, row, h, info, active)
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
        old_o = jnp.nan_to_num(learner.q_opt[obs.x, o, oh] if rows is None else rows[1][oh],
                               nan=0.0)
        new_o = (1 - cfg.alpha) * old_o + cfg.alpha * target_o
        write_o = info.option & active
    a = jnp.clip(action, 0, learner.q.shape[1] - 1)
    target = reward + cfg.gamma * jnp.where(terminal_next, 0.0, nash_prim)
    old = jnp.nan_to_num(learner.q[row, a, h] if rows is None else rows[0][h], nan=0.0)
    new = (1 - cfg.alpha) * old + cfg.alpha * target
    write = ~info.option & active
    e = _Entries(row=row, a=a, h=h, new=new, write=write, xo=obs.x, o=o, oh=oh, new_o=new_o,
                 write_o=write_o, freq_new=freq_new)
    return e, reward


def _apply(env: HTMEnv, learner: Learner, e: _Entries) -> Learner:
    """Writes the entries of one seed."""
    q = learner.q
    idx = (e.row, e.a, e.h)
    q = q.at[idx].set(jnp.where(e.write, e.new, q[idx]))
    q_opt, freq = learner.q_opt, learner.freq
    if env.has_options:
        io = (e.xo, e.o, e.oh)
        q_opt = q_opt.at[io].set(jnp.where(e.write_o, e.new_o, q_opt[io]))
    if env.scheme == "communicative":  # set, not add: the write then follows the read
        freq = freq.at[e.row, e.h].set(e.freq_new)
    return Learner(q=q, q_opt=q_opt, freq=freq)


def update(env: HTMEnv, cfg: AlgoConfig, params: EnvParams, learner: Learner, obs: Obs,
           action: jax.Array, info: StepInfo, obs_next: Obs, *,
           active: jax.Array | bool = True) -> tuple[Learner, jax.Array]:
    """The reward of one step and the Q update (Eq. 5.3 with the friend Nash value 5.4) for
    one seed. With ``active`` False nothing changes (done-masking, applied to the updated
    entries only so that no table is copied).

    Returns (learner', reward)."""
    e, reward = _update_entries(env, cfg, params, learner, obs, action, info, obs_next, active)
    return _apply(env, learner, e), reward


# --------------------------------------------------------------------------------------------
# The two forms of one decision epoch of a batch of seeds


def reference_step(
    env: HTMEnv, cfg: AlgoConfig, params: EnvParams, learner: Learner, obs: Obs, st: EnvState,
    u: jax.Array, active: jax.Array,
) -> tuple[Learner, Obs, EnvState, jax.Array, StepInfo, jax.Array]:
    """One decision epoch of a batch of seeds (leading axis ``N`` on every argument but
    ``env``, ``cfg``, ``params``) from the six uniforms ``u (N, 6)`` of
    :func:`hrcjax.rl.rng.step_uniforms` (or their first :func:`hrcjax.rl.rng.step_width`, 4
    under human watch): the robot's choice, the step and the update (masked
    where ``active`` is False). Returns ``(learner', obs', state', done, info, reward)``."""
    action = jax.vmap(lambda lrn, o, uu: select_action_u(env, cfg, lrn, o, uu))(
        learner, obs, u[:, :3])
    obs2, st2, done, info = jax.vmap(lambda uu, s, a: step_u(uu, env, s, a, params))(
        u[:, 3:], st, action)
    e, reward = jax.vmap(
        lambda lrn, o, a, i, o2, act: _update_entries(env, cfg, params, lrn, o, a, i, o2, act)
    )(learner, obs, action, info, obs2, active)
    learner = jax.vmap(lambda lr, ee: _apply(env, lr, ee))(learner, e)
    return learner, obs2, st2, done, info, reward


class RowValues(NamedTuple):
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
    """``values (..., H)`` of one robot action -> its cached value (see :class:`RowValues`)."""
    if env.scheme == "robot_watch":
        return jnp.max(jnp.nan_to_num(values, nan=0.0), axis=-1)
    return robot_values(values)


def row_max(values: jax.Array) -> jax.Array:
    """``max(values, axis=-1)`` of a short last axis as a chain of elementwise maxima (the
    same value): XLA's CPU backend sends a row reduction to a separate, slower kernel."""
    return functools.reduce(jnp.maximum, [values[..., i] for i in range(values.shape[-1])])


def argmax_tie_rows(values: jax.Array, u: jax.Array, tie_break: str) -> jax.Array:
    """:func:`hrcjax.rl.policy.argmax_tie` of every row of ``values (N, n)`` with the
    uniforms ``u (N,)``: the same index."""
    best = values >= row_max(values)[:, None]
    if tie_break == "first":
        return jnp.argmax(best, axis=-1).astype(jnp.int32)
    noise = jax.vmap(lambda uu: _hash_noise(values.shape[-1], uu))(u)
    return jnp.argmax(jnp.where(best, noise, jnp.uint32(0)), axis=-1).astype(jnp.int32)


def init_row_values(env: HTMEnv, N: int) -> RowValues:
    """The caches of untouched (NaN) tables: every value is 0."""
    X, H = env.num_obs, env.H
    Xq = X * (H + 1) if env.scheme == "communicative" else X
    v = jnp.zeros((N, Xq, env.R + env.num_comm), jnp.float32)
    vo = (jnp.zeros((N, X, env.num_robot_options), jnp.float32) if env.has_options
          else jnp.zeros((N, 1, 1), jnp.float32))
    return RowValues(v=v, vo=vo)


def cached_step(
    env: HTMEnv, cfg: AlgoConfig, params: EnvParams, learner: Learner, rv: RowValues,
    obs: Obs, st: EnvState, u: jax.Array, active: jax.Array,
) -> tuple[Learner, RowValues, Obs, EnvState, jax.Array, StepInfo]:
    """:func:`reference_step` with the row-value cache (``unvisited="robot"`` only): the same
    action, transition and table writes, and the cache kept up to date. Returns
    ``(learner', rv', obs', state', done, info)``."""
    N = obs.x.shape[0]
    n = jnp.arange(N)
    R, H = env.R, env.H
    def tie(v, uu, gathered=False):
        # ``gathered``: materialise a gather from the Q tables first; fused into the
        # elementwise maxima it would be recomputed for every use (measured: 2x slower)
        v = jax.lax.optimization_barrier(v) if gathered else v
        return argmax_tie_rows(v, uu, cfg.tie_break)
    row = row_index(env, obs.x, obs.human)
    v_row = rv.v[n, row]  # (N, A)
    u_tie = u[:, 2]
    if env.scheme == "robot_watch":
        g = tie(jnp.nan_to_num(learner.q[n, obs.x, :, obs.human], nan=0.0), u_tie, True)
    elif env.scheme == "communicative":
        joint = tie(v_row, u_tie, True)
        col = learner.q[n, row, :, jnp.maximum(obs.human, 0)]
        g = jnp.where(obs.human >= 0, tie(jnp.nan_to_num(col, nan=0.0), u_tie, True), joint)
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
    nash_prim = row_max(rv.v[n, row_next])
    nash_opt = row_max(rv.vo[n, obs2.x]) if env.has_options else nash_prim
    # The written action's entries before the write (the indices of _update_entries): the
    # update's old value, and after the write the action's new cached value. Every
    # table write takes its old value from these gathers, so that XLA reads before it writes
    # and updates the tables in place (no copy).
    qa_old = learner.q[n, row, jnp.clip(action, 0, learner.q.shape[2] - 1)]  # (N, H)
    if env.has_options:
        o_w = jnp.clip(action - R, 0, env.num_robot_options - 1)
        qo_old = learner.q_opt[n, obs.x, o_w]  # (N, OH)
    else:
        qo_old = jnp.zeros((N, 1), jnp.float32)
    e, _ = jax.vmap(
        lambda lrn, o, a, i, o2, act, nn, rw: _update_entries(env, cfg, params, lrn, o, a, i,
                                                              o2, act, nn, rw)
    )(learner, obs, action, info, obs2, active, (nash_prim, nash_opt), (qa_old, qo_old))
    at_h = jnp.arange(H) == e.h[:, None]
    qa = jnp.where(at_h, e.new[:, None], qa_old)
    old_q = jnp.take_along_axis(qa_old, e.h[:, None], axis=1)[:, 0]
    q = learner.q.at[n, e.row, e.a, e.h].set(jnp.where(e.write, e.new, old_q))
    old_v = jnp.take_along_axis(v_row, e.a[:, None], axis=1)[:, 0]
    v = rv.v.at[n, e.row, e.a].set(jnp.where(e.write, _action_value(env, qa), old_v))
    q_opt, vo, freq = learner.q_opt, rv.vo, learner.freq
    if env.has_options:
        OH = env.num_human_options
        at_oh = jnp.arange(OH) == e.oh[:, None]
        qo = jnp.where(at_oh, e.new_o[:, None], qo_old)
        old_qo = jnp.take_along_axis(qo_old, e.oh[:, None], axis=1)[:, 0]
        q_opt = q_opt.at[n, e.xo, e.o, e.oh].set(jnp.where(e.write_o, e.new_o, old_qo))
        idx = (n, e.xo, e.o)
        vo = vo.at[idx].set(jnp.where(e.write_o, robot_values(qo), vo[idx]))
    if env.scheme == "communicative":
        freq = freq.at[n, e.row, e.h].set(e.freq_new)
    learner = Learner(q=q, q_opt=q_opt, freq=freq)
    return learner, RowValues(v=v, vo=vo), obs2, st2, done, info
