"""The ``hrcjax`` argument parser: every command, its options and help text, and the function
that runs it (``args.func``). Command-line infrastructure; the commands' thesis sections are
in their modules' docstrings.

The reproduce options are :mod:`hrcjax.experiments.runner`'s (``CLI_OPTIONS``, ``CLI_TYPES``,
``CLI_CHOICES``, ``EXPERIMENTS``, ``describe_options``), imported inside :func:`build_parser`
so that the package imports fast.
"""

from __future__ import annotations

import argparse

from hrcjax import __version__
from hrcjax.cli.common import count_arg, number_arg, seed_arg
from hrcjax.cli.recordings import cmd_fit, cmd_predict, cmd_score, cmd_simulate
from hrcjax.cli.report import cmd_report
from hrcjax.cli.reproduce import cmd_reproduce, jobs_arg
from hrcjax.cli.sweep import cmd_sweep
from hrcjax.cli.tasks import (
    cmd_prefs_export,
    cmd_prefs_list,
    cmd_prefs_show,
    cmd_tasks_export,
    cmd_tasks_list,
    cmd_tasks_show,
)

__all__ = ["OneLineParser", "build_parser"]


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose refusals are one line (``<prog>: error: <message> (see
    <prog> --help)``, exit status 2) instead of the usage block and the error; its
    subcommands' parsers are of the same class."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser of the ``hrcjax`` command (``hrcjax --help``)."""
    p = OneLineParser(
        prog="hrcjax",
        description="Learning supportive robot behaviours for human-robot collaboration (JAX).",
    )
    p.add_argument("--version", action="version", version=f"hrcjax {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    tasks = sub.add_parser("tasks", help="built-in hierarchical task models")
    tasks.set_defaults(func=cmd_tasks_list)
    tsub = tasks.add_subparsers(dest="tasks_command")
    show = tsub.add_parser("show", help="print a task's tree, size and a sampled trajectory")
    show.add_argument("name", help="a built-in task name or a task file")
    show.add_argument("--preferences", "-p", help="preference set for the labels "
                      "(default: the task's usual set)")
    show.add_argument("--seed", type=seed_arg, default=0,
                      help="seed of the sampled trajectory (0..2^32-1)")
    show.set_defaults(func=cmd_tasks_show)
    export = tsub.add_parser("export", help="write a task as JSON/YAML")
    export.add_argument("name")
    export.add_argument("file")
    export.set_defaults(func=cmd_tasks_export)

    prefs = sub.add_parser("preferences", help="built-in supportive-behaviour preference sets")
    prefs.set_defaults(func=cmd_prefs_list)
    psub = prefs.add_subparsers(dest="prefs_command")
    pshow = psub.add_parser("show", help="print a preference set as JSON")
    pshow.add_argument("name")
    pshow.set_defaults(func=cmd_prefs_show)
    pexp = psub.add_parser("export", help="write a preference set as JSON/YAML")
    pexp.add_argument("name")
    pexp.add_argument("file")
    pexp.set_defaults(func=cmd_prefs_export)

    from hrcjax.experiments import runner  # here: keeps ``import hrcjax.cli`` light

    rep = sub.add_parser("reproduce", help="run a reproduction of the thesis's experiments",
                         epilog=runner.describe_options(),
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    rep.add_argument("name", help=f"a reproduction name ({', '.join(sorted(runner.EXPERIMENTS))})"
                     " or 'all'")
    rep.add_argument("--quick", action="store_true", help="small sizes (CI smoke run)")
    rep.add_argument("--out", default="results", help="output folder (default: results/)")
    rep.add_argument("--seed", type=seed_arg, default=0, help="master seed, 0..2^32-1 "
                     "(default 0)")
    rep.add_argument("--wait", action="store_true", help="wait for another hrcjax process "
                     "writing into the same output folder to finish, instead of refusing")
    rep.add_argument("--jobs", type=jobs_arg, default=None,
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
    rep.set_defaults(func=cmd_reproduce)

    rpt = sub.add_parser("report", help="rebuild REPORT.md (the thesis's values beside "
                         "hrcjax's, with a verdict per row) from the result files in DIR")
    rpt.add_argument("dir", metavar="DIR", help="an output folder of hrcjax reproduce")
    rpt.add_argument("--out", help="write the report here (default: DIR/REPORT.md)")
    rpt.add_argument("--docs", default="docs/reproduction.md", help="the path the reading "
                     "links point to (default: docs/reproduction.md)")
    rpt.set_defaults(func=cmd_report)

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
    swp.add_argument("--wait", action="store_true", help="wait for another hrcjax process "
                     "writing into OUT to finish, instead of refusing")
    swp.add_argument("--fresh", action="store_true",
                     help="discard units cached in OUT by another configuration")
    swp.add_argument("--quiet", action="store_true", help="no progress bar")
    swp.add_argument("--coordinator", metavar="HOST:PORT",
                     help="jax.distributed coordinator (process 0's address) of a "
                     "multi-process run (docs/cluster.md); default: JAX's / SLURM's "
                     "environment variables, else one process")
    swp.add_argument("--num-processes", type=count_arg(1), metavar="P",
                     help="processes in the run")
    swp.add_argument("--process-id", type=count_arg(0), metavar="I", help="this process, 0..P-1")
    swp.add_argument("--runs-per-device", type=count_arg(1), metavar="B",
                     help="each device computes B runs (seeds) per call, so results are "
                     "bit-identical for any number of processes and devices (without it the "
                     "errors are too; a log-likelihood's last bits may not be)")
    swp.set_defaults(func=cmd_sweep)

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
    sim.add_argument("--seed", type=seed_arg, default=0,
                     help="seed of trajectories and noise (0..2^32-1)")
    sim.add_argument("--signature-seed", type=seed_arg, default=0, metavar="S",
                     help="seed of the leaf signatures, the 'task instance' (default 0): keep "
                     "it to simulate more recordings of the same instance")
    sim.set_defaults(func=cmd_simulate)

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
    fit.add_argument("--folds", type=count_arg(2), default=5,
                     help="folds of --states auto (default 5)")
    fit.add_argument("--restarts", type=count_arg(1), default=1,
                     help="random starts (default 1)")
    fit.add_argument("--method", choices=("em", "sgd"), default="em",
                     help="Baum-Welch (default) or minibatch gradients")
    fit.add_argument("--iters", type=count_arg(1), default=100,
                     help="EM iterations / SGD epochs (default 100)")
    fit.add_argument("--tol", type=number_arg(0.0), default=1e-6,
                     help="EM tolerance per step (default 1e-6)")
    fit.add_argument("--rule", choices=("threshold", "single"), default="threshold",
                     help="decision rule: every behaviour above --threshold (Sec 4.2, default) "
                     "or the single most probable one (Sec 4.1)")
    fit.add_argument("--threshold", type=number_arg(0.0, 1.0), default=0.5,
                     help="default 0.5")
    fit.add_argument("--dt", type=count_arg(0), default=1,
                     help="anticipation in steps (default 1)")
    fit.add_argument("--seed", type=seed_arg, default=0,
                     help="seed of the random starts (0..2^32-1)")
    fit.add_argument("--out", required=True, help="model file to write (.npz)")
    fit.set_defaults(func=cmd_fit)

    pred = sub.add_parser("predict", help="predicted behaviours of every recorded step")
    pred.add_argument("--model", required=True, help="model file from hrcjax fit")
    pred.add_argument("--obs", required=True, help="recordings (.npz or .csv)")
    pred.add_argument("--dt", type=count_arg(0), default=None,
                      help="anticipation (default: the model's)")
    pred.add_argument("--format", choices=("csv", "json"), default="csv")
    pred.add_argument("--out", help="write to this file instead of standard output")
    pred.set_defaults(func=cmd_predict)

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
    score.add_argument("--dt", type=count_arg(0), default=None,
                       help="anticipation (default: the model's)")
    score.add_argument("--format", choices=("text", "json"), default="text")
    score.set_defaults(func=cmd_score)
    return p

