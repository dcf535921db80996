"""DTW distance-matrix benchmark: hrcjax vs dtaidistance and tslearn, side by side.

Same random float64 data for all three (random walks), series length 400 and 1200, no band
and a 10% Sakoe-Chiba band (radius r = round(0.1 L); dtaidistance window = r + 1, tslearn
sakoe_chiba_radius = r: the same cells). Every configuration first checks that the three
agree, then reports DP cells per second (``dtw_cells`` band cells per pair x pairs / best
wall time) and the cells each method visits:

* hrcjax: wavefront lanes it computes (padding lanes included, ``dtw_visited_cells``);
* dtaidistance: its C loop runs over the band cells of each row only;
* tslearn: its numba loop iterates all L x L cells and skips those outside the mask.

dtaidistance is run with ``parallel=True`` (OpenMP threads) and ``parallel=False``; the
speed-up is quoted against its best. tslearn runs on a subset of pairs (it is slow).

Run (in an environment with the ``bench`` extra, see docs/benchmarks.md)::

    python benchmarks/bench_dtw.py [--quick] [--lengths 400 1200] [--out FILE.json]

``--out`` writes the figures in the shape of ``benchmarks/bench_json.py`` (cost: seconds per
pair; one workload without a band, one with the 10% band).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time

import jax
import jax.numpy as jnp
import numpy as np
from bench_json import loadavg, machine, row, workload, write

from hrcjax.primitives.dtw import dtw_cells, dtw_distance_matrix, dtw_visited_cells


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "n/a"


def best_time(fn, repeats: int, long_s: float = 4.0) -> tuple[float, object]:
    """Best wall time of ``repeats`` calls (one call when it takes over ``long_s``, up to
    ``2 * repeats + 1`` calls when they take under 0.5 s: short timings are noisier)."""
    best, out, n = float("inf"), None, 0
    while n < repeats or (best < 0.5 and n < 2 * repeats + 1):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
        n += 1
        if best > long_s:
            break
    return best, out


def walks(rng: np.random.Generator, n: int, L: int) -> np.ndarray:
    w = rng.standard_normal((n, L)).cumsum(axis=1)
    return (w - w.mean(axis=1, keepdims=True)) / w.std(axis=1, keepdims=True)


def run_config(L, band, M, N, tsub, repeats, peers, rng) -> list[dict]:
    radius = None if band is None else int(round(band * L))
    x, y = walks(rng, M, L), walks(rng, N, L)
    cells = dtw_cells(L, L, radius)
    full = L * L
    rows = []

    def add(method, seconds, pairs, visited, note=""):
        rows.append(
            dict(
                L=L,
                band=band,
                radius=radius,
                method=method,
                pairs=pairs,
                seconds=seconds,
                cells_per_pair=cells,
                visited_per_pair=visited / pairs,
                mcells_per_s=cells * pairs / seconds / 1e6,
                note=note,
            )
        )

    # ---- hrcjax, float64 and float32
    ref = None
    for name, x64 in (("hrcjax f64", True), ("hrcjax f32", False)):
        with jax.enable_x64(x64):
            dt = jnp.float64 if x64 else jnp.float32
            xj, yj = jnp.asarray(x, dt), jnp.asarray(y, dt)
            t = time.perf_counter()
            dtw_distance_matrix(xj, yj, radius=radius).block_until_ready()
            compile_s = time.perf_counter() - t
            sec, D = best_time(
                lambda xj=xj, yj=yj: dtw_distance_matrix(xj, yj, radius=radius).block_until_ready(),
                repeats,
            )
            D = np.asarray(D, np.float64)
            vis = dtw_visited_cells(M, N, L, L, radius=radius, itemsize=8 if x64 else 4)
        if x64:
            ref = D
        else:
            np.testing.assert_allclose(D, ref, rtol=2e-4)
        add(name, sec, M * N, vis, f"first call {compile_s:.1f}s")

    # ---- dtaidistance
    if "dtaidistance" in peers:
        from dtaidistance import dtw as ddtw

        s = np.ascontiguousarray(np.vstack([x, y]), dtype=np.float64)
        window = None if radius is None else radius + 1
        for par in (True, False):

            def f(par=par):
                return ddtw.distance_matrix_fast(
                    s, window=window, block=((0, M), (M, M + N)), parallel=par, compact=False
                )

            sec, Dd = best_time(f, repeats)
            np.testing.assert_allclose(np.asarray(Dd)[:M, M:], ref, rtol=1e-9)
            add(
                f"dtaidistance parallel={par}",
                sec,
                M * N,
                cells * M * N,
                "OpenMP threads" if par else "1 thread",
            )

    # ---- tslearn (subset)
    if "tslearn" in peers:
        from tslearn.metrics import cdist_dtw

        ms, ns = min(tsub, M), min(tsub, N)
        kw = (
            {}
            if radius is None
            else dict(global_constraint="sakoe_chiba", sakoe_chiba_radius=radius)
        )
        cdist_dtw(x[:1, :8], y[:1, :8], **kw)  # numba compile
        for jobs in (None, -1):

            def g(jobs=jobs):
                return cdist_dtw(x[:ms], y[:ns], n_jobs=jobs, **kw)

            sec, Dt = best_time(g, 1)
            np.testing.assert_allclose(Dt, ref[:ms, :ns], rtol=1e-9)
            add(f"tslearn n_jobs={jobs}", sec, ms * ns, full * ms * ns, f"{ms}x{ns} subset")
    return rows


def fmt_table(rows: list[dict]) -> str:
    out = [
        "| L | band | method | pairs | time (s) | DP cells/pair | visited/pair | Mcells/s "
        "| vs best dtaidistance | note |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for L in sorted({r["L"] for r in rows}):
        for band in (None, 0.1):
            grp = [r for r in rows if r["L"] == L and r["band"] == band]
            if not grp:
                continue
            dtai = [r["mcells_per_s"] for r in grp if r["method"].startswith("dtaidistance")]
            best = max(dtai) if dtai else None
            for r in grp:
                rel = f"{r['mcells_per_s'] / best:.2f}x" if best else "-"
                bstr = "none" if band is None else f"{band:.0%} (r={r['radius']})"
                out.append(
                    f"| {L} | {bstr} | {r['method']} | {r['pairs']} | {r['seconds']:.3f} | "
                    f"{r['cells_per_pair']} | {r['visited_per_pair']:.0f} | "
                    f"{r['mcells_per_s']:.0f} | {rel} | {r['note']} |"
                )
    return "\n".join(out)


#: Method names of the JSON rows (the first is the baseline of the ratios).
METHODS = {"hrcjax f64": "hrcjax", "hrcjax f32": "hrcjax float32",
           "dtaidistance parallel=True": "dtaidistance (OpenMP)",
           "dtaidistance parallel=False": "dtaidistance (1 thread)",
           "tslearn n_jobs=None": "tslearn", "tslearn n_jobs=-1": "tslearn (n_jobs=-1)"}


def json_rows(rows: list[dict]) -> tuple[list[dict], list[dict]]:
    """(workloads, rows) in the shape of ``bench_json``: seconds per (test, train) pair."""
    about = ("test x train DTW distance matrices of z-normalised random walks, float64, "
             "`cost=\"squared\"`; hrcjax `dtw_distance_matrix`, dtaidistance "
             "`dtw.distance_matrix_fast`, tslearn `metrics.cdist_dtw` (on a subset of pairs); "
             "the three agree to rtol 1e-9 before any time is taken")
    wls = [workload("dtw", "DTW distance matrix, no band", ["L"], "ms per pair", 1e3,
                    about=about),
           workload("dtw_band", "DTW distance matrix, 10% Sakoe-Chiba band", ["L"],
                    "ms per pair", 1e3, about=about + "; radius r = round(0.1 L) (dtaidistance "
                    "`window=r + 1`, tslearn `sakoe_chiba_radius=r`)")]
    out = [row("dtw" if r["band"] is None else "dtw_band", {"L": r["L"]},
               METHODS.get(r["method"], r["method"]), r["seconds"] / r["pairs"],
               pairs=r["pairs"], radius=r["radius"], mcells_per_s=r["mcells_per_s"],
               visited_per_pair=r["visited_per_pair"], note=r["note"]) for r in rows]
    return wls, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small pair counts (seconds)")
    ap.add_argument("--lengths", type=int, nargs="+", default=[400, 1200])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--peers", nargs="*", default=["dtaidistance", "tslearn"])
    ap.add_argument("--tslearn-pairs", type=int, default=6, help="tslearn subset side")
    ap.add_argument("--out", default=None, help="write rows as JSON here")
    args = ap.parse_args()

    wall0, cpu0 = time.perf_counter(), time.process_time()
    common = machine(tuple(args.peers))
    info = dict(
        date_utc=time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
        loadavg_before=loadavg(),
        uptime_before=uptime(),
        cpus=os.cpu_count(),
        machine=platform.processor(),
        jax=jax.__version__,
        numpy=np.__version__,
    )
    if "dtaidistance" in args.peers:
        import dtaidistance
        from dtaidistance import dtw as ddtw

        info["dtaidistance"] = dtaidistance.__version__
        info["dtaidistance_c"] = bool(ddtw.try_import_c())
        try:
            from dtaidistance import dtw_cc_omp  # noqa: F401

            info["dtaidistance_openmp"] = True
        except ImportError:
            info["dtaidistance_openmp"] = False
    if "tslearn" in args.peers:
        import tslearn

        info["tslearn"] = tslearn.__version__
    print(json.dumps(info, indent=1), flush=True)

    rng = np.random.default_rng(0)
    rows = []
    for L in args.lengths:
        if args.quick:
            M, N = (16, 32) if L <= 600 else (8, 16)
        else:
            M, N = (64, 64) if L <= 600 else (32, 48)
        tsub = 3 if args.quick else args.tslearn_pairs
        for band in (None, 0.1):
            rows += run_config(L, band, M, N, tsub, args.repeats, args.peers, rng)
            print(fmt_table(rows[-6:]), flush=True)
    info["uptime_after"] = uptime()
    info["loadavg_after"] = loadavg()
    info["wall_s"] = round(time.perf_counter() - wall0, 1)
    info["cpu_s"] = round(time.process_time() - cpu0, 1)  # all threads of this process
    print("\n" + fmt_table(rows))
    print(f"\nuptime before: {info['uptime_before']}\nuptime after:  {info['uptime_after']}")
    print(f"/proc/loadavg before: {info['loadavg_before']}  after: {info['loadavg_after']}")
    print(f"wall {info['wall_s']} s, CPU {info['cpu_s']} s (this process, all threads)")
    for L in args.lengths:
        a = [r for r in rows if r["L"] == L and r["method"] == "hrcjax f64"]
        if len(a) == 2:
            print(
                f"L={L}: band visits {a[0]['visited_per_pair'] / a[1]['visited_per_pair']:.1f}x "
                "fewer hrcjax cells than no band"
            )
    if args.out:
        wls, out = json_rows(rows)
        extra = {k: info[k] for k in ("dtaidistance_c", "dtaidistance_openmp") if k in info}
        write(args.out, "benchmarks/bench_dtw.py", {**common, **extra, "wall_s": info["wall_s"]},
              wls, out)


if __name__ == "__main__":
    main()
