"""One resolver for what the library accepts as a task or a preference set (thesis Chs 4-5):
the object itself, a built-in name or a file's path.

Every public function that takes a task or a preference set (:func:`hrcjax.rl.build_env`,
:func:`hrcjax.rl.make_env`, :func:`hrcjax.rl.gymnax_env.make_gymnax_env`,
:func:`hrcjax.tasks.datasets.make_dataset`, :func:`hrcjax.support.score_recordings`) passes it
through :func:`resolve_task` / :func:`resolve_preferences`, as the command line does with its
``--task`` / ``--prefs`` options, so a built-in name (``"chair"``, ``"SB"``, ``"joint"``), a
``.json`` / ``.yaml`` / ``.yml`` file's path (``str`` or :class:`os.PathLike`) and a built
:class:`~hrcjax.tasks.htm.Task` / :class:`~hrcjax.tasks.preference_sets.PreferenceSet` /
:class:`~hrcjax.tasks.preference_sets.JointPreferenceSet` are accepted alike. Files are read on
every call; errors name the argument, and a file's own errors name the file.
"""

from __future__ import annotations

import os
from typing import Any

from hrcjax.tasks.builtin import PREFERENCE_NAMES, TASK_NAMES, get_preferences, get_task
from hrcjax.tasks.htm import Task, load_task
from hrcjax.tasks.preference_sets import (
    JointPreferenceSet,
    PreferenceSet,
    load_preferences,
)

__all__ = ["TaskLike", "PreferencesLike", "resolve_task", "resolve_preferences"]

TaskLike = Task | str | os.PathLike
"""What a task argument accepts: a :class:`Task`, a built-in task name or a task file's path."""

PreferencesLike = PreferenceSet | JointPreferenceSet | str | os.PathLike
"""What a preference-set argument accepts: a (joint) preference set, a built-in name or a
preference file's path."""

_SUFFIXES = (".json", ".yaml", ".yml")


def _as_text(value: Any, argument: str, kinds: str) -> str:
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if not isinstance(value, str):
        raise TypeError(f"{argument} must be {kinds}, got {type(value).__name__}")
    return value


def resolve_task(task: TaskLike, *, argument: str = "task") -> Task:
    """A :class:`Task` from a task, a built-in task name (:data:`hrcjax.tasks.TASK_NAMES`
    and its aliases) or a task file's path. ``argument``: the name the errors give it.

    Raises:
        TypeError: ``task`` is none of these.
        ValueError: a string that is neither a built-in name nor an existing file.
    """
    if isinstance(task, Task):
        return task
    text = _as_text(task, argument, "a Task, a built-in task name or a task file's path")
    if os.path.isfile(text):
        return load_task(text)
    try:
        return get_task(text)
    except KeyError:
        raise ValueError(f"{argument}={text!r} is neither a built-in task "
                         f"({', '.join(TASK_NAMES)}) nor an existing task file") from None


def resolve_preferences(prefs: PreferencesLike, *,
                        argument: str = "prefs") -> PreferenceSet | JointPreferenceSet:
    """A preference set from a :class:`PreferenceSet` / :class:`JointPreferenceSet`, a
    built-in name (:data:`hrcjax.tasks.PREFERENCE_NAMES` and its aliases) or a preference
    file's path (``.json``, ``.yaml``, ``.yml``). ``argument``: the name the errors give it.

    Raises:
        TypeError: ``prefs`` is none of these.
        ValueError: a string that is neither a built-in name nor an existing file (or a file
            that is not a valid preference set: the message names the file).
    """
    if isinstance(prefs, PreferenceSet | JointPreferenceSet):
        return prefs
    text = _as_text(prefs, argument, "a PreferenceSet, a JointPreferenceSet, a built-in "
                    "preference-set name or a preference file's path")
    if os.path.isfile(text):
        return load_preferences(text)
    try:
        return get_preferences(text)
    except KeyError:
        where = ("no such file" if text.lower().endswith(_SUFFIXES)
                 else f"built-in sets: {', '.join(PREFERENCE_NAMES)}")
        raise ValueError(f"{argument}={text!r} is neither a built-in preference set nor an "
                         f"existing preference file ({where})") from None
