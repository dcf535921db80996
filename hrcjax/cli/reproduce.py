"""``hrcjax reproduce NAME|all``: the thesis reproductions (:mod:`hrcjax.experiments.runner`),
in this process or, for ``all``, in worker processes that each take the next chapter.

Serves every chapter's reproduction (Chs 3-5, App A); the results are those of
:func:`hrcjax.experiments.runner.run_resolved`. JAX and the engine are imported inside the
functions, so that ``hrcjax --help`` starts fast; this module's imports from
:mod:`hrcjax.experiments` are ``runner`` only.
"""

from __future__ import annotations

import argparse
import functools
import multiprocessing as mp
import os
import queue
import signal
import sys
import time
from pathlib import Path
from typing import Any

from hrcjax.cli import common
from hrcjax.cli.common import USER_ERRORS, report_error, resumable
from hrcjax.cli.report import write_output_report

__all__ = ["cmd_reproduce", "jobs_arg", "reproduce_in_processes", "reproduce_worker",
           "worker_count"]


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``hrcjax reproduce``: every experiment's options are validated
    (``runner.OptionError``) before the first one runs; at the end, ``REPORT.md`` in the
    output folder sets the thesis's values beside the result files'
    (:func:`hrcjax.cli.report.write_output_report`)."""
    from hrcjax.sharding import use_cpu_cores  # here: keeps --help fast

    use_cpu_cores()  # before any JAX computation: Ch 4 shards its runs over the CPU cores
    from hrcjax.experiments import runner  # after use_cpu_cores

    cli = {opt: getattr(args, opt) for opt in runner.CLI_OPTIONS}
    plan = runner.plan(args.name, quick=args.quick, cli=cli)
    for note in plan.notes:
        print(f"== note: {note}", flush=True)
    jobs = worker_count(args.jobs, len(plan.configs))
    if jobs > 1:
        rc = reproduce_in_processes(plan, args, jobs)
        if rc == 0:
            write_output_report(args.out)
        return rc
    common.enable_compilation_cache()  # looked up here: tests replace it
    warmed = []
    try:
        for later in list(plan.configs)[1:]:
            # e.g. Chapter 5's learners compile in the background while the chapters before run
            module = runner.EXPERIMENTS[later].load()
            if hasattr(module, "warm_up"):
                module.warm_up(plan.configs[later])
                warmed.append(module)
        for name, cfg in plan.configs.items():
            out = Path(args.out) / name
            _say_started(name, out, args.quick)
            start = time.perf_counter()
            rc = resumable(lambda name=name, cfg=cfg, out=out: runner.run_resolved(
                name, cfg, out, seed=args.seed, wait=args.wait))
            if rc:
                return rc
            _say_done(name, time.perf_counter() - start)
    finally:
        for module in warmed:
            module.stop_warm_up()
    write_output_report(args.out)
    return 0


def _say_started(name: str, out: Path, quick: bool, pid: int | None = None) -> None:
    """The ``== reproduce NAME -> OUT`` line (with the worker's process id, if any)."""
    print(f"== reproduce {name} -> {out}" + (" (quick)" if quick else "")
          + (f" [process {pid}]" if pid is not None else ""), flush=True)


def _say_done(name: str, seconds: float) -> None:
    print(f"== {name} done in {seconds:.1f} s", flush=True)


def worker_count(requested: int | None, chapters: int) -> int:
    """Processes for ``reproduce``: ``--jobs``, else one per CPU core this process may use (at
    most 4), never more than there are chapters."""
    if requested is None:
        try:
            cores = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            cores = os.cpu_count() or 1
        requested = min(cores, 4)
    return max(1, min(int(requested), chapters))


def jobs_arg(text: str) -> int:
    """``--jobs``: a positive integer (argparse names the option in its error)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value
def reproduce_in_processes(plan: Any, args: argparse.Namespace, jobs: int,
                           work: Any = None) -> int:
    """The chapters of ``plan`` (``reproduce all``) in ``jobs`` worker processes, each taking
    the next chapter when it is free, the heaviest first
    (:attr:`hrcjax.experiments.runner.Experiment.weight`). A worker runs a chapter as
    ``hrcjax reproduce NAME`` with the same options does, so the results are those of a run on
    its own. Most of a quick run is tracing and compiling, and tracing holds Python's global
    lock: separate processes keep the cores busy where threads of one process cannot. Their
    log lines interleave (each is prefixed with its chapter).

    A stop request stops the running chapters after their current unit and starts no more:
    Ctrl-C reaches every process of the terminal's group, a SIGTERM sent to this process is
    passed on to the workers. Returns 0, or the first failing chapter's exit status (130 when
    stopped); after a failure the running chapters finish and no new one starts. ``work``:
    what runs a chapter, ``(name, config, out, seed=...)``, a module-level function (default
    :func:`hrcjax.experiments.runner.run_resolved`)."""
    from hrcjax.experiments import runner  # here: keeps --help fast

    ctx = mp.get_context("spawn")  # a forked child would inherit JAX's threads
    todo = sorted(plan.configs, key=lambda n: -runner.EXPERIMENTS[n].weight)
    tasks, results, stop = ctx.Queue(), ctx.Queue(), ctx.Event()
    for name in todo:
        tasks.put((name, plan.configs[name], str(Path(args.out) / name)))
    workers = [ctx.Process(target=reproduce_worker, name=f"hrcjax-reproduce-{i}",
                           args=(tasks, results, stop, int(args.seed), work,
                                 bool(getattr(args, "wait", False))))
               for i in range(jobs)]
    for _ in workers:
        tasks.put(None)  # one end marker per worker
    running: dict[str, int] = {}  # chapter -> pid of its worker
    ended: set[str] = set()
    rc = 0

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()
        if signum == signal.SIGTERM:
            for w in workers:
                if w.pid is not None and w.exitcode is None:
                    os.kill(w.pid, signal.SIGTERM)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        for w in workers:
            w.start()
        while True:
            try:
                msg = results.get(timeout=0.2)
            except queue.Empty:
                if any(w.is_alive() for w in workers):
                    continue
                try:  # what the last worker sent just before it ended
                    msg = results.get(timeout=0.5)
                except queue.Empty:
                    break
            if msg[0] == "start":
                _, name, pid = msg
                running[name] = pid
                _say_started(name, Path(args.out) / name, args.quick, pid)
                continue
            _, name, code, seconds = msg
            running.pop(name)
            ended.add(name)
            if code == 0:
                _say_done(name, seconds)
            else:
                print(f"hrcjax: reproduce {name} ended with exit status {code}",
                      file=sys.stderr)
                rc = rc or code
                stop.set()
        for w in workers:
            w.join()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    for name, pid in running.items():  # its worker ended without reporting (killed)
        code = next((w.exitcode for w in workers if w.pid == pid), None) or 1
        code = 130 if code in (-signal.SIGINT, -signal.SIGTERM) else code
        print(f"hrcjax: reproduce {name}: its process ended with exit status {code}",
              file=sys.stderr)
        rc = rc or code
    not_started = [n for n in todo if n not in ended and n not in running]
    if not_started and not rc:
        rc = 130  # stopped before they started
    if not_started:
        print(f"hrcjax: not started: {', '.join(not_started)}", file=sys.stderr)
    return rc


def reproduce_worker(tasks: Any, results: Any, stop: Any, seed: int, work: Any = None,
                     wait: bool = False) -> None:
    """A worker process of :func:`reproduce_in_processes`: runs chapters ``(name, config,
    out)`` from ``tasks`` until an end marker (None) or ``stop``, reporting ``("start", name,
    pid)`` and ``("end", name, exit status, seconds)`` on ``results``; the exit status is the
    one ``hrcjax reproduce NAME`` would return. ``wait``: the default ``work`` waits for
    another writer of a chapter's folder instead of refusing."""
    from hrcjax.sharding import use_cpu_cores  # here: keeps --help fast

    use_cpu_cores()
    from hrcjax.experiments import runner  # after use_cpu_cores

    common.enable_compilation_cache()  # looked up here: tests replace it
    work = functools.partial(runner.run_resolved, wait=wait) if work is None else work
    try:
        while not stop.is_set():
            item = tasks.get()
            if item is None or stop.is_set():
                break
            name, cfg, out = item
            results.put(("start", name, os.getpid()))
            start = time.perf_counter()
            try:
                rc = resumable(functools.partial(work, name, cfg, out, seed=seed))
            except KeyboardInterrupt:
                print(f"hrcjax: reproduce {name}: interrupted", file=sys.stderr)
                rc = 130
            except USER_ERRORS as e:
                rc = report_error(e, f"reproduce {name}: ")
            sys.stdout.flush()
            results.put(("end", name, rc, time.perf_counter() - start))
            if rc:
                break
    except KeyboardInterrupt:  # while waiting for the next chapter
        pass


