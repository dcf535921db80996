"""scripts/bphmm_unit_trace.py: a kept BP-HMM group unit's trace and counts, worked out by
hand on a unit file written through the unit store."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from hrcjax.io.units import UnitStore

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("bphmm_unit_trace",
                                              ROOT / "scripts" / "bphmm_unit_trace.py")
script = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(script)


def test_unit_trace_counts(tmp_path, monkeypatch, capsys):
    # 4 trials, capacity 5: slot 0 used by all, slot 1 by trials 0-1, slot 3 by trial 2 only
    f = np.zeros((4, 5), bool)
    f[:, 0] = True
    f[:2, 1] = True
    f[2, 3] = True
    store = UnitStore(tmp_path, "d")
    store.save("bphmm-RH", {"features": f, "trace_num_active": np.array([2, 3, 3, 3]),
                            "trace_gamma": np.array([5.0, 4.0, 3.5, 3.25]),
                            "trace_births": np.array([0, 2, 0, 1]),
                            "trace_deaths": np.array([0, 0, 1, 0]),
                            "trace_no_slot": np.array([0, 0, 2, 3])})
    path = str(store.path("bphmm-RH"))
    got = script.unit_trace(path)
    assert (got["used"], got["single_trial"], got["capacity"], got["sweeps"]) == (3, 1, 5, 4)
    assert got["median_trials_per_primitive"] == 2.0  # shares 4, 2, 1
    assert got["mean_per_trial"] == 7 / 4
    assert got["no_slot"] == [0, 0, 2, 3] and got["gamma"] == [5.0, 4.0, 3.5, 3.25]
    out = tmp_path / "trace.json"
    monkeypatch.setattr("sys.argv", ["x", str(out), path])
    script.main()
    assert json.loads(out.read_text())["units"][0]["births"] == [0, 2, 0, 1]
    assert "births 3, deaths 1, refused 5 (5 in the second half)" in capsys.readouterr().out
    store.save("bphmm-LH", {"features": f})
    with pytest.raises(ValueError, match="trace_num_active"):
        script.unit_trace(str(store.path("bphmm-LH")))
