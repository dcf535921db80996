"""``hrcjax tasks`` and ``hrcjax preferences``: list, show and export the built-in hierarchical
task models (thesis Sec 4.1.1, :mod:`hrcjax.tasks.htm`) and supportive-behaviour preference
sets (:mod:`hrcjax.tasks.preference_sets`).

JAX and the engine are imported inside the commands, so that ``hrcjax --help`` starts fast.
"""

from __future__ import annotations

import argparse
import json

__all__ = ["cmd_prefs_export", "cmd_prefs_list", "cmd_prefs_show", "cmd_tasks_export",
           "cmd_tasks_list", "cmd_tasks_show"]


def cmd_tasks_list(_: argparse.Namespace) -> int:
    """``hrcjax tasks``: every built-in task, its leaves, trajectories and default preferences."""
    from hrcjax.tasks import DEFAULT_PREFERENCES, TASK_NAMES, get_task
    from hrcjax.tasks.htm import count_trajectories

    print(f"{'name':<24}{'leaves':>7}{'trajectories':>14}  default preferences")
    for name in TASK_NAMES:
        t = get_task(name)
        print(f"{name:<24}{t.num_leaves:>7}{count_trajectories(t):>14}  "
              f"{DEFAULT_PREFERENCES[name]}")
    return 0


def cmd_tasks_show(args: argparse.Namespace) -> int:
    """``hrcjax tasks show``: the tree, its size and one sampled trajectory with its labels."""
    import jax
    import numpy as np

    from hrcjax.tasks import DEFAULT_PREFERENCES, get_preferences, get_task
    from hrcjax.tasks.htm import count_trajectories, sample_trajectories
    from hrcjax.tasks.preference_sets import (
        JointPreferenceSet,
        compile_preferences,
        label_matrix,
        labels_to_names,
    )

    task = get_task(args.name)
    pref_name = args.preferences or DEFAULT_PREFERENCES.get(task.name)
    print(task.pretty())
    print()
    print(f"leaves:       {task.num_leaves}")
    print(f"trajectories: {count_trajectories(task)}")
    leaves, mask = sample_trajectories(jax.random.key(args.seed), task, 1)
    traj = [int(i) for i, m in zip(np.asarray(leaves[0]), np.asarray(mask[0]), strict=True) if m]
    if pref_name is None:
        print(f"\nsampled trajectory (seed {args.seed}):")
        for step, leaf in enumerate(traj, 1):
            print(f"  {step:>2}. {task.leaf_names[leaf]}")
        return 0
    prefs = get_preferences(pref_name)
    print(f"\nsampled trajectory (seed {args.seed}) with preferences {prefs.name!r}:")
    width = max(len(task.leaf_names[i]) for i in traj)
    if isinstance(prefs, JointPreferenceSet):
        for step, leaf in enumerate(traj, 1):
            name = task.leaf_names[leaf]
            pairs = prefs.pairs.get(name, ((prefs.no_action_robot, prefs.no_action_human),))
            text = ", ".join(f"(robot: {r}, human: {h})" for r, h in pairs)
            print(f"  {step:>2}. {name:<{width}}  [{text}]")
        return 0
    labels = np.asarray(label_matrix(compile_preferences(prefs, task), leaves, mask))[0]
    for step, leaf in enumerate(traj, 1):
        names = labels_to_names(prefs, labels[step])
        print(f"  {step:>2}. {task.leaf_names[leaf]:<{width}}  [{', '.join(names)}]")
    return 0


def cmd_tasks_export(args: argparse.Namespace) -> int:
    """``hrcjax tasks export``: a task as JSON or YAML (by the file's ending)."""
    from hrcjax.tasks import get_task
    from hrcjax.tasks.htm import save_task

    save_task(get_task(args.name), args.file)
    print(f"wrote {args.file}")
    return 0


def cmd_prefs_list(_: argparse.Namespace) -> int:
    """``hrcjax preferences``: every built-in preference set, in one line each."""
    from hrcjax.tasks import PREFERENCE_NAMES, get_preferences
    from hrcjax.tasks.preference_sets import JointPreferenceSet

    for name in PREFERENCE_NAMES:
        p = get_preferences(name)
        if isinstance(p, JointPreferenceSet):
            what = f"(robot, human) pairs; {len(p.robot_actions)} robot / "
            what += f"{len(p.human_actions)} human actions"
        else:
            what = f"{p.num_behaviours} behaviours, {len(p.rules)} position rule(s)"
        print(f"{name:<8} {what}")
    return 0


def cmd_prefs_show(args: argparse.Namespace) -> int:
    """``hrcjax preferences show``: one set in its file layout (JSON)."""
    from hrcjax.tasks import get_preferences
    from hrcjax.tasks.preference_sets import preferences_to_dict

    print(json.dumps(preferences_to_dict(get_preferences(args.name)), indent=2))
    return 0


def cmd_prefs_export(args: argparse.Namespace) -> int:
    """``hrcjax preferences export``: one set as JSON or YAML."""
    from hrcjax.tasks import get_preferences
    from hrcjax.tasks.preference_sets import save_preferences

    save_preferences(get_preferences(args.name), args.file)
    print(f"wrote {args.file}")
    return 0
