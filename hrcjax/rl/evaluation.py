"""Evaluation of trained Q tables as in thesis Sec 5.6 (Algs 1-5), jitted.

For each trained table, ``n_test`` random trajectories are drawn from the HTM
(:func:`hrcjax.tasks.htm.sample_trajectories`) and expanded into their pair-level state paths. At
every state of a path the robot acts greedily (by default, among equally valued actions it
takes one it has tried, ``test_ties="tried"``; ``"train"`` breaks ties as in training) and the
human acts as its algorithm's synchronisation scheme says:

- human watch / single agent: an error when no human action makes the robot's action valid
  (the human adapts to the robot; a valid action for another enabled leaf is not an error);
- robot watch: the robot sees the path's human action ``h``; an error when ``(r, h)`` is
  invalid;
- communicative: if the greedy action asks, the human replies with the path's ``h`` and the
  robot acts again on the replied row (an error if it asks twice or the pair is invalid); asks
  are counted;
- HMAB-RL: a greedy option whose joint pairs coincide with the path's next pairs runs to its
  termination (no errors, the path advances by its length); any other option is an error
  unless it is executable from the state (then the path advances by one step, or with
  ``option_mismatch="follow"`` to the end of the joint option the path runs from there).
  With ``option_test="skip"`` (the thesis profile; Sec 5.6: "in different intermediate states
  where options apply overall, the algorithm would not know what primitives to employ
  instead. Testing knowledge of primitives in this case would go against the goal of speeding
  up learning via HRL") the greedy action where the path begins a joint option is scored once,
  whatever it is, and the path continues at that option's end: no state strictly inside an
  option span of the test path is tested.

Whatever the robot did, evaluation continues along the test path ("regardless of the next
state to which the action pair would have led us"). One error per invalid greedy step;
:func:`evaluate` returns the errors per test trajectory. Keys and uniforms are ``jax.random``'s,
drawn through :mod:`hrcjax.rl.rng` (the written-out threefry where the key allows: the same
bits, a smaller compiled program).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from hrcjax.rl import rng
from hrcjax.rl.configs import AlgoConfig
from hrcjax.rl.env import EnvParams, HTMEnv, reset_u, step_u
from hrcjax.rl.policy import Learner, greedy_action
from hrcjax.rl.rng import test_paths

__all__ = ["test_paths", "path_scores", "path_errors", "evaluate", "greedy_rollout"]


def _prefer_tried(test_ties: str, unvisited: str) -> bool:
    if test_ties not in ("tried", "train"):
        raise ValueError(f"test_ties must be 'tried' or 'train', got {test_ties!r}")
    return test_ties == "tried" and unvisited == "robot"


def path_scores(
    key: jax.Array, env: HTMEnv, cfg: AlgoConfig, params: EnvParams, learner: Learner,
    states: jax.Array, pairs: jax.Array, live: jax.Array,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Per state of one path (``states (P,)``, ...): ``errors (P,)`` and ``asks (P,)`` int32
    of the greedy policy and ``scored (P,)`` bool (the state was tested: live and not inside
    a skipped option span). The greedy policy and the HMAB-RL readings are ``cfg``'s
    (``tie_break``, ``unvisited``, ``test_ties``, ``option_mismatch``, ``option_test``)."""
    policy = dict(tie_break=cfg.tie_break, unvisited=cfg.unvisited,
                  prefer_tried=_prefer_tried(cfg.test_ties, cfg.unvisited))
    P = states.shape[0]
    R, _H = env.R, env.H
    us = rng.uniform(key, (P, 2))
    if env.has_options:
        Lo = params.opt_pairs.shape[2]
        pad = jnp.full((Lo, 2), -2, jnp.int32)
        pairs_pad = jnp.concatenate([jnp.where(live[:, None], pairs, -2), pad], axis=0)

    def body(skip, t):
        s, (_pr, ph), lv = states[t], pairs[t], live[t]
        x = params.obs[s]
        asks = jnp.int32(0)
        if env.scheme == "robot_watch":
            a = greedy_action(env, learner, x, ph, us[t, 0], **policy)
            err = ~params.valid[s, a, ph]
        elif env.scheme == "communicative":
            a = greedy_action(env, learner, x, jnp.int32(-1), us[t, 0], **policy)
            asked = a >= R
            a2 = greedy_action(env, learner, x, ph, us[t, 1], **policy)
            final = jnp.where(asked, a2, a)
            err = (final >= R) | ~params.valid[s, jnp.minimum(final, R - 1), ph]
            asks = asked.astype(jnp.int32)
        else:
            a = greedy_action(env, learner, x, jnp.int32(-1), us[t, 0], **policy)
            prim_err = ~params.robot_valid[s, jnp.minimum(a, R - 1)]
            if env.has_options:
                o = jnp.clip(a - R, 0, env.num_robot_options - 1)
                window = jax.lax.dynamic_slice(pairs_pad, (t, 0), (Lo, 2))  # (Lo, 2)
                # joint options executable here whose pairs coincide with the path's next ones
                same = jnp.all(params.opt_pairs == window[None, None], axis=-1)  # (OR, OH, Lo)
                upto = jnp.arange(Lo)[None, None, :] < params.opt_len[..., None]
                path_opts = jnp.all(same | ~upto, axis=-1) & params.opt_valid[s]  # (OR, OH)
                matches = path_opts[o]
                matched = jnp.any(matches)
                n = params.opt_len[o][jnp.argmax(matches)]
                executable = jnp.any(params.opt_valid[s, o])
                opt_err = ~matched & ~executable
                is_opt = a >= R
                err = jnp.where(is_opt, opt_err, prim_err)
                new_skip = jnp.where(is_opt & matched, n - 1, 0)
                # the longest joint option the path runs from here (0: none)
                n_path = jnp.max(jnp.where(path_opts, params.opt_len, 0))
                if cfg.option_test == "skip":
                    # Sec 5.6: the state where the path begins an option is scored once,
                    # the option's inner states are not tested
                    new_skip = jnp.where(n_path > 0, n_path - 1, new_skip)
                elif cfg.option_mismatch == "follow":
                    # the path runs some other joint option from here: follow it to its end
                    follow = is_opt & ~matched & executable & (n_path > 0)
                    new_skip = jnp.where(follow, n_path - 1, new_skip)
            else:
                err = prim_err
        counted = lv & (skip == 0)
        err = err & counted
        if env.has_options:
            skip2 = jnp.where(counted, new_skip, jnp.maximum(skip - 1, 0))
        else:
            skip2 = skip
        return skip2, (err.astype(jnp.int32), asks * counted, counted)

    _, (errs, asks, scored) = jax.lax.scan(body, jnp.int32(0), jnp.arange(P))
    return errs, asks, scored


def path_errors(
    key: jax.Array, env: HTMEnv, cfg: AlgoConfig, params: EnvParams, learner: Learner,
    states: jax.Array, pairs: jax.Array, live: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """Errors and asks of the greedy policy along one path (sums of :func:`path_scores`)."""
    errs, asks, _ = path_scores(key, env, cfg, params, learner, states, pairs, live)
    return errs.sum(), asks.sum()


def evaluate(
    key: jax.Array, env: HTMEnv, cfg: AlgoConfig, params: EnvParams, learner: Learner, *,
    n_test: int = 5,
) -> dict[str, jax.Array]:
    """Sec 5.6 evaluation of one learner: ``errors (n_test,)`` and ``asks (n_test,)`` int32
    per test trajectory, and ``order_ok ()`` (the greedy rollout from the start completes the
    preferred root block first; False without an ordering preference). Jittable; ``env``,
    ``cfg`` and ``n_test`` are static.

    The greedy policy and readings come from ``cfg``: ``tie_break`` and ``unvisited`` (as in
    training); ``test_ties``: ``"tried"`` (among equally valued actions the robot executes one
    it has tried) or ``"train"`` (ties broken as in training); ``option_mismatch`` (HMAB-RL):
    when the greedy option is executable but not the path's, ``"step"`` moves the path on by
    one step (the robot then acts on the option's inner states) and ``"follow"`` follows the
    path to the end of the joint option it runs from there, if any (its inner states
    untested); ``option_test="skip"``: wherever the path begins a joint option its inner
    states are untested, whatever the greedy action (:func:`path_scores`)."""
    k_paths, k_err, k_roll = rng.split(key, 3)
    states, pairs, live = test_paths(k_paths, env, params, n_test)
    keys = rng.split(k_err, n_test)
    errs, asks = jax.vmap(
        lambda k, s, p, lv: path_errors(k, env, cfg, params, learner, s, p, lv)
    )(keys, states, pairs, live)
    if env.order_block >= 0:
        trace = greedy_rollout(k_roll, env, cfg.tie_break, params, learner, 3 * env.max_path,
                               cfg.unvisited, cfg.test_ties)
        order_ok = jnp.any(trace["bonus"] > 0)
    else:
        order_ok = jnp.bool_(False)
    return {"errors": errs, "asks": asks, "order_ok": order_ok}


@functools.partial(jax.jit,
                   static_argnames=("env", "tie_break", "length", "unvisited", "test_ties"))
def greedy_rollout(
    key: jax.Array, env: HTMEnv, tie_break: str, params: EnvParams, learner: Learner,
    length: int, unvisited: str = "robot", test_ties: str = "tried",
) -> dict[str, jax.Array]:
    """A greedy episode (BEST_PATH of Alg 1) with the scheme's human, ``length`` decision
    epochs at most. Returns per-step arrays ``s, x, human, action, h, valid, communicated,
    bonus, live`` (``live`` False after the episode ended)."""
    k_reset, k_steps = rng.split(key, 2)
    obs, st = reset_u(rng.uniform(k_reset), env, params)  # env.reset(k_reset, ...)

    def body(c, t):
        obs, st, done = c
        k_tie, k_env = rng.split(rng.fold_in(k_steps, t), 2)
        a = greedy_action(env, learner, obs.x, obs.human, rng.uniform(k_tie),
                          tie_break=tie_break, unvisited=unvisited,
                          prefer_tried=_prefer_tried(test_ties, unvisited))
        obs2, st2, done2, info = step_u(rng.uniform(k_env, (3,)), env, st, a, params)
        rec = {"s": st.s, "x": obs.x, "human": obs.human, "action": a, "h": info.h,
               "valid": info.valid, "communicated": info.communicated,
               "bonus": jnp.where(done, 0.0, info.bonus), "live": ~done}
        new = jax.tree.map(lambda n, o: jnp.where(done, o, n), (obs2, st2, done2),
                           (obs, st, done))
        return new, rec

    _, trace = jax.lax.scan(body, (obs, st, jnp.bool_(False)), jnp.arange(length))
    return trace
