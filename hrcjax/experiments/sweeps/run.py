"""Running a sweep config (``hrcjax sweep CONFIG``): resumable units, result files, plots.

Two kinds of sweep (:mod:`hrcjax.experiments.sweeps`):

* ``supportive`` (thesis Ch 4, Secs 4.1-4.2): a task model (Bernoulli HMM, EM on unlabelled
  trajectories) per (K, run), and on it every evaluation of the sweep
  (:func:`hrcjax.experiments.ch4.units.run_supportive_configs`);
* ``learning`` (thesis Ch 5): errors vs training episodes of the tabular learners
  (:func:`hrcjax.rl.train_curves`), per algorithm with its own profile and overrides.

The work is cut into **units** -- a (task model group, K, block of runs) or an (algorithm,
protocol, [budget,] block of seeds) -- computed in a fixed order and stored one by one in
``<out>/.units`` (:mod:`hrcjax.io.units`) under a digest of the whole configuration.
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

import contextlib
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

from hrcjax import __version__, distributed
from hrcjax.experiments.ch4.config import Ch4Config
from hrcjax.experiments.ch4.report import best, log_best, write_evaluation
from hrcjax.experiments.ch4.report import summary as report_summary
from hrcjax.experiments.ch4.stages import calibrated_reference
from hrcjax.experiments.ch4.units import run_supportive_configs
from hrcjax.experiments.ch5 import HUMAN_LEVEL, plot_learning_curves
from hrcjax.experiments.results import config_digest, log, summarise, write_json, write_results
from hrcjax.experiments.resumable import blocks, run_unit_list
from hrcjax.experiments.runner import check_seed
from hrcjax.experiments.sweeps.documents import sweep_digest, to_document
from hrcjax.experiments.sweeps.schema import LearningSweep, Sweep
from hrcjax.io.lock import lock_folder
from hrcjax.io.units import UnitStore
from hrcjax.rl import make_env, train_curves
from hrcjax.sharding import default_devices
from hrcjax.tasks import get_preferences

__all__ = ["run_learning", "run_sweep"]


def _supportive_files(out_dir: Path, cfgs: Sequence[Ch4Config], results: Mapping[str, Any],
                      seed: int, provenance: Mapping[str, Any]) -> list[Path]:
    """Result files and a plot per evaluation (:func:`~hrcjax.experiments.ch4.report.
    write_evaluation`: errors vs K per label count, random baseline, calibrated reference), and
    ``summary.json``."""
    written: list[Path] = []
    summary = {}
    for c in cfgs:
        res = results[c.name]
        ref = calibrated_reference(c)
        written += write_evaluation(out_dir, c, res, ref, seed, {"sweep": provenance})
        summary[c.name] = {**report_summary(c, res, ref), "best": best(c, res)}
        if "baseline" in res:
            summary[c.name]["baseline_mean"] = res["baseline"].mean(1).tolist()
        log_best("sweep", c, res, f" ({c.runs} runs)")
    write_json(out_dir / "summary.json", {"seed": seed, "sweep": provenance,
                                          "evaluations": summary})
    written.append(out_dir / "summary.json")
    return written


def _learning_units(sweep: LearningSweep) -> list[tuple[str, int, tuple[int, ...], int, int]]:
    """(id, algorithm index, budgets, first seed, stop) in computing order."""
    out = []
    for ai, alg in enumerate(sweep.algorithms):
        for a, b in blocks(sweep.seeds, sweep.seeds_per_unit):
            if sweep.protocol == "checkpoint":
                out.append((f"{alg.label}/checkpoint/seeds{a}-{b}", ai, tuple(sweep.budgets),
                            a, b))
            else:
                for bud in sweep.budgets:
                    out.append((f"{alg.label}/independent/B{bud}/seeds{a}-{b}", ai, (bud,),
                                a, b))
    return out


def run_learning(sweep: LearningSweep, store: UnitStore, *, devices: Any = None,
                 quiet: bool = False, runs_per_device: int | None = None
                 ) -> dict[str, dict[str, np.ndarray]]:
    """Every algorithm of a :class:`~hrcjax.experiments.sweeps.schema.LearningSweep`
    (``devices``, ``runs_per_device``: as :func:`run_supportive_configs`, over seeds).

    Returns ``{label: {"errors": (seeds, budgets, n_test), "decisions", "primitive_steps",
    "completed", "order_ok": (seeds, budgets), "asks": (seeds, budgets, n_test)}}``
    (empty on processes other than 0 of a distributed run).
    """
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

    done = run_unit_list([u[0] for u in units], compute, store, "learning units", quiet)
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
            seed_blocks = blocks(sweep.seeds, sweep.seeds_per_unit)
            results[alg.label] = {f: np.concatenate([np.concatenate(
                [done[u[0]][f] for u in mine if u[3] == a], axis=1) for a, _ in seed_blocks],
                axis=0) for f in fields}
    return results


def _learning_files(out_dir: Path, sweep: LearningSweep, results: Mapping[str, Any],
                    provenance: Mapping[str, Any]) -> list[Path]:
    """``<name>.json/csv`` (per-seed mean errors per algorithm and budget), ``<name>.png``
    (errors vs episodes, log x, 95% intervals over seeds; the thesis's human level on the
    chair) and summary.json."""
    budgets = list(sweep.budgets)
    # The thesis's human level (Sec 4.2) was measured on the chair only.
    human = HUMAN_LEVEL if sweep.task == "chair" else None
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
    plot_learning_curves(out_dir / f"{sweep.name}.png", budgets, curves,
              f"{sweep.name} ({sweep.seeds} seeds, {sweep.protocol} protocol, 95% CI)", "ci",
              labels={a.label: a.label for a in sweep.algorithms}, human_level=human)
    written.append(out_dir / f"{sweep.name}.png")
    write_json(out_dir / "summary.json", {"seed": sweep.seed, "budgets": budgets,
                                          "sweep": provenance, "algorithms": summary})
    written.append(out_dir / "summary.json")
    return written


def run_sweep(sweep: Sweep, out_dir: str | Path, *, fresh: bool = False, quiet: bool = False,
              devices: Any = None, runs_per_device: int | None = None,
              wait: bool = False) -> list[Path]:
    """Runs a validated sweep (:func:`hrcjax.experiments.sweeps.load_sweep`) into
    ``out_dir``: units cached in ``out_dir/.units``, result files and plots (process 0 only).
    ``devices`` / ``runs_per_device``: as :func:`run_supportive_configs` (``devices=None``:
    :func:`hrcjax.sharding.default_devices`, this process's devices when it has several).

    The writing process holds the lock of ``out_dir`` (:func:`hrcjax.io.lock.lock_folder`)
    throughout: a second writer on the same folder is refused with
    :class:`hrcjax.io.lock.FolderLockedError` naming the holder's pid, or waits (``wait``).

    Returns the files written (empty on other processes). Raises
    :class:`hrcjax.io.units.StaleUnitsError` for a cache of another configuration
    (unless ``fresh``), :class:`hrcjax.io.units.Interrupted` after a stop request and
    ``ValueError`` for a seed outside ``0 .. 2**32 - 1``.
    """
    check_seed(sweep.seed, f"{sweep.source}: seed")
    out_dir = Path(out_dir)
    with contextlib.ExitStack() as stack:
        if distributed.is_writer():
            stack.enter_context(lock_folder(out_dir, f"hrcjax sweep {sweep.source}", wait=wait))
        return _run_sweep(sweep, out_dir, fresh, quiet, devices, runs_per_device)


def _run_sweep(sweep: Sweep, out_dir: Path, fresh: bool, quiet: bool, devices: Any,
               runs_per_device: int | None) -> list[Path]:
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
        devices = default_devices()
    provenance = {"config": doc, "source": str(sweep.source), "digest": digest}
    if sweep.kind == "supportive":
        cfgs = sweep.ch4_configs()
        results = run_supportive_configs(cfgs, sweep.seed, store,
                                         runs_per_unit=sweep.runs_per_unit, devices=devices,
                                         quiet=quiet, runs_per_device=runs_per_device)
        files = (_supportive_files(out_dir, cfgs, results, sweep.seed, provenance)
                 if writer and results else [])
    else:
        results = run_learning(sweep, store, devices=devices, quiet=quiet,
                               runs_per_device=runs_per_device)
        files = (_learning_files(out_dir, sweep, results, provenance)
                 if writer and results else [])
    if writer:
        print(f"sweep {sweep.name}: {len(files)} files in {out_dir}", file=sys.stderr)
    return files
