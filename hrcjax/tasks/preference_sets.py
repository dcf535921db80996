"""Supportive-behaviour preference sets and the label matrices they give a trajectory.

A user's preferences say which supportive behaviours (bring a part, hold, ...) the robot should
offer while the human executes each leaf. They may depend on the leaf *and on its position in
the trajectory* ("bring the screwdriver when the third leg is gathered"), so a
:class:`PreferenceSet` is data plus position rules:

- ``labels``: leaf name -> behaviours always wanted at that leaf;
- ``rules``: :class:`PositionRule` s, each adding behaviours at some leaves when a leaf is the
  ``rank``-th of a group of leaves to be executed (the labelled leaf itself, or a named
  reference leaf that ran earlier);
- ``no_action``: optionally a behaviour that is on exactly when no other behaviour is (the
  Sec 4.2 set has "no action"; a ``\\emptyset`` in the thesis's tables is that behaviour alone).

:class:`JointPreferenceSet` is the Chapter 5 form: per leaf, a list of (robot action, human
action) pairs, one pair per time step (Table 5.2).

Label matrices follow the observation layout (SPEC §2): a trajectory of ``T`` leaves gives
``T+1`` rows; row 0 ("before the task") is all zero and is not a labelled step; row ``t`` holds
the behaviours wanted during leaf ``t``. All label functions are jittable and vmapped over
trajectories.

File format (JSON or YAML), see the README::

    {"name": "SB", "kind": "labels", "behaviours": [...], "no_action": "no action",
     "labels": {"gather parts leg 1": ["bring front bracket", "bring dowel"], ...},
     "rules": [{"add": ["bring screwdriver"], "at": [...legs...], "group": [...legs...],
                "rank": 3, "ref": null}]}
    {"name": "table 5.2", "kind": "joint", "robot_actions": [...], "human_actions": [...],
     "no_action_robot": "no action", "no_action_human": "no action",
     "pairs": {"gather parts leg 3": [["bring dowel", "no action"], ...], ...}}
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrcjax.tasks.htm import Task

__all__ = [
    "PositionRule",
    "PreferenceSet",
    "JointPreferenceSet",
    "PreferenceArrays",
    "compile_preferences",
    "label_matrix",
    "candidate_labels",
    "labels_to_names",
    "joint_pair_table",
    "preferences_to_dict",
    "preferences_from_dict",
    "load_preferences",
    "save_preferences",
]


@dataclasses.dataclass(frozen=True)
class PositionRule:
    """Adds behaviours at some leaves depending on execution order.

    The behaviours ``add`` are wanted at a leaf ``x`` in ``at`` when the leaf ``ref`` (``x``
    itself if ``ref`` is None) is the ``rank``-th (1-based) leaf of ``group`` to be executed.

    Examples (SPEC §3): user 1's "screwdriver at the first leg gathered" is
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


class PreferenceArrays(struct.PyTreeNode):
    """A :class:`PreferenceSet` compiled against one task (a pytree of arrays).

    Shapes: ``L`` leaves, ``B`` behaviours, ``R`` rules (at least one; unused rules are inert).
    """

    base: jax.Array  # (L, B) float32: behaviours always wanted at each leaf
    rule_add: jax.Array  # (R, B) float32
    rule_at: jax.Array  # (R, L) bool
    rule_group: jax.Array  # (R, L) bool
    rule_rank: jax.Array  # (R,) int32, 1-based; 0 disables the rule
    rule_ref: jax.Array  # (R,) int32 leaf index, -1 for "the labelled leaf itself"
    no_action: jax.Array  # (B,) float32 one-hot of the no-action behaviour (all zero if none)


def compile_preferences(
    prefs: PreferenceSet, task: Task, num_rules: int | None = None
) -> PreferenceArrays:
    """Turns ``prefs`` into arrays over ``task``'s leaves. Unknown leaf names raise.

    ``num_rules`` pads the rule arrays to that many rules (inert padding), so that preference
    sets with different rule counts share one compiled sweep.
    """
    if not isinstance(prefs, PreferenceSet):
        raise TypeError(f"expected a PreferenceSet, got {type(prefs).__name__}")
    unknown = sorted(prefs.leaves_named() - set(task.leaf_names))
    if unknown:
        raise ValueError(
            f"preference set {prefs.name!r} names leaves that task {task.name!r} does not "
            f"have: {unknown}"
        )
    L, B = task.num_leaves, prefs.num_behaviours
    bi = {b: i for i, b in enumerate(prefs.behaviours)}
    base = np.zeros((L, B), np.float32)
    for leaf, labs in prefs.labels.items():
        for b in labs:
            base[task.leaf_index(leaf), bi[b]] = 1.0
    if num_rules is not None and num_rules < len(prefs.rules):
        raise ValueError(f"num_rules={num_rules} is less than the set's {len(prefs.rules)} rules")
    R = max(1, len(prefs.rules), num_rules or 0)
    add = np.zeros((R, B), np.float32)
    at = np.zeros((R, L), bool)
    group = np.zeros((R, L), bool)
    rank = np.zeros(R, np.int32)
    ref = np.full(R, -1, np.int32)
    for r, rule in enumerate(prefs.rules):
        for b in rule.add:
            add[r, bi[b]] = 1.0
        at[r, [task.leaf_index(x) for x in rule.at]] = True
        group[r, [task.leaf_index(x) for x in rule.group]] = True
        rank[r] = rule.rank
        if rule.ref is not None:
            ref[r] = task.leaf_index(rule.ref)
    no_action = np.zeros(B, np.float32)
    if prefs.no_action is not None:
        no_action[bi[prefs.no_action]] = 1.0
    return PreferenceArrays(
        base=jnp.asarray(base),
        rule_add=jnp.asarray(add),
        rule_at=jnp.asarray(at),
        rule_group=jnp.asarray(group),
        rule_rank=jnp.asarray(rank),
        rule_ref=jnp.asarray(ref),
        no_action=jnp.asarray(no_action),
    )


_NEVER = jnp.iinfo(jnp.int32).max


def _leaf_labels(arrays: PreferenceArrays, pos: jax.Array) -> jax.Array:
    """Labels each leaf would carry given every leaf's execution position.

    ``pos``: (L,) int32 position of each leaf (``_NEVER`` if it is not executed). Returns (L, B).
    """
    L = pos.shape[0]
    present = pos < _NEVER
    earlier = pos[None, :] < pos[:, None]  # earlier[l, g]: g ran before l
    # rank[r, l]: 1 + number of group members that ran before l
    group = arrays.rule_group.astype(jnp.int32)
    rank = 1 + jnp.einsum("lg,rg->rl", earlier.astype(jnp.int32), group)
    in_rank = arrays.rule_group & present[None, :] & (rank == arrays.rule_rank[:, None])  # (R, L)
    ref = jnp.clip(arrays.rule_ref, 0, L - 1)
    ref_ok = jnp.take_along_axis(in_rank, ref[:, None], axis=1)  # (R, 1)
    cond = arrays.rule_at & jnp.where(arrays.rule_ref[:, None] >= 0, ref_ok, in_rank)
    labels = arrays.base + cond.astype(jnp.float32).T @ arrays.rule_add
    labels = jnp.minimum(labels, 1.0) * (1.0 - arrays.no_action)
    empty = labels.sum(axis=-1, keepdims=True) == 0
    return jnp.where(empty, arrays.no_action, labels)


def _positions(leaves: jax.Array, valid: jax.Array, num_leaves: int) -> jax.Array:
    T = leaves.shape[0]
    target = jnp.where(valid, leaves, num_leaves)
    return jnp.full(num_leaves, _NEVER, jnp.int32).at[target].set(
        jnp.arange(T, dtype=jnp.int32), mode="drop"
    )


def _label_one(arrays: PreferenceArrays, leaves: jax.Array, valid: jax.Array) -> jax.Array:
    L = arrays.base.shape[0]
    per_leaf = _leaf_labels(arrays, _positions(leaves, valid, L))
    rows = jnp.where(valid[:, None], per_leaf[jnp.clip(leaves, 0, L - 1)], 0.0)
    return jnp.concatenate([jnp.zeros((1, rows.shape[1]), rows.dtype), rows], axis=0)


@jax.jit
def label_matrix(arrays: PreferenceArrays, leaves: jax.Array, mask: jax.Array) -> jax.Array:
    """Label matrices of a batch of trajectories.

    Args:
        arrays: :func:`compile_preferences` output for the trajectories' task.
        leaves: int ``(N, T)`` leaf indices (``-1`` padding).
        mask: bool ``(N, T)``, True on valid steps.

    Returns:
        float32 ``(N, T+1, B)`` of 0/1: row 0 and padded rows all zero, row ``t`` the
        behaviours wanted during leaf ``t``.
    """
    return jax.vmap(_label_one, in_axes=(None, 0, 0))(arrays, leaves, mask)


def _candidates_one(arrays: PreferenceArrays, leaves: jax.Array, valid: jax.Array) -> jax.Array:
    L = arrays.base.shape[0]
    T = leaves.shape[0]
    full = _positions(leaves, valid, L)

    def at_step(t):
        prior = full < t
        def for_leaf(c):
            pos = jnp.where(prior, full, jnp.where(jnp.arange(L) == c, t, _NEVER))
            return _leaf_labels(arrays, pos)[c]
        return jax.vmap(for_leaf)(jnp.arange(L))

    return jax.vmap(at_step)(jnp.arange(T, dtype=jnp.int32))


@jax.jit
def candidate_labels(arrays: PreferenceArrays, leaves: jax.Array, mask: jax.Array) -> jax.Array:
    """Labels every leaf would get if it were executed at step ``t`` after the trajectory's
    first ``t`` leaves (for the parallel-tolerant error count, SPEC §4).

    Rules whose reference leaf has not run by step ``t`` do not fire.

    Args:
        arrays: compiled preferences; leaves: int ``(N, T)``; mask: bool ``(N, T)``.

    Returns:
        float32 ``(N, T, L, B)``: entry ``[n, t, l]`` is the label vector of leaf ``l`` at step
        ``t`` (0-based leaf step, i.e. observation row ``t+1``). Combine with
        :func:`hrcjax.tasks.htm.enabled_mask` to keep only the leaves the HTM allows there.
    """
    return jax.vmap(_candidates_one, in_axes=(None, 0, 0))(arrays, leaves, mask)


def labels_to_names(prefs: PreferenceSet, row: Any) -> list[str]:
    """The behaviour names that are on in one label row ``(B,)``."""
    row = np.asarray(row)
    return [b for b, v in zip(prefs.behaviours, row, strict=True) if v > 0.5]


def joint_pair_table(prefs: JointPreferenceSet, task: Task) -> tuple[np.ndarray, np.ndarray]:
    """Chapter 5 preferences as arrays over ``task``'s leaves.

    Returns:
        ``pairs``: int32 ``(L, P, 2)`` (robot action index, human action index) per leaf and
        step within the leaf, ``-1`` padded; ``counts``: int32 ``(L,)`` pairs per leaf. Leaves
        with no entry get one (no action, no action) pair.
    """
    unknown = sorted(set(prefs.pairs) - set(task.leaf_names))
    if unknown:
        raise ValueError(
            f"joint preference set {prefs.name!r} names leaves that task {task.name!r} does "
            f"not have: {unknown}"
        )
    ri = {a: i for i, a in enumerate(prefs.robot_actions)}
    hi = {a: i for i, a in enumerate(prefs.human_actions)}
    default = ((prefs.no_action_robot, prefs.no_action_human),)
    per_leaf = [prefs.pairs.get(name, default) for name in task.leaf_names]
    P = max(len(p) for p in per_leaf)
    table = np.full((task.num_leaves, P, 2), -1, np.int32)
    counts = np.zeros(task.num_leaves, np.int32)
    for leaf, ps in enumerate(per_leaf):
        counts[leaf] = len(ps)
        for k, (r, h) in enumerate(ps):
            table[leaf, k] = (ri[r], hi[h])
    return table, counts


# --------------------------------------------------------------------------------------------
# Files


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
            import yaml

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
    from hrcjax.io.atomic import atomic_write  # lazy: hrcjax.io reads preference files

    if path.suffix.lower() in (".yaml", ".yml"):
        import yaml

        atomic_write(path, yaml.safe_dump(data, sort_keys=False))
    else:
        atomic_write(path, json.dumps(data, indent=2) + "\n")
