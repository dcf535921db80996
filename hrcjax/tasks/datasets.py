"""One call that builds an experiment's dataset: trajectories, observations, labels, mask.

The training and test sets of thesis Ch 4 (Sec 4.1: 350 unlabelled trajectories, a few labelled
ones; Sec 4.2 likewise on the Fig 4.11 chair) come from here.

:func:`make_dataset` samples ``N`` trajectories of a task, generates their observations (noisy
signatures or object presence, :mod:`hrcjax.tasks.observations`) and the label matrices of a
preference set (:mod:`hrcjax.tasks.preference_sets`), all in one jitted call.
"""

from __future__ import annotations

import functools
from typing import Literal

import jax
import jax.numpy as jnp
from flax import struct

from hrcjax.tasks.htm import Task, sample_trajectories
from hrcjax.tasks.observations import (
    ObjectArrays,
    compile_objects,
    draw_signatures,
    object_model,
    object_observations,
    signature_observations,
)
from hrcjax.tasks.preference_sets import (
    PreferenceArrays,
    compile_preferences,
    label_matrix,
)
from hrcjax.tasks.resolve import PreferencesLike, TaskLike, resolve_preferences, resolve_task

__all__ = ["Dataset", "ObservationKind", "make_dataset", "generate_dataset"]

ObservationKind = Literal["signature", "objects"]


class Dataset(struct.PyTreeNode):
    """A batch of labelled trajectories. ``N`` trajectories, ``T = task.max_length`` leaves.

    Attributes:
        obs: float32 ``(N, T+1, D)`` 0/1 observations; row 0 all zero (before the task).
        labels: float32 ``(N, T+1, B)`` 0/1 supportive-behaviour labels; row 0 all zero.
        leaves: int32 ``(N, T)`` leaf indices, ``-1`` padded.
        mask: bool ``(N, T+1)``, True on valid observation rows (row 0 always).
        signatures: float32 ``(L, n)`` the signature vectors used (``(L, 0)`` for objects).
    """

    obs: jax.Array
    labels: jax.Array
    leaves: jax.Array
    mask: jax.Array
    signatures: jax.Array


@functools.partial(jax.jit, static_argnames=("task", "n", "kind", "num_features"))
def generate_dataset(
    key: jax.Array,
    sig_key: jax.Array,
    task: Task,
    n: int,
    kind: str,
    prefs: PreferenceArrays,
    objects: ObjectArrays | None,
    num_features: int = 5,
) -> Dataset:
    """The traceable core of :func:`make_dataset`, for use inside jitted / vmapped sweeps.

    It does no validation: ``prefs`` and ``objects`` come from
    :func:`hrcjax.tasks.preference_sets.compile_preferences` and
    :func:`hrcjax.tasks.observations.compile_objects`
    (``objects`` may be None for signatures). ``task``, ``n``, ``kind`` and ``num_features``
    are static.
    """
    k_traj, k_noise = jax.random.split(key)
    leaves, leaf_mask = sample_trajectories(k_traj, task, n)
    if kind == "signature":
        sig = draw_signatures(sig_key, task.leaf_types, num_features)
        obs = signature_observations(k_noise, sig, leaves, leaf_mask)
    else:
        sig = jnp.zeros((task.num_leaves, 0), jnp.float32)
        obs = object_observations(objects, leaves, leaf_mask)
    labels = label_matrix(prefs, leaves, leaf_mask)
    mask = jnp.concatenate([jnp.ones((n, 1), bool), leaf_mask], axis=1)
    return Dataset(obs=obs, labels=labels, leaves=leaves, mask=mask, signatures=sig)


def make_dataset(
    key: jax.Array,
    task: TaskLike,
    observation: ObservationKind,
    num_trajectories: int,
    preferences: PreferencesLike,
    *,
    signature_key: jax.Array | None = None,
    num_features: int = 5,
) -> Dataset:
    """Samples a labelled dataset for an experiment.

    Args:
        key: a ``jax.random`` key (trajectories and observation noise).
        task: the task (static: one compilation per task, size and observation kind): a
            :class:`Task`, a built-in name or a task file's path
            (:func:`hrcjax.tasks.resolve.resolve_task`).
        observation: ``"signature"`` (Sec 4.1, ``num_features`` noisy features) or
            ``"objects"`` (Sec 4.2, the task's object model).
        num_trajectories: ``N`` (static).
        preferences: the label preference set giving the labels, or its built-in name or
            file's path (:func:`hrcjax.tasks.resolve.resolve_preferences`).
        signature_key: key of the task instance's leaf signatures; pass the same key to
            datasets of different tasks to give shared leaves the same signature (transfer).
            Defaults to one derived from ``key``.
        num_features: ``n`` for signature observations (static).

    Returns:
        A :class:`Dataset` (shapes in its docstring).
    """
    if observation not in ("signature", "objects"):
        raise ValueError(f"observation must be 'signature' or 'objects', got {observation!r}")
    if not isinstance(num_trajectories, int) or num_trajectories < 1:
        raise ValueError(f"num_trajectories must be a positive integer, got {num_trajectories!r}")
    if num_features < 1:
        raise ValueError(f"num_features must be >= 1, got {num_features}")
    task = resolve_task(task)
    prefs = compile_preferences(resolve_preferences(preferences, argument="preferences"), task)
    objects = compile_objects(object_model(task), task) if observation == "objects" else None
    if signature_key is None:
        signature_key = jax.random.fold_in(key, 0x5167)
    return generate_dataset(
        key, signature_key, task, num_trajectories, observation, prefs, objects, num_features
    )
