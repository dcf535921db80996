"""Learner state (Q tables) and the greedy / epsilon-greedy robot policy of Ch 5.

Q tables are indexed by the observation (SPEC §5), not the true state:

- ``q``: ``(Xq, A, H)`` over (observation row, robot action, human action). ``Xq = X`` except
  in the communicative scheme, where a row is ``(x, reply)``: ``x * (H + 1) + reply + 1``
  (``reply = -1`` when the robot has not asked). ``A = R + num_comm``.
- ``q_opt``: ``(X, OR, OH)`` over joint options (HMAB-RL; a dummy ``(1, 1, 1)`` otherwise).
- ``freq``: ``(Xq, H)`` the communicative algorithm's counts of the human's replies (Alg 4).

Never-updated entries hold NaN when ``unvisited="exclude"`` (default): the greedy choice and
the Nash value then range over the entries experienced so far only (a table that grows as the
robot meets joint actions, as a dictionary-based Q table does; a row with none is a uniform
choice, its Nash value 0), and an entry's first update starts from 0. With ``unvisited="zero"``
every entry starts at 0 and takes part (the textbook table).

Greedy choice (Algs 1-5): human watch takes the robot part of the joint argmax over
``q[x]`` (over primitives and, with options, joint options too); robot watch takes
``argmax_r q[x, r, h]`` for the human action ``h`` it sees; the communicative robot takes the
joint argmax of row ``(x, -1)``, or after asking ``argmax_r q[(x, h), r, h]`` for the reply
``h``. Ties are broken uniformly at random (``tie_break="random"``) or by the first index.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from hrcjax.rl.env import HTMEnv

__all__ = ["Learner", "init_learner", "row_index", "argmax_tie", "greedy_action", "masked",
           "nash_value"]


class Learner(struct.PyTreeNode):
    """Tables of one learner (see the module docstring for shapes)."""

    q: jax.Array
    q_opt: jax.Array
    freq: jax.Array


def init_learner(env: HTMEnv, unvisited: str = "exclude") -> Learner:
    """Initial tables for ``env`` (the thesis initialises "arbitrarily"): NaN ("not yet
    experienced") with ``unvisited="exclude"``, 0 with ``"zero"``."""
    if unvisited not in ("exclude", "zero"):
        raise ValueError(f"unvisited must be 'exclude' or 'zero', got {unvisited!r}")
    fill = jnp.nan if unvisited == "exclude" else 0.0
    X, R, H = env.num_obs, env.R, env.H
    A = R + env.num_comm
    Xq = X * (H + 1) if env.scheme == "communicative" else X
    q_opt = (jnp.full((X, env.num_robot_options, env.num_human_options), fill, jnp.float32)
             if env.has_options else jnp.zeros((1, 1, 1), jnp.float32))
    freq = jnp.zeros((Xq, H) if env.scheme == "communicative" else (1, 1), jnp.float32)
    return Learner(q=jnp.full((Xq, A, H), fill, jnp.float32), q_opt=q_opt, freq=freq)


def masked(values: jax.Array) -> jax.Array:
    """``values`` with never-updated (NaN) entries at -inf."""
    return jnp.where(jnp.isnan(values), -jnp.inf, values)


def nash_value(values: jax.Array) -> jax.Array:
    """Friend Nash value: max over (experienced) joint actions, 0 if there are none."""
    m = jnp.max(masked(values))
    return jnp.where(jnp.isfinite(m), m, 0.0)


def row_index(env: HTMEnv, x: jax.Array, reply: jax.Array) -> jax.Array:
    """Q row of observation ``x`` (and the reply, communicative scheme)."""
    if env.scheme == "communicative":
        return x * (env.H + 1) + reply + 1
    return x


def _hash_noise(n: int, u: jax.Array) -> jax.Array:
    """``n`` pseudo-random uint32 values from one uniform ``u`` (an integer hash of the entry
    index seeded by ``u``; cheap compared with drawing ``n`` uniforms)."""
    seed = (u * 4294967296.0).astype(jnp.uint32)
    h = (jnp.arange(n, dtype=jnp.uint32) + jnp.uint32(1)) * jnp.uint32(0x9E3779B1) + seed
    h = h ^ (h >> 16)
    h = h * jnp.uint32(0x85EBCA6B)
    h = h ^ (h >> 13)
    h = h * jnp.uint32(0xC2B2AE35)
    return h ^ (h >> 16)


def argmax_tie(values: jax.Array, u: jax.Array, tie_break: str) -> jax.Array:
    """Argmax of a 1-D array; ties broken at random by the uniform ``u`` (``"random"``: the
    tied entry with the largest hash noise) or by the first index (``"first"``)."""
    if tie_break == "first":
        return jnp.argmax(values).astype(jnp.int32)
    best = values >= jnp.max(values)
    noise = _hash_noise(values.shape[-1], u)
    return jnp.argmax(jnp.where(best, noise, jnp.uint32(0))).astype(jnp.int32)


def greedy_action(
    env: HTMEnv, learner: Learner, x: jax.Array, human: jax.Array, u: jax.Array,
    tie_break: str = "random", unvisited: str = "exclude",
) -> jax.Array:
    """The greedy robot action (int32) for observation ``x``; ``human`` is the observed human
    action (robot watch) or the reply (communicative), -1 if none. ``u``: tie-break uniform.
    Never-experienced (NaN) entries never win unless the row has no other; ``unvisited`` is
    kept for the call signature (the table's initialisation, :func:`init_learner`, decides)."""
    H = env.H
    if env.scheme == "robot_watch":
        return argmax_tie(masked(learner.q[x, :, human]), u, tie_break)
    if env.scheme == "communicative":
        r = row_index(env, x, human)
        row = masked(learner.q[r])
        joint = argmax_tie(row.reshape(-1), u, tie_break) // H
        restricted = argmax_tie(row[:, jnp.maximum(human, 0)], u, tie_break)
        return jnp.where(human >= 0, restricted, joint)
    flat = masked(learner.q[x]).reshape(-1)
    if env.has_options:
        qo = masked(learner.q_opt[x])
        both = jnp.concatenate([flat, qo.reshape(-1)])
        idx = argmax_tie(both, u, tie_break)
        n = flat.shape[0]
        return jnp.where(idx < n, idx // H, env.R + (idx - n) // env.num_human_options)
    return argmax_tie(flat, u, tie_break) // H
