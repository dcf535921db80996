"""Sweep config files: parsing, validation errors, paths, digests, shipped configs.

References are independent of :mod:`hrcjax.experiments.sweeps`: the shipped Chapter 4
configs are compared with :data:`hrcjax.experiments.ch4.EXPERIMENTS` under
:func:`hrcjax.experiments.ch4.apply_profile`, the learners with
:func:`hrcjax.rl.algorithm_config`, names and paths with values written out here. No JAX
computation is compiled: validating only loads tasks and preference sets.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml

from hrcjax.experiments import sweeps as sc
from hrcjax.experiments.sweeps import SweepConfigError, load_sweep, parse_sweep
from hrcjax.tasks import TASK_NAMES, Task, get_preferences, get_task, save_preferences, save_task

SRC = "cfgs/my sweep.yaml"  # a source as a user might give it; it need not exist for parse_sweep
DELETE = object()


def supportive(**top: Any) -> dict[str, Any]:
    doc = {"kind": "supportive", "name": "t", "task": "chair_simple", "observation": "signature",
           "num_train": 20, "states": [2, 4], "label_counts": [3, 5],
           "evaluations": [{"name": "a", "preferences": "user1"},
                           {"name": "b", "preferences": "user2"}]}
    doc.update(top)
    return doc


def learning(**top: Any) -> dict[str, Any]:
    doc = {"kind": "learning", "name": "l",
           "algorithms": ["human_watch", {"name": "hmab", "alpha": 0.5}],
           "budgets": [1, 5], "seeds": 4}
    doc.update(top)
    return doc


def edit(doc: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """A copy of ``doc`` with the value at ``path`` (``"a.b"``, ``"evaluations.1.rule"``) set to
    ``value`` (:data:`DELETE`: removed)."""
    out = copy.deepcopy(doc)
    *parents, last = path.split(".")
    node: Any = out
    for p in parents:
        node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
    if isinstance(node, list):
        node[int(last)] = value
    elif value is DELETE:
        del node[last]
    else:
        node[last] = value
    return out


def refused(doc: Any, key: str, *words: str, base_dir: Path | None = None) -> SweepConfigError:
    """Asserts that ``doc`` is refused naming ``key`` and the file, with ``words`` in the
    message."""
    with pytest.raises(SweepConfigError) as info:
        parse_sweep(doc, SRC, base_dir)
    e = info.value
    assert (e.file, e.key) == (SRC, key), str(e)
    assert str(e).startswith(f"{SRC}: {key}: "), str(e)
    for w in words:
        assert w in str(e), (w, str(e))
    return e


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


# ------------------------------------------------------------------ the accepted format


def test_minimal_supportive_sweep_has_the_documented_defaults():
    s = parse_sweep(supportive(), SRC)
    assert isinstance(s, sc.SupportiveSweep) and s.kind == "supportive"
    assert (s.source, s.name, s.seed, s.task, s.observation, s.objects) == (
        SRC, "t", 0, "chair_simple", "signature", "cumulative")
    assert (s.num_features, s.num_train, s.states, s.runs, s.runs_per_unit) == (
        5, 20, (2, 4), 10, None)
    assert (s.em_iters, s.em_tol, s.em_restarts, s.em_init, s.em_pseudocounts) == (
        50, None, 1, "random", (0.0, 0.0, 0.0))
    a, b = s.evaluations  # Chapter 4 configs, the grid as their states by default
    assert (a.name, a.preferences, a.test_task, a.label_counts, a.states) == (
        "a", "user1", "chair_simple", (3, 5), (2, 4))
    assert (a.rule, a.mode, a.baseline, a.dt, a.first_row, a.pseudocount, a.labelled,
            a.cover_upto, a.cover_history, a.num_test, a.title) == (
        "single", "strict", False, 1, 1, 0.0, "random", 5, 1, 1, "a: user1, noisy signatures")
    assert b.preferences == "user2"


def test_name_defaults_to_the_file_stem(tmp_path):
    doc = supportive()
    del doc["name"]
    path = write(tmp_path / "my-sweep.v2.yaml", yaml.safe_dump(doc))
    assert load_sweep(path).name == "my-sweep.v2"


def test_ch4_configs_carry_every_field():
    doc = supportive(rule="threshold", mode="tolerant", runs=3, num_features=7,
                     em={"iters": 9, "tol": 0.01, "tol_scale": "total", "restarts": 2,
                         "init": "data",
                         "pseudocounts": {"initial": 1, "transition": 0.5, "emission": 2}})
    doc["evaluations"][1].update(states=[4], test_task="chair_simple_reversed", dt=2,
                                 first_row=0, pseudocount=0.25, labelled="cover", cover_upto=3,
                                 cover_history=2, num_test=4, baseline=True, title="B")
    cfg_a, cfg_b = parse_sweep(doc, SRC).ch4_configs()
    expected_b = dict(
        name="b", title="B", train_task="chair_simple", test_task="chair_simple_reversed",
        observation="signature", preferences="user2", num_train=20, label_counts=(3, 5),
        states=(4,), runs=3, num_test=4, rule="threshold", mode="tolerant", em_iters=9,
        restarts=2, dt=2, num_features=7, pseudocount=0.25, baseline=True, init="data",
        labelled="cover", cover_upto=3, cover_history=2, first_row=0, objects="cumulative",
        em_tol=0.01, em_tol_scale="total", em_pseudocounts=(1.0, 0.5, 2.0))
    assert dataclasses.asdict(cfg_b) == expected_b
    assert cfg_a.states == (2, 4) and cfg_a.first_row == 1 and cfg_a.test_task == "chair_simple"
    assert cfg_a.title  # a default title when none is given
    assert cfg_a.title != cfg_b.title


def test_evaluation_entries_override_top_level_defaults():
    doc = supportive(rule="threshold", num_test=3)
    doc["evaluations"][1]["rule"] = "single"
    a, b = parse_sweep(doc, SRC).evaluations
    assert (a.rule, b.rule, a.num_test, b.num_test) == ("threshold", "single", 3, 3)


def test_aliases_resolve_to_built_in_names():
    doc = supportive(task="task0")
    doc["evaluations"] = [{"name": "x", "preferences": "user 2", "test_task": "task1"}]
    s = parse_sweep(doc, SRC)
    (e,) = s.evaluations
    assert (s.task, e.preferences, e.test_task) == ("chair_simple", "user2",
                                                    "chair_simple_reversed")


def test_shorthand_gives_one_evaluation_per_pair():
    doc = supportive(name="s", preferences=["user1", "user2"],
                     test_task=["chair_simple", "chair_simple_reversed"], rule="threshold")
    del doc["evaluations"]
    evs = parse_sweep(doc, SRC).evaluations
    assert [(e.name, e.preferences, e.test_task) for e in evs] == [
        ("s_user1_chair_simple", "user1", "chair_simple"),
        ("s_user1_chair_simple_reversed", "user1", "chair_simple_reversed"),
        ("s_user2_chair_simple", "user2", "chair_simple"),
        ("s_user2_chair_simple_reversed", "user2", "chair_simple_reversed"),
    ]
    assert {e.rule for e in evs} == {"threshold"}


def test_shorthand_single_pair_is_named_after_the_sweep():
    doc = supportive(name="solo", preferences="user2")
    del doc["evaluations"]
    (e,) = parse_sweep(doc, SRC).evaluations
    assert (e.name, e.preferences, e.test_task) == ("solo", "user2", "chair_simple")


def test_shorthand_names_use_file_stems_made_file_safe(tmp_path):
    save_preferences(get_preferences("user1"), tmp_path / "my prefs.json")
    doc = supportive(name="s", preferences=["my prefs.json", "user2"])
    del doc["evaluations"]
    names = [e.name for e in parse_sweep(doc, SRC, tmp_path).evaluations]
    assert names == ["s_my_prefs_chair_simple", "s_user2_chair_simple"]


def test_learning_sweep_defaults_and_algorithms():
    s = parse_sweep(learning(), SRC)
    assert isinstance(s, sc.LearningSweep) and s.kind == "learning"
    assert (s.task, s.preferences, s.observation, s.budgets, s.seeds, s.n_test, s.protocol,
            s.seeds_per_unit, s.seed) == ("chair", None, None, (1, 5), 4, 5, "checkpoint",
                                          None, 0)
    hw, hmab = s.algorithms
    assert (hw.label, hw.name, hw.profile, hw.overrides) == ("human_watch", "human_watch",
                                                             "thesis", ())
    assert (hmab.label, hmab.overrides) == ("hmab", (("alpha", 0.5),))


def test_algorithm_overrides_are_sorted_typed_and_reach_the_algo_config():
    from hrcjax.rl import algorithm_config

    doc = learning(profile="previous", algorithms=[
        {"name": "hmab", "label": "h2", "gamma": 0.5, "alpha": 1, "order_preference": None},
        {"name": "single", "profile": "thesis"}])
    hmab, single = parse_sweep(doc, SRC).algorithms
    assert hmab.overrides == (("alpha", 1.0), ("gamma", 0.5), ("order_preference", None))
    assert isinstance(hmab.overrides[0][1], float)  # an int is accepted for a float field
    assert (hmab.label, hmab.profile, single.profile) == ("h2", "previous", "thesis")
    assert hmab.algo_config() == algorithm_config("hmab", profile="previous", alpha=1.0,
                                                  gamma=0.5, order_preference=None)
    assert single.algo_config() == algorithm_config("single", profile="thesis")


def test_json_and_yaml_give_equal_sweeps(tmp_path):
    text = """\
# comments are fine
kind: supportive
name: t
task: chair_simple
observation: signature
num_train: 20
states: [2, 4]
label_counts: [3, 5]
em: {tol: 1e-3}            # YAML 1.1 would read 1e-3 as a string
evaluations:
  - {name: a, preferences: user1}
  - name: b
    preferences: user2
"""
    y = load_sweep(write(tmp_path / "c.yaml", text))
    doc = supportive(em={"tol": 0.001})
    j = load_sweep(write(tmp_path / "c.json", json.dumps(doc)))
    assert y.em_tol == 0.001
    assert dataclasses.replace(y, source="") == dataclasses.replace(j, source="")
    assert sc.sweep_digest(y) == sc.sweep_digest(j)


def test_to_document_is_json_and_parses_back(tmp_path):
    save_task(get_task("chair_simple"), tmp_path / "t.json")
    doc = supportive(task="t.json", runs_per_unit=5)
    doc["evaluations"][0]["states"] = [4]
    sweeps = [parse_sweep(doc, SRC, tmp_path), parse_sweep(learning(), SRC),
              load_sweep(sc.shipped("ch4_sec42"))]
    for s in sweeps:
        doc_out = sc.to_document(s)
        assert json.loads(json.dumps(doc_out)) == doc_out
        assert parse_sweep(doc_out, s.source) == s
    assert sc.to_document(sweeps[0])["task"] == str(tmp_path / "t.json")


# ------------------------------------------------------------------ files and paths


def test_relative_paths_resolve_against_the_config_folder(tmp_path, monkeypatch):
    sub = tmp_path / "sub"
    (sub / "tasks").mkdir(parents=True)
    save_task(get_task("chair_simple"), sub / "tasks" / "t.json")
    save_task(get_task("chair_simple_reversed"), sub / "rev.yaml")
    save_preferences(get_preferences("user1"), sub / "p.yaml")
    write(sub / "cfg.yaml", yaml.safe_dump({
        "kind": "supportive", "task": "tasks/t.json", "observation": "signature",
        "num_train": 10, "states": [2], "label_counts": [1],
        "evaluations": [{"name": "e", "preferences": "p.yaml", "test_task": "rev.yaml"}]}))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    s = load_sweep(os.path.join("..", "sub", "cfg.yaml"))
    assert s.source == os.path.join("..", "sub", "cfg.yaml")
    (e,) = s.evaluations
    for got, want in ((s.task, sub / "tasks" / "t.json"), (e.preferences, sub / "p.yaml"),
                      (e.test_task, sub / "rev.yaml")):
        assert os.path.isabs(got) and Path(got).resolve() == want.resolve()
    cfg = s.ch4_configs()[0]
    assert get_task(cfg.train_task).leaf_names == get_task("chair_simple").leaf_names
    assert get_task(cfg.test_task).leaf_names == get_task("chair_simple_reversed").leaf_names


def test_parse_sweep_without_base_dir_resolves_against_the_current_folder(tmp_path,
                                                                          monkeypatch):
    save_task(get_task("chair_simple"), tmp_path / "t.json")
    monkeypatch.chdir(tmp_path)
    s = parse_sweep(supportive(task="t.json"), SRC)
    assert Path(s.task).resolve() == (tmp_path / "t.json").resolve()


def test_learning_preference_files_resolve_too(tmp_path):
    save_preferences(get_preferences("joint"), tmp_path / "j.json")
    doc = learning(algorithms=[{"name": "human_watch", "preferences": "j.json"}])
    s = parse_sweep(doc, SRC, tmp_path)
    ((field, value),) = s.algorithms[0].overrides
    assert field == "preferences" and Path(value).resolve() == (tmp_path / "j.json").resolve()
    s2 = parse_sweep(learning(preferences="j.json"), SRC, tmp_path)
    assert Path(s2.preferences).resolve() == (tmp_path / "j.json").resolve()


# ------------------------------------------------------------------ refused documents

S, L = supportive(), learning()

CASES = [
    # unknown keys, at every level (the message lists the allowed keys)
    ("top", edit(S, "runz", 3), "runz", ["unknown key", "runs", "label_counts"]),
    ("em", edit(S, "em.iterz", 3), "em.iterz", ["unknown key", "iters", "restarts"]),
    ("pseudocounts", edit(S, "em.pseudocounts.initl", 1), "em.pseudocounts.initl",
     ["initial", "emission"]),
    ("evaluation", edit(S, "evaluations.1", {"name": "b", "preferences": "user2",
                                             "colour": "red"}),
     "evaluations[1].colour", ["unknown key", "title"]),
    ("learning top", edit(L, "budget", [1]), "budget", ["budgets", "seeds_per_unit"]),
    ("algorithm", edit(L, "algorithms.1", {"name": "hmab", "alpah": 0.5}),
     "algorithms[1].alpah", ["unknown key", "alpha", "gamma"]),
    ("supportive key in learning", edit(L, "num_train", 3), "num_train", ["unknown key"]),
    # wrong types
    ("runs string", edit(S, "runs", "ten"), "runs", ["expected an integer", "'ten'"]),
    ("runs bool", edit(S, "runs", True), "runs", ["expected an integer", "boolean"]),
    ("num_features float", edit(S, "num_features", 5.0), "num_features", ["integer"]),
    ("label_counts float", edit(S, "label_counts", 3.5), "label_counts", ["integers"]),
    ("label_counts item", edit(S, "evaluations.1", {"name": "b", "preferences": "user2",
                                                    "label_counts": [5, "x"]}),
     "evaluations[1].label_counts[1]", ["expected an integer"]),
    ("states item bool", edit(S, "states", [2, True]), "states[1]", ["integer"]),
    ("baseline string", edit(S, "baseline", "yes"), "baseline", ["true or false"]),
    ("em tol string", edit(S, "em.tol", "small"), "em.tol", ["number"]),
    ("em not a mapping", edit(S, "em", [1]), "em", ["mapping"]),
    ("evaluations not a list", edit(S, "evaluations", "a"), "evaluations", ["list"]),
    ("evaluation not a mapping", edit(S, "evaluations.0", "user1"), "evaluations[0]",
     ["mapping"]),
    ("name not file-safe", edit(S, "name", "my sweep"), "name", ["file-safe"]),
    ("evaluation name", edit(S, "evaluations.0", {"name": "a/b", "preferences": "user1"}),
     "evaluations[0].name", ["file-safe"]),
    ("task not a string", edit(S, "task", 3), "task", ["string"]),
    ("override float", edit(L, "algorithms.1", {"name": "hmab", "alpha": "high"}),
     "algorithms[1].alpha", ["number", "'high'"]),
    ("override bool", edit(L, "algorithms.1", {"name": "hmab", "options": 1}),
     "algorithms[1].options", ["true or false"]),
    ("override optional str", edit(L, "algorithms.1", {"name": "hmab", "order_preference": 3}),
     "algorithms[1].order_preference", ["string or null"]),
    ("override int", edit(L, "algorithms.1", {"name": "communicative", "num_comm": 1.5}),
     "algorithms[1].num_comm", ["integer"]),
    ("seeds string", edit(L, "seeds", "x"), "seeds", ["integer"]),
    ("budgets float", edit(L, "budgets", [1, 5.5]), "budgets[1]", ["integer"]),
    ("algorithms not a list", edit(L, "algorithms", "hmab"), "algorithms", ["list"]),
    ("document", ["kind", "supportive"], "<document>", ["mapping"]),
    ("empty document", None, "<document>", ["empty"]),
    # missing required keys
    ("kind", edit(S, "kind", DELETE), "kind", ["missing", "supportive", "learning"]),
    ("num_train", edit(S, "num_train", DELETE), "num_train", ["missing"]),
    ("task", edit(S, "task", DELETE), "task", ["missing"]),
    ("observation", edit(S, "observation", DELETE), "observation", ["missing"]),
    ("states", edit(S, "states", DELETE), "states", ["missing"]),
    ("evaluations", edit(S, "evaluations", DELETE), "evaluations", ["missing", "preferences"]),
    ("label_counts", edit(S, "label_counts", DELETE), "evaluations[0].label_counts",
     ["missing"]),
    ("evaluation preferences", edit(S, "evaluations.0", {"name": "a"}),
     "evaluations[0].preferences", ["missing"]),
    ("budgets", edit(L, "budgets", DELETE), "budgets", ["missing"]),
    ("algorithms", edit(L, "algorithms", DELETE), "algorithms", ["missing"]),
    ("algorithm name", edit(L, "algorithms.1", {"alpha": 0.5}), "algorithms[1].name",
     ["missing"]),
    # unknown built-in names (the message lists them)
    ("kind value", edit(S, "kind", "planning"), "kind", ["'supportive'", "'learning'"]),
    ("task name", edit(S, "task", "chiar"), "task",
     ["unknown task 'chiar'", "chair_simple_reversed", "chair"]),
    ("preference name", edit(S, "evaluations.1", {"name": "b", "preferences": "user3"}),
     "evaluations[1].preferences", ["unknown preference set 'user3'", "user1", "SB'"]),
    ("test task name", edit(S, "evaluations.1", {"name": "b", "preferences": "user1",
                                                 "test_task": "stool"}),
     "evaluations[1].test_task", ["unknown task", "chair_simple_parallel"]),
    ("learning preferences", edit(L, "preferences", "nobody"), "preferences",
     ["unknown preference set", "joint"]),
    ("algorithm", edit(L, "algorithms.0", "qlearning"), "algorithms[0].name",
     ["'qlearning'", "'human_watch'", "'hmab'"]),
    ("profile", edit(L, "profile", "modern"), "profile", ["'thesis'", "'previous'"]),
    ("algorithm profile", edit(L, "algorithms.1", {"name": "hmab", "profile": "modern"}),
     "algorithms[1].profile", ["'thesis'"]),
    ("protocol", edit(L, "protocol", "x"), "protocol", ["'checkpoint'", "'independent'"]),
    # impossible values
    ("label count > num_train", edit(S, "label_counts", [3, 21]), "label_counts",
     ["1..num_train (20)"]),
    ("evaluation label count", edit(S, "evaluations.1", {"name": "b", "preferences": "user2",
                                                         "label_counts": [25]}),
     "evaluations[1].label_counts", ["1..num_train"]),
    ("label count 0", edit(S, "label_counts", [0, 3]), "label_counts[0]", [">= 1"]),
    ("label counts repeat", edit(S, "label_counts", [3, 3]), "label_counts", ["repeat"]),
    ("label counts empty", edit(S, "label_counts", []), "label_counts", ["empty"]),
    ("states 0", edit(S, "states", [0, 2]), "states[0]", [">= 1"]),
    ("states repeat", edit(S, "states", [2, 4, 2]), "states", ["repeat", "[2]"]),
    ("states not in grid", edit(S, "evaluations.1", {"name": "b", "preferences": "user2",
                                                     "states": [4, 8]}),
     "evaluations[1].states", ["subset", "[8]"]),
    ("runs 0", edit(S, "runs", 0), "runs", [">= 1"]),
    ("num_test 0", edit(S, "evaluations.0", {"name": "a", "preferences": "user1",
                                             "num_test": 0}),
     "evaluations[0].num_test", [">= 1"]),
    ("dt 0", edit(S, "dt", 0), "dt", [">= 1"]),
    ("em iters 0", edit(S, "em.iters", 0), "em.iters", [">= 1"]),
    ("em restarts 0", edit(S, "em.restarts", 0), "em.restarts", [">= 1"]),
    ("num_features 0", edit(S, "num_features", 0), "num_features", [">= 1"]),
    ("num_train 0", edit(S, "num_train", 0), "num_train", [">= 1"]),
    ("runs_per_unit > runs", edit(S, "runs_per_unit", 11), "runs_per_unit", ["<= 10"]),
    ("runs_per_unit 0", edit(S, "runs_per_unit", 0), "runs_per_unit", [">= 1"]),
    ("em tol 0", edit(S, "em.tol", 0), "em.tol", ["> 0"]),
    ("em tol negative", edit(S, "em.tol", -1e-3), "em.tol", ["> 0"]),
    ("em tol nan", edit(S, "em.tol", float("nan")), "em.tol", ["finite"]),
    ("pseudocount negative", edit(S, "em.pseudocounts.transition", -1),
     "em.pseudocounts.transition", [">= 0"]),
    ("preference pseudocount", edit(S, "pseudocount", -0.5), "pseudocount", [">= 0"]),
    ("rule", edit(S, "rule", "both"), "rule", ["'single'", "'threshold'"]),
    ("mode", edit(S, "mode", "lax"), "mode", ["'strict'", "'tolerant'"]),
    ("observation", edit(S, "observation", "pixels"), "observation", ["'signature'"]),
    ("objects", edit(S, "objects", "boxes"), "objects", ["'cumulative'", "'block'"]),
    ("em init", edit(S, "em.init", "zeros"), "em.init", ["'random'", "'data'"]),
    ("labelled", edit(S, "labelled", "all"), "labelled", ["'random'", "'cover'"]),
    ("first_row", edit(S, "first_row", 2), "first_row", ["0", "1"]),
    ("cover_upto", edit(S, "cover_upto", 0), "cover_upto", [">= 1"]),
    ("cover_history", edit(S, "cover_history", 0), "cover_history", [">= 1"]),
    ("seed negative", edit(S, "seed", -1), "seed", [">= 0"]),
    ("seed too large", edit(S, "seed", 2**32), "seed", ["<= 4294967295"]),
    ("objects without object model", edit(S, "observation", "objects"), "task",
     ["object model"]),
    ("joint preferences in a supportive sweep", edit(S, "evaluations.1",
                                                     {"name": "b", "preferences": "joint"}),
     "evaluations[1].preferences", ["joint"]),
    ("preferences of another task", edit(S, "evaluations.1", {"name": "b", "preferences": "SB"}),
     "evaluations[1].preferences", ["names leaves", "'chair_simple'"]),
    ("preferences vs test task", edit(edit(S, "task", "chair"), "evaluations",
                                      [{"name": "x", "preferences": "SB",
                                        "test_task": "chair_simple"}]),
     "evaluations[0].preferences", ["'chair_simple' does not have"]),
    ("duplicate evaluation names", edit(S, "evaluations.1", {"name": "a",
                                                             "preferences": "user2"}),
     "evaluations[1].name", ["'a'", "twice"]),
    ("duplicate shorthand names", edit(edit(S, "evaluations", DELETE), "preferences",
                                       ["user1", "user 1"]),
     "preferences", ["twice"]),
    ("evaluations and shorthand", edit(S, "test_task", "chair_simple"), "test_task",
     ["not both"]),
    ("duplicate labels", edit(L, "algorithms", ["human_watch", {"name": "human_watch",
                                                                "alpha": 0.1}]),
     "algorithms[1].label", ["'human_watch'", "twice"]),
    ("budgets not increasing", edit(L, "budgets", [5, 5]), "budgets", ["strictly increasing"]),
    ("budgets decreasing", edit(L, "budgets", [5, 1]), "budgets", ["strictly increasing"]),
    ("budget 0", edit(L, "budgets", [0, 1]), "budgets[0]", [">= 1"]),
    ("override impossible", edit(L, "algorithms.1", {"name": "hmab", "alpha": 2}),
     "algorithms[1].alpha", ["[0, 1]"]),
    ("override choice", edit(L, "algorithms.1", {"name": "hmab", "tie_break": "last"}),
     "algorithms[1].tie_break", ["'random'"]),
    ("override scheme", edit(L, "algorithms.1", {"name": "hmab", "scheme": "solo"}),
     "algorithms[1].scheme", ["human_watch", "communicative"]),
    ("override num_comm", edit(L, "algorithms.1", {"name": "hmab", "num_comm": 1}),
     "algorithms[1].num_comm", ["communicative"]),
    ("override preferences name", edit(L, "algorithms.1", {"name": "hmab",
                                                           "preferences": "nobody"}),
     "algorithms[1].preferences", ["unknown preference set"]),
    ("seeds 0", edit(L, "seeds", 0), "seeds", [">= 1"]),
    ("n_test 0", edit(L, "n_test", 0), "n_test", [">= 1"]),
    ("seeds_per_unit > seeds", edit(L, "seeds_per_unit", 5), "seeds_per_unit", ["<= 4"]),
    ("seeds_per_unit 0", edit(L, "seeds_per_unit", 0), "seeds_per_unit", [">= 1"]),
    ("learning observation", edit(L, "observation", "pixels"), "observation",
     ["'objects+last'", "'state'"]),
    ("learning objects without model", edit(edit(L, "task", "chair_simple"), "observation",
                                            "objects"),
     "observation", ["object model"]),
    ("learning default preferences on another task", edit(L, "task", "chair_simple"), "task",
     ["'joint'", "'human_watch'", "'chair_simple' does not have"]),
    ("learning preferences with a reference rule",
     edit(edit(edit(L, "task", "chair_simple"), "preferences", "user2"), "algorithms",
          ["single"]),
     "preferences", ["reference leaf"]),
]


@pytest.mark.parametrize("doc, key, words", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_refused_naming_key_and_file(doc, key, words):
    refused(doc, key, *words)


def test_a_missing_file_is_named_with_its_key(tmp_path):
    refused(supportive(task="nosuch.json"), "task", str(tmp_path / "nosuch.json"),
            base_dir=tmp_path)
    doc = edit(S, "evaluations.1", {"name": "b", "preferences": "gone/p.yaml"})
    refused(doc, "evaluations[1].preferences", str(tmp_path / "gone" / "p.yaml"),
            base_dir=tmp_path)
    (tmp_path / "dir.json").mkdir()
    refused(supportive(task="dir.json"), "task", "not a file", base_dir=tmp_path)


def test_a_bad_task_or_preference_file_is_named_with_the_loaders_message(tmp_path):
    write(tmp_path / "bad.json", json.dumps({"name": "x"}))
    doc = edit(S, "evaluations.0", {"name": "a", "preferences": "user1",
                                    "test_task": "bad.json"})
    refused(doc, "evaluations[0].test_task", "not a valid task file", "'root'",
            base_dir=tmp_path)
    write(tmp_path / "p.yaml", "kind: labels\nname: p\n")
    doc = edit(S, "evaluations.0", {"name": "a", "preferences": "p.yaml"})
    refused(doc, "evaluations[0].preferences", "not a valid preference file", "no 'labels'",
            base_dir=tmp_path)
    write(tmp_path / "t.yaml", "name: [unclosed\n")
    refused(learning(task="t.yaml"), "task", "not valid YAML", base_dir=tmp_path)


def test_objects_need_an_object_model_in_every_test_task(tmp_path):
    chair = get_task("chair")
    save_task(Task("chair_without_objects", chair.root), tmp_path / "plain.json")
    doc = supportive(task="chair", observation="objects", evaluations=[
        {"name": "a", "preferences": "SB"},
        {"name": "b", "preferences": "SB", "test_task": "plain.json"}])
    refused(doc, "evaluations[1].test_task", "object model", base_dir=tmp_path)
    s = parse_sweep(edit(doc, "evaluations", doc["evaluations"][:1]), SRC, tmp_path)
    assert s.observation == "objects" and s.evaluations[0].test_task == "chair"


def test_block_objects_need_leaves_workspace(tmp_path):
    chair = get_task("chair")
    objects = {k: v for k, v in chair.metadata["objects"].items() if k != "leaves_workspace"}
    save_task(Task("chair_no_ws", chair.root, metadata={"objects": objects}),
              tmp_path / "c.json")
    doc = supportive(task="c.json", observation="objects", objects="block",
                     evaluations=[{"name": "a", "preferences": "SB"}])
    refused(doc, "task", "leaves_workspace", base_dir=tmp_path)
    assert parse_sweep(edit(doc, "objects", "cumulative"), SRC, tmp_path).objects == "cumulative"


def test_ch4_config_validate_errors_are_named(monkeypatch):
    from hrcjax.experiments.ch4 import Ch4Config

    def boom(self):
        raise ValueError(f"{self.name}: refused by Ch4Config.validate")

    monkeypatch.setattr(Ch4Config, "validate", boom)
    refused(supportive(), "evaluations[0]", "a: refused by Ch4Config.validate")


# ------------------------------------------------------------------ reading files


def test_load_sweep_names_the_file_as_given(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(tmp_path / "d" / "c.yml", yaml.safe_dump(supportive(runs="ten")))
    with pytest.raises(SweepConfigError, match=r"^d/c\.yml: runs: expected an integer"):
        load_sweep("d/c.yml")
    with pytest.raises(SweepConfigError, match=r"^d/missing\.yaml: <document>: no such file"):
        load_sweep("d/missing.yaml")
    write(tmp_path / "c.txt", "kind: supportive\n")
    with pytest.raises(SweepConfigError, match=r"^c\.txt: <document>: .*\.json, \.yaml"):
        load_sweep("c.txt")
    write(tmp_path / "empty.yaml", "# nothing\n")
    with pytest.raises(SweepConfigError, match=r"^empty\.yaml: <document>: .*empty"):
        load_sweep("empty.yaml")


@pytest.mark.parametrize("text, line", [
    ("kind: supportive\nruns: a: b\n", 2),  # mapping values are not allowed here
    ("kind: supportive\nname: x\n\truns: 3\n", 3),  # a tab cannot start a token
    ("kind: supportive\nstates: [2, 4\nruns: 3\n", 3),  # unclosed flow sequence
])
def test_yaml_syntax_errors_name_file_and_line(tmp_path, text, line):
    path = write(tmp_path / "bad.yaml", text)
    with pytest.raises(SweepConfigError) as info:
        load_sweep(path)
    assert info.value.file == str(path)
    assert info.value.key == f"line {line}"
    assert str(info.value).startswith(f"{path}: line {line}: not valid YAML")


def test_yaml_duplicate_keys_are_refused(tmp_path):
    path = write(tmp_path / "dup.yaml", "kind: supportive\nruns: 3\nem:\n  iters: 4\nruns: 4\n")
    with pytest.raises(SweepConfigError, match=r"line 5: .*duplicate key 'runs'"):
        load_sweep(path)


def test_json_errors_name_file_and_line(tmp_path):
    path = write(tmp_path / "bad.json", '{\n  "kind": "supportive",\n  "runs": ,\n}\n')
    with pytest.raises(SweepConfigError) as info:
        load_sweep(path)
    assert (info.value.file, info.value.key) == (str(path), "line 3")
    path = write(tmp_path / "dup.json", '{"kind": "supportive", "runs": 3, "runs": 4}')
    with pytest.raises(SweepConfigError, match=r"dup\.json: <document>: key .runs. is given twice"):
        load_sweep(path)


# ------------------------------------------------------------------ digests


def test_digest_is_sha256_hex():
    assert re.fullmatch(r"[0-9a-f]{64}", sc.sweep_digest(parse_sweep(supportive(), SRC)))


def test_digest_changes_with_a_value():
    base = sc.sweep_digest(parse_sweep(supportive(), SRC))
    assert sc.sweep_digest(parse_sweep(supportive(runs=11), SRC)) != base
    assert sc.sweep_digest(parse_sweep(supportive(seed=1), SRC)) != base
    other = edit(S, "evaluations.1", {"name": "b", "preferences": "user2", "dt": 2})
    assert sc.sweep_digest(parse_sweep(other, SRC)) != base
    # the same values spelled differently (an alias, defaults written out) are the same sweep
    same = supportive(task="task0", runs=10, em={"iters": 50})
    assert sc.sweep_digest(parse_sweep(same, SRC)) == base
    lbase = sc.sweep_digest(parse_sweep(learning(), SRC))
    changed = edit(L, "algorithms.1", {"name": "hmab", "alpha": 0.25})
    assert sc.sweep_digest(parse_sweep(changed, SRC)) != lbase


def test_digest_changes_with_a_referenced_files_bytes(tmp_path):
    task_path = tmp_path / "t.json"
    save_task(get_task("chair_simple"), task_path)
    cfg = write(tmp_path / "c.yaml", yaml.safe_dump(supportive(task="t.json")))
    before = sc.sweep_digest(load_sweep(cfg))
    save_task(Task("renamed", get_task("chair_simple").root), task_path)
    assert sc.sweep_digest(load_sweep(cfg)) != before
    prefs_path = tmp_path / "p.json"
    save_preferences(get_preferences("user1"), prefs_path)
    cfg = write(tmp_path / "c.yaml", yaml.safe_dump(edit(S, "evaluations.0", {
        "name": "a", "preferences": "p.json"})))
    before = sc.sweep_digest(load_sweep(cfg))
    prefs_path.write_text(prefs_path.read_text() + "\n")  # same content, other bytes
    assert sc.sweep_digest(load_sweep(cfg)) != before


def test_digest_does_not_depend_on_where_the_config_lies(tmp_path):
    text = yaml.safe_dump(supportive())
    a = load_sweep(write(tmp_path / "a" / "one.yaml", text))
    b = load_sweep(write(tmp_path / "b" / "deeper" / "two.yaml", text))
    assert a.source != b.source and sc.sweep_digest(a) == sc.sweep_digest(b)
    # a config moved together with the task file it names
    (tmp_path / "c").mkdir()
    save_task(get_task("chair_simple"), tmp_path / "c" / "t.json")
    write(tmp_path / "c" / "cfg.yaml", yaml.safe_dump(supportive(task="t.json")))
    shutil.copytree(tmp_path / "c", tmp_path / "moved")
    c, moved = load_sweep(tmp_path / "c" / "cfg.yaml"), load_sweep(tmp_path / "moved" / "cfg.yaml")
    assert c.task != moved.task and sc.sweep_digest(c) == sc.sweep_digest(moved)


# ------------------------------------------------------------------ examples and shipped configs


@pytest.mark.parametrize("kind", ["supportive", "learning"])
def test_examples_parse_and_use_built_in_tasks(kind, tmp_path):
    text = sc.example(kind)
    assert text.count("#") >= 10  # commented
    s = parse_sweep(yaml.safe_load(text), "<example>")
    assert s.kind == kind and s.source == "<example>"
    tasks = [s.task] + ([e.test_task for e in s.evaluations] if kind == "supportive" else [])
    assert set(tasks) <= set(TASK_NAMES)
    # the printed text works as a config file as it stands
    assert load_sweep(write(tmp_path / "ex.yaml", text)) == dataclasses.replace(
        s, source=str(tmp_path / "ex.yaml"))


def test_unknown_example_kind():
    with pytest.raises(ValueError, match="supportive"):
        sc.example("planning")


def test_shipped_configs():
    assert set(sc.SHIPPED) == {*sc.CH4_CONFIGS, "ch5_learning"}
    folder = Path(sc.__file__).parent.parent / "configs"
    for name, path in sc.SHIPPED.items():
        assert path == folder / f"{name}.yaml" and sc.shipped(name) == path
    assert sc.shipped("ch4_sec41.yaml") == folder / "ch4_sec41.yaml"
    with pytest.raises(KeyError, match="ch4_sec41.*ch5_learning"):
        sc.shipped("ch4_sec43")


def test_shipped_ch4_configs_reproduce_the_thesis_experiments():
    from hrcjax.experiments.ch4 import EXPERIMENTS, apply_profile

    got: dict[str, Any] = {}
    for name in sc.CH4_CONFIGS:
        for cfg in load_sweep(sc.shipped(name)).ch4_configs():
            assert cfg.name not in got, cfg.name
            got[cfg.name] = cfg
    assert set(got) == set(EXPERIMENTS)
    for name, reference in EXPERIMENTS.items():
        want = dataclasses.asdict(apply_profile(reference, "thesis"))
        assert dataclasses.asdict(got[name]) == want, name
    # Sec 4.1's four evaluations (and Sec 4.2's two) share one task model
    assert [e.name for e in load_sweep(sc.shipped("ch4_sec41")).evaluations] == [
        "fig4_5", "fig4_6", "fig4_8_transfer", "fig4_9_transfer"]
    assert [e.name for e in load_sweep(sc.shipped("ch4_sec42")).evaluations] == [
        "fig4_12", "fig4_13_sbprime"]


def test_shipped_ch5_config_is_the_thesis_learners():
    from hrcjax.experiments.ch5 import ALGOS, FULL_BUDGETS
    from hrcjax.rl import algorithm_config

    s = load_sweep(sc.shipped("ch5_learning"))
    assert isinstance(s, sc.LearningSweep)
    assert tuple(a.name for a in s.algorithms) == ALGOS
    assert [a.label for a in s.algorithms] == list(ALGOS)
    for a in s.algorithms:
        assert a.algo_config() == algorithm_config(a.name, profile="thesis")
    assert (s.task, s.preferences, s.observation, s.budgets, s.seeds, s.n_test, s.protocol) == (
        "chair", None, None, FULL_BUDGETS, 100, 5, "checkpoint")
