"""The motion-capture data set of thesis Ch 3 (Secs 3.3-3.4.1): layout, labels, splits, files.

A data set is N trials padded to T steps of the right hand (RH), the left hand (LH) and the
tracked objects (Obj), with a primitive label per step (:class:`MocapDataset`). It comes from
the simulator (:func:`hrcjax.primitives.mocap.simulator.simulate`) or from a user's own
recordings: :func:`load_npz` reads the NPZ layout below, :func:`from_trials` builds a data set
from per-trial arrays of different lengths; both validate what they read. Here too are the
primitive vocabulary (:data:`PRIMITIVES`), the granularity levels of Table 3.1
(:data:`LEVELS`, :func:`level_labels`) and the held-out split of Sec 3.4.1
(:func:`holdout_split`).

NPZ layout (:func:`save_npz` / :func:`load_npz`), N trials padded to T steps:

* ``rh`` (N, T, 3), ``lh`` (N, T, 3), ``obj`` (N, T, C) float: signals (C = 6 here: frame
  xyz, main component xyz; any C >= 1 for real data); values after a trial's end are ignored.
* ``lengths`` (N,) int: valid steps of each trial (1 <= length <= T).
* ``participant`` (N,) int: participant id in [0, P). ``trial`` (N,) int: trial number within
  the participant (optional, default 0..).
* ``labels`` (N, T) int: primitive index into ``primitive_names`` per step, -1 unknown
  (optional; needed only for the window classification experiments).
* ``primitive_names`` (L,) str (optional, default :data:`PRIMITIVES`); ``rate_hz`` scalar.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import jax
import numpy as np
from flax import struct

__all__ = [
    "RATE_HZ",
    "PRIMITIVES",
    "PRIMITIVE_INDEX",
    "SMALL_OBJECTS",
    "BIG_OBJECTS",
    "PICK_UP",
    "GranularityLevel",
    "LEVELS",
    "LEVEL_ORDER",
    "MocapDataset",
    "level_labels",
    "holdout_split",
    "subset",
    "save_npz",
    "load_npz",
    "from_trials",
]

#: Samples per second of the simulator, and of a data set that does not say.
RATE_HZ = 80.0

PRIMITIVES: tuple[str, ...] = (
    "idle",
    "reach",
    "pick_up_peg",
    "pick_up_nut",
    "pick_up_screw",
    "pick_up_screwdriver",
    "pick_up_frame",
    "pick_up_main_component",
    "transport",
    "place",
    "attach",
    "screw_in",
    "release",
)
PRIMITIVE_INDEX = {name: i for i, name in enumerate(PRIMITIVES)}
SMALL_OBJECTS = ("peg", "nut", "screw", "screwdriver")
BIG_OBJECTS = ("frame", "main_component")
PICK_UP = {o: PRIMITIVE_INDEX[f"pick_up_{o}"] for o in SMALL_OBJECTS + BIG_OBJECTS}


@dataclasses.dataclass(frozen=True)
class GranularityLevel:
    """One classification experiment of thesis Table 3.1.

    Attributes:
        name: e.g. ``"intermediate_2"``.
        granularity: ``"low"``, ``"intermediate"`` or ``"high"``.
        coarseness: 0 (low, fine-grained) < 1 (intermediate) < 2 (high, coarse-grained).
        classes: for labels 1, 2, ...: the pick-up primitives (names) of that class; label 0 is
            the rest.
        class_names: names of labels 0, 1, ... (``"rest"`` first).
    """

    name: str
    granularity: str
    coarseness: int
    classes: tuple[tuple[str, ...], ...]
    class_names: tuple[str, ...]

    @property
    def n_classes(self) -> int:
        """Number of classes including the rest (2 or 3)."""
        return len(self.classes) + 1


_SMALL = tuple(f"pick_up_{o}" for o in SMALL_OBJECTS)
_BIG = tuple(f"pick_up_{o}" for o in BIG_OBJECTS)
LEVELS: dict[str, GranularityLevel] = {
    lv.name: lv
    for lv in (
        GranularityLevel("low_2", "low", 0, (("pick_up_screw",),), ("rest", "screws")),
        GranularityLevel(
            "low_3", "low", 0, (("pick_up_screw",), ("pick_up_nut",)), ("rest", "screws", "nuts")
        ),
        GranularityLevel("intermediate_2", "intermediate", 1, (_SMALL,), ("rest", "small")),
        GranularityLevel("high_2", "high", 2, (_SMALL + _BIG,), ("rest", "small_and_big")),
        GranularityLevel("high_3", "high", 2, (_SMALL, _BIG), ("rest", "small", "big")),
    )
}
#: Table 3.2 column order.
LEVEL_ORDER = ("low_2", "low_3", "intermediate_2", "high_2", "high_3")


class MocapDataset(struct.PyTreeNode):
    """N trials padded to T steps (NumPy arrays; see the module docstring for the layout).

    Attributes:
        rh, lh: (N, T, 3) hand signals. obj: (N, T, C) object signals.
        lengths: (N,) int valid steps. participant: (N,) int. trial: (N,) int.
        labels: (N, T) int primitive indices (-1 unknown / padding).
        rate_hz: sampling rate. primitive_names: label vocabulary.
    """

    rh: np.ndarray
    lh: np.ndarray
    obj: np.ndarray
    lengths: np.ndarray
    participant: np.ndarray
    trial: np.ndarray
    labels: np.ndarray
    rate_hz: float = struct.field(pytree_node=False, default=RATE_HZ)
    primitive_names: tuple[str, ...] = struct.field(pytree_node=False, default=PRIMITIVES)

    @property
    def num_trials(self) -> int:
        """N."""
        return int(self.rh.shape[0])

    @property
    def num_participants(self) -> int:
        """Number of distinct participant ids."""
        return int(np.unique(self.participant).size)

    @property
    def mask(self) -> np.ndarray:
        """(N, T) bool, True on valid steps."""
        return np.arange(self.rh.shape[1])[None, :] < self.lengths[:, None]

    def groups(self) -> dict[str, np.ndarray]:
        """The three signal groups of Sec 3.4.2: ``{"RH": rh, "LH": lh, "Obj": obj}``."""
        return {"RH": self.rh, "LH": self.lh, "Obj": self.obj}


# --------------------------------------------------------------------------------------------
# labels, splits, files


def level_labels(labels: np.ndarray, level: str | GranularityLevel,
                 primitive_names: Sequence[str] = PRIMITIVES) -> np.ndarray:
    """Per-step class labels of a granularity level (Table 3.1).

    Args:
        labels: (...,) int primitive indices (-1 unknown).
        level: a key of :data:`LEVELS` or a :class:`GranularityLevel`.
        primitive_names: the vocabulary ``labels`` index into.

    Returns:
        (...,) int: 1, 2 for the level's pick-up classes, 0 for the rest, -1 where unknown.
    """
    lv = _level(level)
    labels = np.asarray(labels)
    table = np.zeros(len(primitive_names), np.int32)
    for c, names in enumerate(lv.classes, start=1):
        for name in names:
            if name not in primitive_names:
                raise ValueError(f"primitive {name!r} of level {lv.name} not in the vocabulary")
            table[list(primitive_names).index(name)] = c
    if labels.size and (labels.max() >= len(primitive_names) or labels.min() < -1):
        raise ValueError("labels must index primitive_names (or be -1)")
    return np.where(labels >= 0, table[np.clip(labels, 0, None)], -1)


def _level(level: str | GranularityLevel) -> GranularityLevel:
    if isinstance(level, GranularityLevel):
        return level
    if level not in LEVELS:
        raise ValueError(f"unknown granularity level {level!r}; known: {sorted(LEVELS)}")
    return LEVELS[level]


def holdout_split(participant: np.ndarray, key: jax.Array | int) -> tuple[np.ndarray, np.ndarray]:
    """One held-out trial per participant, chosen at random (Sec 3.4.1).

    Args:
        participant: (N,) participant id of each trial.
        key: ``jax.random`` key or int seed.

    Returns:
        ``(train_idx, test_idx)`` sorted trial indices; test has one trial per participant
        (a participant with a single trial goes to the test set only).
    """
    participant = np.asarray(participant)
    if participant.ndim != 1 or participant.size == 0:
        raise ValueError("participant must be a non-empty 1-D array")
    if isinstance(key, int | np.integer):
        key = jax.random.key(int(key))
    u = np.asarray(jax.random.uniform(key, participant.shape))
    test = []
    for p in np.unique(participant):
        idx = np.flatnonzero(participant == p)
        test.append(idx[np.argmin(u[idx])])
    test = np.sort(np.asarray(test))
    train = np.setdiff1d(np.arange(participant.size), test)
    return train, test


def subset(data: MocapDataset, idx: np.ndarray) -> MocapDataset:
    """The trials ``idx`` of a data set (padding trimmed to a multiple of 400 steps)."""
    idx = np.asarray(idx)
    t = int(-(-int(data.lengths[idx].max()) // 400) * 400) if idx.size else 0
    t = min(t, data.rh.shape[1]) if t else data.rh.shape[1]
    return data.replace(rh=data.rh[idx, :t], lh=data.lh[idx, :t], obj=data.obj[idx, :t],
                        lengths=data.lengths[idx], participant=data.participant[idx],
                        trial=data.trial[idx], labels=data.labels[idx, :t])


def save_npz(path: str | Path, data: MocapDataset) -> Path:
    """Writes ``data`` in the documented NPZ layout (module docstring)."""
    path = Path(path)
    np.savez_compressed(
        path, rh=data.rh, lh=data.lh, obj=data.obj, lengths=data.lengths,
        participant=data.participant, trial=data.trial, labels=data.labels,
        rate_hz=np.float64(data.rate_hz), primitive_names=np.asarray(data.primitive_names),
    )
    return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")


def _validate(rh, lh, obj, lengths, participant, trial, labels, names) -> None:
    n, t = rh.shape[:2]
    for name, a, c in (("rh", rh, 3), ("lh", lh, 3)):
        if a.ndim != 3 or a.shape[2] != c:
            raise ValueError(f"{name} must have shape (N, T, 3), got {a.shape}")
    if obj.ndim != 3 or obj.shape[:2] != (n, t) or obj.shape[2] < 1:
        raise ValueError(f"obj must have shape (N, T, C) = ({n}, {t}, C), got {obj.shape}")
    if lh.shape != rh.shape:
        raise ValueError(f"lh shape {lh.shape} differs from rh shape {rh.shape}")
    if lengths.shape != (n,) or participant.shape != (n,) or trial.shape != (n,):
        raise ValueError("lengths, participant and trial must have shape (N,)")
    if np.any(lengths < 1) or np.any(lengths > t):
        raise ValueError(f"lengths must lie in [1, T={t}]")
    if np.any(participant < 0):
        raise ValueError("participant ids must be >= 0")
    if labels.shape != (n, t):
        raise ValueError(f"labels must have shape (N, T) = ({n}, {t}), got {labels.shape}")
    if labels.size and (labels.min() < -1 or labels.max() >= len(names)):
        raise ValueError("labels must be -1 or index primitive_names")
    mask = np.arange(t)[None, :] < lengths[:, None]
    for name, a in (("rh", rh), ("lh", lh), ("obj", obj)):
        if not np.all(np.isfinite(a[mask])):
            raise ValueError(f"{name} contains NaN or inf at valid steps")


def load_npz(path: str | Path) -> MocapDataset:
    """Reads a data set in the documented NPZ layout (module docstring), with validation."""
    with np.load(Path(path), allow_pickle=False) as z:
        missing = {"rh", "lh", "obj", "lengths", "participant"} - set(z.files)
        if missing:
            raise ValueError(f"{path}: missing arrays {sorted(missing)}")
        rh, lh, obj = (np.asarray(z[k], np.float32) for k in ("rh", "lh", "obj"))
        n, t = rh.shape[:2]
        lengths = np.asarray(z["lengths"], np.int32)
        participant = np.asarray(z["participant"], np.int32)
        trial = np.asarray(z["trial"], np.int32) if "trial" in z.files else np.arange(n,
                                                                                    dtype=np.int32)
        labels = np.asarray(z["labels"], np.int32) if "labels" in z.files else np.full((n, t), -1,
                                                                                      np.int32)
        names = tuple(str(s) for s in z["primitive_names"]) if "primitive_names" in z.files \
            else PRIMITIVES
        rate = float(z["rate_hz"]) if "rate_hz" in z.files else RATE_HZ
    _validate(rh, lh, obj, lengths, participant, trial, labels, names)
    return MocapDataset(rh, lh, obj, lengths, participant, trial, labels, rate, names)


def from_trials(
    rh: Sequence[np.ndarray],
    lh: Sequence[np.ndarray],
    obj: Sequence[np.ndarray],
    participant: Sequence[int],
    labels: Sequence[np.ndarray] | None = None,
    *,
    rate_hz: float = RATE_HZ,
    primitive_names: Sequence[str] = PRIMITIVES,
) -> MocapDataset:
    """Builds a data set from per-trial arrays of different lengths (e.g. read from CSV).

    Args:
        rh, lh: per trial (T_n, 3) arrays. obj: per trial (T_n, C) arrays.
        participant: participant id per trial.
        labels: optional per trial (T_n,) primitive indices.

    Returns:
        :class:`MocapDataset` padded (with the last value) to a multiple of 400 steps.
    """
    n = len(rh)
    if not (len(lh) == len(obj) == len(participant) == n) or n == 0:
        raise ValueError("rh, lh, obj and participant must be non-empty and of equal length")
    lengths = np.asarray([len(a) for a in rh], np.int32)
    t = int(-(-int(lengths.max()) // 400) * 400)

    def pad(seq, fill_last=True):
        out = []
        for a, ln in zip(seq, lengths, strict=True):
            a = np.asarray(a)
            if len(a) != ln:
                raise ValueError("all signals of a trial must have the same length")
            tail = np.repeat(a[-1:], t - ln, 0) if fill_last else np.full((t - ln, *a.shape[1:]),
                                                                          -1, a.dtype)
            out.append(np.concatenate([a, tail], 0))
        return np.stack(out)

    part = np.asarray(participant, np.int32)
    trial = np.zeros(n, np.int32)
    for p in np.unique(part):
        trial[part == p] = np.arange(int((part == p).sum()))
    lab = pad(labels, fill_last=False).astype(np.int32) if labels is not None else np.full(
        (n, t), -1, np.int32)
    data = MocapDataset(pad(rh).astype(np.float32), pad(lh).astype(np.float32),
                        pad(obj).astype(np.float32), lengths, part, trial, lab, float(rate_hz),
                        tuple(primitive_names))
    _validate(data.rh, data.lh, data.obj, lengths, part, trial, lab, data.primitive_names)
    return data
