"""Reproduction of thesis Appendix A (skill-duration prediction), ``hrcjax reproduce appA``.

Simulates ``n_runs`` independent agent pools (20 agents x 25 demonstrations of the chair, table
and shelf tasks by default), runs the cross-task transfer and the extrapolation evaluations of
Sec. A.5 on each (vmapped over runs), and writes into ``out_dir``:

* ``appa_results.json`` -- config, seed, package versions, the thesis's numbers, and for every
  condition / method and training amount the mean error, the s.d. across agents (mean over
  runs, the thesis's sigma), the s.d. across runs and every per-run, per-agent value;
* ``appa_cross_task.csv``, ``appa_extrapolation.csv`` -- the curves in long form;
* ``figA3a_cross_task.png``, ``figA3b_extrapolation.png`` -- the two panels of Fig. A.3;
* ``appa_skills.csv``, ``appa_traces_run0.csv`` -- the skill table and the first run's
  simulated traces in the CSV layouts of :mod:`hrcjax.skills`.

Options are the fields of :class:`AppAConfig` (validated before any work by
:mod:`hrcjax.experiments.runner`): ``n_runs`` (the CLI's ``--runs``: independent simulated agent
pools; 10, quick 2), ``traces`` / ``skill_table`` (paths to CSVs: evaluate recorded data instead
of simulating; then there is one run), and any :class:`hrcjax.skills.AgentSimConfig` field
(``n_agents`` 20, ``n_demos`` 25, ...), which sets that field of ``AppAConfig.sim``.
``--seeds`` does not apply (the independent pools are ``--runs``).
"""

from __future__ import annotations

import csv
import dataclasses
import pathlib
import time
from typing import Any

import jax
import numpy as np

from hrcjax import skills as sk
from hrcjax.experiments import runner
from hrcjax.experiments.configuration import check
from hrcjax.experiments.report.values import markers
from hrcjax.experiments.results import log, new_figure, package_versions, save_figure, write_json
from hrcjax.io.atomic import atomic_open

__all__ = ["AppAConfig", "THESIS", "default_config", "run", "run_config"]

THESIS = {
    "cross_task": {
        "no transfer": {"mean": 0.638, "sd": 0.136},
        "single task": {"mean": 0.368, "sd": 0.06},
        "all other tasks": {"mean": 0.236, "sd": 0.024},
    },
    "extrapolation_converged": {
        "no transfer": 0.20,
        "naive transfer": 0.41,
        "experience curve": 0.41,
        "proficiency": 0.20,
        "full model": 0.13,
    },
}


@dataclasses.dataclass(frozen=True)
class AppAConfig:
    """Options of ``hrcjax reproduce appA``.

    Attributes:
        n_runs: independent simulated agent pools (``--runs``; None: 10, quick 2; 1 with
            ``traces``), see :attr:`num_runs`.
        traces, skill_table: CSV files of recorded traces / a skill table
            (:mod:`hrcjax.skills`) to evaluate instead of simulated pools / the furniture skills.
        sim: the agent simulator (its fields are options too: ``noise_sd=0.05``).
        quick: the quick grid of training amounts (1, 2, 5, 10, all) and 2 runs (set by the
            runner, not an option).
    """

    n_runs: int | None = None
    traces: str | None = None
    skill_table: str | None = None
    sim: sk.AgentSimConfig = sk.AgentSimConfig()
    quick: bool = False

    @property
    def num_runs(self) -> int:
        """``n_runs``, or its default: 1 with recorded traces, else 10 (quick 2)."""
        if self.traces is not None:
            return 1
        if self.n_runs is not None:
            return self.n_runs
        return 2 if self.quick else 10

    def validate(self) -> None:
        """Refuses impossible values (:class:`~hrcjax.experiments.configuration.InvalidField`)."""
        check(self.n_runs is None or self.n_runs >= 1, "n_runs", "must be >= 1")
        check(self.traces is None or self.n_runs in (None, 1), "n_runs",
                     "recorded traces are one run (leave n_runs unset)")
        for name in ("traces", "skill_table"):
            path = getattr(self, name)
            check(path is None or pathlib.Path(path).is_file(), name,
                         f"no such file: {path}")


def default_config(quick: bool = False) -> AppAConfig:
    """10 simulated pools and every training amount, or the quick grid and 2 pools."""
    return AppAConfig(quick=quick)


def _stats(values: np.ndarray) -> dict:
    """values: (R, K, A) per-run, per-agent errors -> per-k summary lists."""
    run_means = values.mean(-1)  # (R, K)
    sd_agents = values.std(-1, ddof=1 if values.shape[-1] > 1 else 0).mean(0)
    sd_runs = run_means.std(0, ddof=1) if values.shape[0] > 1 else np.zeros(values.shape[1])
    return {
        "mean": values.mean((0, 2)).tolist(),
        "sd_agents": sd_agents.tolist(),
        "sd_runs": sd_runs.tolist(),
        "values": values.tolist(),
    }


def _final(stats: dict, i: int = -1) -> dict:
    return {key: stats[key][i] for key in ("mean", "sd_agents", "sd_runs")}


def _plot(path, x, curves: dict, title: str, xlabel: str, figure: str = "") -> None:
    fig, ax = new_figure((6.0, 4.0))
    colours = {}
    for name, st in curves.items():
        m, s = np.asarray(st["mean"]), np.asarray(st["sd_agents"])
        (line,) = ax.plot(x, m, marker="o", markersize=3, label=name)
        ax.fill_between(x, m - s, m + s, color=line.get_color(), alpha=0.15)
        colours[name] = line.get_color()
    shown = False
    for mk in markers(figure) if figure else ():  # the thesis's values, fully trained
        if mk.series in colours:
            ax.errorbar([x[-1]], [mk.y], yerr=None if mk.sd is None else [mk.sd], fmt="D",
                        mfc="none", color=colours[mk.series], capsize=4, zorder=5,
                        label=None if shown else "thesis (sigma)")
            shown = True
    ax.set_xlabel(xlabel)
    ax.set_ylabel("mean |estimate - actual| / actual")
    ax.set_title(f"{title}\n(mean over runs; band: ±1 s.d. across agents)", fontsize=10)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend()
    save_figure(fig, path, dpi=120)


def _write_csv(path, rows: list[list], header: list[str]) -> None:
    with atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def run(out_dir: pathlib.Path, quick: bool = False, seed: int = 0, **options: Any) -> dict:
    """Run the Appendix A reproduction; write result files and Fig. A.3 into ``out_dir``.

    ``options`` are :class:`AppAConfig` fields (and :class:`hrcjax.skills.AgentSimConfig`
    fields), validated before any work (:func:`hrcjax.experiments.runner.resolve`).

    Returns a summary dict: the final (largest training amount) mean errors of every
    cross-task condition and extrapolation method, the output paths and the wall time.
    """
    return runner.run("appA", out_dir, quick, seed, **options)


def run_config(out_dir: pathlib.Path, cfg: AppAConfig, seed: int = 0) -> dict:
    """The work of :func:`run` for a resolved, validated ``cfg``."""
    t_start = time.perf_counter()
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    quick, n_runs, config = cfg.quick, cfg.num_runs, cfg.sim
    traces_path, table_path = cfg.traces, cfg.skill_table

    table = sk.load_skill_table_csv(table_path) if table_path else sk.furniture_skills()
    key = jax.random.PRNGKey(seed)
    if traces_path:
        traces, agent_names = sk.load_traces_csv(traces_path, table)
        one = sk.traces_to_data(traces, table)
        sk.check_data(one, table)
        data = jax.tree_util.tree_map(lambda a: a[None], one)
        source = f"recorded traces {traces_path}"
    else:
        keys = jax.random.split(key, n_runs)
        data = jax.jit(jax.vmap(lambda k: sk.simulate(k, table, config)))(keys)
        agent_names = None
        source = "simulated"
    n_demos = int(data.durations.shape[-1])
    log("appA", f"data: {source}, {n_runs} run(s), {data.durations.shape[1]} agents x "
        f"{table.n_skills} skills x {n_demos} demos")

    if quick:
        cross_k = tuple(sorted({1, 2, 5, 10, n_demos}))
    else:
        cross_k = tuple(range(1, n_demos + 1))
    extra_k = cross_k
    future_k = tuple(k for k in cross_k if k < n_demos) or (max(n_demos - 1, 1),)

    t0 = time.perf_counter()
    cross = jax.jit(jax.vmap(lambda d: sk.cross_task_transfer(d, table, cross_k)))(data)
    cross = jax.tree_util.tree_map(np.asarray, cross)
    log("appA", f"cross-task transfer done ({time.perf_counter() - t0:.1f} s)")
    t0 = time.perf_counter()
    ex_all = np.asarray(jax.jit(jax.vmap(lambda d: sk.extrapolation(d, table, extra_k)))(data))
    ex_fut = np.asarray(
        jax.jit(jax.vmap(lambda d: sk.extrapolation(d, table, future_k, "future")))(data)
    )
    log("appA", f"extrapolation done ({time.perf_counter() - t0:.1f} s)")

    n_k = len(cross_k)
    none_rep = np.repeat(cross.no_transfer[:, None, :], n_k, axis=1)
    cross_stats = {
        "no transfer": _stats(none_rep),
        "single task": _stats(cross.single),
        "all other tasks": _stats(cross.multi),
    }
    by_target = {
        name: {
            "no transfer": float(cross.no_transfer_by_target[:, t].mean()),
            "single task": float(cross.single_by_target[:, -1, t].mean()),
            "all other tasks": float(cross.multi_by_target[:, -1, t].mean()),
        }
        for t, name in enumerate(table.task_names)
    }
    ex_stats = {m: _stats(ex_all[:, i]) for i, m in enumerate(sk.METHODS)}
    fut_stats = {m: _stats(ex_fut[:, i]) for i, m in enumerate(sk.METHODS)}

    files = {
        "json": out_dir / "appa_results.json",
        "cross_csv": out_dir / "appa_cross_task.csv",
        "extrapolation_csv": out_dir / "appa_extrapolation.csv",
        "fig_a3a": out_dir / "figA3a_cross_task.png",
        "fig_a3b": out_dir / "figA3b_extrapolation.png",
        "skills_csv": out_dir / "appa_skills.csv",
        "traces_csv": out_dir / "appa_traces_run0.csv",
    }
    rows = [
        [name, k, st["mean"][i], st["sd_agents"][i], st["sd_runs"][i]]
        for name, st in cross_stats.items()
        for i, k in enumerate(cross_k)
    ]
    _write_csv(files["cross_csv"], rows, ["condition", "train_demos", "mean", "sd_agents",
                                          "sd_runs"])
    rows = [
        [test, name, k, st["mean"][i], st["sd_agents"][i], st["sd_runs"][i]]
        for test, stats, ks in (("all", ex_stats, extra_k), ("future", fut_stats, future_k))
        for name, st in stats.items()
        for i, k in enumerate(ks)
    ]
    _write_csv(files["extrapolation_csv"], rows, ["test", "method", "train_demos", "mean",
                                                  "sd_agents", "sd_runs"])
    _plot(files["fig_a3a"], cross_k, cross_stats, "Cross-task knowledge transfer",
          "training demonstrations per non-target task", "figA_3a")
    _plot(files["fig_a3b"], extra_k, ex_stats, "Extrapolation",
          "training demonstrations per task", "figA_3b")
    sk.save_skill_table_csv(files["skills_csv"], table)
    first = jax.tree_util.tree_map(lambda a: a[0], data)
    sk.save_traces_csv(files["traces_csv"], sk.data_to_traces(first, table), table, agent_names)

    wall = time.perf_counter() - t_start
    summary = {
        "cross_task": {k: _final(v) for k, v in cross_stats.items()},
        "extrapolation": {k: _final(v) for k, v in ex_stats.items()},
        "extrapolation_future": {k: _final(v) for k, v in fut_stats.items()},
        "train_demos_final": {"cross_task": cross_k[-1], "extrapolation": extra_k[-1],
                              "extrapolation_future": future_k[-1]},
        "wall_s": wall,
        "files": {k: str(v) for k, v in files.items()},
    }
    result = {
        "experiment": "appA",
        "seed": seed,
        "quick": quick,
        "source": source,
        "config": {**dataclasses.asdict(config), "n_runs": n_runs,
                   "tasks": list(table.task_names), "skills": list(table.skill_names)},
        "versions": package_versions(),
        "thesis": THESIS,
        "cross_task": {"train_demos": list(cross_k), "conditions": cross_stats,
                       "final_by_target": by_target},
        "extrapolation": {"test": "all", "train_demos": list(extra_k), "methods": ex_stats},
        "extrapolation_future": {"test": "future", "train_demos": list(future_k),
                                 "methods": fut_stats},
        "summary": {k: v for k, v in summary.items() if k != "files"},
    }
    write_json(files["json"], result, indent=1)
    ct = summary["cross_task"]
    log("appA", "cross-task (final): "
        + ", ".join(f"{k} {v['mean']:.3f}" for k, v in ct.items()))
    ex = summary["extrapolation"]
    log("appA", "extrapolation (final): "
        + ", ".join(f"{k} {v['mean']:.3f}" for k, v in ex.items()))
    log("appA", f"wrote {len(files)} files to {out_dir} in {wall:.1f} s")
    return summary
