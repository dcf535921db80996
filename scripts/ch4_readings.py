"""Chapter 4 readings side by side (docs/reproduction.md, Chapter 4): one figure at a few K
under a profile plus field overrides, every run's errors written to a JSON file.

    python scripts/ch4_readings.py OUT.json --fig fig4_12 --states 128 --runs 20 \\
        --profile thesis [--set objects=block --set init=random ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from hrcjax.experiments import ch4


def _value(v: str):
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    return v


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--fig", default="fig4_12")
    ap.add_argument("--states", default="128")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--profile", default="thesis")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()
    cfg = ch4.apply_profile(ch4.EXPERIMENTS[a.fig], a.profile)
    over = {k: _value(v) for k, v in (s.split("=", 1) for s in a.set)}
    if "label_counts" in over:  # a comma-separated list
        over["label_counts"] = tuple(int(x) for x in str(over["label_counts"]).split(","))
    cfg = dataclasses.replace(cfg, runs=a.runs,
                              states=tuple(int(k) for k in a.states.split(",")), **over)
    t0 = time.perf_counter()
    res = ch4.sweep(cfg, seed=a.seed, show_progress=False)
    total = time.perf_counter() - t0
    out = {"config": dataclasses.asdict(cfg), "calibrated": ch4.calibrated_reference(cfg)}
    for name, v in res.items():
        out[name] = np.asarray(v).tolist()
    for i, k in enumerate(cfg.states):
        for j, n in enumerate(cfg.label_counts):
            e = res["errors"][i, :, j]
            line = (f"K={k} labels={n}: {e.mean():.3f} (sd {e.std():.3f}, "
                    f"zero {np.mean(e == 0):.2f})")
            if "errors_lenient" in res:
                line += f" lenient {res['errors_lenient'][i, :, j].mean():.3f}"
            print(line, flush=True)
        if "baseline" in res:
            b = res["baseline"][i]
            print(f"K={k} baseline: {b.mean():.3f} (sd {b.std():.3f})", flush=True)
    print(f"calibrated {out['calibrated']}; seconds {total:.1f}", flush=True)
    with open(a.out, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main()
