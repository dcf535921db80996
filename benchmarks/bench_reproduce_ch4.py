"""Wall and CPU time of ``hrcjax reproduce ch4`` (``--runs 100`` under 15 minutes on
2 cores), optionally of an older source tree in the same run, for a before/after table.

    python benchmarks/bench_reproduce_ch4.py [--runs 100] [--quick]
                                             [--src DIR ...] [--label NAME ...]

Each ``--src`` (default: this checkout) is run in a fresh Python process with
``PYTHONPATH=<src>``, no persistent XLA cache (``HRCJAX_CACHE=off``) and an empty output
folder, so compilation is included. Printed per source: wall seconds, CPU seconds of the child
(user + system), and the 1-minute load average before and after. Sources run one after the
other, never at the same time.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent


def _run(src: Path, runs: int | None, quick: bool) -> tuple[float, float, float, float, int]:
    out = Path(tempfile.mkdtemp(prefix="bench_ch4_"))
    cmd = [sys.executable, "-c", "import sys; from hrcjax.cli import main; "
           "sys.exit(main(sys.argv[1:]))", "reproduce", "ch4", "--out", str(out)]
    if runs is not None:
        cmd += ["--runs", str(runs)]
    if quick:
        cmd.append("--quick")
    env = {**os.environ, "PYTHONPATH": str(src), "HRCJAX_CACHE": "off"}
    load0 = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    rc = subprocess.run(cmd, env=env, cwd=src, stdout=subprocess.DEVNULL).returncode
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, load0, os.getloadavg()[0], rc


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=None, help="--runs of every figure")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--src", type=Path, nargs="*", default=[_ROOT],
                   help="source trees to time (each holds an hrcjax/ package)")
    p.add_argument("--label", nargs="*", default=None, help="a name per --src")
    a = p.parse_args()
    labels = a.label or [str(s) for s in a.src]
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs; reproduce ch4 --runs {a.runs}" + (" --quick" * a.quick))
    print("| source | wall (s) | wall (min) | CPU (s) | load before | load after | rc |")
    print("|---|---|---|---|---|---|---|")
    for src, label in zip(a.src, labels, strict=True):
        wall, cpu, l0, l1, rc = _run(src.resolve(), a.runs, a.quick)
        print(f"| {label} | {wall:.0f} | {wall / 60:.1f} | {cpu:.0f} | {l0:.2f} | {l1:.2f} "
              f"| {rc} |", flush=True)


if __name__ == "__main__":
    main()
