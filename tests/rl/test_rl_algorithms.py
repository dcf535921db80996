"""Ch 5 learners: hand-computed updates, a Python-loop reference, checkpoint/independent
equality, a tiny task solved exactly, sharding."""

from __future__ import annotations

import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from host_devices import run_with_host_devices

from hrcjax.rl.builder import build_env
from hrcjax.rl.configs import algorithm_config, make_env
from hrcjax.rl.env import EnvState, Obs, StepInfo
from hrcjax.rl.evaluation import evaluate
from hrcjax.rl.policy import init_learner
from hrcjax.rl.rng import episode_start, step_uniforms
from hrcjax.rl.steps import update
from hrcjax.rl.training import train, train_curves
from hrcjax.tasks.htm import Leaf, Sequential, Task
from hrcjax.tasks.preference_sets import JointPreferenceSet


def _tiny():
    task = Task("tiny", Sequential((Leaf("a"), Leaf("b"), Leaf("c"))))
    prefs = JointPreferenceSet("tiny", ("x", "y", "no action"), ("u", "no action"),
                               {"a": (("x", "u"),), "b": (("y", "no action"), ("x", "u")),
                                "c": (("no action", "no action"),)})
    return task, prefs


def test_q_update_against_hand_computation():
    # alpha 0.2, gamma 0.9, invalid -1, final 10
    cfg = algorithm_config("human_watch", profile="previous")
    env = make_env(cfg)
    p = env.params()
    lrn = init_learner(env)
    x, x2 = int(env.tables.obs[0]), 7
    s_next = int(np.where(env.tables.obs == x2)[0][0])
    # never-experienced entries are NaN; row x2 has two experienced entries
    q = lrn.q.at[x, 3, 2].set(0.5).at[x2, 1, 1].set(2.0).at[x2, 4, 0].set(-3.0)
    lrn = lrn.replace(q=q)
    info = StepInfo(s=jnp.int32(0), s_next=jnp.int32(s_next), h=jnp.int32(2),
                    valid=jnp.bool_(True), final=jnp.bool_(False),
                    communicated=jnp.bool_(False), option=jnp.bool_(False),
                    primitive_steps=jnp.int32(1), bonus=jnp.float32(0.0))
    new, reward = update(env, cfg, p, lrn, Obs(jnp.int32(x), jnp.int32(-1)), jnp.int32(3),
                         info, Obs(jnp.int32(x2), jnp.int32(-1)))
    assert float(reward) == 0.0
    np.testing.assert_allclose(float(new.q[x, 3, 2]), 0.8 * 0.5 + 0.2 * (0.0 + 0.9 * 2.0))
    # a first update starts from 0
    new2, _ = update(env, cfg, p, lrn, Obs(jnp.int32(x), jnp.int32(-1)), jnp.int32(5), info,
                     Obs(jnp.int32(x2), jnp.int32(-1)))
    np.testing.assert_allclose(float(new2.q[x, 5, 2]), 0.2 * (0.0 + 0.9 * 2.0))
    # invalid: reward -1, same bootstrap
    new, reward = update(env, cfg, p, lrn, Obs(jnp.int32(x), jnp.int32(-1)), jnp.int32(3),
                         info._replace(valid=jnp.bool_(False)),
                         Obs(jnp.int32(x2), jnp.int32(-1)))
    assert float(reward) == -1.0
    np.testing.assert_allclose(float(new.q[x, 3, 2]), 0.8 * 0.5 + 0.2 * (-1.0 + 0.9 * 2.0))
    # inactive (episode over): nothing changes
    new, _ = update(env, cfg, p, lrn, Obs(jnp.int32(x), jnp.int32(-1)), jnp.int32(3), info,
                    Obs(jnp.int32(x2), jnp.int32(-1)), active=False)
    np.testing.assert_array_equal(np.asarray(new.q), np.asarray(lrn.q))  # NaNs equal too


def test_communicative_reward_from_reply_frequencies():
    cfg = algorithm_config("communicative", profile="previous")  # frequency="asked"
    env = make_env(cfg)
    p = env.params()
    lrn = init_learner(env)
    H = env.H
    row = 0 * (H + 1) + 0  # observation 0, no reply
    info = StepInfo(s=jnp.int32(0), s_next=jnp.int32(0), h=jnp.int32(3), valid=jnp.bool_(True),
                    final=jnp.bool_(False), communicated=jnp.bool_(True),
                    option=jnp.bool_(False), primitive_steps=jnp.int32(1),
                    bonus=jnp.float32(0.0))
    obs, obs2 = Obs(jnp.int32(0), jnp.int32(-1)), Obs(jnp.int32(0), jnp.int32(3))
    a = jnp.int32(env.R)  # communicate
    new, r = update(env, cfg, p, lrn, obs, a, info, obs2)  # first reply: certainty 1
    assert abs(float(r) - (-0.002)) < 1e-7 and float(new.freq[row, 3]) == 1.0
    new, r = update(env, cfg, p, new, obs, a, info._replace(h=jnp.int32(8)), obs2)
    assert float(r) == 15.0  # 1 of 2 replies: certainty 1/2 < 1
    np.testing.assert_allclose(float(new.q[row, env.R, 8]), 0.2 * 15.0)


def _np_hash(n, u):
    seed = np.uint32(np.float32(u) * np.float32(4294967296.0)) if u < 1 else np.uint32(0)
    with np.errstate(over="ignore"):
        h = (np.arange(n, dtype=np.uint32) + np.uint32(1)) * np.uint32(0x9E3779B1) + seed
        h ^= h >> np.uint32(16)
        h *= np.uint32(0x85EBCA6B)
        h ^= h >> np.uint32(13)
        h *= np.uint32(0xC2B2AE35)
        h ^= h >> np.uint32(16)
    return h


def _np_argmax_tie(v, u):
    best = v >= v.max()
    return int(np.argmax(np.where(best, _np_hash(v.size, u), 0)))


def _robot_values(q, seen):
    """Per robot action: best experienced value over human actions, 0 if never tried."""
    best = np.where(seen, q, -np.inf).max(axis=-1)
    return np.where(np.isfinite(best), best, 0.0)


def _reference_human_watch(key, env, cfg, n_episodes):
    """Plain Python/NumPy MAB-RL Human Watch (Alg 2) with the same random numbers; the
    greedy choice and Nash value follow ``cfg.unvisited`` ("robot" or "exclude")."""
    T = env.tables
    X, R, H = env.num_obs, env.R, env.H
    q = np.zeros((X, R, H), np.float32)
    seen = np.zeros((X, R, H), bool)  # the reference keeps a separate experienced mask
    k_train = jax.random.split(key)[0]
    p = env.params()
    decisions = 0
    for e in range(n_episodes):
        _, _, ek = episode_start(env, p, k_train, e)
        s, t = 0, 0
        while True:
            u = np.asarray(step_uniforms(ek, t))
            x = int(T.obs[s])
            if cfg.unvisited == "robot":
                greedy = _np_argmax_tie(_robot_values(q[x], seen[x]), u[2])
            else:
                vals = np.where(seen[x], q[x], -np.inf).reshape(-1)
                greedy = _np_argmax_tie(vals, u[2]) // H
            rnd = min(int(np.floor(u[1] * R)), R - 1)
            a = greedy if u[0] < cfg.greedy else rnd
            cdf = T.hw_cdf[s, a]
            h = min(int(np.sum(cdf <= u[3])), H - 1)
            valid = bool(T.valid[s, a, h])
            s2 = int(T.trans_next[s, a, h, 0])
            final = bool(T.terminal[s2]) and not T.terminal[s]
            r = cfg.r_invalid if not valid else (cfg.r_final if final else cfg.r_step)
            x2 = int(T.obs[s2])
            if cfg.unvisited == "robot":
                nxt = _robot_values(q[x2], seen[x2]).max()
            else:
                nxt = np.where(seen[x2], q[x2], -np.inf).max()
            nash = 0.0 if (T.terminal[s2] or not np.isfinite(nxt)) else nxt
            q[x, a, h] = (1 - cfg.alpha) * q[x, a, h] + cfg.alpha * (r + cfg.gamma * nash)
            seen[x, a, h] = True
            s, t = s2, t + 1
            decisions += 1
            if T.terminal[s] or t >= env.max_steps:
                break
    return q, seen, decisions


@pytest.mark.parametrize("inner,unvisited", [("while", "robot"), ("scan", "robot"),
                                             ("while", "exclude")])
def test_scanned_training_equals_python_loop_reference(inner, unvisited):
    cfg = algorithm_config("human_watch", profile="previous", unvisited=unvisited)
    env = make_env(cfg)
    key = jax.random.key(3)
    curve, lrn = train(key, env, cfg, [4], inner=inner)
    q_ref, seen_ref, dec_ref = _reference_human_watch(key, env, cfg, 4)
    assert int(curve["decisions"][0]) == dec_ref
    got = np.asarray(lrn.q)
    np.testing.assert_array_equal(np.isnan(got), ~seen_ref)
    np.testing.assert_allclose(np.nan_to_num(got), q_ref, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("name,profile", [("human_watch", "previous"),
                                          ("communicative", "previous"),
                                          ("communicative", "thesis"),
                                          pytest.param("hmab", "thesis", marks=pytest.mark.slow)])
def test_checkpointed_curve_equals_independent_runs_with_shared_keys(name, profile):
    cfg = algorithm_config(name, profile=profile)
    env = make_env(cfg)
    key = jax.random.key(11)
    budgets = [2, 5, 9]
    full, _ = train(key, env, cfg, budgets)
    for k, b in enumerate(budgets):
        one, _ = train(key, env, cfg, [b])
        np.testing.assert_array_equal(one["errors"][0], full["errors"][k])
        assert int(one["decisions"][0]) == int(full["decisions"][k])
    # the independent protocol: budget B of seed 0 is a fresh run keyed fold_in(seed key, B)
    ind = train_curves(key, env, cfg, budgets, n_seeds=1, protocol="independent")
    seed0 = jax.random.fold_in(key, 0)
    one, _ = train(jax.random.fold_in(seed0, 5), env, cfg, [5])
    np.testing.assert_array_equal(ind["errors"][0, 1], one["errors"][0])


def test_optimal_policy_on_tiny_sequential_task_makes_no_errors():
    task, prefs = _tiny()
    for scheme, name in (("human_watch", "human_watch"), ("robot_watch", "robot_watch")):
        env = build_env(task, prefs, scheme, observation="state")
        cfg = algorithm_config(name)
        p = env.params()
        lrn = init_learner(env)
        valid = np.asarray(env.tables.valid, np.float32)
        if scheme == "human_watch":  # the human adapts: only the robot's part matters
            wrong = 1.0 - np.asarray(env.tables.robot_valid, np.float32)[..., None]
            wrong = np.broadcast_to(wrong, valid.shape)
        else:
            wrong = 1.0 - valid
        good = lrn.replace(q=jnp.asarray(valid))
        bad = lrn.replace(q=jnp.asarray(wrong))
        ev = jax.jit(evaluate, static_argnames=("env", "cfg", "n_test"))
        ev_good = ev(jax.random.key(0), env, cfg, p, good, n_test=5)
        ev_bad = ev(jax.random.key(0), env, cfg, p, bad, n_test=5)
        assert int(ev_good["errors"].sum()) == 0
        assert int(ev_bad["errors"].min()) == env.max_path  # every step wrong
        if scheme == "robot_watch":  # and the learner gets there
            res = train_curves(jax.random.key(1), env, cfg, [1, 200], n_seeds=4)
            assert res["errors"][:, -1].sum() == 0


def test_hyperparameter_and_budget_validation():
    with pytest.raises(ValueError, match="unknown algorithm"):
        algorithm_config("sarsa")
    with pytest.raises(ValueError, match="alpha"):
        algorithm_config("human_watch", alpha=1.5)
    with pytest.raises(ValueError, match="greedy"):
        algorithm_config("human_watch", greedy=-0.1)
    with pytest.raises(ValueError, match="unknown hyperparameters"):
        algorithm_config("human_watch", epsilon=0.3)
    cfg = algorithm_config("human_watch")
    env = make_env(cfg)
    with pytest.raises(ValueError, match="increasing"):
        train_curves(jax.random.key(0), env, cfg, [5, 5, 10], n_seeds=1)
    with pytest.raises(ValueError, match="protocol"):
        train_curves(jax.random.key(0), env, cfg, [5], n_seeds=1, protocol="bootstrap")


SHARD_SCRIPT = textwrap.dedent("""
    import jax, jax.numpy as jnp, numpy as np
    from hrcjax.rl import algorithm_config, build_env, make_env, train_curves
    from hrcjax.tasks.preference_sets import JointPreferenceSet
    from hrcjax.tasks.htm import Leaf, Sequential, Task, Parallel
    assert len(jax.devices()) == 4
    task = Task("t", Sequential((Parallel((Leaf("a"), Leaf("b"))), Leaf("c"))))
    prefs = JointPreferenceSet("p", ("x", "y", "no action"), ("u", "no action"),
        {"a": (("x", "u"),), "b": (("y", "no action"),), "c": (("x", "no action"),)})
    env = build_env(task, prefs, "human_watch", observation="state")
    cfg = algorithm_config("human_watch")
    from hrcjax.rl import training
    from hrcjax.sharding import make_mesh
    compiled = []  # the XLA compilations from here on (jax.monitoring events)
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, duration, **kw: compiled.append(str(kw.get("fun_name")))
        if event == "/jax/core/compile/backend_compile_duration" else None)
    one = train_curves(jax.random.key(0), env, cfg, [2, 6], n_seeds=5)
    del compiled[:]
    sh = train_curves(jax.random.key(0), env, cfg, [2, 6], n_seeds=5, devices=jax.devices())
    for k in one:
        np.testing.assert_array_equal(one[k], sh[k])
    # the sharded call compiles its per-device program once ...
    fn = training.per_device_batch(make_mesh(jax.devices()), env, cfg, 5, "while", True,
                                   False)
    program = "jit(" + fn.__wrapped__.__name__ + ")"
    assert compiled.count(program) == 1, compiled
    # ... a repeat call with new keys reuses it
    del compiled[:]
    again = train_curves(jax.random.key(1), env, cfg, [2, 6], n_seeds=5, devices=jax.devices())
    assert compiled == [], "sharded repeat call recompiled: " + repr(compiled)
    assert again["errors"].shape == sh["errors"].shape
    # ... and each device runs its own loop: no collective in the program (a jit of the whole
    # batch reduces the loop condition across devices at every decision epoch)
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(0), i))(jnp.arange(8))
    hlo = fn.lower(keys, np.array([2, 6], np.int32)).compile().as_text()
    assert "all-reduce" not in hlo and "all-gather" not in hlo
    whole = training.batch_for(8, 6).lower(
        jax.device_put(keys, jax.sharding.NamedSharding(make_mesh(jax.devices()),
                                                        jax.sharding.PartitionSpec("runs"))),
        jnp.asarray([2, 6]), env, cfg, 5, "while").compile().as_text()
    assert "all-reduce" in whole  # the check above can fail
    print("OK")
""")


@pytest.mark.integration
def test_sharded_equals_unsharded_on_forced_host_devices():
    res = run_with_host_devices(SHARD_SCRIPT, 4, timeout=300)
    assert res.returncode == 0 and "OK" in res.stdout, res.stderr[-3000:]


@pytest.mark.slow
def test_ch5_quick_smoke(tmp_path):
    from hrcjax.experiments.ch5 import run

    out = run(tmp_path, quick=True)
    assert (tmp_path / "fig5_1_seeds.png").exists() and (tmp_path / "table5_3.txt").exists()
    assert "human_watch" in out["hrcjax"]


def test_env_state_is_a_pytree():
    st = EnvState(s=jnp.int32(0), h=jnp.int32(-1), reply=jnp.int32(-1), t=jnp.int32(0))
    assert len(jax.tree.leaves(st)) == 4
