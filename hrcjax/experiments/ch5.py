"""Reproduction of thesis Chapter 5 (model-free learning), ``hrcjax reproduce ch5``.

Trains the single-agent Q-learning baseline (with and without the ordering preference), MAB-RL
Human Watch, Robot Watch, Robot Communicative Actions and HMAB-RL Human Watch on the chair task
(Fig 4.11) with the Table 5.2 preferences (SB for the single agent), and evaluates them as in
Sec 5.6 at every training budget. Two protocols:

* ``thesis``: the thesis's 3 independent runs per budget x 5 random test trajectories (error
  bars: s.d. over the 15 values) -- ``runs`` runs (``--runs``);
* ``seeds``: ``seeds`` seeds (``--seeds``, default 100), each one long run evaluated at every
  budget (SPEC §5), 5 test trajectories per seed; 95% t-intervals over the seeds' means.

Writes into ``out_dir``: ``fig5_1`` .. ``fig5_4`` result files (JSON + CSV via
:func:`hrcjax.experiments.results.write_results`) and PNG plots for both protocols,
``states_visited``
(Fig 5.4 bottom), ``table5_3.txt`` (a greedy episode of the communicative algorithm in the form
of Table 5.3, also printed) and ``ch5_summary.json`` (the thesis's numbers beside ours).

Options: ``runs`` (3), ``budgets`` (list), ``n_test`` (5), ``algorithms`` (list), ``devices``
(shard the seeds), any :class:`hrcjax.rl.algorithms.AlgoConfig` field as ``hp_<field>``
(applied to every algorithm). ``quick=True``: budgets (1, 5, 20, 50), 8 seeds, and the thesis
protocol taken from the first ``runs`` seeds of the same checkpointed run (one compilation per
algorithm).
"""

from __future__ import annotations

import json
import pathlib
import sys
import time
from typing import Any

import jax
import numpy as np

from hrcjax.experiments.results import progress, summarise, write_results
from hrcjax.rl.algorithms import LABELS, algorithm_config, make_env, train_curves
from hrcjax.rl.evaluation import greedy_rollout

__all__ = ["run", "THESIS", "format_table_5_3"]

ALGOS = ("single", "single_pref", "human_watch", "robot_watch", "communicative", "hmab")
FULL_BUDGETS = (1, 2, 5, 10, 20, 30, 40, 50, 100, 200, 500, 1000, 2000, 5000)
QUICK_BUDGETS = (1, 5, 20, 50)
HUMAN_LEVEL = 0.97

THESIS: dict[str, Any] = {
    "human_level": {"mean": 0.97, "sd": 1.12},
    "human_watch": {"30": {"mean": 1.13, "sd": 1.45}, "40": {"mean": 0.53, "sd": 0.88},
                    "zero_from": 200, "human_level_at": 40, "states_visited_40": 974.33},
    "hmab": {"40": {"mean": 1.27, "sd": 1.69}, "50": {"mean": 1.07, "sd": 1.39},
             "human_level_at": 100, "states_visited_50": 776.00},
    "robot_watch": {"40": {"mean": 1.53, "sd": 1.02}, "human_level_at": 100},
    "communicative": {"40": {"mean": 2.87, "sd": 1.41}, "human_level_at": 500},
    "single": {"40": {"mean": 1.07, "sd": 1.57}},
    "single_pref": {"40": {"mean": 0.6, "sd": 1.20}},
}

FIGURES = {
    "fig5_1": ("single", "human_watch", "robot_watch", "communicative", "hmab"),
    "fig5_2": ("human_watch", "robot_watch", "communicative", "hmab"),
    "fig5_3": ("single", "single_pref"),
    "fig5_4": ("human_watch", "hmab"),
}


def _log(msg: str) -> None:
    print(f"[ch5] {msg}", file=sys.stderr, flush=True)


def _check_options(options: dict) -> tuple[dict, dict]:
    known = {"runs", "budgets", "n_test", "algorithms", "devices", "table_budget"}
    hp = {k[3:]: v for k, v in options.items() if k.startswith("hp_")}
    bad = set(options) - known - {k for k in options if k.startswith("hp_")}
    if bad:
        raise ValueError(f"unknown options for ch5: {sorted(bad)}; known: {sorted(known)} "
                         "and hp_<AlgoConfig field>")
    return {k: v for k, v in options.items() if k in known}, hp


def format_table_5_3(env, trace: dict) -> str:
    """Table 5.3 layout: per decision epoch, the leaves the robot's observation allows and the
    (robot, human) pair (``communicate`` for an asking step, with the human's reply)."""
    rows = []
    acts = list(env.robot_actions) + ["communicate"] * env.num_comm
    for i in range(len(trace["s"])):
        if not trace["live"][i]:
            break
        x = int(trace["x"][i])
        leaves = " or ".join(sorted(env.obs_leaves[x]))
        a = int(trace["action"][i])
        h = int(trace["h"][i])
        pair = f"({acts[a]}, {env.human_actions[h]})"
        note = "" if trace["valid"][i] else "   <- invalid"
        rows.append((leaves, pair + note))
    w = max([len("HTM possible leaves")] + [len(r[0]) for r in rows])
    lines = [f"{'HTM possible leaves':<{w}}  Robot and human action pair", "-" * (w + 32)]
    lines += [f"{a:<{w}}  {b}" for a, b in rows]
    return "\n".join(lines)


def _plot(path: pathlib.Path, budgets, curves: dict, title: str, band: str,
          xlabel: str = "training episodes", xs: dict | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, pts in curves.items():
        x = np.asarray(xs[name] if xs else budgets, float)
        m = np.array([p["mean"] for p in pts])
        if band == "sd":
            sd = np.array([p["sd"] for p in pts])
            ax.errorbar(x, m, yerr=sd, capsize=3, marker="o", ms=3, label=LABELS[name])
        else:
            lo = np.array([p["ci95_low"] for p in pts])
            hi = np.array([p["ci95_high"] for p in pts])
            ax.plot(x, m, marker="o", ms=3, label=LABELS[name])
            ax.fill_between(x, np.nan_to_num(lo, nan=m), np.nan_to_num(hi, nan=m), alpha=0.2)
    ax.axhline(HUMAN_LEVEL, color="grey", ls="--", lw=1, label="human level (Sec 4.2)")
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("errors per test trajectory")
    ax.set_title(title)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(out_dir: pathlib.Path, quick: bool = False, seed: int = 0, seeds: int | None = None,
        **options: Any) -> dict:
    """Runs the Chapter 5 reproduction; returns a summary dict (see the module docstring)."""
    t0 = time.perf_counter()
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    opts, hp = _check_options(dict(options))
    runs = int(opts.get("runs") or 3)
    n_seeds = int(seeds if seeds is not None else (8 if quick else 100))
    if runs < 1 or n_seeds < 1:
        raise ValueError("runs and seeds must be >= 1")
    budgets = tuple(int(b) for b in opts.get("budgets") or (QUICK_BUDGETS if quick
                                                             else FULL_BUDGETS))
    n_test = int(opts.get("n_test", 5))
    algos = tuple(opts.get("algorithms") or ALGOS)
    for a in algos:
        if a not in ALGOS:
            raise ValueError(f"unknown algorithm {a!r}; expected some of {ALGOS}")
    devices = opts.get("devices")
    if quick and n_seeds < runs:
        n_seeds = runs
    key = jax.random.key(seed)

    results: dict[str, dict] = {}
    learners: dict[str, Any] = {}
    envs: dict[str, Any] = {}
    timings: dict[str, float] = {}
    for i_alg, name in enumerate(progress(algos, "ch5 algorithms")):
        cfg = algorithm_config(name, **hp)
        env = make_env(cfg)
        envs[name] = (env, cfg)
        k_alg = jax.random.fold_in(key, i_alg)
        ts = time.perf_counter()
        seeds_res = train_curves(jax.random.fold_in(k_alg, 1), env, cfg, budgets, n_seeds,
                                 n_test, protocol="checkpoint", devices=devices,
                                 return_learner=(name == "communicative"))
        if name == "communicative":
            learners[name] = seeds_res.pop("learner")
        if quick:
            thesis_res = {k: v[:runs] for k, v in seeds_res.items()}
        else:
            thesis_res = train_curves(jax.random.fold_in(k_alg, 0), env, cfg, budgets, runs,
                                      n_test, protocol="independent", devices=devices)
        timings[name] = time.perf_counter() - ts
        results[name] = {"thesis": thesis_res, "seeds": seeds_res}
        e = seeds_res["errors"].mean(axis=(0, 2))
        _log(f"{name}: {timings[name]:.1f} s; mean errors by budget "
             + ", ".join(f"{b}: {v:.2f}" for b, v in zip(budgets, e, strict=True)))

    config = {"task": "chair", "budgets": list(budgets), "runs": runs, "seeds": n_seeds,
              "n_test": n_test, "quick": quick, "hyperparameters_override": hp,
              "algorithms": {a: dict(vars(envs[a][1])) for a in algos},
              "observation": next(iter(envs.values()))[0].observation,
              "max_steps": {a: envs[a][0].max_steps for a in algos}}

    def rows_for(names, protocol):
        rows = []
        for name in names:
            if name not in results:
                continue
            r = results[name][protocol]
            for k, b in enumerate(budgets):
                if protocol == "thesis":
                    vals = r["errors"][:, k, :].reshape(-1)  # runs x test trajectories
                else:
                    vals = r["errors"][:, k, :].mean(-1)  # per-seed mean
                row = {"algorithm": name, "episodes": b, "values": vals}
                if name == "single_pref":
                    row["order_learned_fraction"] = float(r["order_ok"][:, k].mean())
                rows.append(row)
        return rows

    written = []
    for fig, names in FIGURES.items():
        for protocol, band in (("thesis", "sd"), ("seeds", "ci")):
            rows = rows_for(names, protocol)
            if not rows:
                continue
            fname = f"{fig}_{protocol}"
            written += write_results(out_dir, fname, rows, {**config, "protocol": protocol},
                                     seed)
            curves = {}
            for name in names:
                if name in results:
                    curves[name] = [summarise(r["values"]) for r in rows
                                    if r["algorithm"] == name]
            what = (f"{runs} runs x {n_test} trajectories, s.d." if protocol == "thesis"
                    else f"{n_seeds} seeds, 95% CI")
            _plot(out_dir / f"{fname}.png", budgets, curves, f"{fig.replace('_', '.')} "
                  f"({what})", band)
            written.append(out_dir / f"{fname}.png")

    # Fig 5.4 bottom: errors vs states visited
    sv_rows = []
    for name in ("human_watch", "hmab"):
        if name not in results:
            continue
        r = results[name]["seeds"]
        for k, b in enumerate(budgets):
            sv_rows.append({"algorithm": name, "episodes": b,
                            "decision_epochs_mean": float(r["decisions"][:, k].mean()),
                            "primitive_steps_mean": float(r["primitive_steps"][:, k].mean()),
                            "values": r["decisions"][:, k]})
    if sv_rows:
        written += write_results(out_dir, "states_visited", sv_rows,
                                 {**config, "protocol": "seeds",
                                  "values": "decision epochs per seed"}, seed)
        curves, xs = {}, {}
        for name in ("human_watch", "hmab"):
            if name in results:
                r = results[name]["seeds"]
                curves[name] = [summarise(r["errors"][:, k, :].mean(-1))
                                for k in range(len(budgets))]
                xs[name] = r["decisions"].mean(0)
        _plot(out_dir / "fig5_4_states_visited.png", budgets, curves,
              "fig5.4 bottom (errors vs decision epochs visited)", "ci",
              xlabel="states visited (decision epochs) during training", xs=xs)
        written.append(out_dir / "fig5_4_states_visited.png")

    # Table 5.3
    table = ""
    if "communicative" in learners:
        env, cfg = envs["communicative"]
        lrn = jax.tree.map(lambda a: a[0], learners["communicative"])
        trace = greedy_rollout(jax.random.fold_in(key, 99), env, cfg.tie_break, env.params(),
                               lrn, 3 * env.max_path, cfg.unvisited, cfg.test_ties)
        trace = {k: np.asarray(v) for k, v in trace.items()}
        table = format_table_5_3(env, trace)
        header = (f"Table 5.3 (hrcjax): greedy episode of MAB-RL Robot Communicative Actions "
                  f"after {budgets[-1]} training episodes (seed 0)\n")
        (out_dir / "table5_3.txt").write_text(header + table + "\n")
        written.append(out_dir / "table5_3.txt")
        print(header + table, flush=True)

    def at(name, b, protocol="thesis"):
        if name not in results or b not in budgets:
            return None
        k = budgets.index(b)
        r = results[name][protocol]
        vals = r["errors"][:, k, :].reshape(-1) if protocol == "thesis" \
            else r["errors"][:, k, :].mean(-1)
        s = summarise(vals)
        return {"mean": s["mean"], "sd": s["sd"], "ci95": [s["ci95_low"], s["ci95_high"]]}

    def human_level_at(name):
        if name not in results:
            return None
        m = results[name]["seeds"]["errors"].mean(axis=(0, 2))
        hit = [b for b, v in zip(budgets, m, strict=True) if v <= HUMAN_LEVEL]
        return hit[0] if hit else None

    ours = {}
    for name in algos:
        ours[name] = {
            "errors_at": {str(b): {"thesis_protocol": at(name, b),
                                   "seeds_protocol": at(name, b, "seeds")}
                          for b in (30, 40, 50, 200) if b in budgets},
            "human_level_at": human_level_at(name),
            "decision_epochs": {str(b): float(results[name]["seeds"]["decisions"][:, k].mean())
                                for k, b in enumerate(budgets)},
            "primitive_steps": {str(b): float(
                results[name]["seeds"]["primitive_steps"][:, k].mean())
                for k, b in enumerate(budgets)},
            "seconds": timings[name],
        }
        if name == "communicative":
            ours[name]["asks_per_test_trajectory"] = {
                str(b): float(results[name]["seeds"]["asks"][:, k].mean())
                for k, b in enumerate(budgets)}
        if name == "single_pref":
            ours[name]["order_learned_fraction"] = {
                str(b): float(results[name]["seeds"]["order_ok"][:, k].mean())
                for k, b in enumerate(budgets)}
    summary = {"thesis": THESIS, "hrcjax": ours, "config": config,
               "wall_seconds": time.perf_counter() - t0,
               "files": [str(p) for p in written]}
    (out_dir / "ch5_summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    _log(f"done in {summary['wall_seconds']:.1f} s -> {out_dir}")
    return summary
