"""Ch 5 greedy policy: robot-level values of a partly experienced row, tie preferences, and the
thesis's remark (Sec 5.5.1) that one training episode already yields a valid greedy path."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax.rl import algorithm_config, make_env, train
from hrcjax.rl.evaluation import greedy_rollout
from hrcjax.rl.policy import argmax_tie, greedy_action, init_learner, nash_value, robot_values

NAN = np.nan


def test_robot_values_and_nash_on_a_hand_made_row():
    row = jnp.array([[NAN, -0.2, NAN],   # tried once, invalid
                     [NAN, NAN, NAN],    # never tried: worth 0
                     [0.5, NAN, 0.1]])   # tried with two human actions: best 0.5
    np.testing.assert_allclose(np.asarray(robot_values(row)), [-0.2, 0.0, 0.5])
    assert float(nash_value(row, "robot")) == 0.5
    assert float(nash_value(row[:2], "robot")) == 0.0  # an untried action is worth 0
    assert float(nash_value(row[:1], "exclude")) == pytest.approx(-0.2)  # experienced only
    assert float(nash_value(jnp.full((2, 3), NAN), "exclude")) == 0.0
    assert float(nash_value(row[:1], "robot", joint=True)) == 0.0  # joint: never-met (r, h) = 0


def test_argmax_tie_prefers_the_mask_only_among_ties():
    v = jnp.array([0.0, 0.0, 0.0, -1.0])
    prefer = jnp.array([False, True, False, True])
    for u in np.linspace(0.01, 0.99, 25):
        assert int(argmax_tie(v, jnp.float32(u), "random", prefer=prefer)) == 1
    # a preferred entry that is not among the maxima does not win
    last = jnp.array([False] * 3 + [True])
    assert int(argmax_tie(v, jnp.float32(0.3), "first", prefer=last)) == 0
    # random ties without a preference reach every tied index
    seen = {int(argmax_tie(v, jnp.float32(u), "random")) for u in np.linspace(0.01, 0.99, 64)}
    assert seen == {0, 1, 2}


def test_greedy_action_explores_untried_before_repeating_an_invalid_one():
    cfg = algorithm_config("human_watch")
    env = make_env(cfg)
    lrn = init_learner(env)
    x = int(env.tables.obs[0])
    lrn = lrn.replace(q=lrn.q.at[x, 2, 0].set(-0.2))  # robot action 2 proved invalid
    picks = {int(greedy_action(env, lrn, jnp.int32(x), jnp.int32(-1), jnp.float32(u)))
             for u in np.linspace(0.01, 0.99, 64)}
    assert 2 not in picks and len(picks) == env.R - 1
    # the old "exclude" reading keeps choosing the only experienced (invalid) action
    ex = int(greedy_action(env, lrn, jnp.int32(x), jnp.int32(-1), jnp.float32(0.5),
                           unvisited="exclude"))
    assert ex == 2
    # a tried valid action at value 0 ties the untried ones in training, wins at test time
    lrn2 = lrn.replace(q=lrn.q.at[x, 5, 1].set(0.0))
    test = {int(greedy_action(env, lrn2, jnp.int32(x), jnp.int32(-1), jnp.float32(u),
                              prefer_tried=True)) for u in np.linspace(0.01, 0.99, 16)}
    assert test == {5}


@pytest.mark.parametrize("name", ["single", "human_watch"])
def test_one_training_episode_yields_a_valid_greedy_path(name):
    """Sec 5.5.1: "we will always recover a correct set of actions ... even after only one
    learning episode. This is because we penalize all invalid actions." An episode from the
    start state (the previous profile; the thesis profile starts episodes mid-task)."""
    cfg = algorithm_config(name, profile="previous")
    env = make_env(cfg)
    p = env.params()
    for seed in range(4):
        curve, lrn = train(jax.random.key(seed), env, cfg, [1])
        if int(curve["completed"][0]) != 1:  # the episode hit the cap: nothing is promised
            continue
        tr = greedy_rollout(jax.random.key(100 + seed), env, cfg.tie_break, p, lrn,
                            3 * env.max_path, cfg.unvisited, "tried")
        live = np.asarray(tr["live"])
        assert np.all(np.asarray(tr["valid"])[live]), f"seed {seed}: invalid greedy step"
        assert not live[-1], f"seed {seed}: the greedy episode did not finish"


def test_written_out_threefry_matches_jax_random():
    from hrcjax.rl.rng import RawRNG, step_uniforms, uses_threefry

    keys = jax.random.split(jax.random.key(42), 8)
    assert uses_threefry(keys)
    rng = RawRNG(None)
    for i, k in enumerate(keys):
        kd = jax.random.key_data(k)
        for d in (0, 1, 7, 12345, 2**31 + 5):
            np.testing.assert_array_equal(
                np.asarray(rng.fold_in(kd, jnp.uint32(d))),
                np.asarray(jax.random.key_data(jax.random.fold_in(k, jnp.uint32(d)))))
        np.testing.assert_array_equal(np.asarray(rng.uniform(kd, 6)),
                                      np.asarray(jax.random.uniform(k, (6,))))
        np.testing.assert_array_equal(np.asarray(rng.step_uniforms(kd, jnp.int32(i + 3))),
                                      np.asarray(step_uniforms(k, jnp.int32(i + 3))))


def test_option_mismatch_follow_only_skips_states_the_step_reading_tests():
    from hrcjax.rl.evaluation import evaluate

    cfg = algorithm_config("hmab", profile="previous")  # option_test="executed"
    env = make_env(cfg)
    p = env.params()
    _, lrn = train(jax.random.key(2), env, cfg, [15])
    ev = jax.jit(evaluate, static_argnames=("env", "cfg", "n_test"))
    step = ev(jax.random.key(9), env, cfg, p, lrn, n_test=40)  # cfg.option_mismatch == "step"
    follow = ev(jax.random.key(9), env, dataclasses.replace(cfg, option_mismatch="follow"), p,
                lrn, n_test=40)
    # same paths and tie uniforms: "follow" can only leave out inner states of options
    assert (np.asarray(follow["errors"]) <= np.asarray(step["errors"])).all()
    assert int(follow["errors"].sum()) < int(step["errors"].sum())
