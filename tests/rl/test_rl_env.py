"""The Ch 5 environment's tables against an independent step-by-step HTM simulation."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hrcjax.rl.builder import build_env
from hrcjax.rl.env import step
from hrcjax.rl.options import chair_options
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.htm import (
    Leaf,
    Parallel,
    Sequential,
    Task,
    enabled_leaves,
    enumerate_trajectories,
    next_leaf_probabilities,
)
from hrcjax.tasks.preference_sets import JointPreferenceSet, joint_pair_table


@pytest.fixture(scope="module")
def chair_env():
    return build_env(get_task("chair"), get_preferences("joint"), "human_watch",
                     options=chair_options())


def _sim_successors(task, table, counts, hyps, r, h):
    """Direct HTM simulation: the leaf-level hypotheses after joint pair (r, h)."""
    out = set()
    for done, cur, k in hyps:
        if cur < 0:
            cands = [task.leaf_index(n) for n in enabled_leaves(task, sorted(done))]
            for leaf in cands:
                if tuple(table[leaf, 0]) == (r, h):
                    out.add((done | {leaf}, -1, 0) if counts[leaf] == 1 else (done, leaf, 1))
        else:
            if tuple(table[cur, k]) == (r, h):
                out.add((done | {cur}, -1, 0) if k + 1 == counts[cur] else (done, cur, k + 1))
    return frozenset(out)


def test_tables_match_direct_simulation_on_random_action_sequences(chair_env):
    env = chair_env
    task = env.task
    table, counts = joint_pair_table(get_preferences("joint"), task)
    T = env.tables
    rng = np.random.default_rng(0)
    inv = {a: i for i, a in enumerate(get_task("chair").metadata["objects"]["inventory"])}
    robj = [inv.get(a[6:], -1) for a in env.robot_actions]
    hobj = [inv.get(a[6:], -1) for a in env.human_actions]
    n_checked = 0
    for _ in range(40):
        s = 0
        hyps = frozenset({(frozenset(), -1, 0)})
        brought = np.zeros(len(inv), int)
        for _ in range(60):
            assert frozenset(env.states[s]) == hyps
            # the cumulative object features are the counts of what was brought so far
            caps = list(task.metadata["objects"]["inventory"].values())
            cum = [int(brought[o] > k) for o, c in enumerate(caps) for k in range(c)]
            assert list(env.obs_features[T.obs[s]][: len(cum)]) == cum
            if all(d == frozenset(range(task.num_leaves)) for d, _, _ in hyps):
                assert T.terminal[s]
                break
            assert not T.terminal[s]
            if rng.random() < 0.6:  # a valid pair of some hypothesis, to get deep
                opts = [tuple(table[c if c >= 0 else lf, k])
                        for d, c, k in hyps
                        for lf in ([c] if c >= 0 else
                                   [task.leaf_index(n) for n in enabled_leaves(task, sorted(d))])]
                r, h = opts[rng.integers(len(opts))]
            else:
                r, h = int(rng.integers(env.R)), int(rng.integers(env.H))
            nxt = _sim_successors(task, table, counts, hyps, r, h)
            assert bool(T.valid[s, r, h]) == bool(nxt), (env.describe_state(s), r, h)
            n_checked += 1
            if nxt:
                s = int(T.trans_next[s, r, h, 0])
                hyps = nxt
                for o in (robj[r], hobj[h]):
                    if o >= 0:
                        brought[o] += 1
            else:
                assert int(T.trans_next[s, r, h, 0]) == s  # invalid: state unchanged
    assert n_checked > 500


def test_next_leaf_probabilities_match_trajectory_counts():
    task = get_task("chair")
    trajs = enumerate_trajectories(task)
    for prefix_len in (0, 1, 3, 6):
        prefixes = {t[:prefix_len] for t in trajs}
        for pre in list(prefixes)[:5]:
            match = [t for t in trajs if t[:prefix_len] == pre]
            emp = {}
            for t in match:
                emp[task.leaf_names[t[prefix_len]]] = emp.get(task.leaf_names[t[prefix_len]],
                                                              0) + 1 / len(match)
            got = next_leaf_probabilities(task, list(pre))
            assert set(got) == set(emp)
            for k in emp:
                assert abs(got[k] - emp[k]) < 1e-9


def test_human_watch_human_completes_any_valid_robot_action(chair_env):
    env = chair_env
    p = env.params()
    T = env.tables
    from hrcjax.rl.env import EnvState

    rng = np.random.default_rng(1)
    for i in range(60):
        s = int(rng.integers(env.num_states))
        r = int(rng.integers(env.R))
        st = EnvState(s=np.int32(s), h=np.int32(-1), reply=np.int32(-1), t=np.int32(0))
        _, st2, _, info = step(jax.random.key(i), env, st, np.int32(r), p)
        assert bool(info.valid) == bool(T.robot_valid[s, r])
        if not T.robot_valid[s, r]:
            assert int(st2.s) == s
        else:
            assert T.valid[s, r, int(info.h)]


def test_options_of_tables_5_4_5_5_cover_their_leaves(chair_env):
    env = chair_env
    T = env.tables
    R = {n: i for i, n in enumerate(env.robot_options)}
    Hh = {n: i for i, n in enumerate(env.human_options)}
    # at the start: leg 3 (type 1 + human type 1) and leg 4 (type 2 + do nothing) run
    assert T.opt_valid[0, R["gather parts leg back type 1"], Hh["gather parts leg back type 1"]]
    assert T.opt_valid[0, R["gather parts leg back type 2"], Hh["do nothing"]]
    assert not T.opt_valid[0, R["assemble seat"]].any()
    assert not T.opt_valid[0, R["gather parts leg back type 1"], Hh["do nothing"]]
    assert T.opt_len[R["gather parts leg back type 1"], Hh["gather parts leg back type 1"]] == 3


def test_tiny_sequential_task_has_a_chain_of_states():
    task = Task("tiny", Sequential((Leaf("a"), Leaf("b"), Leaf("c"))))
    prefs = JointPreferenceSet("tiny", ("x", "y", "no action"), ("u", "no action"),
                               {"a": (("x", "u"),), "b": (("y", "no action"), ("x", "u")),
                                "c": (("no action", "no action"),)})
    env = build_env(task, prefs, "robot_watch", observation="state")
    assert env.num_states == 5 and env.max_path == 4
    assert int(env.tables.valid.sum()) == 4


def test_bad_arguments_raise():
    task, prefs = get_task("chair"), get_preferences("joint")
    with pytest.raises(ValueError, match="scheme"):
        build_env(task, prefs, "telepathy")
    with pytest.raises(ValueError, match="num_comm"):
        build_env(task, prefs, "communicative")
    with pytest.raises(ValueError, match="observation"):
        build_env(task, prefs, observation="pixels")
    with pytest.raises(ValueError, match="order_preference"):
        build_env(task, prefs, order_preference="seat_last")
    t2 = Task("t2", Parallel((Leaf("a"), Leaf("b"))))
    with pytest.raises(ValueError, match="object model"):
        build_env(t2, JointPreferenceSet("p", ("no action",), ("no action",), {}))
