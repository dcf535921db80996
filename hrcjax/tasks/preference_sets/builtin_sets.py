"""The thesis's built-in behaviour sets and preference sets, and the one resolver of a
preference-set argument (an object, a built-in name or a file's path).

Preference sets (by :func:`get_preferences`): ``user1`` (Table 4.1), ``user2`` (Table 4.2),
``SB`` and ``SB'`` (Table 4.3, sets 1 and 2; ``SB`` is the main set of Sec 4.2 and Ch 5), and
``joint`` (the (robot, human) pairs of Table 5.2), over the leaves of the built-in chair tasks
(:mod:`hrcjax.tasks.builtin`, which re-exports these names). :func:`resolve_preferences` is
what every public function that takes a preference set passes it through.
"""

from __future__ import annotations

import os
from pathlib import Path

from hrcjax.tasks.preference_sets.files import load_preferences
from hrcjax.tasks.preference_sets.sets import JointPreferenceSet, PositionRule, PreferenceSet

__all__ = ["BEHAVIOURS_SEC41", "BEHAVIOURS_SEC42", "HUMAN_ACTIONS", "PREFERENCE_NAMES",
           "ROBOT_ACTIONS", "PreferencesLike", "gather_leaf", "get_preferences",
           "resolve_preferences"]

BEHAVIOURS_SEC41: tuple[str, ...] = (
    "bring back brackets",
    "bring front brackets",
    "bring dowel",
    "bring screwdriver",
    "hold",
    "bring seat",
    "bring back",
)
"""The 7 supportive behaviours of Sec 4.1 (Tables 4.1, 4.2)."""

BEHAVIOURS_SEC42: tuple[str, ...] = (
    "bring back bracket",
    "bring front bracket",
    "bring top bracket",
    "bring dowel",
    "bring long dowel",
    "bring seat",
    "bring back",
    "bring screwdriver",
    "hold",
    "no action",
)
"""The 10 supportive behaviours of Sec 4.2 (Table 4.3), "no action" included."""

_SHARED_ACTIONS = BEHAVIOURS_SEC42[:8]
ROBOT_ACTIONS: tuple[str, ...] = (*_SHARED_ACTIONS, "hold", "no action")
"""Ch 5 robot actions: the 8 shared ones, plus hold and no action (robot only)."""
HUMAN_ACTIONS: tuple[str, ...] = (*_SHARED_ACTIONS, "no action")
"""Ch 5 human actions: the 8 shared ones plus no action."""

_LEGS = (1, 2, 3, 4)


def gather_leaf(k: int) -> str:
    """The name of the chair's leaf "gather parts leg ``k``"."""
    return f"gather parts leg {k}"


def _bracket(k: int) -> str:
    return "front bracket" if k in (1, 2) else "back bracket"



_GATHERS = tuple(gather_leaf(k) for k in _LEGS)


def _user1() -> PreferenceSet:
    labels: dict[str, tuple[str, ...]] = {}
    for k in _LEGS:
        labels[gather_leaf(k)] = (f"bring {_bracket(k)}s", "bring dowel")
        labels[f"assemble leg {k}"] = ("hold",)
    labels.update({"gather parts seat": ("bring seat",), "gather parts back": ("bring back",),
                   "assemble seat": (), "assemble back": ()})
    rules = (PositionRule(("bring screwdriver",), _GATHERS, _GATHERS, rank=1),)
    return PreferenceSet("user1", BEHAVIOURS_SEC41, labels, rules)


def _user2() -> PreferenceSet:
    labels: dict[str, tuple[str, ...]] = {
        gather_leaf(1): ("bring front brackets", "bring dowel"),
        gather_leaf(2): (),
        gather_leaf(3): ("bring dowel",),
        gather_leaf(4): ("bring back brackets", "bring dowel"),
        **{f"assemble leg {k}": ("hold",) for k in _LEGS},
        "gather parts seat": ("bring seat",),
        "gather parts back": ("bring back",),
        "assemble seat": (),
        "assemble back": (),
    }
    rules = (
        PositionRule(("bring screwdriver",), _GATHERS, _GATHERS, rank=3),
        PositionRule(("bring back brackets",), ("assemble leg 4",), _GATHERS, rank=2,
                     ref=gather_leaf(4)),
    )
    return PreferenceSet("user2", BEHAVIOURS_SEC41, labels, rules)


def _sb_base() -> dict[str, tuple[str, ...]]:
    return {
        **{gather_leaf(k): (f"bring {_bracket(k)}", "bring dowel") for k in _LEGS},
        "gather parts seat": ("bring seat",),
        "assemble seat": ("hold",),
        "gather parts back left": ("bring top bracket", "bring dowel"),
        "gather parts back right": ("bring top bracket", "bring dowel"),
        "gather parts back top": ("bring back", "bring long dowel"),
        "assemble back": ("hold",),
    }


def _sb() -> PreferenceSet:
    rules = (PositionRule(("bring screwdriver",), _GATHERS, _GATHERS, rank=3),)
    return PreferenceSet("SB", BEHAVIOURS_SEC42, _sb_base(), rules, no_action="no action")


def _sb_prime() -> PreferenceSet:
    labels = _sb_base()
    labels.update({"gather parts back top": ("bring back", "bring long dowel", "hold"),
                   "assemble seat": (), "assemble back": ()})
    rules = (
        PositionRule(("bring screwdriver",), _GATHERS, _GATHERS, rank=1),
        PositionRule(("hold",), _GATHERS, _GATHERS, rank=4),
    )
    return PreferenceSet("SB'", BEHAVIOURS_SEC42, labels, rules, no_action="no action")


def _joint() -> JointPreferenceSet:
    none = "no action"
    pairs = {
        gather_leaf(1): (("bring front bracket", "bring dowel"),),
        gather_leaf(2): (("bring front bracket", "bring dowel"),),
        gather_leaf(3): (("bring dowel", none), (none, "bring screwdriver"),
                     ("bring back bracket", none)),
        gather_leaf(4): (("bring dowel", none), ("bring back bracket", none)),
        "gather parts seat": (("bring seat", none),),
        "assemble seat": (("hold", none),),
        "gather parts back right": (("bring dowel", "bring top bracket"),),
        "gather parts back left": (("bring top bracket", "bring dowel"),),
        "gather parts back top": (("bring long dowel", "bring back"),),
        "assemble back": ((none, none),),
    }
    return JointPreferenceSet("joint", ROBOT_ACTIONS, HUMAN_ACTIONS, pairs)


_PREF_BUILDERS = {"user1": _user1, "user2": _user2, "SB": _sb, "SB'": _sb_prime,
                  "joint": _joint}
PREFERENCE_NAMES: tuple[str, ...] = tuple(_PREF_BUILDERS)
_PREF_ALIASES = {"user 1": "user1", "user 2": "user2", "sb": "SB", "sb'": "SB'",
                 "SB_prime": "SB'", "sb_prime": "SB'", "table5.2": "joint"}


def get_preferences(name: str) -> PreferenceSet | JointPreferenceSet:
    """A built-in preference set by name (see the module docstring), or a file's path."""
    key = _PREF_ALIASES.get(name, name)
    if key in _PREF_BUILDERS:
        return _PREF_BUILDERS[key]()
    if Path(name).suffix.lower() in (".json", ".yaml", ".yml") and Path(name).exists():
        return load_preferences(name)
    raise KeyError(
        f"unknown preference set {name!r}; built-in sets: {', '.join(PREFERENCE_NAMES)}"
    )


PreferencesLike = PreferenceSet | JointPreferenceSet | str | os.PathLike
"""What a preference-set argument accepts: a (joint) preference set, a built-in name or a
preference file's path."""

_SUFFIXES = (".json", ".yaml", ".yml")


def resolve_preferences(prefs: PreferencesLike, *,
                        argument: str = "prefs") -> PreferenceSet | JointPreferenceSet:
    """A preference set from a :class:`PreferenceSet` / :class:`JointPreferenceSet`, a
    built-in name (:data:`PREFERENCE_NAMES` and its aliases) or a preference file's path
    (``.json``, ``.yaml``, ``.yml``). ``argument``: the name the errors give it.

    Raises:
        TypeError: ``prefs`` is none of these.
        ValueError: a string that is neither a built-in name nor an existing file (or a file
            that is not a valid preference set: the message names the file).
    """
    if isinstance(prefs, PreferenceSet | JointPreferenceSet):
        return prefs
    if isinstance(prefs, os.PathLike):
        prefs = os.fspath(prefs)
    if not isinstance(prefs, str):
        raise TypeError(f"{argument} must be a PreferenceSet, a JointPreferenceSet, a built-in "
                        f"preference-set name or a preference file's path, got "
                        f"{type(prefs).__name__}")
    if os.path.isfile(prefs):
        return load_preferences(prefs)
    try:
        return get_preferences(prefs)
    except KeyError:
        where = ("no such file" if prefs.lower().endswith(_SUFFIXES)
                 else f"built-in sets: {', '.join(PREFERENCE_NAMES)}")
        raise ValueError(f"{argument}={prefs!r} is neither a built-in preference set nor an "
                         f"existing preference file ({where})") from None
