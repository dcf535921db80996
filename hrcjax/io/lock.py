"""One writer per output folder: the lock that ``hrcjax sweep`` and ``hrcjax reproduce`` hold
on their ``--out`` folder while they compute and write into it. Infrastructure; it implements
no thesis section.

The lock is an advisory ``fcntl.flock`` on the file ``<folder>/.hrcjax.lock``, which also
records the holder's process id and command while it is held (it is emptied on release, so
that a finished run leaves the same bytes behind as any other). The operating system releases
the lock when the holder ends, however it ends (a crash or SIGKILL included), so a stale lock
file never blocks a later run. A second writer is refused with :class:`FolderLockedError`,
naming the folder and the holder's pid, or, with ``wait=True``, waits until the folder is
free. Locks are per open file:
a second :func:`lock_folder` on the same folder in the same process is refused too. On a
system without ``fcntl`` (Windows) no lock is taken.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = ["LOCK_NAME", "FolderLockedError", "lock_folder", "lock_holder"]

LOCK_NAME = ".hrcjax.lock"


class FolderLockedError(OSError):
    """Another process holds the output folder's lock (the message names the folder and the
    holder's pid)."""

    def __init__(self, message: str, folder: Path, holder: str) -> None:
        super().__init__(message)
        self.folder, self.holder = folder, holder

    def __str__(self) -> str:
        return str(self.args[0])


def lock_holder(folder: str | os.PathLike[str]) -> str:
    """What the lock file of ``folder`` says of its last holder (``"pid 123 (hrcjax sweep
    x.yaml)"``), or ``"an unknown process"``."""
    try:
        text = (Path(folder) / LOCK_NAME).read_text(encoding="utf-8", errors="replace").strip()
    except OSError:
        text = ""
    pid, _, what = text.partition(" ")
    if not pid.isdigit():
        return "an unknown process"
    return f"pid {pid}" + (f" ({what})" if what else "")


@contextlib.contextmanager
def lock_folder(folder: str | os.PathLike[str], what: str = "hrcjax",
                wait: bool = False) -> Iterator[Path]:
    """Holds the write lock of ``folder`` (created if missing) for the ``with`` block.

    Args:
        folder: the output folder.
        what: the holder's command, recorded for the message of a refused second writer.
        wait: wait for the holder to finish instead of refusing (a line on standard error
            says whom it waits for).

    Yields:
        The lock file's path.

    Raises:
        FolderLockedError: ``"<folder>: another hrcjax process, pid N (<what>), is writing
            into this folder; ..."`` when the lock is held and ``wait`` is False.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    if fcntl is None:  # pragma: no cover - not on POSIX
        yield path
        return
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = lock_holder(out)
            if not wait:
                raise FolderLockedError(
                    f"{out}: another hrcjax process, {holder}, is writing into this folder; "
                    "wait for it to finish (or pass --wait), or choose another --out",
                    out, holder) from None
            print(f"hrcjax: waiting for {holder} to finish writing into {out}",
                  file=sys.stderr, flush=True)
            fcntl.flock(fd, fcntl.LOCK_EX)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {what}\n".encode())
        try:
            yield path
        finally:
            os.ftruncate(fd, 0)  # an empty lock file: reruns leave identical folders
    finally:
        os.close(fd)  # releases the lock
