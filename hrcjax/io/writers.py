"""Writing recordings, labels and leaves files, atomically, in the readers' formats.

What :command:`hrcjax simulate` writes for simulated data (thesis Secs 4.1-4.2), and what a
researcher can use to convert their own data; every writer checks its arrays first and writes
through :func:`hrcjax.io.atomic.atomic_open`, so a failure leaves no partial file.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hrcjax.io.atomic import atomic_open, atomic_write
from hrcjax.io.recording_types import PathLike, default_feature_names

__all__ = ["write_recordings", "write_labels", "write_leaves"]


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
