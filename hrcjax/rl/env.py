"""The vectorised HTM environment of model-free learning (thesis Ch 5): its state
types and its run time.

:func:`hrcjax.rl.builder.build_env` (Python, once per task and preference set) enumerates
every reachable task state and tabulates the dynamics into :class:`EnvParams`, held by an
:class:`HTMEnv`; the run time here (:func:`reset`, :func:`step`) is a few array gathers, pure,
jittable and vmappable, in the style of gymnax. The exact semantics are in
``docs/rl_environment.md``; in short:

Leaf-level hypotheses
    ``(completed leaves D, current leaf c or -1 between leaves, index k within c's pair
    list)``. Each leaf has a list of joint (robot, human) pairs, one per time step
    (Table 5.2); a label preference set (``SB``, single-agent baseline) becomes one
    (behaviour, "no action") pair per wanted behaviour, in the set's behaviour order, with
    position rules evaluated from ``D``.

Task state
    The set of hypotheses consistent with the joint pairs executed so far (weighted by the HTM
    sampler), plus the observation it shows. Usually one hypothesis; several when leaves share
    their first pairs (after (bring dowel, no action) the human may be gathering leg 3 or
    leg 4): the thesis's validity test is whether ``s'`` is "a valid next state in accordance
    with the HTM", which such a state is for either leaf.

Joint action ``(r, h)``
    valid iff it is the next pair of some hypothesis; the next state keeps the hypotheses it
    continues. An invalid joint action leaves the state unchanged. The human's probability
    of each valid pair follows the HTM sampler (uniform at every parallel node; an
    alternative's child by its probability): the human follows a random HTM trajectory.

Who picks first (``scheme``, static)
    ``"human_watch"`` (Algs 1, 2, 5): the robot acts; the human, seeing it, completes a valid
    pair whose robot part matches (by the human's probabilities); if none matches, the human
    does its own intended pair's part (an invalid joint action). ``"robot_watch"`` (Alg 3):
    the human's pair is drawn first and its human action is shown to the robot.
    ``"communicative"`` (Alg 4): as robot watch but hidden; a communicative robot action
    (indices ``>= R``) asks, the reply enters the observation, the task does not move, and the
    human is committed to the announced action on the next step.

Observation
    ``"objects"``: the object-presence features of :mod:`hrcjax.tasks.observations` (19 for the
    chair) computed pair by pair: cumulative "more than k of object brought" over every
    "bring X" action of either agent; "hold active" when the last pair held or completed a leaf
    the object model marks as a hold leaf; one "brought at this step" flag per flagged object
    for the last pair. ``"objects+last"`` (default) adds the last joint action (which the
    robot did, which the human did), without which the 19 features alias states with
    different valid actions (back left vs back right done; the last step of the seat block vs
    of the back block). ``"state"``: every task state observed exactly. States with equal
    features share an observation index ``x`` (the Q-table row).

Options (HMAB-RL, Tables 5.4-5.5): see :mod:`hrcjax.rl.options`; a joint option is valid when
its whole pair sequence is executable from the state, and then runs to termination.

Episodes are capped at ``max_steps`` decision epochs (default ``20 * longest path``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrcjax.tasks.htm import Task

__all__ = [
    "SCHEMES",
    "OBSERVATIONS",
    "HTMEnv",
    "EnvParams",
    "EnvState",
    "Obs",
    "observed_human",
    "StepInfo",
    "reset",
    "reset_u",
    "step",
    "step_u",
]

SCHEMES = ("human_watch", "robot_watch", "communicative")
OBSERVATIONS = ("objects+last", "objects", "state")


# --------------------------------------------------------------------------------------------
# Tables


class EnvParams(struct.PyTreeNode):
    """Dynamics tables (jnp arrays). ``S`` true states, ``K`` continuations, ``R`` robot and
    ``H`` human actions, ``J`` next-state candidates, ``X`` observations, ``OR``/``OH`` robot
    and human options (1 dummy option when the env has none)."""

    start: jax.Array  # () int32 start state
    terminal: jax.Array  # (S,) bool
    obs: jax.Array  # (S,) int32 observation index
    cont_pair: jax.Array  # (S, K, 2) int32 valid joint pairs (-1 pad)
    cont_p: jax.Array  # (S, K) float32 the human's probability of each pair
    valid: jax.Array  # (S, R, H) bool
    robot_valid: jax.Array  # (S, R) bool: some human action makes r valid
    trans_next: jax.Array  # (S, R, H, J) int32 (s itself where invalid / padded)
    trans_cdf: jax.Array  # (S, R, H, J) float32 cumulative choice probabilities
    bonus: jax.Array  # (S, R, H, J) float32: 1 on the step completing the preferred block first
    hw_cdf: jax.Array  # (S, R, H*J) float32: human-watch (h, j) given r
    h_cdf: jax.Array  # (S, H) float32: human's own action (robot watch, communicative)
    opt_valid: jax.Array  # (S, OR, OH) bool
    opt_next: jax.Array  # (S, OR, OH, J) int32
    opt_final: jax.Array  # (S, OR, OH, J) bool: the option ends the task
    opt_hw_cdf: jax.Array  # (S, OR, OH*J) float32
    opt_len: jax.Array  # (OR, OH) int32 primitive steps of each joint option
    opt_pairs: jax.Array  # (OR, OH, Lo, 2) int32 joint pairs (-1 pad)
    hyp_cur: jax.Array  # (Y,) int32 current leaf of each leaf-level hypothesis (-1 between)
    hyp_leaf: jax.Array  # (Y, Kh) int32 leaf of each continuation (-1 pad)
    hyp_pair: jax.Array  # (Y, Kh, 2) int32
    hyp_next: jax.Array  # (Y, Kh) int32
    hyp_terminal: jax.Array  # (Y,) bool


class EnvState(struct.PyTreeNode):
    """Per-episode environment state (all int32 scalars)."""

    s: jax.Array  # true state index
    h: jax.Array  # the human's pending action (robot watch / communicative), -1 otherwise
    reply: jax.Array  # the human's reply to a communicative action, -1 if none
    t: jax.Array  # decision epochs so far


class Obs(NamedTuple):
    """What the robot sees: observation index ``x`` and ``human`` (the pending human action in
    robot watch, the reply after a communicative action, else -1)."""

    x: jax.Array
    human: jax.Array


class StepInfo(NamedTuple):
    s: jax.Array  # true state before the step
    s_next: jax.Array
    h: jax.Array  # the human's action (or human option) in the executed joint action
    valid: jax.Array
    final: jax.Array  # the step completed the task
    communicated: jax.Array
    option: jax.Array  # the action was an option
    primitive_steps: jax.Array  # primitive time steps the action took
    bonus: jax.Array  # 1.0 on the step completing the preferred root block first (float32)


@dataclasses.dataclass(frozen=True, eq=False)
class HTMEnv:
    """A built environment: static metadata plus numpy tables (hashable by identity, so it can
    be a static argument of jitted functions).

    Attributes:
        task, prefs: what it was built from. scheme: who picks first (see module docstring).
        robot_actions, human_actions: action names (``R``, ``H``).
        num_comm: communicative robot actions (indices ``R .. R+num_comm-1``).
        states: ``(S,)`` descriptions ``(completed leaf indices, current leaf, k)``.
        obs_features: ``(X, D)`` 0/1 features of each observation index; feature_names (D,).
        obs_leaves: ``(X,)`` frozensets of leaves a state with that observation may be in
            (the current leaf, or the enabled leaves between leaves).
        robot_options, human_options: option names (empty without options).
        max_steps: decision-epoch cap per episode; max_path: most pair steps of a trajectory.
        order_block: index of the root child the ordering preference rewards (-1: none).
        tables: :class:`EnvParams` as numpy arrays.
    """

    task: Task
    prefs: Any
    scheme: str
    robot_actions: tuple[str, ...]
    human_actions: tuple[str, ...]
    num_comm: int
    states: tuple
    hyps: tuple
    obs_features: np.ndarray
    feature_names: tuple[str, ...]
    obs_leaves: tuple
    robot_options: tuple[str, ...]
    human_options: tuple[str, ...]
    max_steps: int
    max_path: int
    order_block: int
    tables: EnvParams
    observation: str = "objects+last"

    @property
    def num_states(self) -> int:
        return len(self.states)

    @property
    def num_obs(self) -> int:
        return int(self.obs_features.shape[0])

    @property
    def R(self) -> int:
        return len(self.robot_actions)

    @property
    def H(self) -> int:
        return len(self.human_actions)

    @property
    def num_robot_options(self) -> int:
        return len(self.robot_options)

    @property
    def num_human_options(self) -> int:
        return len(self.human_options)

    @property
    def has_options(self) -> bool:
        return bool(self.robot_options)

    def params(self) -> EnvParams:
        """The tables as jnp arrays (pass to :func:`reset` / :func:`step`)."""
        return jax.tree.map(jnp.asarray, self.tables)

    def describe_state(self, s: int) -> str:
        parts = []
        for done, cur, k in self.states[s]:
            names = [self.task.leaf_names[i] for i in sorted(done)]
            where = "between leaves" if cur < 0 else f"in {self.task.leaf_names[cur]!r} step {k}"
            parts.append(f"done={names}, {where}")
        return " OR ".join(parts)


# --------------------------------------------------------------------------------------------
# Run time


def _sample(cdf: jax.Array, u: jax.Array) -> jax.Array:
    """Index drawn from a cumulative distribution with one uniform ``u``."""
    return jnp.minimum(jnp.sum(cdf <= u), cdf.shape[-1] - 1).astype(jnp.int32)


def observed_human(env: HTMEnv, st: EnvState) -> jax.Array:
    """``Obs.human`` of a state: the pending human action (robot watch), the reply
    (communicative), else -1 (of ``st.s``'s shape)."""
    if env.scheme == "robot_watch":
        return st.h
    if env.scheme == "communicative":
        return st.reply
    return jnp.full_like(st.s, -1)


def _observe(env: HTMEnv, p: EnvParams, st: EnvState) -> Obs:
    return Obs(p.obs[st.s], observed_human(env, st))


def reset(key: jax.Array, env: HTMEnv, params: EnvParams) -> tuple[Obs, EnvState]:
    """Starts an episode. ``env`` is static. Returns (observation, state)."""
    return reset_u(jax.random.uniform(key), env, params)


def reset_u(u: jax.Array, env: HTMEnv, params: EnvParams,
            s: jax.Array | None = None) -> tuple[Obs, EnvState]:
    """:func:`reset` driven by one uniform ``u`` instead of a key; ``s``: the state to start
    in (default the start state; training start states: :mod:`hrcjax.rl.paths`)."""
    s = params.start if s is None else jnp.asarray(s, jnp.int32)
    h = _sample(params.h_cdf[s], u) if env.scheme != "human_watch" else jnp.int32(-1)
    st = EnvState(s=s, h=h, reply=jnp.int32(-1), t=jnp.int32(0))
    return _observe(env, params, st), st


def step(
    key: jax.Array, env: HTMEnv, state: EnvState, action: jax.Array, params: EnvParams
) -> tuple[Obs, EnvState, jax.Array, StepInfo]:
    """One decision epoch.

    Args:
        key: PRNG key of this step (the human's choices).
        env: the environment (static).
        state: :class:`EnvState`.
        action: int32 robot action: ``0..R-1`` primitives, ``R..R+num_comm-1`` communicative
            (communicative scheme), ``R..R+OR-1`` robot options (env with options).
        params: :meth:`HTMEnv.params`.

    Returns:
        ``(obs, state', done, info)``; ``done`` is True when the task finished or the episode
        cap was reached. Rewards are the algorithm's (:func:`hrcjax.rl.steps.update`), computed
        from ``info``.
    """
    return step_u(jax.random.uniform(key, (3,)), env, state, action, params)


def _joint_outcome(params: EnvParams, s: jax.Array, a: jax.Array, h: jax.Array,
                   j: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``(trans_next, valid, bonus)`` of the joint action ``(a, h)`` and candidate ``j`` in
    state ``s``, read as one row of a table that packs the three (the bonus by its bits): a
    vmapped step then makes one gather instead of three (each a separate CPU kernel). With the
    learners' constant tables XLA builds the packed table at compile time."""
    packed = jnp.stack([params.trans_next,
                        jnp.broadcast_to(params.valid[..., None], params.trans_next.shape
                                         ).astype(jnp.int32),
                        jax.lax.bitcast_convert_type(params.bonus, jnp.int32)], axis=-1)
    row = packed[s, a, h, j]
    return row[0], row[1] > 0, jax.lax.bitcast_convert_type(row[2], jnp.float32)


def step_u(
    u: jax.Array, env: HTMEnv, state: EnvState, action: jax.Array, params: EnvParams
) -> tuple[Obs, EnvState, jax.Array, StepInfo]:
    """:func:`step` driven by three uniforms ``u (3,)`` (``u_h, u_j, u_next``) instead of a
    key; under human watch only ``u_h`` is read, and ``u`` may be ``(1,)``."""
    s = state.s
    R, _H = env.R, env.H
    J = params.trans_next.shape[-1]
    prim = action < R
    a = jnp.clip(action, 0, R - 1)
    communicated = jnp.bool_(False)
    option = jnp.bool_(False)
    n_prim = jnp.int32(1)
    if env.scheme == "human_watch":
        u_h = u[0]
        hj = _sample(params.hw_cdf[s, a], u_h)
        h, j = hj // J, hj % J
        s_prim, v_prim, bonus = _joint_outcome(params, s, a, h, j)
        if env.has_options:
            o = jnp.clip(action - R, 0, env.num_robot_options - 1)
            Jo = params.opt_next.shape[-1]
            ohj = _sample(params.opt_hw_cdf[s, o], u_h)
            oh, oj = ohj // Jo, ohj % Jo
            v_opt = params.opt_valid[s, o, oh]
            s_opt = params.opt_next[s, o, oh, oj]
            option = ~prim
            h = jnp.where(prim, h, oh)
            s_next = jnp.where(prim, s_prim, s_opt)
            valid = jnp.where(prim, v_prim, v_opt)
            n_prim = jnp.where(prim | ~v_opt, 1, params.opt_len[o, oh])
            bonus = jnp.where(prim, bonus, 0.0)
        else:
            s_next, valid = s_prim, v_prim
    else:
        h = state.h
        u_j, u_next = u[1], u[2]
        j = _sample(params.trans_cdf[s, a, h], u_j)
        s_next, valid, bonus = _joint_outcome(params, s, a, h, j)
        if env.scheme == "communicative":
            communicated = ~prim
            s_next = jnp.where(communicated, s, s_next)
            valid = valid | communicated
            bonus = jnp.where(communicated, 0.0, bonus)
    final = params.terminal[s_next] & ~params.terminal[s]
    t = state.t + 1
    if env.scheme == "human_watch":
        h_next = jnp.int32(-1)
        reply = jnp.int32(-1)
    else:
        fresh = _sample(params.h_cdf[s_next], u_next)
        h_next = jnp.where(communicated, h, fresh)
        reply = jnp.where(communicated, h, -1)
    new = EnvState(s=s_next, h=h_next, reply=reply, t=t)
    done = params.terminal[s_next] | (t >= env.max_steps)
    info = StepInfo(s=s, s_next=s_next, h=h, valid=valid, final=final,
                    communicated=communicated, option=option, primitive_steps=n_prim,
                    bonus=bonus)
    return _observe(env, params, new), new, done, info
