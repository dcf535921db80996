"""Wall time of the Chapter 4 sweeps at thesis size (issue: Fig 4.5 in under 60 s on 2 cores).

    python benchmarks/bench_ch4.py [--figure fig4_5] [--runs 10] [--iters 50]

Reports, per number of hidden states K, the first call (compile + run) and a second call with
new keys (steady state: the compiled function is reused), and the whole sweep's total.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time

import jax

from hrcjax.experiments.ch4 import EXPERIMENTS, sweep_states


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figure", default="fig4_5", choices=sorted(EXPERIMENTS))
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--iters", type=int, default=50)
    ap.add_argument("--states", type=int, nargs="*", default=None)
    args = ap.parse_args()
    cfg = dataclasses.replace(EXPERIMENTS[args.figure], runs=args.runs, em_iters=args.iters)
    if args.states:
        cfg = dataclasses.replace(cfg, states=tuple(args.states))
    print(f"# {cfg.name}: {cfg.num_train} training trajectories, {cfg.runs} runs, "
          f"labels {cfg.label_counts}, {cfg.em_iters} EM iterations")
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"jax {jax.__version__}, load {os.getloadavg()[0]:.2f}")
    print(f"{'K':>5} {'first call s':>13} {'steady s':>9}")
    total_first = total_steady = 0.0
    master = jax.random.key(0)
    for k in cfg.states:
        keys = jax.random.split(jax.random.fold_in(master, k), cfg.runs)
        t0 = time.perf_counter()
        sweep_states(cfg, k, keys)
        t1 = time.perf_counter()
        sweep_states(cfg, k, jax.random.split(jax.random.fold_in(master, k + 1), cfg.runs))
        t2 = time.perf_counter()
        total_first += t1 - t0
        total_steady += t2 - t1
        print(f"{k:>5} {t1 - t0:>13.2f} {t2 - t1:>9.2f}", flush=True)
    print(f"total: {total_first:.1f} s with compilation, {total_steady:.1f} s steady state")


if __name__ == "__main__":
    main()
