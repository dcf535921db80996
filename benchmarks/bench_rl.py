"""Benchmark: MAB-RL Human Watch as a plain Python/NumPy loop vs hrcjax's jitted sweep.

Measures, side by side in one run:

* environment steps per second (decision epochs) at 1, 16 and 256 seeds: the plain loop (one
  seed after the other, NumPy tables, Python control flow -- the way the thesis's code would
  run; episodes from the start state) and hrcjax (:func:`hrcjax.rl.train_curves`, compile
  excluded) under each learner profile (:data:`hrcjax.rl.PROFILES`: ``thesis``, whose
  episodes start at random HTM states, and ``previous``) in the same run;
* compile time of each algorithm (first call minus a second identical call), also beside
  every steps/s figure (the compile of that seed count's shape, tracing included);
* the wall time of the 100-seed Fig 5.1 sweep (5 algorithms, budgets up to 5000, checkpoint
  protocol, compilation included).

With ``--devices N`` the CPU is split into N JAX devices and every hrcjax figure is also
measured with the seeds sharded over them (each device runs its own loop).

Usage::

    python benchmarks/bench_rl.py [--quick] [--steps-only] [--seeds 1,16,256] [--repeats 3]
        [--algorithms human_watch,hmab] [--devices 2] [--out results.json]

``--out`` writes the figures in the shape of ``benchmarks/bench_json.py`` (cost: seconds per
environment step; the baseline ``hrcjax`` is Human Watch under the ``previous`` profile, whose
episodes start at the start state as the plain loop's do).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
import numpy as np
from bench_json import machine, row, workload, write

from hrcjax.rl import PROFILES, algorithm_config, make_env, train_curves

FIG51 = ("single", "human_watch", "robot_watch", "communicative", "hmab")
BUDGETS = (1, 2, 5, 10, 20, 30, 40, 50, 100, 200, 500, 1000, 2000, 5000)


def numpy_human_watch(env, n_seeds: int, n_episodes: int, seed: int = 0) -> tuple[int, float]:
    """Plain-loop MAB-RL Human Watch (Alg 2) on the same tables; returns (steps, seconds).

    The same algorithm as hrcjax's default (``unvisited="robot"``): a robot action never tried
    in a row is worth 0, a tried one its best experienced value over the human actions; the
    greedy action is the best robot action (ties uniformly at random), the Nash value of a row
    the best robot action's value; a first update starts from 0. Like hrcjax's loop it keeps
    each row's robot-action values ``v`` up to date instead of recomputing them from ``q``."""
    T = env.tables
    obs = np.asarray(T.obs)
    valid = np.asarray(T.valid)
    trans = np.asarray(T.trans_next)[..., 0]
    terminal = np.asarray(T.terminal)
    hw_cdf = np.asarray(T.hw_cdf)
    X, R, H = env.num_obs, env.R, env.H
    alpha, gamma = 0.2, 0.9
    rng = np.random.default_rng(seed)
    steps = 0
    t0 = time.perf_counter()
    for _ in range(n_seeds):
        q = np.zeros((X, R, H))
        seen = np.zeros((X, R, H), bool)
        v = np.zeros((X, R))  # robot-action values: best experienced q over h, 0 if untried
        for _ in range(n_episodes):
            s, t = 0, 0
            while not terminal[s] and t < env.max_steps:
                x = obs[s]
                if rng.random() < 0.7:
                    best = np.flatnonzero(v[x] == v[x].max())
                    a = int(best[rng.integers(best.size)])
                else:
                    a = int(rng.integers(R))
                h = min(int(np.searchsorted(hw_cdf[s, a], rng.random(), side="right")), H - 1)
                ok = valid[s, a, h]
                s2 = trans[s, a, h]
                r = -1.0 if not ok else (10.0 if terminal[s2] else 0.0)
                nash = 0.0 if terminal[s2] else v[obs[s2]].max()
                q[x, a, h] = (1 - alpha) * q[x, a, h] + alpha * (r + gamma * nash)
                seen[x, a, h] = True
                v[x, a] = q[x, a][seen[x, a]].max()
                s, t = s2, t + 1
                steps += 1
    return steps, time.perf_counter() - t0


def jax_steps_per_second(name: str, n_seeds: int, n_episodes: int, n_budgets: int = 2,
                         profile: str = "thesis", repeats: int = 1,
                         rates: dict | None = None, devices=None) -> tuple[float, float]:
    """(steps/s excluding compile, compile seconds) of one algorithm under ``profile``: the
    best of ``repeats`` timed calls after a first (compiling) one. The budget count fixes
    the compiled shape; use a count not used before in the process to measure compilation.
    ``rates``, if given, also receives ``episodes_per_s`` (training episodes of all seeds per
    second, the best call) and ``steps_per_episode``. ``devices``: shard the seeds over these
    devices (:func:`hrcjax.rl.train_curves`)."""
    cfg = algorithm_config(name, profile=profile)
    env = make_env(cfg)
    budgets = [max(1, n_episodes * (i + 1) // n_budgets) for i in range(n_budgets)]
    budgets = sorted(set(budgets))
    t0 = time.perf_counter()
    train_curves(jax.random.key(0), env, cfg, budgets, n_seeds, devices=devices)
    first = time.perf_counter() - t0
    best_rate, second = 0.0, first
    for i in range(repeats):
        t0 = time.perf_counter()
        res = train_curves(jax.random.key(1 + i), env, cfg, budgets, n_seeds, devices=devices)
        sec = time.perf_counter() - t0
        second = min(second, sec)
        best_rate = max(best_rate, int(res["decisions"][:, -1].sum()) / sec)
        if rates is not None:
            rates["episodes_per_s"] = max(rates.get("episodes_per_s", 0.0),
                                          n_seeds * budgets[-1] / sec)
            rates["steps_per_episode"] = float(res["decisions"][:, -1].mean()) / budgets[-1]
    return best_rate, max(first - second, 0.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer episodes, skip the sweep")
    ap.add_argument("--steps-only", action="store_true",
                    help="only the steps/s part (no compile times, no sweep)")
    ap.add_argument("--seeds", default="1,16,256", help="seed counts of the steps/s part")
    ap.add_argument("--algorithms", default="human_watch",
                    help="algorithms of the hrcjax steps/s part (comma separated)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="timed calls per hrcjax steps/s figure (the best is reported)")
    ap.add_argument("--devices", type=int, default=1,
                    help="N > 1: split the CPU into N JAX devices and also report every hrcjax "
                         "steps/s figure with the seeds sharded over them")
    ap.add_argument("--out", help="write the numbers as JSON here")
    args = ap.parse_args()
    if args.devices > 1:
        from hrcjax.sharding import use_cpu_cores

        use_cpu_cores(args.devices)  # before JAX starts its backends
    sharded = {f"{len(jax.devices())}dev": jax.devices()} if args.devices > 1 else {}
    info = machine()
    out: dict = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                             "jax": jax.__version__, "devices": str(jax.devices()),
                             "loadavg_start": os.getloadavg()}}
    env = make_env(algorithm_config("human_watch", profile="previous"))
    rows = []
    for n in (int(v) for v in args.seeds.split(",")):
        n_ep_np = {1: 200, 16: 50}.get(n, 4) // (4 if args.quick else 1) or 1
        steps, sec = numpy_human_watch(env, n, n_ep_np)
        np_rate = steps / sec
        row = {"seeds": n, "numpy_steps_per_s": np_rate}
        for name in args.algorithms.split(","):
            for profile in PROFILES:
                rates: dict = {}
                jx_rate, comp = jax_steps_per_second(name, n, 100 if args.quick else 400,
                                                     profile=profile, repeats=args.repeats,
                                                     rates=rates)
                tag = "" if name == "human_watch" else f"{name}_"
                row[f"hrcjax_{tag}{profile}_steps_per_s"] = jx_rate
                row[f"hrcjax_{tag}{profile}_episodes_per_s"] = rates["episodes_per_s"]
                row[f"hrcjax_{tag}{profile}_compile_s"] = comp
                print(f"seeds {n:4d} {name:14s} {profile:8s}: numpy (human watch) "
                      f"{np_rate:12,.0f} steps/s   hrcjax {jx_rate:12,.0f} steps/s   "
                      f"x{jx_rate / np_rate:7.1f}   {rates['episodes_per_s']:10,.0f} "
                      f"episodes/s ({rates['steps_per_episode']:.1f} steps each)   "
                      f"compile {comp:5.2f} s", flush=True)
                for label, devs in sharded.items():
                    sh_rate, sh_comp = jax_steps_per_second(
                        name, n, 100 if args.quick else 400, profile=profile,
                        repeats=args.repeats, devices=devs)
                    row[f"hrcjax_{tag}{profile}_{label}_steps_per_s"] = sh_rate
                    row[f"hrcjax_{tag}{profile}_{label}_compile_s"] = sh_comp
                    print(f"seeds {n:4d} {name:14s} {profile:8s}: sharded over {label}: "
                          f"hrcjax {sh_rate:12,.0f} steps/s   x{sh_rate / jx_rate:5.2f} of one "
                          f"device   compile {sh_comp:5.2f} s", flush=True)
        rows.append(row)
    out["steps_per_second"] = rows
    if args.steps_only:
        _finish(out, args, info)
        return
    comp = {}
    for name in ("single", "single_pref", "human_watch", "robot_watch", "communicative",
                 "hmab"):
        _, c = jax_steps_per_second(name, 8, 12, n_budgets=3)  # shapes not compiled before
        comp[name] = c
        print(f"compile {name:14s} {c:6.2f} s", flush=True)
    out["compile_seconds"] = comp
    if not args.quick:
        t0 = time.perf_counter()
        per = {}
        for name in FIG51:
            ts = time.perf_counter()
            cfg = algorithm_config(name)  # the thesis profile
            train_curves(jax.random.key(0), make_env(cfg), cfg, BUDGETS, 100)
            per[name] = time.perf_counter() - ts
            print(f"fig5.1 sweep {name:14s} {per[name]:6.1f} s", flush=True)
        total = time.perf_counter() - t0
        out["fig51_sweep_seconds"] = {"total": total, **per}
        print(f"fig5.1 100-seed sweep: {total:.1f} s", flush=True)
    _finish(out, args, info)


def _method(key: str) -> str | None:
    """The JSON method name of a ``hrcjax_..._steps_per_s`` key of a steps/s row."""
    parts = key.removeprefix("hrcjax_").removesuffix("_steps_per_s").split("_")
    profile_at = next(i for i, p in enumerate(parts) if p in PROFILES)
    name, profile, devs = "_".join(parts[:profile_at]), parts[profile_at], parts[profile_at + 1:]
    if not name and profile == "previous" and not devs:
        return "hrcjax"
    label = [name.replace("_", " ")] if name else []
    return "hrcjax " + ", ".join([*label, f"`{profile}` profile", *devs])


def json_rows(out: dict, args: argparse.Namespace) -> tuple[list[dict], list[dict]]:
    """(workloads, rows) in the shape of ``bench_json``."""
    n_ep = 100 if args.quick else 400
    wls = [workload("rl_steps", "Chapter 5 learner: environment steps", ["seeds"],
                    "us per environment step", 1e6,
                    fixed={"task": "chair", "episodes": n_ep},
                    about="MAB-RL Human Watch (Alg 2, Table 5.2): hrcjax `rl.train_curves` "
                    f"(one jitted loop vmapped over seeds, {n_ep} episodes, best of "
                    f"{args.repeats} calls, compile excluded) against the same algorithm as a "
                    "plain Python / NumPy loop over seeds, episodes and steps; `hrcjax` runs the "
                    "`previous` profile, whose episodes start at the start state as the loop's "
                    "do, the `thesis` profile starts them at random HTM states (shorter "
                    "episodes)")]
    rows = []
    for r in out["steps_per_second"]:
        size = {"seeds": r["seeds"]}
        rows.append(row("rl_steps", size, "NumPy loop", 1 / r["numpy_steps_per_s"]))
        for key, rate in r.items():
            if key.startswith("hrcjax_") and key.endswith("_steps_per_s"):
                comp = r.get(key.replace("_steps_per_s", "_compile_s"))
                rows.append(row("rl_steps", size, _method(key), 1 / rate, compile_s=comp))
    if "compile_seconds" in out:
        wls.append(workload("rl_compile", "Chapter 5 learners: compile time", ["algorithm"],
                            "s to compile", about="first call minus a second identical call, "
                            "8 seeds, budgets (4, 8, 12)"))
        rows += [row("rl_compile", {"algorithm": n}, "hrcjax", c)
                 for n, c in out["compile_seconds"].items()]
    if "fig51_sweep_seconds" in out:
        wls.append(workload("rl_fig51", "Fig 5.1 sweep, 100 seeds", ["algorithm"],
                            "s wall, compilation included", about="`train_curves` of each Fig "
                            f"5.1 algorithm, 100 seeds, budgets {BUDGETS}, `thesis` profile"))
        rows += [row("rl_fig51", {"algorithm": n}, "hrcjax", c)
                 for n, c in out["fig51_sweep_seconds"].items()]
    return wls, rows


def _finish(out: dict, args: argparse.Namespace, info: dict) -> None:
    out["machine"]["loadavg_end"] = os.getloadavg()
    print(f"load average start {out['machine']['loadavg_start']}, end "
          f"{out['machine']['loadavg_end']}")
    if args.out:
        wls, rows = json_rows(out, args)
        write(args.out, "benchmarks/bench_rl.py", {**info, "jax_devices": len(jax.devices())},
              wls, rows)


if __name__ == "__main__":
    main()
