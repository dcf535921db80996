"""Observation generators and the dataset builder, against their definitions."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.datasets import make_dataset
from hrcjax.tasks.htm import Alternative, Leaf, Parallel, Sequential, Task
from hrcjax.tasks.observations import (
    ObjectModel,
    compile_objects,
    draw_signatures,
    object_feature_names,
    object_model,
    object_observations,
    signature_observations,
)
from hrcjax.tasks.preference_sets import PreferenceSet

# Written out independently: what each leaf of the Fig 4.11 chair brings.
BRINGS = {
    "gather parts leg 1": {"dowel": 1, "front bracket": 1},
    "gather parts leg 2": {"dowel": 1, "front bracket": 1},
    "gather parts leg 3": {"dowel": 1, "back bracket": 1},
    "gather parts leg 4": {"dowel": 1, "back bracket": 1},
    "gather parts seat": {"seat": 1},
    "assemble seat": {},
    "gather parts back left": {"dowel": 1, "top bracket": 1},
    "gather parts back right": {"dowel": 1, "top bracket": 1},
    "gather parts back top": {"long dowel": 1, "back": 1},
    "assemble back": {},
}
HOLD = {"assemble seat", "assemble back"}


def _expected_rows(names):
    counts = dict.fromkeys(
        ["dowel", "front bracket", "back bracket", "top bracket", "long dowel", "seat", "back",
         "screwdriver"], 0)
    rows = [np.zeros(19)]
    for leaf in names:
        for obj, c in BRINGS[leaf].items():
            counts[obj] += c
        f = [counts["dowel"] > k for k in range(6)]
        for obj in ("front bracket", "back bracket", "top bracket"):
            f += [counts[obj] > 0, counts[obj] > 1]
        f += [counts[o] > 0 for o in ("long dowel", "seat", "back", "screwdriver")]
        f += [leaf in HOLD, "back bracket" in BRINGS[leaf], "front bracket" in BRINGS[leaf]]
        rows.append(np.array(f, float))
    return np.stack(rows)


def test_object_observations_match_spec():
    task = get_task("chair")
    ds = make_dataset(jax.random.key(0), task, "objects", 64, get_preferences("SB"))
    obs = np.asarray(ds.obs)
    assert obs.shape == (64, 11, 19) and set(np.unique(obs)) <= {0.0, 1.0}
    assert not obs[:, 0].any(), "row 0 must be all zero"
    for n in range(64):
        names = [task.leaf_names[i] for i in np.asarray(ds.leaves[n])]
        np.testing.assert_array_equal(obs[n], _expected_rows(names))
    cumulative = obs[:, :, :16]
    assert (np.diff(cumulative, axis=1) >= 0).all(), "presence features are cumulative"
    # All parts are in the workspace at the end (the screwdriver is only brought as support).
    assert (obs[:, -1, :15] == 1).all() and (obs[:, -1, 15] == 0).all()
    names = object_feature_names(object_model(task))
    assert len(names) == 19 and names[0] == "dowel >0" and names[-1] == "front bracket brought now"


def test_object_observations_are_noise_free():
    task = get_task("chair")
    prefs = get_preferences("SB")
    a = make_dataset(jax.random.key(3), task, "objects", 8, prefs)
    arrays = compile_objects(object_model(task), task)
    again = object_observations(arrays, a.leaves, a.mask[:, 1:])
    np.testing.assert_array_equal(a.obs, again)


def test_signature_frequencies():
    task = get_task("chair_simple")
    key = jax.random.key(11)
    sig = np.asarray(draw_signatures(key, task.leaf_types, 5))
    assert sig.shape == (12, 5) and (sig >= 0).all() and (sig <= 1).all()
    n = 4000
    ds = make_dataset(jax.random.key(2), task, "signature", n, get_preferences("user1"),
                      signature_key=key)
    np.testing.assert_array_equal(ds.signatures, sig)
    obs, leaves = np.asarray(ds.obs), np.asarray(ds.leaves)
    assert not obs[:, 0].any()
    assert set(np.unique(obs)) <= {0.0, 1.0}
    for leaf in range(12):
        at = obs[:, 1:][leaves == leaf]  # every visit of the leaf: one per trajectory
        assert at.shape == (n, 5)
        freq = at.mean(axis=0)
        tol = 4.5 * np.sqrt(sig[leaf] * (1 - sig[leaf]) / n) + 1e-3
        assert (np.abs(freq - sig[leaf]) <= tol).all(), (leaf, freq, sig[leaf])


def test_signatures_are_shared_across_tasks_by_leaf_type():
    key = jax.random.key(4)
    t0, t1 = get_task("chair_simple"), get_task("chair_simple_reversed")
    s0 = np.asarray(draw_signatures(key, t0.leaf_types))
    s1 = np.asarray(draw_signatures(key, t1.leaf_types))
    for i, name in enumerate(t0.leaf_names):
        np.testing.assert_array_equal(s0[i], s1[t1.leaf_index(name)])
    assert len({tuple(r) for r in s0}) == 12  # distinct leaves, distinct signatures


def test_signature_padding_is_zero():
    sig = np.full((2, 3), 1.0, np.float32)
    leaves = np.array([[0, 1, -1]])
    mask = np.array([[True, True, False]])
    obs = np.asarray(signature_observations(jax.random.key(0), sig, leaves, mask))
    np.testing.assert_array_equal(obs[0], [[0, 0, 0], [1, 1, 1], [1, 1, 1], [0, 0, 0]])


def test_dataset_shapes_labels_and_determinism():
    task = get_task("chair")
    prefs = get_preferences("SB")
    a = make_dataset(jax.random.key(9), task, "objects", 5, prefs)
    b = make_dataset(jax.random.key(9), task, "objects", 5, prefs)
    assert a.labels.shape == (5, 11, 10) and a.leaves.shape == (5, 10) and a.mask.shape == (5, 11)
    assert bool(a.mask.all())
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.asarray(a.labels[:, 0]).any()
    # Every step of SB has at least one behaviour, and the 3rd leg gathered has the screwdriver.
    labels = np.asarray(a.labels[:, 1:])
    assert (labels.sum(-1) >= 1).all()
    legs = [task.leaf_index(f"gather parts leg {k}") for k in range(1, 5)]
    screwdriver = prefs.behaviours.index("bring screwdriver")
    for n in range(5):
        leg_steps = [t for t, leaf in enumerate(np.asarray(a.leaves[n])) if leaf in legs]
        assert [labels[n, t, screwdriver] for t in leg_steps] == [0, 0, 1, 0]


def test_dataset_with_alternatives_pads_and_masks():
    task = Task("alt", Sequential((Leaf("a"), Alternative((Leaf("b"), Parallel((
        Leaf("c"), Leaf("d"))))))))
    prefs = PreferenceSet("p", ("x", "y"), {"a": ("x",), "c": ("y",), "d": ("x", "y")})
    ds = make_dataset(jax.random.key(0), task, "signature", 200, prefs, num_features=3)
    assert ds.obs.shape == (200, 4, 3)
    mask = np.asarray(ds.mask)
    lengths = mask.sum(1)
    assert set(np.unique(lengths)) == {3, 4}
    assert not np.asarray(ds.obs)[~mask].any() and not np.asarray(ds.labels)[~mask].any()


def test_bad_input():
    task = get_task("chair_simple")
    prefs = get_preferences("user1")
    with pytest.raises(ValueError, match="observation must be"):
        make_dataset(jax.random.key(0), task, "pixels", 3, prefs)
    with pytest.raises(ValueError, match="no object model"):
        make_dataset(jax.random.key(0), task, "objects", 3, prefs)
    with pytest.raises(ValueError, match="positive integer"):
        make_dataset(jax.random.key(0), task, "signature", 0, prefs)
    with pytest.raises(ValueError, match="does not have"):
        make_dataset(jax.random.key(0), get_task("chair"), "objects", 3, prefs)
    with pytest.raises(ValueError, match="unknown object"):
        ObjectModel(inventory={"dowel": 1}, needs={"a": {"nail": 1}})
    with pytest.raises(ValueError, match="at least once"):
        ObjectModel(inventory={"dowel": 0}, needs={})
