"""The in-memory forms of recordings and labels, and the error every reader raises.

:class:`Recordings` holds observation sequences as read from a file (thesis Ch 4: the task
HMM's training data, Secs 4.1.3, 4.2.3), :class:`Labels` the behaviour labels aligned with them.
Both are flax pytrees of host-side NumPy arrays.
"""

from __future__ import annotations

import os

import numpy as np
from flax import struct

__all__ = ["PathLike", "RecordingsError", "Recordings", "Labels", "default_feature_names"]

PathLike = str | os.PathLike[str]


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
