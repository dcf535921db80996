"""The ``hrcjax`` command line.

    hrcjax tasks                         list the built-in tasks
    hrcjax tasks show NAME [--preferences P] [--seed S]
                                         the tree, its size, one sampled trajectory with labels
    hrcjax tasks export NAME FILE        write a task as JSON or YAML (by FILE's ending)
    hrcjax preferences                   list the built-in preference sets
    hrcjax preferences show NAME         print one as its file layout (JSON)
    hrcjax preferences export NAME FILE  write one as JSON or YAML
    hrcjax reproduce NAME|all [--quick] [--out DIR] [--seed S] [--runs N] [--seeds N] [--jobs N]
                                         run a thesis reproduction, writing results and plots
                                         (which options apply to which: reproduce --help;
                                         'all' runs the chapters in parallel processes)

Your own task and recordings (thesis Ch 4; file formats in ``docs/file_formats.md``):

    hrcjax simulate --task TASK --preferences PREFS --observation signature|objects -n N --out DIR
                                         simulated recordings (DIR/obs.npz or .csv), labels
                                         (DIR/labels.csv) and leaves (DIR/leaves.csv)
    hrcjax fit --task TASK --obs FILE [--labels FILE --preferences PREFS] [--states K|auto]
               [--restarts R] [--method em|sgd] --out MODEL
                                         fit the task HMM (+ Eq 4.1 preferences), save a model
    hrcjax predict --model MODEL --obs FILE [--dt N] [--format csv|json] [--out FILE]
                                         per recording and step: behaviours and probabilities
    hrcjax score --model MODEL --obs FILE --labels FILE [--leaves FILE --task T --preferences P]
                                         error counts (strict; tolerant / lenient with the
                                         leaves) and log-likelihood

NAME, TASK and PREFS arguments also accept a ``.json``/``.yaml`` file path. Every input is read
and checked before anything is written; output files are written atomically, so a failed
command leaves no output behind.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["main"]


def _cmd_tasks_list(_: argparse.Namespace) -> int:
    from hrcjax.tasks import DEFAULT_PREFERENCES, TASK_NAMES, get_task
    from hrcjax.tasks.htm import count_trajectories

    print(f"{'name':<24}{'leaves':>7}{'trajectories':>14}  default preferences")
    for name in TASK_NAMES:
        t = get_task(name)
        print(f"{name:<24}{t.num_leaves:>7}{count_trajectories(t):>14}  "
              f"{DEFAULT_PREFERENCES[name]}")
    return 0


def _cmd_tasks_show(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    from hrcjax.tasks import DEFAULT_PREFERENCES, get_preferences, get_task
    from hrcjax.tasks.htm import count_trajectories, sample_trajectories
    from hrcjax.tasks.preference_sets import (
        JointPreferenceSet,
        compile_preferences,
        label_matrix,
        labels_to_names,
    )

    task = get_task(args.name)
    pref_name = args.preferences or DEFAULT_PREFERENCES.get(task.name)
    print(task.pretty())
    print()
    print(f"leaves:       {task.num_leaves}")
    print(f"trajectories: {count_trajectories(task)}")
    leaves, mask = sample_trajectories(jax.random.key(args.seed), task, 1)
    traj = [int(i) for i, m in zip(np.asarray(leaves[0]), np.asarray(mask[0]), strict=True) if m]
    if pref_name is None:
        print(f"\nsampled trajectory (seed {args.seed}):")
        for step, leaf in enumerate(traj, 1):
            print(f"  {step:>2}. {task.leaf_names[leaf]}")
        return 0
    prefs = get_preferences(pref_name)
    print(f"\nsampled trajectory (seed {args.seed}) with preferences {prefs.name!r}:")
    width = max(len(task.leaf_names[i]) for i in traj)
    if isinstance(prefs, JointPreferenceSet):
        for step, leaf in enumerate(traj, 1):
            name = task.leaf_names[leaf]
            pairs = prefs.pairs.get(name, ((prefs.no_action_robot, prefs.no_action_human),))
            text = ", ".join(f"(robot: {r}, human: {h})" for r, h in pairs)
            print(f"  {step:>2}. {name:<{width}}  [{text}]")
        return 0
    labels = np.asarray(label_matrix(compile_preferences(prefs, task), leaves, mask))[0]
    for step, leaf in enumerate(traj, 1):
        names = labels_to_names(prefs, labels[step])
        print(f"  {step:>2}. {task.leaf_names[leaf]:<{width}}  [{', '.join(names)}]")
    return 0


def _cmd_tasks_export(args: argparse.Namespace) -> int:
    from hrcjax.tasks import get_task
    from hrcjax.tasks.htm import save_task

    save_task(get_task(args.name), args.file)
    print(f"wrote {args.file}")
    return 0


def _cmd_prefs_list(_: argparse.Namespace) -> int:
    from hrcjax.tasks import PREFERENCE_NAMES, get_preferences
    from hrcjax.tasks.preference_sets import JointPreferenceSet

    for name in PREFERENCE_NAMES:
        p = get_preferences(name)
        if isinstance(p, JointPreferenceSet):
            what = f"(robot, human) pairs; {len(p.robot_actions)} robot / "
            what += f"{len(p.human_actions)} human actions"
        else:
            what = f"{p.num_behaviours} behaviours, {len(p.rules)} position rule(s)"
        print(f"{name:<8} {what}")
    return 0


def _cmd_prefs_show(args: argparse.Namespace) -> int:
    from hrcjax.tasks import get_preferences
    from hrcjax.tasks.preference_sets import preferences_to_dict

    print(json.dumps(preferences_to_dict(get_preferences(args.name)), indent=2))
    return 0


def _cmd_prefs_export(args: argparse.Namespace) -> int:
    from hrcjax.tasks import get_preferences
    from hrcjax.tasks.preference_sets import save_preferences

    save_preferences(get_preferences(args.name), args.file)
    print(f"wrote {args.file}")
    return 0


def _enable_compilation_cache() -> None:
    """Persist compiled sweeps across runs (``$HRCJAX_CACHE``, default ~/.cache/hrcjax/xla);
    a repeated reproduction then skips most of its compile time. ``HRCJAX_CACHE=off`` disables."""
    import jax

    where = os.environ.get("HRCJAX_CACHE", str(Path.home() / ".cache" / "hrcjax" / "xla"))
    if where.lower() in ("off", "0", "none", ""):
        return
    jax.config.update("jax_compilation_cache_dir", where)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from hrcjax.sharding import use_cpu_cores

    use_cpu_cores()  # before any JAX computation: Ch 4 shards its runs over the CPU cores
    from hrcjax.experiments import runner

    # Every experiment's options are validated (runner.OptionError) before the first one runs.
    cli = {opt: getattr(args, opt) for opt in runner.CLI_OPTIONS}
    plan = runner.plan(args.name, quick=args.quick, cli=cli)
    for note in plan.notes:
        print(f"== note: {note}", flush=True)
    jobs = _jobs(args.jobs, len(plan.configs))
    if jobs > 1:
        return _reproduce_in_processes(plan, args, jobs)
    _enable_compilation_cache()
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
            rc = _resumable(lambda name=name, cfg=cfg, out=out: runner.run_resolved(
                name, cfg, out, seed=args.seed))
            if rc:
                return rc
            _say_done(name, time.perf_counter() - start)
    finally:
        for module in warmed:
            module.stop_warm_up()
    return 0


def _say_started(name: str, out: Path, quick: bool, pid: int | None = None) -> None:
    """The ``== reproduce NAME -> OUT`` line (with the worker's process id, if any)."""
    print(f"== reproduce {name} -> {out}" + (" (quick)" if quick else "")
          + (f" [process {pid}]" if pid is not None else ""), flush=True)


def _say_done(name: str, seconds: float) -> None:
    print(f"== {name} done in {seconds:.1f} s", flush=True)


_USER_ERRORS = (KeyError, ValueError, OSError)
"""What the command reports as a user error (exit status 2) instead of a traceback."""


def _report_error(e: Exception, where: str = "") -> int:
    """Prints ``hrcjax: error: WHERE MESSAGE`` for a user error (a KeyError's message without
    its quotes) and returns the exit status, 2."""
    msg = e.args[0] if isinstance(e, KeyError) and e.args else e
    print(f"hrcjax: error: {where}{msg}", file=sys.stderr)
    return 2


def _jobs(requested: int | None, chapters: int) -> int:
    """Processes for ``reproduce``: ``--jobs``, else one per CPU core this process may use (at
    most 4), never more than there are chapters."""
    if requested is None:
        try:
            cores = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            cores = os.cpu_count() or 1
        requested = min(cores, 4)
    return max(1, min(int(requested), chapters))


def _jobs_arg(text: str) -> int:
    """``--jobs``: a positive integer (argparse names the option in its error)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _reproduce_in_processes(plan: Any, args: argparse.Namespace, jobs: int,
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
    import multiprocessing as mp
    import queue
    import signal

    from hrcjax.experiments import runner

    ctx = mp.get_context("spawn")  # a forked child would inherit JAX's threads
    todo = sorted(plan.configs, key=lambda n: -runner.EXPERIMENTS[n].weight)
    tasks, results, stop = ctx.Queue(), ctx.Queue(), ctx.Event()
    for name in todo:
        tasks.put((name, plan.configs[name], str(Path(args.out) / name)))
    workers = [ctx.Process(target=_reproduce_worker, name=f"hrcjax-reproduce-{i}",
                           args=(tasks, results, stop, int(args.seed), work))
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


def _reproduce_worker(tasks: Any, results: Any, stop: Any, seed: int, work: Any = None) -> None:
    """A worker process of :func:`_reproduce_in_processes`: runs chapters ``(name, config,
    out)`` from ``tasks`` until an end marker (None) or ``stop``, reporting ``("start", name,
    pid)`` and ``("end", name, exit status, seconds)`` on ``results``; the exit status is the
    one ``hrcjax reproduce NAME`` would return."""
    from hrcjax.sharding import use_cpu_cores

    use_cpu_cores()
    from hrcjax.experiments import runner

    _enable_compilation_cache()
    work = runner.run_resolved if work is None else work
    try:
        while not stop.is_set():
            item = tasks.get()
            if item is None or stop.is_set():
                break
            name, cfg, out = item
            results.put(("start", name, os.getpid()))
            start = time.perf_counter()
            try:
                rc = _resumable(functools.partial(work, name, cfg, out, seed=seed))
            except KeyboardInterrupt:
                print(f"hrcjax: reproduce {name}: interrupted", file=sys.stderr)
                rc = 130
            except _USER_ERRORS as e:
                rc = _report_error(e, f"reproduce {name}: ")
            sys.stdout.flush()
            results.put(("end", name, rc, time.perf_counter() - start))
            if rc:
                break
    except KeyboardInterrupt:  # while waiting for the next chapter
        pass


def _resumable(work: Any) -> int:
    """Runs ``work()`` (a resumable sweep); 130 after a stop request (Ctrl-C / SIGTERM, the
    units done are kept), 2 for a unit cache of another configuration, else 0."""
    from hrcjax.experiments.units import Interrupted, StaleUnitsError

    try:
        work()
    except Interrupted as e:
        print(f"hrcjax: {e}", file=sys.stderr)
        return 130
    except StaleUnitsError as e:
        print(f"hrcjax: error: {e}", file=sys.stderr)
        return 2
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    if args.example:
        from hrcjax.experiments.sweep_config import example

        print(example(args.example), end="")
        return 0
    if args.config is None:
        raise ValueError("sweep: give a CONFIG file (or --example supportive|learning)")
    if args.runs_per_device is not None and args.runs_per_device < 1:
        raise ValueError(f"sweep: --runs-per-device must be >= 1, got {args.runs_per_device}")
    from hrcjax import distributed
    from hrcjax.sharding import use_cpu_cores

    # Before any other JAX work: the CPU devices, then jax.distributed for many processes.
    use_cpu_cores()
    multi = distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    from hrcjax.experiments.sweep import run_sweep
    from hrcjax.experiments.sweep_config import SHIPPED, load_sweep, shipped

    path = args.config
    if not Path(path).exists() and Path(path).stem in SHIPPED and not Path(path).parent.name:
        path = shipped(path)  # a config shipped with hrcjax, e.g. ch4_sec41
    sweep = load_sweep(path)  # validated before any work
    out = Path(args.out) if args.out else Path("sweeps") / sweep.name
    _enable_compilation_cache()
    devices = None
    if multi:
        import jax

        devices = jax.devices()
    return _resumable(lambda: run_sweep(sweep, out, fresh=args.fresh, quiet=args.quiet,
                                        devices=devices, runs_per_device=args.runs_per_device))


# --------------------------------------------------------------------------------------------
# Your own task: simulate, fit, predict, score


def _label_preferences(name: str, task: Any, what: str = "--preferences") -> Any:
    """A label preference set (not a Ch 5 joint one) that fits ``task``'s leaves."""
    from hrcjax.tasks import get_preferences
    from hrcjax.tasks.preference_sets import PreferenceSet, compile_preferences

    prefs = get_preferences(name)
    if not isinstance(prefs, PreferenceSet):
        raise ValueError(f"{what}: {prefs.name!r} is a (robot, human) pair set of Ch 5; "
                         "supportive-behaviour labels need a preference set of kind 'labels'")
    compile_preferences(prefs, task)  # raises when it names leaves the task lacks
    return prefs


def _default_prefs(args: argparse.Namespace, task: Any) -> str | None:
    from hrcjax.tasks import DEFAULT_PREFERENCES

    return args.preferences or DEFAULT_PREFERENCES.get(task.name)


def _check_out_file(path: str, what: str) -> Path:
    out = Path(path)
    if out.is_dir():
        raise ValueError(f"{what}: {out} is a folder, expected a file name")
    if not out.parent.is_dir():
        raise ValueError(f"{what}: folder {out.parent} does not exist")
    return out


def _with_start_row(obs: Any, mask: Any) -> tuple[Any, Any]:
    import numpy as np

    n, _, d = obs.shape
    return (np.concatenate([np.zeros((n, 1, d), obs.dtype), obs], axis=1),
            np.concatenate([np.ones((n, 1), bool), mask], axis=1))


def _cmd_simulate(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    from hrcjax.io.recordings import write_labels, write_leaves, write_recordings
    from hrcjax.tasks import get_task
    from hrcjax.tasks.datasets import make_dataset
    from hrcjax.tasks.observations import object_feature_names, object_model

    task = get_task(args.task)
    pref_name = _default_prefs(args, task)
    if pref_name is None:
        raise ValueError(f"--preferences is needed: task {task.name!r} has no default set")
    prefs = _label_preferences(pref_name, task)
    if args.n < 1:
        raise ValueError(f"-n must be >= 1, got {args.n}")
    labelled = args.n if args.labelled is None else args.labelled
    if not 0 <= labelled <= args.n:
        raise ValueError(f"--labelled must lie in 0..{args.n}, got {labelled}")
    if args.features < 1:
        raise ValueError(f"--features must be >= 1, got {args.features}")
    if args.observation == "objects":
        names = object_feature_names(object_model(task))
    else:
        names = [f"feature_{j + 1}" for j in range(args.features)]
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} exists and is not a folder")
    ds = make_dataset(jax.random.key(args.seed), task, args.observation, args.n, prefs,
                      signature_key=jax.random.key(args.signature_seed),
                      num_features=args.features)
    # The files hold the recorded steps 1..T: the dataset's row 0 ("before the task") is not
    # recorded by any sensor (the model adds it back, SupportModel.start_row).
    obs = np.asarray(ds.obs)[:, 1:]
    labels = np.asarray(ds.labels)[:, 1:]
    mask = np.asarray(ds.mask)[:, 1:]
    leaves = np.asarray(ds.leaves)
    ids = [str(i) for i in range(args.n)]
    files = {"obs": out / f"obs.{args.format}", "labels": out / "labels.csv",
             "leaves": out / "leaves.csv"}
    existed = {k: f.exists() for k, f in files.items()}
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        write_recordings(files["obs"], obs, mask, feature_names=names, ids=ids)
        if labelled:
            write_labels(files["labels"], labels, mask, prefs.behaviours, ids=ids,
                         labelled=np.arange(args.n) < labelled)
        write_leaves(files["leaves"], leaves, mask, task.leaf_names, ids=ids)
    except BaseException:
        for k, f in files.items():
            if not existed[k]:
                f.unlink(missing_ok=True)
        if made and not any(out.iterdir()):
            out.rmdir()
        raise
    print(f"wrote {files['obs']} ({args.n} recordings, up to {obs.shape[1]} steps, "
          f"{obs.shape[2]} features)")
    if labelled:
        print(f"wrote {files['labels']} ({labelled} labelled recordings, preference set "
              f"{prefs.name!r}, {prefs.num_behaviours} behaviours)")
    print(f"wrote {files['leaves']} (the leaf of every step, task {task.name!r})")
    return 0


def _cmd_fit(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    from hrcjax.io.recordings import default_feature_names, read_labels, read_recordings
    from hrcjax.support.model import fit_model
    from hrcjax.support.model_file import save_model
    from hrcjax.tasks import get_task

    task = get_task(args.task)
    out = _check_out_file(args.out, "--out")
    rec = read_recordings(args.obs)
    labels = prefs = None
    if args.labels is not None:
        pref_name = _default_prefs(args, task)
        if pref_name is None:
            raise ValueError("--labels needs --preferences (the behaviour names)")
        prefs = _label_preferences(pref_name, task)
        labels = read_labels(args.labels, rec, prefs.behaviours)
    elif args.preferences is not None:
        prefs = _label_preferences(args.preferences, task)
    features = rec.feature_names or default_feature_names(rec.num_features)
    key = jax.random.key(args.seed)
    k_select, k_fit = jax.random.split(key)
    if args.states == "auto":
        from hrcjax.hmm.selection import DEFAULT_CANDIDATES, select_states

        cands = DEFAULT_CANDIDATES if args.candidates is None else _int_list(args.candidates,
                                                                             "--candidates")
        obs2, mask2 = _with_start_row(rec.obs, rec.mask)
        sel = select_states(k_select, obs2, mask2, cands, num_folds=args.folds,
                            num_iters=args.iters, tol=args.tol, num_restarts=args.restarts)
        num_states = int(sel.choice)
        print("held-out log-likelihood per step: " + ", ".join(
            f"K={int(k)}: {float(v):.4f}" for k, v in zip(sel.candidates,
                                                           sel.heldout_ll_per_step, strict=True)))
        print(f"chose K = {num_states} (BIC would choose {int(sel.choice_bic)})")
    else:
        num_states = _positive_int(args.states, "--states")
    model = fit_model(
        k_fit, rec.obs, rec.mask, num_states,
        labels=None if labels is None else labels.labels,
        labelled=None if labels is None else labels.labelled,
        feature_names=features,
        behaviour_names=None if prefs is None else prefs.behaviours,
        task_name=task.name, method=args.method, num_restarts=args.restarts,
        num_iters=args.iters, tol=None if args.method == "sgd" else args.tol, rule=args.rule,
        threshold=args.threshold, dt=args.dt,
    )
    save_model(out, model)
    trace = [float(v) for v in np.asarray(model.log_likelihood_trace) if v == v]  # host copy
    what = (f"{int(labels.labelled.sum())} labelled recordings" if labels is not None
            else "no labels")
    print(f"fitted K = {model.num_states} states on {rec.num_recordings} recordings "
          f"({what}); final log-likelihood {trace[-1] if trace else float('nan'):.4f}")
    print(f"wrote {out}")
    return 0


def _positive_int(text: str, what: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise ValueError(f"{what} must be a positive integer or 'auto', got {text!r}") from None
    if v < 1:
        raise ValueError(f"{what} must be >= 1, got {v}")
    return v


def _int_list(text: str, what: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"{what} must be comma-separated integers, got {text!r}") from None
    return vals


def _model_and_recordings(args: argparse.Namespace) -> tuple[Any, Any]:
    from hrcjax.io.recordings import read_recordings
    from hrcjax.support.model_file import load_model

    model = load_model(args.model)
    rec = read_recordings(args.obs, feature_names=model.feature_names)
    return model, rec


def _dt(args: argparse.Namespace, model: Any) -> int:
    dt = model.dt if args.dt is None else args.dt
    if dt < 0:
        raise ValueError(f"--dt must be >= 0, got {dt}")
    return dt


def _cmd_predict(args: argparse.Namespace) -> int:
    import csv
    import io

    import numpy as np

    from hrcjax.io.atomic import atomic_write
    from hrcjax.support import online
    from hrcjax.support.model import model_predictions, predicted_steps

    out = None if args.out is None else _check_out_file(args.out, "--out")
    model, rec = _model_and_recordings(args)
    if not model.labelled:
        raise ValueError(f"{args.model}: the model has no labelled recordings, so it predicts "
                         "no behaviours (fit it with --labels)")
    dt = _dt(args, model)
    probs = np.asarray(model_predictions(model, rec.obs, rec.mask, dt))
    chosen = np.asarray(online.decide(model, probs))
    rows = np.asarray(predicted_steps(rec.mask, dt))
    names = model.behaviour_names
    nn, tt = np.nonzero(rows)
    if args.format == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["recording", "step", "predicted", *names])
        for i, t in zip(nn.tolist(), tt.tolist(), strict=True):
            picked = "; ".join(b for b, c in zip(names, chosen[i, t], strict=True) if c)
            w.writerow([rec.ids[i], t + 1, picked, *(f"{p:.6f}" for p in probs[i, t])])
        text = buf.getvalue()
    else:
        per: dict[int, list[dict[str, Any]]] = {}
        for i, t in zip(nn.tolist(), tt.tolist(), strict=True):
            per.setdefault(i, []).append({
                "step": t + 1,
                "predicted": [b for b, c in zip(names, chosen[i, t], strict=True) if c],
                "probabilities": {b: round(float(p), 6) for b, p in zip(names, probs[i, t],
                                                                       strict=True)},
            })
        doc = {"model": str(args.model), "obs": str(args.obs), "dt": dt, "rule": model.rule,
               "threshold": model.threshold, "behaviours": list(names),
               "recordings": [{"recording": rec.ids[i], "steps": per.get(i, [])}
                              for i in range(rec.num_recordings)]}
        text = json.dumps(doc, indent=1) + "\n"
    if out is None:
        sys.stdout.write(text)
    else:
        atomic_write(out, text)
        print(f"wrote {out}")
    return 0


def _cmd_score(args: argparse.Namespace) -> int:
    import jax.numpy as jnp
    import numpy as np

    from hrcjax import hmm
    from hrcjax.io.recordings import read_labels, read_leaves
    from hrcjax.support import decisions, online
    from hrcjax.support.model import model_predictions, predicted_steps
    from hrcjax.tasks import get_task
    from hrcjax.tasks.preference_sets import candidate_labels, compile_preferences

    model, rec = _model_and_recordings(args)
    if not model.labelled:
        raise ValueError(f"{args.model}: the model has no labelled recordings, so there is "
                         "nothing to score (fit it with --labels)")
    labels = read_labels(args.labels, rec, model.behaviour_names)
    allowed = cands = None
    if args.leaves is not None:
        try:
            task = get_task(args.task or model.task_name)
        except KeyError:
            raise ValueError(f"--leaves needs --task: the model's task {model.task_name!r} is "
                             "not built in") from None
        pref_name = _default_prefs(args, task)
        if pref_name is None:
            raise ValueError("--leaves needs --preferences (the labels of the other leaves "
                             "the task allows at a step)")
        prefs = _label_preferences(pref_name, task)
        if tuple(prefs.behaviours) != tuple(model.behaviour_names):
            raise ValueError(f"--preferences {prefs.name!r} has behaviours "
                             f"{list(prefs.behaviours)}, the model {list(model.behaviour_names)}")
        leaves = read_leaves(args.leaves, rec, task)
        allowed = decisions.allowed_leaves(task, jnp.asarray(leaves), jnp.asarray(rec.mask))
        cands = candidate_labels(compile_preferences(prefs, task), jnp.asarray(leaves),
                                 jnp.asarray(rec.mask))
    dt = _dt(args, model)
    probs = model_predictions(model, rec.obs, rec.mask, dt)
    chosen = online.decide(model, probs).astype(jnp.float32)
    valid = predicted_steps(rec.mask, dt) & jnp.asarray(labels.labelled)[:, None]
    lab = jnp.asarray(labels.labels)
    modes = ["strict"]
    if allowed is not None:
        modes += ["tolerant"] + (["lenient"] if model.rule == "threshold" else [])
    n_lab = int(labels.labelled.sum())
    result: dict[str, Any] = {"model": str(args.model), "obs": str(args.obs),
                              "labels": str(args.labels), "rule": model.rule, "dt": dt,
                              "recordings": rec.num_recordings, "labelled_recordings": n_lab}
    for mode in modes:
        err, scored = decisions.step_errors(chosen, lab, valid, model.rule, mode, allowed,
                                            cands)
        err, scored = np.asarray(err), np.asarray(scored)
        result[mode] = {"errors": float(err.sum()), "scored_steps": int(scored.sum()),
                        "errors_per_recording": float(err.sum() / max(n_lab, 1))}
        if mode == "strict" and allowed is not None:
            determined = np.asarray(allowed).sum(-1) == 1
            result["strict_at_determined_steps"] = {
                "errors": float(err[determined].sum()),
                "scored_steps": int(scored[determined].sum())}
    obs2, mask2 = (_with_start_row(rec.obs, rec.mask) if model.start_row
                   else (rec.obs, rec.mask))
    ll = np.asarray(hmm.log_likelihood(model.hmm, obs2, mask2))
    steps = int(rec.mask.sum())
    result["log_likelihood"] = {"total": float(ll.sum()), "per_step": float(ll.sum() / steps),
                                "steps": steps}
    if args.format == "json":
        print(json.dumps(result, indent=1))
        return 0
    print(f"model {args.model}: rule {model.rule}, dt {dt}; {n_lab} labelled of "
          f"{rec.num_recordings} recordings")
    for mode in modes:
        r = result[mode]
        print(f"{mode:<9} errors: {r['errors']:g} over {r['scored_steps']} scored steps "
              f"({r['errors_per_recording']:.3f} per labelled recording)")
    if "strict_at_determined_steps" in result:
        r = result["strict_at_determined_steps"]
        print(f"strict errors at determined steps: {r['errors']:g} over {r['scored_steps']}")
    r = result["log_likelihood"]
    print(f"log-likelihood: {r['total']:.4f} ({r['per_step']:.4f} per step, {r['steps']} steps)")
    return 0


def _parser() -> argparse.ArgumentParser:
    from hrcjax import __version__

    p = argparse.ArgumentParser(
        prog="hrcjax",
        description="Learning supportive robot behaviours for human-robot collaboration (JAX).",
    )
    p.add_argument("--version", action="version", version=f"hrcjax {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    tasks = sub.add_parser("tasks", help="built-in hierarchical task models")
    tasks.set_defaults(func=_cmd_tasks_list)
    tsub = tasks.add_subparsers(dest="tasks_command")
    show = tsub.add_parser("show", help="print a task's tree, size and a sampled trajectory")
    show.add_argument("name", help="a built-in task name or a task file")
    show.add_argument("--preferences", "-p", help="preference set for the labels "
                      "(default: the task's usual set)")
    show.add_argument("--seed", type=int, default=0, help="seed of the sampled trajectory")
    show.set_defaults(func=_cmd_tasks_show)
    export = tsub.add_parser("export", help="write a task as JSON/YAML")
    export.add_argument("name")
    export.add_argument("file")
    export.set_defaults(func=_cmd_tasks_export)

    prefs = sub.add_parser("preferences", help="built-in supportive-behaviour preference sets")
    prefs.set_defaults(func=_cmd_prefs_list)
    psub = prefs.add_subparsers(dest="prefs_command")
    pshow = psub.add_parser("show", help="print a preference set as JSON")
    pshow.add_argument("name")
    pshow.set_defaults(func=_cmd_prefs_show)
    pexp = psub.add_parser("export", help="write a preference set as JSON/YAML")
    pexp.add_argument("name")
    pexp.add_argument("file")
    pexp.set_defaults(func=_cmd_prefs_export)

    from hrcjax.experiments import runner

    rep = sub.add_parser("reproduce", help="run a reproduction of the thesis's experiments",
                         epilog=runner.describe_options(),
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    rep.add_argument("name", help=f"a reproduction name ({', '.join(sorted(runner.EXPERIMENTS))})"
                     " or 'all'")
    rep.add_argument("--quick", action="store_true", help="small sizes (CI smoke run)")
    rep.add_argument("--out", default="results", help="output folder (default: results/)")
    rep.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    rep.add_argument("--jobs", type=_jobs_arg, default=None,
                     metavar="N", help="with 'all': chapters run in N processes at once, the "
                     "heaviest first (default: one per CPU core, at most 4); 1: one process, "
                     "in order, later chapters' learners compiled in the background")
    for opt, what in runner.CLI_OPTIONS.items():
        where = ", ".join(n for n, e in sorted(runner.EXPERIMENTS.items()) if opt in e.cli)
        kind = runner.CLI_TYPES[opt]
        if kind is bool:
            rep.add_argument(f"--{opt}", action="store_const", const=True, default=None,
                             help=f"{what} (applies to {where})")
            continue
        rep.add_argument(f"--{opt}", type=kind, default=None,
                         choices=runner.CLI_CHOICES.get(opt),
                         metavar="N" if kind is int else None,
                         help=f"{what} (applies to {where}; see below)")
    rep.set_defaults(func=_cmd_reproduce)

    swp = sub.add_parser("sweep", help="run a sweep from a config file (supportive: Ch 4 "
                         "type; learning: Ch 5 type), resumable", description=(
                             "Runs every unit of CONFIG (YAML or JSON, validated before any "
                             "work), caching each finished unit in OUT/.units: rerun the same "
                             "command to resume after Ctrl-C or a crash. Start from "
                             "'hrcjax sweep --example supportive' (or learning)."))
    swp.add_argument("config", nargs="?", help="sweep config file (.yaml, .yml or .json), or "
                     "the name of a config shipped with hrcjax (ch4_sec41, ch4_fig4_8_self, "
                     "ch4_fig4_9_self, ch4_sec42, ch5_learning)")
    swp.add_argument("--out", help="output folder (default: sweeps/<config name>)")
    swp.add_argument("--example", choices=("supportive", "learning"),
                     help="print a commented starting config and exit")
    swp.add_argument("--fresh", action="store_true",
                     help="discard units cached in OUT by another configuration")
    swp.add_argument("--quiet", action="store_true", help="no progress bar")
    swp.add_argument("--coordinator", metavar="HOST:PORT",
                     help="jax.distributed coordinator (process 0's address) of a "
                     "multi-process run (docs/cluster.md); default: JAX's / SLURM's "
                     "environment variables, else one process")
    swp.add_argument("--num-processes", type=int, metavar="P", help="processes in the run")
    swp.add_argument("--process-id", type=int, metavar="I", help="this process, 0..P-1")
    swp.add_argument("--runs-per-device", type=int, metavar="B",
                     help="each device computes B runs (seeds) per call, so results are "
                     "bit-identical for any number of processes and devices (without it the "
                     "errors are too; a log-likelihood's last bits may not be)")
    swp.set_defaults(func=_cmd_sweep)

    sim = sub.add_parser("simulate", help="simulated recordings, labels and leaves of a task "
                         "(docs/file_formats.md)")
    sim.add_argument("--task", required=True, help="a built-in task name or a task file")
    sim.add_argument("--preferences", "-p", help="preference set giving the labels (default: "
                     "the task's usual set)")
    sim.add_argument("--observation", required=True, choices=("signature", "objects"),
                     help="noisy leaf signatures (Sec 4.1) or object presence (Sec 4.2; the "
                     "task file needs metadata.objects)")
    sim.add_argument("-n", type=int, required=True, help="number of recordings")
    sim.add_argument("--out", required=True, help="output folder (created if missing)")
    sim.add_argument("--labelled", type=int, default=None, metavar="M",
                     help="write labels for the first M recordings only (default: all)")
    sim.add_argument("--format", choices=("npz", "csv"), default="npz",
                     help="recordings file format (default npz)")
    sim.add_argument("--features", type=int, default=5, metavar="n",
                     help="signature features (default 5)")
    sim.add_argument("--seed", type=int, default=0, help="seed of trajectories and noise")
    sim.add_argument("--signature-seed", type=int, default=0, metavar="S",
                     help="seed of the leaf signatures, the 'task instance' (default 0): keep "
                     "it to simulate more recordings of the same instance")
    sim.set_defaults(func=_cmd_simulate)

    fit = sub.add_parser("fit", help="fit a supportive-behaviour model to recordings")
    fit.add_argument("--task", required=True, help="a built-in task name or a task file")
    fit.add_argument("--obs", required=True, help="recordings (.npz or .csv)")
    fit.add_argument("--labels", help="labels (.csv) of some of the recordings")
    fit.add_argument("--preferences", "-p", help="preference set whose behaviours the labels "
                     "name (default: the task's usual set)")
    fit.add_argument("--states", default="16", metavar="K|auto",
                     help="hidden states, or 'auto' to choose by held-out likelihood "
                     "(hrcjax.hmm.selection; default 16)")
    fit.add_argument("--candidates", metavar="K1,K2,...",
                     help="candidates of --states auto (default 8,16,32,64,128,256)")
    fit.add_argument("--folds", type=int, default=5, help="folds of --states auto (default 5)")
    fit.add_argument("--restarts", type=int, default=1, help="random starts (default 1)")
    fit.add_argument("--method", choices=("em", "sgd"), default="em",
                     help="Baum-Welch (default) or minibatch gradients")
    fit.add_argument("--iters", type=int, default=100,
                     help="EM iterations / SGD epochs (default 100)")
    fit.add_argument("--tol", type=float, default=1e-6,
                     help="EM tolerance per step (default 1e-6)")
    fit.add_argument("--rule", choices=("threshold", "single"), default="threshold",
                     help="decision rule: every behaviour above --threshold (Sec 4.2, default) "
                     "or the single most probable one (Sec 4.1)")
    fit.add_argument("--threshold", type=float, default=0.5, help="default 0.5")
    fit.add_argument("--dt", type=int, default=1, help="anticipation in steps (default 1)")
    fit.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    fit.add_argument("--out", required=True, help="model file to write (.npz)")
    fit.set_defaults(func=_cmd_fit)

    pred = sub.add_parser("predict", help="predicted behaviours of every recorded step")
    pred.add_argument("--model", required=True, help="model file from hrcjax fit")
    pred.add_argument("--obs", required=True, help="recordings (.npz or .csv)")
    pred.add_argument("--dt", type=int, default=None, help="anticipation (default: the model's)")
    pred.add_argument("--format", choices=("csv", "json"), default="csv")
    pred.add_argument("--out", help="write to this file instead of standard output")
    pred.set_defaults(func=_cmd_predict)

    score = sub.add_parser("score", help="error counts (strict / tolerant / lenient) and "
                           "log-likelihood on labelled recordings")
    score.add_argument("--model", required=True, help="model file from hrcjax fit")
    score.add_argument("--obs", required=True, help="recordings (.npz or .csv)")
    score.add_argument("--labels", required=True, help="their labels (.csv)")
    score.add_argument("--leaves", help="their leaves (.csv): adds the parallel-tolerant and "
                       "lenient counts, which need the task and the preference set")
    score.add_argument("--task", help="task of --leaves (default: the model's, if built in)")
    score.add_argument("--preferences", "-p", help="preference set of --leaves (default: the "
                       "task's usual set)")
    score.add_argument("--dt", type=int, default=None, help="anticipation (default: the model's)")
    score.add_argument("--format", choices=("text", "json"), default="text")
    score.set_defaults(func=_cmd_score)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hrcjax`` console script."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except _USER_ERRORS as e:
        return _report_error(e)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
