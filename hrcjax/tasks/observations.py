"""Observation generators: noisy leaf signatures (Sec 4.1) and object presence (Sec 4.2).

Every observation sequence of a trajectory with ``T`` leaves has ``T+1`` rows: row 0
is the all-zero "before the task" observation, row ``t`` is observed during leaf ``t``. Padded
steps (mask False) are all zero.

**Noisy signatures.** Each leaf *type* gets a probability vector ``p`` in ``[0, 1]^n`` (default
``n = 5``), drawn uniformly once per task instance from a ``signature_key``; every visit of the
leaf draws its features from Bernoulli(``p``). A type's vector is drawn from
``fold_in(signature_key, crc32(type name))``, so the same key gives the same signature to a leaf
type in every task that has it (the transfer experiments of Sec 4.1 rely on that).

**Object presence.** Binary, noise-free features from the objects brought into the workspace.
An :class:`ObjectModel` lists the object inventory (name -> how many exist), what each leaf
brings, which leaves need the robot to hold, and which objects also get a "brought at this
step" flag. Features, in order: for every object with ``c`` copies the ``c`` cumulative
thresholds "more than ``k`` brought" (``k = 0..c-1``), then "hold active", then one "brought at
this step" flag per flagged object. The chair's model gives 16 + 1 + 2 = 19 features.
In the chair no leaf *needs* the screwdriver (the robot brings it as a supportive behaviour),
so that feature stays 0 there; it is kept so the layout is the thesis's 19 features.

**Two readings of "presence of objects in the workspace"** (Sec 4.2; :func:`compile_objects`'s
``reading``):

- ``"cumulative"`` (default): an object once brought stays present for the rest of the task
  (an assembled seat is still in the workspace). Chapter 5, on the same task and features,
  relies on this: "if the current state s encodes our position after we have brought all the
  legs and the back, we know that the legs were executed first".
- ``"block"``: the objects of a finished sub-assembly leave the workspace after the leaf that
  finishes it (the model's ``leaves_workspace``: leaf -> objects that leave after it), so the
  counts restart within each block. Then no state records which block came first, which
  contradicts the Chapter 5 sentence; it is an option, not the default.

In the chair, "gather parts seat" when the back block came first and "gather parts back top"
when the legs came first give identical rows under the cumulative reading (every object
brought, no hold, no bracket brought at that step); a task file can add flags (e.g.
``"step_flags": [..., "seat", "back"]``) to tell them apart, at the cost of leaving the
thesis's 19 features.

A task file stores its object model under ``metadata["objects"]``::

    {"inventory": {"dowel": 6, ...}, "needs": {"gather parts leg 1": {"dowel": 1, ...}},
     "hold": ["assemble seat", ...], "step_flags": ["back bracket", "front bracket"],
     "leaves_workspace": {"assemble seat": {"dowel": 4, ...}, ...}}
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrcjax.tasks.htm import Task

__all__ = [
    "ObjectModel",
    "ObjectArrays",
    "OBJECT_READINGS",
    "object_model",
    "compile_objects",
    "object_feature_names",
    "object_observations",
    "draw_signatures",
    "signature_observations",
]


@dataclasses.dataclass(frozen=True)
class ObjectModel:
    """What each leaf brings into the workspace (see the module docstring)."""

    inventory: Mapping[str, int]
    needs: Mapping[str, Mapping[str, int]]
    hold: tuple[str, ...] = ()
    step_flags: tuple[str, ...] = ()
    leaves_workspace: Mapping[str, Mapping[str, int]] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "inventory", {str(k): int(v) for k, v in self.inventory.items()})
        object.__setattr__(
            self,
            "needs",
            {k: {str(o): int(c) for o, c in v.items()} for k, v in self.needs.items()},
        )
        object.__setattr__(self, "hold", tuple(self.hold))
        object.__setattr__(self, "step_flags", tuple(self.step_flags))
        object.__setattr__(
            self,
            "leaves_workspace",
            {k: {str(o): int(c) for o, c in v.items()} for k, v in self.leaves_workspace.items()},
        )
        for leaf, gone in self.leaves_workspace.items():
            for obj, c in gone.items():
                if obj not in self.inventory:
                    raise ValueError(f"leaves_workspace of {leaf!r} names unknown object {obj!r}")
                if c < 0:
                    raise ValueError(f"leaves_workspace of {leaf!r}: negative count of {obj!r}")
        for obj, cap in self.inventory.items():
            if cap < 1:
                raise ValueError(f"object {obj!r} must exist at least once, got {cap}")
        for leaf, need in self.needs.items():
            for obj, c in need.items():
                if obj not in self.inventory:
                    raise ValueError(f"leaf {leaf!r} needs unknown object {obj!r}")
                if c < 0:
                    raise ValueError(f"leaf {leaf!r} needs a negative count of {obj!r}")
        for obj in self.step_flags:
            if obj not in self.inventory:
                raise ValueError(f"step flag for unknown object {obj!r}")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ObjectModel:
        try:
            return cls(
                inventory=d["inventory"],
                needs=d["needs"],
                hold=tuple(d.get("hold", ())),
                step_flags=tuple(d.get("step_flags", ())),
                leaves_workspace=d.get("leaves_workspace", {}),
            )
        except KeyError as e:
            raise ValueError(f"object model has no {e.args[0]!r}") from None

    def to_dict(self) -> dict[str, Any]:
        return {
            "inventory": dict(self.inventory),
            "needs": {k: dict(v) for k, v in self.needs.items()},
            "hold": list(self.hold),
            "step_flags": list(self.step_flags),
            **({"leaves_workspace": {k: dict(v) for k, v in self.leaves_workspace.items()}}
               if self.leaves_workspace else {}),
        }


def object_model(task: Task) -> ObjectModel:
    """The task's object model, from ``task.metadata["objects"]``."""
    d = task.metadata.get("objects") if task.metadata else None
    if d is None:
        raise ValueError(
            f"task {task.name!r} has no object model (metadata['objects']); object-presence "
            "observations need one"
        )
    return d if isinstance(d, ObjectModel) else ObjectModel.from_dict(d)


class ObjectArrays(struct.PyTreeNode):
    """An :class:`ObjectModel` compiled against a task. ``O`` objects, ``D`` features."""

    needs: jax.Array  # (L, O) float32: copies of each object a leaf brings
    hold: jax.Array  # (L,) float32
    thresholds: jax.Array  # (D_cum, 2) int32: (object, k) of each "more than k" feature
    flags: jax.Array  # (F,) int32 object index of each "brought at this step" flag
    removes: jax.Array  # (L, O) float32: copies that leave the workspace after each leaf


OBJECT_READINGS = ("cumulative", "block")


def compile_objects(model: ObjectModel, task: Task, reading: str = "cumulative") -> ObjectArrays:
    """Arrays of ``model`` over ``task``'s leaves; unknown leaves raise.

    Args:
        model: the object model. task: the task whose leaves it names.
        reading: ``"cumulative"`` (default: objects stay once brought; ``leaves_workspace`` is
            ignored) or ``"block"`` (objects in ``model.leaves_workspace`` leave after their
            leaf; see the module docstring).
    """
    if reading not in OBJECT_READINGS:
        raise ValueError(f"reading must be one of {OBJECT_READINGS}, got {reading!r}")
    if reading == "block" and not model.leaves_workspace:
        raise ValueError("the 'block' reading needs the object model's leaves_workspace")
    named = set(model.needs) | set(model.hold) | set(model.leaves_workspace)
    unknown = sorted(named - set(task.leaf_names))
    if unknown:
        raise ValueError(f"object model names leaves task {task.name!r} lacks: {unknown}")
    objs = list(model.inventory)
    oi = {o: i for i, o in enumerate(objs)}
    needs = np.zeros((task.num_leaves, len(objs)), np.float32)
    for leaf, need in model.needs.items():
        for obj, c in need.items():
            needs[task.leaf_index(leaf), oi[obj]] = c
    hold = np.zeros(task.num_leaves, np.float32)
    for leaf in model.hold:
        hold[task.leaf_index(leaf)] = 1.0
    removes = np.zeros((task.num_leaves, len(objs)), np.float32)
    if reading == "block":
        for leaf, gone in model.leaves_workspace.items():
            for obj, c in gone.items():
                removes[task.leaf_index(leaf), oi[obj]] = c
    thresholds = [(oi[o], k) for o in objs for k in range(model.inventory[o])]
    return ObjectArrays(
        needs=jnp.asarray(needs),
        hold=jnp.asarray(hold),
        thresholds=jnp.asarray(np.array(thresholds, np.int32).reshape(-1, 2)),
        flags=jnp.asarray(np.array([oi[o] for o in model.step_flags], np.int32)),
        removes=jnp.asarray(removes),
    )


def object_feature_names(model: ObjectModel) -> list[str]:
    """Names of the object-presence features, in order."""
    names = [f"{o} >{k}" for o, c in model.inventory.items() for k in range(c)]
    names.append("hold active")
    names += [f"{o} brought now" for o in model.step_flags]
    return names


def _objects_one(arrays: ObjectArrays, leaves: jax.Array, valid: jax.Array) -> jax.Array:
    L = arrays.needs.shape[0]
    idx = jnp.clip(leaves, 0, L - 1)
    v = valid.astype(jnp.float32)[:, None]
    brought = arrays.needs[idx] * v  # (T, O)
    gone = arrays.removes[idx] * v
    # Objects leave after their leaf: at row t the removals of leaves 1..t-1 apply.
    counts = jnp.cumsum(brought, axis=0) - (jnp.cumsum(gone, axis=0) - gone)
    cum = counts[:, arrays.thresholds[:, 0]] > arrays.thresholds[:, 1]
    hold = arrays.hold[idx][:, None] * v
    now = brought[:, arrays.flags] > 0
    rows = jnp.concatenate([cum.astype(jnp.float32), hold, now.astype(jnp.float32)], axis=1)
    rows = rows * v
    return jnp.concatenate([jnp.zeros((1, rows.shape[1]), rows.dtype), rows], axis=0)


@jax.jit
def object_observations(arrays: ObjectArrays, leaves: jax.Array, mask: jax.Array) -> jax.Array:
    """Object-presence observations of a batch of trajectories.

    Args:
        arrays: :func:`compile_objects` output; leaves: int ``(N, T)``; mask: bool ``(N, T)``.

    Returns:
        float32 ``(N, T+1, D)`` of 0/1, row 0 all zero.
    """
    return jax.vmap(_objects_one, in_axes=(None, 0, 0))(arrays, leaves, mask)


def _type_seed(name: str) -> int:
    return zlib.crc32(name.encode("utf-8")) & 0x7FFFFFFF


def draw_signatures(key: jax.Array, leaf_types: Sequence[str], num_features: int = 5) -> jax.Array:
    """Signature probability vectors, one per entry of ``leaf_types``.

    Args:
        key: the task instance's signature key.
        leaf_types: ``(L,)`` type names (``task.leaf_types``); equal names get equal vectors,
            in this and in any other task drawn with the same key.
        num_features: ``n`` (static).

    Returns:
        float32 ``(L, n)`` uniform in ``[0, 1)``.
    """
    if num_features < 1:
        raise ValueError(f"num_features must be >= 1, got {num_features}")
    seeds = jnp.asarray([_type_seed(t) for t in leaf_types], dtype=jnp.uint32)
    keys = jax.vmap(lambda s: jax.random.fold_in(key, s))(seeds)
    return jax.vmap(lambda k: jax.random.uniform(k, (num_features,)))(keys)


@jax.jit
def signature_observations(
    key: jax.Array, signatures: jax.Array, leaves: jax.Array, mask: jax.Array
) -> jax.Array:
    """Noisy-signature observations of a batch of trajectories.

    Args:
        key: noise key (each trajectory and step gets its own draw).
        signatures: float ``(L, n)`` from :func:`draw_signatures`.
        leaves: int ``(N, T)``; mask: bool ``(N, T)``.

    Returns:
        float32 ``(N, T+1, n)`` of 0/1, row 0 and padded rows all zero.
    """
    L = signatures.shape[0]
    p = signatures[jnp.clip(leaves, 0, L - 1)]  # (N, T, n)
    draws = jax.random.bernoulli(key, p).astype(jnp.float32) * mask[..., None]
    zero = jnp.zeros((leaves.shape[0], 1, signatures.shape[1]), jnp.float32)
    return jnp.concatenate([zero, draws], axis=1)
