"""Smoke run of every reproduction at ``--quick`` size through the CLI (what the README's main
command runs), with ``--runs 2 --seeds 4`` (``reproduce all`` applies each option where it
applies and runs to the end). Values are checked in each piece's own tests; here: it runs,
the options reach every experiment they apply to, and it writes readable result files and plots.
Part of the integration tier (``-m integration``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hrcjax.cli import main
from hrcjax.experiments import REPRODUCTIONS

pytestmark = pytest.mark.integration


def test_reproduce_all_quick(tmp_path, capsys):
    argv = ["reproduce", "all", "--quick", "--runs", "2", "--seeds", "4", "--out", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "== note: --runs 2 is ignored by ch3 " in out
    assert "== note: --seeds 4 is ignored by appA, ch3, ch4 " in out
    for name in REPRODUCTIONS:
        assert f"== {name} done" in out
        folder = tmp_path / name
        pngs = list(folder.glob("*.png"))
        assert pngs and all(p.stat().st_size > 5000 for p in pngs), name
        for path in folder.glob("*.json"):
            json.loads(path.read_text())
    ch4 = tmp_path / "ch4"
    doc = json.loads((ch4 / "fig4_12.json").read_text())
    assert doc["config"]["preferences"] == "SB" and doc["versions"]["jax"]
    point = doc["points"][0]
    assert {"mean", "sd", "ci95_low", "ci95_high", "values"} <= set(point)
    assert doc["config"]["runs"] == 2 and len(point["values"]) == 2  # --runs
    ref = doc["config"]["calibrated_reference"]  # exact Bayes probabilities, 96 trajectories
    # 13/6 over all leaves; the thesis profile scores from leaf 2, where the first leaf's
    # exact 0.5 tie (1 error per trajectory) is not scored: 13/6 - 1 = 7/6
    assert abs(ref["mean"] - 7 / 6) < 1e-9 and ref["lenient"] == 0.0
    assert any(p["curve"].endswith("lenient count") for p in doc["points"])
    for fig in ("fig4_5", "fig4_6", "fig4_8", "fig4_9", "fig4_12", "fig4_13"):
        assert (ch4 / f"{fig}.png").exists()
    # ch5: --runs for the thesis protocol (2 runs x 5 test trajectories), --seeds for the other
    thesis = json.loads((tmp_path / "ch5" / "fig5_1_thesis.json").read_text())
    seeds = json.loads((tmp_path / "ch5" / "fig5_1_seeds.json").read_text())
    assert thesis["config"]["runs"] == 2 and seeds["config"]["seeds"] == 4
    assert {p["n"] for p in thesis["points"]} == {10} and {p["n"] for p in seeds["points"]} == {4}
    # appA: --runs independent agent pools
    appa = json.loads((tmp_path / "appA" / "appa_results.json").read_text())
    assert appa["config"]["n_runs"] == 2
    values = np.asarray(appa["cross_task"]["conditions"]["all other tasks"]["values"])
    assert values.shape[0] == 2
    # ch3 has no runs: one evaluation, as without the options
    assert json.loads((tmp_path / "ch3" / "summary.json").read_text())["config"]["quick"]
