"""Files in and out: atomic writes, and (issue 14) the recording, label and model file formats.

Nothing here is thesis-specific; it is how a researcher's own data enters the library and how
results and fitted models leave it without half-written files.

* :mod:`hrcjax.io.atomic` -- ``atomic_open`` / ``atomic_write``: a complete file or the old one.
* :mod:`hrcjax.io.recordings` -- observation sequences (NPZ, long CSV), labels (CSV) and leaf
  sequences (CSV) in and out, for the Ch 4 model (Secs 4.1.3, 4.2.3): readers that check
  everything and name the file, line / index and column of a problem (``docs/file_formats.md``).

The model file itself is :mod:`hrcjax.support.model_file`.
"""

from typing import Any

from hrcjax.io.atomic import atomic_open, atomic_write

# The recording readers need JAX / flax; importing them on first use keeps
# ``hrcjax.io.atomic`` (used by every result writer and the unit cache) a light import.
_RECORDINGS = ("Labels", "Recordings", "RecordingsError", "check_features",
               "default_feature_names", "read_labels", "read_leaves", "read_recordings",
               "write_labels", "write_leaves", "write_recordings")


def __getattr__(name: str) -> Any:
    if name in _RECORDINGS:
        from hrcjax.io import recordings

        return getattr(recordings, name)
    raise AttributeError(f"module 'hrcjax.io' has no attribute {name!r}")


__all__ = [
    "Labels",
    "Recordings",
    "RecordingsError",
    "atomic_open",
    "atomic_write",
    "check_features",
    "default_feature_names",
    "read_labels",
    "read_leaves",
    "read_recordings",
    "write_labels",
    "write_leaves",
    "write_recordings",
]
