"""Choosing the labelled set (:func:`hrcjax.support.labelled.select_labelled`): the greedy cover
against a brute-force count of contexts, label-free, at least as many contexts as random draws
on a small case, nested picks, random = a permutation prefix, jit/eager and one trace."""

from __future__ import annotations

import chex
import jax
import numpy as np
import pytest

from hrcjax.support import labelled as lab
from hrcjax.support.labelled import select_labelled
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.datasets import make_dataset


def contexts_by_loops(obs, mask):
    """Per trajectory, the set of (observation, previous observation, first) tuples."""
    out = []
    for o, m in zip(obs, mask, strict=True):
        s = set()
        for t in range(len(o)):
            if m[t]:
                prev = tuple(o[t - 1]) if t > 0 else None
                s.add((tuple(o[t]), prev))
        out.append(s)
    return out


@pytest.fixture(scope="module")
def chair_data():
    ds = make_dataset(jax.random.key(0), get_task("chair"), "objects", 30, get_preferences("SB"))
    return np.asarray(ds.obs), np.asarray(ds.mask), ds


def test_greedy_cover_matches_brute_force(chair_data):
    obs, mask, _ = chair_data
    sets = contexts_by_loops(obs, mask)
    idx = [int(i) for i in select_labelled(jax.random.key(1), obs, mask, 5, "cover")]
    assert len(set(idx)) == 5
    covered = set()
    for i in idx:  # each pick adds the most new contexts (ties allowed)
        best = max(len(s - covered) for j, s in enumerate(sets) if j not in idx[: idx.index(i)])
        assert len(sets[i] - covered) == best
        covered |= sets[i]


def test_cover_is_label_free(chair_data):
    obs, mask, ds = chair_data
    other = make_dataset(jax.random.key(0), get_task("chair"), "objects", 30,
                         get_preferences("SB'"))
    np.testing.assert_array_equal(other.obs, ds.obs)  # same trajectories, other labels
    a = select_labelled(jax.random.key(2), ds.obs, ds.mask, 5, "cover")
    b = select_labelled(jax.random.key(2), other.obs, other.mask, 5, "cover")
    np.testing.assert_array_equal(a, b)  # the function never sees labels; same choice


def test_cover_reaches_at_least_as_many_contexts_as_random(chair_data):
    obs, mask, _ = chair_data
    sets = contexts_by_loops(obs, mask)

    def n_contexts(idx):
        return len(set().union(*(sets[int(i)] for i in idx)))

    cover = n_contexts(select_labelled(jax.random.key(3), obs, mask, 3, "cover"))
    draws = [n_contexts(select_labelled(jax.random.key(10 + s), obs, mask, 3, "random"))
             for s in range(20)]
    assert cover >= max(draws)
    assert cover > np.mean(draws)


def test_nested_and_random_is_permutation_prefix(chair_data):
    obs, mask, _ = chair_data
    key = jax.random.key(4)
    five = select_labelled(key, obs, mask, 5, "cover")
    np.testing.assert_array_equal(select_labelled(key, obs, mask, 3, "cover"), five[:3])
    np.testing.assert_array_equal(select_labelled(key, obs, mask, 5, "random"),
                                  jax.random.permutation(key, 30)[:5])


def test_errors_name_arguments(chair_data):
    obs, mask, _ = chair_data
    with pytest.raises(ValueError, match="strategy"):
        select_labelled(jax.random.key(0), obs, mask, 3, "best")
    with pytest.raises(ValueError, match="n must"):
        select_labelled(jax.random.key(0), obs, mask, 31, "cover")


class SelectVariants(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    def test_jit_and_eager_agree(self):
        rng = np.random.default_rng(0)
        obs = (rng.random((12, 5, 3)) < 0.5).astype(np.float32)
        mask = np.ones((12, 5), bool)
        fn = self.variant(lambda k, o, m: lab.select_indices(k, o, m, 3, "cover"))
        np.testing.assert_array_equal(fn(jax.random.key(0), obs, mask),
                                      select_labelled(jax.random.key(0), obs, mask, 3, "cover"))

    def test_one_trace_per_shape(self):
        chex.clear_trace_counter()
        fn = jax.jit(chex.assert_max_traces(lab.select_indices, n=1),
                     static_argnames=("num", "strategy"))
        rng = np.random.default_rng(1)
        for s in range(3):
            obs = (rng.random((12, 5, 3)) < 0.5).astype(np.float32)
            fn(jax.random.key(s), obs, np.ones((12, 5), bool), num=3, strategy="cover")
