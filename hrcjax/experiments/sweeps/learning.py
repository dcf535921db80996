"""The ``learning`` kind of sweep config (thesis Ch 5): its keys and checks; every learner
entry is a :class:`hrcjax.rl.AlgoConfig` (a profile's values with typed overrides)."""

from __future__ import annotations

import dataclasses
import re
import typing
from collections.abc import Mapping, Sequence
from typing import Any

from hrcjax.experiments.sweeps.checks import check_objects, check_prefs_on_task
from hrcjax.experiments.sweeps.reader import Reader, join_key, show_value
from hrcjax.experiments.sweeps.schema import PROTOCOLS, Algorithm, LearningSweep
from hrcjax.rl.configs import ALGORITHMS, PROFILES, AlgoConfig, algorithm_config
from hrcjax.rl.env import OBSERVATIONS, SCHEMES
from hrcjax.tasks.preference_sets import PreferenceSet

__all__ = ["parse_learning"]

_LEARNING_KEYS = ("kind", "name", "seed", "task", "preferences", "observation", "profile",
                  "algorithms", "budgets", "seeds", "n_test", "protocol", "seeds_per_unit")
_ALGO_RESERVED = ("name", "label", "profile")


def parse_learning(r: Reader, doc: Mapping[str, Any], name: str, seed: int) -> LearningSweep:
    """The :class:`LearningSweep` of a ``kind: learning`` document (``name`` and ``seed``
    already read); every value checked, files loaded, each learner's config resolved."""
    r.keys(doc, _LEARNING_KEYS, "")
    task, task_obj = r.task(doc.get("task", "chair"), "task")
    prefs = prefs_obj = None
    if doc.get("preferences") is not None:
        prefs, prefs_obj = r.preferences(doc["preferences"], "preferences")
        _check_learning_prefs(r, "preferences", prefs_obj, task_obj)
    observation = doc.get("observation")
    if observation is not None:
        r.choice(observation, "observation", OBSERVATIONS)
        if observation != "state":
            check_objects(r, "observation", task_obj, "cumulative")
    profile = r.choice(doc.get("profile", "thesis"), "profile", tuple(PROFILES))
    items = r.require(doc, "algorithms", "")
    if isinstance(items, str | bytes) or not isinstance(items, Sequence) or not items:
        r.fail("algorithms", f"expected a non-empty list of algorithm names or mappings, got "
               f"{show_value(items)}")
    hints = typing.get_type_hints(AlgoConfig)
    fields = [f.name for f in dataclasses.fields(AlgoConfig) if f.name not in _ALGO_RESERVED]
    algorithms: list[Algorithm] = []
    labels: dict[str, int] = {}
    for i, item in enumerate(items):
        where = f"algorithms[{i}]"
        entry = {"name": item} if isinstance(item, str) else r.mapping(item, where)
        r.keys(entry, (*_ALGO_RESERVED, *fields), where)
        algo = r.choice(r.require(entry, "name", where), join_key(where, "name"),
                        tuple(ALGORITHMS))
        label = r.name(entry.get("label", algo), join_key(where, "label"))
        aprof = r.choice(entry.get("profile", profile), join_key(where, "profile"),
                         tuple(PROFILES))
        overrides: dict[str, Any] = {}
        for k in sorted(set(entry) - set(_ALGO_RESERVED)):
            value = r.typed(entry[k], join_key(where, k), hints[k])
            if k == "preferences":
                value, _ = r.preferences(value, join_key(where, k))
            overrides[k] = value
        try:
            cfg = algorithm_config(algo, profile=aprof, **overrides)
        except ValueError as e:
            msg = str(e)
            hit = [k for k in overrides if msg.startswith(k + " ")] or [
                k for k in overrides if re.search(rf"\b{re.escape(k)}\b", msg)]
            r.fail(join_key(where, hit[0]) if hit else where, msg)
        if cfg.scheme not in SCHEMES:
            r.fail(join_key(where, "scheme"), f"must be one of {', '.join(SCHEMES)}, got "
                   f"{cfg.scheme!r}")
        if cfg.scheme != "communicative" and cfg.num_comm:
            r.fail(join_key(where, "num_comm"), f"communicative actions need scheme "
                   f"'communicative' (algorithm {algo!r} has {cfg.scheme!r})")
        if prefs_obj is None:
            key = join_key(where, "preferences") if "preferences" in overrides else "task"
            _, own = r.preferences(cfg.preferences, key)
            _check_learning_prefs(r, key, own, task_obj, f" (of algorithm {label!r}; set "
                                  "'preferences' for this task)")
        if label in labels:
            r.fail(join_key(where, "label"), f"label {label!r} is used twice (also by "
                   f"algorithms[{labels[label]}]); give each entry a distinct 'label'")
        labels[label] = i
        algorithms.append(Algorithm(label=label, name=algo, profile=aprof,
                                    overrides=tuple(sorted(overrides.items())), config=cfg))
    budgets = r.int_list(r.require(doc, "budgets", ""), "budgets", 1, unique=False)
    if any(a >= b for a, b in zip(budgets[:-1], budgets[1:], strict=True)):
        r.fail("budgets", f"must be strictly increasing, got {list(budgets)}")
    seeds = r.integer(doc.get("seeds", 100), "seeds", 1)
    n_test = r.integer(doc.get("n_test", 5), "n_test", 1)
    protocol = r.choice(doc.get("protocol", "checkpoint"), "protocol", PROTOCOLS)
    seeds_per_unit = r.optional_integer(doc.get("seeds_per_unit"), "seeds_per_unit", 1, seeds)
    return LearningSweep(source=r.source, name=name, seed=seed, task=task, preferences=prefs,
                         observation=observation, algorithms=tuple(algorithms),
                         budgets=budgets, seeds=seeds, n_test=n_test, protocol=protocol,
                         seeds_per_unit=seeds_per_unit)


def _check_learning_prefs(r: Reader, key: str, prefs: Any, task: Any, what: str = "") -> None:
    check_prefs_on_task(r, key, prefs, task, what)
    if isinstance(prefs, PreferenceSet) and any(rule.ref is not None for rule in prefs.rules):
        r.fail(key, f"preference set {prefs.name!r}{what} has position rules with a reference "
               "leaf, which the learning environment cannot use (they depend on the order of "
               "past leaves)")
