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
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.rl.env import EnvParams, HTMEnv
from hrcjax.tasks.htm import sample_trajectories

__all__ = ["STARTS", "START_TAG", "trajectory_path", "test_paths", "start_key", "sample_start"]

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
        states = np.flatnonzero(~np.asarray(env.tables.terminal)).astype(np.int32)
        i = jnp.minimum(jnp.floor(u * len(states)), len(states) - 1).astype(jnp.int32)
        return jnp.asarray(states)[i]
    if start == "path":
        leaves, _ = sample_trajectories(k_traj, env.task, 1)
        states, _, live = trajectory_path(leaves[0], env, params)
        n = jnp.sum(live.astype(jnp.int32))
        i = jnp.minimum(jnp.floor(u * n).astype(jnp.int32), n - 1)
        return states[i]
    raise ValueError(f"start must be one of {STARTS}, got {start!r}")


test_paths.__test__ = False  # a library function, not a pytest test
