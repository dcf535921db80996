"""Wall and CPU time of ``hrcjax reproduce ch4`` (``--runs 100`` under 15 minutes on
2 cores), optionally of an older source tree in the same run, for a before/after table.

    python benchmarks/bench_reproduce_ch4.py [--runs 100 [N ...]] [--quick]
                                             [--src DIR ...] [--label NAME ...] [--out FILE]

Each ``--src`` (default: this checkout) is run in a fresh Python process with
``PYTHONPATH=<src>``, no persistent XLA cache (``HRCJAX_CACHE=off``) and an empty output
folder, so compilation is included. Printed per source: wall seconds, CPU seconds of the child
(user + system), and the 1-minute load average before and after. Sources run one after the
other, never at the same time; several ``--runs`` values run one after another, each with
every source. ``--out FILE.json`` writes the figures in the shape of
``benchmarks/bench_json.py`` (cost: wall seconds of the whole reproduction against the runs;
the first source is the baseline ``hrcjax``).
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

from bench_json import machine, row, workload, write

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
    p.add_argument("--runs", type=int, nargs="+", default=[None],
                   help="--runs of every figure (several: one reproduction each)")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--src", type=Path, nargs="*", default=[_ROOT],
                   help="source trees to time (each holds an hrcjax/ package)")
    p.add_argument("--label", nargs="*", default=None, help="a name per --src")
    p.add_argument("--out", default=None, help="write the figures as JSON here")
    a = p.parse_args()
    info = machine()
    labels = a.label or [str(s) for s in a.src]
    names = ["hrcjax", *labels[1:]] if a.label is None else labels
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs; reproduce ch4 --runs {' '.join(map(str, a.runs))}"
          + (" --quick" * a.quick))
    print("| source | wall (s) | wall (min) | CPU (s) | load before | load after | rc |")
    print("|---|---|---|---|---|---|---|")
    rows = []
    for runs in a.runs:
        for src, label, name in zip(a.src, labels, names, strict=True):
            wall, cpu, l0, l1, rc = _run(src.resolve(), runs, a.quick)
            print(f"| {label} | {wall:.0f} | {wall / 60:.1f} | {cpu:.0f} | {l0:.2f} | {l1:.2f} "
                  f"| {rc} |", flush=True)
            rows.append(row("reproduce_ch4", {"runs": runs}, name, wall if rc == 0 else None,
                            cpu_s=cpu, rc=rc))
    if a.out:
        wl = workload("reproduce_ch4", "`hrcjax reproduce ch4`" + (" --quick" * a.quick),
                      ["runs"], "s wall", baseline=names[0], columns={"CPU s": "cpu_s"},
                      about="a fresh process, no persistent XLA cache (`HRCJAX_CACHE=off`), "
                      "compilation included")
        write(a.out, "benchmarks/bench_reproduce_ch4.py", info, [wl], rows)


if __name__ == "__main__":
    main()
