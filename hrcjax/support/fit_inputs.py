"""Checks and normalisation of the arguments of :func:`hrcjax.support.model.fit_model` and
:func:`hrcjax.support.model.add_labelled` (thesis Secs 4.1.3-4.1.4: a model fitted to a user's
own recordings and labels).

Each check raises ``ValueError`` naming the argument (and, for data, the bad sequence, step and
feature or behaviour); traced inputs are checked by shape only. :func:`freeze_setting` and
:func:`key_setting` turn fit settings into the hashable, JSON-like values a
:class:`~hrcjax.support.model.SupportModel` keeps as static fields.

Shapes: N recordings, T steps, D features, B behaviours.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.hmm import checks
from hrcjax.tracing import is_concrete

Array = jax.Array
ArrayLike = Any

__all__ = [
    "RULES",
    "METHODS",
    "check_names",
    "check_rule",
    "check_labels",
    "check_labelled",
    "with_start_row",
    "freeze_setting",
    "key_setting",
]

RULES = ("single", "threshold")
"""The decision rules of a model (:mod:`hrcjax.support.decisions`)."""
METHODS = ("em", "sgd")
"""The fit methods of :func:`hrcjax.support.model.fit_model`."""


def check_names(names: Any, n: int, what: str, arg: str) -> tuple[str, ...]:
    """``n`` unique non-empty names for argument ``arg`` (default ``"{what} 0"``, ...).

    Args:
        names: a sequence of ``n`` strings, or None. n: how many the data have.
        what: what is named (``"feature"``, ``"behaviour"``). arg: the argument's name.
    """
    if names is None:
        return tuple(f"{what} {i}" for i in range(n))
    if isinstance(names, str):
        raise ValueError(f"{arg} must be a sequence of {n} names, got one string {names!r}")
    out = tuple(names)
    if len(out) != n:
        raise ValueError(f"{arg} has {len(out)} names but the data have {n} {what}s")
    for i, s in enumerate(out):
        if not isinstance(s, str) or not s:
            raise ValueError(f"{arg}[{i}] must be a non-empty string, got {s!r}")
    if len(set(out)) != n:
        dup = next(s for s in out if out.count(s) > 1)
        raise ValueError(f"{arg} must be unique; {dup!r} appears more than once")
    return out


def check_rule(rule: Any, threshold: Any, dt: Any, start_row: Any) -> tuple[str, float, int, bool]:
    """``(rule, threshold, dt, start_row)`` checked: a rule of :data:`RULES`, a threshold in
    [0, 1], an integer ``dt >= 0`` and a bool ``start_row``."""
    if rule not in RULES:
        raise ValueError(f"rule must be 'single' or 'threshold', got {rule!r}")
    try:
        thr = float(threshold)
    except (TypeError, ValueError):
        raise ValueError(f"threshold must be a number in [0, 1], got {threshold!r}") from None
    if not 0.0 <= thr <= 1.0:
        raise ValueError(f"threshold must be a number in [0, 1], got {threshold!r}")
    if isinstance(dt, bool):
        raise ValueError(f"dt must be an integer >= 0, got {dt!r}")
    dt = checks.check_int(dt, "dt", 0)
    if not isinstance(start_row, bool | np.bool_):
        raise ValueError(f"start_row must be True or False, got {start_row!r}")
    return rule, thr, dt, bool(start_row)


def check_labels(
    labels: ArrayLike, shape: tuple[int, int, int], mask: Array, name: str = "labels"
) -> Array:
    """Labels (N, T, B) 0/1 at the valid steps of ``mask``; returns floats (0 at masked)."""
    n, t, _ = shape
    got = tuple(np.shape(labels))
    if len(got) != 3 or got[:2] != (n, t) or got[2] < 1:
        raise ValueError(
            f"{name} must have shape (N, T, B) = ({n}, {t}, B) with B >= 1 to match obs, got "
            f"{got}"
        )
    f = checks.float_dtype()
    if not is_concrete(labels, mask):
        return jnp.where(mask[..., None], labels, 0).astype(f)
    u = np.asarray(labels)
    if not (np.issubdtype(u.dtype, np.number) or u.dtype == bool):
        raise ValueError(f"{name} must be numeric, got dtype {u.dtype}")
    valid = np.broadcast_to(np.asarray(mask)[..., None], u.shape)
    bad = valid & (u != 0) & (u != 1)
    if np.any(bad):
        s, st, j = (int(i) for i in np.unravel_index(int(np.argmax(bad)), bad.shape))
        raise ValueError(
            f"{name} must be 0/1 at valid steps; sequence {s}, step {st}, behaviour {j} holds "
            f"{u[s, st, j]!r}"
        )
    return np.where(valid, u, 0).astype(f)


def check_labelled(labelled: ArrayLike | None, mask: Array) -> Array:
    """(N,) or (N, T) bool selector of labelled recordings / steps -> (N, T) mask."""
    if labelled is None:
        return mask
    shape = tuple(np.shape(labelled))
    n, t = mask.shape
    if shape == (n,):
        sel = labelled[:, None] if not is_concrete(labelled) else np.asarray(labelled)[:, None]
    elif shape == (n, t):
        sel = labelled
    else:
        raise ValueError(f"labelled must have shape (N,) = ({n},) or (N, T) = ({n}, {t}), got "
                         f"{shape}")
    if is_concrete(sel):
        s = np.asarray(sel)
        if s.dtype != bool and not np.all(np.isin(s, (0, 1))):
            raise ValueError("labelled must be boolean (or 0/1)")
        return np.asarray(mask) & s.astype(bool)
    return mask & sel.astype(bool)


def with_start_row(obs: Array, mask: Array, start_row: bool) -> tuple[Array, Array]:
    """``(obs (N, T+1, D), mask (N, T+1))`` with an all-zero, valid start row in front of
    every recording when ``start_row``, else ``(obs, mask)`` as they are."""
    if not start_row:
        return obs, mask
    xp = np if is_concrete(obs, mask) else jnp
    n, _, d = obs.shape
    return (xp.concatenate([xp.zeros((n, 1, d), obs.dtype), obs], axis=1),
            xp.concatenate([xp.ones((n, 1), bool), mask], axis=1))


def freeze_setting(value: Any) -> Any:
    """A hashable, JSON-like copy of a setting: None, bool, int, float and str as they are,
    NumPy scalars as Python ones, arrays, lists and tuples as nested tuples (a traced array:
    None), anything else (an optax optimizer) as its ``repr``."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int | float):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray | jax.Array | list | tuple):
        if isinstance(value, jax.Array) and not is_concrete(value):
            return None
        if isinstance(value, list | tuple):
            return tuple(freeze_setting(v) for v in value)
        return freeze_setting(np.asarray(value).tolist())
    return repr(value)


def key_setting(key: Any) -> Any:
    """A PRNG key as a tuple of ints (its key data) for the fit settings; None when traced."""
    if not is_concrete(key):
        return None
    if jnp.issubdtype(jnp.result_type(key), jax.dtypes.prng_key):
        key = jax.random.key_data(key)
    return tuple(int(x) for x in np.asarray(key).ravel())
