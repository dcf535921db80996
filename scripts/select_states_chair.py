"""Label-free choice of K on the Fig 4.12 chair data, beside the labelled sweep (thesis Sec 4.2.4).

The thesis chose K = 128 hidden states for the chair task (Fig 4.11) from a sweep over K = 2, 4,
..., 256 that scores the supportive-behaviour predictions against user labels (Fig 4.12). This
script runs :func:`hrcjax.hmm.select_states` on the same kind of data -- 350 unlabelled
trajectories of the ``chair`` task with the 19 object-presence features (Sec 4.2), as
:mod:`hrcjax.experiments.ch4` builds them -- over the same K grid, with the same EM budget as the
labelled sweep (50 iterations, no tolerance stop, one random start), and writes the table
(JSON, CSV, Markdown) to ``docs/results/select_states/``. Two priors: maximum likelihood, as the
labelled sweep fits, and a weak Beta(1.1, 1.1) emission prior (pseudo-count 0.1), since the
object features are noise-free and an ML emission of exactly 0 or 1 makes a held-out recording
with an unseen combination cost ``log(tiny)`` (about -87 nats) per step.

    .venv/bin/python scripts/select_states_chair.py [--folds 5] [--iters 50] [--seed 0] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import platform
import time
from pathlib import Path

import jax
import numpy as np

from hrcjax import hmm
from hrcjax.experiments.ch4 import EXPERIMENTS
from hrcjax.io.atomic import atomic_write
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.datasets import make_dataset

VARIANTS = {"ml": {}, "map_em0.1": {"emission_pseudocount": 0.1}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--iters", type=int, default=EXPERIMENTS["fig4_12"].em_iters)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("docs/results/select_states"))
    args = ap.parse_args()
    cfg = EXPERIMENTS["fig4_12"]
    task = get_task(cfg.train_task)
    k_data, k_sel = jax.random.split(jax.random.key(args.seed))
    prefs = get_preferences(cfg.preferences)
    ds = make_dataset(k_data, task, cfg.observation, cfg.num_train, prefs)
    obs, mask = np.asarray(ds.obs), np.asarray(ds.mask)
    rows = obs[mask]
    distinct_rows = len(np.unique(rows, axis=0))
    distinct_trajectories = len(np.unique(np.asarray(ds.leaves), axis=0))
    print(f"data: obs {obs.shape}, {int(mask.sum())} valid steps, {distinct_rows} distinct "
          f"observation rows, {distinct_trajectories} distinct trajectories", flush=True)
    load_before = open("/proc/loadavg").read().split()[:3]
    results = {}
    for name, prior in VARIANTS.items():
        t0 = time.perf_counter()
        res = hmm.select_states(k_sel, obs, mask, cfg.states, num_folds=args.folds,
                                num_iters=args.iters, tol=None, num_restarts=cfg.restarts,
                                **prior)
        secs = time.perf_counter() - t0
        results[name] = {
            "prior": prior, "seconds": round(secs, 1),
            "candidates": res.candidates.tolist(),
            "heldout_ll_per_step": res.heldout_ll_per_step.tolist(),
            "heldout_se": res.heldout_se.tolist(),
            "heldout_ll_folds": res.heldout_ll_folds.tolist(),
            "train_ll_per_step": (res.train_ll / mask.sum()).tolist(),
            "bic": res.bic.tolist(), "num_params": res.num_params.tolist(),
            "choice_one_se": res.choice,
            "choice_max": int(res.candidates[int(hmm.selection.choose_states(
                res.heldout_ll_folds, "max")[0])]),
            "choice_bic": res.choice_bic,
        }
        print(f"{name}: {secs:.0f} s, choice {res.choice} (one s.e.), "
              f"{results[name]['choice_max']} (max), BIC {res.choice_bic}", flush=True)
    out = {
        "what": "select_states on the Fig 4.12 chair data (350 trajectories, objects, SB)",
        "config": {"task": cfg.train_task, "observation": cfg.observation,
                   "num_train": cfg.num_train, "candidates": list(cfg.states),
                   "num_folds": args.folds, "num_iters": args.iters, "tol": None,
                   "num_restarts": cfg.restarts, "seed": args.seed},
        "data": {"valid_steps": int(mask.sum()), "distinct_observation_rows": distinct_rows,
                 "distinct_trajectories": distinct_trajectories},
        "machine": {"cpu_count": os.cpu_count(), "loadavg_before": load_before,
                    "loadavg_after": open("/proc/loadavg").read().split()[:3],
                    "jax": jax.__version__, "python": platform.python_version()},
        "results": results,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "chair_fig4_12.json", json.dumps(out, indent=2) + "\n")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["prior", "K", "heldout_ll_per_step", "heldout_se", "train_ll_per_step", "bic",
                "num_params"])
    for name, r in results.items():
        for i, k in enumerate(r["candidates"]):
            w.writerow([name, k, f"{r['heldout_ll_per_step'][i]:.5f}", f"{r['heldout_se'][i]:.5f}",
                        f"{r['train_ll_per_step'][i]:.5f}", f"{r['bic'][i]:.1f}",
                        r["num_params"][i]])
    atomic_write(args.out / "chair_fig4_12.csv", buf.getvalue())
    lines = ["| K | " + " | ".join(str(k) for k in cfg.states) + " |",
             "|---" * (len(cfg.states) + 1) + "|"]
    for name, r in results.items():
        lines.append(f"| held-out LL / step ({name}) | "
                     + " | ".join(f"{v:.3f}" for v in r["heldout_ll_per_step"]) + " |")
        lines.append(f"| BIC / 1000 ({name}) | "
                     + " | ".join(f"{v / 1000:.1f}" for v in r["bic"]) + " |")
    atomic_write(args.out / "chair_fig4_12.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
