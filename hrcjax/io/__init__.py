"""Files in and out: atomic writes, and (issue 14) the recording, label and model file formats.

Nothing here is thesis-specific; it is how a researcher's own data enters the library and how
results and fitted models leave it without half-written files.
"""

from hrcjax.io.atomic import atomic_open, atomic_write

__all__ = ["atomic_open", "atomic_write"]
