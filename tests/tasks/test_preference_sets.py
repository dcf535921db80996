"""The built-in preference sets reproduce the thesis's printed tables, label for label."""

from __future__ import annotations

import numpy as np
import pytest

from hrcjax.tasks import PREFERENCE_NAMES, get_preferences, get_task
from hrcjax.tasks.preference_sets import (
    JointPreferenceSet,
    PositionRule,
    PreferenceSet,
    candidate_labels,
    compile_preferences,
    joint_pair_table,
    label_matrix,
    labels_to_names,
    load_preferences,
    preferences_from_dict,
    save_preferences,
)

# Transcribed from the thesis (Tables 4.1, 4.2, 4.3); "-" is the empty set.
TABLE_4_1 = {
    "trajectory 1": [
        ("gather parts leg 3", "bring back brackets, bring dowel, bring screwdriver"),
        ("assemble leg 3", "hold"),
        ("gather parts leg 4", "bring back brackets, bring dowel"),
        ("assemble leg 4", "hold"),
        ("gather parts leg 2", "bring front brackets, bring dowel"),
        ("assemble leg 2", "hold"),
        ("gather parts leg 1", "bring front brackets, bring dowel"),
        ("assemble leg 1", "hold"),
        ("gather parts seat", "bring seat"),
        ("assemble seat", "-"),
        ("gather parts back", "bring back"),
        ("assemble back", "-"),
    ],
    "trajectory 2": [
        ("gather parts leg 2", "bring front brackets, bring dowel, bring screwdriver"),
        ("assemble leg 2", "hold"),
        ("gather parts leg 1", "bring front brackets, bring dowel"),
        ("assemble leg 1", "hold"),
        ("gather parts leg 4", "bring back brackets, bring dowel"),
        ("assemble leg 4", "hold"),
        ("gather parts leg 3", "bring back brackets, bring dowel"),
        ("assemble leg 3", "hold"),
        ("gather parts back", "bring back"),
        ("assemble back", "-"),
        ("gather parts seat", "bring seat"),
        ("assemble seat", "-"),
    ],
}

TABLE_4_2 = {
    "trajectory 1": [
        ("gather parts leg 3", "bring dowel"),
        ("assemble leg 3", "hold"),
        ("gather parts leg 4", "bring back brackets, bring dowel"),
        ("assemble leg 4", "bring back brackets, hold"),
        ("gather parts leg 2", "bring screwdriver"),
        ("assemble leg 2", "hold"),
        ("gather parts leg 1", "bring front brackets, bring dowel"),
        ("assemble leg 1", "hold"),
        ("gather parts seat", "bring seat"),
        ("assemble seat", "-"),
        ("gather parts back", "bring back"),
        ("assemble back", "-"),
    ],
    "trajectory 2": [
        ("gather parts leg 2", "-"),
        ("assemble leg 2", "hold"),
        ("gather parts leg 1", "bring front brackets, bring dowel"),
        ("assemble leg 1", "hold"),
        ("gather parts leg 4", "bring back brackets, bring dowel, bring screwdriver"),
        ("assemble leg 4", "hold"),
        ("gather parts leg 3", "bring dowel"),
        ("assemble leg 3", "hold"),
        ("gather parts back", "bring back"),
        ("assemble back", "-"),
        ("gather parts seat", "bring seat"),
        ("assemble seat", "-"),
    ],
}

TABLE_4_3 = {
    "SB": [
        ("gather parts leg 3", "bring back bracket, bring dowel"),
        ("gather parts leg 4", "bring back bracket, bring dowel"),
        ("gather parts leg 2", "bring front bracket, bring dowel, bring screwdriver"),
        ("gather parts leg 1", "bring front bracket, bring dowel"),
        ("gather parts seat", "bring seat"),
        ("assemble seat", "hold"),
        ("gather parts back right", "bring top bracket, bring dowel"),
        ("gather parts back left", "bring top bracket, bring dowel"),
        ("gather parts back top", "bring back, bring long dowel"),
        ("assemble back", "hold"),
    ],
    "SB'": [
        ("gather parts leg 3", "bring back bracket, bring dowel, bring screwdriver"),
        ("gather parts leg 4", "bring back bracket, bring dowel"),
        ("gather parts leg 2", "bring front bracket, bring dowel"),
        ("gather parts leg 1", "bring front bracket, bring dowel, hold"),
        ("gather parts seat", "bring seat"),
        ("assemble seat", "-"),
        ("gather parts back right", "bring top bracket, bring dowel"),
        ("gather parts back left", "bring top bracket, bring dowel"),
        ("gather parts back top", "bring back, bring long dowel, hold"),
        ("assemble back", "-"),
    ],
}


def _labels_of(task_name, pref_name, rows):
    task = get_task(task_name)
    prefs = get_preferences(pref_name)
    leaves = np.array([[task.leaf_index(leaf) for leaf, _ in rows]])
    mask = np.ones_like(leaves, bool)
    lab = np.asarray(label_matrix(compile_preferences(prefs, task), leaves, mask))[0]
    return prefs, lab


def _expected_set(text):
    return set() if text == "-" else {s.strip() for s in text.split(",")}


@pytest.mark.parametrize("task_name,pref_name,table", [
    ("chair_simple", "user1", TABLE_4_1),
    ("chair_simple", "user2", TABLE_4_2),
])
def test_tables_4_1_and_4_2(task_name, pref_name, table):
    for rows in table.values():
        prefs, lab = _labels_of(task_name, pref_name, rows)
        assert not lab[0].any(), "row 0 is before the task: no label"
        for t, (leaf, text) in enumerate(rows, start=1):
            assert set(labels_to_names(prefs, lab[t])) == _expected_set(text), (t, leaf)


@pytest.mark.parametrize("pref_name", ["SB", "SB'"])
def test_table_4_3(pref_name):
    rows = TABLE_4_3[pref_name]
    prefs, lab = _labels_of("chair", pref_name, rows)
    for t, (leaf, text) in enumerate(rows, start=1):
        names = set(labels_to_names(prefs, lab[t]))
        expected = _expected_set(text) or {"no action"}  # an empty set is "no action" alone
        assert names == expected, (t, leaf, names)


def test_table_5_2_pairs():
    task = get_task("chair")
    prefs = get_preferences("joint")
    table, counts = joint_pair_table(prefs, task)
    r, h = prefs.robot_actions, prefs.human_actions

    def pairs(leaf):
        i = task.leaf_index(leaf)
        return [(r[a], h[b]) for a, b in table[i, : counts[i]]]

    assert pairs("gather parts leg 3") == [
        ("bring dowel", "no action"), ("no action", "bring screwdriver"),
        ("bring back bracket", "no action")]
    assert pairs("gather parts back right") == [("bring dowel", "bring top bracket")]
    assert pairs("gather parts back left") == [("bring top bracket", "bring dowel")]
    assert pairs("assemble back") == [("no action", "no action")]
    assert counts.tolist() == [1, 1, 3, 2, 1, 1, 1, 1, 1, 1]
    assert (table[0, 1:] == -1).all()
    assert len(r) == 10 and len(h) == 9 and "hold" in r and "hold" not in h


def test_candidate_labels_follow_the_prefix():
    task = get_task("chair")
    prefs = get_preferences("SB")
    rows = TABLE_4_3["SB"]
    leaves = np.array([[task.leaf_index(leaf) for leaf, _ in rows]])
    cand = np.asarray(candidate_labels(compile_preferences(prefs, task), leaves,
                                       np.ones_like(leaves, bool)))[0]
    leg1 = task.leaf_index("gather parts leg 1")
    back_left = task.leaf_index("gather parts back left")
    # At step 0 any leg would be the first: no screwdriver; after two legs any leg is the 3rd.
    assert set(labels_to_names(prefs, cand[0, leg1])) == {"bring front bracket", "bring dowel"}
    assert "bring screwdriver" in labels_to_names(prefs, cand[2, leg1])
    assert set(labels_to_names(prefs, cand[2, back_left])) == {"bring top bracket", "bring dowel"}


def test_preference_validation():
    task = get_task("chair")
    with pytest.raises(ValueError, match="unknown behaviour 'fly'"):
        PreferenceSet("p", ("hold",), {"assemble seat": ("fly",)})
    with pytest.raises(ValueError, match="rank must be an integer >= 1"):
        PositionRule(("hold",), ("a",), ("a",), rank=0)
    with pytest.raises(ValueError, match="exceeds the group size"):
        PositionRule(("hold",), ("a",), ("a",), rank=2)
    with pytest.raises(ValueError, match="does not have"):
        compile_preferences(PreferenceSet("p", ("hold",), {"assemble leg 9": ("hold",)}), task)
    with pytest.raises(ValueError, match="unknown robot action"):
        JointPreferenceSet("j", ("a", "no action"), ("no action",), {"x": (("b", "no action"),)})
    with pytest.raises(ValueError, match="list of names"):
        preferences_from_dict({"behaviours": ["a"], "labels": {"x": "a"}})
    with pytest.raises(ValueError, match="unknown preference kind"):
        preferences_from_dict({"kind": "magic"})
    with pytest.raises(KeyError, match="unknown preference set"):
        get_preferences("user3")


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_preference_files_round_trip(tmp_path, suffix):
    for name in PREFERENCE_NAMES:
        prefs = get_preferences(name)
        path = tmp_path / f"p{suffix}"
        save_preferences(prefs, path)
        assert load_preferences(path) == prefs


def test_deeply_nested_preference_file_is_a_value_error_naming_the_file(tmp_path):
    p = tmp_path / "deep.json"
    p.write_text('{"name": "x", "behaviours": ' + "[" * 5000 + "]" * 5000 + ', "labels": {}}')
    with pytest.raises(ValueError, match=r"deep\.json: line 1: nested more than 64 levels deep"):
        load_preferences(p)
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x", ')
    with pytest.raises(ValueError, match=r"bad\.json: line 1: not valid JSON"):
        load_preferences(bad)


def test_save_preferences_round_trip_leaves_no_temporary(tmp_path):
    for name in ("u.json", "u.yaml"):
        save_preferences(get_preferences("user1"), tmp_path / name)
        assert load_preferences(tmp_path / name) == get_preferences("user1")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["u.json", "u.yaml"]
