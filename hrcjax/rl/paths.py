"""Random HTM trajectories as pair-level state paths (thesis Ch 5): the Sec 5.6 test paths and
the random training start states of Algs 1-5.

Both come from :func:`hrcjax.tasks.htm.sample_trajectories` (uniform order at every parallel
node, an alternative's child by its probability; no enumeration of trajectories): a sampled
leaf sequence is followed leaf by leaf along the leaf-level hypothesis graph while the task
state moves with the leaves' joint pairs (:func:`trajectory_path`).

Training start state (``AlgoConfig.start``; every Q-LEARNING procedure of Algs 1-5 begins
"Start in state s ∈ S", while BEST_PATH begins at ``start_state``):

- ``"initial"``: the task's start state (the empty task);
- ``"path"``: a random HTM trajectory and a uniformly chosen position ``i`` of its ``L`` pair
  steps (``0 <= i < L``), the state after the first ``i`` pairs: ``P(s) = E[#{i : s_i = s} /
  L]``, the distribution of the states a Sec 5.6 test path visits;
- ``"uniform"``: uniform over the non-terminal task states (:class:`hrcjax.rl.env.HTMEnv`
  enumerates them; every one is reachable).

The start of episode ``e`` of a seed is drawn from its own key, :func:`start_key` of the
episode key (:mod:`hrcjax.rl.rng`), so it does not depend on how the training loop is batched.

The learners' sampler (:meth:`hrcjax.rl.rng.RawRNG.start_states`) follows a trajectory with
:func:`path_automaton`, the walk of :func:`trajectory_path` as one table lookup per pair step
(the same states: ``tests/rl/test_rl_rng.py``).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.rl.env import EnvParams, HTMEnv
from hrcjax.tasks.htm import sample_trajectories

__all__ = ["STARTS", "START_TAG", "trajectory_path", "test_paths", "start_key", "sample_start",
           "PathAutomaton", "path_automaton", "path_start", "uniform_start"]

STARTS = ("initial", "path", "uniform")

START_TAG = 0xFFFFFFFF
"""``fold_in`` data that derives an episode's start key from its episode key (decision epoch
``t`` uses ``fold_in(episode key, t)``, ``t < max_steps``, so the two never meet)."""


def trajectory_path(leaves: jax.Array, env: HTMEnv,
                    params: EnvParams) -> tuple[jax.Array, jax.Array, jax.Array]:
    """One leaf sequence ``leaves (T,)`` (a row of :func:`sample_trajectories`) as its
    pair-level path: ``states (P,)`` int32, ``pairs (P, 2)`` int32 (the trajectory's (robot,
    human) pair at each state), ``live (P,)`` bool (False after the end); ``P =
    env.max_path``."""
    T = leaves.shape[0]

    def body(c, _):
        s, y, i = c
        boundary = params.hyp_cur[y] < 0
        leaf = leaves[jnp.minimum(i, T - 1)]
        k = jnp.where(boundary, jnp.argmax(params.hyp_leaf[y] == leaf), 0)
        live = ~params.hyp_terminal[y]
        pair = params.hyp_pair[y, k]
        s2 = jnp.where(live, params.trans_next[s, pair[0], pair[1], 0], s)
        y2 = jnp.where(live, params.hyp_next[y, k], y)
        return (s2, y2, i + (boundary & live).astype(jnp.int32)), (s, pair, live)

    init = (params.start, jnp.int32(0), jnp.int32(0))
    _, out = jax.lax.scan(body, init, None, length=env.max_path)
    return out


class PathAutomaton(NamedTuple):
    """:func:`trajectory_path`'s walk as a deterministic automaton over its carried pairs
    ``(task state s, leaf-level hypothesis y)`` reachable from ``(start, 0)``: ``Z`` nodes,
    node 0 the start.

    ``step (Z, L + 1)`` int32: ``2 * next node + (the step moves to the next leaf)`` by ``leaf +
    1`` (``leaf = -1``: a trajectory's padding); ``state (Z,)`` int32: the node's task state;
    ``live (Z,)`` bool: the node's hypothesis is not terminal."""

    step: np.ndarray
    state: np.ndarray
    live: np.ndarray


def _index(i: np.ndarray, n: int) -> np.ndarray:
    """jnp's reading of an index into an axis of size ``n`` (negative from the end, clamped)."""
    return np.clip(np.where(i < 0, i + n, i), 0, n - 1)


@functools.lru_cache(maxsize=32)
def path_automaton(env: HTMEnv) -> PathAutomaton:
    """The :class:`PathAutomaton` of ``env``'s tables (built once per environment).

    One step of :func:`trajectory_path` reads its pair, next state and next hypothesis from
    four tables and the leaf; all of it depends on ``(s, y)`` and the leaf only, so the walk is
    one lookup per pair step in a table of the reachable pairs (a breadth-first closure over
    every leaf value, also leaves that do not continue ``y``, read as the walk reads them).
    The table has at most ``S * Y`` rows (the chair: 115 of 81 * 92); no trajectory is
    enumerated."""
    T = env.tables
    cur, leaf_of, pair_of, next_of, terminal = (np.asarray(getattr(T, f)) for f in (
        "hyp_cur", "hyp_leaf", "hyp_pair", "hyp_next", "hyp_terminal"))
    trans = np.asarray(T.trans_next)[..., 0]
    S, R, H = trans.shape
    Y = cur.shape[0]
    leaf_values = np.arange(-1, len(env.task.leaf_names))
    nodes = {(int(T.start), 0): 0}
    order = [(int(T.start), 0)]
    rows = []
    head = 0
    while head < len(order):
        frontier = np.asarray(order[head:], np.int64)
        head = len(order)
        s, y = frontier[:, 0:1], frontier[:, 1:2]
        boundary = cur[y] < 0
        k = np.where(boundary, np.argmax(leaf_of[y[:, 0], :, None] == leaf_values, axis=1), 0)
        live = ~terminal[y]
        pair = pair_of[y, k]
        s2 = np.where(live, trans[_index(s, S), _index(pair[..., 0], R),
                                  _index(pair[..., 1], H)], s)
        y2 = np.where(live, _index(next_of[y, k], Y), y)
        for srow, yrow, inc in zip(s2, y2, (boundary & live)[:, 0], strict=True):
            row = []
            for key in zip(srow.tolist(), yrow.tolist(), strict=True):
                if key not in nodes:
                    nodes[key] = len(order)
                    order.append(key)
                row.append(2 * nodes[key] + int(inc))
            rows.append(row)
    states = np.asarray(order, np.int32)
    return PathAutomaton(np.asarray(rows, np.int32), states[:, 0], ~terminal[states[:, 1]])


def path_start(leaves: jax.Array, u: jax.Array, env: HTMEnv) -> jax.Array:
    """``start="path"``: the state at position ``min(floor(u * n), n - 1)`` of the pair-level
    path of ``leaves (T,)`` (a row of :func:`sample_trajectories`; ``n`` its live steps), as
    :func:`sample_start` picks it from :func:`trajectory_path` with ``env.params()``, walked by
    :func:`path_automaton` (two gathers per step instead of seven)."""
    A = path_automaton(env)
    step, live = jnp.asarray(A.step), jnp.asarray(A.live)
    T = leaves.shape[0]

    def body(c, _):
        z, i = c
        w = step[z, leaves[jnp.minimum(i, T - 1)] + 1]
        return (w >> 1, i + (w & 1)), z

    _, zs = jax.lax.scan(body, (jnp.int32(0), jnp.int32(0)), None, length=env.max_path)
    return jnp.asarray(A.state)[zs[_position(u, live[zs])]]


def uniform_start(u: jax.Array, env: HTMEnv) -> jax.Array:
    """``start="uniform"``: the non-terminal task state that the uniform ``u`` picks."""
    states = np.flatnonzero(~np.asarray(env.tables.terminal)).astype(np.int32)
    i = jnp.minimum(jnp.floor(u * len(states)), len(states) - 1).astype(jnp.int32)
    return jnp.asarray(states)[i]


def _position(u: jax.Array, live: jax.Array) -> jax.Array:
    """The position ``min(floor(u * n), n - 1)`` of a path's ``n`` live steps (``live (P,)``)
    that ``start="path"`` starts at."""
    n = jnp.sum(live.astype(jnp.int32))
    return jnp.minimum(jnp.floor(u * n).astype(jnp.int32), n - 1)


def test_paths(key: jax.Array, env: HTMEnv, params: EnvParams, n: int):
    """``n`` random HTM trajectories as pair-level state paths (Sec 5.6): ``states (n, P)``,
    ``pairs (n, P, 2)``, ``live (n, P)`` as in :func:`trajectory_path`."""
    leaves, _ = sample_trajectories(key, env.task, n)
    return jax.vmap(lambda lv: trajectory_path(lv, env, params))(leaves)


def start_key(episode_key: jax.Array) -> jax.Array:
    """The key of an episode's start state: ``fold_in(episode_key, START_TAG)``."""
    return jax.random.fold_in(episode_key, START_TAG)


def sample_start(key: jax.Array, env: HTMEnv, params: EnvParams, start: str) -> jax.Array:
    """A training start state (int32) drawn with ``key`` (:func:`start_key`) as ``start``
    says (module docstring). ``env`` and ``start`` are static; ``"initial"`` uses no random
    numbers."""
    if start == "initial":
        return params.start
    k_traj, k_pos = jax.random.split(key)
    u = jax.random.uniform(k_pos)
    if start == "uniform":
        return uniform_start(u, env)
    if start == "path":
        leaves, _ = sample_trajectories(k_traj, env.task, 1)
        states, _, live = trajectory_path(leaves[0], env, params)
        return states[_position(u, live)]
    raise ValueError(f"start must be one of {STARTS}, got {start!r}")


test_paths.__test__ = False  # a library function, not a pytest test
