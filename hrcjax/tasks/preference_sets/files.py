"""Preference-set files: plain data, JSON and YAML (layout in :mod:`hrcjax.tasks.preference_sets`).

Reading names the file in every error; writing is atomic (:func:`hrcjax.io.atomic.atomic_write`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from hrcjax.io.atomic import atomic_write
from hrcjax.io.documents import DocumentError, describe_value, load_document
from hrcjax.tasks.preference_sets.sets import JointPreferenceSet, PositionRule, PreferenceSet

__all__ = ["PreferenceFileError", "preferences_to_dict", "preferences_from_dict",
           "load_preferences", "save_preferences"]

def preferences_to_dict(prefs: PreferenceSet | JointPreferenceSet) -> dict[str, Any]:
    """Plain-data form of a preference set (the file layout in the module docstring)."""
    if isinstance(prefs, JointPreferenceSet):
        return {
            "name": prefs.name,
            "kind": "joint",
            "robot_actions": list(prefs.robot_actions),
            "human_actions": list(prefs.human_actions),
            "no_action_robot": prefs.no_action_robot,
            "no_action_human": prefs.no_action_human,
            "pairs": {k: [list(p) for p in v] for k, v in prefs.pairs.items()},
        }
    return {
        "name": prefs.name,
        "kind": "labels",
        "behaviours": list(prefs.behaviours),
        "no_action": prefs.no_action,
        "labels": {k: list(v) for k, v in prefs.labels.items()},
        "rules": [
            {"add": list(r.add), "at": list(r.at), "group": list(r.group), "rank": r.rank,
             "ref": r.ref}
            for r in prefs.rules
        ],
    }


class PreferenceFileError(ValueError):
    """A preference file (or mapping) refused; the message names the file and the key."""


_LABEL_KEYS = ("name", "kind", "behaviours", "no_action", "labels", "rules")
_JOINT_KEYS = ("name", "kind", "robot_actions", "human_actions", "no_action_robot",
               "no_action_human", "pairs")
_RULE_KEYS = ("add", "at", "group", "rank", "ref")




def _keys(d: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    for k in d:
        if k not in allowed:
            raise PreferenceFileError(f"{where}unknown key {k!r}; allowed keys: "
                                      f"{', '.join(allowed)}")


def _need(d: Mapping[str, Any], key: str, what: str) -> Any:
    if key not in d:
        raise PreferenceFileError(f"{what} file has no {key!r}")
    return d[key]


def _string(x: Any, what: str, optional: bool = False) -> str | None:
    if x is None and optional:
        return None
    if not isinstance(x, str):
        raise PreferenceFileError(f"{what} must be a string, got {describe_value(x)}")
    return x


def _names(x: Any, what: str) -> tuple[str, ...]:
    if isinstance(x, str) or not isinstance(x, Sequence):
        raise PreferenceFileError(f"{what} must be a list of names, got {describe_value(x)}")
    return tuple(_string(v, f"{what}[{i}]") for i, v in enumerate(x))


def _table(x: Any, what: str) -> Mapping[str, Any]:
    if not isinstance(x, Mapping):
        raise PreferenceFileError(f"{what} must be a mapping of leaf names, got "
                                  f"{describe_value(x)}")
    for k in x:
        _string(k, f"a key of {what}")
    return x


def _pair(x: Any, what: str) -> tuple[str, str]:
    if isinstance(x, str) or not isinstance(x, Sequence) or len(x) != 2:
        raise PreferenceFileError(f"{what} must be a [robot action, human action] pair, got "
                                  f"{describe_value(x)}")
    return (_string(x[0], f"{what}[0]"), _string(x[1], f"{what}[1]"))


def _rule(r: Any, i: int) -> PositionRule:
    where = f"rules[{i}]"
    if not isinstance(r, Mapping):
        raise PreferenceFileError(f"{where} must be a mapping, got {describe_value(r)}")
    _keys(r, _RULE_KEYS, f"{where}: ")
    for k in ("add", "at", "group", "rank"):
        if k not in r:
            raise PreferenceFileError(f"rule {i} has no {k!r}")
    rank = r["rank"]
    if isinstance(rank, bool) or not isinstance(rank, int):
        raise PreferenceFileError(f"{where}.rank must be an integer >= 1, got "
                                  f"{describe_value(rank)}")
    return PositionRule(add=_names(r["add"], f"{where}.add"), at=_names(r["at"], f"{where}.at"),
                        group=_names(r["group"], f"{where}.group"), rank=rank,
                        ref=_string(r.get("ref"), f"{where}.ref", optional=True))


def preferences_from_dict(d: Mapping[str, Any]) -> PreferenceSet | JointPreferenceSet:
    """Builds and validates a preference set from :func:`preferences_to_dict`'s layout.

    Strict: unknown keys are refused, and every value must have its type (names are strings,
    ``rank`` an integer); nothing is converted.

    Raises:
        PreferenceFileError: (a ``ValueError``) naming the key.
    """
    if not isinstance(d, Mapping):
        raise PreferenceFileError("a preference file must hold a mapping")
    kind = d.get("kind", "labels")
    name = _string(d.get("name", "preferences"), "name")
    if kind == "joint":
        _keys(d, _JOINT_KEYS, "")
        pairs = _table(_need(d, "pairs", "joint preference"), "pairs")
        try:
            return JointPreferenceSet(
                name=name,
                robot_actions=_names(_need(d, "robot_actions", "joint preference"),
                                     "robot_actions"),
                human_actions=_names(_need(d, "human_actions", "joint preference"),
                                     "human_actions"),
                pairs={k: tuple(_pair(p, f"pairs[{k!r}][{j}]") for j, p in
                                enumerate(_names_list(v, f"pairs[{k!r}]")))
                       for k, v in pairs.items()},
                no_action_robot=_string(d.get("no_action_robot", "no action"),
                                        "no_action_robot"),
                no_action_human=_string(d.get("no_action_human", "no action"),
                                        "no_action_human"),
            )
        except PreferenceFileError:
            raise
        except (ValueError, TypeError, KeyError) as e:
            raise PreferenceFileError(_message(e)) from None
    if kind != "labels":
        raise PreferenceFileError(f"unknown preference kind {kind!r}; expected 'labels' or "
                                  "'joint'")
    _keys(d, _LABEL_KEYS, "")
    raw_rules = d.get("rules")
    if raw_rules is not None and (isinstance(raw_rules, str | Mapping)
                                  or not isinstance(raw_rules, Sequence)):
        raise PreferenceFileError(f"rules must be a list, got {describe_value(raw_rules)}")
    try:
        rules = tuple(_rule(r, i) for i, r in enumerate(raw_rules or []))
        labels = _table(_need(d, "labels", "preference"), "labels")
        return PreferenceSet(
            name=name,
            behaviours=_names(_need(d, "behaviours", "preference"), "behaviours"),
            labels={k: _names(v, f"labels of {k!r}") for k, v in labels.items()},
            rules=rules,
            no_action=_string(d.get("no_action"), "no_action", optional=True),
        )
    except PreferenceFileError:
        raise
    except (ValueError, TypeError, KeyError) as e:
        raise PreferenceFileError(_message(e)) from None


def _names_list(x: Any, what: str) -> Sequence[Any]:
    if isinstance(x, str | Mapping) or not isinstance(x, Sequence):
        raise PreferenceFileError(f"{what} must be a list of pairs, got {describe_value(x)}")
    return x


def _message(e: Exception) -> str:
    text = e.args[0] if isinstance(e, KeyError) and e.args else str(e)
    return " ".join(str(text).split())


def load_preferences(path: str | Path) -> PreferenceSet | JointPreferenceSet:
    """Loads a preference set from ``.json`` or ``.yaml``/``.yml``, strictly
    (:mod:`hrcjax.io.documents`: UTF-8, no duplicate keys, no YAML anchors or aliases, a
    nesting limit; unknown keys and values of the wrong type refused).

    Raises:
        PreferenceFileError: (a ``ValueError``) naming the file, and the line or key.
        FileNotFoundError: no such file.
    """
    path = Path(path)
    try:
        data = load_document(path, str(path))
    except DocumentError as e:
        raise PreferenceFileError(str(e)) from None
    try:
        return preferences_from_dict(data)
    except PreferenceFileError as e:
        raise PreferenceFileError(f"{path}: {e}") from None


def save_preferences(prefs: PreferenceSet | JointPreferenceSet, path: str | Path) -> None:
    """Saves a preference set as JSON (YAML for ``.yaml``/``.yml``), atomically."""
    path = Path(path)
    data = preferences_to_dict(prefs)
    if path.suffix.lower() in (".yaml", ".yml"):
        atomic_write(path, yaml.safe_dump(data, sort_keys=False))
    else:
        atomic_write(path, json.dumps(data, indent=2) + "\n")
