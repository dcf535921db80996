"""Resumable sweeps: work split into named units, each cached on disk when finished.

A sweep (e.g. one K x run block per unit) calls :func:`run_units` with the ids of its units, a
function computing one unit's arrays, and a :class:`UnitStore` over its output folder. Every
finished unit is written atomically (:mod:`hrcjax.io.atomic`) to ``<out>/.units/`` as an
uncompressed ``.npz``; rerunning the same command loads those and computes only the rest, so
the final result files built from all units come out byte-identical to an uninterrupted run's.

* ``<out>/.units/manifest.json`` records the config's digest (the caller's hash of everything
  that determines the units' values). A store opened with another digest refuses to mix old
  units with new ones (:class:`StaleUnitsError`) unless ``fresh=True`` (``--fresh``), which
  discards them.
* SIGINT / SIGTERM during :func:`run_units` (:class:`StopRequest`) stop the sweep after the
  unit in progress is saved, raising :class:`Interrupted`, whose message names what is kept; a
  second Ctrl-C aborts at once.
* A tqdm bar with ETA over the units goes to stderr when it is a TTY (not with ``quiet``).
* In a distributed run only process 0 passes ``writer=True``; the ``agree`` callback of
  :func:`run_units` makes every process stop at the same unit.

Unit files are deterministic (fixed zip timestamps, arrays in the order given), hold the unit's
id and the digest besides its arrays, and a file that cannot be read back completely (a bad zip,
a truncated file, another id or digest) counts as not finished: it is recomputed, not an error.
Nothing here implements a thesis section.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import signal
import sys
import threading
import zipfile
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
from tqdm import tqdm

from hrcjax.io.atomic import atomic_open, atomic_write

__all__ = ["FORMAT_VERSION", "UNITS_DIR", "Interrupted", "StaleUnitsError", "StopRequest",
           "UnitStore", "run_units"]

UNITS_DIR = ".units"
FORMAT_VERSION = 1

_MANIFEST = "manifest.json"
_PREFIX = "unit-"
_SUFFIX = ".npz"
_ID_KEY = "__unit__"          # reserved array names inside a unit file
_DIGEST_KEY = "__digest__"
_RESERVED = (_ID_KEY, _DIGEST_KEY)
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)   # fixed member timestamps: same arrays, same bytes
_SLUG_MAX = 64
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
_STOP_MESSAGE = "stopping after the current unit (Ctrl-C again to abort)"


def _short(digest: str | None) -> str:
    return "?" if digest is None else str(digest)[:12]


class StaleUnitsError(RuntimeError):
    """The cache in ``<out>/.units`` was made by a different config (digest) or cache format.

    Attributes:
        folder: the cache folder.
        found: the digest recorded there (``None`` when the manifest is unreadable).
        found_format: the cache format recorded there (``None`` when unreadable).
        digest: this run's digest.
        count: how many unit files the folder holds.
    """

    def __init__(self, folder: Path, found: str | None, digest: str, count: int,
                 found_format: Any = FORMAT_VERSION) -> None:
        self.folder, self.found, self.digest, self.count = folder, found, digest, count
        self.found_format = found_format
        if found is None and found_format is None:
            what = "its manifest is unreadable"
        elif found_format != FORMAT_VERSION:
            what = f"cache format {found_format!r}, this version writes {FORMAT_VERSION}"
        else:
            what = f"config digest {_short(found)}, this run's is {_short(digest)}"
        super().__init__(
            f"{folder} holds {count} unit(s) from a different config ({what}); rerun with "
            f"--fresh to discard them (or use another --out)")


class Interrupted(RuntimeError):
    """:func:`run_units` stopped on request (SIGINT/SIGTERM or ``agree``) after saving a unit.

    Attributes:
        folder: the cache folder (``<out>/.units``).
        kept: ids of the units finished and stored, in the sweep's order.
        remaining: ids of the units still to compute, in the sweep's order.
    """

    def __init__(self, folder: Path, kept: list[str], remaining: list[str],
                 last: str | None) -> None:
        self.folder, self.kept, self.remaining = folder, kept, remaining
        where = "before the first unit" if last is None else f"after unit {last!r}"
        total = len(kept) + len(remaining)
        super().__init__(f"stopped {where}: {len(kept)} of {total} units kept in {folder}; "
                         f"rerun the same command to resume")


class StopRequest:
    """Context manager turning SIGINT / SIGTERM into a request to stop after the current unit.

    While active, the first SIGINT or SIGTERM sets ``requested`` and prints one line to
    stderr; a second SIGINT raises :class:`KeyboardInterrupt` at once. The previous handlers are
    restored on exit. Outside the main thread nothing is installed (``requested`` stays False).
    Nested inside another active ``StopRequest``, it starts with the outer one's
    ``requested`` and passes a request on to it, so a caller wrapping several sweeps in its
    own ``StopRequest`` still sees a stop that arrived during one of them.
    """

    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested: bool = False
        self._previous: dict[int, Any] = {}
        self._outer: StopRequest | None = None

    def _request(self) -> None:
        self.requested = True
        if self._outer is not None:
            self._outer._request()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            return
        self._request()
        print(_STOP_MESSAGE, file=sys.stderr, flush=True)

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is not threading.main_thread():
            return self
        current = signal.getsignal(signal.SIGINT)
        owner = getattr(current, "__self__", None)
        if isinstance(owner, StopRequest):
            self._outer = owner
            self.requested = owner.requested
        for sig in self._SIGNALS:
            try:
                self._previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main interpreter's main thread
                break
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, signal.SIG_DFL if previous is None else previous)
        self._previous.clear()
        self._outer = None


def _check_id(unit: object) -> str:
    if not isinstance(unit, str):
        raise TypeError(f"unit ids must be strings, got {type(unit).__name__}: {unit!r}")
    if not unit:
        raise ValueError("unit ids must be non-empty strings")
    return unit


def _file_name(unit: str) -> str:
    """A safe, collision-free file name: a readable slug plus the sha1 of the exact id."""
    raw = unit.encode("utf-8", "surrogatepass")
    slug = _UNSAFE.sub("_", unit)[:_SLUG_MAX]
    return f"{_PREFIX}{slug}-{hashlib.sha1(raw).hexdigest()[:16]}{_SUFFIX}"


def _as_arrays(unit: str, arrays: Mapping[str, Any]) -> dict[str, np.ndarray]:
    if not isinstance(arrays, Mapping):
        raise TypeError(f"unit {unit!r}: expected a mapping of name -> array, "
                        f"got {type(arrays).__name__}")
    out: dict[str, np.ndarray] = {}
    for key, value in arrays.items():
        if not isinstance(key, str):
            raise TypeError(f"unit {unit!r}: array names must be strings, got {key!r}")
        if key in _RESERVED:
            raise ValueError(f"unit {unit!r}: array name {key!r} is reserved")
        arr = np.asarray(value)
        if arr.dtype.hasobject:
            raise ValueError(f"unit {unit!r}: array {key!r} has dtype {arr.dtype}; unit files "
                             f"hold numeric, boolean or string arrays only")
        out[key] = arr
    return out


class UnitStore:
    """The cache of finished units in ``<out_dir>/.units`` for one config digest.

    Args:
        out_dir: the sweep's output folder (created, with the cache, when ``writer``).
        digest: a hash of everything that determines the units' values.
        fresh: discard every unit already in the folder and start over (``--fresh``); without
            it, a folder made under another digest (or cache format) raises
            :class:`StaleUnitsError`.
        writer: False for the non-zero processes of a distributed run: nothing is ever written
            or deleted, units are only read (and, with ``fresh``, none read from before).
        meta: JSON-serialisable information recorded in the manifest of a new cache.

    Attributes:
        root: the cache folder, ``<out_dir>/.units``.
    """

    def __init__(self, out_dir: str | os.PathLike[str], digest: str, *, fresh: bool = False,
                 writer: bool = True, meta: Mapping[str, Any] | None = None) -> None:
        if not isinstance(digest, str) or not digest:
            raise ValueError(f"digest must be a non-empty string, got {digest!r}")
        self.root: Path = Path(out_dir) / UNITS_DIR
        self.digest = digest
        self.writer = writer
        self._fresh = fresh
        self._saved: set[str] = set()   # ids saved through this store (see has())
        manifest = self.root / _MANIFEST
        found: dict[str, Any] | None = None
        if manifest.exists():
            try:
                found = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                found = {}
            if not isinstance(found, dict):
                found = {}
        matches = (found is not None and found.get("format") == FORMAT_VERSION
                   and found.get("digest") == digest)
        if found is not None and not matches and not fresh:
            old = found.get("digest")
            raise StaleUnitsError(self.root, old if isinstance(old, str) else None, digest,
                                  len(self._unit_files()), found.get("format"))
        if not writer:
            return
        if fresh:
            self._discard()
        if fresh or not matches:
            self.root.mkdir(parents=True, exist_ok=True)
            text = json.dumps({"format": FORMAT_VERSION, "digest": digest,
                               "meta": dict(meta) if meta is not None else None},
                              indent=2, sort_keys=True)
            atomic_write(manifest, text + "\n")

    def _unit_files(self) -> list[Path]:
        if not self.root.is_dir():
            return []
        return sorted(p for p in self.root.iterdir()
                      if p.name.startswith(_PREFIX) and p.name.endswith(_SUFFIX))

    def _discard(self) -> None:
        """Deletes the unit files (and temporary files of interrupted writes) this module made.

        Units go before the manifest is rewritten, so a crash half-way leaves the old digest
        recorded and the next run refuses (or discards) again rather than mixing.
        """
        if not self.root.is_dir():
            return
        for p in self.root.iterdir():
            name = p.name
            ours = ((name.startswith(_PREFIX) and name.endswith(_SUFFIX))
                    or (name.startswith(f".{_PREFIX}") and name.endswith(".tmp"))
                    or (name.startswith(f".{_MANIFEST}.") and name.endswith(".tmp")))
            if ours and p.is_file():
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()

    def path(self, unit: str) -> Path:
        """The file that holds (or will hold) ``unit``'s arrays, ``root/unit-<slug>-<hash>.npz``.

        The name is a readable slug of the id plus a hash of the exact id, so distinct ids never
        share a file and no id escapes :attr:`root`. TypeError / ValueError for a bad id.
        """
        return self.root / _file_name(_check_id(unit))

    @staticmethod
    def _read_file(path: Path, digest: str) -> tuple[str, dict[str, np.ndarray]] | None:
        """(unit id, arrays) of a complete unit file made under ``digest``, else None."""
        try:
            data = np.load(path, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):  # a bare .npy
                return None
            with data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
            return None
        unit, found = arrays.pop(_ID_KEY, None), arrays.pop(_DIGEST_KEY, None)
        if unit is None or found is None or unit.shape or found.shape:
            return None
        if unit.dtype.kind != "U" or found.dtype.kind != "U" or str(found) != digest:
            return None
        return str(unit), arrays

    def _read(self, unit: str) -> dict[str, np.ndarray] | None:
        path = self.path(unit)
        if self._fresh and not self.writer and unit not in self._saved:
            return None  # the writer is discarding what was there before
        got = self._read_file(path, self.digest)
        if got is None or got[0] != unit:
            return None
        return got[1]

    def has(self, unit: str) -> bool:
        """Whether ``unit`` is stored completely (a corrupt or foreign file does not count)."""
        return self._read(unit) is not None

    def load(self, unit: str) -> dict[str, np.ndarray]:
        """The arrays stored for ``unit``; KeyError when it is not (completely) stored."""
        arrays = self._read(unit)
        if arrays is None:
            raise KeyError(f"unit {unit!r} is not stored in {self.root}")
        return arrays

    def save(self, unit: str, arrays: Mapping[str, Any]) -> None:
        """Stores ``unit``'s arrays atomically (a no-op, apart from checks, when not writer)."""
        path = self.path(unit)
        checked = _as_arrays(unit, arrays)
        self._saved.add(unit)
        if not self.writer:
            return
        members = {_ID_KEY: np.asarray(unit), _DIGEST_KEY: np.asarray(self.digest), **checked}
        self.root.mkdir(parents=True, exist_ok=True)
        with (atomic_open(path, "wb") as f,
              zipfile.ZipFile(f, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf):
            for key, arr in members.items():
                info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_TIME)
                info.compress_type = zipfile.ZIP_STORED
                with zf.open(info, "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, arr, allow_pickle=False)

    def finished(self) -> set[str]:
        """Ids of every unit stored completely under this store's digest."""
        out = set()
        for path in self._unit_files():
            got = self._read_file(path, self.digest)
            if got is not None and path.name == _file_name(got[0]):
                out.add(got[0])
        if self._fresh and not self.writer:
            out &= self._saved
        return out


def run_units(
    units: Sequence[str],
    compute: Callable[[str], Mapping[str, Any]],
    store: UnitStore,
    *,
    desc: str = "units",
    quiet: bool = False,
    agree: Callable[[bool], bool] | None = None,
    on_unit: Callable[[str, dict[str, np.ndarray]], None] | None = None,
) -> dict[str, dict[str, np.ndarray]]:
    """Every unit's arrays: stored ones loaded, missing ones computed in order and saved.

    Which units to compute is decided once, at the start. After each computed unit it is saved,
    ``on_unit(unit, arrays)`` is called, and then the stop request (SIGINT/SIGTERM while this
    runs, :class:`StopRequest`) is checked: ``agree(flag)``, when given, combines the flag across
    the processes of a distributed run (so that all stop at the same unit) and the sweep stops
    iff it returns True. Stopping raises :class:`Interrupted` -- unless no unit is left, then the
    results are returned. Without ``agree``, a stop already requested when this starts (by an
    enclosing :class:`StopRequest`) stops before the first unit.

    Args:
        units: the unit ids, in the order to compute them (no duplicates).
        compute: returns one unit's arrays (name -> array-like; converted with ``np.asarray``,
            dtype preserved).
        store: the cache.
        desc: the progress bar's label.
        quiet: no progress bar (there is none either when stderr is not a TTY).
        agree: combines the local stop flag across processes (e.g. "any").
        on_unit: called with each computed unit's id and arrays, after it is saved.

    Returns:
        ``{unit: {name: np.ndarray}}`` in the order of ``units``.

    Raises:
        Interrupted: stopped on request; everything computed so far is stored.
        ValueError: duplicate or empty unit ids.
    """
    units = [_check_id(u) for u in units]
    dupes = sorted(u for u, n in Counter(units).items() if n > 1)
    if dupes:
        raise ValueError(f"duplicate unit ids: {dupes}")
    results: dict[str, dict[str, np.ndarray]] = {}
    for unit in units:
        stored = store._read(unit)
        if stored is not None:
            results[unit] = stored
    todo = [u for u in units if u not in results]
    stderr = sys.stderr
    tty = bool(getattr(stderr, "isatty", lambda: False)())
    last: str | None = None
    with (StopRequest() as stop,
          tqdm(total=len(units), initial=len(results), desc=desc, unit="unit", file=stderr,
               disable=quiet or not tty, dynamic_ncols=True) as bar):
        if todo and agree is None and stop.requested:
            _stop(store, units, results, last)
        for i, unit in enumerate(todo):
            arrays = _as_arrays(unit, compute(unit))
            store.save(unit, arrays)
            results[unit] = arrays
            last = unit
            bar.update(1)
            if on_unit is not None:
                on_unit(unit, arrays)
            flag = stop.requested
            if agree is not None:
                flag = bool(agree(flag))
            if flag and i + 1 < len(todo):
                _stop(store, units, results, last)
    return {u: results[u] for u in units}


def _stop(store: UnitStore, units: list[str], results: Mapping[str, Any],
          last: str | None) -> None:
    kept = [u for u in units if u in results]
    remaining = [u for u in units if u not in results]
    raise Interrupted(store.root, kept, remaining, last)
