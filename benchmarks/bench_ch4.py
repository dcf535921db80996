"""Wall time of the Chapter 4 sweeps at thesis size (issue: Fig 4.5 in under 60 s on 2 cores).

    python benchmarks/bench_ch4.py [--figure fig4_5] [--runs 10] [--iters 50]
                                   [--buckets 16 64] [--no-sweep] [--no-table]
    python benchmarks/bench_ch4.py --fit-runs [--figure fig4_12] [--runs 100]
                                   [--states 16 64 128 256] [--repeats 2]

1. The whole sweep as ``hrcjax reproduce`` runs it (:func:`hrcjax.experiments.ch4.sweep`, with
   its background compilation), in a fresh Python process, compilation included, no persistent
   compilation cache: the issue's target number.
2. Per number of hidden states K (in this process, compiled shapes shared across K as the
   sweep shares them): the first call (compile, if its padded shape is new, + run) and a second
   call with new keys (steady state), wall and CPU seconds, and the totals.

``--fit-runs`` instead times the fit stage alone (EM of every run, as the sweep calls it) with
the runs vmapped and with them mapped one after another (``lax.map``), interleaved, best of
``--repeats`` steady calls each, on one device or sharded over ``--devices`` CPU devices as
``hrcjax reproduce`` shards them (whether batching the runs is faster;
``sweep(..., fit_runs=)``, :data:`hrcjax.experiments.ch4.FIT_RUNS`).

No persistent XLA cache is enabled here (only ``hrcjax reproduce`` turns it on).
``--out FILE.json`` writes the figures in the shape of ``benchmarks/bench_json.py`` (cost:
seconds per K of the sweep, or of the fit stage with ``--fit-runs``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import subprocess
import sys
import time

import jax
import numpy as np
from bench_json import machine, row, workload, write

from hrcjax.experiments import ch4
from hrcjax.experiments.ch4 import EXPERIMENTS, engine, padded_size, sweep_states
from hrcjax.experiments.ch4.config import stage_config

_SWEEP = """
import dataclasses, time, os
t0, c0 = time.perf_counter(), time.process_time()
import jax
from hrcjax.experiments.ch4 import EXPERIMENTS, sweep
assert jax.config.jax_compilation_cache_dir is None
cfg = dataclasses.replace(EXPERIMENTS[{figure!r}], runs={runs}, em_iters={iters})
res = sweep(cfg, seed=0, show_progress=False, buckets={buckets!r})
print(f"{{time.perf_counter() - t0:.1f}} {{time.process_time() - c0:.1f}}")
"""


def _fresh_sweep(figure: str, runs: int, iters: int, buckets: tuple[int, ...] | None) -> str:
    """The printed line of one whole sweep in a fresh process (wall and CPU seconds)."""
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["HRCJAX_CACHE"] = "off"
    code = _SWEEP.format(figure=figure, runs=runs, iters=iters, buckets=buckets)
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    return (f"whole sweep, fresh process, compilation included: {out[0]} s wall, {out[1]} s "
            f"CPU (load {load:.2f} -> {os.getloadavg()[0]:.2f})")


def _cpu_timed(fn, *args, **kwargs) -> tuple[float, float, object]:
    """``(wall s, CPU s, result)`` of one call, waited for."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = jax.block_until_ready(fn(*args, **kwargs))
    return time.perf_counter() - t0, time.process_time() - c0, out


def fit_runs_table(cfg: ch4.Ch4Config, buckets: tuple[int, ...] | None, repeats: int,
                   devices: int = 1) -> list[dict]:
    """The fit stage per K, runs vmapped against runs mapped (``lax.map``), same inputs; with
    ``devices > 1`` the runs are sharded over that many CPU devices as ``hrcjax reproduce``
    shards them (:func:`hrcjax.sharding.shard_runs`). Returns the ``bench_json`` rows."""
    from hrcjax.sharding import shard_runs

    rows = []
    print(f"# fit stage on {len(jax.devices()[:devices])} device(s)")
    print(f"{'K':>5} {'padded':>6} {'vmap s':>8} {'map s':>8} {'vmap cpu s':>11} "
          f"{'map cpu s':>10} {'vmap/map':>9} {'same bits':>10}")
    fit_cfg = stage_config(cfg, ch4.FIT_FIELDS)
    for k in cfg.states:
        keys = jax.random.split(jax.random.fold_in(jax.random.key(0), k), cfg.runs)
        data = engine.run_data(cfg, keys)
        kp = padded_size(k, buckets)
        k_arr = jax.numpy.asarray(k, "int32")
        args = (keys, data["train_obs"], data["train_mask"])
        fns = {}
        for m in (False, True):
            f = engine.compiled_fit(fit_cfg, kp, m)
            fns[m] = ((lambda *b, f=f, ka=k_arr: f(*b, ka)) if devices == 1 else
                      (lambda *b, f=f, ka=k_arr: shard_runs(lambda x: f(*x, ka), b,
                                                            devices=jax.devices()[:devices])))
        outs = {m: jax.block_until_ready(f(*args)) for m, f in fns.items()}  # compile
        best = {m: (np.inf, np.inf) for m in fns}
        for _ in range(repeats):
            for m, f in fns.items():
                wall, cpu, _ = _cpu_timed(f, *args)
                best[m] = min(best[m], (wall, cpu))
        same = all(bool(np.array_equal(a, b)) for a, b in
                   zip(jax.tree.leaves(outs[False]), jax.tree.leaves(outs[True]), strict=True))
        v, m = best[False], best[True]
        print(f"{k:>5} {kp:>6} {v[0]:>8.2f} {m[0]:>8.2f} {v[1]:>11.2f} {m[1]:>10.2f} "
              f"{v[0] / m[0]:>9.2f} {str(same):>10}", flush=True)
        rows += [row("ch4_fit_runs", {"K": k}, "hrcjax", v[0], padded=kp, cpu_s=v[1]),
                 row("ch4_fit_runs", {"K": k}, "hrcjax, runs mapped (`lax.map`)", m[0],
                     padded=kp, cpu_s=m[1], same_bits=same)]
    print(f"# load {os.getloadavg()[0]:.2f}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figure", default="fig4_5", choices=sorted(EXPERIMENTS))
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--iters", type=int, default=50)
    ap.add_argument("--states", type=int, nargs="*", default=None)
    ap.add_argument("--buckets", type=int, nargs="*", default=None,
                    help="state padding sizes (default: ch4.STATE_BUCKETS; none given: no padding)")
    ap.add_argument("--no-sweep", action="store_true", help="skip the fresh-process sweep")
    ap.add_argument("--no-table", action="store_true", help="skip the per-K table")
    ap.add_argument("--fit-runs", action="store_true",
                    help="only time the fit stage, runs vmapped against runs mapped")
    ap.add_argument("--repeats", type=int, default=2, help="steady calls per variant (--fit-runs)")
    ap.add_argument("--devices", type=int, default=1,
                    help="CPU devices to shard the runs over (--fit-runs; 2 as hrcjax reproduce)")
    ap.add_argument("--profile", choices=sorted(ch4.PROFILES), default=None,
                    help="apply a reading profile (--fit-runs; default: the config's fields)")
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    args = ap.parse_args()
    info = machine()
    if args.devices > 1:
        from hrcjax.sharding import use_cpu_cores

        use_cpu_cores(args.devices)
    buckets = None if args.buckets is None else tuple(args.buckets)
    cfg = dataclasses.replace(EXPERIMENTS[args.figure], runs=args.runs, em_iters=args.iters)
    if args.states:
        cfg = dataclasses.replace(cfg, states=tuple(args.states))
    print(f"# {cfg.name}: {cfg.num_train} training trajectories, {cfg.runs} runs, "
          f"labels {cfg.label_counts}, {cfg.em_iters} EM iterations, state padding "
          f"{'default' if buckets is None else buckets}")
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"jax {jax.__version__}, load {os.getloadavg()[0]:.2f}", flush=True)
    if args.fit_runs:
        if args.profile:
            cfg = ch4.apply_profile(cfg, args.profile)
            print(f"# profile {args.profile}: init {cfg.init}, labelled {cfg.labelled}")
        rows = fit_runs_table(cfg, buckets, args.repeats, args.devices)
        if args.out:
            wl = workload("ch4_fit_runs", f"Chapter 4 fit stage ({cfg.name}), runs vmapped or "
                          "mapped", ["K"], "s per fit stage", fixed={"runs": cfg.runs},
                          about=f"EM of every run ({cfg.em_iters} iterations), best of "
                          f"{args.repeats} steady calls, {args.devices} device(s); hrcjax "
                          "vmaps the runs by default")
            write(args.out, "benchmarks/bench_ch4.py", info, [wl], rows)
        return
    whole = ""
    if not args.no_sweep:
        if args.states:
            print("# (the fresh-process sweep runs the figure's own K list)")
        whole = _fresh_sweep(args.figure, args.runs, args.iters, buckets)
        print(whole, flush=True)
    if args.no_table:
        return
    print(f"{'K':>5} {'padded':>6} {'first call s':>13} {'steady s':>9} {'first cpu s':>12} "
          f"{'steady cpu s':>13}")
    tot = [0.0, 0.0, 0.0, 0.0]
    rows = []
    master = jax.random.key(0)
    for k in cfg.states:
        first = _cpu_timed(sweep_states, cfg, k,
                           jax.random.split(jax.random.fold_in(master, k), cfg.runs),
                           buckets=buckets)
        steady = _cpu_timed(sweep_states, cfg, k,
                            jax.random.split(jax.random.fold_in(master, k + 1), cfg.runs),
                            buckets=buckets)
        times = (first[0], steady[0], first[1], steady[1])
        tot = [a + b for a, b in zip(tot, times, strict=True)]
        print(f"{k:>5} {padded_size(k, buckets):>6} {times[0]:>13.2f} {times[1]:>9.2f} "
              f"{times[2]:>12.2f} {times[3]:>13.2f}", flush=True)
        size, kp = {"K": k}, padded_size(k, buckets)
        rows += [row("ch4_sweep", size, "hrcjax", times[1], padded=kp, cpu_s=times[3]),
                 row("ch4_sweep", size, "hrcjax first call (compile + run)", times[0],
                     padded=kp, cpu_s=times[2])]
    print(f"total: {tot[0]:.1f} s with compilation, {tot[1]:.1f} s steady state (CPU {tot[2]:.1f}"
          f" / {tot[3]:.1f} s); load {os.getloadavg()[0]:.2f}")
    if args.out:
        about = (f"`ch4.sweep_states` of every K ({cfg.num_train} training trajectories, "
                 f"{cfg.runs} runs, labels {cfg.label_counts}, {cfg.em_iters} EM iterations): "
                 "a first call (compiles where its padded K is new) and a steady call with new "
                 "keys" + (f"; {whole}" if whole else ""))
        wl = workload("ch4_sweep", f"Chapter 4 sweep ({cfg.name}) per number of states",
                      ["K"], "s per K", fixed={"runs": cfg.runs}, about=about)
        write(args.out, "benchmarks/bench_ch4.py", info, [wl], rows)


if __name__ == "__main__":
    main()
