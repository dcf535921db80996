"""Recordings, labels and leaf sequences as files: the way a researcher's own data enters.

Thesis Ch 4 (Secs 4.1.3, 4.2.2-4.2.3) trains the task HMM on unlabelled observation sequences
and the preference model on a few labelled ones; this module reads and writes those sequences
(it gathers the readers and writers of the modules listed at the end).
Host-side NumPy; every reader validates everything and raises :class:`RecordingsError` (a
``ValueError``) naming the file, the line (CSV) or the array and index (NPZ), and the column.
Full specification with examples: ``docs/file_formats.md``.

**Steps.** A recording of ``T`` steps has steps ``1..T``: step ``t`` is observed during the
``t``-th leaf of the task. There is no "before the task" row in the files (the library's row 0
is added by the model, not stored).

**Observations, NPZ** (``numpy.savez``; no pickled objects):

- ``obs``: ``(N, T, D)`` 0/1 values (bool, integer or float), ``obs[n, t - 1]`` is step ``t``
  of recording ``n``;
- ``mask`` (optional): ``(N, T)`` bool or 0/1, True on recorded steps; each row is a prefix
  (recorded steps first, no gaps) with at least one step. Without it every step is recorded.
  Values at unrecorded steps are ignored (NaN allowed there);
- ``feature_names`` (optional): ``(D,)`` unique strings;
- ``recordings`` (optional): ``(N,)`` unique recording ids; default ``"0" .. "N-1"``.

**Observations, CSV** (long format, one row per recording and step, any row order)::

    recording,step,dowel >0,dowel >1,hold active
    r1,1,1,0,0
    r1,2,1,0,1

The first two columns are ``recording`` and ``step``; every further column is a named feature
with values ``0`` or ``1`` (``0.0``/``1.0`` accepted). Each recording's steps are ``1..T``,
each once. Recordings keep the order of their first row.

**Labels, CSV** (one row per behaviour that is on)::

    recording,step,behaviour
    r1,1,bring dowel
    r1,2,hold

Columns ``recording``, ``step``, ``behaviour`` (any order, no others). Recordings named in the
file are *labelled*: at their other steps every behaviour is off. Names come from the
preference set (or a model's behaviours). A row with an empty ``behaviour`` marks a recording as
labelled without turning anything on (only needed for a recording where nothing is ever on).

**Leaves, CSV** (optional, what :func:`write_leaves` writes for simulated data): columns
``recording``, ``step``, ``leaf``, one row per recorded step, leaf names from the task. It lets
the parallel-tolerant error count be computed for recorded data. :func:`read_leaf_table` reads
it against the leaf names; :func:`hrcjax.tasks.recorded_leaves.read_leaves` also checks that each
leaf is one the task allows at that point (the tasks layer sits above this one).

**Modules.** :mod:`hrcjax.io.recording_types` (:class:`Recordings`, :class:`Labels`,
:class:`RecordingsError`), :mod:`hrcjax.io.observation_readers` (NPZ and CSV observations),
:mod:`hrcjax.io.step_readers` (labels and leaves tables), :mod:`hrcjax.io.writers` (all three
written atomically), :mod:`hrcjax.io.csv_tables` (the shared CSV parsing).
"""


from hrcjax.io.observation_readers import check_features, read_recordings
from hrcjax.io.recording_types import (
    Labels,
    PathLike,
    Recordings,
    RecordingsError,
    default_feature_names,
)
from hrcjax.io.step_readers import LeafTable, read_labels, read_leaf_table
from hrcjax.io.writers import write_labels, write_leaves, write_recordings

__all__ = [
    "PathLike",
    "RecordingsError",
    "Recordings",
    "Labels",
    "LeafTable",
    "default_feature_names",
    "read_recordings",
    "check_features",
    "read_labels",
    "read_leaf_table",
    "write_recordings",
    "write_labels",
    "write_leaves",
]
