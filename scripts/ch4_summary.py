"""Summarises scripts/ch4_readings.py result files: mean (s.d.) [95% t-interval] per curve."""

from __future__ import annotations

import json
import sys

import numpy as np

from hrcjax.experiments.results import summarise


def fmt(v) -> str:
    s = summarise(v)
    return f"{s['mean']:.2f} ({s['sd']:.2f}) [{s['ci95_low']:.2f}, {s['ci95_high']:.2f}]"


for path in sys.argv[1:]:
    d = json.load(open(path))
    cfg = d["config"]
    err = np.asarray(d["errors"])
    for i, k in enumerate(cfg["states"]):
        for j, n in enumerate(cfg["label_counts"]):
            line = f"{path} K={k} n={n}: {fmt(err[i, :, j])}"
            if "errors_lenient" in d:
                line += f" lenient {fmt(np.asarray(d['errors_lenient'])[i, :, j])}"
            line += f" zero-runs {np.mean(err[i, :, j] == 0):.2f}"
            print(line)
        if "baseline" in d:
            print(f"{path} K={k} baseline: {fmt(np.asarray(d['baseline'])[i])}")
