"""The thesis's built-in tasks, behaviour sets and preference sets.

Tasks (by :func:`get_task`):

==========================  ==========  =============================================  ======
name                        thesis      structure                                      trajs
==========================  ==========  =============================================  ======
``chair_simple`` (task 0)   Fig 4.4     Seq(Par(leg1..leg4), Par(seat, back))          48
``chair_simple_reversed``   Fig 4.7b    Seq(Par(seat, back), Par(leg1..leg4))          48
``chair_simple_parallel``   Fig 4.7c    Par(Par(leg1..leg4), Par(seat, back))          96
``chair``                   Fig 4.11    Par(Seq(Par(legs), seat, assemble seat),       96
                                        Seq(Par(back left, back right), back top,
                                        assemble back))
==========================  ==========  =============================================  ======

In the 12-leaf tasks, leg ``k`` is Seq(gather parts leg k, assemble leg k), seat and back
likewise. The 10-leaf ``chair`` carries the object model of Sec 4.2 (19 features). The thesis
text calls the Fig 4.11 root "a sequence", but only a parallel root gives the 96 trajectories it
reports, so the root is parallel.

Preference sets (by :func:`get_preferences`): ``user1`` (Table 4.1), ``user2`` (Table 4.2),
``SB`` and ``SB'`` (Table 4.3, sets 1 and 2; ``SB`` is the main set of Sec 4.2 and Ch 5), and
``joint`` (the (robot, human) pairs of Table 5.2). All are data plus position rules, saved and
loaded with :mod:`hrcjax.tasks.preference_sets`.
"""

from __future__ import annotations

from pathlib import Path

from hrcjax.tasks.htm import Leaf, Parallel, Sequential, Task, load_task
from hrcjax.tasks.preference_sets.builtin_sets import (  # re-exported
    BEHAVIOURS_SEC41,
    BEHAVIOURS_SEC42,
    HUMAN_ACTIONS,
    PREFERENCE_NAMES,
    ROBOT_ACTIONS,
    gather_leaf,
    get_preferences,
)

__all__ = [
    "BEHAVIOURS_SEC41",
    "BEHAVIOURS_SEC42",
    "ROBOT_ACTIONS",
    "HUMAN_ACTIONS",
    "TASK_NAMES",
    "PREFERENCE_NAMES",
    "DEFAULT_PREFERENCES",
    "get_task",
    "get_preferences",
]

_LEGS = (1, 2, 3, 4)
_gather = gather_leaf


def _simple_parts() -> tuple[list[Sequential], Parallel]:
    legs = [Sequential((Leaf(_gather(k)), Leaf(f"assemble leg {k}"))) for k in _LEGS]
    top = Parallel(
        (
            Sequential((Leaf("gather parts seat"), Leaf("assemble seat"))),
            Sequential((Leaf("gather parts back"), Leaf("assemble back"))),
        )
    )
    return legs, top


def _chair_simple() -> Task:
    legs, top = _simple_parts()
    return Task("chair_simple", Sequential((Parallel(legs), top)))


def _chair_simple_reversed() -> Task:
    legs, top = _simple_parts()
    return Task("chair_simple_reversed", Sequential((top, Parallel(legs))))


def _chair_simple_parallel() -> Task:
    legs, top = _simple_parts()
    return Task("chair_simple_parallel", Parallel((Parallel(legs), top)))


def _bracket(k: int) -> str:
    return "front bracket" if k in (1, 2) else "back bracket"


_CHAIR_OBJECTS = {
    "inventory": {
        "dowel": 6,
        "front bracket": 2,
        "back bracket": 2,
        "top bracket": 2,
        "long dowel": 1,
        "seat": 1,
        "back": 1,
        "screwdriver": 1,
    },
    "needs": {
        **{_gather(k): {"dowel": 1, _bracket(k): 1} for k in _LEGS},
        "gather parts seat": {"seat": 1},
        "gather parts back left": {"dowel": 1, "top bracket": 1},
        "gather parts back right": {"dowel": 1, "top bracket": 1},
        "gather parts back top": {"long dowel": 1, "back": 1},
    },
    "hold": ["assemble seat", "assemble back"],
    "step_flags": ["back bracket", "front bracket"],
    # The "block" reading of object presence (hrcjax.tasks.observations): what a finished
    # sub-assembly takes out of the workspace after its assemble leaf.
    "leaves_workspace": {
        "assemble seat": {"dowel": 4, "front bracket": 2, "back bracket": 2, "seat": 1},
        "assemble back": {"dowel": 2, "top bracket": 2, "long dowel": 1, "back": 1},
    },
}


def _chair() -> Task:
    seat_block = Sequential(
        (
            Parallel(tuple(Leaf(_gather(k)) for k in _LEGS)),
            Leaf("gather parts seat"),
            Leaf("assemble seat"),
        )
    )
    back_block = Sequential(
        (
            Parallel((Leaf("gather parts back left"), Leaf("gather parts back right"))),
            Leaf("gather parts back top"),
            Leaf("assemble back"),
        )
    )
    return Task("chair", Parallel((seat_block, back_block)), metadata={"objects": _CHAIR_OBJECTS})


_TASK_BUILDERS = {
    "chair_simple": _chair_simple,
    "chair_simple_reversed": _chair_simple_reversed,
    "chair_simple_parallel": _chair_simple_parallel,
    "chair": _chair,
}
TASK_NAMES: tuple[str, ...] = tuple(_TASK_BUILDERS)
_TASK_ALIASES = {"task0": "chair_simple", "task1": "chair_simple_reversed",
                 "task2": "chair_simple_parallel"}


def get_task(name: str) -> Task:
    """A built-in task by name (see the module docstring), or a task file's path."""
    key = _TASK_ALIASES.get(name, name)
    if key in _TASK_BUILDERS:
        return _TASK_BUILDERS[key]()
    if Path(name).suffix.lower() in (".json", ".yaml", ".yml") and Path(name).exists():
        return load_task(name)
    raise KeyError(f"unknown task {name!r}; built-in tasks: {', '.join(TASK_NAMES)}")



DEFAULT_PREFERENCES: dict[str, str] = {
    "chair_simple": "user1",
    "chair_simple_reversed": "user1",
    "chair_simple_parallel": "user1",
    "chair": "SB",
}
"""The preference set each built-in task is used with by default."""
