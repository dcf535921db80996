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
                                         'all' runs the chapters in parallel processes), and
                                         its REPORT.md: verdicts against the thesis's values
    hrcjax report DIR [--out FILE]       rebuild DIR/REPORT.md from DIR's result files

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

Modules: :mod:`~hrcjax.cli.parser` (the commands and their options),
:mod:`~hrcjax.cli.tasks` (tasks, preferences), :mod:`~hrcjax.cli.reproduce`,
:mod:`~hrcjax.cli.sweep`, :mod:`~hrcjax.cli.report`, :mod:`~hrcjax.cli.recordings` (simulate,
fit, predict, score; the library side is :mod:`hrcjax.support.fitting`),
:mod:`~hrcjax.cli.common` (the error report, the compilation cache). JAX and the engine are
imported inside the commands, so that ``hrcjax --help`` starts fast.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from hrcjax.cli.common import USER_ERRORS, broken_pipe, report_error
from hrcjax.cli.parser import build_parser

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hrcjax`` console script: the one error boundary of the commands.

    A user error (:data:`hrcjax.cli.common.USER_ERRORS`: a refused file, option or name) is
    one line ``hrcjax: error: ...`` naming the file (and line, key or array) or the option, and
    exit status 2; a closed standard output ends quietly (status 141); any other exception is
    a bug and keeps its traceback."""
    args = build_parser().parse_args(argv)
    try:
        rc = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return rc
    except BrokenPipeError:
        return broken_pipe()
    except USER_ERRORS as e:
        return report_error(e)
