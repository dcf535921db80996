"""Checks of the tasks and preference sets a sweep config names against each other."""

from __future__ import annotations

from typing import Any

from hrcjax.experiments.sweeps.reader import Reader
from hrcjax.tasks.observations import object_feature_names, object_model
from hrcjax.tasks.preference_sets import PreferenceSet

__all__ = ["check_objects", "check_prefs_on_task", "prefs_leaves"]


def prefs_leaves(prefs: Any) -> set[str]:
    """The task leaves a (joint) preference set names."""
    if isinstance(prefs, PreferenceSet):
        return set(prefs.leaves_named())
    return set(prefs.pairs)


def check_prefs_on_task(r: Reader, key: str, prefs: Any, task: Any, what: str = "") -> None:
    """Refuses a preference set that names leaves ``task`` lacks."""
    missing = sorted(prefs_leaves(prefs) - set(task.leaf_names))
    if missing:
        r.fail(key, f"preference set {prefs.name!r}{what} names leaves that task {task.name!r} "
               f"does not have: {missing}")


def check_objects(r: Reader, key: str, task: Any, reading: str) -> int:
    """Checks that ``task`` has an object model usable with ``reading``; its feature count."""
    try:
        model = object_model(task)
    except ValueError as e:
        r.fail(key, f"observation 'objects' needs an object model: {e}")
    named = set(model.needs) | set(model.hold) | set(model.leaves_workspace)
    unknown = sorted(named - set(task.leaf_names))
    if unknown:
        r.fail(key, f"the object model of task {task.name!r} names leaves it lacks: {unknown}")
    if reading == "block" and not model.leaves_workspace:
        r.fail(key, f"objects 'block' needs task {task.name!r}'s object model to have "
               "leaves_workspace")
    return len(object_feature_names(model))
