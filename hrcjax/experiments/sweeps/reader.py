"""Reading config files: YAML/JSON documents and the checks that name file and key.

:func:`read_document` parses a ``.json`` / ``.yaml`` / ``.yml`` file with the strict reading
of :mod:`hrcjax.io.documents` (no duplicate keys, anchors or aliases, finite numbers, a nesting
limit); a :class:`Reader` checks each value's type and range and loads the
task and preference files a config names. Every problem raises :class:`SweepConfigError`, whose
message reads ``<file>: <key>: <problem>`` with the key as a dotted path
(``evaluations[1].label_counts``, ``algorithms[0].alpha``, ``em.iters``).
"""

from __future__ import annotations

import difflib
import os
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

from hrcjax.experiments.configuration import CoerceError, ConfigError, coerce, show_value
from hrcjax.io.documents import DocumentError, parse_json, parse_yaml
from hrcjax.tasks import PREFERENCE_NAMES, TASK_NAMES, get_preferences, get_task

__all__ = ["NAME_RE", "SUFFIXES", "Reader", "SweepConfigError", "join_key", "read_document",
           "show_value"]

SUFFIXES = (".json", ".yaml", ".yml")
NAME_RE = re.compile(r"[A-Za-z0-9_.'-]+")


class SweepConfigError(ConfigError):
    """A sweep config refused before any work: ``f"{file}: {key}: {problem}"``.

    Attributes:
        file: the config file as given (``"<example>"`` for :func:`example`'s configs).
        key: the offending key as a dotted path (``evaluations[1].label_counts``); ``line N``
            for text that does not parse, ``<document>`` for the file as a whole.
        problem: what is wrong, and what is allowed.
    """

    def __init__(self, file: str, key: str, problem: str) -> None:
        self.file = file
        super().__init__(file, key, problem)



def read_document(path: Path, source: str) -> Any:
    """The parsed document of a .json/.yaml/.yml config file, or :class:`SweepConfigError`
    naming ``source`` (and the line of a syntax error)."""
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise SweepConfigError(source, "<document>", f"a sweep config must be a .json, .yaml or "
                               f".yml file, got suffix {path.suffix!r}")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SweepConfigError(source, "<document>", "no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SweepConfigError(source, "<document>", f"cannot be read ({e})") from None
    try:
        return parse_json(text, source) if suffix == ".json" else parse_yaml(text, source)
    except DocumentError as e:  # io.documents' strict reading: the file's line, or the document
        raise SweepConfigError(source, e.where or "<document>", e.problem) from None


class Reader:
    """Type and value checks that raise :class:`SweepConfigError` for one config file
    (``source``; task and preference files resolve against ``base_dir``)."""

    def __init__(self, source: str, base_dir: Path) -> None:
        self.source = source
        self.base_dir = base_dir
        self._tasks: dict[str, Any] = {}
        self._prefs: dict[str, Any] = {}

    def fail(self, key: str, problem: str) -> NoReturn:
        raise SweepConfigError(self.source, key, problem)

    # ---- structure

    def mapping(self, value: Any, key: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            self.fail(key, f"expected a mapping, got {show_value(value)}")
        return value

    def keys(self, m: Mapping[Any, Any], allowed: Sequence[str], where: str) -> None:
        for k in m:
            if not isinstance(k, str) or k not in allowed:
                hint = difflib.get_close_matches(str(k), allowed, n=1)
                near = f" (did you mean {hint[0]!r}?)" if hint else ""
                self.fail(join_key(where, str(k)),
                          f"unknown key{near}; allowed keys: {', '.join(sorted(allowed))}")

    def require(self, m: Mapping[str, Any], k: str, where: str, what: str = "") -> Any:
        if k not in m:
            self.fail(join_key(where, k), f"missing required key{what}")
        return m[k]

    # ---- scalars

    def typed(self, value: Any, key: str, tp: Any) -> Any:
        """``value`` as a value of the annotation ``tp``
        (:func:`hrcjax.experiments.configuration.coerce`), or a refusal naming ``key``."""
        try:
            return coerce(value, tp)
        except CoerceError as e:
            self.fail(key, e.problem(value))

    def integer(self, value: Any, key: str, lo: int | None = None,
                hi: int | None = None) -> int:
        return self._in_range(self.typed(value, key, int), key, lo, hi)

    def optional_integer(self, value: Any, key: str, lo: int, hi: int | None = None
                         ) -> int | None:
        value = self.typed(value, key, int | None)
        return None if value is None else self._in_range(value, key, lo, hi)

    def _in_range(self, value: int, key: str, lo: int | None, hi: int | None) -> int:
        if lo is not None and value < lo:
            self.fail(key, f"must be >= {lo}" + (f" and <= {hi}" if hi is not None else "")
                      + f", got {value}")
        if hi is not None and value > hi:
            self.fail(key, f"must be <= {hi}, got {value}")
        return value

    def number(self, value: Any, key: str, lo: float | None = None,
               positive: bool = False) -> float:
        x = self.typed(value, key, float)
        if positive and not x > 0:
            self.fail(key, f"must be > 0, got {value!r}")
        if lo is not None and x < lo:
            self.fail(key, f"must be >= {lo:g}, got {value!r}")
        return x

    def boolean(self, value: Any, key: str) -> bool:
        return self.typed(value, key, bool)

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):  # a path object is not a config file's value
            self.fail(key, f"expected a string, got {show_value(value)}")
        return value

    def choice(self, value: Any, key: str, allowed: Sequence[Any]) -> Any:
        if value not in allowed or isinstance(value, bool) != isinstance(allowed[0], bool):
            self.fail(key, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")
        return value

    def name(self, value: Any, key: str) -> str:
        s = self.string(value, key)
        if not NAME_RE.fullmatch(s) or set(s) == {"."}:
            self.fail(key, f"must be a file-safe name of letters, digits and _ . ' - "
                      f"(not only dots), got {s!r}")
        return s

    def int_list(self, value: Any, key: str, lo: int = 1, unique: bool = True
                 ) -> tuple[int, ...]:
        """A non-empty list of integers >= lo, distinct if ``unique`` (an integer: one item)."""
        if isinstance(value, int) and not isinstance(value, bool):
            value = [value]
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            self.fail(key, f"expected a list of integers, got {show_value(value)}")
        if not value:
            self.fail(key, "must not be empty")
        out = tuple(self.integer(v, f"{key}[{i}]", lo) for i, v in enumerate(value))
        dups = sorted({v for v in out if out.count(v) > 1})
        if unique and dups:
            self.fail(key, f"must not repeat values, got {dups} more than once")
        return out

    def str_list(self, value: Any, key: str) -> list[tuple[str, str]]:
        """``(value, key)`` of a string or of each string in a non-empty list."""
        if isinstance(value, str):
            return [(value, key)]
        if not isinstance(value, Sequence) or not value:
            self.fail(key, f"expected a name or a non-empty list of names, got {show_value(value)}")
        return [(self.string(v, f"{key}[{i}]"), f"{key}[{i}]") for i, v in enumerate(value)]

    # ---- tasks and preference sets

    def _reference(self, value: Any, key: str, what: str) -> str | None:
        """An absolute path if ``value`` names a file (None: a built-in name)."""
        s = self.string(value, key)
        if Path(s).suffix.lower() not in SUFFIXES:
            return None
        p = Path(os.path.expanduser(s))
        full = os.path.abspath(p if p.is_absolute() else self.base_dir / p)
        if not os.path.exists(full):
            self.fail(key, f"no such {what} file: {full}")
        if not os.path.isfile(full):
            self.fail(key, f"not a file: {full}")
        return full

    def _load(self, value: Any, key: str, what: str, kind: str, names: Sequence[str],
              get: Callable[[str], Any], cache: dict[str, Any]) -> tuple[str, Any]:
        """(built-in name or absolute path, the loaded object) of a task / preference set."""
        full = self._reference(value, key, what)
        if full is None:
            try:
                obj = get(value)
            except KeyError:
                self.fail(key, f"unknown {kind} {value!r}; built-in: {', '.join(names)}, or a "
                          ".json/.yaml/.yml file")
            return obj.name, obj  # the canonical name of an alias (task0 -> chair_simple)
        if full not in cache:
            try:
                cache[full] = get(full)
            except Exception as e:  # any loader failure is the file's problem
                self.fail(key, f"not a valid {what} file: {e}")
        return full, cache[full]

    def task(self, value: Any, key: str) -> tuple[str, Any]:
        """(built-in name or absolute path, the loaded task)."""
        return self._load(value, key, "task", "task", TASK_NAMES, get_task, self._tasks)

    def preferences(self, value: Any, key: str) -> tuple[str, Any]:
        """(built-in name or absolute path, the loaded preference set)."""
        return self._load(value, key, "preference", "preference set", PREFERENCE_NAMES,
                          get_preferences, self._prefs)


def join_key(where: str, k: str) -> str:
    """The dotted key path ``where.k`` (``k`` at top level)."""
    return f"{where}.{k}" if where else k
