"""The suite's compile report: which test files cost the most XLA compile time.

Every test process (the xdist workers, or the one process of ``-n 0``) records JAX's own
compile events (``jax.monitoring``) per test file and writes them, at the end of its session,
to a folder the controller made; the controller adds them up and prints the ten files with the
most compile time, with their count of compilations (JAX counts a program read back from the
persistent cache as one, and its read time as compile time) and of those read back, at the end
of the run.
Compilations in subprocesses that tests start are not counted.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest

_DIR_VAR = "HRCJAX_TEST_COMPILE_REPORT"
#: The compile stages JAX reports (seconds per event); a backend compile is one compilation.
_EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace",
           "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
           "/jax/core/compile/backend_compile_duration": "compile",
           "/jax/compilation_cache/cache_retrieval_time_sec": "read"}

_OWNER = pytest.StashKey[bool]()  # set on the process that made the report's folder
_current = {"file": "(collection)"}
_totals: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))


def _listener(event: str, duration: float, **_: Any) -> None:
    stage = _EVENTS.get(event)
    if stage is not None:
        row = _totals[_current["file"]]
        row[stage] += duration
        if stage == "compile":
            row["count"] += 1
        elif stage == "read":
            row["hits"] += 1


def pytest_configure(config: pytest.Config) -> None:
    if not hasattr(config, "workerinput") and _DIR_VAR not in os.environ:
        os.environ[_DIR_VAR] = tempfile.mkdtemp(prefix="hrcjax-compile-report-")
        config.stash[_OWNER] = True
    import jax

    jax.monitoring.register_event_duration_secs_listener(_listener)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    _current["file"] = item.nodeid.split("::", 1)[0]
    yield


def pytest_sessionfinish(session: pytest.Session) -> None:
    folder = os.environ.get(_DIR_VAR)
    if folder and os.path.isdir(folder):
        path = Path(folder) / f"{os.getpid()}.json"
        path.write_text(json.dumps({f: dict(v) for f, v in _totals.items()}))


def report(folder: Path) -> list[tuple[str, dict[str, float]]]:
    """Per test file, the summed stages over every process's record, most compile time
    first."""
    merged: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    for path in folder.glob("*.json"):
        for name, row in json.loads(path.read_text()).items():
            for k, v in row.items():
                merged[name][k] += v
    return sorted(merged.items(), key=lambda kv: -kv[1].get("compile", 0.0))


def pytest_terminal_summary(terminalreporter: Any, config: pytest.Config) -> None:
    if not config.stash.get(_OWNER, False):
        return
    folder = Path(os.environ[_DIR_VAR])
    rows = report(folder)
    shutil.rmtree(folder, ignore_errors=True)
    if not rows:
        return
    total = sum(r.get("compile", 0.0) for _, r in rows)
    count = int(sum(r.get("count", 0) for _, r in rows))
    hits = int(sum(r.get("hits", 0) for _, r in rows))
    tr = terminalreporter
    tr.section("compile report (XLA, in the test processes)")
    tr.write_line(f"{count} compilations ({hits} of them read from the persistent cache), "
                  f"{total:.1f} s; the ten test files with the most compile time:")
    tr.write_line(f"{'compile s':>10} {'count':>6} {'read':>6} {'trace s':>8} {'lower s':>8}  file")
    for name, r in rows[:10]:
        tr.write_line(f"{r.get('compile', 0.0):10.1f} {int(r.get('count', 0)):6d} "
                      f"{int(r.get('hits', 0)):6d} {r.get('trace', 0.0):8.1f} "
                      f"{r.get('lower', 0.0):8.1f}  {name}")
