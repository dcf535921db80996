"""The ``hrcjax`` command line."""

from __future__ import annotations

import json

import pytest

from hrcjax.cli import main
from hrcjax.tasks import get_task
from hrcjax.tasks.htm import load_task


def test_tasks_list(capsys):
    assert main(["tasks"]) == 0
    out = capsys.readouterr().out
    for name, n in [("chair_simple ", 48), ("chair_simple_parallel", 96), ("chair ", 96)]:
        line = next(line for line in out.splitlines() if line.startswith(name))
        assert line.split()[2] == str(n)


def test_tasks_show_chair(capsys):
    assert main(["tasks", "show", "chair", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "trajectories: 96" in out and "leaves:       10" in out
    assert out.splitlines()[1] == "`-- || parallel"
    assert "[9] assemble back" in out
    steps = [line for line in out.splitlines() if line.strip().split(".")[0].isdigit()]
    assert len(steps) == 10
    assert sum("bring screwdriver" in s for s in steps) == 1


def test_tasks_show_joint_and_file(tmp_path, capsys):
    assert main(["tasks", "show", "chair", "-p", "joint"]) == 0
    assert "(robot: hold, human: no action)" in capsys.readouterr().out
    path = tmp_path / "chair.yaml"
    assert main(["tasks", "export", "chair", str(path)]) == 0
    assert load_task(path) == get_task("chair")
    assert main(["tasks", "show", str(path)]) == 0
    assert "trajectories: 96" in capsys.readouterr().out


def test_preferences_commands(tmp_path, capsys):
    assert main(["preferences"]) == 0
    assert "SB'" in capsys.readouterr().out
    assert main(["preferences", "show", "SB"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["rules"][0]["rank"] == 3


def test_errors_are_reported(capsys):
    assert main(["tasks", "show", "sofa"]) == 2
    assert "unknown task 'sofa'" in capsys.readouterr().err
    assert main(["reproduce", "ch99"]) == 2
    assert "unknown reproduction" in capsys.readouterr().err


def test_reproduce_help_states_the_options_per_experiment(capsys):
    with pytest.raises(SystemExit) as e:
        main(["reproduce", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    blocks = {}
    for line in out.split("options per experiment")[1].splitlines()[1:]:
        if line.startswith("  ") and not line.startswith("    "):
            name = line.split(":")[0].strip()
            blocks[name] = []
        elif line.startswith("    --"):
            blocks[name].append(line.strip())
    applies = {name: {ln.split(":")[0] for ln in lines if "does not apply" not in ln}
               for name, lines in blocks.items() if name != "all"}
    assert applies == {"appA": {"--runs"}, "ch3": {"--primitives", "--profile", "--fresh"},
                       "ch4": {"--runs", "--profile", "--fresh"},
                       "ch5": {"--runs", "--seeds", "--profile"}}
    assert all(len(lines) == 5 for name, lines in blocks.items() if name != "all")
