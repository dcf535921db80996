"""Preference sets (and tasks) as objects, built-in names or file paths, wherever the library
takes one: the resolver against the built-in constructors and the file readers, and each public
function (``build_env``, ``make_env``, ``make_gymnax_env``, ``make_dataset``,
``score_recordings``) given a name or a path against the same call given the object."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hrcjax.io.recordings import Labels, Recordings
from hrcjax.rl.builder import build_env
from hrcjax.rl.configs import algorithm_config, make_env
from hrcjax.support.fitting import fit_from_recordings, score_recordings
from hrcjax.tasks import get_preferences, get_task, resolve_preferences, resolve_task
from hrcjax.tasks.datasets import make_dataset
from hrcjax.tasks.htm import task_from_dict
from hrcjax.tasks.preference_sets import (
    JointPreferenceSet,
    compile_preferences,
    joint_pair_table,
    labels_to_names,
    preferences_from_dict,
    save_preferences,
)

TASK = task_from_dict({"name": "abc", "root": {"kind": "sequential", "children": [
    {"kind": "parallel", "children": [{"kind": "leaf", "name": "a"},
                                      {"kind": "leaf", "name": "b"}]},
    {"kind": "leaf", "name": "c"}]}})
LABELS = preferences_from_dict({"name": "p", "behaviours": ["x", "y", "z"],
                                "labels": {"a": ["x"], "b": ["y"], "c": ["z"]}})
PAIRS = JointPreferenceSet("pairs", ("x", "y", "no action"), ("u", "no action"),
                           {"a": (("x", "u"),), "b": (("y", "no action"),),
                            "c": (("x", "u"), ("y", "u"))})


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The task and both preference sets as files (JSON and YAML)."""
    from hrcjax.tasks.htm import save_task

    d = tmp_path_factory.mktemp("prefs")
    paths = {"task": d / "abc.yaml", "labels": d / "p.json", "pairs": d / "pairs.yaml"}
    save_task(TASK, paths["task"])
    save_preferences(LABELS, paths["labels"])
    save_preferences(PAIRS, paths["pairs"])
    return paths


def test_resolver_takes_objects_names_and_paths(files):
    assert resolve_preferences(PAIRS) is PAIRS
    assert resolve_preferences("SB") == get_preferences("SB")
    assert resolve_preferences("sb") == get_preferences("SB")  # an alias
    assert resolve_preferences("joint") == get_preferences("joint")
    for kind, want in (("labels", LABELS), ("pairs", PAIRS)):
        assert resolve_preferences(files[kind]) == want  # a Path
        assert resolve_preferences(str(files[kind])) == want  # a str
    assert resolve_task(files["task"]) == TASK and resolve_task("chair") == get_task("chair")
    assert resolve_task(TASK) is TASK


def test_resolver_errors_name_the_argument(tmp_path):
    with pytest.raises(ValueError, match=r"prefs='no_such'.*built-in sets: user1"):
        resolve_preferences("no_such")
    with pytest.raises(ValueError, match=r"preferences='x\.yaml'.*no such file"):
        resolve_preferences("x.yaml", argument="preferences")
    with pytest.raises(TypeError, match=r"prefs must be a PreferenceSet.*got int"):
        resolve_preferences(3)
    with pytest.raises(ValueError, match=r"task='no_such'.*built-in task"):
        resolve_task("no_such")
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "b", "kind": "labels"}')
    with pytest.raises(ValueError, match="bad.json"):  # the file's own error names it
        resolve_preferences(bad)


def _tables_equal(a, b) -> None:
    for x, y in zip(jax.tree.leaves(a.tables), jax.tree.leaves(b.tables), strict=True):
        np.testing.assert_array_equal(x, y)
    assert a.robot_actions == b.robot_actions and a.human_actions == b.human_actions


def test_rl_builders_take_names_and_paths(files):
    want = build_env(TASK, PAIRS, observation="state")
    _tables_equal(build_env(files["task"], files["pairs"], observation="state"), want)
    _tables_equal(build_env(str(files["task"]), str(files["pairs"]), observation="state"),
                  want)
    cfg = algorithm_config("human_watch")
    _tables_equal(make_env(cfg, files["task"], files["pairs"]), make_env(cfg, TASK, PAIRS))
    _tables_equal(make_env(cfg, "chair", "joint"), make_env(cfg))  # names
    single = algorithm_config("single")
    _tables_equal(make_env(single, files["task"], str(files["labels"])),
                  make_env(single, TASK, LABELS))
    with pytest.raises(ValueError, match="prefs="):
        make_env(cfg, TASK, "no_such")


def test_gymnax_adapter_takes_names_and_paths(files):
    gymnax_env = pytest.importorskip("hrcjax.rl.gymnax_env")
    genv, _ = gymnax_env.make_gymnax_env("robot_watch", files["task"], files["pairs"])
    _tables_equal(genv.env, make_env(algorithm_config("robot_watch"), TASK, PAIRS))
    genv, _ = gymnax_env.make_gymnax_env("human_watch", "chair", "joint")
    _tables_equal(genv.env, make_env(algorithm_config("human_watch")))


def test_datasets_and_scoring_take_names_and_paths(files):
    # the calls of tests/support/test_fitting.py (same shapes: its compiled programs)
    key = jax.random.key(0)
    kw = dict(signature_key=jax.random.key(1), num_features=3)
    ds = make_dataset(key, TASK, "signature", 6, LABELS, **kw)
    for task, prefs in ((files["task"], files["labels"]),
                        (str(files["task"]), str(files["labels"]))):
        other = make_dataset(key, task, "signature", 6, prefs, **kw)
        for x, y in zip(jax.tree.leaves(ds), jax.tree.leaves(other), strict=True):
            np.testing.assert_array_equal(x, y)
    with pytest.raises(ValueError, match="preferences="):
        make_dataset(key, TASK, "signature", 6, "no_such", **kw)
    rec = Recordings(obs=np.asarray(ds.obs)[:, 1:], mask=np.asarray(ds.mask)[:, 1:],
                     ids=tuple(str(i) for i in range(6)), feature_names=("f1", "f2", "f3"))
    labels = Labels(labels=np.asarray(ds.labels)[:, 1:], labelled=np.arange(6) < 4,
                    behaviour_names=LABELS.behaviours)
    labels = labels.replace(labels=labels.labels * labels.labelled[:, None, None])
    model = fit_from_recordings(jax.random.key(3), rec, 2, labels=labels, rule="threshold",
                                num_iters=5, task_name="abc").model
    leaves = np.asarray(ds.leaves)
    want = score_recordings(model, rec, labels, leaves=leaves, task=TASK, preferences=LABELS)
    got = score_recordings(model, rec, labels, leaves=leaves, task=files["task"],
                           preferences=files["labels"])
    assert got.errors == want.errors and "tolerant" in got.errors


def test_preference_set_functions_take_names_and_paths(files):
    # the arrays from a path or a name equal those from the object, entry by entry
    chair = get_task("chair")
    want = compile_preferences(get_preferences("SB"), chair)
    for arg in ("SB", "sb"):
        got = compile_preferences(arg, chair)
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    got = compile_preferences(files["labels"], TASK)
    assert np.asarray(got.base).tolist() == [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    assert labels_to_names(str(files["labels"]), [0.0, 1.0, 1.0]) == ["y", "z"]
    pairs, counts = joint_pair_table(files["pairs"], TASK)
    assert counts.tolist() == [1, 1, 2]
    assert pairs[2].tolist() == [[0, 0], [1, 0]]  # ("x", "u"), ("y", "u")
    t_obj, c_obj = joint_pair_table(get_preferences("joint"), chair)
    t_name, c_name = joint_pair_table("joint", chair)
    np.testing.assert_array_equal(t_obj, t_name)
    np.testing.assert_array_equal(c_obj, c_name)
    with pytest.raises(TypeError, match="JointPreferenceSet"):
        joint_pair_table("SB", chair)
    with pytest.raises(TypeError, match="expected a PreferenceSet"):
        compile_preferences("joint", chair)
    with pytest.raises(ValueError, match="neither a built-in preference set"):
        labels_to_names("no such set", [1.0])
