"""The HTM node types and :class:`Task`: a validated, immutable tree of subtasks.

The thesis's tasks (Figs 4.4, 4.7, 4.11; the Ch 5 environment) are such trees. A :class:`Leaf`
is an atomic subtask; a :class:`Sequential` node runs its children in order, a
:class:`Parallel` node runs every child to completion in any order without interleaving, an
:class:`Alternative` node runs exactly one child, chosen with the given probabilities.

Validation is iterative and refuses a tree deeper than :data:`MAX_DEPTH` with an
:class:`HTMError` naming the path into the tree, so the recursive helpers of this package stay
far from Python's recursion limit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from typing import Any

__all__ = [
    "Leaf",
    "Sequential",
    "Parallel",
    "Alternative",
    "Node",
    "Task",
    "HTMError",
    "MAX_DEPTH",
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
            brings into the workspace, see :mod:`hrcjax.tasks.observations`); left out of
            the task's equality, hash and repr.

    Tasks are immutable and hashable, so they can be static arguments of jitted functions.
    """

    name: str
    root: Node
    leaf_names: tuple[str, ...] = dataclasses.field(init=False)
    leaf_types: tuple[str, ...] = dataclasses.field(init=False)
    # Neither compared, hashed nor in the repr: a Task is a static argument of jitted
    # functions, and user metadata of any size must cost nothing there.
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict, compare=False,
                                                    repr=False)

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
