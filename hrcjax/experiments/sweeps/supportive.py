"""The ``supportive`` kind of sweep config (thesis Ch 4, Secs 4.1-4.2): its keys, checks and
defaults (those of :class:`~hrcjax.experiments.ch4.config.Ch4Config`, field by field)."""

from __future__ import annotations

import dataclasses
import os
import re
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hrcjax.experiments.ch4.config import Ch4Config
from hrcjax.experiments.configuration import InvalidField
from hrcjax.experiments.sweeps.checks import check_objects, check_prefs_on_task
from hrcjax.experiments.sweeps.reader import Reader, join_key, show_value
from hrcjax.experiments.sweeps.schema import SupportiveSweep
from hrcjax.tasks.preference_sets import PreferenceSet

__all__ = ["EVAL_DEFAULTS", "PSEUDOCOUNT_KEYS", "label_of", "parse_supportive"]

_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Ch4Config)}

#: The per-evaluation keys that may also be given at top level (the default of every
#: evaluation); each is the :class:`Ch4Config` field of that name, defaulting to its default.
EVAL_DEFAULTS = ("label_counts", "rule", "mode", "baseline", "dt", "first_row", "pseudocount",
                  "labelled", "cover_upto", "cover_history", "num_test")
#: The key of each task-model field of :class:`Ch4Config` in the file (the rest are an
#: evaluation's own keys, or their top-level defaults).
_MODEL_KEYS = {"train_task": "task", "observation": "observation", "objects": "objects",
               "num_features": "num_features", "num_train": "num_train", "runs": "runs",
               "em_iters": "em.iters", "em_tol": "em.tol", "em_tol_scale": "em.tol_scale",
               "restarts": "em.restarts",
               "init": "em.init", "em_pseudocounts": "em.pseudocounts"}
_EVAL_KEYS = ("name", "title", "preferences", "test_task", "states", *EVAL_DEFAULTS)
_SUPPORTIVE_KEYS = ("kind", "name", "seed", "task", "observation", "objects", "num_features",
                    "num_train", "states", "runs", "runs_per_unit", "em", "evaluations",
                    "preferences", "test_task", *EVAL_DEFAULTS)
_EM_KEYS = ("iters", "tol", "tol_scale", "restarts", "init", "pseudocounts")
PSEUDOCOUNT_KEYS = ("initial", "transition", "emission")


def _eval_field(r: Reader, k: str, v: Any, key: str) -> Any:
    """One per-evaluation value (the checks that need no other value)."""
    if k == "label_counts":
        return r.int_list(v, key, 1)
    if k == "rule":
        return r.choice(v, key, ("single", "threshold"))
    if k == "mode":
        return r.choice(v, key, ("strict", "tolerant"))
    if k == "labelled":
        return r.choice(v, key, ("random", "cover"))
    if k == "baseline":
        return r.boolean(v, key)
    if k == "first_row":
        r.integer(v, key)
        return r.choice(v, key, (0, 1))
    if k == "pseudocount":
        return r.number(v, key, lo=0.0)
    if k in ("dt", "cover_upto", "cover_history", "num_test"):
        return r.integer(v, key, 1)
    raise AssertionError(k)  # pragma: no cover


def parse_supportive(r: Reader, doc: Mapping[str, Any], name: str, seed: int) -> SupportiveSweep:
    """The :class:`SupportiveSweep` of a ``kind: supportive`` document (``name`` and ``seed``
    already read); every value checked, files loaded, each evaluation's
    :meth:`Ch4Config.validate` passed."""
    r.keys(doc, _SUPPORTIVE_KEYS, "")
    task, task_obj = r.task(r.require(doc, "task", ""), "task")
    observation = r.choice(r.require(doc, "observation", ""), "observation",
                           ("signature", "objects"))
    objects = r.choice(doc.get("objects", _DEFAULTS["objects"]), "objects",
                       ("cumulative", "block"))
    num_features = r.integer(doc.get("num_features", _DEFAULTS["num_features"]), "num_features",
                             1)
    num_train = r.integer(r.require(doc, "num_train", ""), "num_train", 1)
    states = r.int_list(r.require(doc, "states", ""), "states", 1)
    runs = r.integer(doc.get("runs", _DEFAULTS["runs"]), "runs", 1)
    runs_per_unit = r.optional_integer(doc.get("runs_per_unit"), "runs_per_unit", 1, runs)
    em = r.mapping(doc.get("em", {}), "em")
    r.keys(em, _EM_KEYS, "em")
    em_iters = r.integer(em.get("iters", _DEFAULTS["em_iters"]), "em.iters", 1)
    tol = em.get("tol", _DEFAULTS["em_tol"])
    em_tol = None if tol is None else r.number(tol, "em.tol", positive=True)
    em_tol_scale = r.choice(em.get("tol_scale", _DEFAULTS["em_tol_scale"]), "em.tol_scale",
                            ("step", "total"))
    em_restarts = r.integer(em.get("restarts", _DEFAULTS["restarts"]), "em.restarts", 1)
    em_init = r.choice(em.get("init", _DEFAULTS["init"]), "em.init",
                       ("random", "data", "hmmlearn"))
    pc = r.mapping(em.get("pseudocounts", {}), "em.pseudocounts")
    r.keys(pc, PSEUDOCOUNT_KEYS, "em.pseudocounts")
    pseudocounts = tuple(r.number(pc.get(k, 0.0), f"em.pseudocounts.{k}", lo=0.0)
                         for k in PSEUDOCOUNT_KEYS)
    task_features = (check_objects(r, "task", task_obj, objects)
                     if observation == "objects" else None)

    # Per-evaluation defaults at top level: value and the key it came from.
    defaults = {k: (_eval_field(r, k, doc[k], k), k) for k in EVAL_DEFAULTS if k in doc}
    entries = _evaluation_entries(r, doc, name)
    evaluations = []
    for entry, where, auto_name in entries:
        fields = dict(defaults)
        for k in EVAL_DEFAULTS:
            if k in entry:
                fields[k] = (_eval_field(r, k, entry[k], join_key(where, k)), join_key(where, k))
        if "label_counts" not in fields:
            r.fail(join_key(where, "label_counts"), "missing required key (give it in the "
                   "evaluation or at top level as the default of every evaluation)")
        counts, counts_key = fields["label_counts"]
        if max(counts) > num_train:
            r.fail(counts_key, f"each label count must lie in 1..num_train ({num_train}), "
                   f"got {list(counts)}")
        pref_key = entry.get("_prefs_key", join_key(where, "preferences"))
        prefs, prefs_obj = r.preferences(entry["preferences"], pref_key)
        test_key = entry.get("_test_key", join_key(where, "test_task"))
        if "test_task" in entry:
            test, test_obj = r.task(entry["test_task"], test_key)
        else:
            test, test_obj = task, task_obj
        _check_supportive_prefs(r, pref_key, prefs_obj, task_obj, test_obj)
        if observation == "objects" and test != task:
            n = check_objects(r, test_key, test_obj, objects)
            if n != task_features:
                r.fail(test_key, f"task {test_obj.name!r} has {n} object features, the "
                       f"training task {task_obj.name!r} {task_features}: a model trained on "
                       "one cannot read the other")
        sub = None
        if entry.get("states") is not None:
            sub = r.int_list(entry["states"], join_key(where, "states"), 1)
            extra = [k for k in sub if k not in states]
            if extra:
                r.fail(join_key(where, "states"), f"must be a subset of the sweep's states "
                       f"{list(states)}; not in it: {extra}")
        ename = (r.name(entry["name"], join_key(where, "name")) if "name" in entry
                 else auto_name(prefs, test))
        title = r.string(entry.get("title", ""), join_key(where, "title"))
        values = {k: v for k, (v, _) in fields.items()}
        evaluations.append(Ch4Config(
            name=ename, title=title or _default_title(ename, prefs, test, task, observation),
            train_task=task, test_task=test, observation=observation, preferences=prefs,
            num_train=num_train, states=sub or states, runs=runs, em_iters=em_iters,
            restarts=em_restarts, num_features=num_features, init=em_init, objects=objects,
            em_tol=em_tol, em_tol_scale=em_tol_scale,
            em_pseudocounts=typing.cast(tuple[float, float, float], pseudocounts), **values))
    seen: dict[str, int] = {}
    for i, e in enumerate(evaluations):
        if e.name in seen:
            where = entries[i][1]
            r.fail(join_key(where, "name") if where.startswith("evaluations") else "preferences",
                   f"evaluation name {e.name!r} is used twice (also by evaluation "
                   f"{seen[e.name]}); names must be unique")
        seen[e.name] = i
    for i, cfg in enumerate(evaluations):
        try:
            cfg.validate()
        except InvalidField as e:
            r.fail(_MODEL_KEYS.get(e.field) or join_key(entries[i][1], e.field), e.problem)
        except ValueError as e:
            r.fail(f"evaluations[{i}]", str(e))
    return SupportiveSweep(source=r.source, name=name, seed=seed, states=states,
                           runs_per_unit=runs_per_unit, evaluations=tuple(evaluations))


def _check_supportive_prefs(r: Reader, key: str, prefs: Any, task: Any, test: Any) -> None:
    if not isinstance(prefs, PreferenceSet):
        r.fail(key, f"preference set {prefs.name!r} is a joint (robot, human) set of Chapter 5; "
               "a supportive sweep needs a label preference set (e.g. user1, SB)")
    check_prefs_on_task(r, key, prefs, task)
    if test is not task:
        check_prefs_on_task(r, key, prefs, test)


def _evaluation_entries(r: Reader, doc: Mapping[str, Any], name: str) -> list[tuple[
        dict[str, Any], str, Any]]:
    """(entry, its key path, name maker) of every evaluation, explicit or from the shorthand."""
    has_list = "evaluations" in doc
    shorthand = [k for k in ("preferences", "test_task") if k in doc]
    if has_list and shorthand:
        r.fail(shorthand[0], "give either 'evaluations' or the shorthand 'preferences' / "
               "'test_task', not both")
    if not has_list and "preferences" not in doc:
        r.fail("evaluations", "missing required key (or the shorthand 'preferences: NAME | "
               "[NAMES]')")

    def namer(count: int) -> Any:
        def make(prefs: str, test: str) -> str:
            if count == 1:
                return name
            raw = f"{name}_{label_of(prefs)}_{label_of(test)}"
            return re.sub(r"[^A-Za-z0-9_.'-]", "_", raw)
        return make

    if has_list:
        items = doc["evaluations"]
        if isinstance(items, str | bytes) or not isinstance(items, Sequence) or not items:
            r.fail("evaluations", f"expected a non-empty list of mappings, got {show_value(items)}")
        out = []
        make = namer(len(items))
        for i, item in enumerate(items):
            where = f"evaluations[{i}]"
            entry = r.mapping(item, where)
            r.keys(entry, _EVAL_KEYS, where)
            r.require(entry, "preferences", where)
            out.append((dict(entry), where, make))
        return out
    prefs = r.str_list(doc["preferences"], "preferences")
    tests = r.str_list(doc["test_task"], "test_task") if "test_task" in doc else [(None, "")]
    make = namer(len(prefs) * len(tests))
    out = []
    for p, pkey in prefs:
        for t, tkey in tests:
            entry: dict[str, Any] = {"preferences": p, "_prefs_key": pkey}
            if t is not None:
                entry.update(test_task=t, _test_key=tkey)
            out.append((entry, "", make))
    return out



def label_of(ref: str) -> str:
    """A reference's short name: a built-in name, or a file's stem."""
    return Path(ref).stem if os.path.isabs(ref) else ref


def _default_title(name: str, prefs: str, test: str, task: str, observation: str) -> str:
    features = "noisy signatures" if observation == "signature" else "object features"
    title = f"{name}: {label_of(prefs)}, {features}"
    if test != task:
        title += f", trained on {label_of(task)}, tested on {label_of(test)}"
    return title
