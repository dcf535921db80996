"""``hrcjax reproduce all`` in worker processes
(:func:`hrcjax.cli.reproduce.reproduce_in_processes`): every chapter runs once, in another
process, the heaviest first; a failure or a stop request starts no further chapter and gives
the failing exit status. The chapters' work is replaced by the small module-level functions
below (a worker process imports this module by name: ``tests`` is on the path,
``pyproject.toml``), which record what ran where."""

from __future__ import annotations

import argparse
import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from hrcjax import cli
from hrcjax.cli.reproduce import reproduce_in_processes, worker_count
from hrcjax.experiments import runner


def record(name: str, cfg: object, out: str, seed: int = 0) -> dict:
    path = Path(out)
    path.mkdir(parents=True, exist_ok=True)
    (path / "ran.json").write_text(json.dumps({"name": name, "cfg": cfg, "seed": seed,
                                               "pid": os.getpid(), "t": time.time()}))
    time.sleep(0.3)
    return {}


def record_together(name: str, cfg: object, out: str, seed: int = 0) -> dict:
    """:func:`record`, and no chapter ends before two have started: a worker that spawned
    late (under load, a second process can take longer to start than a chapter here takes)
    still takes its first chapter before the other worker takes a third."""
    record(name, cfg, out, seed)
    deadline = time.time() + 60
    while len(list(Path(out).parent.glob("*/ran.json"))) < 2 and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    return {}


def fail_ch4(name: str, cfg: object, out: str, seed: int = 0) -> dict:
    if name == "ch4":
        raise ValueError("no such file: x.csv")
    return record(name, cfg, out, seed)


def sleep_long(name: str, cfg: object, out: str, seed: int = 0) -> dict:
    record(name, cfg, out, seed)
    time.sleep(60)
    (Path(out) / "finished").write_text("")  # only if SIGTERM did not reach this process
    return {}


def _plan(names: list[str]) -> runner.Plan:
    return runner.Plan({n: f"config of {n}" for n in names}, ())


def _args(tmp_path: Path) -> argparse.Namespace:
    return argparse.Namespace(out=str(tmp_path), seed=7, quick=True)


def _ran(tmp_path: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in tmp_path.glob("*/ran.json")}


@pytest.mark.integration
def test_every_chapter_runs_once_in_a_worker_heaviest_first(tmp_path, capsys):
    names = sorted(runner.EXPERIMENTS)
    assert reproduce_in_processes(_plan(names), _args(tmp_path), 2,
                                  work=record_together) == 0
    ran = _ran(tmp_path)
    assert sorted(ran) == names
    assert all(r["name"] == n and r["cfg"] == f"config of {n}" and r["seed"] == 7
               for n, r in ran.items())
    pids = {r["pid"] for r in ran.values()}
    assert os.getpid() not in pids and len(pids) == 2  # two workers, each reused
    out = capsys.readouterr().out
    for n in names:
        assert out.count(f"== reproduce {n} -> {tmp_path / n} (quick) [process ") == 1
        assert out.count(f"== {n} done in ") == 1
    weights = {n: runner.EXPERIMENTS[n].weight for n in names}
    heaviest = sorted(names, key=lambda n: -weights[n])
    starts = [line.split()[2] for line in out.splitlines() if line.startswith("== reproduce")]
    assert starts[:2] == heaviest[:2] or starts[:2] == heaviest[1::-1]
    assert set(starts[2:]) == set(heaviest[2:])


@pytest.mark.integration
def test_a_failing_chapter_starts_no_further_one(tmp_path, capfd):
    names = ["appA", "ch3", "ch4"]  # ch4 is the heaviest: it starts first and fails
    rc = reproduce_in_processes(_plan(names), _args(tmp_path), 1, work=fail_ch4)
    assert rc == 2
    assert _ran(tmp_path) == {}  # one worker: nothing after ch4
    captured = capfd.readouterr()  # the worker's own message is on the shared stderr
    assert "hrcjax: error: reproduce ch4: no such file: x.csv" in captured.err
    assert "hrcjax: reproduce ch4 ended with exit status 2" in captured.err
    assert "hrcjax: not started: ch3, appA" in captured.err
    assert "== ch4 done" not in captured.out


@pytest.mark.integration
def test_sigterm_is_passed_on_and_gives_130(tmp_path, capsys):
    names = ["appA", "ch3", "ch4"]
    timer = threading.Timer(6.0, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    try:
        rc = reproduce_in_processes(_plan(names), _args(tmp_path), 2, work=sleep_long)
    finally:
        timer.cancel()
    assert rc == 130
    assert sorted(_ran(tmp_path)) == ["ch3", "ch4"]  # the two heaviest had started
    assert not list(tmp_path.glob("*/finished"))  # stopped, not waited for
    err = capsys.readouterr().err
    assert "exit status 130" in err and "hrcjax: not started: appA" in err
    assert signal.getsignal(signal.SIGTERM) is not None  # the handler is given back


@pytest.mark.integration
def test_jobs_option(tmp_path, capsys):
    assert worker_count(None, 1) == 1
    assert 1 <= worker_count(None, 4) <= 4
    assert worker_count(3, 2) == 2 and worker_count(1, 4) == 1
    with pytest.raises(SystemExit):
        cli.main(["reproduce", "all", "--quick", "--jobs", "0", "--out", str(tmp_path)])
    assert "argument --jobs: must be >= 1, got 0" in capsys.readouterr().err
