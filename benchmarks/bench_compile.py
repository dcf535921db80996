"""Benchmark: compile time and run time, separately, of the jitted entry points the
reproductions use.

For every entry point it makes a first call (trace + lower + XLA compile + run) and then a
second call with new keys / data of the same shapes (which reuses the compiled code), and
reports

* ``compile s``: XLA backend compile seconds of the first call, summed from JAX's own
  ``/jax/core/compile/backend_compile_duration`` events (``jax.monitoring``), i.e. the
  ``lower(...).compile()`` part of every jitted function the call compiled;
* ``trace+lower s``: jaxpr tracing and MLIR lowering seconds of the first call (same events);
* ``first call s`` and ``run s`` (the second call) as wall time, and the process CPU seconds
  of each (the load-independent figure on a shared machine);
* ``compiles``: how many XLA compilations the first call did (0 in the second call means the
  compiled code was reused; the script checks it).

Entry points (the shapes of the quick reproductions unless flagged otherwise):

* ``hmm.fit_em`` / ``hmm.filter`` / ``hmm.predict`` on a Ch 4 data set (chair task, object
  observations, ``--ch4-n`` trajectories, K = 16, the Ch 4 EM budget);
* ``ch4.sweep_states`` (the Ch 4 sweep's four compiled stages: training and test data, fit,
  score) for the quick Fig 4.5 configuration at K = 16;
* ``rl.train_curves`` (``hrcjax.rl.training.train_batch_small``: a small sweep, compiled at
  XLA optimisation level 1) for each Fig 5.1 algorithm, 8 seeds, budgets (1, 2, 5);
* ``dtw_distance_matrix`` (Ch 3), 16 x 16 series of length 200, no band and a 10 % band;
* Appendix A: the jitted, vmapped ``skills.simulate`` and ``skills.extrapolation`` of the
  quick reproduction (2 agent pools).

Persistent compilation cache: a plain Python process (this script by default) has none, so
every first call compiles. ``hrcjax reproduce`` turns JAX's persistent cache on
(``hrcjax/cli/common.py``: ``$HRCJAX_CACHE``, default ``~/.cache/hrcjax/xla``; only compilations of
at least 1 s are stored). ``HRCJAX_CACHE=off hrcjax reproduce ...`` disables it; clear it with
``rm -rf ~/.cache/hrcjax/xla`` (or the directory ``$HRCJAX_CACHE`` names). ``--cache DIR``
(``--cache hrcjax`` for the CLI's directory) enables the same cache here: run twice to see the
second run's first calls read from it (``compiles`` then counts cache hits as well, shown in
the ``cache hits`` column).

Usage::

    python benchmarks/bench_compile.py [--only hmm,ch4,rl,dtw,appa] [--cache DIR] [--out FILE.json]

``--out`` writes the figures in the shape of ``benchmarks/bench_json.py`` (one row per entry
point; the cost is its XLA compile seconds).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np
from bench_json import machine, row, workload, write

_EVENTS: dict[str, list[float]] = defaultdict(list)
_COMPILE = "/jax/core/compile/backend_compile_duration"
_TRACE = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
)
_CACHE_HIT = "/jax/compilation_cache/cache_retrieval_time_sec"


def _listener(event: str, duration: float, **_: object) -> None:
    _EVENTS[event].append(duration)


jax.monitoring.register_event_duration_secs_listener(_listener)


def _measure(call: Callable[[], object]) -> dict[str, float]:
    _EVENTS.clear()
    t, c = time.perf_counter(), time.process_time()
    jax.block_until_ready(call())
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    return {
        "wall": wall,
        "cpu": cpu,
        "compile": sum(_EVENTS[_COMPILE]),
        "compiles": len(_EVENTS[_COMPILE]),
        "trace": sum(sum(_EVENTS[e]) for e in _TRACE),
        "hits": len(_EVENTS[_CACHE_HIT]),
    }


ROWS: list[str] = []
RESULTS: list[dict] = []


def bench(name: str, first: Callable[[], object], second: Callable[[], object]) -> None:
    """``first`` and ``second``: the same entry point with the same shapes (new keys/data)."""
    a = _measure(first)
    b = _measure(second)
    if b["compiles"]:
        print(f"# WARNING: {name}: the second call compiled again ({b['compiles']} compilations)")
    line = (
        f"| {name} | {a['compile']:.2f} | {a['trace']:.2f} | {a['compiles']} | {a['hits']} "
        f"| {a['wall']:.2f} | {a['cpu']:.2f} | {b['wall']:.3f} | {b['cpu']:.3f} |"
    )
    ROWS.append(line)
    print(line, flush=True)
    RESULTS.append({"name": name, "first": a, "second": b})


def bench_hmm(n: int) -> None:
    from hrcjax import hmm
    from hrcjax.experiments import ch4
    from hrcjax.tasks import get_preferences, get_task
    from hrcjax.tasks.datasets import make_dataset

    cfg = ch4.EXPERIMENTS["fig4_5"]
    task = get_task("chair")
    prefs = get_preferences("SB")
    ds = [make_dataset(jax.random.key(s), task, "objects", n, prefs) for s in (0, 1)]
    obs = [np.asarray(d.obs, np.float32) for d in ds]
    mask = [np.asarray(d.mask) for d in ds]
    k = 16
    shape = "x".join(map(str, obs[0].shape))

    def fit(i: int):
        return hmm.fit_em(jax.random.key(i), obs[i], mask[i], k, num_iters=cfg.em_iters, tol=None)

    bench(f"hmm.fit_em N,T,D={shape} K={k} {cfg.em_iters} its", lambda: fit(0), lambda: fit(1))
    params = fit(0).params
    bench(
        f"hmm.filter N,T,D={shape} K={k}",
        lambda: hmm.filter(params, obs[0], mask[0]),
        lambda: hmm.filter(params, obs[1], mask[1]),
    )
    filt = hmm.filter(params, obs[0], mask[0])
    bench(
        f"hmm.predict {tuple(filt.shape)} dt=1,2",
        lambda: hmm.predict(filt, params, 1),
        lambda: hmm.predict(filt, params, 2),
    )


def bench_ch4() -> None:
    from hrcjax.experiments import ch4

    cfg = ch4.quick_config(ch4.EXPERIMENTS["fig4_5"])
    k = 16

    def call(seed: int):
        keys = jax.random.split(jax.random.key(seed), cfg.runs)
        return ch4.sweep_states(cfg, k, keys)

    bench(
        f"ch4.sweep_states quick fig4_5 K={k} ({cfg.runs} runs, data, fit and score stages)",
        lambda: call(0),
        lambda: call(1),
    )


def bench_rl() -> None:
    from hrcjax.rl import algorithm_config, make_env, train_curves

    budgets = (1, 2, 5)
    for name in ("single", "human_watch", "robot_watch", "communicative", "hmab"):
        cfg = algorithm_config(name)
        env = make_env(cfg)

        def call(seed: int, env=env, cfg=cfg):
            return train_curves(jax.random.key(seed), env, cfg, budgets, 8)

        bench(f"rl.train_curves {name} (8 seeds, budgets {budgets})", lambda: call(0),
              lambda: call(1))


def bench_dtw() -> None:
    from hrcjax.primitives.dtw import dtw_distance_matrix

    rng = np.random.default_rng(0)
    xs = [np.cumsum(rng.standard_normal((2, 16, 200)), -1).astype(np.float32) for _ in (0, 1)]
    for radius in (None, 20):
        bench(
            f"dtw_distance_matrix 16x16 L=200 radius={radius}",
            lambda r=radius: dtw_distance_matrix(xs[0][0], xs[0][1], radius=r),
            lambda r=radius: dtw_distance_matrix(xs[1][0], xs[1][1], radius=r),
        )


def bench_appa() -> None:
    from hrcjax import skills as sk

    table = sk.furniture_skills()
    config = sk.AgentSimConfig()
    sim = jax.jit(jax.vmap(lambda k: sk.simulate(k, table, config)))
    keys = [jax.random.split(jax.random.key(s), 2) for s in (0, 1)]
    bench("appA simulate (2 pools)", lambda: sim(keys[0]), lambda: sim(keys[1]))
    data = [sim(k) for k in keys]
    n_demos = int(data[0].durations.shape[-1])
    ks = tuple(sorted({1, 2, 5, 10, n_demos}))
    extra = jax.jit(jax.vmap(lambda d: sk.extrapolation(d, table, ks)))
    bench(f"appA extrapolation (model fit, k={ks})", lambda: extra(data[0]),
          lambda: extra(data[1]))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="hmm,ch4,rl,dtw,appa", help="comma-separated groups")
    ap.add_argument("--ch4-n", type=int, default=350, help="trajectories of the HMM data set")
    ap.add_argument(
        "--cache",
        default="",
        help="enable JAX's persistent compilation cache in DIR ('hrcjax': ~/.cache/hrcjax/xla, "
        "as `hrcjax reproduce`)",
    )
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    args = ap.parse_args(argv)
    info = machine()
    if args.cache:
        where = Path.home() / ".cache" / "hrcjax" / "xla" if args.cache == "hrcjax" else args.cache
        jax.config.update("jax_compilation_cache_dir", str(where))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    groups = set(filter(None, args.only.split(",")))
    print(
        f"# machine: {platform.machine()} {os.cpu_count()} cpus, load avg {os.getloadavg()}; "
        f"jax {jax.__version__}, device {jax.devices()[0].platform}"
    )
    print(f"# persistent compilation cache: {jax.config.jax_compilation_cache_dir or 'off'}")
    print(
        "| entry point | compile s (XLA) | trace+lower s | compiles | cache hits | first call s "
        "| first call CPU s | run s (2nd call) | run CPU s |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    t0, c0 = time.perf_counter(), time.process_time()
    for g, fn in (("hmm", lambda: bench_hmm(args.ch4_n)), ("ch4", bench_ch4), ("rl", bench_rl),
                  ("dtw", bench_dtw), ("appa", bench_appa)):
        if g in groups:
            fn()
    print(
        f"# total {time.perf_counter() - t0:.1f} s wall, {time.process_time() - c0:.1f} CPU s; "
        f"load avg at end {os.getloadavg()}"
    )
    if args.out:
        rows = [row("compile", {"entry point": r["name"]}, "hrcjax", r["first"]["compile"],
                    compiles=r["first"]["compiles"], trace_s=r["first"]["trace"],
                    first_call_s=r["first"]["wall"], run_s=r["second"]["wall"],
                    cache_hits=r["first"]["hits"]) for r in RESULTS]
        cache = jax.config.jax_compilation_cache_dir or "off"
        wl = workload("compile", "Compile time of the reproductions' entry points",
                      ["entry point"], "XLA compile s", about="first call (trace + lower + XLA "
                      "compile + run) and a second call of the same shapes with new keys; XLA "
                      "compile seconds from `jax.monitoring`; persistent compilation cache "
                      f"{cache}", columns={"compilations": "compiles", "trace + lower s":
                      "trace_s", "first call s": "first_call_s", "run s (2nd call)": "run_s"})
        write(args.out, "benchmarks/bench_compile.py", info, [wl], rows, argv=(
            None if argv is None else ["benchmarks/bench_compile.py", *argv]))


if __name__ == "__main__":
    main()
