"""Motion-capture data of the partial IKEA-chair assembly (thesis Secs 3.3-3.4.1).

The thesis's PhaseSpace recordings are not public: a seeded simulator stands in for them, and
a researcher's own recordings enter through the same data set type. Nothing is downloaded.

* :mod:`hrcjax.primitives.mocap.dataset` -- :class:`MocapDataset` (N trials of RH, LH and Obj
  signals with a primitive label per step), the primitive vocabulary, the granularity levels
  of Table 3.1, the held-out split, and the NPZ / per-trial readers for users' own arrays
  (:func:`load_npz`, :func:`from_trials`, :func:`save_npz`).
* :mod:`hrcjax.primitives.mocap.simulator` -- :func:`simulate`: participants with their own
  style performing the assembly, rendered at 80 Hz (:class:`MocapSimConfig`).

Every public name of both is importable from here.
"""

from hrcjax.primitives.mocap.dataset import (
    BIG_OBJECTS,
    LEVEL_ORDER,
    LEVELS,
    PICK_UP,
    PRIMITIVE_INDEX,
    PRIMITIVES,
    RATE_HZ,
    SMALL_OBJECTS,
    GranularityLevel,
    MocapDataset,
    from_trials,
    holdout_split,
    level_labels,
    load_npz,
    save_npz,
    subset,
)
from hrcjax.primitives.mocap.simulator import MocapSimConfig, simulate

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
    "MocapSimConfig",
    "simulate",
    "level_labels",
    "holdout_split",
    "subset",
    "save_npz",
    "load_npz",
    "from_trials",
]
