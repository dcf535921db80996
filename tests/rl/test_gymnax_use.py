"""The gymnax adapter as a learner written for gymnax meets it: the size of the per-step
``info`` (counted by hand, without running a learner), gymnax's five-value
``LegacyStepAPIWrapper`` (and the docs' example, executed), whole-task episodes by default,
the thesis's reward table (the REWARD procedures of Algorithms 1-5) and its scale, and
out-of-range actions under ``jit`` (invalid steps, checked against the hand-made tiny task)."""

from __future__ import annotations

import math
import pathlib
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

gymnax = pytest.importorskip("gymnax")
from gymnax.wrappers import LegacyStepAPIWrapper, LogWrapper  # noqa: E402

from hrcjax.rl.configs import ALGORITHMS, algorithm_config  # noqa: E402
from hrcjax.rl.gymnax_env import DEFAULT_START, make_gymnax_env  # noqa: E402
from hrcjax.tasks.htm import Leaf, Sequential, Task  # noqa: E402
from hrcjax.tasks.preference_sets import JointPreferenceSet  # noqa: E402

DOCS = pathlib.Path(__file__).resolve().parents[2] / "docs" / "rl_environment.md"

# start (0), in a after its first pair (1), a done (2), all done (3)
TASK = Task("tiny", Sequential((Leaf("a"), Leaf("b"))))
PREFS = JointPreferenceSet("tiny", ("x", "y", "no action"), ("u", "no action"),
                           {"a": (("x", "u"), ("y", "no action")), "b": (("x", "u"),)})
WHOLE_TASK = [0, 0, 1, 0]  # x (valid), x (invalid), y, x (completes the task)


def _nbytes(tree) -> int:
    return sum(math.prod(x.shape) * np.dtype(x.dtype).itemsize for x in jax.tree.leaves(tree))


def test_info_is_scalars_under_1kb_and_a_16x64x200_rollout_stays_under_100mib():
    key = jax.random.key(0)
    for name in ALGORITHMS:
        genv, p = make_gymnax_env(name)
        env = LegacyStepAPIWrapper(LogWrapper(genv))  # what a PureJaxRL learner steps
        _, st = jax.eval_shape(env.reset, key, p)  # shapes only: nothing is compiled
        out = jax.eval_shape(env.step, key, st, jnp.int32(0), p)
        assert len(out) == 5
        info = out[-1]
        assert "freq" not in info
        assert info["final_observation"].shape == (genv.obs_dim,)
        assert all(v.shape == () for k, v in info.items() if k != "final_observation"), name
        # 9 StepInfo fields + x + terminated, truncated + LogWrapper's 4, and the observation
        assert len(info) == 17, sorted(info)
        per_step = _nbytes(info)
        assert per_step <= 17 * 4 + 4 * genv.obs_dim < 1024, (name, per_step)
        assert 16 * 64 * 200 * per_step < 100 * 2**20, (name, per_step)
        if name == "communicative":  # the frequency table lives in the state: 810 x 9 (chair)
            assert st.env_state.freq.shape == (810, 9)
            assert _nbytes(st.env_state.freq) == 810 * 9 * 4


def _docs_example(marker: str) -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOCS.read_text(), flags=re.S)
    found = [b for b in blocks if marker in b]
    assert len(found) == 1, f"one python block of docs/rl_environment.md with {marker!r}"
    return found[0]


def test_legacy_step_api_wrapper_gives_the_five_value_step():
    genv, p = make_gymnax_env("human_watch", TASK, PREFS)
    five = LegacyStepAPIWrapper(genv)
    T = 12
    actions = jnp.asarray(WHOLE_TASK * 3, jnp.int32)

    @jax.jit
    def both(key):
        _, s6 = genv.reset(key, p)
        _, s5 = five.reset(key, p)

        def body(c, t):
            s6, s5 = c
            k = jax.random.fold_in(key, t)
            o6, s6, r6, term, trunc, i6 = genv.step(k, s6, actions[t], p)
            out5 = five.step(k, s5, actions[t], p)
            return (s6, out5[1]), (o6, r6, term, trunc, i6["final_observation"], out5)

        return jax.lax.scan(body, (s6, s5), jnp.arange(T))[1]

    o6, r6, term, trunc, fin6, out5 = jax.tree.map(np.asarray, both(jax.random.key(1)))
    assert len(out5) == 5
    o5, _, r5, done, info5 = out5
    np.testing.assert_array_equal(done, term | trunc)
    np.testing.assert_array_equal(done, [False, False, False, True] * 3)  # by hand
    np.testing.assert_array_equal(o5, o6)
    np.testing.assert_array_equal(r5, r6)
    np.testing.assert_array_equal(info5["final_observation"], fin6)
    np.testing.assert_array_equal(info5["terminated"], term)


def test_the_docs_five_value_example_runs():
    namespace: dict = {}
    exec(compile(_docs_example("LegacyStepAPIWrapper"), str(DOCS), "exec"), namespace)
    assert len(namespace["out"]) == 5


def test_episodes_are_whole_tasks_by_default_and_path_is_the_thesis_option():
    cfg = algorithm_config("human_watch")  # thesis profile: cfg.start == "path"
    assert cfg.start == "path" and DEFAULT_START == "initial"
    keys = jax.random.split(jax.random.key(0), 600)
    starts = {}
    for start in ("default", "path", None):
        kw = {} if start == "default" else {"start": start}
        genv, p = make_gymnax_env(cfg, TASK, PREFS, **kw)
        starts[start] = np.asarray(jax.jit(jax.vmap(
            lambda k, g=genv, pp=p: g.reset(k, pp)[1].env_state.s))(keys))
    assert set(starts["default"]) == {0}
    # "path": a uniform position of the 3 pair steps: start, in a, a done, 1/3 each
    counts = np.bincount(starts["path"], minlength=4)
    assert counts[3] == 0 and np.all(np.abs(counts[:3] / 600 - 1 / 3) < 0.07), counts
    np.testing.assert_array_equal(starts[None], starts["path"])  # None: cfg.start


# The REWARD procedures of Algorithms 1-5 (final, invalid, other valid step, extra).
THESIS_REWARDS = {
    "single": dict(r_final=10, r_invalid=-1, r_step=0),
    "single_pref": dict(r_final=10, r_invalid=-1, r_step=0, r_pref=5),
    "human_watch": dict(r_final=10, r_invalid=-1, r_step=0),
    "robot_watch": dict(r_final=10, r_invalid=-1, r_step=0),
    "communicative": dict(r_final=10, r_invalid=-100, r_step=1, r_comm_uncertain=15,
                          r_comm_certain=-0.002),
    "hmab": dict(r_final=20, r_invalid=-100, r_step=1, r_option=5),
}


def test_default_params_hold_the_thesis_reward_table():
    assert set(THESIS_REWARDS) == set(ALGORITHMS)
    for name, want in THESIS_REWARDS.items():
        _, p = make_gymnax_env(name)
        assert p.reward_scale == 1.0
        for field, value in want.items():
            assert getattr(p, field) == pytest.approx(value), (name, field)
        if "r_pref" not in want:
            assert p.r_pref == 0.0
        if "r_option" not in want:
            assert p.r_option == 0.0


def test_reward_scale_multiplies_every_paid_reward():
    genv, p = make_gymnax_env("hmab", TASK, PREFS, reward_scale=0.5)
    R = genv.env.R
    assert p.reward_scale == 0.5 and genv.env.robot_options == ("a + b", "a")

    @jax.jit
    def rewards(p, actions):
        _, st = genv.reset(jax.random.key(0), p)

        def body(st, a):
            _, st, r, *_ = genv.step(jax.random.key(1), st, a, p)
            return st, r

        return jax.lax.scan(body, st, actions)[1]

    prims = jnp.asarray(WHOLE_TASK, jnp.int32)
    opts = jnp.asarray([R + 1, 0, R, R + 1], jnp.int32)  # option a; x ends; a + b; option a
    # Alg 5 by hand: step 1, invalid -100, final 20, option 5
    np.testing.assert_allclose(rewards(p, prims), 0.5 * np.array([1, -100, 1, 20]))
    np.testing.assert_allclose(rewards(p, opts), 0.5 * np.array([5, 20, 20, 5]))
    np.testing.assert_allclose(rewards(p.replace(reward_scale=2.0), prims),
                               2.0 * np.array([1, -100, 1, 20]))


@pytest.mark.parametrize("name", ["communicative", "robot_watch"])
def test_out_of_range_actions_under_jit_are_invalid_steps(name):
    genv, p = make_gymnax_env(name, TASK, PREFS)
    n = genv.num_actions
    bad = jnp.asarray([-1, n, n + 5, 2**20], jnp.int32)

    @jax.jit
    def run(p, actions):
        _, st = genv.reset(jax.random.key(0), p)

        def body(st, a):
            _, st2, r, term, trunc, info = genv.step(jax.random.key(1), st, a, p)
            return st2, (r, term, trunc, info["valid"], st2.env_state.s, st2.env_state.h,
                         st2.time, st2.freq.sum())

        return st, jax.lax.scan(body, st, actions)[1]

    st0, (r, term, trunc, valid, s, h, time, freq) = jax.tree.map(np.asarray, run(p, bad))
    np.testing.assert_array_equal(r, np.full(4, p.r_invalid, np.float32))
    assert not valid.any() and not term.any() and not trunc.any()
    np.testing.assert_array_equal(s, 0)  # the task state stays
    np.testing.assert_array_equal(h, int(st0.env_state.h))  # and the human's pending action
    np.testing.assert_array_equal(time, [1, 2, 3, 4])  # each counts as a decision epoch
    np.testing.assert_array_equal(freq, 0.0)  # Alg 4's counts untouched
    if name == "communicative":  # ... which an in-range step would count ("visits")
        assert float(run(p, jnp.asarray([n - 1], jnp.int32))[1][-1][0]) == 1.0
    # the cap still truncates a run of out-of-range actions
    _, (_, _, trunc3, *_) = run(p.replace(max_steps_in_episode=3), bad)
    np.testing.assert_array_equal(np.asarray(trunc3), [False, False, True, False])
    # vmapped: an in-range action beside them steps as usual (x is the start's valid pair
    # with the human's only possible action u)
    _, st = genv.reset(jax.random.key(0), p)
    out = jax.jit(jax.vmap(genv.step, (None, None, 0, None)))(
        jax.random.key(1), st, jnp.asarray([n, -1, 0], jnp.int32), p)
    np.testing.assert_array_equal(np.asarray(out[-1]["valid"]), [False, False, True])
    np.testing.assert_array_equal(np.asarray(out[1].env_state.s), [0, 0, 1])
    np.testing.assert_array_equal(np.asarray(out[2]), [p.r_invalid, p.r_invalid, p.r_step])
    # concrete, outside jit: refused, naming the argument
    with pytest.raises(ValueError, match=r"action must be a scalar in \[0, "):
        genv.step(jax.random.key(1), st, n, p)
