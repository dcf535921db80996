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
``jax.random`` otherwise.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from hrcjax.rl.env import EnvParams, EnvState, HTMEnv, Obs, reset, reset_u
from hrcjax.rl.paths import sample_start, start_key

__all__ = ["step_uniforms", "episode_reset", "episode_start", "start_state", "threefry2x32",
           "uses_threefry", "RawRNG"]


def step_uniforms(episode_key: jax.Array, t: jax.Array) -> jax.Array:
    """The six uniforms of decision epoch ``t`` of an episode: three for the robot's choice
    (:func:`hrcjax.rl.steps.select_action_u`), three for the human
    (:func:`hrcjax.rl.env.step_u`)."""
    return jax.random.uniform(jax.random.fold_in(episode_key, t), (6,))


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

    def step_uniforms(self, kd: jax.Array, t: jax.Array) -> jax.Array:
        """:func:`step_uniforms` of a raw episode key."""
        return self.uniform(self.fold_in(kd, t), 6)

    def episode_start(self, env: HTMEnv, params: EnvParams, kd_train: jax.Array,
                      e: jax.Array | int, s: jax.Array | None = None
                      ) -> tuple[Obs, EnvState, jax.Array]:
        """:func:`episode_start` of a raw key, starting in ``s`` (the episode's
        :func:`start_state`; None: the start state); the episode key comes back raw."""
        ek = self.fold_in(kd_train, e)
        obs, st = reset_u(self.uniform(ek, 1)[0], env, params, s)
        return obs, st, ek
