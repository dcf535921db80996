"""Benchmark: per-step latency of online prediction (thesis Sec 4.1.3, Eqs 4.2-4.4).

For K = 32, 128, 256 hidden states (D = 19 object features as in Sec 4.2, B = 10 behaviours)
it times, after compilation, one robot-loop step of

* ``online.update`` + ``online.predict`` + ``online.decide`` called eagerly (three compiled
  calls, with their input checks) on the prepared model (``online.prepare``): the public API
  as a robot loop uses it; and the same on the plain ``SupportModel`` (each call recomputes
  the emission logarithms and Eq 4.1);
* ``online.step`` (the same three in one compiled call, prepared model);
* a ``lax.scan`` of the step kernel inside one ``jax.jit`` (what a user's own jitted loop
  costs per step, no dispatch);

beside three calls of a jitted identity per step (the dispatch floor of any three-call API in
the same time window, a yardstick for the machine's load), and against the baselines a user had
before:

* ``hmm.filter`` on the growing prefix at every step, then ``predict_behaviours`` and the
  decision: a new prefix length is a new shape, so every step compiles (timed over the first
  ``--prefix-steps`` steps);
* the same with the prefix padded to a fixed length ``--pad`` and masked (compiles once, but
  every step re-filters the whole padded recording).

The machine may be shared: each latency is the best (minimum) over ``--repeats`` rounds of
``--steps`` steps, after two warm-up rounds, the rounds of every (K, variant) interleaved; the
median round is printed too.
By default the process pins itself to CPU 0 (``os.sched_setaffinity``, like ``taskset -c 0``)
and sets ``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1``
unless XLA_FLAGS is already set, so the numbers are for one CPU core. The load average of
``/proc/loadavg`` is printed before and after.

    python benchmarks/bench_online.py            # the issue's table
    python benchmarks/bench_online.py --quick    # smoke run

``--out FILE.json`` also writes the figures in the shape of ``benchmarks/bench_json.py`` (cost:
seconds per step, the best round; the baseline ``hrcjax`` is update + predict + decide on the
prepared model).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

if __name__ == "__main__" and "--all-cores" not in sys.argv:
    os.environ.setdefault(
        "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    )
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from bench_json import cpu_model, loadavg, machine, row, workload, write  # noqa: E402

import hrcjax  # noqa: E402
from hrcjax import hmm  # noqa: E402
from hrcjax.hmm.bernoulli import BernoulliHMMParams  # noqa: E402
from hrcjax.support import decisions, kernels, online  # noqa: E402
from hrcjax.support.model import SupportModel  # noqa: E402
from hrcjax.support.preference_model import predict_behaviours  # noqa: E402

D, B = 19, 10


def make_model(k: int, seed: int = 0) -> SupportModel:
    """A random model of K states (the latency does not depend on the values)."""
    rng = np.random.default_rng(seed)
    f = np.float32
    return SupportModel(
        hmm=BernoulliHMMParams(jnp.asarray(rng.dirichlet(np.ones(k)), f),
                               jnp.asarray(rng.dirichlet(np.ones(k), k), f),
                               jnp.asarray(rng.uniform(0.05, 0.95, (k, D)), f)),
        preference_num=jnp.asarray(rng.random((k, B)), f),
        preference_den=jnp.ones((k,), f),
        log_likelihood_trace=jnp.zeros((1,), f),
        feature_names=tuple(f"feature {i}" for i in range(D)),
        behaviour_names=tuple(f"behaviour {j}" for j in range(B)),
        task_name="bench", rule="threshold", threshold=0.5, dt=1, start_row=True,
        fit_settings=(), version=hrcjax.__version__)


def loop_three_calls(model: SupportModel | online.OnlineModel, obs: np.ndarray) -> float:
    belief = online.init_belief(model)
    t = time.perf_counter()
    for o in obs:
        belief = online.update(model, belief, o)
        probs = online.predict(model, belief)
        actions = online.decide(model, probs)
    actions.block_until_ready()
    return (time.perf_counter() - t) / len(obs)


def loop_step(model: SupportModel | online.OnlineModel, obs: np.ndarray) -> float:
    belief = online.init_belief(model)
    t = time.perf_counter()
    for o in obs:
        belief, probs, actions = online.step(model, belief, o)
    actions.block_until_ready()
    return (time.perf_counter() - t) / len(obs)


_identity = jax.jit(lambda x: x)


def loop_dispatch_floor(model: SupportModel, obs: np.ndarray) -> float:
    """Three calls of a jitted identity per step: the cost of three dispatches alone."""
    belief = online.init_belief(model)
    t = time.perf_counter()
    for _ in obs:
        belief = _identity(_identity(_identity(belief)))
    belief.block_until_ready()
    return (time.perf_counter() - t) / len(obs)


@jax.jit
def _scan_steps(model: SupportModel, obs: jax.Array) -> jax.Array:
    def body(b: jax.Array, o: jax.Array) -> tuple[jax.Array, jax.Array]:
        b, _, a = kernels.step(om, b, o, model.dt)
        return b, a

    om = kernels.as_online(model)
    return jax.lax.scan(body, kernels.init_belief(om), obs)[1]


def loop_scan(model: SupportModel, obs: np.ndarray) -> float:
    o = jnp.asarray(obs)
    t = time.perf_counter()
    _scan_steps(model, o).block_until_ready()
    return (time.perf_counter() - t) / len(obs)


def _prefix_step(model: SupportModel, obs: np.ndarray, mask: np.ndarray | None,
                 last: int) -> jax.Array:
    filt = hmm.filter(model.hmm, obs, mask)[:, last]
    probs = predict_behaviours(filt, model.hmm.transition, model.preference_probs, 1)
    return decisions.decide(probs, "threshold")


def loop_growing_prefix(model: SupportModel, obs: np.ndarray, steps: int) -> float:
    full = np.concatenate([np.zeros((1, D), obs.dtype), obs])[None]
    t = time.perf_counter()
    for s in range(1, steps + 1):
        a = _prefix_step(model, full[:, : s + 1], None, s)
    a.block_until_ready()
    return (time.perf_counter() - t) / steps


def loop_padded_prefix(model: SupportModel, obs: np.ndarray, pad: int, steps: int) -> float:
    full = np.zeros((1, pad, D), obs.dtype)
    full[0, 1 : len(obs) + 1] = obs[: pad - 1]
    _prefix_step(model, full, np.arange(pad)[None] <= 1, 1).block_until_ready()  # compile
    t = time.perf_counter()
    for s in range(1, steps + 1):
        a = _prefix_step(model, full, np.arange(pad)[None] <= s, s)
    a.block_until_ready()
    return (time.perf_counter() - t) / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--states", default="32,128,256")
    ap.add_argument("--steps", type=int, default=500, help="steps per timed round")
    ap.add_argument("--repeats", type=int, default=15, help="rounds per variant (best kept)")
    ap.add_argument("--prefix-steps", type=int, default=10)
    ap.add_argument("--pad", type=int, default=1000)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--all-cores", action="store_true", help="do not pin to one core")
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    args = ap.parse_args()
    info = machine()
    if args.quick:
        args.steps, args.repeats, args.prefix_steps, args.pad = 200, 2, 3, 100
    states = [int(k) for k in args.states.split(",")]
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "n/a"
    print(f"hrcjax {hrcjax.__version__}, jax {jax.__version__}, {cpu_model()}, "
          f"{os.cpu_count()} CPUs, pinned to {cores}, XLA_FLAGS={os.environ.get('XLA_FLAGS')}")
    print(f"load average before: {loadavg()}")
    variants: dict[tuple[int, str], object] = {}
    models = {}
    for k in states:
        model = make_model(k)
        prepared = online.prepare(model)
        obs = np.random.default_rng(k).integers(0, 2, (args.steps, D)).astype(np.int32)
        models[k] = (model, obs)
        variants |= {
            (k, "update+predict+decide"): lambda m=prepared, o=obs: loop_three_calls(m, o),
            (k, "same, unprepared model"): lambda m=model, o=obs: loop_three_calls(m, o),
            (k, "step (fused)"): lambda m=prepared, o=obs: loop_step(m, o),
            (k, "lax.scan in jit"): lambda m=model, o=obs: loop_scan(m, o),
            (k, "3 empty jit calls"): lambda m=model, o=obs: loop_dispatch_floor(m, o),
            (k, f"padded prefix (T={args.pad})"): lambda m=model, o=obs: loop_padded_prefix(
                m, o, args.pad, min(args.steps, 50)),
        }
    for _ in range(2):  # compile and warm up everything first
        for f in variants.values():
            f()
    # Rounds interleave every (K, variant), so a burst of load hits all of them alike.
    times: dict[tuple[int, str], list[float]] = {key: [] for key in variants}
    for _ in range(args.repeats):
        for key, f in variants.items():
            times[key].append(f())
    rows = []
    for k in states:
        model, obs = models[k]
        t_prefix = loop_growing_prefix(model, obs, args.prefix_steps)
        row = {"K": k, **{n: (min(v), statistics.median(v)) for (kk, n), v in times.items()
                          if kk == k}, "growing prefix": (t_prefix, t_prefix)}
        rows.append(row)
        print(f"K={k}: " + ", ".join(f"{n} {v[0] * 1e6:.1f} us" for n, v in row.items()
                                     if n != "K"), flush=True)
    print(f"load average after: {loadavg()}\n")
    names = [n for n in rows[0] if n != "K"]
    print("| K | " + " | ".join(f"{n} (us/step, best / median)" for n in names) + " |")
    print("|---:|" + "---:|" * len(names))
    for row in rows:
        cells = [f"{row[n][0] * 1e6:,.1f} / {row[n][1] * 1e6:,.1f}" for n in names]
        print(f"| {row['K']} | " + " | ".join(cells) + " |")
    print("\nSpeed-up of update+predict+decide over the growing prefix: " + ", ".join(
        f"K={r['K']}: {r['growing prefix'][0] / r['update+predict+decide'][0]:,.0f}x"
        for r in rows))
    if args.out:
        json_out(args, info, rows, cores)


def json_out(args: argparse.Namespace, info: dict, rows: list[dict], cores: object) -> None:
    """Write ``rows`` (per K: variant -> (best, median) seconds per step) as JSON."""
    names = {"update+predict+decide": "hrcjax", "same, unprepared model":
             "hrcjax, plain SupportModel", "step (fused)": "hrcjax `step` (one fused call)",
             "lax.scan in jit": "hrcjax `lax.scan` of the step in `jax.jit`",
             "3 empty jit calls": "3 empty jit calls (dispatch floor)",
             f"padded prefix (T={args.pad})": f"`filter` on the prefix padded to T = {args.pad}",
             "growing prefix": "`filter` on the growing prefix (recompiles every step)"}
    out = [row("online_step", {"K": r["K"]}, names.get(n, n), v[0], median_s=v[1])
           for r in rows for n, v in r.items() if n != "K"]
    wl = workload("online_step", "Online prediction: one robot-loop step", ["K"],
                  "us per step", 1e6, fixed={"D": D, "B": B},
                  about="`hrcjax.support.online` update + predict + decide (Eqs 4.2-4.4, "
                  "threshold rule, `dt = 1`) after compilation, best of "
                  f"{args.repeats} interleaved rounds of {args.steps} steps, pinned to CPU(s) "
                  f"{cores}, `XLA_FLAGS={os.environ.get('XLA_FLAGS')}`; against re-filtering "
                  "the recording at every step")
    write(args.out, "benchmarks/bench_online.py", info, [wl], out)


if __name__ == "__main__":
    main()
