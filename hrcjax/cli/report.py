"""``hrcjax report DIR [--out FILE] [--docs PATH]``: rebuilds the reproduction report
(``DIR/REPORT.md``) from the result files of ``hrcjax reproduce`` in ``DIR``
(:mod:`hrcjax.experiments.report`): per thesis figure and table, the thesis's value (s.d.),
hrcjax's mean [95% interval] (n) and one verdict rule (Chs 3-5, App A).

The report package is imported inside :func:`cmd_report`, so that ``hrcjax --help`` starts
fast.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["cmd_report", "write_output_report"]


def cmd_report(args: argparse.Namespace) -> int:
    """``hrcjax report``: refuses a ``DIR`` that does not exist; writes the report and prints
    its path and its count of rows by verdict."""
    from hrcjax.experiments.report import write_report  # here: keeps --help fast

    root = Path(args.dir)
    if not root.is_dir():
        raise FileNotFoundError(f"report: DIR: no such folder: {root}")
    path = write_report(root, args.out, docs=args.docs)
    rows = next((line for line in path.read_text(encoding="utf-8").splitlines()
                 if line.startswith("Rows: ")), "")
    print(f"wrote {path}" + (f" ({rows[len('Rows: '):].rstrip('.')})" if rows else ""))
    return 0


def write_output_report(out: str | Path) -> Path:
    """``REPORT.md`` of an output folder of ``hrcjax reproduce`` (what it writes at its end)."""
    from hrcjax.experiments.report import write_report  # here: keeps --help fast

    path = write_report(Path(out))
    print(f"== report: {path}", flush=True)
    return path
