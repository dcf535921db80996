"""JAX's compilations inside a block, from the public ``jax.monitoring`` events: the tests that a
jitted entry point compiles once per shape (and never again for new values) use it."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import jax

EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)
"""Tracing to a jaxpr, lowering to MLIR and the XLA compilation: one of them happens whenever a
jitted function misses its caches."""


@contextlib.contextmanager
def compilations() -> Iterator[list[tuple[str, str]]]:
    """Yields a list that receives ``(event, fun_name)`` for every trace, lowering and XLA
    compilation while the block runs (empty: everything ran from JAX's caches)."""
    seen: list[tuple[str, str]] = []

    def listener(event: str, duration: float, **kw: object) -> None:
        if event in EVENTS:
            seen.append((event, str(kw.get("fun_name"))))

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield seen
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
