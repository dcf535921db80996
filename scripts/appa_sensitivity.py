"""Sensitivity of the Appendix A reproduction to the simulator's settings.

Runs the Appendix A reproduction (quick grid of training amounts, 10 runs) for a few
:class:`hrcjax.skills.AgentSimConfig` variants and prints a Markdown table of the final errors
(cross-task at 25 training demos per non-target task, extrapolation at 25 demos per task).
Every variant's options are validated (:func:`hrcjax.experiments.runner.resolve`) before the
first one runs.

    PYTHONPATH=. python scripts/appa_sensitivity.py [OUT_DIR]
"""

from __future__ import annotations

import pathlib
import sys
import tempfile

from hrcjax.experiments import runner
from hrcjax.skills import CROSS_CONDITIONS, METHODS

VARIANTS = {
    "default": {},
    "same curve for all agents (learn_sd=0)": {"learn_sd": 0.0},
    "less execution noise (noise_sd=0.05)": {"noise_sd": 0.05},
    "narrower agent pool (tool_sd=motor_sd=0.15)": {"tool_sd": 0.15, "motor_sd": 0.15},
    "prior from 20 representative agents": {"n_reference": 20, "reference_scale": 1.0},
}


def main(out: pathlib.Path) -> None:
    head = [*(f"cross: {c}" for c in CROSS_CONDITIONS), *(f"extrap: {m}" for m in METHODS)]
    print("| variant | " + " | ".join(head) + " |")
    print("|---" * (len(head) + 1) + "|")
    configs = {name: runner.resolve("appA", True, {"n_runs": 10, **opts})
               for name, opts in VARIANTS.items()}
    for i, (name, cfg) in enumerate(configs.items()):
        s = runner.run_resolved("appA", cfg, out / f"v{i}", seed=0)
        vals = [s["cross_task"][c]["mean"] for c in CROSS_CONDITIONS]
        vals += [s["extrapolation"][m]["mean"] for m in METHODS]
        print(f"| {name} | " + " | ".join(f"{v:.3f}" for v in vals) + " |", flush=True)


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(tempfile.mkdtemp()))
