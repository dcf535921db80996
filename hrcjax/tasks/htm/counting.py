"""Exact, host-side facts about an HTM's trajectories: counts, enumeration, next-leaf law.

:func:`count_trajectories` gives the closed-form count (thesis Sec 4.1: the number of orders a
task admits), :func:`enumerate_trajectories` lists every trajectory of a small task, and
:func:`next_leaf_probabilities` the exact distribution of the next leaf under the sampler of
:mod:`hrcjax.tasks.htm.sampling`. Plain Python on the tree; nothing here is traced.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence

from hrcjax.tasks.htm.nodes import Alternative, Leaf, Node, Parallel, Sequential, Task, _as_task

__all__ = ["count_trajectories", "enumerate_trajectories", "next_leaf_probabilities"]

def _count(node: Node) -> int:
    if isinstance(node, Leaf):
        return 1
    counts = [_count(c) for c in node.children]
    if isinstance(node, Alternative):
        # Alternatives whose probability is 0 can never run.
        return sum(c for c, p in zip(counts, node.probabilities, strict=True) if p > 0)
    product = math.prod(counts)
    if isinstance(node, Parallel):
        return math.factorial(len(node.children)) * product
    return product


def count_trajectories(task: Task | Node) -> int:
    """Number of distinct trajectories, in closed form (exact Python integer).

    Leaf: 1; sequential: product of the children's counts; parallel: ``n!`` times that product;
    alternative: sum over children with non-zero probability. Leaf names are unique, so
    different choices always give different leaf sequences and nothing is double counted.
    """
    return _count(_as_task(task).root)


def _enumerate(node: Node, index: Mapping[str, int]) -> Iterator[tuple[int, ...]]:
    if isinstance(node, Leaf):
        yield (index[node.name],)
        return
    if isinstance(node, Alternative):
        for child, p in zip(node.children, node.probabilities, strict=True):
            if p > 0:
                yield from _enumerate(child, index)
        return
    orders: Iterable[tuple[Node, ...]]
    if isinstance(node, Parallel):
        orders = itertools.permutations(node.children)
    else:
        orders = [node.children]
    for order in orders:
        for parts in itertools.product(*[list(_enumerate(c, index)) for c in order]):
            yield tuple(itertools.chain.from_iterable(parts))


def enumerate_trajectories(task: Task | Node, limit: int = 100_000) -> list[tuple[int, ...]]:
    """Every trajectory of a small task, as tuples of leaf indices.

    Args:
        task: the task (or a bare root node).
        limit: refuse (``ValueError``) when the task has more trajectories than this.

    Returns:
        A list of ``count_trajectories(task)`` distinct tuples (lengths may differ when the task
        has alternative nodes).
    """
    t = _as_task(task)
    n = count_trajectories(t)
    if n > limit:
        raise ValueError(
            f"task {t.name!r} has {n} trajectories, more than limit={limit}; "
            "use sample_trajectories, or raise the limit"
        )
    index = {name: i for i, name in enumerate(t.leaf_names)}
    return list(_enumerate(t.root, index))


# --------------------------------------------------------------------------------------------
# The sampler's next-leaf distribution (exact, build-time Python)


def _status(node: Node, done: frozenset[str]) -> tuple[bool, bool]:
    """(started, finished) of ``node`` given the completed leaf names."""
    if isinstance(node, Leaf):
        d = node.name in done
        return d, d
    st = [_status(c, done) for c in node.children]
    started = any(s for s, _ in st)
    if isinstance(node, Alternative):
        finished = any(f for _, f in st)
    else:
        finished = all(f for _, f in st)
    return started, finished


def _next_probs(node: Node, done: frozenset[str]) -> dict[str, float]:
    if isinstance(node, Leaf):
        return {} if node.name in done else {node.name: 1.0}
    st = [_status(c, done) for c in node.children]
    if isinstance(node, Sequential):
        for child, (_, f) in zip(node.children, st, strict=True):
            if not f:
                return _next_probs(child, done)
        return {}
    active = [c for c, (s, f) in zip(node.children, st, strict=True) if s and not f]
    if active:
        return _next_probs(active[0], done)
    if isinstance(node, Alternative):
        if any(s for s, _ in st):  # a finished alternative child
            return {}
        weights = list(zip(node.children, node.probabilities, strict=True))
    else:
        todo = [c for c, (_, f) in zip(node.children, st, strict=True) if not f]
        weights = [(c, 1.0 / len(todo)) for c in todo] if todo else []
    out: dict[str, float] = {}
    for child, w in weights:
        if w <= 0:
            continue
        for leaf, p in _next_probs(child, done).items():
            out[leaf] = out.get(leaf, 0.0) + w * p
    return out


def next_leaf_probabilities(task: Task, completed: Sequence[str | int]) -> dict[str, float]:
    """Probability of each leaf coming next after ``completed`` under the HTM sampler of
    :func:`hrcjax.tasks.htm.sample_trajectories` (uniform order at every parallel node, an
    alternative's child by its probability), as ``{leaf name: probability}``."""
    names = frozenset(task.leaf_names[c] if isinstance(c, int) else c for c in completed)
    return _next_probs(task.root, names)
