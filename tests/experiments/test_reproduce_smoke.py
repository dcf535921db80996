"""Smoke run of every reproduction at ``--quick`` size through the CLI (what the README's main
command runs). Values are checked in each piece's own tests; here: it runs, and writes readable
result files and plots."""

from __future__ import annotations

import json

from hrcjax.cli import main
from hrcjax.experiments import REPRODUCTIONS


def test_reproduce_all_quick(tmp_path, capsys):
    assert main(["reproduce", "all", "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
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
    assert len(point["values"]) == doc["config"]["runs"]
    ref = doc["config"]["calibrated_reference"]  # exact Bayes probabilities, 96 trajectories
    assert abs(ref["mean"] - 13 / 6) < 1e-9 and ref["lenient"] == 0.0
    assert any(p["curve"].endswith("lenient count") for p in doc["points"])
    for fig in ("fig4_5", "fig4_6", "fig4_8", "fig4_9", "fig4_12", "fig4_13"):
        assert (ch4 / f"{fig}.png").exists()
