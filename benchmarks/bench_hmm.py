"""Benchmark: Bernoulli-HMM Baum-Welch, hrcjax vs dynamax vs hmmlearn (one process, same data).

For each K it times

* hrcjax ``hmm.fit_em`` (one jitted ``lax.while_loop``; first call = compile + run, then the
  steady state over ``--repeats`` calls with new keys, which reuse the compiled code);
* dynamax ``BernoulliHMM.fit_em`` wrapped in ``jax.jit`` (dynamax re-jits its EM scan on every
  call, so the outer jit is what gives it a steady state; compile reported apart);
* hmmlearn ``CategoricalHMM`` over the 2^D joint symbols, ``implementation="scaling"``
  (compiled C++ loops, no compile step).

and prints ms per EM iteration (the time of a whole ``num_iters`` fit divided by ``num_iters``;
hrcjax's fit also runs one extra E-step to score its final parameters), the speed-up of hrcjax,
and the share of the machine's float32 matrix-multiply rate (1024^3 ``jnp`` matmul) that an
hrcjax iteration reaches, counting 6 N T K^2 flops per iteration (forward, backward and
transition-count products).

The machine may be shared, so for each K the steady-state calls of hrcjax and dynamax and a
matmul-rate probe are interleaved round by round and the best of each is kept; the share is
given against the probe of the same window and against the best rate seen in the whole run.
hmmlearn (minutes at K = 256) is fitted once.

Full run (the issue's setting)::

    python benchmarks/bench_hmm.py

Quick smoke run::

    python benchmarks/bench_hmm.py --quick

Needs the ``bench`` extra (dynamax, hmmlearn); a peer that is not installed is skipped.
``--out FILE.json`` also writes the figures in the shape of ``benchmarks/bench_json.py``
(``docs/benchmarks.md`` is generated from such files).

Where an iteration spends its time::

    python benchmarks/bench_hmm.py --profile 256 --iters 20

traces one steady-state hrcjax fit with the JAX profiler and prints the XLA CPU thunks
(fusions, ``ynn_fusion`` dots, scans) that took the most time, summed over the fit.
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import os
import platform
import statistics
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from bench_json import machine, row, workload, write

from hrcjax import hmm

_square = jax.jit(lambda a: a @ a)


def matmul_gflops(n: int = 1024, reps: int = 20) -> float:
    """Best-of float32 (n, n) @ (n, n) rate in GFLOP/s with jnp on this machine."""
    x = jax.random.normal(jax.random.key(0), (n, n), jnp.float32)
    f = _square
    f(x).block_until_ready()
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        f(x).block_until_ready()
        best = min(best, time.perf_counter() - t)
    return 2 * n**3 / best / 1e9


def make_data(n: int, t: int, d: int, seed: int) -> np.ndarray:
    """Binary data sampled from a random 8-state Bernoulli HMM (same array for every library)."""
    rng = np.random.default_rng(seed)
    k = 8
    params = hmm.BernoulliHMMParams.create(
        rng.dirichlet(np.ones(k)),
        rng.dirichlet(np.ones(k) * 0.5, size=k),
        rng.uniform(0.05, 0.95, size=(k, d)),
    )
    obs, _ = hmm.sample(jax.random.key(seed), params, n, t)
    return np.asarray(obs)


class Runner:
    """A library's fit as ``call(i)`` (new key each time); records first-call and steady times."""

    def __init__(self, name: str, call, iters: int):
        self.name, self.call, self.iters = name, call, iters
        self.first = np.nan
        self.steady: list[float] = []

    def run(self, i: int) -> None:
        t = time.perf_counter()
        jax.block_until_ready(self.call(i))
        dt = time.perf_counter() - t
        if i == 0:
            self.first = dt
        else:
            self.steady.append(dt)

    def summary(self) -> dict:
        s = min(self.steady)
        return {
            "ms": s / self.iters * 1e3,
            "median_ms": statistics.median(self.steady) / self.iters * 1e3,
            "compile_s": self.first - s,
        }


def hrcjax_runner(obs: np.ndarray, k: int, iters: int) -> tuple[Runner, Callable[[], float]]:
    def call(i: int):
        return hmm.fit_em(jax.random.key(i), obs, None, k, num_iters=iters, tol=None)

    def loglik() -> float:
        res = call(0)
        assert int(res.num_updates[0]) == iters
        return float(res.final_objective[0]) / obs.shape[0]

    return Runner("hrcjax", call, iters), loglik


def dynamax_runner(
    obs: np.ndarray, k: int, iters: int
) -> tuple[Runner, Callable[[], float]] | None:
    try:
        from dynamax.hidden_markov_model import BernoulliHMM
    except ImportError:
        return None
    model = BernoulliHMM(num_states=k, emission_dim=obs.shape[-1])
    _, props = model.initialize(jax.random.key(0))
    emissions = jnp.asarray(obs, jnp.float32)

    @jax.jit
    def fit(key, em):
        params, _ = model.initialize(key)
        return model.fit_em(params, props, em, num_iters=iters, verbose=False)

    def loglik() -> float:
        params, _ = fit(jax.random.key(0), emissions)
        # dynamax's curve includes its default log prior; report the plain log-likelihood.
        ll = jax.vmap(lambda e: model.marginal_log_prob(params, e))(emissions).sum()
        return float(ll) / obs.shape[0]

    return Runner("dynamax", lambda i: fit(jax.random.key(i), emissions), iters), loglik


def bench_hmmlearn(obs: np.ndarray, k: int, iters: int) -> dict | None:
    try:
        from hmmlearn.hmm import CategoricalHMM
    except ImportError:
        return None
    n, t, d = obs.shape
    symbols = (obs.astype(np.int64) * (2 ** np.arange(d))).sum(-1).reshape(-1, 1)
    model = CategoricalHMM(
        n_components=k,
        n_features=2**d,
        n_iter=iters,
        tol=-np.inf,
        implementation="scaling",
        random_state=0,
    )
    t0 = time.perf_counter()
    model.fit(symbols, lengths=[t] * n)
    elapsed = time.perf_counter() - t0
    done = model.monitor_.iter
    ll = model.score(symbols, lengths=[t] * n)  # of the final parameters, outside the timing
    return {"ms": elapsed / done * 1e3, "compile_s": 0.0, "ll": ll / n, "iters": done}


def profile_fit(obs: np.ndarray, k: int, iters: int, top: int = 25) -> None:
    """Trace one steady-state hrcjax fit and print the XLA thunks that took the most time."""
    import collections
    import glob
    import tempfile

    from jax.profiler import ProfileData

    def call(i: int):
        return hmm.fit_em(jax.random.key(i), obs, None, k, num_iters=iters, tol=None)

    jax.block_until_ready(call(0))
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        with jax.profiler.trace(d):
            jax.block_until_ready(call(1))
        wall = time.perf_counter() - t0
        pb = glob.glob(os.path.join(d, "**", "*.xplane.pb"), recursive=True)[0]
        data = ProfileData.from_file(pb)
    total: collections.Counter = collections.Counter()
    count: collections.Counter = collections.Counter()
    skip = ("ThunkExecutor", "$", "PjRt", "block_until_ready")
    for plane in data.planes:
        for line in plane.lines:
            for ev in line.events:
                if ev.name.startswith(skip):
                    continue
                total[ev.name] += ev.duration_ns
                count[ev.name] += 1
    n_e = iters + 1
    print(f"# profile: K={k}, one fit of {iters} updates ({n_e} E-steps), {wall:.3f} s traced")
    print("| thunk | ms per E-step | calls per E-step |")
    print("|---|---:|---:|")
    for name, ns in total.most_common(top):
        print(f"| {name[:60]} | {ns / 1e6 / n_e:.3f} | {count[name] / n_e:g} |")


def version(pkg: str) -> str:
    try:
        return md.version(pkg)
    except md.PackageNotFoundError:
        return "not installed"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ks", default="8,64,256", help="comma-separated numbers of states K")
    ap.add_argument("--n", type=int, default=500, help="number of sequences N")
    ap.add_argument("--t", type=int, default=13, help="sequence length T")
    ap.add_argument("--d", type=int, default=5, help="number of binary features D")
    ap.add_argument("--iters", type=int, default=50, help="EM iterations")
    ap.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="steady-state calls per JAX library (best taken, median also printed)",
    )
    ap.add_argument(
        "--hmmlearn-iters",
        default="",
        help="override EM iterations for hmmlearn per K, e.g. '256:10' (its cost "
        "per iteration is constant; default: --iters)",
    )
    ap.add_argument("--skip", default="", help="comma-separated peers to skip: dynamax,hmmlearn")
    ap.add_argument(
        "--quick", action="store_true", help="small smoke run: K=4,16, N=50, 5 iterations, 1 repeat"
    )
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    ap.add_argument(
        "--profile",
        type=int,
        default=0,
        help="K: only profile one hrcjax fit at this K (JAX profiler) and print the top thunks",
    )
    args = ap.parse_args(argv)
    if args.profile:
        profile_fit(make_data(args.n, args.t, args.d, seed=0), args.profile, args.iters)
        return
    if args.quick:
        args.ks, args.n, args.iters, args.repeats = "4,16", 50, 5, 1
    ks = [int(x) for x in args.ks.split(",")]
    skip = set(filter(None, args.skip.split(",")))
    hl_iters = {
        int(a): int(b)
        for a, b in (kv.split(":") for kv in filter(None, args.hmmlearn_iters.split(",")))
    }

    info = machine(("dynamax", "hmmlearn"))
    rows: list[dict] = []
    print(
        f"# machine: {platform.machine()} {platform.processor() or ''} "
        f"{os.cpu_count()} cpus, load avg {os.getloadavg()}"
    )
    print(
        f"# python {platform.python_version()}, jax {jax.__version__}, "
        f"dynamax {version('dynamax')}, hmmlearn {version('hmmlearn')}, "
        f"numpy {np.__version__}, device {jax.devices()[0].platform}"
    )
    mm = max(matmul_gflops(1024), matmul_gflops(512, 50))
    print(f"# float32 matmul rate (jnp, best of 1024^3 and 512^3): {mm:.1f} GFLOP/s")
    obs = make_data(args.n, args.t, args.d, seed=0)
    print(
        f"# data: N={args.n} T={args.t} D={args.d}, {args.iters} EM iterations, "
        f"best of {args.repeats} steady-state calls, interleaved (hmmlearn: one fit)"
    )
    header = (
        "|   K | hrcjax ms/it | dynamax ms/it | hmmlearn ms/it | vs dynamax | vs hmmlearn "
        "| hrcjax GFLOP/s | % of matmul (same window) | % of matmul (run best) "
        "| compile hrcjax s | compile dynamax s |"
    )
    print(header)
    print("|" + "|".join("---" for _ in range(header.count("|") - 1)) + "|")
    for k in ks:
        runners = [hrcjax_runner(obs, k, args.iters)]
        if "dynamax" not in skip:
            dx_r = dynamax_runner(obs, k, args.iters)
            if dx_r is not None:
                runners.append(dx_r)
        # Round 0 compiles; later rounds interleave the libraries and a matmul-rate probe, so
        # that all of them see the same (shared-machine) load; the best of each is kept.
        mm_k = []
        for i in range(args.repeats + 1):
            mm_k.append(matmul_gflops(1024, 5))
            for r, _ in runners:
                r.run(i)
        print(
            f"#   K={k} matmul GFLOP/s probed between the calls: best {max(mm_k):.1f}, "
            f"worst {min(mm_k):.1f}",
            flush=True,
        )
        mm_k = max(mm_k)
        mm = max(mm, mm_k)
        ours = {**runners[0][0].summary(), "ll": runners[0][1]()}
        dx = {**runners[1][0].summary(), "ll": runners[1][1]()} if len(runners) > 1 else None
        hl = None if "hmmlearn" in skip else bench_hmmlearn(obs, k, hl_iters.get(k, args.iters))
        gf = 6 * args.n * args.t * k * k / (ours["ms"] * 1e-3) / 1e9

        def cell(r, key="ms", fmt="{:.3f}"):
            return fmt.format(r[key]) if r else "-"

        def ratio(r, base=ours["ms"]):
            return f"{r['ms'] / base:.1f}x" if r else "-"

        print(
            f"| {k:3d} | {ours['ms']:.3f} | {cell(dx)} | {cell(hl)} | {ratio(dx)} | "
            f"{ratio(hl)} | {gf:.1f} | {100 * gf / mm_k:.0f}% | {100 * gf / mm:.0f}% | "
            f"{ours['compile_s']:.2f} | "
            f"{cell(dx, 'compile_s', '{:.2f}')} |",
            flush=True,
        )
        med = [f"hrcjax {ours['median_ms']:.3f}"]
        if dx:
            med.append(f"dynamax {dx['median_ms']:.3f}")
        print(f"#   K={k} median ms/it: " + ", ".join(med), flush=True)
        lls = [f"hrcjax {ours['ll']:.3f}"]
        if dx:
            lls.append(f"dynamax {dx['ll']:.3f}")
        if hl:
            lls.append(f"hmmlearn {hl['ll']:.3f} ({hl['iters']} it)")
        print(f"#   K={k} final log-likelihood per sequence: " + ", ".join(lls), flush=True)
        for name, r in (("hrcjax", ours), ("dynamax", dx), ("hmmlearn", hl)):
            if r:
                rows.append(row("hmm_em", {"K": k}, name, r["ms"] * 1e-3,
                                compile_s=r["compile_s"], loglik_per_sequence=r["ll"],
                                **({"gflops": gf, "matmul_gflops_window": mm_k}
                                   if name == "hrcjax" else {})))
    print(
        f"# best matmul rate seen in the run: {mm:.1f} GFLOP/s; load avg at end {os.getloadavg()}"
    )
    if args.out:
        info["matmul_gflops"] = round(mm, 1)
        hl_its = "".join(f", {b} at K = {a}" for a, b in hl_iters.items())
        about = (f"{args.iters} EM iterations of a fit (hmmlearn: {args.iters}{hl_its}; its "
                 f"cost per iteration is constant), best of {args.repeats} steady-state "
                 "calls interleaved with the peers; hrcjax `hmm.fit_em` (one jitted "
                 "`lax.while_loop`), dynamax `BernoulliHMM.fit_em` inside `jax.jit`, hmmlearn "
                 f"`CategoricalHMM` over the 2^{args.d} joint symbols (one fit)")
        wl = workload("hmm_em", "Bernoulli HMM: one Baum-Welch iteration", ["K"],
                      "ms per EM iteration", 1e3, fixed={"N": args.n, "T": args.t, "D": args.d},
                      about=about)
        write(args.out, "benchmarks/bench_hmm.py", info, [wl], rows)


if __name__ == "__main__":
    main()
