"""Reading observation sequences: NPZ arrays and long-format CSV (thesis Secs 4.1.3, 4.2.3).

:func:`read_recordings` picks the format by the file's ending and checks everything (shapes,
0/1 values, prefix masks, unique names), naming the array and index (NPZ) or line and column
(CSV) of a problem; :func:`check_features` matches the features to a model's.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hrcjax.io.csv_tables import (
    _binary,
    _check_header,
    _fail,
    _group,
    _ids,
    _need_rows,
    _read_csv,
    _steps,
)
from hrcjax.io.npz import open_archive, read_member_array
from hrcjax.io.recording_types import (
    PathLike,
    Recordings,
    RecordingsError,
    default_feature_names,
)

__all__ = ["read_recordings", "check_features"]

_NPZ_KEYS = ("obs", "mask", "feature_names", "recordings")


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


def _npz_dtype(dtype: np.dtype) -> bool:
    """The dtypes a recordings NPZ may hold: bool, integers, floats, strings (no objects)."""
    return dtype.kind in "biufU"


def _read_npz(path: Path) -> Recordings:
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")

    def fail(msg: str) -> RecordingsError:
        return RecordingsError(f"{path}: {msg}")

    with open_archive(path, fail) as z:
        members = z.namelist()
        odd = [m for m in members if not m.endswith(".npy")]
        names = [m[:-4] for m in members if m.endswith(".npy")]
        unknown = [k for k in names if k not in _NPZ_KEYS] + odd
        if unknown:
            raise RecordingsError(f"{path}: unexpected array {unknown[0]!r}; an NPZ "
                                  f"recordings file holds {', '.join(_NPZ_KEYS)}")
        if "obs" not in names:
            raise RecordingsError(f"{path}: no array 'obs' (arrays: {', '.join(names)})")
        arrays = {k: read_member_array(z, f"{k}.npy", f"array {k!r}", fail, _npz_dtype)
                  for k in names}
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
