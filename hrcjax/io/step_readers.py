"""Reading the per-step CSV tables aligned with recordings: labels and leaves.

:func:`read_labels` gives the behaviour labels of the labelled recordings (thesis Secs 4.1.3,
4.2.3); :func:`read_leaf_table` which leaf each recorded step was. Whether those leaves form a
trajectory the task allows is a question for the task itself: see
:func:`hrcjax.tasks.recorded_leaves.read_leaves`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from hrcjax.io.csv_tables import _align, _column, _fail, _group, _index_of, _read_step_csv
from hrcjax.io.recording_types import Labels, PathLike, Recordings

__all__ = ["LeafTable", "read_labels", "read_leaf_table"]


def read_labels(path: PathLike, recordings: Recordings,
                behaviour_names: Sequence[str]) -> Labels:
    """Reads a labels CSV (format in the module docstring) aligned with ``recordings``.

    Args:
        path: the labels file.
        recordings: the observations it labels (recording ids and lengths are checked).
        behaviour_names: the ``B`` known behaviours (a preference set's or a model's).

    Returns:
        :class:`Labels` with ``labels`` ``(N, T, B)``.

    Raises:
        RecordingsError: unknown recordings or behaviours, steps beyond a recording, duplicate
            rows, missing or unexpected columns, an empty file -- naming line and column.
    """
    p = Path(path)
    header, cells, lines = _read_step_csv(p, "labels", "behaviour")
    names = tuple(behaviour_names)
    col = _column(p, header, "behaviour")
    beh = cells[:, col]
    known = np.isin(beh, np.array([*names, ""], dtype=str))
    if not known.all():
        i = int(np.argmin(known))
        raise _fail(p, f"line {lines[i]}, column 'behaviour'",
                    f"unknown behaviour {str(beh[i])!r}; the behaviours are {', '.join(names)}")
    idx, steps = _align(p, recordings, cells, lines, header)
    _group(p, cells[:, _column(p, header, "recording")], steps, lines, extra=beh,
           what="behaviour")
    n, t = recordings.mask.shape
    labels = np.zeros((n, t, len(names)), np.float32)
    on = beh != ""
    labels[idx[on], steps[on] - 1, _index_of(names, beh[on])] = 1.0
    labelled = np.zeros(n, bool)
    labelled[idx] = True
    return Labels(labels=labels, labelled=labelled, behaviour_names=names, source=str(p))


class LeafTable(NamedTuple):
    """A leaves file as read, checked against the recordings and the leaf names only.

    Attributes:
        leaves: int32 ``(N, T)`` leaf indices into the leaf names, ``-1`` at unrecorded steps.
        lines: int64 ``(N, T)`` the file line of each recorded step's row, ``-1`` elsewhere
            (for messages that name the line of a leaf).
        source: the file.
    """

    leaves: np.ndarray
    lines: np.ndarray
    source: str


def read_leaf_table(path: PathLike, recordings: Recordings, leaf_names: Sequence[str],
                    task_name: str) -> LeafTable:
    """Reads a leaves CSV (format in :mod:`hrcjax.io.recordings`): which leaf each recorded
    step was.

    Every recorded step of every recording must have exactly one row, naming one of
    ``leaf_names``. The order of the leaves is not checked here
    (:func:`hrcjax.tasks.recorded_leaves.read_leaves` checks it against the task).

    Args:
        path: the leaves file.
        recordings: the observations it belongs to (recording ids and lengths are checked).
        leaf_names: the task's ``L`` leaf names (``Task.leaf_names``).
        task_name: the task's name, for the messages.

    Returns:
        A :class:`LeafTable`; ``leaves`` is int32 ``(N, T)``, ``-1`` at unrecorded steps.

    Raises:
        RecordingsError: unknown recordings or leaves, steps beyond a recording, duplicate or
            missing rows, missing or unexpected columns, an empty file -- naming line and column.
    """
    p = Path(path)
    names = tuple(leaf_names)
    header, cells, lines = _read_step_csv(p, "leaves", "leaf")
    col = _column(p, header, "leaf")
    leaf = cells[:, col]
    known = np.isin(leaf, np.array(names, dtype=str))
    if not known.all():
        i = int(np.argmin(known))
        raise _fail(p, f"line {lines[i]}, column 'leaf'",
                    f"task {task_name!r} has no leaf {str(leaf[i])!r}")
    idx, steps = _align(p, recordings, cells, lines, header)
    _group(p, cells[:, _column(p, header, "recording")], steps, lines)
    n, t = recordings.mask.shape
    leaves = np.full((n, t), -1, np.int32)
    leaves[idx, steps - 1] = _index_of(names, leaf)
    line_of = np.full((n, t), -1, np.int64)
    line_of[idx, steps - 1] = lines
    missing = recordings.mask & (leaves < 0)
    if missing.any():
        i, j = np.argwhere(missing)[0]
        raise _fail(p, "", f"recording {recordings.ids[i]!r} has no row for step {j + 1}; "
                    "every recorded step needs its leaf")
    return LeafTable(leaves=leaves, lines=line_of, source=str(p))
