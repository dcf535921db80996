"""The sampler trace of one BP-HMM group fit kept by ``hrcjax reproduce ch3 --primitives bphmm``.

A Chapter 3 run keeps each finished signal group as a unit file
``OUT/ch3/.units/unit-bphmm-<group>-*.npz`` (the best chain's last sample and its per-sweep
trace). This script reads such files and writes, per group, the primitives used in each sweep,
gamma, the accepted births and deaths and the births refused for want of a free slot, and of
the kept sample the primitives used, those used by one trial only, the median number of trials
sharing a primitive and the mean number per trial; JSON to OUT, a line per group on stdout.
It works on the units of a stopped run too.

    python scripts/bphmm_unit_trace.py OUT.json UNIT.npz [UNIT.npz ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hrcjax.io.atomic import atomic_write

TRACES = ("num_active", "gamma", "births", "deaths", "no_slot")


def unit_trace(path: str) -> dict:
    """The trace and final counts of the unit file ``path`` (see the module docstring)."""
    with np.load(path) as z:
        missing = [k for k in ("features", *(f"trace_{t}" for t in TRACES)) if k not in z.files]
        if missing:
            raise ValueError(f"{path}: not a BP-HMM group unit with traces (no {missing})")
        shared = z["features"].sum(0)
        used = shared[shared > 0]
        out = {"unit": str(z["__unit__"]), "file": Path(path).name,
               "sweeps": int(z["trace_num_active"].size),
               "used": int(used.size), "single_trial": int((used == 1).sum()),
               "median_trials_per_primitive": float(np.median(used)) if used.size else 0.0,
               "mean_per_trial": float(z["features"].sum(1).mean()),
               "capacity": int(shared.size)}
        for t in TRACES:
            v = z[f"trace_{t}"]
            out[t] = v.tolist() if t != "gamma" else [round(float(g), 3) for g in v]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("units", nargs="+")
    args = ap.parse_args()
    rows = [unit_trace(p) for p in args.units]
    for r in rows:
        half = r["sweeps"] // 2
        print(f"{r['unit']}: {r['used']} of {r['capacity']} used ({r['single_trial']} by one "
              f"trial), births {sum(r['births'])}, deaths {sum(r['deaths'])}, refused "
              f"{sum(r['no_slot'])} ({sum(r['no_slot'][half:])} in the second half)")
    atomic_write(args.out, json.dumps({"units": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
