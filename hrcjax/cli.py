"""The ``hrcjax`` command line.

    hrcjax tasks                         list the built-in tasks
    hrcjax tasks show NAME [--preferences P] [--seed S]
                                         the tree, its size, one sampled trajectory with labels
    hrcjax tasks export NAME FILE        write a task as JSON or YAML (by FILE's ending)
    hrcjax preferences                   list the built-in preference sets
    hrcjax preferences show NAME         print one as its file layout (JSON)
    hrcjax preferences export NAME FILE  write one as JSON or YAML
    hrcjax reproduce NAME|all [--quick] [--out DIR] [--seed S] [--runs N] [--seeds N]
                                         run a thesis reproduction, writing results and plots
                                         (which options apply to which: reproduce --help)

NAME arguments of ``tasks`` and ``preferences`` also accept a ``.json``/``.yaml`` file path.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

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
    import os

    import jax

    where = os.environ.get("HRCJAX_CACHE", str(Path.home() / ".cache" / "hrcjax" / "xla"))
    if where.lower() in ("off", "0", "none", ""):
        return
    jax.config.update("jax_compilation_cache_dir", where)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from hrcjax.experiments import runner

    # Every experiment's options are validated (runner.OptionError) before the first one runs.
    cli = {opt: getattr(args, opt) for opt in runner.CLI_OPTIONS}
    plan = runner.plan(args.name, quick=args.quick, cli=cli)
    for note in plan.notes:
        print(f"== note: {note}", flush=True)
    _enable_compilation_cache()
    for name, cfg in plan.configs.items():
        out = Path(args.out) / name
        print(f"== reproduce {name} -> {out}" + (" (quick)" if args.quick else ""), flush=True)
        start = time.perf_counter()
        runner.run_resolved(name, cfg, out, seed=args.seed)
        print(f"== {name} done in {time.perf_counter() - start:.1f} s", flush=True)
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
    for opt, what in runner.CLI_OPTIONS.items():
        where = ", ".join(n for n, e in sorted(runner.EXPERIMENTS.items()) if opt in e.cli)
        kind = runner.CLI_TYPES[opt]
        rep.add_argument(f"--{opt}", type=kind, default=None,
                         choices=runner.CLI_CHOICES.get(opt),
                         metavar="N" if kind is int else None,
                         help=f"{what} (applies to {where}; see below)")
    rep.set_defaults(func=_cmd_reproduce)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hrcjax`` console script."""
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (KeyError, ValueError, FileNotFoundError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"hrcjax: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
