"""Strict reading of the JSON and YAML files a user gives hrcjax (task, preference and sweep
files, a model's ``metadata.json``). Infrastructure; it implements no thesis section.

What a strict read refuses, with a :class:`DocumentError` (a ``ValueError``) that names the
file and the line (syntax, encoding) or the key path (content):

- text that is not UTF-8 (a byte-order mark is fine), naming the line of the first bad byte;
- a file larger than :data:`MAX_FILE_BYTES`;
- JSON syntax errors, duplicate keys, ``NaN`` / ``Infinity`` and numbers that overflow to
  infinity (a JSON number is finite);
- YAML anchors and aliases (``&name`` / ``*name``): a few lines of them expand to billions of
  nodes (an "alias bomb"), and no hrcjax file needs them; duplicate keys;
- containers nested more than ``max_depth`` levels (default :data:`MAX_NESTING`), refused
  before any recursive code sees them.

YAML is read with PyYAML's safe loader (no Python objects), with ``1e-3`` read as a number
(YAML 1.2; YAML 1.1 reads an exponent without a dot as a string).
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

__all__ = ["DocumentError", "MAX_FILE_BYTES", "MAX_NESTING", "StrictLoader", "check_nesting",
           "describe_value",
           "load_document", "parse_json", "parse_yaml", "read_text"]

MAX_NESTING = 64
"""Deepest nesting of lists / mappings accepted by default (hrcjax's files are a few levels
deep; a task tree is allowed more, :data:`hrcjax.tasks.htm.MAX_DEPTH`)."""

MAX_FILE_BYTES = 64 * 2**20
"""Largest JSON / YAML file read (64 MiB)."""


class DocumentError(ValueError):
    """A JSON / YAML file refused: ``"<file>: <where>: <problem>"``.

    Attributes:
        source: the file as the user named it. where: ``line N`` or a key path (``""`` for
            the whole file). problem: what is wrong.
    """

    def __init__(self, source: str, where: str, problem: str) -> None:
        self.source, self.where, self.problem = str(source), where, problem
        super().__init__(f"{source}: {where}: {problem}" if where else f"{source}: {problem}")


def describe_value(x: Any) -> str:
    """How a parsed value reads in a refusal (``a string '1'``, ``true``, ``null``, ``3``)."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, str):
        return f"a string {x!r}"
    if x is None:
        return "null"
    if isinstance(x, Mapping):
        return "a mapping"
    if isinstance(x, list | tuple):
        return "a list"
    return repr(x)


def read_text(path: str | os.PathLike[str], source: str | None = None,
              max_bytes: int = MAX_FILE_BYTES) -> str:
    """The text of a UTF-8 file (a leading byte-order mark dropped).

    Raises:
        FileNotFoundError or OSError: the file cannot be opened (the message names it).
        DocumentError: larger than ``max_bytes``, or not UTF-8 (naming the line).
    """
    p = Path(path)
    src = str(p) if source is None else source
    with open(p, "rb") as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise DocumentError(src, "", f"larger than {max_bytes} bytes; hrcjax reads JSON / YAML "
                            "files of at most that size")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise DocumentError(src, f"line {line}", f"not UTF-8 text (byte 0x{data[e.start]:02x} "
                            f"at column {col}); save the file as UTF-8") from None


def check_nesting(data: Any, max_depth: int) -> str | None:
    """The key path of the first container nested deeper than ``max_depth`` in parsed data,
    or None. Iterative (no recursion)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 1)]
    while stack:
        item, where, depth = stack.pop()
        if isinstance(item, dict):
            children = [(v, f"{where}.{k}" if where else str(k)) for k, v in item.items()]
        elif isinstance(item, list):
            children = [(v, f"{where}[{i}]") for i, v in enumerate(item)]
        else:
            continue
        if depth > max_depth:
            return where or "<document>"
        stack.extend((v, w, depth + 1) for v, w in children)
    return None


_JSON_TOKENS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


def _json_depth_line(text: str, max_depth: int) -> int | None:
    """The line where JSON text first opens more than ``max_depth`` containers (best effort)."""
    depth = 0
    for m in _JSON_TOKENS.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > max_depth:
                return text.count("\n", 0, m.start()) + 1
        elif c in "]}":
            depth -= 1
    return None


class _Refused(ValueError):
    def __init__(self, problem: str) -> None:
        super().__init__(problem)
        self.problem = problem


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _Refused(f"key {k!r} is given twice in one object")
        out[k] = v
    return out


def _constant(name: str) -> Any:
    raise _Refused(f"{name} is not a JSON number; numbers must be finite")


def _float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise _Refused(f"the number {text} is too large (not a finite float)")
    return x


def parse_json(text: str, source: str, *, max_depth: int = MAX_NESTING) -> Any:
    """Parses JSON text strictly (see the module docstring).

    Raises:
        DocumentError: naming ``source`` and the line, or the key path of a too-deep container.
    """
    try:
        data = json.loads(text, object_pairs_hook=_pairs, parse_constant=_constant,
                          parse_float=_float)
    except json.JSONDecodeError as e:
        raise DocumentError(source, f"line {e.lineno}",
                            f"not valid JSON: {e.msg} (column {e.colno})") from None
    except _Refused as e:
        raise DocumentError(source, "", e.problem) from None
    except RecursionError:
        line = _json_depth_line(text, max_depth)
        raise DocumentError(source, f"line {line}" if line else "",
                            f"nested more than {max_depth} levels deep") from None
    where = check_nesting(data, max_depth)
    if where is not None:
        line = _json_depth_line(text, max_depth)
        raise DocumentError(source, f"line {line}" if line else where,
                            f"nested more than {max_depth} levels deep, at {where}")
    return data


class StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing anchors, aliases and duplicate keys, limiting nesting to
    ``max_depth`` while composing, and reading ``1e-3`` as a number."""

    max_depth = MAX_NESTING

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        ev = self.peek_event()
        if isinstance(ev, yaml.AliasEvent):
            raise yaml.composer.ComposerError(
                None, None, f"found alias *{ev.anchor}: YAML anchors and aliases are not "
                "accepted in hrcjax files (write the value out)", ev.start_mark)
        anchor = getattr(ev, "anchor", None)
        if anchor is not None:
            raise yaml.composer.ComposerError(
                None, None, f"found anchor &{anchor}: YAML anchors and aliases are not "
                "accepted in hrcjax files (write the value out)", ev.start_mark)
        if not isinstance(ev, yaml.MappingStartEvent | yaml.SequenceStartEvent):
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > self.max_depth:
                raise yaml.composer.ComposerError(
                    None, None, f"nested more than {self.max_depth} levels deep",
                    ev.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: yaml.Node, deep: bool = False) -> dict:
        if isinstance(node, yaml.MappingNode):
            seen: set[Any] = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    dup = key in seen
                except TypeError:  # unhashable: the base class reports it
                    continue
                if dup:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark,
                        f"found duplicate key {key!r}", key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def parse_yaml(text: str, source: str, *, max_depth: int = MAX_NESTING) -> Any:
    """Parses YAML text strictly (see the module docstring).

    Raises:
        DocumentError: naming ``source`` and the line and column of the problem.
    """
    loader = type("_Strict", (StrictLoader,), {"max_depth": max_depth})
    try:
        return yaml.load(text, Loader=loader)  # a SafeLoader subclass: no arbitrary objects
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        problem = " ".join(str(e.problem or e.context or e).split())
        if mark is None:
            raise DocumentError(source, "", f"not valid YAML: {problem}") from None
        raise DocumentError(source, f"line {mark.line + 1}",
                            f"not valid YAML: {problem} (column {mark.column + 1})") from None
    except yaml.YAMLError as e:
        raise DocumentError(source, "", f"not valid YAML: {' '.join(str(e).split())}") from None
    except RecursionError:
        raise DocumentError(source, "", f"nested more than {max_depth} levels deep") from None


def load_document(path: str | os.PathLike[str], source: str | None = None, *,
                  max_depth: int = MAX_NESTING) -> Any:
    """Reads and strictly parses a ``.json`` file, or YAML (``.yaml`` / ``.yml``)."""
    p = Path(path)
    src = str(p) if source is None else source
    text = read_text(p, src)
    if p.suffix.lower() in (".yaml", ".yml"):
        return parse_yaml(text, src, max_depth=max_depth)
    return parse_json(text, src, max_depth=max_depth)
