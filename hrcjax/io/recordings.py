"""Recordings, labels and leaf sequences as files: the way a researcher's own data enters.

Thesis Ch 4 (Secs 4.1.3, 4.2.2-4.2.3) trains the task HMM on unlabelled observation sequences
and the preference model on a few labelled ones; this module reads and writes those sequences.
Host-side NumPy; every reader validates everything and raises :class:`RecordingsError` (a
``ValueError``) naming the file, the line (CSV) or the array and index (NPZ), and the column.
Full specification with examples: ``docs/file_formats.md``.

**Steps.** A recording of ``T`` steps has steps ``1..T``: step ``t`` is observed during the
``t``-th leaf of the task. There is no "before the task" row in the files (the library's row 0,
SPEC §2, is added by the model, not stored).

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
the parallel-tolerant error count (SPEC §4) be computed for recorded data.
"""

from __future__ import annotations

import csv
import io
import os
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from flax import struct

from hrcjax.io.atomic import atomic_open, atomic_write

__all__ = [
    "RecordingsError",
    "Recordings",
    "Labels",
    "default_feature_names",
    "read_recordings",
    "check_features",
    "read_labels",
    "read_leaves",
    "write_recordings",
    "write_labels",
    "write_leaves",
]

PathLike = str | os.PathLike[str]
_NPZ_KEYS = ("obs", "mask", "feature_names", "recordings")


class RecordingsError(ValueError):
    """Raised for a bad recordings, labels or leaves file, or data that does not match a model."""


class Recordings(struct.PyTreeNode):
    """Observation sequences as read from a file. ``N`` recordings, ``T`` steps (the longest),
    ``D`` features.

    Attributes:
        obs: float32 ``(N, T, D)`` of 0/1; zero at unrecorded steps.
        mask: bool ``(N, T)``, True on recorded steps (a prefix of each row).
        ids: the ``N`` recording ids (static).
        feature_names: the ``D`` feature names, or None when the file names none (an NPZ
            without ``feature_names``) (static).
        source: the file it came from (static; ``""`` if built in memory).
    """

    obs: np.ndarray
    mask: np.ndarray
    ids: tuple[str, ...] = struct.field(pytree_node=False)
    feature_names: tuple[str, ...] | None = struct.field(pytree_node=False, default=None)
    source: str = struct.field(pytree_node=False, default="")

    @property
    def num_recordings(self) -> int:
        return int(self.obs.shape[0])

    @property
    def num_features(self) -> int:
        return int(self.obs.shape[2])

    @property
    def lengths(self) -> np.ndarray:
        """int ``(N,)`` number of recorded steps of each recording."""
        return np.asarray(self.mask).sum(axis=1)


class Labels(struct.PyTreeNode):
    """Behaviour labels aligned with a :class:`Recordings`. ``B`` behaviours.

    Attributes:
        labels: float32 ``(N, T, B)`` of 0/1, zero for unlabelled recordings and unrecorded
            steps.
        labelled: bool ``(N,)``, True for the recordings the labels file names.
        behaviour_names: the ``B`` behaviour names (static).
        source: the labels file (static).
    """

    labels: np.ndarray
    labelled: np.ndarray
    behaviour_names: tuple[str, ...] = struct.field(pytree_node=False)
    source: str = struct.field(pytree_node=False, default="")


def default_feature_names(num_features: int) -> tuple[str, ...]:
    """``("feature_1", ..., "feature_D")``: the column names written for unnamed features."""
    return tuple(f"feature_{j + 1}" for j in range(num_features))


# --------------------------------------------------------------------------------------------
# CSV parsing (shared)


def _fail(path: PathLike, where: str, msg: str) -> RecordingsError:
    return RecordingsError(f"{path}: {where}: {msg}" if where else f"{path}: {msg}")


def _read_csv(path: PathLike) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Header, cells ``(R, C)`` (stripped strings) and the line number of each data row."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f, strict=True)
            rows: list[list[str]] = []
            lines: list[int] = []
            header: list[str] | None = None
            header_line = 0
            for row in reader:
                if not row or all(not c.strip() for c in row):
                    continue  # blank lines
                if header is None:
                    header, header_line = [c.strip() for c in row], reader.line_num
                    continue
                rows.append(row)
                lines.append(reader.line_num)
    except UnicodeDecodeError as e:
        raise RecordingsError(f"{path}: not a UTF-8 text file ({e})") from None
    except csv.Error as e:
        raise RecordingsError(f"{path}: not a valid CSV file ({e})") from None
    if header is None:
        raise RecordingsError(f"{path}: the file is empty (expected a header line)")
    width = len(header)
    bad = [i for i, r in enumerate(rows) if len(r) != width]
    if bad:
        i = bad[0]
        raise _fail(path, f"line {lines[i]}",
                    f"{len(rows[i])} fields, but the header (line {header_line}) has {width}")
    cells = np.char.strip(np.array(rows, dtype=str).reshape(len(rows), width))
    return header, cells, np.asarray(lines, dtype=np.int64)


def _need_rows(path: PathLike, cells: np.ndarray) -> None:
    if cells.shape[0] == 0:
        raise _fail(path, "", "no data rows after the header line")


def _column(path: PathLike, header: Sequence[str], name: str) -> int:
    if name not in header:
        raise _fail(path, "line 1", f"missing column {name!r} (header: {', '.join(header)})")
    return list(header).index(name)


def _check_header(path: PathLike, header: Sequence[str], required: Sequence[str],
                  exact: bool) -> None:
    for j, h in enumerate(header):
        if not h:
            raise _fail(path, "line 1", f"column {j + 1} has an empty name")
    seen: dict[str, int] = {}
    for j, h in enumerate(header):
        if h in seen:
            raise _fail(path, "line 1",
                        f"column {h!r} appears twice (columns {seen[h] + 1} and {j + 1})")
        seen[h] = j
    for name in required:
        _column(path, header, name)
    if exact:
        extra = [h for h in header if h not in required]
        if extra:
            raise _fail(path, "line 1", f"unexpected column {extra[0]!r}; the columns are "
                        f"{', '.join(required)}")


def _steps(path: PathLike, cells: np.ndarray, lines: np.ndarray, col: int) -> np.ndarray:
    """The ``step`` column as int64, checked to be integers >= 1."""
    s = cells[:, col]
    ok = np.char.isdigit(s)
    if not ok.all():
        i = int(np.argmin(ok))
        raise _fail(path, f"line {lines[i]}, column 'step'",
                    f"{str(s[i])!r} is not a step number (an integer >= 1)")
    if (np.char.str_len(s) > 12).any():
        i = int(np.argmax(np.char.str_len(s) > 12))
        raise _fail(path, f"line {lines[i]}, column 'step'", f"step {s[i]} is out of range")
    steps = s.astype(np.int64)
    if (steps < 1).any():
        i = int(np.argmax(steps < 1))
        raise _fail(path, f"line {lines[i]}, column 'step'", "steps start at 1, got 0")
    return steps


def _ids(path: PathLike, cells: np.ndarray, lines: np.ndarray, col: int) -> np.ndarray:
    r = cells[:, col]
    empty = np.char.str_len(r) == 0
    if empty.any():
        i = int(np.argmax(empty))
        raise _fail(path, f"line {lines[i]}, column 'recording'", "empty recording id")
    return r


def _binary(path: PathLike, values: np.ndarray, where: Any) -> np.ndarray:
    """0/1 strings (or numbers equal to 0/1) to float32; ``where(i, j)`` names a bad cell."""
    fast = np.isin(values, ("0", "1"))
    out = np.zeros(values.shape, np.float32)
    out[fast] = values[fast] == "1"
    if fast.all():
        return out
    rest = ~fast  # "1.0" and the like, or errors
    try:
        v = values[rest].astype(np.float64)
        ok = (v == 0.0) | (v == 1.0)
    except ValueError:  # some cell is not a number: find it below
        v, ok = None, None
    if ok is not None and ok.all():
        out[rest] = v
        return out
    for i, j in np.argwhere(rest):  # error path only: the first bad cell in file order
        text = str(values[i, j])
        try:
            x = float(text)
        except ValueError:
            x = None
        if x is None or not (x == 0.0 or x == 1.0):
            what = ("is empty" if not text else "is NaN" if x is not None and x != x
                    else f"{text!r} is not 0 or 1")
            raise _fail(path, where(i, j), f"value {what}; observations are binary")
    raise AssertionError("unreachable")  # pragma: no cover


def _index_of(names: Sequence[str], values: np.ndarray) -> np.ndarray:
    """Position of each of ``values`` (all known) in ``names``, vectorised."""
    arr = np.array(names, dtype=str)
    order = np.argsort(arr, kind="stable")
    return order[np.searchsorted(arr[order], values)].astype(np.int64)


def _group(path: PathLike, ids: np.ndarray, steps: np.ndarray, lines: np.ndarray,
           extra: np.ndarray | None = None, what: str = "step"
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Recording order (first appearance), each row's recording index, and the rows sorted by
    (recording, step[, extra]); duplicate keys raise naming both lines."""
    uniq, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    rec = rank[inverse.reshape(-1)]
    keys = (steps, rec) if extra is None else (extra, steps, rec)
    srt = np.lexsort(keys)
    same = (rec[srt][1:] == rec[srt][:-1]) & (steps[srt][1:] == steps[srt][:-1])
    if extra is not None:
        same &= extra[srt][1:] == extra[srt][:-1]
    if same.any():
        pairs = np.stack([srt[:-1][same], srt[1:][same]], axis=1)
        later = pairs.max(axis=1)
        k = int(np.argmin(lines[later]))  # the earliest line that repeats an earlier one
        a, b = sorted(pairs[k], key=lambda i: lines[i])
        key = f"recording {str(ids[b])!r}, step {steps[b]}"
        if extra is not None:
            key += f", {what} {str(extra[b])!r}"
        raise _fail(path, f"line {lines[b]}", f"repeats line {lines[a]} ({key})")
    return uniq[order], rec, srt


# --------------------------------------------------------------------------------------------
# Observations


def read_recordings(path: PathLike, *, feature_names: Sequence[str] | None = None,
                    num_features: int | None = None) -> Recordings:
    """Reads observation sequences from a ``.npz`` or ``.csv`` file (formats in the module
    docstring).

    Args:
        path: the file; its ending picks the format.
        feature_names: if given, the features must be these (e.g. a model's); CSV columns in
            another order are put in this order (:func:`check_features`).
        num_features: if given (and ``feature_names`` is not), the feature count must be this.

    Returns:
        A :class:`Recordings`.

    Raises:
        RecordingsError: for anything wrong with the file, naming the line / index and column.
        FileNotFoundError: when there is no such file.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".npz":
        rec = _read_npz(p)
    elif suffix == ".csv":
        rec = _read_obs_csv(p)
    else:
        raise RecordingsError(f"{p}: unknown recordings format {p.suffix!r}; use .npz or .csv")
    if feature_names is not None or num_features is not None:
        rec = check_features(rec, feature_names, num_features=num_features)
    return rec


def _read_npz(path: Path) -> Recordings:
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            names = list(z.files)
            unknown = [k for k in names if k not in _NPZ_KEYS]
            if unknown:
                raise RecordingsError(f"{path}: unexpected array {unknown[0]!r}; an NPZ "
                                      f"recordings file holds {', '.join(_NPZ_KEYS)}")
            if "obs" not in names:
                raise RecordingsError(f"{path}: no array 'obs' (arrays: {', '.join(names)})")
            arrays = {}
            for k in names:
                try:
                    arrays[k] = z[k]
                except ValueError as e:  # pickled object arrays
                    raise RecordingsError(f"{path}: array {k!r} cannot be read ({e})") from None
    except RecordingsError:
        raise
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as e:
        raise RecordingsError(f"{path}: not an NPZ file ({e})") from None
    obs = arrays["obs"]
    if obs.ndim != 3:
        raise RecordingsError(f"{path}: array 'obs' must be (N, T, D), got shape {obs.shape}")
    if 0 in obs.shape:
        raise RecordingsError(f"{path}: array 'obs' is empty (shape {obs.shape})")
    if not (obs.dtype == bool or np.issubdtype(obs.dtype, np.integer)
            or np.issubdtype(obs.dtype, np.floating)):
        raise RecordingsError(f"{path}: array 'obs' must be bool, integer or float, "
                              f"got {obs.dtype}")
    n, t, d = obs.shape
    ids = _npz_names(path, arrays, "recordings", n, tuple(str(i) for i in range(n)))
    feats = _npz_names(path, arrays, "feature_names", d, None)
    fnames = feats or default_feature_names(d)
    if "mask" in arrays:
        mask = arrays["mask"]
        if mask.shape != (n, t):
            raise RecordingsError(f"{path}: array 'mask' must have shape (N, T) = {(n, t)} "
                                  f"like 'obs', got {mask.shape}")
        if mask.dtype != bool:
            if not (np.issubdtype(mask.dtype, np.integer)
                    or np.issubdtype(mask.dtype, np.floating)):
                raise RecordingsError(f"{path}: array 'mask' must be bool or 0/1, "
                                      f"got {mask.dtype}")
            bad = ~np.isin(mask, (0, 1))
            if bad.any():
                i, j = np.argwhere(bad)[0]
                raise RecordingsError(
                    f"{path}: array 'mask' index [{i}, {j}] (recording {str(ids[i])!r}, step "
                    f"{j + 1}): value {mask[i, j].item()!r} is not 0/1 or bool")
            mask = mask == 1
        gap = mask[:, 1:] & ~mask[:, :-1]
        if gap.any():
            i, j = np.argwhere(gap)[0]
            raise RecordingsError(
                f"{path}: array 'mask' index [{i}, {j + 1}] (recording {str(ids[i])!r}): step "
                f"{j + 2} is recorded after unrecorded step {j + 1}; a recording's steps "
                "must come first, without gaps")
        if not mask[:, 0].all():
            i = int(np.argmin(mask[:, 0]))
            raise RecordingsError(f"{path}: array 'mask' index [{i}] (recording {str(ids[i])!r}): "
                                  "no recorded step (the row is all False)")
    else:
        mask = np.ones((n, t), bool)
    values = np.where(mask[..., None], obs, 0)
    if np.issubdtype(values.dtype, np.floating):
        nan = np.isnan(values)
        if nan.any():
            i, j, k = np.argwhere(nan)[0]
            raise RecordingsError(
                f"{path}: array 'obs' index [{i}, {j}, {k}] (recording {str(ids[i])!r}, step "
                f"{j + 1}, column {fnames[k]!r}): value is NaN at a recorded step")
    bad = (values != 0) & (values != 1)
    if bad.any():
        i, j, k = np.argwhere(bad)[0]
        raise RecordingsError(
            f"{path}: array 'obs' index [{i}, {j}, {k}] (recording {str(ids[i])!r}, step {j + 1}, "
            f"column {fnames[k]!r}): value {values[i, j, k].item()!r} is not 0 or 1; observations "
            "are binary")
    return Recordings(obs=values.astype(np.float32), mask=mask, ids=ids, feature_names=feats,
                      source=str(path))


def _npz_names(path: Path, arrays: dict[str, np.ndarray], key: str, size: int,
               default: tuple[str, ...] | None) -> tuple[str, ...] | None:
    if key not in arrays:
        return default
    a = arrays[key]
    what = "N" if key == "recordings" else "D"
    if a.ndim != 1 or a.shape[0] != size:
        raise RecordingsError(f"{path}: array {key!r} must have shape ({what},) = ({size},), "
                              f"got {a.shape}")
    if not np.issubdtype(a.dtype, np.str_):
        raise RecordingsError(f"{path}: array {key!r} must hold strings, got {a.dtype}")
    names = tuple(str(x).strip() for x in a)
    for i, x in enumerate(names):
        if not x:
            raise RecordingsError(f"{path}: array {key!r} index [{i}]: empty name")
    seen: dict[str, int] = {}
    for i, x in enumerate(names):
        if x in seen:
            raise RecordingsError(f"{path}: array {key!r} index [{i}]: {x!r} repeats index "
                                  f"[{seen[x]}]")
        seen[x] = i
    return names


def _read_obs_csv(path: Path) -> Recordings:
    header, cells, lines = _read_csv(path)
    _check_header(path, header, (), exact=False)
    if header[:2] != ["recording", "step"]:
        raise _fail(path, "line 1", "the first two columns must be 'recording' and 'step', "
                    f"got {', '.join(header[:2])}")
    feats = tuple(header[2:])
    if not feats:
        raise _fail(path, "line 1", "no feature columns after 'recording' and 'step'")
    _need_rows(path, cells)
    ids = _ids(path, cells, lines, 0)
    steps = _steps(path, cells, lines, 1)
    values = _binary(path, cells[:, 2:],
                     lambda i, j: f"line {lines[i]}, column {feats[j]!r}")
    order, rec, srt = _group(path, ids, steps, lines)
    # Sorted by (recording, step) and free of duplicates: step k of a recording must be at
    # its k-th row.
    start = np.searchsorted(rec[srt], np.arange(order.size))
    expected = np.arange(srt.size) - start[rec[srt]] + 1
    gap = steps[srt] != expected
    if gap.any():
        i = srt[int(np.argmax(gap))]
        k = int(expected[int(np.argmax(gap))])
        raise _fail(path, f"line {lines[i]}, column 'step'",
                    f"recording {str(ids[i])!r} has step {steps[i]} but no step {k}; a recording's "
                    "steps must be 1, 2, ... without gaps")
    n, d = order.size, len(feats)
    lengths = np.bincount(rec, minlength=n)
    t = int(lengths.max())
    obs = np.zeros((n, t, d), np.float32)
    obs[rec, steps - 1] = values
    mask = np.arange(t)[None, :] < lengths[:, None]
    return Recordings(obs=obs, mask=mask, ids=tuple(str(x) for x in order), feature_names=feats,
                      source=str(path))


def check_features(rec: Recordings, feature_names: Sequence[str] | None = None, *,
                   num_features: int | None = None, what: str = "the model") -> Recordings:
    """Checks that ``rec``'s features are ``feature_names`` (or number ``num_features``).

    Named features in another order are reordered to ``feature_names``; recordings without
    names (an NPZ without ``feature_names``) are checked by count only.

    Returns:
        ``rec``, with its feature axis in ``feature_names``'s order.

    Raises:
        RecordingsError: naming the file and the columns that are missing or unexpected.
    """
    src = rec.source or "recordings"
    where = "line 1" if src.lower().endswith(".csv") else "array 'obs'"
    want = num_features if feature_names is None else len(feature_names)
    if feature_names is None or rec.feature_names is None:
        if want is not None and rec.num_features != want:
            raise RecordingsError(f"{src}: {where}: {rec.num_features} feature columns, but "
                                  f"{what} has {want}")
        return rec
    names = tuple(feature_names)
    if rec.feature_names == names:
        return rec
    missing = [f for f in names if f not in rec.feature_names]
    extra = [f for f in rec.feature_names if f not in names]
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"missing {', '.join(repr(f) for f in missing)}")
        if extra:
            parts.append(f"unexpected {', '.join(repr(f) for f in extra)}")
        raise RecordingsError(f"{src}: {where}: the feature columns do not match {what}'s "
                              f"({'; '.join(parts)})")
    perm = [rec.feature_names.index(f) for f in names]
    return rec.replace(obs=rec.obs[..., perm], feature_names=names)


# --------------------------------------------------------------------------------------------
# Labels and leaves


def _steps_text(n: int) -> str:
    return f"{n} recorded step" + ("" if n == 1 else "s")


def _align(path: Path, rec: Recordings, cells: np.ndarray, lines: np.ndarray,
           header: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Each row's recording index in ``rec`` and step (checked against the recording's length)."""
    ids = _ids(path, cells, lines, _column(path, header, "recording"))
    steps = _steps(path, cells, lines, _column(path, header, "step"))
    known = {r: i for i, r in enumerate(rec.ids)}
    uniq, inverse = np.unique(ids, return_inverse=True)
    missing = [u for u in uniq if u not in known]
    if missing:
        i = int(np.argmax(np.isin(ids, missing)))
        shown = ", ".join(repr(x) for x in rec.ids[:5]) + (", ..." if len(rec.ids) > 5 else "")
        raise _fail(path, f"line {lines[i]}, column 'recording'",
                    f"recording {str(ids[i])!r} is not in {rec.source or 'the recordings'} "
                    f"(recordings: {shown})")
    idx = np.array([known[u] for u in uniq], np.int64)[inverse.reshape(-1)]
    lengths = rec.lengths
    beyond = steps > lengths[idx]
    if beyond.any():
        i = int(np.argmax(beyond))
        raise _fail(path, f"line {lines[i]}, column 'step'",
                    f"step {steps[i]} is beyond recording {str(ids[i])!r}, which has "
                    f"{_steps_text(lengths[idx[i]])} in {rec.source or 'the recordings'}")
    return idx, steps


def _read_step_csv(p: Path, what: str, column: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """A ``recording, step, <column>`` CSV (labels, leaves): suffix, header and rows checked."""
    if p.suffix.lower() != ".csv":
        raise RecordingsError(f"{p}: {what} files are CSV (.csv), got {p.suffix!r}")
    header, cells, lines = _read_csv(p)
    _check_header(p, header, ("recording", "step", column), exact=True)
    _need_rows(p, cells)
    return header, cells, lines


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


def read_leaves(path: PathLike, recordings: Recordings, task: Any) -> np.ndarray:
    """Reads a leaves CSV: which leaf of ``task`` each recorded step was.

    Every recorded step of every recording must have exactly one row, and each leaf must be one
    the task allows at that point of its recording (:func:`hrcjax.tasks.htm.enabled_mask`).

    Returns:
        int32 ``(N, T)`` leaf indices (``task.leaf_names``), ``-1`` at unrecorded steps.
    """
    from hrcjax.support.decisions import prefix_done
    from hrcjax.tasks.htm import enabled_mask

    p = Path(path)
    header, cells, lines = _read_step_csv(p, "leaves", "leaf")
    col = _column(p, header, "leaf")
    leaf = cells[:, col]
    known = np.isin(leaf, np.array(task.leaf_names, dtype=str))
    if not known.all():
        i = int(np.argmin(known))
        raise _fail(p, f"line {lines[i]}, column 'leaf'",
                    f"task {task.name!r} has no leaf {str(leaf[i])!r}")
    idx, steps = _align(p, recordings, cells, lines, header)
    _group(p, cells[:, _column(p, header, "recording")], steps, lines)
    n, t = recordings.mask.shape
    leaves = np.full((n, t), -1, np.int32)
    leaves[idx, steps - 1] = _index_of(task.leaf_names, leaf)
    row = np.full((n, t), -1, np.int64)
    row[idx, steps - 1] = np.arange(idx.size)
    missing = recordings.mask & (leaves < 0)
    if missing.any():
        i, j = np.argwhere(missing)[0]
        raise _fail(p, "", f"recording {recordings.ids[i]!r} has no row for step {j + 1}; "
                    "every recorded step needs its leaf")
    mask = recordings.mask
    allowed = np.asarray(enabled_mask(task, prefix_done(leaves, mask, task.num_leaves)))
    ok = np.take_along_axis(allowed, np.clip(leaves, 0, None)[..., None], axis=2)[..., 0]
    bad = mask & ~ok
    if bad.any():
        i, j = np.argwhere(bad)[0]
        r = row[i, j]
        could = [nm for nm, a in zip(task.leaf_names, allowed[i, j], strict=True) if a]
        raise _fail(p, f"line {lines[r]}, column 'leaf'",
                    f"leaf {str(leaf[r])!r} cannot come at step {j + 1} of recording "
                    f"{recordings.ids[i]!r} in task {task.name!r} (it allows: "
                    f"{', '.join(could) or 'nothing, the task is finished'})")
    return leaves


# --------------------------------------------------------------------------------------------
# Writers


def _check_ids(ids: Sequence[str] | None, n: int) -> tuple[str, ...]:
    if ids is None:
        return tuple(str(i) for i in range(n))
    ids = tuple(str(x) for x in ids)
    if len(ids) != n or len(set(ids)) != n or any(not x.strip() or x != x.strip() for x in ids):
        raise ValueError(f"ids must be {n} unique, non-empty names without surrounding spaces")
    return ids


def _check_mask(mask: Any, shape: tuple[int, int], name: str = "mask") -> np.ndarray:
    if mask is None:
        return np.ones(shape, bool)
    m = np.asarray(mask)
    if m.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {m.shape}")
    m = m.astype(bool)
    if (m[:, 1:] & ~m[:, :-1]).any() or not m[:, 0].all():
        raise ValueError(f"{name} must mark a non-empty prefix of every row")
    return m


def _check_binary(x: np.ndarray, mask: np.ndarray, name: str) -> None:
    v = np.where(mask[..., None], x, 0)
    bad = ~np.isin(v, (0, 1))
    if bad.any():
        raise ValueError(f"{name} must be 0/1 at recorded steps; index "
                         f"{tuple(int(i) for i in np.argwhere(bad)[0])} is {v[bad][0].item()!r}")


def write_recordings(path: PathLike, obs: Any, mask: Any = None, *,
                     feature_names: Sequence[str] | None = None,
                     ids: Sequence[str] | None = None) -> None:
    """Writes observation sequences as ``.npz`` or ``.csv`` (by ``path``'s ending), atomically.

    Args:
        path: the file.
        obs: ``(N, T, D)`` 0/1 (steps ``1..T``, no "before the task" row).
        mask: ``(N, T)`` prefix mask of recorded steps (default: all recorded).
        feature_names: ``D`` names (CSV default ``feature_1..``; NPZ stores them if given).
        ids: ``N`` recording ids (default ``"0".."N-1"``).
    """
    x = np.asarray(obs)
    if x.ndim != 3 or 0 in x.shape:
        raise ValueError(f"obs must be a non-empty (N, T, D) array, got shape {x.shape}")
    n, t, d = x.shape
    m = _check_mask(mask, (n, t))
    _check_binary(x, m, "obs")
    rid = _check_ids(ids, n)
    if feature_names is not None:
        feature_names = tuple(str(f) for f in feature_names)
        if (len(feature_names) != d or len(set(feature_names)) != d
                or any(not f.strip() for f in feature_names)
                or {"recording", "step"} & set(feature_names)):
            raise ValueError(f"feature_names must be {d} unique, non-empty names other than "
                             "'recording' and 'step'")
    p = Path(path)
    suffix = p.suffix.lower()
    values = np.where(m[..., None], x, 0).astype(np.uint8)
    if suffix == ".npz":
        arrays: dict[str, np.ndarray] = {"obs": values, "mask": m,
                                         "recordings": np.array(rid, dtype=str)}
        if feature_names is not None:
            arrays["feature_names"] = np.array(feature_names, dtype=str)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write(p, buf.getvalue())
    elif suffix == ".csv":
        names = feature_names or default_feature_names(d)
        nn, tt = np.nonzero(m)
        table = np.column_stack([np.array(rid, dtype=object)[nn], (tt + 1).astype(str),
                                 values[nn, tt].astype(str)])
        with atomic_open(p, "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["recording", "step", *names])
            w.writerows(table.tolist())
    else:
        raise ValueError(f"unknown recordings format {p.suffix!r} for {p}; use .npz or .csv")


def write_labels(path: PathLike, labels: Any, mask: Any, behaviour_names: Sequence[str], *,
                 ids: Sequence[str] | None = None, labelled: Any = None) -> None:
    """Writes a labels CSV (one row per behaviour on), atomically.

    Args:
        path: the ``.csv`` file.
        labels: ``(N, T, B)`` 0/1 (steps ``1..T``).
        mask: ``(N, T)`` recorded steps (None: all).
        behaviour_names: the ``B`` behaviour names.
        ids: recording ids (default ``"0".."N-1"``).
        labelled: bool ``(N,)`` recordings to write (default all). A labelled recording with
            nothing on gets one row with an empty behaviour, so that it still reads as labelled.
    """
    y = np.asarray(labels)
    if y.ndim != 3 or 0 in y.shape[:2]:
        raise ValueError(f"labels must be a non-empty (N, T, B) array, got shape {y.shape}")
    n, t, b = y.shape
    names = tuple(str(x) for x in behaviour_names)
    if len(names) != b or len(set(names)) != b or any(not x.strip() for x in names):
        raise ValueError(f"behaviour_names must be {b} unique, non-empty names")
    m = _check_mask(mask, (n, t))
    _check_binary(y, m, "labels")
    rid = _check_ids(ids, n)
    lab = np.ones(n, bool) if labelled is None else np.asarray(labelled, bool)
    if lab.shape != (n,):
        raise ValueError(f"labelled must have shape ({n},), got {lab.shape}")
    on = (np.where(m[..., None], y, 0) == 1) & lab[:, None, None]
    nn, tt, bb = np.nonzero(on)
    rows = list(zip(nn.tolist(), (tt + 1).tolist(), [names[j] for j in bb], strict=True))
    empty = lab & ~on.any(axis=(1, 2))
    rows += [(int(i), 1, "") for i in np.nonzero(empty)[0]]
    rows.sort(key=lambda r: (r[0], r[1]))  # stable: behaviours stay in their order
    if not rows:
        raise ValueError("no labelled recording to write")
    _write_step_csv(path, "labels", "behaviour", [(rid[i], s, name) for i, s, name in rows])


def _write_step_csv(path: PathLike, what: str, column: str, rows: Sequence[Sequence[Any]]) -> None:
    """Writes a ``recording, step, <column>`` CSV atomically (the readers' format)."""
    p = Path(path)
    if p.suffix.lower() != ".csv":
        raise ValueError(f"{what} files are CSV (.csv), got {p}")
    with atomic_open(p, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["recording", "step", column])
        w.writerows(rows)


def write_leaves(path: PathLike, leaves: Any, mask: Any, leaf_names: Sequence[str], *,
                 ids: Sequence[str] | None = None) -> None:
    """Writes a leaves CSV (one row per recorded step), atomically.

    Args:
        path: the ``.csv`` file.
        leaves: int ``(N, T)`` leaf indices into ``leaf_names`` (``-1`` where not recorded).
        mask: ``(N, T)`` recorded steps (None: all).
        leaf_names: the task's leaf names.
        ids: recording ids (default ``"0".."N-1"``).
    """
    lv = np.asarray(leaves)
    if lv.ndim != 2 or 0 in lv.shape:
        raise ValueError(f"leaves must be a non-empty (N, T) array, got shape {lv.shape}")
    n, t = lv.shape
    m = _check_mask(mask, (n, t))
    if ((lv < 0) | (lv >= len(leaf_names)))[m].any():
        raise ValueError(f"leaves must index leaf_names (0..{len(leaf_names) - 1}) at recorded "
                         "steps")
    rid = _check_ids(ids, n)
    nn, tt = np.nonzero(m)
    names = np.array(leaf_names, dtype=object)
    table = np.column_stack([np.array(rid, dtype=object)[nn], (tt + 1).astype(str),
                             names[lv[nn, tt]]])
    _write_step_csv(path, "leaves", "leaf", table.tolist())
