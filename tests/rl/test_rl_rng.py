"""The written-out key stream of the training loop (:mod:`hrcjax.rl.rng`) against ``jax.random``
and :mod:`hrcjax.tasks.htm`: the same start states, test paths, leaf orders and row argmaxes
for the same keys (the fast training loop must give bit-identical results)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax.rl import algorithm_config, build_env, make_env, paths, rng
from hrcjax.rl.policy import argmax_tie
from hrcjax.rl.steps import argmax_tie_rows, row_max
from hrcjax.tasks.htm import (
    Alternative,
    Leaf,
    Parallel,
    Sequential,
    Task,
    num_draws,
    sample_leaves,
)
from hrcjax.tasks.preference_sets import JointPreferenceSet

ALT_TASK = Task("alt", Sequential((
    Leaf("a"),
    Alternative((Leaf("b"), Parallel((Leaf("c"), Sequential((Leaf("d"), Leaf("e"))), Leaf("f")))),
                (0.3, 0.7)),
    Parallel((Leaf("g"), Leaf("h"), Leaf("i"), Leaf("j"))),
)))


@pytest.mark.parametrize("start", ["path", "uniform", "initial"])
def test_raw_start_state_equals_jax_random(start):
    env = make_env(algorithm_config("human_watch", start=start))
    params = env.params()
    keys = jax.random.split(jax.random.key(5), 16)
    es = jnp.arange(300)
    raw = rng.RawRNG(None)
    ref = jax.jit(jax.vmap(lambda k: jax.vmap(
        lambda e: rng.start_state(env, params, k, e, start))(es)))(keys)
    new = jax.jit(jax.vmap(lambda k: jax.vmap(
        lambda e: raw.start_state(env, params, jax.random.key_data(k), e, start))(es)))(keys)
    np.testing.assert_array_equal(np.asarray(ref), np.asarray(new))
    # the batched form the training loop's refill uses (draws first, then the states)
    eks = jax.vmap(lambda k: jax.vmap(lambda e: raw.fold_in(jax.random.key_data(k), e))(es))(
        keys)
    batched = jax.jit(lambda e: raw.start_states(env, params, e, start))(eks)
    assert batched.shape == ref.shape
    np.testing.assert_array_equal(np.asarray(ref), np.asarray(batched))


ALT_PREFS = JointPreferenceSet(  # two-step leaves, and steps the robot or human sits out
    "alt", ("x", "y", "no action"), ("u", "v", "no action"),
    {"a": (("x", "u"),), "b": (("y", "no action"), ("x", "v")), "c": (("no action", "u"),),
     "d": (("x", "no action"),), "e": (("y", "u"), ("no action", "v")), "f": (("x", "v"),),
     "g": (("y", "v"),), "h": (("x", "u"), ("y", "no action")), "i": (("no action", "v"),),
     "j": (("y", "u"),)})


@pytest.mark.parametrize("task,name", [("chair", "human_watch"), ("alternatives", "human_watch"),
                                       ("alternatives", "robot_watch")])
def test_path_automaton_walks_as_trajectory_path(task, name):
    """``paths.path_start`` (the learners' walk by ``path_automaton``) against
    ``trajectory_path`` with ``env.params()``, on sampled trajectories and on arbitrary leaf
    rows (padding and leaves that do not continue the path included), at every position."""
    if task == "chair":
        env = make_env(algorithm_config(name))
    else:
        env = build_env(ALT_TASK, ALT_PREFS, name, observation="state")
    params = env.params()
    A = paths.path_automaton(env)
    assert A.step.shape == (A.state.shape[0], len(env.task.leaf_names) + 1)
    assert A.state.shape[0] <= env.num_states * params.hyp_cur.shape[0]
    nd, T = max(1, num_draws(env.task.root)), env.task.max_length
    sampled = jax.vmap(lambda r: sample_leaves(r, env.task))(
        jax.random.uniform(jax.random.key(2), (400, nd)))
    arbitrary = jax.random.randint(jax.random.key(3), (400, T), -1, len(env.task.leaf_names))
    leaves = jnp.concatenate([sampled, arbitrary]).astype(jnp.int32)
    states, _, live = jax.jit(jax.vmap(lambda lv: paths.trajectory_path(lv, env, params)))(
        leaves)
    states, live = np.asarray(states), np.asarray(live)
    n = live.sum(axis=1)
    assert len(set(n[:400].tolist())) > 1 or task == "chair"  # paths of several lengths
    walk = jax.jit(jax.vmap(lambda lv, u: paths.path_start(lv, u, env)))
    rows = np.arange(len(n))
    for pos in range(env.max_path):  # u at the middle of position pos's interval
        u = np.float32((pos + 0.5) / np.maximum(n, 1))
        want = states[rows, np.minimum(np.floor(u * n).astype(int), n - 1)]
        np.testing.assert_array_equal(want, np.asarray(walk(leaves, jnp.asarray(u))))


def test_raw_step_uniforms_of_a_width_equal_jax_random():
    """``RawRNG.step_uniforms(..., n)``: the first ``n`` of ``jax.random``'s six uniforms."""
    raw = rng.RawRNG(None)
    keys = jax.random.split(jax.random.key(11), 32)
    ts = jnp.arange(32)
    ref = np.asarray(jax.vmap(rng.step_uniforms)(keys, ts))
    for n in (6, 4, 1):
        got = jax.jit(jax.vmap(lambda k, t, n=n: raw.step_uniforms(jax.random.key_data(k), t,
                                                                    n)))(keys, ts)
        assert got.shape == (32, n)
        np.testing.assert_array_equal(np.asarray(got), ref[:, :n])


def test_raw_split_equals_jax_random():
    raw = rng.RawRNG(None)
    for s in range(8):
        k = jax.random.key(s)
        a, b = raw.split2(jax.random.key_data(k))
        ref = jax.random.key_data(jax.random.split(k))
        np.testing.assert_array_equal(np.asarray(ref), np.stack([a, b]))


def _numpy_leaves(draws: np.ndarray, task: Task) -> list[int]:
    """Plain NumPy reference of the HTM sampler's use of one trajectory's draws: each parallel
    or alternative node takes its draws (one per child) before its children, in pre-order; a
    parallel node runs its children in the stable ``argsort`` order of its draws, an
    alternative picks child i with probability p_i."""
    index = {n: i for i, n in enumerate(task.leaf_names)}
    cursor = [0]

    def walk(node) -> list[int]:
        if isinstance(node, Leaf):
            return [index[node.name]]
        n = len(node.children)
        d = None
        if isinstance(node, Parallel | Alternative):
            d = draws[cursor[0]: cursor[0] + n]
            cursor[0] += n
        parts = [walk(c) for c in node.children]
        if isinstance(node, Alternative):
            return parts[int(np.sum(d[0] >= np.cumsum(node.probabilities)[:-1]))]
        if isinstance(node, Parallel):
            parts = [parts[i] for i in np.argsort(d, kind="stable")]
        return [leaf for part in parts for leaf in part]

    seq = walk(task.root)
    return seq + [-1] * (task.max_length - len(seq))


WIDE_TASK = Task("wide", Parallel(tuple(Leaf(f"w{i}") for i in range(20))))  # sorted, not compared
LONG_TASK = Task("long", Sequential((  # its root placed by a scatter (35 x 35 > 1024 entries)
    Parallel((Leaf("a"), Sequential((Leaf("b"), Leaf("c"))), Leaf("d"))),
    *(Leaf(f"s{i}") for i in range(31)),
    Parallel((Leaf("e"), Leaf("f"))),
)))


@pytest.mark.parametrize("task", [ALT_TASK, WIDE_TASK, LONG_TASK, None],
                         ids=["alternatives", "wide", "long", "chair"])
def test_sample_leaves_equals_a_numpy_sampler(task):
    """``htm.sample_leaves`` (comparison order up to 16 children, ``argsort`` above; children
    placed by comparisons, by a scatter in large nodes) against the NumPy reference, ties
    included (stable order)."""
    task = make_env(algorithm_config("human_watch")).task if task is None else task
    nd = max(1, num_draws(task.root))
    u = jax.random.uniform(jax.random.key(1), (300, nd))
    for draws in (u, jnp.floor(u * 3) / 3):  # the second with many ties
        new = np.asarray(jax.jit(jax.vmap(lambda r: sample_leaves(r, task)))(draws))
        ref = np.array([_numpy_leaves(row, task) for row in np.asarray(draws)])
        np.testing.assert_array_equal(ref, new)


@pytest.mark.parametrize("name", ["human_watch", "hmab"])
def test_test_paths_equal_the_sorting_sampler(name):
    env = make_env(algorithm_config(name))
    params = env.params()
    for s in range(5):
        k = jax.random.key(s)
        for a, b in zip(paths.test_paths(k, env, params, 7), rng.test_paths(k, env, params, 7),
                        strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("tie_break", ["random", "first"])
def test_row_argmax_equals_argmax_tie(tie_break):
    v = jnp.floor(jax.random.uniform(jax.random.key(2), (500, 10)) * 4) - 1.0  # many ties
    u = jax.random.uniform(jax.random.key(3), (500,))
    ref = jax.vmap(lambda x, uu: argmax_tie(x, uu, tie_break))(v, u)
    np.testing.assert_array_equal(np.asarray(ref), np.asarray(argmax_tie_rows(v, u, tie_break)))
    np.testing.assert_array_equal(np.asarray(jnp.max(v, axis=-1)), np.asarray(row_max(v)))
