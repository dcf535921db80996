"""Benchmark: BP-HMM Gibbs sweeps per second on the Chapter 3 training set, time to stable K.

Simulates the thesis-size motion-capture data set (:mod:`hrcjax.primitives.mocap`: 28
participants, 158 trials, Ch 3 time scale), holds out one trial per participant (130 training
trials), takes every 4th step (80 Hz -> 20 Hz, the stride of ``hrcjax reproduce ch3``),
z-normalises one signal group (default RH) over the training trials' valid steps, and runs
:func:`hrcjax.hmm.bphmm.fit` on it:

* the first call (compile + run) and a second call with another key (the compiled steady
  state) are timed; **sweeps per second** = sweeps / steady-state time;
* **time to a stable number of primitives**: the first sweep after which the trace of used
  primitives stays within ``max(2, 10%)`` of its final value (the median of the last fifth
  of the sweeps), in sweeps and in steady-state seconds; the same for the mean number of
  primitives per trial (``stable_sweep_per_trial``), which can settle while the used count
  sits at L.

Full run (thesis size; minutes per sweep batch on a laptop CPU, seconds on a GPU)::

    python benchmarks/bench_bphmm.py

Quick smoke run (the ``--quick`` size of ``hrcjax reproduce ch3``: 40 trials of ~25 s)::

    python benchmarks/bench_bphmm.py --quick

Options: ``--group RH|LH|Obj``, ``--sweeps S``, ``--primitives L``, ``--chains C``,
``--flips M``, ``--profile thesis|truncated|previous`` (the prior and resampled
hyperparameters of :data:`hrcjax.experiments.ch3.BP_PROFILES`; default thesis, NPBayesHMM's
defaults), ``--sampler MOVES:EMISSION [...]`` (move sets and emission models timed side by
side: ``truncated:diag``, the default, ``toolbox:diag``, ``toolbox:full``), ``--max-candidates
C`` (the toolbox's shared flips per trial and sweep, at most; 64), ``--single`` (one call
only: its sweeps per second include the compilation), ``--max-active A [A ...]``
(compact forward passes over at most A primitives per trial, ``none`` = over all L; several
values are timed one after another in the same process, with the ratio to the first; a value
``A:B`` adds ``length_buckets=B``), ``--primitives L [L ...]`` (several sizes, each with every
``--max-active`` value), ``--out FILE.json`` (the shape of ``benchmarks/bench_json.py``: cost
per sweep against L, one method per sampler configuration).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
import numpy as np
from bench_json import machine, row, workload, write

from hrcjax.experiments import ch3
from hrcjax.hmm import bphmm
from hrcjax.primitives import granularity as gr
from hrcjax.primitives import mocap


def training_group(quick: bool, group: str, stride: int = 4, seed: int = 0
                   ) -> tuple[np.ndarray, np.ndarray, dict]:
    """The z-normalised training trials of one group at ``80 / stride`` Hz: (N, T, D), mask."""
    if quick:
        data = mocap.simulate(seed, num_participants=8, total_trials=40, time_scale=0.25)
    else:
        data = mocap.simulate(seed, num_participants=28, total_trials=158, time_scale=1.25)
    train, _ = mocap.holdout_split(data.participant, seed)
    sig = {"RH": data.rh, "LH": data.lh, "Obj": data.obj}[group][train]
    mask = data.mask[train]
    mu, sd = gr.zscore_stats(sig, mask)
    z = np.where(mask[..., None], (sig - mu) / sd, 0.0).astype(np.float32)[:, ::stride]
    lengths = -(-data.lengths[train] // stride)
    m = np.arange(z.shape[1])[None] < lengths[:, None]
    info = {"trials": int(len(train)), "rate_hz": data.rate_hz / stride,
            "max_steps": int(z.shape[1]), "mean_steps": float(lengths.mean()),
            "channels": int(z.shape[2]), "group": group}
    return z, m, info


def stable_sweep(num_active: np.ndarray) -> int:
    """First sweep after which ``num_active`` stays within max(2, 10%) of its final value."""
    s = num_active.shape[0]
    final = float(np.median(num_active[-max(s // 5, 1):]))
    tol = max(2.0, 0.1 * final)
    ok = np.abs(num_active - final) <= tol
    bad = np.flatnonzero(~ok)
    return 0 if bad.size == 0 else int(bad[-1] + 1)


def variants(max_active: list[str], samplers: list[str] | None = None
             ) -> list[tuple[str, dict]]:
    """(method name, :func:`bphmm.fit` keyword arguments) of every sampler configuration timed
    at each size, in order (the first is the baseline of the ratios): the product of the
    ``--sampler`` values (``MOVES:EMISSION``, e.g. ``truncated:diag``, ``toolbox:full``) and the
    ``--max-active`` values (``none``, ``A`` or ``A:B`` = ``max_active=A, length_buckets=B``)."""
    out = []
    for sampler in samplers or ["truncated:diag"]:
        moves, _, emission = sampler.partition(":")
        for spec in max_active:
            cap, buckets = None, 1
            if spec.lower() != "none":
                a, _, b = spec.partition(":")
                cap, buckets = int(a), int(b or 1)
            name = "hrcjax" if samplers is None else f"hrcjax {moves}, {emission or 'diag'}"
            if cap is not None:
                name += f" max_active={cap}"
            if buckets > 1:
                name += f", {buckets} length buckets"
            out.append((name, {"max_active": cap, "length_buckets": buckets, "moves": moves,
                               "emission": emission or "diag"}))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--group", default="RH", choices=("RH", "LH", "Obj"))
    ap.add_argument("--sweeps", type=int, default=None)
    ap.add_argument("--primitives", type=int, nargs="+", default=[80],
                    help="L; several values are timed one after another (the sizes)")
    ap.add_argument("--chains", type=int, default=1)
    ap.add_argument("--flips", type=int, default=8)
    ap.add_argument("--profile", default="thesis", choices=tuple(ch3.BP_PROFILES))
    ap.add_argument("--single", action="store_true")
    ap.add_argument("--max-active", nargs="+", default=["none"])
    ap.add_argument("--max-candidates", type=int, default=64,
                    help="toolbox moves: shared flips proposed per trial and sweep, at most")
    ap.add_argument("--sampler", nargs="+", default=None,
                    help="MOVES:EMISSION configurations (truncated:diag, toolbox:diag, "
                         "toolbox:full); default truncated:diag")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    info0 = machine()
    prior, resample = (ch3.BP_PROFILES[args.profile][k] for k in ("prior", "resample"))
    sweeps = args.sweeps or (60 if args.quick else 100)
    x, m, info = training_group(args.quick, args.group)
    print(f"{info['trials']} training trials, {info['group']} ({info['channels']} channels) at "
          f"{info['rate_hz']:g} Hz: {info['mean_steps']:.0f} steps mean, {info['max_steps']} "
          f"max; L = {', '.join(map(str, args.primitives))}, {args.chains} chain(s), {sweeps} "
          "sweeps")
    configs = variants(args.max_active, args.sampler)
    runs, rows = [], []
    for L in args.primitives:
        at = [run_one(args, x, m, info, sweeps, prior, resample, L, kw) for _, kw in configs]
        for r in at[1:]:
            r["speedup_vs_first"] = at[0]["steady_s"] / r["steady_s"]
            print(f"{r['moves']}, {r['emission']}, max_active {r['max_active']}, "
                  f"{r['length_buckets']} bucket(s): {r['speedup_vs_first']:.2f}x the sweeps/s "
                  f"of the first configuration")
        runs += at
        rows += [row("bphmm", {"L": L}, name, r["steady_s"] / sweeps,
                     first_call_s=r["first_call_s"], final_num_active=r["final_num_active"],
                     mean_features_per_trial=r["mean_features_per_trial"])
                 for (name, _), r in zip(configs, at, strict=True)]
    if args.out:
        about = (f"`bphmm.fit` on {info['trials']} simulated training trials ({info['group']}, "
                 f"{info['channels']} channels, {info['rate_hz']:g} Hz, {info['mean_steps']:.0f}"
                 f" steps mean), the prior of profile `{args.profile}`, {args.chains} chain(s), "
                 f"{sweeps} sweeps (truncated: {args.flips} flips + 1 birth round; toolbox: "
                 "every shared flip + 1 reversible-jump round); "
                 + ("one call, compilation included" if args.single else
                    "the second call (another key) timed, the first compiles"))
        wl = workload("bphmm", "Beta-process HMM: one Gibbs sweep", ["L"], "ms per sweep",
                      1e3, baseline=configs[0][0],
                      fixed={"trials": info["trials"], "sweeps": sweeps}, about=about)
        write(args.out, "benchmarks/bench_bphmm.py", {**info0, "runs": runs}, [wl], rows)


def run_one(args: argparse.Namespace, x: np.ndarray, m: np.ndarray, info: dict, sweeps: int,
            prior: bphmm.BPHMMPrior, resample: tuple[str, ...], num_primitives: int,
            options: dict) -> dict:
    """One benchmark configuration (``options``: sampler keyword arguments of
    :func:`variants`) at ``num_primitives`` = L; prints and returns its figures."""
    cap, buckets = options["max_active"], options["length_buckets"]
    kw = dict(num_primitives=num_primitives, num_sweeps=sweeps, num_chains=args.chains,
              num_flip_moves=args.flips, prior=prior, resample=resample, **options)
    if options["moves"] == "toolbox":
        kw["max_candidates"] = args.max_candidates
    print(f"-- L {num_primitives}, {options['moves']} moves, {options['emission']} emissions, "
          f"max_active {cap}, length_buckets {buckets}")
    t0 = time.perf_counter()
    res = jax.block_until_ready(bphmm.fit(jax.random.key(0), x, m, **kw))
    first = time.perf_counter() - t0
    steady = first
    if not args.single:
        t0 = time.perf_counter()
        res = jax.block_until_ready(bphmm.fit(jax.random.key(1), x, m, **kw))
        steady = time.perf_counter() - t0
    active = np.asarray(res.trace.num_active)
    stable = [stable_sweep(a) for a in active]
    per_trial = np.asarray(res.trace.feature_counts).mean(-1)  # (C, S)
    stable_pt = [stable_sweep(a) for a in per_trial]
    per_sweep = steady / sweeps
    out = {
        **info, "num_primitives_L": num_primitives, "chains": args.chains, "sweeps": sweeps,
        "flip_moves": args.flips, "profile": args.profile, "single_call": args.single,
        "first_call_s": first, "steady_s": steady,
        "compile_s_approx": None if args.single else first - steady,
        "sweeps_per_s": sweeps / steady,
        "chain_sweeps_per_s": sweeps * args.chains / steady,
        "final_num_active": [int(a[-1]) for a in active],
        "stable_sweep": stable, "time_to_stable_s": [s * per_sweep for s in stable],
        "stable_sweep_per_trial": stable_pt,
        "per_trial_trace": per_trial[0][:: max(sweeps // 20, 1)].round(1).tolist(),
        "flip_accept_mean": float(np.asarray(res.trace.flip_accept).mean()),
        "mean_features_per_trial": float(np.asarray(res.trace.feature_counts)[0, -1].mean()),
        "final_gamma": float(np.asarray(res.trace.gamma)[0, -1]),
        "final_beta_kappa": [float(np.asarray(res.last.beta)[0]),
                             float(np.asarray(res.last.kappa)[0])],
        "births": int(np.asarray(res.trace.births).sum()),
        "deaths": int(np.asarray(res.trace.deaths).sum()),
        "max_active": cap, "length_buckets": buckets, "moves": options["moves"],
        "emission": options["emission"],
        "max_features_per_trial": int(np.asarray(res.trace.feature_counts).max()),
        "overflowed_passes": int(np.asarray(res.trace.overflows).sum()),
        "num_active_trace": active[0][:: max(sweeps // 20, 1)].tolist(),
        "backend": jax.default_backend(), "device": str(jax.devices()[0]),
        "cpu_count": os.cpu_count(), "machine": platform.machine(), "jax": jax.__version__,
    }
    print(f"first call {first:.1f} s (compile + run), steady {steady:.1f} s: "
          f"{out['sweeps_per_s']:.3f} sweeps/s ({per_sweep * 1e3:.0f} ms/sweep)")
    print(f"primitives per trial: stable from sweep {stable_pt}; trace "
          f"{out['per_trial_trace']}")
    print(f"used primitives: final {out['final_num_active']}, stable from sweep {stable} "
          f"= {[round(v, 1) for v in out['time_to_stable_s']]} s; trace "
          f"{out['num_active_trace']}")
    print(f"flip acceptance {out['flip_accept_mean']:.3f}, births {out['births']}, deaths "
          f"{out['deaths']}; {out['mean_features_per_trial']:.1f} primitives per trial, "
          f"gamma {out['final_gamma']:.2f}, beta / kappa {out['final_beta_kappa']}; at most "
          f"{out['max_features_per_trial']} per trial, {out['overflowed_passes']} overflowed "
          f"passes")
    return out


if __name__ == "__main__":
    main()
