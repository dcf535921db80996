"""Sweeps of anyone's experiment from a config file (``hrcjax sweep CONFIG``; issue 15).

Two kinds of sweep (:mod:`hrcjax.experiments.sweep_config` reads and validates their files):

* ``supportive`` (thesis Ch 4, Secs 4.1-4.2): a task model (Bernoulli HMM, EM on unlabelled
  trajectories) per (K, run), and on it every evaluation of the sweep (a preference set and a
  test task, Eq 4.1-4.4, errors per test trajectory). The engine is
  :func:`hrcjax.experiments.ch4.sweep_group_states`: configurations that share the task model's
  fields (:data:`hrcjax.experiments.ch4.TRAINING_FIELDS`) train it once;
* ``learning`` (thesis Ch 5): errors vs training episodes of the tabular learners
  (:func:`hrcjax.rl.train_curves`), per algorithm with its own profile and overrides.

The work is cut into **units** -- a (task model group, K, block of runs) or an (algorithm,
protocol, [budget,] block of seeds) -- computed in a fixed order and stored one by one in
``<out>/.units`` (:mod:`hrcjax.experiments.units`) under a digest of the whole configuration.
Rerunning the command skips the stored units and writes byte-identical result files (they hold
no timestamps or timings); a changed configuration refuses the old units unless ``fresh``;
Ctrl-C or SIGTERM stops after the current unit. Keys do not depend on the unit size: run ``r``
at ``K`` always uses ``split(fold_in(key(seed), K), runs)[r]``, seed ``i`` of algorithm ``a``
``fold_in(fold_in(fold_in(key(seed), a), 1), i)`` (as ``hrcjax reproduce ch4`` / ``ch5``).

With ``devices`` (all devices of all processes under :mod:`hrcjax.distributed`) every unit is
computed by all devices together (:func:`hrcjax.sharding.shard_runs`), the list of units to
compute is process 0's, and only process 0 writes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import jax
import numpy as np

from hrcjax.experiments.results import log, summarise, write_json, write_results

__all__ = ["config_digest", "run_learning", "run_supportive_configs", "run_sweep",
           "supportive_units"]


def config_digest(doc: Any) -> str:
    """sha256 of a canonical JSON of ``doc`` (sorted keys; non-JSON values by ``str``)."""
    text = json.dumps(doc, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@dataclasses.dataclass(frozen=True)
class _Unit:
    id: str
    group: int
    members: tuple[Any, ...]  # Ch4Configs scored at this K
    states: int
    start: int
    stop: int


def _blocks(n: int, size: int | None) -> list[tuple[int, int]]:
    size = n if size is None else max(1, min(int(size), n))
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def supportive_units(cfgs: Sequence[Any], runs_per_unit: int | None = None) -> list[_Unit]:
    """The units of a supportive sweep over Ch4Configs ``cfgs``, in computing order: per task
    model group (:func:`hrcjax.experiments.ch4.group_configs`), per K of its members (in the
    order first listed), per block of ``runs_per_unit`` runs (None: all runs)."""
    from hrcjax.experiments import ch4

    units = []
    for gi, group in enumerate(ch4.group_configs(cfgs)):
        tag = config_digest([dataclasses.asdict(c) for c in group])[:8]
        states = list(dict.fromkeys(k for c in group for k in c.states))
        for k in states:
            members = tuple(c for c in group if k in c.states)
            for a, b in _blocks(group[0].runs, runs_per_unit):
                units.append(_Unit(f"group{gi}-{tag}/K{k}/runs{a}-{b}", gi, members, k, a, b))
    return units


def _distributed_todo(units: Sequence[str], store: Any) -> list[str]:
    """Units to compute, decided by process 0 (every process must compute the same ones)."""
    from hrcjax import distributed

    todo = np.array([not store.has(u) for u in units], bool)
    if distributed.process_count() > 1:
        todo = np.asarray(distributed.broadcast(todo), bool)
    return [u for u, t in zip(units, todo, strict=True) if t]


def _run_units(units: Sequence[str], compute: Callable[[str], Mapping[str, Any]], store: Any,
               desc: str, quiet: bool) -> dict[str, dict[str, np.ndarray]]:
    from hrcjax import distributed
    from hrcjax.experiments.units import run_units

    multi = distributed.process_count() > 1
    if multi:
        todo = set(_distributed_todo(units, store))
        out = {u: store.load(u) for u in units if u not in todo and store.has(u)}
        out.update(run_units([u for u in units if u in todo], compute, store, desc=desc,
                             quiet=quiet, agree=distributed.agree_any))
        return out
    return run_units(units, compute, store, desc=desc, quiet=quiet)


def run_supportive_configs(
    cfgs: Sequence[Any],
    seed: int,
    store: Any,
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
        cfgs: the evaluations; those equal in :data:`hrcjax.experiments.ch4.TRAINING_FIELDS`
            share one trained HMM per (K, run).
        seed: master seed.
        store: a :class:`hrcjax.experiments.units.UnitStore` (the resume cache).
        runs_per_unit: runs per unit (None: all runs of a K).
        devices: devices to shard each unit's runs over (None: one device).
        quiet: no progress bar.
        buckets: state padding (:data:`hrcjax.experiments.ch4.STATE_BUCKETS` by default).
        precompile: compile the units' shapes on background threads while earlier units run
            (single process, no ``devices``).
        runs_per_device: runs per device per call (:func:`hrcjax.sharding.shard_runs`): the
            results, float rounding included, then do not depend on the number of devices or
            processes. Without ``devices``, this process's devices are used.

    Returns:
        ``{name: {"errors": (S, R, C), "log_likelihood": (S, R), ["errors_lenient"],
        ["baseline": (S, R)]}}`` over each configuration's own ``states``.
    """
    from hrcjax.experiments import ch4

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
    pool = ready = None
    if precompile and devices is None:
        todo = [u for u in units if not store.has(u.id)]
        if todo:
            pool = ThreadPoolExecutor(max_workers=2)
            plan = list(dict.fromkeys((u.members, u.states, u.stop - u.start) for u in todo))
            ready = {}
            for batch in sorted({p[2] for p in plan}):
                ready.update({(key, batch): futs for key, futs in ch4.precompile_groups(
                    pool, [(m, k) for m, k, b in plan if b == batch], batch, buckets).items()})

    def compute(uid: str) -> dict[str, np.ndarray]:
        u = by_id[uid]
        if ready is not None:
            for fut in ready.pop(((tuple(c.name for c in u.members), u.states),
                                  u.stop - u.start), ()):
                fut.result()
        keys = jax.random.split(jax.random.fold_in(master, u.states), u.members[0].runs)
        outs = ch4.sweep_group_states(u.members, u.states, keys[u.start:u.stop], devices,
                                      buckets=buckets, runs_per_device=runs_per_device)
        return {f"{c.name}/{field}": v for c, out in zip(u.members, outs, strict=True)
                for field, v in out.items()}

    try:
        done = _run_units([u.id for u in units], compute, store, "supportive units", quiet)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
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


def _supportive_files(out_dir: Path, cfgs: Sequence[Any], results: Mapping[str, Any],
                      seed: int, provenance: Mapping[str, Any]) -> list[Path]:
    """Result files and a plot per evaluation (errors vs K per label count, random baseline,
    calibrated reference), and ``summary.json``."""
    from hrcjax.experiments import ch4

    written: list[Path] = []
    summary = {}
    for c in cfgs:
        res = results[c.name]
        ref = ch4.calibrated_reference(c)
        written += write_results(out_dir, c.name, ch4._rows(c, res),
                                 {**dataclasses.asdict(c), "calibrated_reference": ref,
                                  "sweep": provenance}, seed, created=False)
        curves = []
        for j, n in enumerate(c.label_counts):
            e = res["errors"][:, :, j]
            curves.append((f"{n} labelled", list(c.states), e.mean(1), e.std(1)))
        if "baseline" in res:
            curves.append(("random baseline", list(c.states), res["baseline"].mean(1),
                           res["baseline"].std(1)))
        if ref is not None:
            flat = np.full(len(c.states), ref["mean"])
            curves.append(("calibrated predictor (exact probabilities)", list(c.states), flat,
                           np.zeros_like(flat)))
        ylabel = ("errors per trajectory (FP + FN)" if c.rule == "threshold"
                  else "errors per trajectory")
        ch4._plot(out_dir / f"{c.name}.png", c.title or c.name, curves, ylabel)
        written.append(out_dir / f"{c.name}.png")
        mean = res["errors"].mean(axis=1)
        best = np.unravel_index(np.argmin(mean), mean.shape)
        summary[c.name] = {"states": list(c.states), "label_counts": list(c.label_counts),
                           "mean": mean.tolist(), "calibrated_reference": ref,
                           "best": {"mean": float(mean[best]), "states": c.states[best[0]],
                                    "labels": c.label_counts[best[1]]}}
        if "baseline" in res:
            summary[c.name]["baseline_mean"] = res["baseline"].mean(1).tolist()
        log("sweep", f"{c.name}: best mean {mean[best]:.2f} errors at K={c.states[best[0]]}, "
            f"{c.label_counts[best[1]]} labelled ({c.runs} runs)")
    write_json(out_dir / "summary.json", {"seed": seed, "sweep": provenance,
                                          "evaluations": summary})
    written.append(out_dir / "summary.json")
    return written


# --------------------------------------------------------------------------------------------
# Learning sweeps (Chapter 5)


def _learning_units(sweep: Any) -> list[tuple[str, int, tuple[int, ...], int, int]]:
    """(id, algorithm index, budgets, first seed, stop) in computing order."""
    out = []
    for ai, alg in enumerate(sweep.algorithms):
        for a, b in _blocks(sweep.seeds, sweep.seeds_per_unit):
            if sweep.protocol == "checkpoint":
                out.append((f"{alg.label}/checkpoint/seeds{a}-{b}", ai, tuple(sweep.budgets),
                            a, b))
            else:
                for bud in sweep.budgets:
                    out.append((f"{alg.label}/independent/B{bud}/seeds{a}-{b}", ai, (bud,),
                                a, b))
    return out


def run_learning(sweep: Any, store: Any, *, devices: Any = None, quiet: bool = False,
                 runs_per_device: int | None = None) -> dict[str, dict[str, np.ndarray]]:
    """Every algorithm of a :class:`~hrcjax.experiments.sweep_config.LearningSweep`
    (``devices``, ``runs_per_device``: as :func:`run_supportive_configs`, over seeds).

    Returns ``{label: {"errors": (seeds, budgets, n_test), "decisions", "primitive_steps",
    "completed", "order_ok": (seeds, budgets), "asks": (seeds, budgets, n_test)}}``
    (empty on processes other than 0 of a distributed run).
    """
    from hrcjax.rl import make_env, train_curves
    from hrcjax.tasks import get_preferences

    if runs_per_device is not None and devices is None:
        devices = jax.local_devices()
    units = _learning_units(sweep)
    by_id = {u[0]: u for u in units}
    master = jax.random.key(sweep.seed)
    envs: dict[int, tuple[Any, Any]] = {}

    def env_of(ai: int) -> tuple[Any, Any]:
        if ai not in envs:
            cfg = sweep.algorithms[ai].algo_config()
            prefs = None if sweep.preferences is None else get_preferences(sweep.preferences)
            envs[ai] = (make_env(cfg, sweep.task, prefs, observation=sweep.observation), cfg)
        return envs[ai]

    def compute(uid: str) -> dict[str, np.ndarray]:
        _, ai, budgets, a, b = by_id[uid]
        env, cfg = env_of(ai)
        k_alg = jax.random.fold_in(master, ai)
        if sweep.protocol == "checkpoint":
            return train_curves(jax.random.fold_in(k_alg, 1), env, cfg, budgets, b - a,
                                sweep.n_test, protocol="checkpoint", devices=devices,
                                first_seed=a, runs_per_device=runs_per_device)
        return train_curves(jax.random.fold_in(k_alg, 0), env, cfg, budgets, b - a,
                            sweep.n_test, protocol="independent", devices=devices,
                            first_seed=a, runs_per_device=runs_per_device)

    done = _run_units([u[0] for u in units], compute, store, "learning units", quiet)
    if len(done) < len(units):
        return {}
    results = {}
    for ai, alg in enumerate(sweep.algorithms):
        mine = [u for u in units if u[1] == ai]
        fields = done[mine[0][0]].keys()
        if sweep.protocol == "checkpoint":
            results[alg.label] = {f: np.concatenate([done[u[0]][f] for u in mine], axis=0)
                                  for f in fields}
        else:  # blocks of seeds, each block per budget: stack budgets on axis 1
            blocks = _blocks(sweep.seeds, sweep.seeds_per_unit)
            results[alg.label] = {f: np.concatenate([np.concatenate(
                [done[u[0]][f] for u in mine if u[3] == a] , axis=1) for a, _ in blocks],
                axis=0) for f in fields}
    return results


def _learning_files(out_dir: Path, sweep: Any, results: Mapping[str, Any],
                    provenance: Mapping[str, Any]) -> list[Path]:
    """``<name>.json/csv`` (per-seed mean errors per algorithm and budget), ``<name>.png``
    (errors vs episodes, log x, 95% intervals over seeds; the thesis's human level on the
    chair) and summary.json."""
    from hrcjax.experiments import ch5

    budgets = list(sweep.budgets)
    # The thesis's human level (Sec 4.2) was measured on the chair only.
    human = ch5.HUMAN_LEVEL if sweep.task == "chair" else None
    rows, curves, summary = [], {}, {}
    for alg in sweep.algorithms:
        r = results[alg.label]
        pts = []
        for k, b in enumerate(budgets):
            vals = r["errors"][:, k, :].mean(-1)
            rows.append({"algorithm": alg.label, "name": alg.name, "profile": alg.profile,
                         "episodes": b, "decisions_mean": float(r["decisions"][:, k].mean()),
                         "values": vals})
            pts.append(summarise(vals))
        curves[alg.label] = pts
        m = [p["mean"] for p in pts]
        summary[alg.label] = {"mean": m}
        if human is not None:
            hit = [b for b, v in zip(budgets, m, strict=True) if v <= human]
            summary[alg.label]["human_level_at"] = hit[0] if hit else None
        log("sweep", f"{alg.label}: mean errors by budget "
            + ", ".join(f"{b}: {v:.2f}" for b, v in zip(budgets, m, strict=True)))
    written = list(write_results(out_dir, sweep.name, rows, {"sweep": provenance}, sweep.seed,
                                 created=False))
    ch5._plot(out_dir / f"{sweep.name}.png", budgets, curves,
              f"{sweep.name} ({sweep.seeds} seeds, {sweep.protocol} protocol, 95% CI)", "ci",
              labels={a.label: a.label for a in sweep.algorithms}, human_level=human)
    written.append(out_dir / f"{sweep.name}.png")
    write_json(out_dir / "summary.json", {"seed": sweep.seed, "budgets": budgets,
                                          "sweep": provenance, "algorithms": summary})
    written.append(out_dir / "summary.json")
    return written


# --------------------------------------------------------------------------------------------
# Entry point


def run_sweep(sweep: Any, out_dir: str | Path, *, fresh: bool = False, quiet: bool = False,
              devices: Any = None, runs_per_device: int | None = None) -> list[Path]:
    """Runs a validated sweep (:func:`hrcjax.experiments.sweep_config.load_sweep`) into
    ``out_dir``: units cached in ``out_dir/.units``, result files and plots (process 0 only).
    ``devices`` / ``runs_per_device``: as :func:`run_supportive_configs` (``devices=None``:
    :func:`hrcjax.sharding.default_devices`, this process's devices when it has several).

    Returns the files written (empty on other processes). Raises
    :class:`hrcjax.experiments.units.StaleUnitsError` for a cache of another configuration
    (unless ``fresh``) and :class:`hrcjax.experiments.units.Interrupted` after a stop request.
    """
    from hrcjax import __version__, distributed
    from hrcjax.experiments.sweep_config import sweep_digest, to_document
    from hrcjax.experiments.units import UnitStore

    out_dir = Path(out_dir)
    writer = distributed.is_writer()
    if writer:
        out_dir.mkdir(parents=True, exist_ok=True)
    digest = config_digest({"sweep": sweep_digest(sweep), "hrcjax": __version__})
    doc = to_document(sweep)
    if writer:
        store = UnitStore(out_dir, digest, fresh=fresh, meta={"config": doc})
    if distributed.process_count() > 1:
        distributed.barrier("hrcjax-sweep-store")
    if not writer:
        store = UnitStore(out_dir, digest, writer=False)
    if devices is None:
        from hrcjax.sharding import default_devices

        devices = default_devices()
    provenance = {"config": doc, "source": str(sweep.source), "digest": digest}
    if sweep.kind == "supportive":
        cfgs = sweep.ch4_configs()
        results = run_supportive_configs(cfgs, sweep.seed, store,
                                         runs_per_unit=sweep.runs_per_unit, devices=devices,
                                         quiet=quiet, runs_per_device=runs_per_device)
        files = _supportive_files(out_dir, cfgs, results, sweep.seed, provenance) \
            if writer and results else []
    else:
        results = run_learning(sweep, store, devices=devices, quiet=quiet,
                               runs_per_device=runs_per_device)
        files = _learning_files(out_dir, sweep, results, provenance) \
            if writer and results else []
    if writer:
        print(f"sweep {sweep.name}: {len(files)} files in {out_dir}", file=sys.stderr)
    return files
