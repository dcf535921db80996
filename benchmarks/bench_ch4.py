"""Wall time of the Chapter 4 sweeps at thesis size (issue: Fig 4.5 in under 60 s on 2 cores).

    python benchmarks/bench_ch4.py [--figure fig4_5] [--runs 10] [--iters 50]
                                   [--buckets 16 64] [--no-sweep] [--no-table]

1. The whole sweep as ``hrcjax reproduce`` runs it (:func:`hrcjax.experiments.ch4.sweep`, with
   its background compilation), in a fresh Python process, compilation included, no persistent
   compilation cache: the issue's target number.
2. Per number of hidden states K (in this process, compiled shapes shared across K as the
   sweep shares them): the first call (compile, if its padded shape is new, + run) and a second
   call with new keys (steady state), wall and CPU seconds, and the totals.

No persistent XLA cache is enabled here (only ``hrcjax reproduce`` turns it on).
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

from hrcjax.experiments.ch4 import EXPERIMENTS, padded_size, sweep_states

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
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["HRCJAX_CACHE"] = "off"
    code = _SWEEP.format(figure=figure, runs=runs, iters=iters, buckets=buckets)
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    return (f"whole sweep, fresh process, compilation included: {out[0]} s wall, {out[1]} s "
            f"CPU (load {load:.2f} -> {os.getloadavg()[0]:.2f})")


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
    args = ap.parse_args()
    buckets = None if args.buckets is None else tuple(args.buckets)
    cfg = dataclasses.replace(EXPERIMENTS[args.figure], runs=args.runs, em_iters=args.iters)
    if args.states:
        cfg = dataclasses.replace(cfg, states=tuple(args.states))
    print(f"# {cfg.name}: {cfg.num_train} training trajectories, {cfg.runs} runs, "
          f"labels {cfg.label_counts}, {cfg.em_iters} EM iterations, state padding "
          f"{'default' if buckets is None else buckets}")
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"jax {jax.__version__}, load {os.getloadavg()[0]:.2f}", flush=True)
    if not args.no_sweep:
        if args.states:
            print("# (the fresh-process sweep runs the figure's own K list)")
        print(_fresh_sweep(args.figure, args.runs, args.iters, buckets), flush=True)
    if args.no_table:
        return
    print(f"{'K':>5} {'padded':>6} {'first call s':>13} {'steady s':>9} {'first cpu s':>12} "
          f"{'steady cpu s':>13}")
    tot = [0.0, 0.0, 0.0, 0.0]
    master = jax.random.key(0)
    for k in cfg.states:
        keys = jax.random.split(jax.random.fold_in(master, k), cfg.runs)
        t0, c0 = time.perf_counter(), time.process_time()
        sweep_states(cfg, k, keys, buckets=buckets)
        t1, c1 = time.perf_counter(), time.process_time()
        sweep_states(cfg, k, jax.random.split(jax.random.fold_in(master, k + 1), cfg.runs),
                     buckets=buckets)
        t2, c2 = time.perf_counter(), time.process_time()
        row = (t1 - t0, t2 - t1, c1 - c0, c2 - c1)
        tot = [a + b for a, b in zip(tot, row, strict=True)]
        print(f"{k:>5} {padded_size(k, buckets):>6} {row[0]:>13.2f} {row[1]:>9.2f} "
              f"{row[2]:>12.2f} {row[3]:>13.2f}", flush=True)
    print(f"total: {tot[0]:.1f} s with compilation, {tot[1]:.1f} s steady state (CPU {tot[2]:.1f}"
          f" / {tot[3]:.1f} s); load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
