"""Shared parsing and checks of the CSV files: recordings (long format), labels and leaves.

Every check raises :class:`~hrcjax.io.recording_types.RecordingsError` naming the file, the line
and the column (``docs/file_formats.md``). Used by :mod:`hrcjax.io.observation_readers` and
:mod:`hrcjax.io.step_readers`; nothing here is public.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hrcjax.io.recording_types import PathLike, Recordings, RecordingsError

__all__: list[str] = []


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
    # ASCII digits only: str.isdigit also accepts '²' and '٣', which int() refuses or reads.
    ascii_only = np.char.str_len(np.char.encode(s, "utf-8")) == np.char.str_len(s)
    ok = np.char.isdigit(s) & ascii_only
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
