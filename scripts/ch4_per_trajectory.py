"""Fig 4.12 (SB): errors per test trajectory of single fitted models.

For each profile and (K, labelled count): the first R of the 100 runs of `reproduce ch4 --runs
100` (same run keys: split(fold_in(key(seed), K), 100)), each fitted once, each scored on M fresh
test trajectories one at a time (stages.score vmapped over single trajectories). Prints per
model mean and s.d. across its M trajectories, and the s.d. over all R*M.
Also reports run 0's number of EM updates (does the tolerance stop fire?). Written here:

    python scripts/ch4_per_trajectory.py \\
        docs/results/ch4_hmmlearn/fig4_12_per_trajectory.json --runs 10 --tests 100
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax import hmm
from hrcjax.experiments import ch4
from hrcjax.experiments.ch4 import config, engine, stages

POINTS = ((128, 5), (256, 10), (64, 3))


def per_model(cfg, k, runs, tests, seed=0):
    cfg = dataclasses.replace(cfg, states=(k,), runs=runs, num_test=tests)
    keys = engine.run_keys(jax.random.key(seed), k, 100)[:runs]
    data = engine.run_data(cfg, keys)
    fit_cfg = config.stage_config(cfg, config.FIT_FIELDS)
    params, ll = engine.compiled_fit(fit_cfg, engine.padded_size(k), False)(
        keys, data["train_obs"], data["train_mask"], k)
    sc = engine.scored_inputs(data)
    score_cfg = config.stage_config(cfg, config.SCORE_FIELDS)
    per_test = [n for n in ("test_obs", "test_mask", "test_labels", "allowed", "cands") if n in sc]

    def one_run(p, l, d):
        def one_test(m):
            dm = {**d, **{n: jax.lax.dynamic_slice_in_dim(d[n], m, 1, 0) for n in per_test}}
            return stages.score(p, l, dm, jnp.int32(k), cfg=score_cfg)["errors"]
        return jax.vmap(one_test)(jnp.arange(tests))  # (M, C)

    err = jax.jit(jax.vmap(one_run))(params, ll, sc)  # (R, M, C)
    # the EM's number of updates on run 0 (the tolerance stop: does it fire?)
    fit = jax.jit(lambda key, o, m: hmm.fit_em(
        jax.random.split(key, 6)[2], o, m, k, num_iters=cfg.em_iters, tol=cfg.em_tol,
        tol_scale=cfg.em_tol_scale, num_restarts=cfg.restarts, init=cfg.init))
    upd = int(fit(keys[0], data["train_obs"][0], data["train_mask"][0]).num_updates[0])
    return np.asarray(err), upd


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--tests", type=int, default=100)
    ap.add_argument("--profiles", nargs="+", default=["thesis", "data-start"])
    a = ap.parse_args()
    res = {}
    for prof in a.profiles:
        base = ch4.apply_profile(ch4.EXPERIMENTS["fig4_12"], prof)
        for k, labels in POINTS:
            t0 = time.time()
            err, upd = per_model(base, k, a.runs, a.tests)
            col = list(base.label_counts).index(labels)
            e = err[:, :, col]
            row = {"profile": prof, "K": k, "labelled": labels, "runs": a.runs,
                   "tests": a.tests, "em_updates_run0": upd,
                   "model_means": e.mean(1).round(4).tolist(),
                   "model_sds": e.std(1, ddof=1).round(4).tolist(),
                   "mean_of_model_sds": float(e.std(1, ddof=1).mean()),
                   "pooled_mean": float(e.mean()), "pooled_sd": float(e.std(ddof=1)),
                   "first_test_mean": float(e[:, 0].mean()),
                   "first_test_sd": float(e[:, 0].std(ddof=1))}
            res[f"{prof}/K{k}/L{labels}"] = row
            print(prof, k, labels, f"updates {upd}", f"mean {e.mean():.3f}",
                  f"mean within-model sd {row['mean_of_model_sds']:.3f}",
                  f"pooled sd {row['pooled_sd']:.3f}",
                  "model means", np.round(e.mean(1), 2).tolist(),
                  f"{time.time() - t0:.0f}s", flush=True)
            with open(a.out, "w") as f:
                json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
