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
:func:`resolve_preferences` lives with the built-in sets
(:mod:`hrcjax.tasks.preference_sets.builtin_sets`), so that the preference-set functions of
:mod:`hrcjax.tasks.preference_sets` resolve their argument too.
"""

from __future__ import annotations

import os
from typing import Any

from hrcjax.tasks.builtin import TASK_NAMES, get_task
from hrcjax.tasks.htm import Task, load_task
from hrcjax.tasks.preference_sets.builtin_sets import PreferencesLike, resolve_preferences

__all__ = ["PreferencesLike", "TaskLike", "resolve_preferences", "resolve_task"]

TaskLike = Task | str | os.PathLike
"""What a task argument accepts: a :class:`Task`, a built-in task name or a task file's path."""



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
