"""HTM counting, enumeration, sampling, enabled leaves and files, against brute force."""

from __future__ import annotations

import itertools
import json
import math
from collections import Counter

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import stats

from hrcjax.tasks import TASK_NAMES, get_task
from hrcjax.tasks.htm import (
    Alternative,
    HTMError,
    Leaf,
    Parallel,
    Sequential,
    Task,
    count_trajectories,
    enabled_leaves,
    enabled_mask,
    enumerate_trajectories,
    load_task,
    sample_trajectories,
    save_task,
    task_from_dict,
)

# ------------------------------------------------------------------ independent brute force


def brute_force(node, names):
    """All leaf-name sequences, by the definition: every interleaving-free order of children."""
    if isinstance(node, Leaf):
        return [(node.name,)]
    child_sets = [brute_force(c, names) for c in node.children]
    if isinstance(node, Alternative):
        return [s for cs, p in zip(child_sets, node.probabilities, strict=True) if p > 0
                for s in cs]
    orders = (itertools.permutations(range(len(child_sets)))
              if isinstance(node, Parallel) else [range(len(child_sets))])
    out = []
    for order in orders:
        for combo in itertools.product(*[child_sets[i] for i in order]):
            out.append(tuple(x for part in combo for x in part))
    return out


def _rename(node, counter):
    if isinstance(node, Leaf):
        counter[0] += 1
        return Leaf(f"l{counter[0]}")
    children = tuple(_rename(c, counter) for c in node.children)
    if isinstance(node, Alternative):
        return Alternative(children)
    return type(node)(children)


_leaf = st.just(Leaf("x"))


def _composite(children):
    kids = st.lists(children, min_size=1, max_size=3).map(tuple)
    return st.one_of(
        kids.map(Sequential), kids.map(Parallel), kids.map(lambda c: Alternative(c))
    )


random_trees = st.recursive(_leaf, _composite, max_leaves=6).map(lambda n: _rename(n, [0]))


# ------------------------------------------------------------------ counting


@pytest.mark.parametrize("name,expected", [
    ("chair_simple", 48), ("chair_simple_reversed", 48),
    ("chair_simple_parallel", 96), ("chair", 96),
])
def test_builtin_counts(name, expected):
    task = get_task(name)
    assert count_trajectories(task) == expected
    assert len(set(enumerate_trajectories(task))) == expected


def test_builtin_leaf_counts():
    assert [get_task(n).num_leaves for n in TASK_NAMES] == [12, 12, 12, 10]


def test_count_is_exact_for_huge_tasks():
    # 30 parallel leaves: 30! trajectories, far beyond float precision.
    task = Task("big", Parallel(tuple(Leaf(f"a{i}") for i in range(30))))
    assert count_trajectories(task) == math.factorial(30)
    nested = Task("nested", Sequential(tuple(
        Parallel(tuple(Leaf(f"b{j}_{i}") for i in range(12))) for j in range(5))))
    assert count_trajectories(nested) == math.factorial(12) ** 5


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_trees)
def test_count_matches_brute_force(root):
    task = Task("t", root)
    ref = brute_force(root, task.leaf_names)
    assert count_trajectories(task) == len(ref) == len(set(ref))
    ours = {tuple(task.leaf_names[i] for i in t) for t in enumerate_trajectories(task)}
    assert ours == set(ref)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_trees, st.integers(0, 2**31 - 1))
def test_samples_are_valid_trajectories(root, seed):
    task = Task("t", root)
    valid = set(brute_force(root, task.leaf_names))
    leaves, mask = sample_trajectories(jax.random.key(seed), task, 64)
    leaves, mask = np.asarray(leaves), np.asarray(mask)
    assert leaves.shape == mask.shape == (64, task.max_length)
    for row, m in zip(leaves, mask, strict=True):
        assert np.all(row[~m] == -1)
        assert m[: m.sum()].all()  # valid entries are a prefix
        assert tuple(task.leaf_names[i] for i in row[m]) in valid


def test_zero_probability_alternative_never_runs():
    task = Task("t", Sequential((Leaf("s"), Alternative((Leaf("a"), Leaf("b")), (1.0, 0.0)))))
    assert count_trajectories(task) == 1
    assert enumerate_trajectories(task) == [(0, 1)]
    assert enabled_leaves(task, ["s"]) == {"a"}
    leaves, _ = sample_trajectories(jax.random.key(0), task, 200)
    assert (np.asarray(leaves)[:, 1] == 1).all()


def test_enumerate_refuses_above_limit():
    with pytest.raises(ValueError, match="more than limit"):
        enumerate_trajectories(get_task("chair"), limit=95)


# ------------------------------------------------------------------ sampling distribution


def test_sampling_uniform_over_chair_trajectories():
    task = get_task("chair")
    all_trajs = enumerate_trajectories(task)
    index = {t: i for i, t in enumerate(all_trajs)}
    n = 48_000
    leaves, mask = sample_trajectories(jax.random.key(1234), task, n)
    assert np.asarray(mask).all()
    counts = Counter(index[tuple(int(x) for x in row)] for row in np.asarray(leaves))
    observed = np.array([counts.get(i, 0) for i in range(96)])
    assert observed.sum() == n and (observed > 0).all()
    _, p = stats.chisquare(observed)
    assert p > 1e-3, f"sampling is not uniform (chi-square p = {p:.2e})"


def test_alternative_probabilities_are_followed():
    task = Task("alt", Alternative((Leaf("a"), Sequential((Leaf("b"), Leaf("c")))), (0.2, 0.8)))
    leaves, mask = sample_trajectories(jax.random.key(7), task, 20_000)
    first = np.asarray(leaves)[:, 0]
    k = int((first == task.leaf_index("a")).sum())
    assert stats.binomtest(k, 20_000, 0.2).pvalue > 1e-3
    lengths = np.asarray(mask).sum(axis=1)
    assert set(np.unique(lengths)) == {1, 2}
    assert np.all((lengths == 1) == (first == task.leaf_index("a")))


def test_sampling_is_deterministic_for_a_seed():
    task = get_task("chair_simple_parallel")
    a = sample_trajectories(jax.random.key(5), task, 10)[0]
    b = sample_trajectories(jax.random.key(5), task, 10)[0]
    c = sample_trajectories(jax.random.key(6), task, 10)[0]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_sampling_jits_and_rejects_bad_n():
    task = get_task("chair")
    f = jax.jit(lambda k: sample_trajectories(k, task, 4)[0])
    assert f(jax.random.key(0)).shape == (4, 10)
    with pytest.raises(ValueError, match="positive integer"):
        sample_trajectories(jax.random.key(0), task, 0)


# ------------------------------------------------------------------ enabled leaves


def _brute_enabled(task):
    """For every reachable completed set: the set of leaves some trajectory runs next."""
    nxt: dict[frozenset, set] = {}
    for traj in brute_force(task.root, task.leaf_names):
        for t in range(len(traj) + 1):
            done = frozenset(traj[:t])
            nxt.setdefault(done, set())
            if t < len(traj):
                nxt[done].add(traj[t])
    return nxt


@pytest.mark.parametrize("name", TASK_NAMES)
def test_enabled_leaves_builtin(name):
    task = get_task(name)
    for done, expected in _brute_enabled(task).items():
        assert enabled_leaves(task, done) == expected, sorted(done)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_trees)
def test_enabled_leaves_random(root):
    task = Task("t", root)
    ref = _brute_enabled(task)
    dones = list(ref)
    masks = np.array([[n in d for n in task.leaf_names] for d in dones])
    got = np.asarray(enabled_mask(task, masks))  # batched call
    for d, row in zip(dones, got, strict=True):
        assert {n for n, m in zip(task.leaf_names, row, strict=True) if m} == ref[d]


def test_enabled_examples_chair():
    task = get_task("chair")
    assert enabled_leaves(task, []) == {
        "gather parts leg 1", "gather parts leg 2", "gather parts leg 3", "gather parts leg 4",
        "gather parts back left", "gather parts back right"}
    # A block under way must finish first: no interleaving.
    assert enabled_leaves(task, ["gather parts back left"]) == {"gather parts back right"}
    with pytest.raises(ValueError, match="shape"):
        enabled_mask(task, np.zeros(3, bool))


# ------------------------------------------------------------------ validation and files


def test_validation_errors():
    with pytest.raises(HTMError, match="empty sequential"):
        Task("t", Sequential(()))
    with pytest.raises(HTMError, match="duplicate leaf name 'a'"):
        Task("t", Parallel((Leaf("a"), Sequential((Leaf("b"), Leaf("a"))))))
    with pytest.raises(HTMError, match=r"outside \[0, 1\]"):
        Task("t", Alternative((Leaf("a"), Leaf("b")), (-0.5, 1.5)))
    with pytest.raises(HTMError, match="summing to 0.9"):
        Task("t", Alternative((Leaf("a"), Leaf("b")), (0.5, 0.4)))
    with pytest.raises(HTMError, match="2 children but 3 probabilities"):
        Task("t", Alternative((Leaf("a"), Leaf("b")), (0.5, 0.25, 0.25)))
    with pytest.raises(HTMError, match="non-finite"):
        Task("t", Alternative((Leaf("a"), Leaf("b")), (float("nan"), 1.0)))
    with pytest.raises(HTMError, match="empty or non-string name"):
        Task("t", Leaf(""))


def test_file_errors(tmp_path):
    with pytest.raises(HTMError, match="unknown node kind 'loop'"):
        task_from_dict({"name": "t", "root": {"kind": "loop", "children": []}})
    with pytest.raises(HTMError, match="has no 'kind'"):
        task_from_dict({"root": {"name": "a"}})
    with pytest.raises(HTMError, match="needs a list 'children'"):
        task_from_dict({"root": {"kind": "parallel"}})
    with pytest.raises(HTMError, match="'root'"):
        task_from_dict({"name": "t"})
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(HTMError, match="not valid JSON"):
        load_task(bad)


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_file_round_trip(tmp_path, suffix):
    task = Task("t", Parallel((
        Sequential((Leaf("a", type="pick"), Leaf("b"))),
        Alternative((Leaf("c"), Leaf("d")), (0.25, 0.75)))), metadata={"note": "x"})
    path = tmp_path / f"task{suffix}"
    save_task(task, path)
    back = load_task(path)
    assert back == task and back.metadata == {"note": "x"}
    assert back.leaf_types == ("pick", "b", "c", "d")
    for name in TASK_NAMES:
        builtin = get_task(name)
        save_task(builtin, path)
        again = load_task(path)
        assert again == builtin and again.metadata == builtin.metadata


def test_file_format_by_hand(tmp_path):
    text = {"name": "mini", "root": {"kind": "seq", "children": [
        {"kind": "leaf", "name": "a"},
        {"kind": "par", "children": [{"kind": "leaf", "name": "b"}, {"kind": "leaf", "name": "c"}]},
    ]}}
    path = tmp_path / "mini.json"
    path.write_text(json.dumps(text))
    task = load_task(path)
    assert task.leaf_names == ("a", "b", "c")
    assert sorted(enumerate_trajectories(task)) == [(0, 1, 2), (0, 2, 1)]
