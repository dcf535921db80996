"""The one configuration system of the reproductions and sweeps.

Every configuration is a frozen dataclass whose ``validate()`` refuses impossible values with
:func:`check` (an :class:`InvalidField` naming the field). Values reach a field from a config
file (:mod:`hrcjax.experiments.sweeps`) or a command-line / Python option
(:mod:`hrcjax.experiments.runner`) through :func:`coerce`, which checks them against the
field's type annotation. Both report problems as a :class:`ConfigError` whose message reads
``<source>: <key>: <problem>`` -- the file and the dotted key, or ``reproduce <experiment>``
and the option.

This module imports only the standard library, so that ``hrcjax reproduce --help`` and option
errors cost no JAX import.
"""

from __future__ import annotations

import math
import os
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["CoerceError", "ConfigError", "InvalidField", "check", "coerce", "describe_type",
           "show_value"]


class ConfigError(ValueError):
    """A configuration refused before any work: ``f"{source}: {key}: {problem}"``.

    Attributes:
        source: where the configuration came from (a config file as given, or
            ``reproduce <experiment>`` for options).
        key: the offending key (a dotted path in a file, ``option NAME`` for an option).
        problem: what is wrong, and what is allowed.
    """

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source, self.key, self.problem = source, key, problem
        super().__init__(f"{source}: {key}: {problem}")


class InvalidField(ValueError):
    """Raised by a config's ``validate()`` for an impossible value of one field:
    ``f"{field}: {problem}"``, after ``f"{owner}: "`` when the config has a name."""

    def __init__(self, field: str, problem: str, owner: str = "") -> None:
        self.field, self.problem, self.owner = field, problem, owner
        super().__init__(f"{owner}: {field}: {problem}" if owner else f"{field}: {problem}")


def check(ok: bool, field: str, problem: str, owner: str = "") -> None:
    """Raises :class:`InvalidField` ``(field, problem, owner)`` unless ``ok`` (for
    ``validate()``; ``owner``: the config's name, if it has one)."""
    if not ok:
        raise InvalidField(field, problem, owner)


class CoerceError(TypeError):
    """A value that does not match a type annotation; ``expected`` describes the type."""

    def __init__(self, expected: str) -> None:
        self.expected = expected
        super().__init__(expected)

    def problem(self, value: Any) -> str:
        """The refusal of ``value`` in words: ``expected <type>, got <value>``."""
        return f"expected {self.expected}, got {show_value(value)}"


_WORDS = {bool: "true or false", int: "an integer", float: "a number", str: "a string",
          type(None): "null"}


def describe_type(tp: Any) -> str:
    """The type annotation ``tp`` in words (``int | None`` -> ``"an integer or null"``)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(describe_type(a) for a in args)
    if tp in _WORDS:
        return _WORDS[tp]
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of ({describe_type(args[0])})"
        return f"a list of {len(args)} values"
    if origin is dict or tp is dict:
        return "a mapping"
    if tp is Any:
        return "any value"
    return getattr(tp, "__name__", str(tp))


def show_value(value: Any) -> str:
    """A value's kind and a short repr, for messages (``"a string ('2')"``, ``"null"``)."""
    kind = {bool: "a boolean", str: "a string", int: "an integer", float: "a number",
            type(None): "null", list: "a list", tuple: "a list", dict: "a mapping"}.get(
                type(value))
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return f"{kind or type(value).__name__} ({shown})" if kind != "null" else "null"


def coerce(value: Any, tp: Any) -> Any:
    """``value`` as a value of the annotation ``tp``, or :class:`CoerceError`.

    Lists become tuples, integers floats (never booleans either), paths strings; a float must
    be finite. Dataclass and other class annotations accept instances of that class.
    """
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for alt in args:
            if alt is type(None):
                continue
            try:
                return coerce(value, alt)
            except CoerceError:
                continue
        raise CoerceError(describe_type(tp))
    if tp is type(None):
        if value is None:
            return None
        raise CoerceError(describe_type(tp))
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise CoerceError(describe_type(tp))
    if tp is int:
        if isinstance(value, bool) or not hasattr(value, "__index__"):
            raise CoerceError(describe_type(tp))
        return int(value.__index__())
    if tp is float:
        if isinstance(value, bool | str | bytes) or not hasattr(value, "__float__"):
            raise CoerceError(describe_type(tp))
        x = float(value)
        if not math.isfinite(x):
            raise CoerceError("a finite number")
        return x
    if tp is str:
        if isinstance(value, str):
            return value
        if isinstance(value, os.PathLike):
            return os.fspath(value)
        raise CoerceError(describe_type(tp))
    if origin is tuple:
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise CoerceError(describe_type(tp))
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0]) for v in value)
        if len(args) != len(value):
            raise CoerceError(describe_type(tp))
        return tuple(coerce(v, a) for v, a in zip(value, args, strict=True))
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise CoerceError(describe_type(tp))
        return dict(value)
    if isinstance(origin or tp, type) and isinstance(value, origin or tp):
        return value
    raise CoerceError(describe_type(tp))
