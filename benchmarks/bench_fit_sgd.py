"""EM (Baum-Welch) vs minibatch SGD (optax Adam): time to a given likelihood, and the padding
choice of ``select_states`` (thesis Sec 4.1.3 model; ``docs/hmm_fitting.md``).

For each data set both methods start from the same R random parameter sets (``--restarts``,
run side by side under vmap; a curve is the best restart's value at each iteration / epoch).
Each fit is called twice with identical arguments: the second call's wall time is the run time,
the difference is reported as compile time. EM runs a fixed number of iterations without the
tolerance stop, SGD a fixed number of epochs; the objective curves (full-data log-likelihood per
valid step after each EM iteration / SGD epoch) give the time at which each method first comes
within 0.05, 0.02 and 0.01 nats per step of the best final value of any method (time per
iteration / epoch = run time / count; the exact full-data objective per SGD epoch is included
in its cost).

The machine is shared: ``/proc/loadavg`` is printed before and after, and only ratios measured
in one run should be compared.

    .venv/bin/python benchmarks/bench_fit_sgd.py [--quick] [--out FILE.json]

``--out`` writes the figures in the shape of ``benchmarks/bench_json.py`` (one workload per data
set, cost: seconds to within 0.02 nats per step of the best final value, the baseline
``hrcjax EM``; one for the padding choice, cost: run seconds).
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np
from bench_json import loadavg, machine, row, workload, write

from hrcjax import hmm
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.datasets import make_dataset

GAPS = (0.05, 0.02, 0.01)


def _twice(fn):
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn())
    run = time.perf_counter() - t0
    return out, max(first - run, 0.0), run


def _planted(seed: int, k: int, d: int) -> hmm.BernoulliHMMParams:
    rng = np.random.default_rng(seed)
    a = 0.5 * rng.dirichlet(np.full(k, 0.3), size=k) + 0.5 * np.eye(k)
    e = (rng.random((k, d)) < 0.5) * 0.8 + 0.1
    return hmm.BernoulliHMMParams.create(np.ones(k) / k, a, e)


def _time_to(curve: np.ndarray, per_step: float, target: float) -> float:
    hit = np.nonzero(curve >= target)[0]
    return float("nan") if len(hit) == 0 else hit[0] * per_step


def _best_curve(objective: np.ndarray, steps: float) -> np.ndarray:
    """Per iteration / epoch, the best of the R restarts run side by side (per valid step)."""
    return np.nanmax(np.asarray(objective), axis=0) / steps


def compare(name, obs, mask, k, em_iters, epochs, sgd_configs, restarts,
            true_params=None, key: str = "fit") -> list[dict]:
    """EM and SGD (``sgd_configs``: (batch size, learning rate) pairs) from the same R random
    starts (vmapped restarts); the curves are the best restart's value at each iteration.
    Returns the ``bench_json`` rows (workload ``key``, size N)."""
    steps = float(np.sum(mask)) if mask is not None else float(np.prod(np.shape(obs)[:2]))
    init = hmm.random_params(jax.random.key(1), k, np.shape(obs)[-1], restarts)
    em, em_c, em_run = _twice(lambda: hmm.fit_em(
        jax.random.key(0), obs, mask, k, num_iters=em_iters, tol=None, init_params=init,
        num_restarts=restarts))
    rows = [("EM", em_c, em_run, _best_curve(em.objective, steps), em_run / (em_iters + 1),
             em_iters)]
    for bs, lr in sgd_configs:
        res, c, run = _twice(lambda bs=bs, lr=lr: hmm.fit_sgd(
            jax.random.key(2), obs, mask, k, batch_size=bs, num_epochs=epochs,
            learning_rate=lr, init_params=init, num_restarts=restarts))
        rows.append((f"SGD B={bs} lr={lr}", c, run, _best_curve(res.objective, steps),
                     run / max(epochs, 1), epochs))
    # Targets relative to the best final value of any method (the methods share one start but
    # may end in different local optima).
    ref = max(float(r[3][-1]) for r in rows)
    extra = ""
    if true_params is not None:
        extra = f"; planted model {float(hmm.log_likelihood(true_params, obs).sum()) / steps:.4f}"
    print(f"\n{name}: N={np.shape(obs)[0]} T={np.shape(obs)[1]} D={np.shape(obs)[2]} K={k}, "
          f"{steps:.0f} valid steps, {restarts} starts; best final {ref:.4f} nats/step{extra}")
    head = " | ".join(f"to best-{g}" for g in GAPS)
    print(f"| method | compile s | run s | iters/epochs | final nats/step | {head} |")
    print("|---|---|---|---|---|" + "---|" * len(GAPS))
    out = []
    for label, c, run, curve, per, count in rows:
        hits = " | ".join(f"{_time_to(curve, per, ref - g):.3f} s" for g in GAPS)
        print(f"| {label} | {c:.1f} | {run:.3f} | {count} | {curve[-1]:.4f} | {hits} |",
              flush=True)
        to = {f"to_best_{g}": _time_to(curve, per, ref - g) for g in GAPS}
        out.append(row(key, {"N": int(np.shape(obs)[0])}, f"hrcjax {label}",
                       to["to_best_0.02"], compile_s=c, run_s=run, iterations=count,
                       final=float(curve[-1]), **to))
    return out


def selection_padding(obs, mask, candidates, iters) -> list[dict]:
    """select_states' compiled-size choice: every K alone, the default buckets, all padded.
    Returns the ``bench_json`` rows."""
    out = []
    print(f"\nselect_states padding, candidates {candidates}, 5 folds, {iters} EM iterations")
    print("| buckets | compile s | run s | choice |")
    print("|---|---|---|---|")
    for label, buckets in (("() each K alone", ()), ("(16, 64)", (16, 64)),
                           ("(64,) default", (64,)), ("None all padded", None)):
        res, c, run = _twice(lambda b=buckets: hmm.select_states(
            jax.random.key(3), obs, mask, candidates, num_iters=iters, tol=None, buckets=b))
        print(f"| {label} | {c:.1f} | {run:.2f} | {res.choice} |", flush=True)
        out.append(row("select_states_padding", {"buckets": label}, "hrcjax", run,
                       compile_s=c, choice=int(res.choice)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke run)")
    ap.add_argument("--restarts", type=int, default=4, help="random starts, shared by all")
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    args = ap.parse_args()
    info = machine()
    q = args.quick
    print(f"loadavg before: {loadavg()}; jax {jax.__version__}, devices {jax.devices()}")
    n, t = (200, 20) if q else (2000, 30)
    true = _planted(5, 8, 10)
    obs, _ = hmm.sample(jax.random.key(5), true, n, t)
    rows = compare("planted 8-state model", obs, None, 8, 30 if q else 100, 10 if q else 30,
                   ((32, 0.05), (256, 0.05), (256, 0.2)), args.restarts, true, "fit_planted")
    task = get_task("chair")
    ds = make_dataset(jax.random.key(0), task, "objects", 350, get_preferences("SB"))
    obs_c, mask_c = np.asarray(ds.obs), np.asarray(ds.mask)
    rows += compare("Fig 4.12 chair data", obs_c, mask_c, 16 if q else 64, 20 if q else 50,
                    10 if q else 100, ((32, 0.05), (32, 0.2), (350, 0.2)), args.restarts,
                    key="fit_chair")
    cands = (4, 8) if q else (8, 16, 32, 64)
    rows += selection_padding(obs_c, mask_c, cands, 5 if q else 20)
    print(f"\nloadavg after: {loadavg()}")
    if args.out:
        cols = {"compile s": "compile_s", "run s": "run_s", "iterations / epochs": "iterations",
                "final nats/step": "final", "to best - 0.05 s": "to_best_0.05",
                "to best - 0.01 s": "to_best_0.01"}
        about = (f"`hmm.fit_em` (EM) and `hmm.fit_sgd` (SGD, optax Adam) from the same "
                 f"{args.restarts} random starts (vmapped), each fit called twice (second call "
                 "= run time); the time at which the best start first comes within 0.05 / 0.02 "
                 "/ 0.01 nats per step of the best final value of any method (-: not reached)")
        wls = [workload(n, t, ["N"], "s to within 0.02 nats/step of the best", fixed=f,
                        baseline="hrcjax EM", about=about, columns=cols) for n, t, f in (
                   ("fit_planted", "EM against minibatch SGD: planted 8-state model",
                    {"T": t, "D": 10, "K": 8}),
                   ("fit_chair", "EM against minibatch SGD: Fig 4.12 chair data",
                    {"D": int(obs_c.shape[-1]), "K": 16 if q else 64}))]
        wls.append(workload("select_states_padding", "`select_states` padding choice",
                            ["buckets"], "run s (second call)", columns={"compile s": "compile_s",
                                                           "choice": "choice"},
                            about=f"candidates {cands}, 5 folds, {5 if q else 20} EM iterations"))
        write(args.out, "benchmarks/bench_fit_sgd.py", info, wls, rows)


if __name__ == "__main__":
    main()
