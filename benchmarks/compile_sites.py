"""Where a reproduction compiles: every XLA compilation of ``hrcjax reproduce NAME
--quick``, counted and timed by the first ``hrcjax`` source line on the compiling thread's
stack (for eager operations, the line that ran them; for jitted functions, the call).

Each ``/jax/core/compile/backend_compile_duration`` event of ``jax.monitoring`` is attributed
when it fires (listeners run on the compiling thread); compilations on background threads are
attributed to the line that submitted them only if that line is on their stack, else to the
thread's first ``hrcjax`` frame. The persistent compilation cache is off, so everything
compiles.

Usage::

    python benchmarks/compile_sites.py [all|appA|ch3|ch4|ch5] [--top 30] [--out DIR]
"""

from __future__ import annotations

import argparse
import collections
import os
import tempfile
import time
import traceback
from pathlib import Path

os.environ["HRCJAX_CACHE"] = "off"  # before hrcjax.cli reads it

import jax  # noqa: E402

_EVENT = "/jax/core/compile/backend_compile_duration"
_ROOT = str(Path(__file__).resolve().parents[1] / "hrcjax") + os.sep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("name", nargs="?", default="all", help="what to reproduce (--quick)")
    ap.add_argument("--top", type=int, default=30, help="sites to list")
    ap.add_argument("--out", help="output folder of the reproduction (default: a temporary one)")
    args = ap.parse_args()

    sites: dict[str, list] = collections.defaultdict(lambda: [0, 0.0, collections.Counter()])

    def listener(event: str, duration: float, **kw: object) -> None:
        if event != _EVENT:
            return
        site = "(no hrcjax frame)"
        for frame in reversed(traceback.extract_stack()[:-1]):
            if frame.filename.startswith(_ROOT):
                site = f"hrcjax/{frame.filename[len(_ROOT):]}:{frame.lineno} ({frame.name})"
                break
        entry = sites[site]
        entry[0] += 1
        entry[1] += duration
        entry[2][str(kw.get("fun_name"))] += 1

    jax.monitoring.register_event_duration_secs_listener(listener)
    from hrcjax.cli import main as cli_main

    out = args.out or tempfile.mkdtemp(prefix="hrcjax_sites_")
    t0 = time.perf_counter()
    rc = cli_main(["reproduce", args.name, "--quick", "--out", out])
    wall = time.perf_counter() - t0
    total_n = sum(e[0] for e in sites.values())
    total_s = sum(e[1] for e in sites.values())
    print(f"# reproduce {args.name} --quick: rc {rc}, {wall:.1f} s wall, {total_n} XLA "
          f"compilations, {total_s:.1f} s of compilation (summed over threads)")
    print("| compilations | seconds | site | programs |")
    print("|---:|---:|---|---|")
    for site, (n, sec, names) in sorted(sites.items(), key=lambda kv: -kv[1][1])[:args.top]:
        progs = ", ".join(f"{k} x{v}" for k, v in names.most_common(4))
        print(f"| {n} | {sec:.2f} | {site} | {progs} |")


if __name__ == "__main__":
    main()
