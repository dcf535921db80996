"""Chapter 4 sweeps as resumable units: many configurations, task models shared.

A supportive sweep (``hrcjax reproduce ch4``, ``hrcjax sweep`` of kind ``supportive``) is cut
into units -- a (task-model group, K, block of runs) -- computed in a fixed order and stored one
by one (:mod:`hrcjax.experiments.resumable`). Configurations equal in
:data:`~hrcjax.experiments.ch4.config.TRAINING_FIELDS` train one HMM per (K, run) and are all
scored on it (:func:`~hrcjax.experiments.ch4.engine.sweep_group_states`). Keys do not depend on
the unit size: run ``r`` at ``K`` always uses ``split(fold_in(key(seed), K), runs)[r]``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from concurrent.futures import Future
from typing import Any

import jax
import numpy as np

from hrcjax.experiments.ch4.config import Ch4Config, group_configs
from hrcjax.experiments.ch4.engine import precompile_groups, run_keys, sweep_group_states
from hrcjax.experiments.compiles import background_compiles, wait_all
from hrcjax.experiments.results import config_digest
from hrcjax.experiments.resumable import blocks, run_unit_list
from hrcjax.io.units import UnitStore

__all__ = ["SupportiveUnit", "run_supportive_configs", "supportive_units"]


@dataclasses.dataclass(frozen=True)
class SupportiveUnit:
    """One unit of a supportive sweep: a block of runs of one task-model group at one K."""

    id: str
    group: int
    members: tuple[Ch4Config, ...]  # scored at this K
    states: int
    start: int
    stop: int


def supportive_units(cfgs: Sequence[Ch4Config],
                     runs_per_unit: int | None = None) -> list[SupportiveUnit]:
    """The units of a supportive sweep over Ch4Configs ``cfgs``, in computing order: per task
    model group (:func:`~hrcjax.experiments.ch4.config.group_configs`), per K of its members
    (in the order first listed), per block of ``runs_per_unit`` runs (None: all runs)."""
    units = []
    for gi, group in enumerate(group_configs(cfgs)):
        tag = config_digest([dataclasses.asdict(c) for c in group])[:8]
        states = list(dict.fromkeys(k for c in group for k in c.states))
        for k in states:
            members = tuple(c for c in group if k in c.states)
            for a, b in blocks(group[0].runs, runs_per_unit):
                units.append(SupportiveUnit(f"group{gi}-{tag}/K{k}/runs{a}-{b}", gi, members,
                                            k, a, b))
    return units


def run_supportive_configs(
    cfgs: Sequence[Ch4Config],
    seed: int,
    store: UnitStore,
    *,
    runs_per_unit: int | None = None,
    devices: Any = None,
    quiet: bool = False,
    buckets: Sequence[int] | None = None,
    precompile: bool = True,
    runs_per_device: int | None = None,
) -> dict[str, dict[str, np.ndarray]]:
    """Every configuration of ``cfgs`` (Ch4Configs, distinct names), task models shared.

    Args:
        cfgs: the evaluations; those equal in
            :data:`~hrcjax.experiments.ch4.config.TRAINING_FIELDS` share one trained HMM per
            (K, run).
        seed: master seed.
        store: a :class:`hrcjax.io.units.UnitStore` (the resume cache).
        runs_per_unit: runs per unit (None: all runs of a K).
        devices: devices to shard each unit's runs over (None: one device).
        quiet: no progress bar.
        buckets: state padding (default
            :data:`~hrcjax.experiments.ch4.engine.STATE_BUCKETS`).
        precompile: compile the units' shapes on background threads while earlier units run
            (single process, no ``devices``).
        runs_per_device: runs per device per call (:func:`hrcjax.sharding.shard_runs`): the
            results, float rounding included, then do not depend on the number of devices or
            processes. Without ``devices``, this process's devices are used.

    Returns:
        ``{name: {"errors": (S, R, C), "log_likelihood": (S, R), ["errors_lenient"],
        ["baseline": (S, R)]}}`` over each configuration's own ``states``.
    """
    if runs_per_device is not None and devices is None:
        devices = jax.local_devices()
    names = [c.name for c in cfgs]
    if len(set(names)) != len(names):
        raise ValueError(f"configuration names must be distinct, got {names}")
    for c in cfgs:
        c.validate()
    units = supportive_units(cfgs, runs_per_unit)
    by_id = {u.id: u for u in units}
    master = jax.random.key(seed)
    todo = [u for u in units if not store.has(u.id)]
    plan = list(dict.fromkeys((u.members, u.states, u.stop - u.start) for u in todo))
    ready: dict[tuple[Any, ...], list[Future]] = {}

    def compute(uid: str) -> dict[str, np.ndarray]:
        u = by_id[uid]
        wait_all(ready.pop(((tuple(c.name for c in u.members), u.states), u.stop - u.start),
                           ()))
        keys = run_keys(master, u.states, u.members[0].runs)
        outs = sweep_group_states(u.members, u.states, keys[u.start:u.stop], devices,
                                  buckets=buckets, runs_per_device=runs_per_device)
        return {f"{c.name}/{field}": v for c, out in zip(u.members, outs, strict=True)
                for field, v in out.items()}

    with background_compiles(precompile and devices is None and bool(todo)) as pool:
        if pool is not None:
            for batch in sorted({p[2] for p in plan}):
                ready.update({(key, batch): futs for key, futs in precompile_groups(
                    pool, [(m, k) for m, k, b in plan if b == batch], batch, buckets).items()})
        done = run_unit_list([u.id for u in units], compute, store, "supportive units", quiet)
    if not done or len(done) < len(units):
        return {}  # a process other than 0 of a distributed run: process 0 assembles
    results: dict[str, dict[str, np.ndarray]] = {}
    for c in cfgs:
        per_k: dict[str, list[np.ndarray]] = {}
        for k in c.states:
            parts: dict[str, list[np.ndarray]] = {}
            for u in units:
                if u.states == k and c in u.members:
                    for name, v in done[u.id].items():
                        member, field = name.split("/", 1)
                        if member == c.name:
                            parts.setdefault(field, []).append(v)
            for field, vs in parts.items():
                per_k.setdefault(field, []).append(np.concatenate(vs, axis=0))
        results[c.name] = {f: np.stack(v) for f, v in per_k.items()}
    return results
