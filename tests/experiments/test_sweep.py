"""``hrcjax sweep`` end to end: a user's task file through the CLI for both kinds,
validation errors, resume after SIGKILL.

References are independent of the sweep machinery: the supportive sweep of a task *file* is
compared with :func:`hrcjax.experiments.ch4.sweep_states` on the *built-in* task under the
documented keys; the learning sweep with :func:`hrcjax.rl.train_curves` on the built-in chair;
a resumed run's files with an uninterrupted run's, byte for byte.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest

from hrcjax.cli import main
from hrcjax.experiments import ch4
from hrcjax.tasks import get_task
from hrcjax.tasks.htm import save_task

_SUPPORTIVE = """\
kind: supportive
name: mine
seed: 3
task: {task}
observation: signature
num_train: 12
states: {states}
runs: {runs}
runs_per_unit: {per_unit}
em: {{iters: 4}}
preferences: user1
label_counts: [2, 4]
num_test: 2
"""


def _points(path: Path) -> list[dict]:
    return json.loads(path.read_text())["points"]


def test_supportive_sweep_of_a_task_file(tmp_path, capsys):
    save_task(get_task("chair_simple"), tmp_path / "my_chair.yaml")
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(_SUPPORTIVE.format(task="my_chair.yaml", states="[3, 5]", runs=3,
                                      per_unit=2))
    out = tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    for name in ("mine.json", "mine.csv", "mine.png", "summary.json"):
        assert (out / name).is_file(), name
    got = {(p["states"], p["labels"]): p["values"] for p in _points(out / "mine.json")}
    ref = ch4.Ch4Config("ref", "", "chair_simple", "chair_simple", "signature", "user1",
                        num_train=12, label_counts=(2, 4), states=(3, 5), runs=3, num_test=2,
                        em_iters=4, first_row=1)
    for k in (3, 5):
        keys = jax.random.split(jax.random.fold_in(jax.random.key(3), k), 3)
        want = ch4.sweep_states(ref, k, keys)["errors"]
        for j, n in enumerate((2, 4)):
            np.testing.assert_allclose(got[(k, n)], want[:, j], rtol=0, atol=1e-6)


def test_learning_sweep_of_a_task_file(tmp_path):
    from hrcjax.rl import algorithm_config, make_env, train_curves

    save_task(get_task("chair"), tmp_path / "chair_copy.json")
    cfg = tmp_path / "learn.yaml"
    cfg.write_text("kind: learning\nname: learn\nseed: 5\ntask: chair_copy.json\n"
                   "algorithms: [human_watch]\nbudgets: [1, 3]\nseeds: 3\nseeds_per_unit: 2\n"
                   "n_test: 2\n")
    out = tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    assert (out / "learn.png").is_file() and (out / "summary.json").is_file()
    got = {p["episodes"]: p["values"] for p in _points(out / "learn.json")}
    acfg = algorithm_config("human_watch")
    k_alg = jax.random.fold_in(jax.random.key(5), 0)
    want = train_curves(jax.random.fold_in(k_alg, 1), make_env(acfg), acfg, (1, 3), 3, 2)
    for i, b in enumerate((1, 3)):
        np.testing.assert_allclose(got[b], want["errors"][:, i, :].mean(-1), rtol=0, atol=1e-9)


@pytest.mark.parametrize("text, key", [
    ("kind: supportive\ntask: chair_simple\nobservation: signature\nnum_train: 10\n"
     "states: [2]\npreferences: user1\nlabel_counts: [2]\nbogus: 1\n", "bogus"),
    ("kind: supportive\ntask: chair_simple\nobservation: signature\nnum_train: 10\n"
     "states: [2]\npreferences: user1\nlabel_counts: [20]\n", "label_counts"),
    ("kind: supportive\ntask: missing_task.yaml\nobservation: signature\nnum_train: 10\n"
     "states: [2]\npreferences: user1\nlabel_counts: [2]\n", "task"),
    ("kind: learning\nalgorithms: [human_watch]\nbudgets: [3, 1]\n", "budgets"),
])
def test_invalid_configs_are_refused_before_any_work(tmp_path, capsys, text, key):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(cfg) in err and key in err, err
    assert not (tmp_path / "out").exists()


def test_example_configs_print_and_run(tmp_path, capsys):
    assert main(["sweep", "--example", "supportive"]) == 0
    text = capsys.readouterr().out
    assert "kind: supportive" in text and "#" in text


def _sweep_cmd(cfg: Path, out: Path) -> list[str]:
    return [sys.executable, "-c", "import sys; from hrcjax.cli import main; "
            "sys.exit(main(sys.argv[1:]))", "sweep", str(cfg), "--out", str(out), "--quiet"]


def _files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}


def _slow_sweep(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """8 units: K = 3 (padded to 16 states), 20 (64), 70, 90, 2 runs each; each later K waits
    for a compilation of seconds, so a signal after the first units lands mid-sweep."""
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(_SUPPORTIVE.format(task="chair_simple", states="[3, 20, 70, 90]", runs=2,
                                      per_unit=1))
    return cfg, {**os.environ, "HRCJAX_CACHE": "off"}


def _wait_for_units(proc: subprocess.Popen, units: Path, n: int) -> None:
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if units.is_dir() and len(list(units.glob("*.npz"))) >= n:
            return
        time.sleep(0.01)


@pytest.mark.integration
def test_resume_after_sigkill_gives_identical_files(tmp_path):
    cfg, env = _slow_sweep(tmp_path)
    whole = tmp_path / "whole"
    subprocess.run(_sweep_cmd(cfg, whole), check=True, env=env, timeout=600)

    cut = tmp_path / "cut"
    proc = subprocess.Popen(_sweep_cmd(cfg, cut), env=env, stderr=subprocess.DEVNULL)
    units = cut / ".units"
    _wait_for_units(proc, units, 2)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    kept = len(list(units.glob("*.npz")))
    assert 1 <= kept < 8, f"the kill should land mid-sweep ({kept} of 8 units stored)"
    assert not (cut / "mine.json").exists()
    subprocess.run(_sweep_cmd(cfg, cut), check=True, env=env, timeout=600)
    assert _files(cut) == _files(whole)


def _free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("JAX_", "SLURM_", "OMPI_")) and k != "XLA_FLAGS"}
    return {**env, "JAX_PLATFORMS": "cpu", "HRCJAX_CACHE": "off"}


# The learning variant is slow (about 50 s quiet): CI keeps the supportive one, and the learners
# across processes stay covered by tests/test_distributed.py; run it with -m slow.
@pytest.mark.integration
@pytest.mark.parametrize("kind", ["supportive", pytest.param("learning", marks=pytest.mark.slow)])
def test_two_processes_write_the_files_of_one(tmp_path, kind):
    """2 processes on 127.0.0.1 (jax.distributed, CPU collectives) against 1 process: the
    same result files, byte for byte (a fixed number of runs per device)."""
    cfg = tmp_path / "sweep.yaml"
    if kind == "supportive":
        cfg.write_text(_SUPPORTIVE.format(task="chair_simple", states="[3, 5]", runs=4,
                                          per_unit="null"))
    else:
        cfg.write_text("kind: learning\nname: mine\nalgorithms: [human_watch, hmab]\n"
                       "budgets: [1, 3]\nseeds: 4\nn_test: 2\n")
    env = _clean_env()
    one = tmp_path / "one"
    subprocess.run(_sweep_cmd(cfg, one) + ["--runs-per-device", "1"], check=True, env=env,
                   timeout=300)
    two = tmp_path / "two"
    port = _free_port()
    procs = [subprocess.Popen(_sweep_cmd(cfg, two) + [
        "--runs-per-device", "1", "--coordinator", f"127.0.0.1:{port}", "--num-processes", "2",
        "--process-id", str(i)], env=env, stderr=subprocess.PIPE, text=True) for i in (0, 1)]
    try:
        for p in procs:
            _, err = p.communicate(timeout=300)
            assert p.returncode == 0, err
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    files = _files(one)
    assert "mine.json" in files and _files(two) == files


@pytest.mark.integration
def test_ctrl_c_stops_after_the_current_unit_and_names_what_is_kept(tmp_path):
    cfg, env = _slow_sweep(tmp_path)
    out = tmp_path / "out"
    proc = subprocess.Popen(_sweep_cmd(cfg, out), env=env, stderr=subprocess.PIPE, text=True)
    units = out / ".units"
    _wait_for_units(proc, units, 1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    kept = len(list(units.glob("*.npz")))
    assert proc.returncode == 130, err
    assert "stopped after unit" in err and f"{kept} of 8 units kept in {units}" in err, err
    assert kept < 8 and not (out / "mine.json").exists()
    subprocess.run(_sweep_cmd(cfg, out), check=True, env=env, timeout=600)
    assert len(list(units.glob("*.npz"))) == 8 and (out / "mine.json").is_file()
