"""The one JSON shape every ``benchmarks/bench_*.py --out FILE.json`` writes.

``scripts/benchmark_page.py`` reads these files (``docs/results/benchmarks/*.json``) and writes
``docs/benchmarks.md`` and one figure per workload from them. A file is::

    {"schema": 1,
     "script": "benchmarks/bench_hmm.py",
     "command": "python benchmarks/bench_hmm.py --ks 8,64 --out hmm.json",  # exact argv
     "machine": {"cpu": "AMD EPYC", "cores": 2, "python": "3.11.7",
                 "versions": {"hrcjax": ..., "jax": ..., "jaxlib": ..., "numpy": ..., <peers>},
                 "loadavg_start": [..], "loadavg_end": [..], <script extras, e.g.
                 "matmul_gflops">},
     "workloads": [{"name": "hmm_em", "title": ..., "size": ["K"], "unit": "ms per EM
                    iteration", "scale": 1e3, "baseline": "hrcjax", "fixed": {"N": 500},
                    "about": "what is timed", "columns": {"compile s": "compile_s"}}],
     "rows": [{"workload": "hmm_em", "size": {"K": 8}, "method": "hrcjax",
               "seconds": 0.0005, "ratio": 1.0, "extra": {...}}]}

``seconds`` is the cost of one unit of the workload (``unit``, shown as ``seconds * scale``);
``ratio`` is a row's ``seconds`` over the baseline method's (hrcjax) at the same size, both
measured in the same run (None where either is missing). Needs only the standard library,
so a script can import it before JAX starts.
"""

from __future__ import annotations

import importlib.metadata as md
import json
import math
import os
import platform
import shlex
import sys
from pathlib import Path

SCHEMA = 1
ROOT = Path(__file__).resolve().parents[1]


def cpu_model() -> str:
    """The ``model name`` line of ``/proc/cpuinfo`` (``platform.processor()`` without it)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def version(package: str) -> str | None:
    """The installed version of ``package``, None when it is not installed."""
    try:
        return md.version(package)
    except md.PackageNotFoundError:
        return None


def loadavg() -> list[float]:
    """The 1, 5 and 15 minute load averages."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return []


def machine(peers: tuple[str, ...] = (), **extra: object) -> dict:
    """The machine and the versions a run used (call at the start of the run)."""
    versions = {p: version(p) for p in ("hrcjax", "jax", "jaxlib", "numpy", *peers)}
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "arch": platform.machine(),
        "python": platform.python_version(),
        "versions": versions,
        "loadavg_start": loadavg(),
        **extra,
    }


def command(argv: list[str] | None = None) -> str:
    """The exact command line, the script's path relative to the repository root."""
    argv = list(sys.argv if argv is None else argv)
    script = Path(argv[0]).resolve()
    name = str(script.relative_to(ROOT)) if script.is_relative_to(ROOT) else argv[0]
    return shlex.join(["python", name, *argv[1:]])


def workload(name: str, title: str, size: list[str], unit: str, scale: float = 1.0,
             baseline: str = "hrcjax", fixed: dict | None = None, about: str = "",
             columns: dict[str, str] | None = None) -> dict:
    """A workload's description: ``size`` names the size parameters of its rows (the first one
    is the x axis of its figure), ``unit`` the cost one row's ``seconds`` is of; ``columns``
    (header -> key of the baseline rows' ``extra``) adds columns to its table."""
    return {"name": name, "title": title, "size": list(size), "unit": unit, "scale": scale,
            "baseline": baseline, "fixed": dict(fixed or {}), "about": about,
            "columns": dict(columns or {})}


def row(workload: str, size: dict, method: str, seconds: float | None, **extra: object) -> dict:
    """One measured figure: ``seconds`` of one unit of ``workload`` by ``method`` at ``size``
    (None or NaN: not measured / not reached)."""
    def clean(v: object) -> object:  # NaN / inf (not valid JSON) as None
        return None if isinstance(v, float) and not math.isfinite(v) else v

    seconds = clean(None if seconds is None else float(seconds))
    return {"workload": workload, "size": dict(size), "method": method, "seconds": seconds,
            "extra": {k: clean(v) for k, v in extra.items()}}


def with_ratios(workloads: list[dict], rows: list[dict]) -> list[dict]:
    """``rows`` with ``ratio`` = seconds / the baseline method's seconds at the same size."""
    base = {w["name"]: w["baseline"] for w in workloads}
    ref = {(r["workload"], json.dumps(r["size"], sort_keys=True)): r["seconds"] for r in rows
           if r["method"] == base.get(r["workload"])}
    out = []
    for r in rows:
        b = ref.get((r["workload"], json.dumps(r["size"], sort_keys=True)))
        ok = b is not None and r["seconds"] is not None and b > 0
        out.append({**r, "ratio": r["seconds"] / b if ok else None})
    return out


def write(path: str | os.PathLike, script: str, machine_info: dict, workloads: list[dict],
          rows: list[dict], argv: list[str] | None = None) -> None:
    """Write one run's figures as JSON (``machine_info`` from :func:`machine`; the end load
    average is added here)."""
    names = {w["name"] for w in workloads}
    unknown = sorted({r["workload"] for r in rows} - names)
    if unknown:
        raise ValueError(f"rows name workloads that are not described: {unknown}")
    doc = {"schema": SCHEMA, "script": script, "command": command(argv),
           "machine": {**machine_info, "loadavg_end": loadavg()}, "workloads": workloads,
           "rows": with_ratios(workloads, rows)}
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    print(f"# wrote {path}")
