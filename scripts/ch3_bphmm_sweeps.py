"""Chapter 3 with the BP-HMM against the number of Gibbs sweeps.

Runs the Chapter 3 reproduction with ``primitives="bphmm"`` under one profile (default
``thesis``: NPBayesHMM's moves, full covariances; its own run length is 50 sweeps) at several
``bp_sweeps`` values, and writes per run the primitives per group, their mean per training
trial, the positive-class F1 of every level, the chosen level and the participants to a JSON
file, with a Markdown table on stdout. Every run has the same simulated data and seed.

    PYTHONPATH=. python scripts/ch3_bphmm_sweeps.py OUT.json [--quick] [--sweeps 25 50 100 200]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import tempfile

from hrcjax.experiments import runner
from hrcjax.io.atomic import atomic_write

LEVELS = ("low_2", "intermediate_2", "high_2")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--profile", default="thesis")
    ap.add_argument("--sweeps", type=int, nargs="+", default=[25, 50, 100, 200])
    ap.add_argument("--work", default=None, help="folder for the runs' result files")
    args = ap.parse_args()
    work = pathlib.Path(args.work or tempfile.mkdtemp())
    cfgs = {s: runner.resolve("ch3", args.quick, {"primitives": "bphmm",
                                                  "profile": args.profile, "bp_sweeps": s})
            for s in args.sweeps}
    print("| sweeps | primitives RH / LH / Obj | per trial RH / LH / Obj | F1 low / "
          "intermediate / high | chosen | participants |")
    print("|---|---|---|---|---|---|")
    rows = []
    for s, cfg in cfgs.items():
        summ = runner.run_resolved("ch3", cfg, work / f"sweeps{s}", seed=0)
        rows.append({"sweeps": s, "num_primitives": summ["num_primitives"],
                     "features_per_trial": summ["features_per_trial"],
                     "positive_f1": summ["positive_f1"], "chosen_level": summ["chosen_level"],
                     "participants_correct": summ["participants_correct"],
                     "participants_total": summ["participants_total"],
                     "seconds": summ["timings_s"]["primitives"]})
        prim = " / ".join(str(v) for v in summ["num_primitives"].values())
        per = " / ".join(f"{v['mean']:.1f}" for v in summ["features_per_trial"].values())
        f1 = " / ".join(f"{summ['positive_f1'][lv]:.2f}" for lv in LEVELS)
        print(f"| {s} | {prim} | {per} | {f1} | {summ['chosen_level']} | "
              f"{summ['participants_correct']} / {summ['participants_total']} |", flush=True)
    doc = {"command": "python scripts/ch3_bphmm_sweeps.py" + (" --quick" if args.quick else ""),
           "profile": args.profile, "quick": args.quick, "seed": 0, "rows": rows}
    atomic_write(args.out, json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
