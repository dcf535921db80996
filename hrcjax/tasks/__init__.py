"""Tasks and what a robot sees and is asked for during them (thesis Secs 4.1-4.2, Ch 5).

* :mod:`hrcjax.tasks.htm` -- hierarchical task models (leaf, sequential, parallel, alternative
  nodes): validation, exact trajectory counts, enumeration, a jittable sampler, enabled leaves,
  JSON/YAML task files (a package, one module per concept).
* :mod:`hrcjax.tasks.builtin` -- the thesis's four chair tasks, the behaviour sets of Secs 4.1 and
  4.2, the preference sets user 1, user 2, SB, SB' and the (robot, human) pairs of Table 5.2.
* :mod:`hrcjax.tasks.preference_sets` -- preference sets as data plus position rules, their files,
  and the label matrices they give a trajectory (what a user wants, not how it is learned: that is
  :mod:`hrcjax.support`).
* :mod:`hrcjax.tasks.observations` -- noisy leaf signatures (Sec 4.1) and object presence (Sec 4.2).
* :mod:`hrcjax.tasks.datasets` -- trajectories, observations, labels and mask in one jitted call.
* :mod:`hrcjax.tasks.recorded_leaves` -- a recorded leaves file, checked against its task's HTM.
* :mod:`hrcjax.tasks.resolve` -- a task or preference set from the object, a built-in name or a
  file's path (what every public function taking one accepts).

The built-in look-ups and the file readers are re-exported here: ``from hrcjax.tasks import
get_task, get_preferences``.
"""

from hrcjax.tasks import (
    builtin,
    datasets,
    htm,
    observations,
    preference_sets,
    recorded_leaves,
    resolve,
)
from hrcjax.tasks.builtin import (
    BEHAVIOURS_SEC41,
    BEHAVIOURS_SEC42,
    DEFAULT_PREFERENCES,
    HUMAN_ACTIONS,
    PREFERENCE_NAMES,
    ROBOT_ACTIONS,
    TASK_NAMES,
    get_preferences,
    get_task,
)
from hrcjax.tasks.htm import Task, load_task, save_task
from hrcjax.tasks.preference_sets import load_preferences, save_preferences
from hrcjax.tasks.recorded_leaves import read_leaves
from hrcjax.tasks.resolve import resolve_preferences, resolve_task

__all__ = [
    "BEHAVIOURS_SEC41",
    "BEHAVIOURS_SEC42",
    "DEFAULT_PREFERENCES",
    "HUMAN_ACTIONS",
    "PREFERENCE_NAMES",
    "ROBOT_ACTIONS",
    "TASK_NAMES",
    "Task",
    "builtin",
    "datasets",
    "get_preferences",
    "get_task",
    "htm",
    "load_preferences",
    "load_task",
    "observations",
    "preference_sets",
    "read_leaves",
    "recorded_leaves",
    "resolve",
    "resolve_preferences",
    "resolve_task",
    "save_preferences",
    "save_task",
]
