"""XLA compile options for programs that run for a fraction of a second.

A quick reproduction or a small sweep spends most of its time in XLA compilation, not in
running. Two XLA:CPU options shorten the compilation of such programs; each program that uses
them is checked to give the same bits as with XLA's defaults (``tests/test_compile_options.py``
and the tests named where they are used; ``docs/benchmarks.md``, compile times):

- ``xla_backend_optimization_level``: LLVM's optimisation level (default 2 on CPU). Level 1
  or 0 compiles faster; the kernels run slower, which does not matter for a program that runs
  for milliseconds.
- ``xla_cpu_use_fusion_emitters=False``: XLA:CPU generates the code of its fused kernels
  with its elemental emitters instead of the MLIR-based fusion emitters (the default), which
  build and lower an MLIR module per kernel. Measured on 2 cores: a Chapter 5 learner
  compiles in 2.9-4.4 instead of 4.5-6.1 CPU s at level 1.

``xla_cpu_use_fusion_emitters`` is an XLA:CPU option; it is meant to leave other backends
alone (not tried on a GPU here). Infrastructure shared by the chapters; no thesis section.
"""

from __future__ import annotations

__all__ = ["LEGACY_EMITTERS", "XLA_CPU_DEFAULTS", "brief_program"]

XLA_CPU_DEFAULTS: dict[str, int | bool] = {"xla_backend_optimization_level": 2,
                                           "xla_cpu_use_fusion_emitters": True}
"""XLA:CPU's defaults of the two options, as ``compiler_options``: they override ``XLA_FLAGS``
(the test suite compiles with level 0 and the elemental emitters)."""

LEGACY_EMITTERS: dict[str, bool] = {"xla_cpu_use_fusion_emitters": False}
"""XLA:CPU's elemental kernel emitters instead of the MLIR fusion emitters."""


def brief_program(level: int | None = None) -> dict[str, int | bool]:
    """``compiler_options`` for ``jax.jit`` of a program that runs briefly: the elemental
    emitters (:data:`LEGACY_EMITTERS`) and, if given, LLVM optimisation ``level`` (0-3)."""
    if level is not None and level not in (0, 1, 2, 3):
        raise ValueError(f"level must be 0, 1, 2, 3 or None, got {level!r}")
    out: dict[str, int | bool] = dict(LEGACY_EMITTERS)
    if level is not None:
        out["xla_backend_optimization_level"] = level
    return out
