"""Task files: an HTM as plain data, and its JSON / YAML files (format in ``docs/file_formats.md``).

Reading is iterative: a task file nested deeper than :data:`~hrcjax.tasks.htm.nodes.MAX_DEPTH`
tree levels (or too deep for the JSON / YAML parsers, which recurse) raises an
:class:`~hrcjax.tasks.htm.nodes.HTMError` naming the file, line and place in the tree.
Writing is atomic (:func:`hrcjax.io.atomic.atomic_write`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from hrcjax.io.atomic import atomic_write
from hrcjax.io.documents import DocumentError, describe_value, parse_json, parse_yaml, read_text
from hrcjax.tasks.htm.nodes import (
    MAX_DEPTH,
    Alternative,
    HTMError,
    Leaf,
    Node,
    Parallel,
    Sequential,
    Task,
    _short_path,
    _too_deep,
)

__all__ = ["task_to_dict", "task_from_dict", "load_task", "save_task"]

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


_LEAF_KEYS = ("kind", "name", "type")
_COMPOSITE_KEYS = {"sequential": ("kind", "children"), "parallel": ("kind", "children"),
                   "alternative": ("kind", "children", "probabilities")}
_TASK_KEYS = ("name", "root", "metadata")




def _check_entry(d: Any, path: str) -> str:
    """Checks one node mapping of a task file (keys, types); returns its canonical kind."""
    if not isinstance(d, Mapping):
        raise HTMError(f"node at {path} must be a mapping, got {type(d).__name__}")
    if "kind" not in d:
        raise HTMError(f"node at {path} has no 'kind' (one of leaf, sequential, parallel, "
                       "alternative)")
    if not isinstance(d["kind"], str):
        raise HTMError(f"node at {path}: 'kind' must be a string, got {describe_value(d['kind'])}")
    kind = _KIND_ALIASES.get(d["kind"].lower())
    if kind is None:
        raise HTMError(
            f"unknown node kind {d['kind']!r} at {path}; expected one of "
            "leaf, sequential, parallel, alternative"
        )
    allowed = _LEAF_KEYS if kind == "leaf" else _COMPOSITE_KEYS[kind]
    for k in d:
        if k not in allowed:
            why = (" (a leaf has no children)" if kind == "leaf" and k == "children" else "")
            raise HTMError(f"{kind} node at {path}: unknown key {k!r}{why}; allowed keys: "
                           f"{', '.join(allowed)}")
    if kind == "leaf":
        if "name" not in d:
            raise HTMError(f"leaf at {path} has no 'name'")
        if not isinstance(d["name"], str):
            raise HTMError(f"leaf at {path}: 'name' must be a string, got "
                           f"{describe_value(d['name'])}")
        if d.get("type") is not None and not isinstance(d["type"], str):
            raise HTMError(f"leaf at {path}: 'type' must be a string, got "
                           f"{describe_value(d['type'])}")
    elif not isinstance(d.get("children"), list):
        raise HTMError(f"{kind} node at {path} needs a list 'children'")
    if kind == "alternative" and d.get("probabilities") is not None:
        probs = d["probabilities"]
        if not isinstance(probs, list):
            raise HTMError(f"alternative node at {path}: 'probabilities' must be a list of "
                           f"numbers, got {describe_value(probs)}")
        for i, q in enumerate(probs):
            if isinstance(q, bool) or not isinstance(q, int | float):
                raise HTMError(f"alternative node at {path}: probabilities[{i}] must be a "
                               f"number, got {describe_value(q)}")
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
            built.append(Leaf(item["name"], item.get("type")))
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
    """The task as plain data: ``{"name", "root", ["metadata"]}`` (see ``docs/file_formats.md``)."""
    d: dict[str, Any] = {"name": task.name, "root": _node_to_dict(task.root)}
    if task.metadata:
        d["metadata"] = dict(task.metadata)
    return d


def task_from_dict(d: Mapping[str, Any]) -> Task:
    """Builds and validates a task from :func:`task_to_dict`'s layout."""
    if not isinstance(d, Mapping) or "root" not in d:
        raise HTMError("a task file must be a mapping with a 'root' node (and a 'name')")
    for k in d:
        if k not in _TASK_KEYS:
            raise HTMError(f"unknown key {k!r} at the top level; allowed keys: "
                           f"{', '.join(_TASK_KEYS)}")
    name = d.get("name", "task")
    if not isinstance(name, str):
        raise HTMError(f"'name' must be a string, got {describe_value(name)}")
    meta = d.get("metadata")
    if meta is not None and not isinstance(meta, Mapping):
        raise HTMError(f"'metadata' must be a mapping, got {describe_value(meta)}")
    root = _node_from_dict(d["root"], "root")
    return Task(name, root, metadata=dict(meta or {}))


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
    """Loads a task from a ``.json`` or ``.yaml``/``.yml`` file, strictly
    (:mod:`hrcjax.io.documents`: UTF-8, no duplicate keys, no YAML anchors or aliases, finite
    JSON numbers; unknown keys and values of the wrong type refused, not coerced).

    Raises :class:`HTMError` naming the file for text that does not parse or content that is
    not a task, and the place in the tree for a tree nested more than :data:`MAX_DEPTH` levels
    deep.
    """
    path = Path(path)
    try:
        text = read_text(path)
    except DocumentError as e:
        raise HTMError(str(e)) from None
    if _is_yaml(path):
        too_deep = _nesting_error(text, path)
        if too_deep is not None:
            raise too_deep
        try:
            data = parse_yaml(text, str(path), max_depth=_MAX_FILE_DEPTH)
        except DocumentError as e:
            raise HTMError(str(e)) from None
    else:
        try:
            data = parse_json(text, str(path), max_depth=_MAX_FILE_DEPTH)
        except DocumentError as e:
            if "nested more than" not in e.problem:
                raise HTMError(str(e)) from None
            # Too deep: find the place from the (iterative) YAML event stream.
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
    if _is_yaml(path):
        atomic_write(path, yaml.safe_dump(data, sort_keys=False))
    else:
        atomic_write(path, json.dumps(data, indent=2) + "\n")
