"""Recorded leaf sequences checked against their task: the leaves file for the tolerant score.

A leaves file (format in :mod:`hrcjax.io.recordings`) says which leaf of the task each recorded
step was; it lets the parallel-tolerant error count (thesis Sec 4.2) be computed for
recorded data. :func:`hrcjax.io.read_leaf_table` reads it against the leaf names;
:func:`check_leaves_allowed` then checks that every leaf is one the HTM allows at that point of
its recording (:func:`~hrcjax.tasks.htm.enabled_mask`), and :func:`read_leaves` does both.
"""

from __future__ import annotations

import numpy as np

from hrcjax.io.recording_types import PathLike, Recordings, RecordingsError
from hrcjax.io.step_readers import LeafTable, read_leaf_table
from hrcjax.tasks.htm import Task, enabled_mask, prefix_done

__all__ = ["check_leaves_allowed", "read_leaves"]


def check_leaves_allowed(task: Task, table: LeafTable, recordings: Recordings) -> None:
    """Checks that each recorded leaf is one ``task`` allows after the leaves before it.

    Args:
        task: the task the leaves belong to.
        table: the leaves file as read by :func:`hrcjax.io.read_leaf_table` for ``task``'s leaf
            names; ``table.leaves`` int ``(N, T)``, ``-1`` at unrecorded steps.
        recordings: the recordings the table was read against (``mask (N, T)`` and ids).

    Raises:
        RecordingsError: naming the file, the line and column of the first leaf (in recording,
            then step order) that cannot come where it is, and the leaves the task allows there.
    """
    leaves = table.leaves
    mask = recordings.mask
    allowed = np.asarray(enabled_mask(task, prefix_done(leaves, mask, task.num_leaves)))
    ok = np.take_along_axis(allowed, np.clip(leaves, 0, None)[..., None], axis=2)[..., 0]
    bad = mask & ~ok
    if bad.any():
        i, j = np.argwhere(bad)[0]
        could = [nm for nm, a in zip(task.leaf_names, allowed[i, j], strict=True) if a]
        raise RecordingsError(
            f"{table.source}: line {table.lines[i, j]}, column 'leaf': "
            f"leaf {task.leaf_names[leaves[i, j]]!r} cannot come at step {j + 1} of recording "
            f"{recordings.ids[i]!r} in task {task.name!r} (it allows: "
            f"{', '.join(could) or 'nothing, the task is finished'})")


def read_leaves(path: PathLike, recordings: Recordings, task: Task) -> np.ndarray:
    """Reads a leaves CSV: which leaf of ``task`` each recorded step was.

    Every recorded step of every recording must have exactly one row, and each leaf must be one
    the task allows at that point of its recording (:func:`hrcjax.tasks.htm.enabled_mask`).

    Returns:
        int32 ``(N, T)`` leaf indices (``task.leaf_names``), ``-1`` at unrecorded steps.

    Raises:
        RecordingsError: for anything wrong with the file (:func:`hrcjax.io.read_leaf_table`),
            or a leaf the task does not allow where it is (:func:`check_leaves_allowed`).
    """
    table = read_leaf_table(path, recordings, task.leaf_names, task.name)
    check_leaves_allowed(task, table, recordings)
    return table.leaves
