"""Reproduction of thesis Chapter 5 (model-free learning), ``hrcjax reproduce ch5``.

Trains the single-agent Q-learning baseline (with and without the ordering preference), MAB-RL
Human Watch, Robot Watch, Robot Communicative Actions and HMAB-RL Human Watch on the chair task
(Fig 4.11) with the Table 5.2 preferences (SB for the single agent), and evaluates them as in
Sec 5.6 at every training budget. Two protocols:

* ``thesis``: the thesis's 3 independent runs per budget x 5 random test trajectories (error
  bars: s.d. over the 15 values) -- ``runs`` runs (``--runs``);
* ``seeds``: ``seeds`` seeds (``--seeds``, default 100), each one long run evaluated at every
  budget, 5 test trajectories per seed; 95% t-intervals over the seeds' means.

Every algorithm runs under each learner profile of ``profiles`` (:data:`hrcjax.rl.PROFILES`):
``thesis`` (the default: training episodes start at a random state of a random HTM trajectory,
Algs 1-5 "Start in state s ∈ S"; HMAB-RL test paths skip the states inside an option, Sec 5.6;
the communicative counter counts the human's action on every visit, Sec 5.5.2) and
``previous`` (the earlier readings), with the same keys.

Writes into ``out_dir`` (the first profile; each further one into ``out_dir/<profile>/``):
``fig5_1`` .. ``fig5_4`` result files (JSON + CSV via
:func:`hrcjax.experiments.results.write_results`) and PNG plots for both protocols,
``states_visited`` (Fig 5.4 bottom), ``table5_3.txt`` (a greedy episode of the communicative
algorithm in the form of Table 5.3, also printed); ``fig5_2_*.json`` and ``states_visited.json``
carry a ``summary`` block (the order of the algorithms at 40 episodes beside the thesis's, the
states visited by HMAB-RL at 50 episodes against Human Watch at 40). ``out_dir/ch5_summary.json``
holds the thesis's numbers beside every profile's.

Options are the fields of :class:`Ch5Config` (validated before any work by
:mod:`hrcjax.experiments.runner`): ``runs`` (3, ``--runs``), ``seeds`` (100, ``--seeds``),
``budgets``, ``n_test`` (5), ``algorithms``, ``profiles`` (both; quick: thesis), ``devices``
(shard the seeds), and any
:class:`hrcjax.rl.AlgoConfig` field as ``hp_<field>`` (applied to every algorithm).
``quick=True``: budgets (1, 5, 20, 50), 8 seeds (at least ``runs``), and the thesis protocol
taken from the first ``runs`` seeds of the same checkpointed run (one compilation per
algorithm).

Compilation: every learner program of a run is traced up front and compiled on two background
threads while earlier learners run (:func:`hrcjax.rl.compile_curves`); ``hrcjax reproduce
all`` starts them even earlier, while the chapters before this one run (:func:`warm_up`).
"""

from __future__ import annotations

import dataclasses
import pathlib
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import jax
import numpy as np

from hrcjax.experiments import runner
from hrcjax.experiments.compiles import background_compiles, lowest_priority
from hrcjax.experiments.configuration import check
from hrcjax.experiments.report.values import markers
from hrcjax.experiments.results import (
    log,
    new_figure,
    progress,
    save_figure,
    summarise,
    write_json,
    write_results,
)
from hrcjax.io.atomic import atomic_write
from hrcjax.rl import (
    LABELS,
    PROFILES,
    algorithm_config,
    compile_curves,
    greedy_rollout,
    make_env,
    train_curves,
)

__all__ = ["Ch5Config", "HUMAN_LEVEL", "THESIS", "default_config", "format_table_5_3",
           "plot_learning_curves", "run", "run_config", "start_compiles", "stop_warm_up",
           "warm_up", "warm_up_futures"]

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

THESIS_ORDER_40 = ("human_watch", "hmab", "robot_watch", "communicative")
"""Fig 5.2's order at 40 episodes, best first (Sec 5.6)."""

FIGURES = {
    "fig5_1": ("single", "human_watch", "robot_watch", "communicative", "hmab"),
    "fig5_2": ("human_watch", "robot_watch", "communicative", "hmab"),
    "fig5_3": ("single", "single_pref"),
    "fig5_4": ("human_watch", "hmab"),
}


@dataclasses.dataclass(frozen=True)
class Ch5Config:
    """Options of ``hrcjax reproduce ch5``.

    Attributes:
        runs: independent runs per budget of the thesis protocol (``--runs``; thesis 3).
        seeds: seeds of the checkpointed protocol (``--seeds``; None: 100, quick 8 but at least
            ``runs``, see :attr:`num_seeds`).
        budgets: training budgets (episodes), strictly increasing.
        n_test: test trajectories per run / seed (Sec 5.6: 5).
        algorithms: which of ``ALGOS`` to train.
        hp: :class:`hrcjax.rl.AlgoConfig` overrides applied to every algorithm (options
            ``hp_<field>``), on top of the profile.
        profiles: the learner profiles to run (:data:`hrcjax.rl.PROFILES`; default both,
            ``--quick`` the thesis profile only): the first writes into the output folder,
            each further one into a sub-folder of its name.
        devices: devices (or a mesh) to shard the seeds over (Python API only).
        quick: the ``--quick`` sizes, and the thesis protocol read from the first ``runs`` seeds
            of the checkpointed run (set by the runner, not an option).
    """

    runs: int = 3
    seeds: int | None = None
    budgets: tuple[int, ...] = FULL_BUDGETS
    n_test: int = 5
    algorithms: tuple[str, ...] = ALGOS
    hp: dict[str, Any] = dataclasses.field(default_factory=dict)
    profiles: tuple[str, ...] = ("thesis", "previous")
    devices: Any = None
    quick: bool = False

    @property
    def num_seeds(self) -> int:
        """``seeds``, or its default: 100, quick ``max(8, runs)``."""
        if self.seeds is not None:
            return self.seeds
        return max(8, self.runs) if self.quick else 100

    def validate(self) -> None:
        """Refuses impossible values (:class:`~hrcjax.experiments.configuration.InvalidField`)."""
        check(self.runs >= 1, "runs", "must be >= 1")
        check(self.seeds is None or self.seeds >= 1, "seeds", "must be >= 1")
        check(not self.quick or self.num_seeds >= self.runs, "seeds",
              f"must be >= runs ({self.runs}) with --quick (the thesis protocol reads the first "
              "runs seeds of the checkpointed run)")
        b = self.budgets
        rising = all(x < y for x, y in zip(b[:-1], b[1:], strict=True))
        check(len(b) >= 1 and min(b) >= 0 and rising, "budgets",
              f"must be non-empty, >= 0 and strictly increasing, got {list(b)}")
        check(self.n_test >= 1, "n_test", "must be >= 1")
        bad = [a for a in self.algorithms if a not in ALGOS]
        check(len(self.algorithms) >= 1 and not bad, "algorithms",
              f"expected some of {ALGOS}, got {list(self.algorithms)}")
        bad = [p for p in self.profiles if p not in PROFILES]
        check(len(self.profiles) >= 1 and not bad
              and len(set(self.profiles)) == len(self.profiles), "profiles",
              f"expected distinct names of {tuple(PROFILES)}, got {list(self.profiles)}")
        for name in self.algorithms:
            try:
                for p in self.profiles:
                    algorithm_config(name, profile=p, **self.hp)
            except (TypeError, ValueError) as e:
                raise runner.InvalidField("hp", str(e)) from None


def default_config(quick: bool = False) -> Ch5Config:
    """The thesis protocol, or the quick one (budgets 1, 5, 20, 50)."""
    if quick:
        return Ch5Config(budgets=QUICK_BUDGETS, profiles=("thesis",), quick=True)
    return Ch5Config()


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


def plot_learning_curves(path: pathlib.Path, budgets, curves: dict, title: str, band: str,
          xlabel: str = "training episodes", xs: dict | None = None,
          labels: dict | None = None, human_level: float | None = HUMAN_LEVEL,
          thesis: tuple = ()) -> None:
    """Errors vs training episodes (or ``xs``) per learner, with s.d. bars or 95% bands; the
    thesis's printed values ``thesis`` (:func:`hrcjax.experiments.report.values.markers`) as
    diamonds in their learner's colour, with their s.d."""
    labels = LABELS if labels is None else labels
    fig, ax = new_figure((7, 4.2))
    colours = {}
    for name, pts in curves.items():
        x = np.asarray(xs[name] if xs else budgets, float)
        m = np.array([p["mean"] for p in pts])
        if band == "sd":
            sd = np.array([p["sd"] for p in pts])
            line = ax.errorbar(x, m, yerr=sd, capsize=3, marker="o", ms=3,
                               label=labels[name]).lines[0]
        else:
            lo = np.array([p["ci95_low"] for p in pts])
            hi = np.array([p["ci95_high"] for p in pts])
            (line,) = ax.plot(x, m, marker="o", ms=3, label=labels[name])
            ax.fill_between(x, np.nan_to_num(lo, nan=m), np.nan_to_num(hi, nan=m), alpha=0.2)
        colours[name] = line.get_color()
    shown = False
    for mk in thesis:
        if mk.series not in colours or not isinstance(mk.x, int | float):
            continue
        ax.errorbar([mk.x], [mk.y], yerr=None if mk.sd is None else [mk.sd], fmt="D", ms=6,
                    mfc="none", color=colours[mk.series], capsize=4, zorder=5,
                    label=None if shown else "thesis (s.d.)")
        shown = True
    if human_level is not None:
        ax.axhline(human_level, color="grey", ls="--", lw=1, label="human level (Sec 4.2)")
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("errors per test trajectory")
    ax.set_title(title)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7)
    save_figure(fig, path, dpi=120)


def run(out_dir: pathlib.Path, quick: bool = False, seed: int = 0, **options: Any) -> dict:
    """Runs the Chapter 5 reproduction; returns a summary dict (see the module docstring).

    ``options`` are :class:`Ch5Config` fields (and ``hp_<AlgoConfig field>``), validated before
    any work (:func:`hrcjax.experiments.runner.resolve`).
    """
    return runner.run("ch5", out_dir, quick, seed, **options)


def run_config(out_dir: pathlib.Path, cfg: Ch5Config, seed: int = 0) -> dict:
    """The work of :func:`run` for a resolved, validated ``cfg``: every profile of
    ``cfg.profiles`` (the first into ``out_dir``, each further one into ``out_dir/<profile>``)
    with the same keys, and ``ch5_summary.json`` with all of them."""
    t0 = time.perf_counter()
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    profiles = {}
    with background_compiles(cfg.devices is None) as pool:
        compiles = start_compiles(pool, cfg) if pool is not None else {}
        for i, profile in enumerate(cfg.profiles):
            where = out_dir if i == 0 else out_dir / profile
            log("ch5", f"profile {profile!r} -> {where}")
            profiles[profile] = _run_profile(where, cfg, profile, seed, compiles)
    main = profiles[cfg.profiles[0]]
    summary = {"thesis": THESIS, "profile": cfg.profiles[0], "hrcjax": main["hrcjax"],
               "summary": main["summary"], "config": main["config"],
               "profiles": {p: {"out_dir": "." if i == 0 else p,
                                "readings": PROFILES[p], "hrcjax": r["hrcjax"],
                                "summary": r["summary"]}
                            for i, (p, r) in enumerate(profiles.items())},
               "wall_seconds": time.perf_counter() - t0,
               "files": [str(pathlib.Path(f).relative_to(out_dir))
                         for r in profiles.values() for f in r["files"]]}
    write_json(out_dir / "ch5_summary.json", summary)
    log("ch5", f"done in {summary['wall_seconds']:.1f} s -> {out_dir}")
    return summary


def _programs(cfg: Ch5Config) -> list[tuple[tuple[Any, ...], Any, Any, str, int]]:
    """The learner programs of a run, in run order: ``(key, env, algorithm config, protocol,
    seeds)``; ``key`` names the program (profile, algorithm, protocol and every setting that
    shapes it)."""
    out = []
    for profile in cfg.profiles:
        for name in cfg.algorithms:
            acfg = algorithm_config(name, profile=profile, **cfg.hp)
            env = make_env(acfg)
            shapes = [("checkpoint", cfg.num_seeds)]
            if not cfg.quick:
                shapes.append(("independent", cfg.runs))
            for protocol, n in shapes:
                key = (profile, name, protocol, n, tuple(cfg.budgets), cfg.n_test,
                       tuple(sorted(cfg.hp.items())))
                out.append((key, env, acfg, protocol, n))
    return out


_WARM: dict[tuple[Any, ...], Future] = {}  # compilations started by warm_up, by program key
_WARM_THREADS: list[threading.Thread] = []


def warm_up(cfg: Ch5Config, threads: int = 2) -> None:
    """Starts compiling ``cfg``'s learner programs (:func:`hrcjax.rl.compile_curves`) on
    ``threads`` background threads, tracing included, and returns at once; :func:`run_config`
    with the same settings then waits for them instead of compiling. ``hrcjax reproduce all``
    calls it so that Chapter 5's learners compile while the chapters before it run, and
    :func:`stop_warm_up` when it ends. The threads run at the lowest CPU priority (Linux
    ``nice`` 19, per thread), so their tracing yields to the running chapter (XLA's own
    compiler threads keep their priority). No-op with ``devices``."""
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    if cfg.devices is not None:
        return
    todo = []
    for key, env, acfg, protocol, n in _programs(cfg):
        if key not in _WARM:
            _WARM[key] = fut = Future()
            todo.append((fut, env, acfg, protocol, n))
    lock = threading.Lock()

    def work() -> None:
        lowest_priority()
        while True:
            with lock:
                if not todo:
                    return
                fut, env, acfg, protocol, n = todo.pop(0)
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                compile_curves(env, acfg, cfg.budgets, n, cfg.n_test, protocol=protocol)
            except BaseException as e:  # noqa: BLE001 -- handed to the waiting run
                fut.set_exception(e)
            else:
                fut.set_result(None)

    for i in range(min(threads, len(todo))):
        thread = threading.Thread(target=work, name=f"hrcjax-ch5-warm-up-{i}")
        _WARM_THREADS.append(thread)
        thread.start()


def warm_up_futures() -> dict[tuple[Any, ...], Future]:
    """The :func:`warm_up` compilations not yet claimed by a run, by program key (a copy)."""
    return dict(_WARM)


def stop_warm_up() -> None:
    """Cancels the :func:`warm_up` compilations not started yet and waits for the one in
    progress (an interrupted ``reproduce all`` stops within one compilation, a few
    seconds)."""
    for key, fut in list(_WARM.items()):
        if fut.cancel():
            del _WARM[key]
    while _WARM_THREADS:
        _WARM_THREADS.pop().join()


def start_compiles(pool: ThreadPoolExecutor,
                   cfg: Ch5Config) -> dict[tuple[str, ...], Future]:
    """Traces every learner program of the run (each profile x algorithm x protocol, in run
    order) and submits its XLA compilation to ``pool`` (:func:`hrcjax.rl.compile_curves`), so
    that later learners compile while earlier ones trace and run; programs that
    :func:`warm_up` started are waited for instead. Returns ``{(profile, algorithm,
    protocol): future}``."""
    futures = {}
    for key, env, acfg, protocol, n in _programs(cfg):
        fut = _WARM.pop(key, None)
        if fut is None:
            fut = compile_curves(env, acfg, cfg.budgets, n, cfg.n_test, protocol=protocol,
                                 pool=pool)
        futures[key[:3]] = fut
    return futures


def _summary_block(results: dict, budgets: tuple[int, ...], protocol: str) -> dict:
    """The order of the Fig 5.2 algorithms at 40 episodes and the Fig 5.4 states-visited
    comparison (HMAB-RL at 50 episodes against MAB-RL Human Watch at 40), with the thesis's."""
    out: dict[str, Any] = {"protocol": protocol}
    if 40 in budgets:
        k = budgets.index(40)
        means = {n: float(results[n][protocol]["errors"][:, k, :].mean())
                 for n in FIGURES["fig5_2"] if n in results}
        order = sorted(means, key=means.get)
        thesis_order = [n for n in THESIS_ORDER_40 if n in means]

        def less(a: str, b: str) -> bool | None:
            return means[a] < means[b] if a in means and b in means else None

        out["order_at_40"] = {
            "hrcjax": order, "thesis": thesis_order, "errors": means,
            "thesis_errors": {n: THESIS[n]["40"]["mean"] for n in thesis_order},
            "same_order_as_thesis": order == thesis_order,
            "human_watch < hmab": less("human_watch", "hmab"),
            "hmab < communicative": less("hmab", "communicative"),
            "robot_watch < communicative": less("robot_watch", "communicative"),
        }
    if 40 in budgets and 50 in budgets and "human_watch" in results and "hmab" in results:
        hw = results["human_watch"]["seeds"]
        hm = results["hmab"]["seeds"]
        k40, k50 = budgets.index(40), budgets.index(50)
        hw40 = float(hw["decisions"][:, k40].mean())
        hm50 = float(hm["decisions"][:, k50].mean())
        hm50p = float(hm["primitive_steps"][:, k50].mean())
        out["states_visited"] = {
            "human_watch_40_episodes": {"decision_epochs": hw40,
                                        "thesis": THESIS["human_watch"]["states_visited_40"]},
            "hmab_50_episodes": {"decision_epochs": hm50, "primitive_steps": hm50p,
                                 "thesis": THESIS["hmab"]["states_visited_50"]},
            "hmab_50_fewer_than_human_watch_40": {"decision_epochs": hm50 < hw40,
                                                  "primitive_steps": hm50p < hw40,
                                                  "thesis": True},
        }
    return out


def _run_profile(out_dir: pathlib.Path, cfg: Ch5Config, profile: str, seed: int,
                 compiles: dict[tuple[str, ...], Future] | None = None) -> dict:
    """One profile's curves, plots, Table 5.3 and summary, written into ``out_dir``
    (``compiles``: :func:`start_compiles`' futures, waited for before each call)."""
    compiles = {} if compiles is None else compiles

    def compiled(name: str, protocol: str) -> None:
        fut = compiles.pop((profile, name, protocol), None)
        if fut is not None:
            fut.result()  # re-raises an error of the background compilation

    out_dir.mkdir(parents=True, exist_ok=True)
    quick, runs, n_seeds, budgets = cfg.quick, cfg.runs, cfg.num_seeds, cfg.budgets
    n_test, algos, devices, hp = cfg.n_test, cfg.algorithms, cfg.devices, dict(cfg.hp)
    key = jax.random.key(seed)

    results: dict[str, dict] = {}
    learners: dict[str, Any] = {}
    envs: dict[str, Any] = {}
    timings: dict[str, float] = {}
    for i_alg, name in enumerate(progress(algos, f"ch5 algorithms ({profile} profile)")):
        cfg = algorithm_config(name, profile=profile, **hp)
        env = make_env(cfg)
        envs[name] = (env, cfg)
        k_alg = jax.random.fold_in(key, i_alg)
        ts = time.perf_counter()
        compiled(name, "checkpoint")
        seeds_res = train_curves(jax.random.fold_in(k_alg, 1), env, cfg, budgets, n_seeds,
                                 n_test, protocol="checkpoint", devices=devices,
                                 return_learner=(name == "communicative"))
        if name == "communicative":
            learners[name] = seeds_res.pop("learner")
        if quick:
            thesis_res = {k: v[:runs] for k, v in seeds_res.items()}
        else:
            compiled(name, "independent")
            thesis_res = train_curves(jax.random.fold_in(k_alg, 0), env, cfg, budgets, runs,
                                      n_test, protocol="independent", devices=devices)
        timings[name] = time.perf_counter() - ts
        results[name] = {"thesis": thesis_res, "seeds": seeds_res}
        e = seeds_res["errors"].mean(axis=(0, 2))
        log("ch5", f"{profile} {name}: {timings[name]:.1f} s; mean errors by budget "
             + ", ".join(f"{b}: {v:.2f}" for b, v in zip(budgets, e, strict=True)))

    config = {"task": "chair", "profile": profile, "readings": PROFILES[profile],
              "budgets": list(budgets), "runs": runs, "seeds": n_seeds,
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
            block = _summary_block(results, budgets, protocol) if fig == "fig5_2" else None
            paths = write_results(out_dir, fname, rows, {**config, "protocol": protocol},
                                  seed, summary=block)
            written += paths
            curves = {}
            for name in names:
                if name in results:
                    curves[name] = [summarise(r["values"]) for r in rows
                                    if r["algorithm"] == name]
            what = (f"{runs} runs x {n_test} trajectories, s.d." if protocol == "thesis"
                    else f"{n_seeds} seeds, 95% CI")
            plot_learning_curves(out_dir / f"{fname}.png", budgets, curves,
                                 f"{fig.replace('_', '.')} ({what})", band,
                                 thesis=tuple(markers(fig)))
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
        paths = write_results(out_dir, "states_visited", sv_rows,
                              {**config, "protocol": "seeds",
                               "values": "decision epochs per seed"}, seed,
                              summary=_summary_block(results, budgets, "seeds"))
        written += paths
        curves, xs = {}, {}
        for name in ("human_watch", "hmab"):
            if name in results:
                r = results[name]["seeds"]
                curves[name] = [summarise(r["errors"][:, k, :].mean(-1))
                                for k in range(len(budgets))]
                xs[name] = r["decisions"].mean(0)
        plot_learning_curves(out_dir / "fig5_4_states_visited.png", budgets, curves,
                             "fig5.4 bottom (errors vs decision epochs visited)", "ci",
                             xlabel="states visited (decision epochs) during training", xs=xs,
                             thesis=tuple(markers("fig5_4_states_visited")))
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
        header = (f"Table 5.3 (hrcjax, {profile} profile): greedy episode of MAB-RL Robot "
                  f"Communicative Actions after {budgets[-1]} training episodes (seed 0)\n")
        atomic_write(out_dir / "table5_3.txt", header + table + "\n")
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
    summary = _summary_block(results, budgets, "seeds")
    if summary.get("order_at_40"):
        o = summary["order_at_40"]
        log("ch5", f"{profile}: order at 40 episodes " + " < ".join(
            f"{n} {o['errors'][n]:.2f}" for n in o["hrcjax"]) + " (thesis: "
            + " < ".join(o["thesis"]) + ")")
    return {"hrcjax": ours, "summary": summary, "config": config,
            "files": [str(p) for p in written]}
