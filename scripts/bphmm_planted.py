"""The BP-HMM's primitive count on planted recordings, against the capacity L and the run length.

Fits :func:`hrcjax.hmm.bphmm.fit` to :func:`hrcjax.hmm.bphmm.planted.planted_recordings`
(12 recordings, 8 correlated primitives in identical pairs of recordings, one used by one
recording only, one by two for a short segment each; z-normalised) under the move sets and
emission models of the Chapter 3 profiles, at L = 16, 32 and 64, and writes per fit the count
of used primitives over the sweeps (mean of each quarter of the chain), the Hamming distance
of the matched training states, births, deaths and full-capacity rejections to a JSON file
and a Markdown table to stdout.

    PYTHONPATH=. python scripts/bphmm_planted.py [OUT.json] [--sweeps S]
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import numpy as np
from scipy.optimize import linear_sum_assignment

from hrcjax.hmm import bphmm
from hrcjax.hmm.bphmm.planted import planted_recordings
from hrcjax.io.atomic import atomic_write

#: (name, fit settings): the thesis profile's move set and emissions, and the truncated one's.
SETTINGS = {
    "toolbox, full covariance": {"moves": "toolbox", "emission": "full"},
    "truncated, diagonal": {"moves": "truncated", "emission": "diag"},
}


def hamming(z_true: np.ndarray, z_est: np.ndarray, el: int) -> float:
    """Hamming distance of the state paths after Hungarian matching of the labels."""
    k = int(z_true.max()) + 1
    conf = np.zeros((k, el))
    np.add.at(conf, (z_true.ravel(), z_est.ravel()), 1)
    rows, cols = linear_sum_assignment(-conf)
    return float(1.0 - conf[rows, cols].sum() / z_true.size)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="bphmm_planted.json")
    ap.add_argument("--sweeps", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--capacities", type=int, nargs="+", default=[16, 32, 64])
    args = ap.parse_args()
    p = planted_recordings(args.seed)
    flat = p.x.reshape(-1, p.x.shape[-1])
    x = ((p.x - flat.mean(0)) / flat.std(0)).astype(np.float32)
    truth = int(p.features.any(0).sum())
    rows = []
    print(f"planted: {x.shape[0]} recordings x {x.shape[1]} steps, {truth} primitives; "
          f"{args.sweeps} sweeps, 2 chains, NPBayesHMM's prior")
    print("| moves, emissions | L | used primitives by quarter of the chain | Hamming | "
          "births | deaths | no free slot | s |")
    print("|---|---|---|---|---|---|---|---|")
    for name, opts in SETTINGS.items():
        for el in args.capacities:
            t = time.perf_counter()
            res = bphmm.fit(jax.random.key(args.seed), x, num_primitives=el,
                            num_sweeps=args.sweeps, num_chains=2,
                            prior=bphmm.NPBAYESHMM_PRIOR,
                            resample=bphmm.NPBAYESHMM_RESAMPLE, **opts)
            act = np.asarray(res.trace.num_active, float)
            secs = time.perf_counter() - t
            quarters = [float(q.mean()) for q in np.array_split(act, 4, axis=1)]
            st = bphmm.select(res, "last")
            ham = hamming(p.z, np.asarray(bphmm.training_states(st, x)), el)
            row = {"setting": name, **opts, "L": el, "sweeps": args.sweeps, "truth": truth,
                   "used_by_quarter": quarters, "used_final": act[:, -1].tolist(),
                   "hamming": ham, "births": int(res.trace.births.sum()),
                   "deaths": int(res.trace.deaths.sum()),
                   "no_slot": int(res.trace.no_slot.sum()), "seconds": secs}
            rows.append(row)
            print(f"| {name} | {el} | " + " / ".join(f"{q:.1f}" for q in quarters)
                  + f" | {ham:.3f} | {row['births']} | {row['deaths']} | {row['no_slot']} | "
                  f"{secs:.0f} |", flush=True)
    doc = {"command": "python scripts/bphmm_planted.py", "seed": args.seed,
           "data": {"recordings": int(x.shape[0]), "steps": int(x.shape[1]),
                    "channels": int(x.shape[2]), "primitives": truth},
           "chains": 2, "rows": rows}
    atomic_write(args.out, json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
