"""``hrcjax sweep CONFIG``: a resumable sweep from a config file (Ch 4 supportive type, Ch 5
learning type; :mod:`hrcjax.experiments.sweeps`), on one process or many
(:mod:`hrcjax.distributed`).

JAX and the engine are imported inside :func:`cmd_sweep`, after the devices are set up (and so
that ``hrcjax --help`` starts fast); its imports from :mod:`hrcjax.experiments` are
``sweeps.example``, ``sweeps.run_sweep``, ``sweeps.SHIPPED``, ``sweeps.load_sweep`` and
``sweeps.shipped``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hrcjax.cli import common
from hrcjax.cli.common import resumable

__all__ = ["cmd_sweep"]


def cmd_sweep(args: argparse.Namespace) -> int:
    """``hrcjax sweep``: ``--example`` prints a starting config; else the config (a file or a
    shipped name) is validated, then every unit runs, cached in the output folder."""
    if args.example:
        from hrcjax.experiments.sweeps import example  # here: keeps --help fast

        print(example(args.example), end="")
        return 0
    if args.config is None:
        raise ValueError("sweep: give a CONFIG file (or --example supportive|learning)")
    if args.runs_per_device is not None and args.runs_per_device < 1:
        raise ValueError(f"sweep: --runs-per-device must be >= 1, got {args.runs_per_device}")
    from hrcjax import distributed  # here: before any other JAX work
    from hrcjax.sharding import use_cpu_cores

    # Before any other JAX work: the CPU devices, then jax.distributed for many processes.
    use_cpu_cores()
    multi = distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    from hrcjax.experiments.sweeps import SHIPPED, load_sweep, run_sweep, shipped

    path = args.config
    if not Path(path).exists() and Path(path).stem in SHIPPED and not Path(path).parent.name:
        path = shipped(path)  # a config shipped with hrcjax, e.g. ch4_sec41
    sweep = load_sweep(path)  # validated before any work
    out = Path(args.out) if args.out else Path("sweeps") / sweep.name
    common.enable_compilation_cache()  # looked up here: tests replace it
    devices = None
    if multi:
        import jax

        devices = jax.devices()
    return resumable(lambda: run_sweep(sweep, out, fresh=args.fresh, quiet=args.quiet,
                                       devices=devices, runs_per_device=args.runs_per_device,
                                       wait=args.wait))
