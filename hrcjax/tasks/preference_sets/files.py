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
from hrcjax.tasks.preference_sets.sets import JointPreferenceSet, PositionRule, PreferenceSet

__all__ = ["preferences_to_dict", "preferences_from_dict", "load_preferences", "save_preferences"]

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


def _need(d: Mapping[str, Any], key: str, what: str) -> Any:
    if key not in d:
        raise ValueError(f"{what} file has no {key!r}")
    return d[key]


def _names(x: Any, what: str) -> tuple[str, ...]:
    if isinstance(x, str) or not isinstance(x, Sequence):
        raise ValueError(f"{what} must be a list of names, got {x!r}")
    return tuple(str(v) for v in x)


def preferences_from_dict(d: Mapping[str, Any]) -> PreferenceSet | JointPreferenceSet:
    """Builds and validates a preference set from :func:`preferences_to_dict`'s layout."""
    if not isinstance(d, Mapping):
        raise ValueError("a preference file must hold a mapping")
    kind = d.get("kind", "labels")
    name = str(d.get("name", "preferences"))
    if kind == "joint":
        return JointPreferenceSet(
            name=name,
            robot_actions=_names(_need(d, "robot_actions", "joint preference"), "robot_actions"),
            human_actions=_names(_need(d, "human_actions", "joint preference"), "human_actions"),
            pairs={k: tuple(tuple(p) for p in v)
                   for k, v in _need(d, "pairs", "joint preference").items()},
            no_action_robot=d.get("no_action_robot", "no action"),
            no_action_human=d.get("no_action_human", "no action"),
        )
    if kind != "labels":
        raise ValueError(f"unknown preference kind {kind!r}; expected 'labels' or 'joint'")
    rules = []
    for i, r in enumerate(d.get("rules") or []):
        try:
            rules.append(PositionRule(add=_names(r["add"], "rule 'add'"),
                                      at=_names(r["at"], "rule 'at'"),
                                      group=_names(r["group"], "rule 'group'"),
                                      rank=int(r["rank"]), ref=r.get("ref")))
        except KeyError as e:
            raise ValueError(f"rule {i} has no {e.args[0]!r}") from None
    return PreferenceSet(
        name=name,
        behaviours=_names(_need(d, "behaviours", "preference"), "behaviours"),
        labels={k: _names(v, f"labels of {k!r}")
                for k, v in _need(d, "labels", "preference").items()},
        rules=tuple(rules),
        no_action=d.get("no_action"),
    )


def load_preferences(path: str | Path) -> PreferenceSet | JointPreferenceSet:
    """Loads a preference set from ``.json`` or ``.yaml``/``.yml``.

    Raises ``ValueError`` naming the file for text that does not parse, a file nested too
    deeply for the parsers (they recurse; a preference file is a few levels deep), or content
    that is not a valid preference set.
    """
    path = Path(path)
    text = path.read_text()
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            try:
                data = yaml.safe_load(text)
            except yaml.YAMLError as e:
                raise ValueError(f"{path}: not valid YAML ({e})") from None
        else:
            try:
                data = json.loads(text)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}: not valid JSON ({e})") from None
    except RecursionError:
        raise ValueError(f"{path}: the file is nested too deeply to parse") from None
    try:
        return preferences_from_dict(data)
    except RecursionError:
        raise ValueError(f"{path}: the file is nested too deeply") from None
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def save_preferences(prefs: PreferenceSet | JointPreferenceSet, path: str | Path) -> None:
    """Saves a preference set as JSON (YAML for ``.yaml``/``.yml``), atomically."""
    path = Path(path)
    data = preferences_to_dict(prefs)
    if path.suffix.lower() in (".yaml", ".yml"):
        atomic_write(path, yaml.safe_dump(data, sort_keys=False))
    else:
        atomic_write(path, json.dumps(data, indent=2) + "\n")
