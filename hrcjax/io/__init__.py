"""Files in and out: atomic writes, and the recording, label and leaf file formats.

Nothing here is thesis-specific; it is how a researcher's own data enters the library and how
results and fitted models leave it without half-written files. This is the lowest layer: it
imports nothing from the rest of hrcjax.

* :mod:`hrcjax.io.atomic` -- ``atomic_open`` / ``atomic_write``: a complete file or the old one.
* :mod:`hrcjax.io.recordings` -- observation sequences (NPZ, long CSV), labels (CSV) and leaf
  sequences (CSV) in and out, for the Ch 4 model (Secs 4.1.3, 4.2.3): readers that check
  everything and name the file, line / index and column of a problem (``docs/file_formats.md``).
  It gathers :mod:`~hrcjax.io.recording_types`, :mod:`~hrcjax.io.observation_readers`,
  :mod:`~hrcjax.io.step_readers` and :mod:`~hrcjax.io.writers`.

* :mod:`hrcjax.io.documents` -- strict JSON / YAML reading of user files (UTF-8, no duplicate
  keys, no YAML anchors or aliases, finite numbers, a nesting limit).
* :mod:`hrcjax.io.npz` -- NPZ members read header first (dtype, shape, size checked before
  anything is inflated); :mod:`hrcjax.io.limits` -- the memory limit (``HRCJAX_MEMORY_LIMIT``).
* :mod:`hrcjax.io.lock` -- one writer per output folder (``fcntl.flock``).

Checking a leaves file against a task's structure is
:func:`hrcjax.tasks.recorded_leaves.read_leaves`; the model file itself is
:mod:`hrcjax.support.model_file`.
"""

from typing import Any

from hrcjax.io.atomic import atomic_open, atomic_write

# The recording readers need flax; importing them on first use keeps ``import hrcjax.io`` (and
# ``hrcjax.io.atomic``, used by every result writer and the unit cache) a light import.
_RECORDINGS = ("Labels", "LeafTable", "Recordings", "RecordingsError", "check_features",
               "default_feature_names", "read_labels", "read_leaf_table", "read_recordings",
               "write_labels", "write_leaves", "write_recordings")


def __getattr__(name: str) -> Any:
    if name in _RECORDINGS:
        from hrcjax.io import recordings  # lazy: keeps ``import hrcjax.io`` light (see above)

        return getattr(recordings, name)
    raise AttributeError(f"module 'hrcjax.io' has no attribute {name!r}")


__all__ = [
    "Labels",
    "LeafTable",
    "Recordings",
    "RecordingsError",
    "atomic_open",
    "atomic_write",
    "check_features",
    "default_feature_names",
    "read_labels",
    "read_leaf_table",
    "read_recordings",
    "write_labels",
    "write_leaves",
    "write_recordings",
]
