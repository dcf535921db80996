"""Hierarchical task models (HTMs): trees of subtasks, their trajectories, and sampling.

The thesis's tasks (Figs 4.4, 4.7, 4.11; the Ch 5 environment) are HTMs; SPEC §1 fixes their
reading (parallel children never interleave; alternative nodes are beyond the thesis).

An HTM is a tree. A :class:`Leaf` is an atomic subtask. A :class:`Sequential` node runs its
children in the given order; a :class:`Parallel` node runs every child to completion in any order
(children are never interleaved, so ``n`` children give ``n!`` orders); an :class:`Alternative`
node runs exactly one child, chosen with the given probabilities. A *trajectory* is the sequence
of leaves of one execution of the task.

Leaves are numbered ``0 .. L-1`` in depth-first order of the tree (``Task.leaf_names``); every
array in hrcjax that holds leaves holds these indices, with ``-1`` as padding.

Public functions:

- :func:`count_trajectories` -- exact closed-form count (Python int, no enumeration);
- :func:`enumerate_trajectories` -- every trajectory of a small task, refusing above a limit;
- :func:`sample_trajectories` -- jittable sampler of leaf indices ``(n, T_max)`` plus a mask,
  needing no enumeration (uniform order at each parallel node, a child by its probability at
  each alternative node);
- :func:`enabled_mask` / :func:`enabled_leaves` -- which leaves may come next after a set of
  completed leaves;
- :func:`task_to_dict`, :func:`task_from_dict`, :func:`load_task`, :func:`save_task` -- the JSON
  and YAML file format, documented in the README.

Trees are at most :data:`MAX_DEPTH` levels deep. Validation and reading a task file are
iterative and refuse a deeper tree (or a file too deep for the JSON / YAML parsers, which
recurse) with an :class:`HTMError` that names the path into the tree; the recursive helpers
above then stay far from Python's recursion limit.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "sample_leaves",
    "Leaf",
    "Sequential",
    "Parallel",
    "Alternative",
    "Node",
    "Task",
    "HTMError",
    "count_trajectories",
    "enumerate_trajectories",
    "sample_trajectories",
    "enabled_mask",
    "enabled_leaves",
    "next_leaf_probabilities",
    "task_to_dict",
    "task_from_dict",
    "load_task",
    "save_task",
]

_PROB_TOL = 1e-6


class HTMError(ValueError):
    """Raised for an invalid task tree or task file."""


@dataclasses.dataclass(frozen=True)
class Leaf:
    """An atomic subtask.

    Attributes:
        name: unique name within the task (e.g. ``"gather parts leg 1"``).
        type: the activity type, used to give leaves that look alike the same observation
            signature; defaults to ``name``.
    """

    name: str
    type: str | None = None

    @property
    def kind(self) -> str:
        return "leaf"


@dataclasses.dataclass(frozen=True)
class Sequential:
    """Runs ``children`` in the given order."""

    children: tuple[Node, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "children", tuple(self.children))

    @property
    def kind(self) -> str:
        return "sequential"


@dataclasses.dataclass(frozen=True)
class Parallel:
    """Runs every child to completion, in any order, without interleaving."""

    children: tuple[Node, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "children", tuple(self.children))

    @property
    def kind(self) -> str:
        return "parallel"


@dataclasses.dataclass(frozen=True)
class Alternative:
    """Runs exactly one child; child ``i`` with probability ``probabilities[i]``.

    ``probabilities`` defaults to uniform.
    """

    children: tuple[Node, ...]
    probabilities: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "children", tuple(self.children))
        if self.probabilities is None and self.children:
            n = len(self.children)
            object.__setattr__(self, "probabilities", tuple([1.0 / n] * n))
        elif self.probabilities is not None:
            object.__setattr__(
                self, "probabilities", tuple(float(p) for p in self.probabilities)
            )

    @property
    def kind(self) -> str:
        return "alternative"


Node = Leaf | Sequential | Parallel | Alternative
_COMPOSITES = (Sequential, Parallel, Alternative)


MAX_DEPTH = 100
"""Deepest task tree accepted (levels of nodes, the root is level 1). Trees and task files
nested deeper raise :class:`HTMError` naming the path, instead of exhausting Python's stack in
the recursive helpers (real HTMs are a few levels deep)."""


def _short_path(path: str, keep: int = 3) -> str:
    """``path`` with its middle elided when it is long (error messages of deep trees)."""
    parts = path.split("/")
    if len(parts) <= 2 * keep + 1:
        return path
    return "/".join([*parts[:keep], f"... {len(parts) - 2 * keep} more ...", *parts[-keep:]])


def _too_deep(path: str) -> HTMError:
    return HTMError(
        f"task tree is nested more than {MAX_DEPTH} levels deep, at {_short_path(path)}; "
        f"hrcjax accepts at most {MAX_DEPTH} levels (hrcjax.tasks.htm.MAX_DEPTH)"
    )


def _check_node(node: Node, path: str, names: dict[str, str]) -> None:
    """The checks of one node (its children are checked by :func:`_validate`)."""
    if isinstance(node, Leaf):
        if not isinstance(node.name, str) or not node.name:
            raise HTMError(f"leaf at {path} has an empty or non-string name: {node.name!r}")
        if node.name in names:
            raise HTMError(
                f"duplicate leaf name {node.name!r} (at {names[node.name]} and at {path})"
            )
        names[node.name] = path
        return
    if not isinstance(node, _COMPOSITES):
        raise HTMError(f"node at {path} is not an HTM node: {node!r}")
    if len(node.children) == 0:
        raise HTMError(f"empty {node.kind} node at {path}: a composite needs >= 1 child")
    if isinstance(node, Alternative):
        probs = node.probabilities
        if len(probs) != len(node.children):
            raise HTMError(
                f"alternative node at {path} has {len(node.children)} children but "
                f"{len(probs)} probabilities"
            )
        if any(not math.isfinite(p) for p in probs):
            raise HTMError(f"alternative node at {path} has a non-finite probability: {probs}")
        if any(p < 0 or p > 1 for p in probs):
            raise HTMError(
                f"alternative node at {path} has a probability outside [0, 1]: {probs}"
            )
        if abs(sum(probs) - 1.0) > _PROB_TOL:
            raise HTMError(
                f"alternative node at {path} has probabilities summing to {sum(probs):.6g}, "
                "not 1"
            )


def _validate(root: Node, path: str, names: dict[str, str]) -> None:
    # Iterative depth-first walk (children in order), so a deep tree gets an HTMError, not a
    # RecursionError; the recursive helpers below then only ever see <= MAX_DEPTH levels.
    stack: list[tuple[Node, str, int]] = [(root, path, 1)]
    while stack:
        node, where, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise _too_deep(where)
        _check_node(node, where, names)
        if not isinstance(node, Leaf):
            stack.extend(
                (child, f"{where}/{node.kind}[{i}]", depth + 1)
                for i, child in reversed(list(enumerate(node.children)))
            )


def _leaves(node: Node) -> Iterator[Leaf]:
    if isinstance(node, Leaf):
        yield node
    else:
        for child in node.children:
            yield from _leaves(child)


@dataclasses.dataclass(frozen=True)
class Task:
    """A named, validated HTM.

    Attributes:
        name: the task's name.
        root: the root node.
        leaf_names: ``(L,)`` leaf names in depth-first order; leaf ``i`` of every array is
            ``leaf_names[i]``.
        leaf_types: ``(L,)`` each leaf's activity type (its name unless given).
        metadata: free-form extra data kept by the file format (e.g. the objects each leaf
            brings into the workspace, see :mod:`hrcjax.tasks.observations`).

    Tasks are immutable and hashable, so they can be static arguments of jitted functions.
    """

    name: str
    root: Node
    leaf_names: tuple[str, ...] = dataclasses.field(init=False)
    leaf_types: tuple[str, ...] = dataclasses.field(init=False)
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        _validate(self.root, "root", {})
        leaves = list(_leaves(self.root))
        object.__setattr__(self, "leaf_names", tuple(leaf.name for leaf in leaves))
        object.__setattr__(
            self, "leaf_types", tuple(leaf.type or leaf.name for leaf in leaves)
        )

    def __hash__(self) -> int:
        return hash((self.name, self.root))

    @property
    def num_leaves(self) -> int:
        return len(self.leaf_names)

    @property
    def max_length(self) -> int:
        """The longest trajectory's number of leaves (``T_max``)."""
        return _max_len(self.root)

    @property
    def min_length(self) -> int:
        return _min_len(self.root)

    def leaf_index(self, name: str) -> int:
        try:
            return self.leaf_names.index(name)
        except ValueError:
            raise KeyError(f"task {self.name!r} has no leaf {name!r}") from None

    def pretty(self) -> str:
        """The tree as indented text (``->`` sequential, ``||`` parallel, ``|`` alternative)."""
        lines: list[str] = [f"{self.name}"]
        _pretty(self.root, "", True, lines, self)
        return "\n".join(lines)


_SYMBOL = {"sequential": "-> sequential", "parallel": "|| parallel", "alternative": "| alternative"}


def _pretty(
    node: Node, prefix: str, last: bool, lines: list[str], task: Task, note: str = ""
) -> None:
    branch = ("`-- " if last else "|-- ") + note
    if isinstance(node, Leaf):
        lines.append(f"{prefix}{branch}[{task.leaf_index(node.name)}] {node.name}")
        return
    lines.append(f"{prefix}{branch}{_SYMBOL[node.kind]}")
    child_prefix = prefix + ("    " if last else "|   ")
    for i, child in enumerate(node.children):
        child_note = f"(p={node.probabilities[i]:.3g}) " if isinstance(node, Alternative) else ""
        _pretty(child, child_prefix, i == len(node.children) - 1, lines, task, child_note)


def _max_len(node: Node) -> int:
    if isinstance(node, Leaf):
        return 1
    if isinstance(node, Alternative):
        return max(_max_len(c) for c in node.children)
    return sum(_max_len(c) for c in node.children)


def _min_len(node: Node) -> int:
    if isinstance(node, Leaf):
        return 1
    if isinstance(node, Alternative):
        return min(_min_len(c) for c in node.children)
    return sum(_min_len(c) for c in node.children)


def _as_task(task: Task | Node) -> Task:
    if isinstance(task, Task):
        return task
    return Task("task", task)


# --------------------------------------------------------------------------------------------
# Counting and enumeration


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


# --------------------------------------------------------------------------------------------
# Sampling


def _place(
    seqs: Sequence[jax.Array], lens: Sequence[jax.Array], offsets: Sequence[jax.Array], size: int
) -> jax.Array:
    """Writes each padded child sequence at its offset in an array of ``size`` (-1 padded)."""
    if size * sum(int(s.shape[0]) for s in seqs) <= _PLACE_COMPARE_MAX:
        # Entry p is the child entry k with off + k == p (k < n; the children's spans are
        # disjoint), found by comparisons: one fused kernel instead of a scatter per child.
        p = jnp.arange(size)[:, None]
        out = jnp.zeros((size,), jnp.int32)
        for seq, n, off in zip(seqs, lens, offsets, strict=True):
            k = jnp.arange(seq.shape[0])[None, :]
            hit = (p == off + k) & (k < n)
            out = out + jnp.sum(jnp.where(hit, seq[None, :] + 1, 0), axis=1, dtype=jnp.int32)
        return out - 1
    out = jnp.full((size,), -1, dtype=jnp.int32)
    for seq, n, off in zip(seqs, lens, offsets, strict=True):
        pos = jnp.arange(seq.shape[0])
        target = jnp.where(pos < n, off + pos, size)  # out-of-range targets are dropped
        out = out.at[target].set(seq, mode="drop")
    return out


def _num_draws(node: Node) -> int:
    """Uniform draws the sampler needs: one per child of every parallel / alternative node."""
    if isinstance(node, Leaf):
        return 0
    own = len(node.children) if isinstance(node, Parallel | Alternative) else 0
    return own + sum(_num_draws(c) for c in node.children)


_PLACE_COMPARE_MAX = 1024  # size x child entries up to which _place compares instead of scattering
_COMPARE_MAX = 16  # parallel nodes up to this many children order by comparisons, not a sort


def _stable_order(d: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(argsort(d), rank)`` of a vector ``d (n,)``, stable (ties by index, as ``jnp.argsort``).

    Up to ``_COMPARE_MAX`` entries from ``n x n`` comparisons: XLA's CPU sort of many tiny rows
    costs about 1 us per row and more compile time (the Chapter 5 learners draw a trajectory per
    episode); longer vectors by ``jnp.argsort``.
    """
    n = d.shape[0]
    if n > _COMPARE_MAX:
        order = jnp.argsort(d)
        return order, jnp.argsort(order)
    i = jnp.arange(n)
    before = (d[None, :] < d[:, None]) | ((d[None, :] == d[:, None]) & (i[None, :] < i[:, None]))
    rank = jnp.sum(before, axis=1, dtype=jnp.int32)  # rank[i]: position of entry i
    order = jnp.sum(jnp.where(rank[None, :] == i[:, None], i[None, :], 0), axis=1,
                    dtype=jnp.int32)
    return order, rank


def _sample_node(
    u: jax.Array, offset: list[int], node: Node, index: Mapping[str, int]
) -> tuple[jax.Array, jax.Array]:
    """Returns (leaf indices padded to the node's max length, number of valid entries).

    ``u`` holds all the uniform draws of one trajectory; ``offset`` is a static cursor into it.
    One threefry call per trajectory keeps the compiled sampler small.
    """
    if isinstance(node, Leaf):
        return jnp.array([index[node.name]], dtype=jnp.int32), jnp.int32(1)
    n = len(node.children)
    draws = None
    if isinstance(node, Parallel | Alternative):
        draws = u[offset[0] : offset[0] + n]
        offset[0] += n
    parts = [_sample_node(u, offset, c, index) for c in node.children]
    seqs = [p[0] for p in parts]
    lens = jnp.stack([p[1] for p in parts])
    size = _max_len(node)
    if isinstance(node, Alternative):
        edges = jnp.asarray(np.cumsum(node.probabilities)[:-1], dtype=draws.dtype)
        choice = jnp.sum(draws[0] >= edges)  # child i with probability p_i
        padded = jnp.stack([jnp.pad(s, (0, size - s.shape[0]), constant_values=-1) for s in seqs])
        return padded[choice], lens[choice]
    if isinstance(node, Parallel):
        # A uniform random order: the order of uniform draws (ties: by child index).
        order, rank = _stable_order(draws)  # rank[i]: position of child i
        fixed = {(_min_len(c), _max_len(c)) for c in node.children}
        if len(fixed) == 1 and next(iter(fixed))[0] == next(iter(fixed))[1]:
            # Children of one fixed length: the trajectory is a gather of the stacked blocks.
            return jnp.stack(seqs)[order].reshape(-1), lens.sum()
        before = rank[None, :] < rank[:, None]  # before[i, j]: child j runs before child i
        offsets = (before * lens[None, :]).sum(axis=1)
    else:
        offsets = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(lens)[:-1]])
    return _place(seqs, list(lens), list(offsets), size), lens.sum()


def sample_leaves(draws: jax.Array, task: Task) -> jax.Array:
    """The leaf sequence ``(T_max,)`` (-1 padded) of one trajectory, from its uniform draws
    ``draws (max(1, number of draws),)``: what :func:`sample_trajectories` makes of each row of
    its draws, for callers that draw the uniforms themselves (the Chapter 5 learners)."""
    index = {name: i for i, name in enumerate(task.leaf_names)}
    return _sample_node(draws, [0], task.root, index)[0]


@functools.partial(jax.jit, static_argnames=("task", "n"))
def _sample_jit(key: jax.Array, task: Task, n: int) -> tuple[jax.Array, jax.Array]:
    index = {name: i for i, name in enumerate(task.leaf_names)}
    u = jax.random.uniform(key, (n, max(1, _num_draws(task.root))))
    seqs, lens = jax.vmap(lambda row: _sample_node(row, [0], task.root, index))(u)
    mask = jnp.arange(task.max_length)[None, :] < lens[:, None]
    return seqs, mask


def sample_trajectories(key: jax.Array, task: Task | Node, n: int) -> tuple[jax.Array, jax.Array]:
    """Samples ``n`` trajectories without enumerating them.

    At every parallel node the order of the children is a uniform random permutation; at every
    alternative node one child is drawn by its probability. Without alternative nodes every
    trajectory is equally likely.

    Args:
        key: a ``jax.random`` key.
        task: the task; static (hashable), so one compilation per task and ``n``.
        n: number of trajectories; static.

    Returns:
        ``leaves``: int32 ``(n, T_max)`` leaf indices, ``-1`` after the end of a trajectory;
        ``mask``: bool ``(n, T_max)``, True on the valid (leading) entries.
        ``T_max = task.max_length``; every mask row is all True when the task has no
        alternative nodes.
    """
    if not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    return _sample_jit(key, _as_task(task), int(n))


# --------------------------------------------------------------------------------------------
# Enabled leaves


def _enabled(node: Node, done: jax.Array, index: Mapping[str, int]):
    """Returns (enabled (..., L), finished (...), started (...)) for ``node``."""
    if isinstance(node, Leaf):
        i = index[node.name]
        d = done[..., i]
        enabled = jnp.zeros_like(done).at[..., i].set(~d)
        return enabled, d, d
    parts = [_enabled(c, done, index) for c in node.children]
    en = [p[0] for p in parts]
    fin = [p[1] for p in parts]
    st = [p[2] for p in parts]
    started = functools.reduce(jnp.logical_or, st)
    if isinstance(node, Sequential):
        # The first unfinished child is the one that may proceed.
        enabled = jnp.zeros_like(done)
        all_before = jnp.ones_like(fin[0])
        for e, f in zip(en, fin, strict=True):
            enabled = enabled | (e & (all_before & ~f)[..., None])
            all_before = all_before & f
        return enabled, all_before, started
    active = [s & ~f for s, f in zip(st, fin, strict=True)]
    any_active = functools.reduce(jnp.logical_or, active)
    if isinstance(node, Parallel):
        # A started, unfinished child must finish first (no interleaving); otherwise any
        # unfinished child may start.
        finished = functools.reduce(jnp.logical_and, fin)
        enabled = jnp.zeros_like(done)
        for e, a, f in zip(en, active, fin, strict=True):
            allowed = jnp.where(any_active, a, ~f)
            enabled = enabled | (e & allowed[..., None])
        return enabled, finished, started
    # Alternative: once a child has started it is the only one; otherwise any child with p > 0.
    finished = functools.reduce(jnp.logical_or, fin)
    enabled = jnp.zeros_like(done)
    for e, s, p in zip(en, st, node.probabilities, strict=True):
        allowed = jnp.where(started, s, p > 0)
        enabled = enabled | (e & allowed[..., None])
    return enabled, finished, started


@functools.partial(jax.jit, static_argnames=("task",))
def _enabled_jit(task: Task, done: jax.Array) -> jax.Array:
    index = {name: i for i, name in enumerate(task.leaf_names)}
    enabled, finished, _ = _enabled(task.root, done, index)
    return enabled & ~finished[..., None]


def enabled_mask(task: Task, done: jax.Array) -> jax.Array:
    """Which leaves may come next, given which are completed. Jittable and vmappable.

    Args:
        task: the task (static).
        done: bool ``(..., L)``; ``done[..., i]`` is True when leaf ``i`` is completed. It must
            be the leaf set of a valid prefix of some trajectory.

    Returns:
        bool ``(..., L)``: the leaves that may be executed next (all False once the task is
        finished).
    """
    done = jnp.asarray(done, dtype=bool)
    if done.shape[-1:] != (task.num_leaves,):
        raise ValueError(
            f"done must have shape (..., {task.num_leaves}) for task {task.name!r}, "
            f"got {done.shape}"
        )
    return _enabled_jit(task, done)


def enabled_leaves(task: Task, completed: Iterable[str | int]) -> frozenset[str]:
    """Names of the leaves that may come next after the leaves in ``completed``.

    ``completed`` holds leaf names or indices (in any order: for an HTM without interleaving,
    the set of completed leaves fixes which subtasks are under way).
    """
    done = np.zeros(task.num_leaves, dtype=bool)
    for c in completed:
        done[task.leaf_index(c) if isinstance(c, str) else int(c)] = True
    mask = np.asarray(enabled_mask(task, done))
    return frozenset(name for name, m in zip(task.leaf_names, mask, strict=True) if m)


# --------------------------------------------------------------------------------------------
# Files

_KIND_ALIASES = {
    "leaf": "leaf",
    "sequential": "sequential",
    "seq": "sequential",
    "sequence": "sequential",
    "parallel": "parallel",
    "par": "parallel",
    "alternative": "alternative",
    "alt": "alternative",
    "choice": "alternative",
}


def _node_to_dict(node: Node) -> dict[str, Any]:
    if isinstance(node, Leaf):
        d: dict[str, Any] = {"kind": "leaf", "name": node.name}
        if node.type is not None:
            d["type"] = node.type
        return d
    d = {"kind": node.kind, "children": [_node_to_dict(c) for c in node.children]}
    if isinstance(node, Alternative):
        d["probabilities"] = list(node.probabilities)
    return d


def _check_entry(d: Any, path: str) -> str:
    """Checks one node mapping of a task file; returns its canonical kind."""
    if not isinstance(d, Mapping):
        raise HTMError(f"node at {path} must be a mapping, got {type(d).__name__}")
    if "kind" not in d:
        raise HTMError(f"node at {path} has no 'kind' (one of leaf, sequential, parallel, "
                       "alternative)")
    kind = _KIND_ALIASES.get(str(d["kind"]).lower())
    if kind is None:
        raise HTMError(
            f"unknown node kind {d['kind']!r} at {path}; expected one of "
            "leaf, sequential, parallel, alternative"
        )
    if kind == "leaf":
        if "name" not in d:
            raise HTMError(f"leaf at {path} has no 'name'")
    elif not isinstance(d.get("children"), list):
        raise HTMError(f"{kind} node at {path} needs a list 'children'")
    return kind


def _node_from_dict(d: Any, path: str) -> Node:
    # Iterative: a pre-order pass checks every mapping (and the depth), then the nodes are
    # built bottom-up in reverse pre-order, each composite taking its children off `built`.
    entries: list[tuple[Mapping[str, Any], str]] = []
    stack: list[tuple[Any, str, int]] = [(d, path, 1)]
    while stack:
        item, where, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise _too_deep(where)
        kind = _check_entry(item, where)
        entries.append((item, kind))
        if kind != "leaf":
            stack.extend(
                (c, f"{where}/{kind}[{i}]", depth + 1)
                for i, c in reversed(list(enumerate(item["children"])))
            )
    built: list[Node] = []
    for item, kind in reversed(entries):
        if kind == "leaf":
            built.append(Leaf(str(item["name"]), item.get("type")))
            continue
        n = len(item["children"])
        nodes = tuple(built.pop() for _ in range(n))
        if kind == "sequential":
            built.append(Sequential(nodes))
        elif kind == "parallel":
            built.append(Parallel(nodes))
        else:
            probs = item.get("probabilities")
            built.append(
                Alternative(nodes, None if probs is None else tuple(float(p) for p in probs))
            )
    return built[0]


def task_to_dict(task: Task) -> dict[str, Any]:
    """The task as plain data: ``{"name", "root", ["metadata"]}`` (see the README)."""
    d: dict[str, Any] = {"name": task.name, "root": _node_to_dict(task.root)}
    if task.metadata:
        d["metadata"] = dict(task.metadata)
    return d


def task_from_dict(d: Mapping[str, Any]) -> Task:
    """Builds and validates a task from :func:`task_to_dict`'s layout."""
    if not isinstance(d, Mapping) or "root" not in d:
        raise HTMError("a task file must be a mapping with a 'root' node (and a 'name')")
    root = _node_from_dict(d["root"], "root")
    return Task(str(d.get("name", "task")), root, metadata=dict(d.get("metadata") or {}))


def _is_yaml(path: Path) -> bool:
    return path.suffix.lower() in (".yaml", ".yml")


_MAX_FILE_DEPTH = 2 * MAX_DEPTH + 8  # a tree level is two containers: a mapping, its children


def _file_path(parts: list[Any]) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else f"/{p}"
    return out.lstrip("/")


def _nesting_error(text: str, path: Path) -> HTMError | None:
    """Finds where a task file nests too deeply, from the YAML event stream (YAML is a superset
    of JSON here; the event parser is iterative, unlike the loaders), or None if it does not.

    The tree depth counts the ``children`` lists on the way; the file depth every container."""
    import yaml

    # Each frame: [is_mapping, name in the parent, expecting a key, next key / next index].
    stack: list[list[Any]] = []
    starts = yaml.MappingStartEvent | yaml.SequenceStartEvent
    try:
        for ev in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(ev, yaml.MappingEndEvent | yaml.SequenceEndEvent):
                stack.pop()
                continue
            if not isinstance(ev, yaml.ScalarEvent | yaml.AliasEvent | starts):
                continue
            name: Any = None
            if stack:
                top = stack[-1]
                if top[0] and top[2]:  # a mapping key
                    top[2] = False
                    top[3] = ev.value if isinstance(ev, yaml.ScalarEvent) else "?"
                    if not isinstance(ev, starts):
                        continue
                    name = "?"
                elif top[0]:
                    top[2] = True
                    name = top[3]
                else:
                    name = top[3]
                    top[3] += 1
            if isinstance(ev, starts):
                stack.append([isinstance(ev, yaml.MappingStartEvent), name, True, 0])
                names = [f[1] for f in stack[1:]]
                # A container below MAX_DEPTH `children` lists (other than such a list) lies
                # inside a node deeper than MAX_DEPTH.
                tree = sum(1 for n in names if n == "children")
                deep_node = tree >= MAX_DEPTH and names[-1] != "children"
                if deep_node or len(stack) > _MAX_FILE_DEPTH:
                    where = _short_path(_file_path(names))
                    mark = ev.start_mark
                    what = (f"task tree is nested more than {MAX_DEPTH} levels deep" if deep_node
                            else f"file is nested more than {_MAX_FILE_DEPTH} levels deep")
                    return HTMError(
                        f"{path}: line {mark.line + 1}, column {mark.column + 1}: {what}, at "
                        f"{where}; hrcjax accepts task trees of at most {MAX_DEPTH} levels "
                        "(hrcjax.tasks.htm.MAX_DEPTH)"
                    )
    except yaml.YAMLError:
        return None
    return None


def load_task(path: str | Path) -> Task:
    """Loads a task from a ``.json`` or ``.yaml``/``.yml`` file.

    Raises :class:`HTMError` naming the file for text that does not parse, and the place in
    the tree for a tree nested more than :data:`MAX_DEPTH` levels deep.
    """
    path = Path(path)
    text = path.read_text()
    if _is_yaml(path):
        import yaml

        too_deep = _nesting_error(text, path)
        if too_deep is not None:
            raise too_deep
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise HTMError(f"{path}: not valid YAML ({e})") from e
        except RecursionError:
            raise HTMError(f"{path}: the file is nested too deeply to parse") from None
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise HTMError(f"{path}: not valid JSON ({e})") from e
        except RecursionError:
            # The JSON parser recurses: find the place from the (iterative) event stream.
            too_deep = _nesting_error(text, path)
            raise too_deep or HTMError(
                f"{path}: the file is nested too deeply to parse; hrcjax accepts task trees "
                f"of at most {MAX_DEPTH} levels"
            ) from None
    try:
        return task_from_dict(data)
    except HTMError as e:
        raise HTMError(f"{path}: {e}") from None


def save_task(task: Task, path: str | Path) -> None:
    """Saves a task as JSON, or YAML when the file name ends in ``.yaml``/``.yml`` (atomically)."""
    path = Path(path)
    data = task_to_dict(task)
    from hrcjax.io.atomic import atomic_write  # lazy: hrcjax.io reads task files itself

    if _is_yaml(path):
        import yaml

        atomic_write(path, yaml.safe_dump(data, sort_keys=False))
    else:
        atomic_write(path, json.dumps(data, indent=2) + "\n")
