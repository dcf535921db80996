"""Preference sets as data: what one user wants, checked on construction.

:class:`PreferenceSet` (thesis Ch 4: behaviours per leaf plus :class:`PositionRule` s that depend
on execution order) and :class:`JointPreferenceSet` (Ch 5, Table 5.2: per leaf, one (robot
action, human action) pair per time step). Turning them into arrays over a task's leaves is
:mod:`hrcjax.tasks.preference_sets.labels`; their files are
:mod:`hrcjax.tasks.preference_sets.files`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

__all__ = ["PositionRule", "PreferenceSet", "JointPreferenceSet"]

@dataclasses.dataclass(frozen=True)
class PositionRule:
    """Adds behaviours at some leaves depending on execution order.

    The behaviours ``add`` are wanted at a leaf ``x`` in ``at`` when the leaf ``ref`` (``x``
    itself if ``ref`` is None) is the ``rank``-th (1-based) leaf of ``group`` to be executed.

    Examples: user 1's "screwdriver at the first leg gathered" is
    ``PositionRule(add=("bring screwdriver",), at=legs, group=legs, rank=1)``; user 2's "back
    brackets at assemble leg 4 when leg 4 is the second leg" is
    ``PositionRule(add=("bring back brackets",), at=("assemble leg 4",), group=legs, rank=2,
    ref="gather parts leg 4")``.
    """

    add: tuple[str, ...]
    at: tuple[str, ...]
    group: tuple[str, ...]
    rank: int
    ref: str | None = None

    def __post_init__(self) -> None:
        for f in ("add", "at", "group"):
            object.__setattr__(self, f, tuple(getattr(self, f)))
        if not isinstance(self.rank, int) or self.rank < 1:
            raise ValueError(f"PositionRule.rank must be an integer >= 1, got {self.rank!r}")
        if self.rank > len(self.group):
            raise ValueError(
                f"PositionRule.rank={self.rank} exceeds the group size {len(self.group)}"
            )
        if self.ref is not None and self.ref not in self.group:
            raise ValueError(f"PositionRule.ref {self.ref!r} is not in its group")
        if not self.add or not self.at or not self.group:
            raise ValueError("PositionRule needs non-empty 'add', 'at' and 'group'")


@dataclasses.dataclass(frozen=True)
class PreferenceSet:
    """One user's supportive-behaviour preferences (see the module docstring)."""

    name: str
    behaviours: tuple[str, ...]
    labels: Mapping[str, tuple[str, ...]]
    rules: tuple[PositionRule, ...] = ()
    no_action: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "behaviours", tuple(self.behaviours))
        object.__setattr__(self, "labels", {k: tuple(v) for k, v in self.labels.items()})
        object.__setattr__(self, "rules", tuple(self.rules))
        if len(set(self.behaviours)) != len(self.behaviours):
            raise ValueError(f"preference set {self.name!r} lists a behaviour twice")
        known = set(self.behaviours)
        if self.no_action is not None and self.no_action not in known:
            raise ValueError(f"no_action {self.no_action!r} is not one of the behaviours")
        for leaf, labs in self.labels.items():
            for b in labs:
                if b not in known:
                    raise ValueError(
                        f"preference set {self.name!r}: unknown behaviour {b!r} at leaf {leaf!r}"
                    )
                if b == self.no_action:
                    raise ValueError(
                        f"preference set {self.name!r}: {b!r} is set automatically when a "
                        "step has no other behaviour; leave the leaf's list empty instead"
                    )
        for r in self.rules:
            for b in r.add:
                if b not in known:
                    raise ValueError(f"preference set {self.name!r}: rule adds unknown {b!r}")

    @property
    def num_behaviours(self) -> int:
        return len(self.behaviours)

    def leaves_named(self) -> set[str]:
        names = set(self.labels)
        for r in self.rules:
            names |= set(r.at) | set(r.group)
        return names


@dataclasses.dataclass(frozen=True)
class JointPreferenceSet:
    """Chapter 5 preferences: per leaf, (robot action, human action) pairs, one per time step."""

    name: str
    robot_actions: tuple[str, ...]
    human_actions: tuple[str, ...]
    pairs: Mapping[str, tuple[tuple[str, str], ...]]
    no_action_robot: str = "no action"
    no_action_human: str = "no action"

    def __post_init__(self) -> None:
        object.__setattr__(self, "robot_actions", tuple(self.robot_actions))
        object.__setattr__(self, "human_actions", tuple(self.human_actions))
        object.__setattr__(
            self,
            "pairs",
            {k: tuple((str(r), str(h)) for r, h in v) for k, v in self.pairs.items()},
        )
        if self.no_action_robot not in self.robot_actions:
            raise ValueError(f"{self.no_action_robot!r} is not a robot action")
        if self.no_action_human not in self.human_actions:
            raise ValueError(f"{self.no_action_human!r} is not a human action")
        for leaf, ps in self.pairs.items():
            if len(ps) == 0:
                raise ValueError(f"joint preference set {self.name!r}: leaf {leaf!r} has no pair")
            for r, h in ps:
                if r not in self.robot_actions:
                    raise ValueError(f"leaf {leaf!r}: unknown robot action {r!r}")
                if h not in self.human_actions:
                    raise ValueError(f"leaf {leaf!r}: unknown human action {h!r}")
