"""Supportive-behaviour preference sets and the label matrices they give a trajectory.

A user's preferences say which supportive behaviours (bring a part, hold, ...) the robot should
offer while the human executes each leaf. They may depend on the leaf *and on its position in
the trajectory* ("bring the screwdriver when the third leg is gathered"), so a
:class:`PreferenceSet` is data plus position rules:

- ``labels``: leaf name -> behaviours always wanted at that leaf;
- ``rules``: :class:`PositionRule` s, each adding behaviours at some leaves when a leaf is the
  ``rank``-th of a group of leaves to be executed (the labelled leaf itself, or a named
  reference leaf that ran earlier);
- ``no_action``: optionally a behaviour that is on exactly when no other behaviour is (the
  Sec 4.2 set has "no action"; a ``\\emptyset`` in the thesis's tables is that behaviour alone).

:class:`JointPreferenceSet` is the Chapter 5 form: per leaf, a list of (robot action, human
action) pairs, one pair per time step (Table 5.2).

Label matrices follow the observation layout: a trajectory of ``T`` leaves gives
``T+1`` rows; row 0 ("before the task") is all zero and is not a labelled step; row ``t`` holds
the behaviours wanted during leaf ``t``. All label functions are jittable and vmapped over
trajectories.

File format (JSON or YAML), see ``docs/file_formats.md``::

    {"name": "SB", "kind": "labels", "behaviours": [...], "no_action": "no action",
     "labels": {"gather parts leg 1": ["bring front bracket", "bring dowel"], ...},
     "rules": [{"add": ["bring screwdriver"], "at": [...legs...], "group": [...legs...],
                "rank": 3, "ref": null}]}
    {"name": "table 5.2", "kind": "joint", "robot_actions": [...], "human_actions": [...],
     "no_action_robot": "no action", "no_action_human": "no action",
     "pairs": {"gather parts leg 3": [["bring dowel", "no action"], ...], ...}}

The package: :mod:`~hrcjax.tasks.preference_sets.sets` (the data types),
:mod:`~hrcjax.tasks.preference_sets.labels` (compiled arrays and label matrices),
:mod:`~hrcjax.tasks.preference_sets.files` (the files),
:mod:`~hrcjax.tasks.preference_sets.builtin_sets` (the thesis's sets and
:func:`resolve_preferences`: a set, a built-in name or a file's path, wherever a preference set
is taken); the public names of the first three, and ``resolve_preferences``, are re-exported
here.
"""

from hrcjax.tasks.preference_sets.builtin_sets import PreferencesLike, resolve_preferences
from hrcjax.tasks.preference_sets.files import (
    load_preferences,
    preferences_from_dict,
    preferences_to_dict,
    save_preferences,
)
from hrcjax.tasks.preference_sets.labels import (
    PreferenceArrays,
    candidate_labels,
    compile_preferences,
    joint_pair_table,
    label_matrix,
    labels_to_names,
)
from hrcjax.tasks.preference_sets.sets import JointPreferenceSet, PositionRule, PreferenceSet

__all__ = [
    "PreferencesLike",
    "resolve_preferences",
    "PositionRule",
    "PreferenceSet",
    "JointPreferenceSet",
    "PreferenceArrays",
    "compile_preferences",
    "label_matrix",
    "candidate_labels",
    "labels_to_names",
    "joint_pair_table",
    "preferences_to_dict",
    "preferences_from_dict",
    "load_preferences",
    "save_preferences",
]
