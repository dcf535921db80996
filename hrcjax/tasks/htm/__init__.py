"""Hierarchical task models (HTMs): trees of subtasks, their trajectories, and sampling.

The thesis's tasks (Figs 4.4, 4.7, 4.11; the Ch 5 environment) are HTMs, read so that parallel
children never interleave; alternative nodes go beyond the thesis.

An HTM is a tree. A :class:`Leaf` is an atomic subtask. A :class:`Sequential` node runs its
children in the given order; a :class:`Parallel` node runs every child to completion in any order
(children are never interleaved, so ``n`` children give ``n!`` orders); an :class:`Alternative`
node runs exactly one child, chosen with the given probabilities. A *trajectory* is the sequence
of leaves of one execution of the task.

Leaves are numbered ``0 .. L-1`` in depth-first order of the tree (``Task.leaf_names``); every
array in hrcjax that holds leaves holds these indices, with ``-1`` as padding.

The package, one concept per module (every public name is re-exported here):

- :mod:`~hrcjax.tasks.htm.nodes` -- the node types, :class:`Task`, validation, :class:`HTMError`;
- :mod:`~hrcjax.tasks.htm.counting` -- :func:`count_trajectories` (exact closed form, no
  enumeration), :func:`enumerate_trajectories` (every trajectory of a small task, refusing above
  a limit), :func:`next_leaf_probabilities` (the sampler's exact next-leaf law);
- :mod:`~hrcjax.tasks.htm.sampling` -- :func:`sample_trajectories`, a jittable sampler of leaf
  indices ``(n, T_max)`` plus a mask, needing no enumeration (uniform order at each parallel
  node, a child by its probability at each alternative node), and :func:`sample_leaves`;
- :mod:`~hrcjax.tasks.htm.enabled` -- :func:`enabled_mask` / :func:`enabled_leaves`: which leaves
  may come next after a set of completed leaves; :func:`prefix_done`: those sets along recorded
  trajectories;
- :mod:`~hrcjax.tasks.htm.files` -- :func:`task_to_dict`, :func:`task_from_dict`,
  :func:`load_task`, :func:`save_task`: the JSON and YAML file format
  (``docs/file_formats.md``).

Trees are at most :data:`MAX_DEPTH` levels deep. Validation and reading a task file are
iterative and refuse a deeper tree (or a file too deep for the JSON / YAML parsers, which
recurse) with an :class:`HTMError` that names the path into the tree; the recursive helpers
then stay far from Python's recursion limit.
"""

from hrcjax.tasks.htm.counting import (
    count_trajectories,
    enumerate_trajectories,
    next_leaf_probabilities,
)
from hrcjax.tasks.htm.enabled import enabled_leaves, enabled_mask, prefix_done
from hrcjax.tasks.htm.files import load_task, save_task, task_from_dict, task_to_dict
from hrcjax.tasks.htm.nodes import (
    MAX_DEPTH,
    Alternative,
    HTMError,
    Leaf,
    Node,
    Parallel,
    Sequential,
    Task,
)
from hrcjax.tasks.htm.sampling import num_draws, sample_leaves, sample_trajectories

__all__ = [
    "MAX_DEPTH",
    "sample_leaves",
    "Leaf",
    "Sequential",
    "Parallel",
    "Alternative",
    "Node",
    "Task",
    "HTMError",
    "count_trajectories",
    "enumerate_trajectories",
    "num_draws",
    "sample_trajectories",
    "enabled_mask",
    "enabled_leaves",
    "next_leaf_probabilities",
    "prefix_done",
    "task_to_dict",
    "task_from_dict",
    "load_task",
    "save_task",
]
