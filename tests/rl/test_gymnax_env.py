"""The gymnax adapter of the Ch 5 HTM environment against hrcjax's own environment step, the
training code's rewards, the builder's tables, hand-computed tiny tasks and gymnax's wrappers.

Compile cost: the built environments and the jitted steps are module-scoped fixtures shared by
the tests (one adapter per chair scheme, one per tiny-task view), and the references are
jitted rather than run op by op."""

from __future__ import annotations

import json
from functools import partial

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

gymnax = pytest.importorskip("gymnax")
from gymnax.wrappers.purerl import FlattenObservationWrapper, LogWrapper  # noqa: E402

from hrcjax.rl import evaluation, steps  # noqa: E402
from hrcjax.rl.configs import algorithm_config, default_observation, make_env  # noqa: E402
from hrcjax.rl.env import reset_u  # noqa: E402
from hrcjax.rl.env import step as env_step  # noqa: E402
from hrcjax.rl.gymnax_env import (  # noqa: E402
    HTMGymnaxEnv,
    make_gymnax_env,
    policy_errors,
)
from hrcjax.rl.policy import init_learner  # noqa: E402
from hrcjax.rl.rng import episode_reset  # noqa: E402
from hrcjax.tasks.htm import Leaf, Sequential, Task  # noqa: E402
from hrcjax.tasks.preference_sets import JointPreferenceSet  # noqa: E402


def _where(c, a, b):
    return jax.tree.map(lambda x, y: jnp.where(c, x, y), a, b)


def _policy(params, s, n_actions, R, u):
    """A state-driven behaviour: the first valid robot action 60 % of the time, else random."""
    good = jnp.argmax(params.robot_valid[s]).astype(jnp.int32)
    rnd = jnp.minimum(jnp.floor(u[1] * n_actions), n_actions - 1).astype(jnp.int32)
    return jnp.where(u[0] < 0.6, good, rnd)


def _reference(env, cfg, key, T, n_actions):
    """hrcjax's own environment, the training code's reward (``steps.update``) and an
    explicit auto-reset keyed as gymnax's ``step`` keys it, from ``cfg.start``."""
    params = env.params()
    k0, k_steps, k_pol = jax.random.split(key, 3)
    obs, st = episode_reset(k0, env, params, cfg.start)

    def body(c, t):
        obs, st, learner = c
        u = jax.random.uniform(jax.random.fold_in(k_pol, t), (2,))
        a = _policy(params, st.s, n_actions, env.R, u)
        k_step, k_reset = jax.random.split(jax.random.fold_in(k_steps, t))
        obs2, st2, done, info = env_step(k_step, env, st, a, params)
        learner, reward = steps.update(env, cfg, params, learner, obs, a, info, obs2)
        obs_r, st_r = episode_reset(k_reset, env, params, cfg.start)
        rec = dict(s=st2.s, x=obs2.x, human=obs2.human, reward=reward,
                   terminal=params.terminal[st2.s], done=done, valid=info.valid)
        obs3, st3 = _where(done, (obs_r, st_r), (obs2, st2))
        return (obs3, st3, learner), rec

    (_, st_end, learner), recs = jax.lax.scan(body, (obs, st, init_learner(env)), jnp.arange(T))
    return recs, st_end, learner


def _adapter(genv, p, key, T):
    env = genv.env
    k0, k_steps, k_pol = jax.random.split(key, 3)
    obs, state = genv.reset(k0, p)

    def body(state, t):
        u = jax.random.uniform(jax.random.fold_in(k_pol, t), (2,))
        a = _policy(p.tables, state.env_state.s, genv.num_actions, env.R, u)
        obs, state2, reward, term, trunc, info = genv.step(jax.random.fold_in(k_steps, t),
                                                          state, a, p)
        rec = dict(obs=obs, final_obs=info["final_observation"], s=info["s_next"], x=info["x"],
                   reward=reward, term=term, trunc=trunc, valid=info["valid"],
                   s_after=state2.env_state.s)
        return state2, rec

    return jax.lax.scan(body, state, jnp.arange(T))


@pytest.mark.parametrize("name", ["single_pref", "communicative", "hmab"])
def test_trajectories_rewards_terminations_equal_hrcjax_step_for_step(name):
    cfg = algorithm_config(name)
    # a short cap: episodes both end and get truncated
    env = make_env(cfg, max_steps=make_env(cfg).max_path + 2)
    genv = HTMGymnaxEnv(env, cfg, start=None)  # the thesis profile's training start, "path"
    assert genv.start == cfg.start == "path"
    p = genv.default_params
    T = 200
    both = jax.jit(lambda k: (_reference(env, cfg, k, T, genv.num_actions),
                              _adapter(genv, p, k, T)))
    (ref, _, learner), (state_end, got) = both(jax.random.key(7))
    ref = jax.tree.map(np.asarray, ref)
    got = jax.tree.map(np.asarray, got)
    np.testing.assert_array_equal(got["s"], ref["s"])
    np.testing.assert_array_equal(got["x"], ref["x"])
    np.testing.assert_array_equal(got["valid"], ref["valid"])
    np.testing.assert_array_equal(got["reward"], ref["reward"])
    np.testing.assert_array_equal(got["term"], ref["terminal"])
    np.testing.assert_array_equal(got["term"] | got["trunc"], ref["done"])
    # the run saw completions, truncations, invalid steps and the non-trivial rewards
    assert got["term"].sum() >= 3 and (got["trunc"] & ~got["term"]).sum() >= 1
    assert (~got["valid"]).sum() >= 10
    extra = {"single_pref": 5.0, "communicative": 15.0, "hmab": 5.0}[name]  # bonus, ask, option
    assert np.any(got["reward"] == np.float32(extra)), np.unique(got["reward"])
    # the observation before the reset is the built features of the reached state
    feats = env.obs_features[ref["x"]].astype(np.float32)
    if env.scheme != "human_watch":
        feats = np.concatenate([feats, np.eye(env.H + 1)[ref["human"] + 1]], axis=1)
    np.testing.assert_array_equal(got["final_obs"], feats)
    np.testing.assert_array_equal(got["obs"][~(got["term"] | got["trunc"])],
                                  feats[~ref["done"]])
    if env.scheme == "communicative":  # Alg 4's counts carried over every reset
        np.testing.assert_array_equal(np.asarray(state_end.freq), np.asarray(learner.freq))
        assert float(learner.freq.sum()) > 0


def _tiny():
    task = Task("tiny", Sequential((Leaf("a"), Leaf("b"))))
    prefs = JointPreferenceSet("tiny", ("x", "y", "no action"), ("u", "no action"),
                               {"a": (("x", "u"), ("y", "no action")), "b": (("x", "u"),)})
    return task, prefs


@pytest.fixture(scope="module")
def chair_hw():
    """Human Watch on the chair: ``(cfg, env, genv, params)``, whole-task episodes."""
    cfg = algorithm_config("human_watch")
    env = make_env(cfg)
    genv = HTMGymnaxEnv(env, cfg)
    return cfg, env, genv, genv.default_params


@pytest.fixture(scope="module")
def chair_rw():
    """Robot Watch on the chair: ``(cfg, env, genv, params)``."""
    cfg = algorithm_config("robot_watch")
    env = make_env(cfg)
    genv = HTMGymnaxEnv(env, cfg)
    return cfg, env, genv, genv.default_params


def test_auto_reset_on_a_hand_checked_tiny_task():
    task, prefs = _tiny()
    cfg = algorithm_config("human_watch")  # the adapter's default start: the task's start
    genv, p = make_gymnax_env(cfg, task, prefs)
    assert genv.env.observation == "state" and genv.obs_dim == 4  # start, a1, a done, done
    obs0, st = genv.reset(jax.random.key(0), p)
    np.testing.assert_array_equal(obs0, [1, 0, 0, 0])
    # x (valid), x (invalid: a's second pair is y), y, x (completes the task)
    rewards, terms, obs_seq = [], [], []
    for i, a in enumerate([0, 0, 1, 0]):
        obs, st, r, term, trunc, info = genv.step(jax.random.key(10 + i), st, a, p)
        rewards.append(float(r))
        terms.append(bool(term))
        obs_seq.append(np.asarray(info["final_observation"]))
        assert not bool(trunc)
    assert rewards == [0.0, -1.0, 0.0, 10.0] and terms == [False, False, False, True]
    np.testing.assert_array_equal(obs_seq[-1], [0, 0, 0, 1])  # the terminal observation
    np.testing.assert_array_equal(obs, [1, 0, 0, 0])  # ... and the fresh episode's
    assert int(st.env_state.s) == 0 and int(st.time) == 0
    # the cap: a 4-epoch cap truncates four invalid steps (y at the start) and resets
    p4 = p.replace(max_steps_in_episode=4)
    _, st = genv.reset(jax.random.key(0), p4)
    for i in range(4):
        obs, st, r, term, trunc, _ = genv.step(jax.random.key(i), st, 1, p4)
        assert float(r) == -1.0 and not bool(term) and bool(trunc) == (i == 3)
    assert int(st.time) == 0


def test_spaces_and_gymnax_wrappers_under_jit_vmap_of_256_envs(chair_hw):
    cfg, env0, _, p = chair_hw
    genv = HTMGymnaxEnv(env0, cfg, start="path")  # part-way starts: episodes end in 40 steps
    env = LogWrapper(FlattenObservationWrapper(genv))
    N, T = 256, 40
    a_space, o_space = genv.action_space(p), genv.observation_space(p)
    assert isinstance(a_space, gymnax.environments.spaces.Discrete) and a_space.n == genv.env.R
    assert o_space.shape == (19 + genv.env.R + genv.env.H,)

    @jax.jit
    def run(key):
        keys = jax.random.split(key, N)
        obs, st = jax.vmap(env.reset, (0, None))(keys, p)

        def body(c, t):
            obs, st = c
            ks = jax.vmap(lambda k: jax.random.fold_in(k, t))(keys)
            ka = jax.vmap(lambda k: jax.random.fold_in(k, 10_000))(ks)
            a = jax.vmap(a_space.sample)(ka)
            obs2, st2, r, term, trunc, info = jax.vmap(env.step, (0, 0, 0, None))(ks, st, a, p)
            ok = jax.vmap(o_space.contains)(obs2) & jax.vmap(a_space.contains)(a)
            return (obs2, st2), dict(ok=ok, r=r, done=term | trunc, ret=info[
                "returned_episode_returns"], len=info["returned_episode_lengths"])

        (_, _), out = jax.lax.scan(body, (obs, st), jnp.arange(T))
        return jax.vmap(o_space.contains)(obs), out

    ok0, out = jax.tree.map(np.asarray, run(jax.random.key(3)))
    assert ok0.all() and out["ok"].all() and out["ok"].shape == (T, N)
    # LogWrapper's episode returns equal the rewards summed up to each episode's end
    r, done = out["r"], out["done"]
    assert done.sum() > 0
    for n in range(0, N, 37):
        acc = 0.0
        for t in range(T):
            acc += r[t, n]
            if done[t, n]:
                assert out["ret"][t, n] == pytest.approx(acc, abs=1e-5)
                acc = 0.0


TASK_FILE = {
    "name": "stool",
    "root": {"kind": "sequential", "children": [
        {"kind": "parallel", "children": [
            {"kind": "leaf", "name": "leg 1"}, {"kind": "leaf", "name": "leg 2"}]},
        {"kind": "alternative", "probabilities": [0.7, 0.3], "children": [
            {"kind": "leaf", "name": "glue seat"}, {"kind": "leaf", "name": "screw seat"}]}]},
    "metadata": {},
}


def test_task_file_with_alternatives_and_no_object_model_end_to_end(tmp_path):
    path = tmp_path / "stool.json"
    path.write_text(json.dumps(TASK_FILE))
    prefs = JointPreferenceSet(
        "stool", ("bring leg", "bring glue", "bring screws", "hold", "no action"),
        ("attach", "no action"),
        {"leg 1": (("bring leg", "attach"),), "leg 2": (("bring leg", "attach"),),
         "glue seat": (("bring glue", "no action"), ("hold", "attach")),
         "screw seat": (("bring screws", "attach"),)})
    cfg = algorithm_config("robot_watch")  # the human picks first: its HTM probabilities
    env = make_env(cfg, str(path), prefs)
    assert env.observation == "state" == default_observation(env.task)
    assert make_env(cfg, path, prefs).num_states == env.num_states  # a Path works too
    # states by hand: start, one leg, both legs, glue brought, glued, screwed
    assert env.num_states == 6 and env.max_path == 4
    genv, p = make_gymnax_env(cfg, path, prefs)
    S, H = env.num_states, env.H
    assert genv.obs_dim == S + H + 1
    T = 200

    def oracle(obs):  # the valid robot action for the shown human action
        s, h = jnp.argmax(obs[..., :S], -1), jnp.argmax(obs[..., S:], -1) - 1
        return jnp.argmax(p.tables.valid[s, :, jnp.maximum(h, 0)], axis=-1).astype(jnp.int32)

    wrong = lambda obs: jnp.full(obs.shape[0], env.R - 1)  # noqa: E731

    @jax.jit
    def run(key, k_score):
        obs, st = genv.reset(key, p)

        def body(c, t):
            obs, st = c
            obs2, st2, r, term, trunc, info = genv.step(jax.random.fold_in(key, t), st,
                                                        oracle(obs), p)
            return (obs2, st2), (r, term, info["s_next"])

        # Sec 5.6 errors of the oracle and of "no action" (never valid), in the same program
        errs = [policy_errors(k_score, genv, p, pol, 20) for pol in (oracle, wrong)]
        return jax.lax.scan(body, (obs, st), jnp.arange(T))[1], errs

    (r, term, s_next), (e_oracle, e_wrong) = jax.tree.map(
        np.asarray, run(jax.random.key(0), jax.random.key(1)))
    # the oracle robot: no invalid reward, and the final reward exactly at each end
    assert set(np.unique(r)) <= {0.0, 10.0}
    np.testing.assert_array_equal(r == 10.0, term)
    assert term.sum() >= 40
    # which seat was made follows the alternative's probabilities (0.7 glue; > 4 s.d.)
    glued = [s for s, d in enumerate(env.states) if any(
        env.task.leaf_index("glue seat") in h[0] for h in d)]
    frac = np.isin(s_next[term], glued).mean()
    assert 0.45 < frac < 0.95, frac
    # Sec 5.6 errors: the oracle policy makes none, "no action" errs at every step
    assert int(e_oracle.sum()) == 0
    assert set(e_wrong) == {3, 4}  # one error per step of a 3-step (screw) or 4-step (glue) path


def _x_of(env, obs):
    feats = jnp.asarray(env.obs_features, jnp.float32)
    return jnp.argmax(jnp.all(feats[None] == obs[:, None, : feats.shape[1]], axis=-1), axis=-1)


@pytest.mark.parametrize("which", ["chair_hw", "chair_rw"])
def test_policy_errors_equal_the_sec56_evaluation_of_a_q_table(which, request):
    cfg, env, genv, p = request.getfixturevalue(which)
    lrn = init_learner(env)
    q = jax.random.normal(jax.random.key(5), lrn.q.shape)  # every entry tried, no ties
    lrn = lrn.replace(q=q)

    def greedy(obs):
        x = _x_of(env, obs)
        if env.scheme == "robot_watch":
            h = jnp.argmax(obs[:, -(env.H + 1):], axis=-1) - 1
            return jnp.argmax(q[x, :, jnp.maximum(h, 0)], axis=-1)
        return jnp.argmax(jnp.max(q[x], axis=-1), axis=-1)

    key = jax.random.key(1)
    both = jax.jit(lambda k: (evaluation.evaluate(k, env, cfg, env.params(), lrn, n_test=8)[
        "errors"], policy_errors(k, genv, p, greedy, 8)))
    want, got = both(key)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    assert int(want.sum()) > 0


def test_joint_actions_follow_the_builders_tables(chair_hw):
    cfg, env, _, _ = chair_hw
    genv = HTMGymnaxEnv(env, cfg, actions="joint")
    p = genv.default_params
    R, H = env.R, env.H
    assert genv.action_space(p).n == R * H
    valid = np.asarray(env.tables.valid)
    nxt = np.asarray(env.tables.trans_next)[..., 0]
    term = np.asarray(env.tables.terminal)
    step = jax.jit(genv.step_env)
    _, st = genv.reset(jax.random.key(0), p)
    rng = np.random.default_rng(0)
    n_valid = 0
    for t in range(60):
        s = int(st.env_state.s)
        pairs = np.argwhere(valid[s])
        if rng.random() < 0.5 and len(pairs):
            r, h = pairs[rng.integers(len(pairs))]
        else:
            r, h = rng.integers(R), rng.integers(H)
        _, st2, rew, done, info = step(jax.random.key(t), st, jnp.int32(r * H + h), p)
        s2 = int(st2.env_state.s)
        if valid[s, r, h]:
            n_valid += 1
            assert s2 == nxt[s, r, h] and float(rew) == (10.0 if term[s2] else 0.0)
        else:
            assert s2 == s and float(rew) == -1.0
        assert bool(done) == term[s2]
        st = st2 if not term[s2] else genv.reset(jax.random.key(100 + t), p)[1]
    assert n_valid >= 15
    assert genv.action_name(0) == f"{env.robot_actions[0]} / {env.human_actions[0]}"


def test_leaves_and_signature_views_by_hand():
    task, prefs = _tiny()
    cfg = algorithm_config("human_watch")
    genv, p = make_gymnax_env(cfg, task, prefs, observation="leaves")
    step = jax.jit(genv.step_env)
    # states: start, in a after pair 1, a done, all done; features (a, b | k=0, k=1)
    want = {(): [0, 0, 1, 0], (0,): [0, 0, 0, 1], (0, 1): [1, 0, 1, 0], (0, 1, 0): [1, 1, 1, 0]}
    for actions, w in want.items():
        obs, st = genv.reset(jax.random.key(0), p)
        for a in actions:
            obs, st, *_ = step(jax.random.key(1), st, jnp.int32(a), p)
        np.testing.assert_array_equal(obs, w)
    gs, ps = make_gymnax_env(cfg, task, prefs, observation="signatures")
    sig = gs.signatures  # (L, 5): the Sec 4.1 probability vectors
    keys = jax.random.split(jax.random.key(2), 4000)

    @jax.jit
    def draws(keys):
        _, st = gs.reset(jax.random.key(0), ps)
        _, st_in_a, *_ = gs.step_env(jax.random.key(1), st, jnp.int32(0), ps)
        obs = jax.vmap(lambda k: gs.observe_state(k, st_in_a.env_state, ps))(keys)
        return obs, gs.observe_state(keys[0], st.env_state, ps)

    d, at_start = jax.tree.map(np.asarray, draws(keys))
    assert set(np.unique(d)) <= {0.0, 1.0}
    np.testing.assert_allclose(d.mean(0), sig[0], atol=0.035)  # 4.5 s.d. of 4000 draws
    np.testing.assert_array_equal(at_start, np.zeros(5))


class EagerAndJitted(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    def test_reset_and_step_equal_hrcjax_eagerly_and_under_jit(self):
        genv, p = make_gymnax_env("robot_watch", *_tiny())  # tiny: few eager op shapes
        reset, step = self.variant(genv.reset_env), self.variant(genv.step_env)
        obs, st = reset(jax.random.key(4), p)
        obs2, st2, r, term, info = step(jax.random.key(5), st, jnp.int32(0), p)
        # hrcjax's reset draws the human's first action from uniform(key); the reference
        # runs jitted (one program for both variants)
        st_ref, st_ref2, info_ref = _rw_reference(genv.env, p.tables, st.env_state.s)
        assert int(st.env_state.h) == int(st_ref.h)
        assert int(st2.env_state.s) == int(st_ref2.s) and int(st2.time) == 1
        assert float(r) == (-1.0 if not bool(info_ref.valid) else 0.0)
        assert int(obs2[-(genv.env.H + 1):].argmax()) == int(st_ref2.h) + 1


@partial(jax.jit, static_argnums=0)
def _rw_reference(env, tables, s0):
    u = jax.random.uniform(jax.random.key(4))
    _, st_ref = reset_u(u, env, tables, s0)
    _, st_ref2, _, info_ref = env_step(jax.random.key(5), env, st_ref, jnp.int32(0), tables)
    return st_ref, st_ref2, info_ref


def test_step_compiles_once_per_shape(chair_hw):
    _, _, genv, p = chair_hw
    traced = chex.assert_max_traces(n=1)(
        lambda k, st, a, pp: genv.step(k, st, a, pp))
    fn = jax.jit(traced)
    _, st = genv.reset(jax.random.key(0), p)
    out = fn(jax.random.key(1), st, jnp.int32(0), p)
    p2 = p.replace(r_invalid=-7.0, max_steps_in_episode=50)  # new values, same shapes
    out2 = fn(jax.random.key(2), out[1], jnp.int32(9), p2)
    assert float(out2[2]) == -7.0  # "no action" is invalid at the start
    chex.clear_trace_counter()


def test_bad_arguments_name_the_argument(chair_hw):
    cfg, env, genv, _ = chair_hw
    with pytest.raises(ValueError, match="scheme"):
        HTMGymnaxEnv(env, algorithm_config("robot_watch"))
    with pytest.raises(ValueError, match="view"):
        HTMGymnaxEnv(env, cfg, view="pixels")
    with pytest.raises(ValueError, match="actions"):
        HTMGymnaxEnv(env, cfg, actions="both")
    with pytest.raises(ValueError, match="start"):
        HTMGymnaxEnv(env, cfg, start="middle")
    with pytest.raises(ValueError, match="joint"):
        make_gymnax_env("hmab", actions="joint")
    with pytest.raises(ValueError, match="observation"):
        make_gymnax_env("human_watch", observation="pixels")
    with pytest.raises(ValueError, match="task"):
        make_env(cfg, "no_such_task")
    _, st = genv.reset(jax.random.key(0), genv.default_params)
    with pytest.raises(ValueError, match="action"):
        genv.step_env(jax.random.key(0), st, 99, genv.default_params)
    with pytest.raises(ValueError, match="action"):
        genv.step(jax.random.key(0), st, -1, genv.default_params)


def test_make_env_default_observation_and_unchanged_builtins():
    cfg = algorithm_config("human_watch")
    assert make_env(cfg) is make_env(cfg)  # still cached by name
    assert make_env(cfg).observation == "objects+last"
    assert make_env(cfg, observation="objects").num_obs < make_env(cfg).num_obs
    inert = JointPreferenceSet("inert", ("no action",), ("no action",), {})
    env = make_env(cfg, "chair_simple", inert)
    assert env.observation == "state" and env.num_obs == env.num_states


def test_without_gymnax_the_import_error_names_the_extra(monkeypatch):
    import importlib
    import sys

    for mod in ("gymnax", "gymnax.environments"):
        monkeypatch.setitem(sys.modules, mod, None)  # as if not installed
    monkeypatch.delitem(sys.modules, "hrcjax.rl.gymnax_env")
    with pytest.raises(ImportError, match=r"pip install 'hrcjax\[gym\]'"):
        importlib.import_module("hrcjax.rl.gymnax_env")
