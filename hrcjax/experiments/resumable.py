"""Work cut into units, computed in a fixed order and stored one by one, so that an interrupted
sweep resumes where it stopped (``hrcjax sweep``, ``hrcjax reproduce ch4``).

:func:`blocks` cuts runs or seeds into unit-sized blocks (keys never depend on the block
size); :func:`run_unit_list` computes the units a :class:`hrcjax.io.units.UnitStore` does not
hold yet. Under :mod:`hrcjax.distributed` every process computes every unit together and
process 0 decides which are left (:func:`units_to_compute`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from hrcjax import distributed
from hrcjax.io.units import UnitStore, run_units

__all__ = ["blocks", "run_unit_list", "units_to_compute"]


def blocks(n: int, size: int | None) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` blocks of ``size`` (None: one block) covering ``range(n)``."""
    size = n if size is None else max(1, min(int(size), n))
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def units_to_compute(units: Sequence[str], store: UnitStore) -> list[str]:
    """Units to compute, decided by process 0 (every process must compute the same ones)."""
    todo = np.array([not store.has(u) for u in units], bool)
    if distributed.process_count() > 1:
        todo = np.asarray(distributed.broadcast(todo), bool)
    return [u for u, t in zip(units, todo, strict=True) if t]


def run_unit_list(units: Sequence[str], compute: Callable[[str], Mapping[str, Any]],
                  store: UnitStore, desc: str, quiet: bool) -> dict[str, dict[str, np.ndarray]]:
    """Every unit's arrays: loaded from ``store`` or computed by ``compute(unit)`` and stored
    (:func:`hrcjax.io.units.run_units`; across processes under :mod:`hrcjax.distributed`)."""
    if distributed.process_count() > 1:
        todo = set(units_to_compute(units, store))
        out = {u: store.load(u) for u in units if u not in todo and store.has(u)}
        out.update(run_units([u for u in units if u in todo], compute, store, desc=desc,
                             quiet=quiet, agree=distributed.agree_any))
        return out
    return run_units(units, compute, store, desc=desc, quiet=quiet)
