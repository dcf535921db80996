"""The key stream of Ch 5 training (Algs 1-5 as run in :mod:`hrcjax.rl.training`): which
random numbers each episode and decision epoch uses, through ``jax.random`` and through a
written-out threefry that gives the same bits.

Key stream (so that checkpointed and independent runs agree for shared keys): a seed key
splits into ``(k_train, k_eval)``; episode ``e`` (0-based) uses ``fold_in(k_train, e)``, its
reset ``uniform(episode_key)`` (the human's first action) and, with a random training start
(``AlgoConfig.start``), ``fold_in(episode_key, START_TAG)`` for the start state
(:mod:`hrcjax.rl.paths`), and its step ``t`` the six uniforms :func:`step_uniforms`
(``fold_in(episode_key, t)``); the evaluation at budget ``B`` uses ``fold_in(k_eval, B)``.

:func:`threefry2x32` is Threefry-2x32 in plain jnp ops, bit-identical to ``jax.random`` with
the default threefry key (``fold_in``, and ``uniform`` with ``jax_threefry_partitionable``,
the default). On CPU jax lowers each threefry call to a rolled 5-iteration while loop of small
kernels; written out, XLA fuses the hash into one kernel. :class:`RawRNG` draws the key stream
from raw key data with it when :func:`uses_threefry` holds for the keys, and through
``jax.random`` otherwise. The random training start states (:meth:`RawRNG.start_state`) and
the Sec 5.6 test paths (:func:`test_paths`) are drawn the same way and turned into leaves by
:func:`hrcjax.tasks.htm.sample_leaves`: the same states and paths as :mod:`hrcjax.rl.paths`,
at about half the cost and compile time. :func:`split`, :func:`fold_in` and :func:`uniform`
are ``jax.random``'s functions on typed keys, written out the same way where the key allows
(the evaluation's keys and uniforms, :mod:`hrcjax.rl.evaluation`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.rl import paths
from hrcjax.rl.env import EnvParams, EnvState, HTMEnv, Obs, reset, reset_u
from hrcjax.rl.paths import (
    START_TAG,
    path_start,
    sample_start,
    start_key,
    trajectory_path,
    uniform_start,
)
from hrcjax.tasks import htm
from hrcjax.tasks.htm import sample_leaves

__all__ = ["step_uniforms", "step_width", "episode_reset", "episode_start", "start_state",
           "threefry2x32", "uses_threefry", "RawRNG", "sample_leaves", "test_paths", "split",
           "fold_in", "uniform"]


def step_uniforms(episode_key: jax.Array, t: jax.Array) -> jax.Array:
    """The six uniforms of decision epoch ``t`` of an episode: three for the robot's choice
    (:func:`hrcjax.rl.steps.select_action_u`), three for the human
    (:func:`hrcjax.rl.env.step_u`)."""
    return jax.random.uniform(jax.random.fold_in(episode_key, t), (6,))


def step_width(env: HTMEnv) -> int:
    """How many of the :func:`step_uniforms` a step of ``env`` reads, in order: the robot's
    three (explore, random action, tie-break) and the human's, only ``u_h`` under human watch
    (4), ``u_h, u_j, u_next`` otherwise (6; :func:`hrcjax.rl.env.step_u`)."""
    return 4 if env.scheme == "human_watch" else 6


def episode_reset(episode_key: jax.Array, env: HTMEnv, params: EnvParams,
                  start: str = "initial") -> tuple[Obs, EnvState]:
    """The reset of the episode keyed ``episode_key``: the start state drawn with
    :func:`hrcjax.rl.paths.start_key` as ``start`` says (``"initial"``: the start state, no
    draw), the human's first pending action with ``uniform(episode_key)``."""
    if start == "initial":
        return reset(episode_key, env, params)
    s = sample_start(start_key(episode_key), env, params, start)
    return reset_u(jax.random.uniform(episode_key), env, params, s)


def episode_start(env: HTMEnv, params: EnvParams, k_train: jax.Array,
                  e: jax.Array | int, start: str = "initial"
                  ) -> tuple[Obs, EnvState, jax.Array]:
    """(obs, env state, episode key) of episode ``e`` of one seed (:func:`episode_reset`);
    step ``t`` uses :func:`step_uniforms`."""
    ek = jax.random.fold_in(k_train, e)
    obs, st = episode_reset(ek, env, params, start)
    return obs, st, ek


def start_state(env: HTMEnv, params: EnvParams, k_train: jax.Array, e: jax.Array | int,
                start: str) -> jax.Array:
    """The start state of episode ``e`` of one seed (that of :func:`episode_start`)."""
    return sample_start(start_key(jax.random.fold_in(k_train, e)), env, params, start)


_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


# Jitted so that a learner's trace holds one call per use instead of its ~125 operations
# (about 45% of a learner's equations otherwise); XLA inlines the call, so the compiled
# program, and every bit it computes, is the same.
@jax.jit
def threefry2x32(k1: jax.Array, k2: jax.Array, x1: jax.Array,
                 x2: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Threefry-2x32 (20 rounds) of counters ``(x1, x2)`` under key ``(k1, k2)`` (uint32)."""
    ks = (k1, k2, k1 ^ k2 ^ jnp.uint32(0x1BD11BDA))
    x1, x2 = x1 + ks[0], x2 + ks[1]
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x1 = x1 + x2
            x2 = x1 ^ ((x2 << jnp.uint32(r)) | (x2 >> jnp.uint32(32 - r)))
        x1 = x1 + ks[(i + 1) % 3]
        x2 = x2 + ks[(i + 2) % 3] + jnp.uint32(i + 1)
    return x1, x2


def uses_threefry(keys: jax.Array) -> bool:
    """Whether :func:`threefry2x32` reproduces ``jax.random`` for ``keys``."""
    return (str(jax.random.key_impl(keys)) == "threefry2x32"
            and bool(jax.config.jax_threefry_partitionable))


def split(key: jax.Array, n: int) -> jax.Array:
    """``jax.random.split(key, n)`` (typed keys ``(n,)``), hashed by :func:`threefry2x32` when
    :func:`uses_threefry` holds (a smaller compiled graph, the same bits)."""
    if not uses_threefry(key):
        return jax.random.split(key, n)
    kd = RawRNG(None).split(jax.random.key_data(key), n)
    return jax.random.wrap_key_data(kd, impl=jax.random.key_impl(key))


def fold_in(key: jax.Array, data: jax.Array | int) -> jax.Array:
    """``jax.random.fold_in(key, data)``, written out as :func:`split`."""
    if not uses_threefry(key):
        return jax.random.fold_in(key, data)
    kd = RawRNG(None).fold_in(jax.random.key_data(key), data)
    return jax.random.wrap_key_data(kd, impl=jax.random.key_impl(key))


def uniform(key: jax.Array, shape: tuple[int, ...] = ()) -> jax.Array:
    """``jax.random.uniform(key, shape)`` in [0, 1) float32, written out as :func:`split`."""
    if not uses_threefry(key):
        return jax.random.uniform(key, shape)
    n = int(np.prod(shape, dtype=np.int64))
    return RawRNG(None).uniform(jax.random.key_data(key), n).reshape(shape)


class RawRNG(NamedTuple):
    """``fold_in`` and ``uniform`` of one raw key ``kd = key_data(key) (2,)``."""

    impl: Any  # None: the written-out threefry; else the key implementation for jax.random

    def fold_in(self, kd: jax.Array, data: jax.Array) -> jax.Array:
        d = jnp.asarray(data).astype(jnp.uint32)
        if self.impl is not None:
            return jax.random.key_data(
                jax.random.fold_in(jax.random.wrap_key_data(kd, impl=self.impl), d))
        o1, o2 = threefry2x32(kd[0], kd[1], jnp.uint32(0), d)
        return jnp.stack([o1, o2])

    def uniform(self, kd: jax.Array, n: int) -> jax.Array:
        if self.impl is not None:
            return jax.random.uniform(jax.random.wrap_key_data(kd, impl=self.impl), (n,))
        c = jnp.arange(n, dtype=jnp.uint32)
        o1, o2 = threefry2x32(kd[0], kd[1], jnp.zeros_like(c), c)
        bits = (o1 ^ o2) >> jnp.uint32(9) | jnp.uint32(0x3F800000)
        return jax.lax.bitcast_convert_type(bits, jnp.float32) - jnp.float32(1.0)

    def step_uniforms(self, kd: jax.Array, t: jax.Array, n: int = 6) -> jax.Array:
        """:func:`step_uniforms` of a raw episode key; with ``n < 6`` its first ``n`` entries
        only (the same values: entry i is the hash of counter i), for a step that reads no
        more (:func:`step_width`)."""
        return self.uniform(self.fold_in(kd, t), n)

    def split(self, kd: jax.Array, n: int) -> jax.Array:
        """``jax.random.split(key, n)`` of a raw key: raw keys ``(n, 2)``."""
        if self.impl is not None:
            return jax.random.key_data(
                jax.random.split(jax.random.wrap_key_data(kd, impl=self.impl), n))
        c = jnp.arange(n, dtype=jnp.uint32)
        o1, o2 = threefry2x32(kd[0], kd[1], jnp.zeros_like(c), c)
        return jnp.stack([o1, o2], axis=-1)

    def split2(self, kd: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``jax.random.split(key)`` of a raw key: two raw keys."""
        ks = self.split(kd, 2)
        return ks[0], ks[1]

    def start_state(self, env: HTMEnv, params: EnvParams, kd_train: jax.Array,
                    e: jax.Array | int, start: str) -> jax.Array:
        """:func:`start_state` of a raw key (:meth:`start_of_episode` of episode ``e``'s
        key)."""
        return self.start_of_episode(env, params, self.fold_in(kd_train, e), start)

    def start_of_episode(self, env: HTMEnv, params: EnvParams, ek: jax.Array,
                         start: str) -> jax.Array:
        """The start state of the episode with raw key ``ek``: the state of
        :func:`hrcjax.rl.paths.sample_start` (its draws made with the written-out threefry,
        the trajectory's leaves by :func:`sample_leaves`)."""
        if start == "initial":
            return params.start
        if self.impl is not None:
            return sample_start(start_key(jax.random.wrap_key_data(ek, impl=self.impl)), env,
                                params, start)
        if start == "path":
            draws, u = self._path_draws(env, ek)
            return path_start(sample_leaves(draws, env.task), u, env)
        if start != "uniform":
            raise ValueError(f"unknown start {start!r}")
        _, k_pos = self.split2(self.fold_in(ek, jnp.uint32(START_TAG)))
        return uniform_start(self.uniform(k_pos, 1)[0], env)

    def _path_draws(self, env: HTMEnv, ek: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``start="path"``, written-out threefry: the trajectory's draws ``(D,)`` and the
        position's uniform of the episode with raw key ``ek``."""
        k_traj, k_pos = self.split2(self.fold_in(ek, jnp.uint32(START_TAG)))
        return (self.uniform(k_traj, max(1, htm.num_draws(env.task.root))),
                self.uniform(k_pos, 1)[0])

    def start_states(self, env: HTMEnv, params: EnvParams, eks: jax.Array,
                     start: str) -> jax.Array:
        """:meth:`start_of_episode` of every raw episode key of ``eks (..., 2)``: the same
        states. With ``"path"`` and the written-out threefry the draws of all the keys are
        made first and passed through a ``lax.cond`` whose predicate (not batched) always
        holds, so that XLA computes every draw once: fused, it recomputed the hash inside
        each reduction of ``sample_leaves`` that reads the draws (a refill of 1024 x 128
        chair episodes on one core: 0.091-0.097 s before, 0.073-0.079 s after)."""
        batch, flat = eks.shape[:-1], eks.reshape(-1, 2)
        if self.impl is not None or start != "path":
            return jax.vmap(lambda ek: self.start_of_episode(env, params, ek, start))(
                flat).reshape(batch)
        draws, u = jax.vmap(lambda ek: self._path_draws(env, ek))(flat)
        draws = jax.lax.cond(jnp.all(u < 2.0), lambda: draws, lambda: jnp.zeros_like(draws))
        # the trajectory walked by hrcjax.rl.paths.path_automaton (params: env.params())
        return jax.vmap(lambda d, uu: path_start(sample_leaves(d, env.task), uu, env))(
            draws, u).reshape(batch)

    def episode_start(self, env: HTMEnv, params: EnvParams, kd_train: jax.Array,
                      e: jax.Array | int, s: jax.Array | None = None
                      ) -> tuple[Obs, EnvState, jax.Array]:
        """:func:`episode_start` of a raw key, starting in ``s`` (the episode's
        :func:`start_state`; None: the start state); the episode key comes back raw."""
        return self.reset_episode(env, params, self.fold_in(kd_train, e), s)

    def reset_episode(self, env: HTMEnv, params: EnvParams, ek: jax.Array,
                      s: jax.Array | None = None) -> tuple[Obs, EnvState, jax.Array]:
        """:meth:`episode_start` from the episode's raw key ``ek``."""
        obs, st = reset_u(self.uniform(ek, 1)[0], env, params, s)
        return obs, st, ek


def test_paths(key: jax.Array, env: HTMEnv, params: EnvParams, n: int):
    """:func:`hrcjax.rl.paths.test_paths` (the same paths for the same key), with the
    written-out threefry and :func:`sample_leaves` when :func:`uses_threefry` holds for
    ``key``: a smaller compiled graph than ``sample_trajectories``' sort."""
    if not uses_threefry(key):
        return paths.test_paths(key, env, params, n)
    nd = max(1, htm.num_draws(env.task.root))
    draws = RawRNG(None).uniform(jax.random.key_data(key), n * nd).reshape(n, nd)
    return jax.vmap(lambda d: trajectory_path(sample_leaves(d, env.task), env, params))(draws)


test_paths.__test__ = False  # a library function, not a pytest test
