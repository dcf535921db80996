"""Learner state (Q tables) and the greedy / epsilon-greedy robot policy of Ch 5.

Q tables are indexed by the observation, not the true state:

- ``q``: ``(Xq, A, H)`` over (observation row, robot action, human action). ``Xq = X`` except
  in the communicative scheme, where a row is ``(x, reply)``: ``x * (H + 1) + reply + 1``
  (``reply = -1`` when the robot has not asked). ``A = R + num_comm``.
- ``q_opt``: ``(X, OR, OH)`` over joint options (HMAB-RL; a dummy ``(1, 1, 1)`` otherwise).
- ``freq``: ``(Xq, H)`` the communicative algorithm's counts of the human's replies (Alg 4).

How never-updated entries count (``unvisited``; the thesis initialises Q "arbitrarily"):

- ``"robot"`` (default): every table starts "not yet experienced" (NaN) and an entry's first
  update starts from 0. The robot ranks its own actions: a robot action (primitive,
  communicative action or option) it has tried in a row is worth the best value among the
  human actions it has been met with there; one it has never tried there is worth 0, the
  initial value. This is a 0-initialised table over the robot's choices: an action that proved
  invalid (negative) drops below the untried ones, so a new row is explored action by action
  instead of repeating its first (invalid) experience. The friend Nash value of a row is the
  maximum of those values (joint entries for robot watch, whose robot sees the human action).
  At test time (:mod:`hrcjax.rl.evaluation`) the robot executes what it learned: among
  equally valued actions a tried one beats an untried one (``AlgoConfig.test_ties="tried"``),
  so that, as the thesis notes, one training episode already yields a valid greedy path.
- ``"exclude"``: the greedy choice and the Nash value range over the experienced joint entries
  only (a row with none is a uniform choice, Nash value 0), as a dictionary-based table would.
- ``"zero"``: every joint entry starts at 0 and takes part (the textbook joint table; a
  never-met ``(r, h)`` of an invalid robot action then keeps 0 and ties the valid ones).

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

__all__ = ["UNVISITED", "Learner", "init_learner", "row_index", "argmax_tie", "greedy_action",
           "masked", "nash_value", "robot_values"]


class Learner(struct.PyTreeNode):
    """Tables of one learner (see the module docstring for shapes)."""

    q: jax.Array
    q_opt: jax.Array
    freq: jax.Array


UNVISITED = ("robot", "exclude", "zero")
"""The ways never-updated entries count (see the module docstring)."""


def check_unvisited(unvisited: str) -> None:
    if unvisited not in UNVISITED:
        raise ValueError(f"unvisited must be one of {UNVISITED}, got {unvisited!r}")


def init_learner(env: HTMEnv, *, unvisited: str = "robot") -> Learner:
    """Initial tables for ``env`` (the thesis initialises "arbitrarily"): NaN ("not yet
    experienced") with ``unvisited="robot"`` or ``"exclude"``, 0 with ``"zero"``."""
    check_unvisited(unvisited)
    fill = 0.0 if unvisited == "zero" else jnp.nan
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


def robot_values(values: jax.Array) -> jax.Array:
    """``values (..., A, H)`` -> ``(..., A)``: each robot action's best experienced value over
    the human actions, 0 for a robot action never tried (``unvisited="robot"``)."""
    m = jnp.max(masked(values), axis=-1)
    return jnp.where(jnp.isfinite(m), m, 0.0)


def nash_value(values: jax.Array, unvisited: str = "robot", *, joint: bool = False) -> jax.Array:
    """Friend Nash value of a row ``values (A, H)``: the max over its joint actions.

    ``unvisited="robot"``: over the robot actions' values (:func:`robot_values`), or with
    ``joint`` over the joint entries with never-met ones at 0; ``"exclude"``: over the
    experienced entries, 0 if there are none; ``"zero"``: plain max."""
    if unvisited == "robot":
        if joint:
            return jnp.max(jnp.nan_to_num(values, nan=0.0))
        return jnp.max(robot_values(values))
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


def argmax_tie(values: jax.Array, u: jax.Array, tie_break: str, *,
               prefer: jax.Array | None = None) -> jax.Array:
    """Argmax of a 1-D array; ties broken at random by the uniform ``u`` (``"random"``: the
    tied entry with the largest hash noise) or by the first index (``"first"``). With a bool
    mask ``prefer``, a tied entry in the mask beats tied entries outside it."""
    best = values >= jnp.max(values)
    if prefer is not None:
        best = best & (prefer | ~jnp.any(best & prefer))
    if tie_break == "first":
        return jnp.argmax(best).astype(jnp.int32)
    noise = _hash_noise(values.shape[-1], u)
    return jnp.argmax(jnp.where(best, noise, jnp.uint32(0))).astype(jnp.int32)


def _tried(values: jax.Array) -> jax.Array:
    """``values (..., A, H)`` -> ``(..., A)`` bool: the robot action was experienced."""
    return jnp.any(~jnp.isnan(values), axis=-1)


def greedy_action(
    env: HTMEnv, learner: Learner, x: jax.Array, human: jax.Array, u: jax.Array, *,
    tie_break: str = "random", unvisited: str = "robot", prefer_tried: bool = False,
) -> jax.Array:
    """The greedy robot action (int32) for observation ``x``; ``human`` is the observed human
    action (robot watch) or the reply (communicative), -1 if none. ``u``: tie-break uniform.
    ``unvisited`` says how never-experienced (NaN) entries count (module docstring); with
    ``prefer_tried`` (``unvisited="robot"`` only) an action already tried in the row beats an
    untried one of the same value (the test-time policy, :mod:`hrcjax.rl.evaluation`)."""
    H = env.H
    if unvisited == "robot":
        if env.scheme == "robot_watch":
            col = learner.q[x, :, human]
            pref = ~jnp.isnan(col) if prefer_tried else None
            return argmax_tie(jnp.nan_to_num(col, nan=0.0), u, tie_break, prefer=pref)
        if env.scheme == "communicative":
            row = learner.q[row_index(env, x, human)]
            col = row[:, jnp.maximum(human, 0)]
            joint = argmax_tie(robot_values(row), u, tie_break,
                               prefer=_tried(row) if prefer_tried else None)
            restricted = argmax_tie(jnp.nan_to_num(col, nan=0.0), u, tie_break,
                                    prefer=~jnp.isnan(col) if prefer_tried else None)
            return jnp.where(human >= 0, restricted, joint)
        v = robot_values(learner.q[x])
        tried = _tried(learner.q[x])
        if env.has_options:
            v = jnp.concatenate([v, robot_values(learner.q_opt[x])])
            tried = jnp.concatenate([tried, _tried(learner.q_opt[x])])
        return argmax_tie(v, u, tie_break, prefer=tried if prefer_tried else None)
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
