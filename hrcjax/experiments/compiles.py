"""Background XLA compilation shared by the reproductions (Ch 4 sweeps, Ch 5 learners).

A run traces its programs up front and hands their compilation to :func:`background_compiles`'
two threads, so that later programs compile while earlier ones run (XLA compiles without the
GIL, and the later calls find the executables in JAX's in-memory cache).
:func:`submit_compile` skips programs (with their input shapes) already submitted in this
process; :func:`lowest_priority` lets a warm-up thread yield to the running chapter.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Hashable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import jax

__all__ = ["background_compiles", "lowest_priority", "shape_signature", "submit_compile",
           "wait_all"]

_SUBMITTED: set[Hashable] = set()  # programs (tag and input shapes) already compiled


@contextlib.contextmanager
def background_compiles(enabled: bool = True, workers: int = 2
                        ) -> Iterator[ThreadPoolExecutor | None]:
    """A pool of ``workers`` compile threads (None when not ``enabled``, e.g. for sharded
    runs); on exit, compilations not started are cancelled and the running ones waited for."""
    pool = ThreadPoolExecutor(max_workers=workers) if enabled else None
    try:
        yield pool
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def shape_signature(tree: Any) -> tuple[Any, ...]:
    """A hashable record of a pytree's structure, shapes and dtypes."""
    leaves, treedef = jax.tree.flatten(tree)
    return treedef, tuple((tuple(x.shape), str(x.dtype)) for x in leaves)


def submit_compile(pool: ThreadPoolExecutor, tag: tuple[Any, ...], fn: Any,
                   *args: Any) -> tuple[Future | None, Any]:
    """Traces the jitted ``fn`` on ``args`` (arrays or ``jax.ShapeDtypeStruct``) and submits
    its compilation to ``pool``, unless a program of the same ``tag`` and input shapes was
    submitted before. Returns ``(future or None, the output's shapes)``."""
    key = (*tag, shape_signature(args))
    fut = None
    if key not in _SUBMITTED:
        fut = pool.submit(fn.trace(*args).lower().compile)
        _SUBMITTED.add(key)
    return fut, jax.eval_shape(fn, *args)


def wait_all(futures: Iterable[Future]) -> None:
    """Waits for background compilations (re-raising their errors)."""
    for fut in futures:
        fut.result()


def lowest_priority() -> None:
    """Gives the calling thread the lowest scheduling priority where the OS has per-thread
    priorities (Linux: ``setpriority`` on the thread id); a no-op elsewhere."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except (AttributeError, OSError):
        pass
