"""Choosing the number of hidden states K of the Bernoulli HMM without labels (thesis Sec 4.2.4).

The thesis picks K for the chair task (Fig 4.12) by a sweep that needs user labels: the error of
the supportive-behaviour predictions for K = 2, 4, ..., 256. A user with new recordings and no
labels yet needs a label-free choice. :func:`select_states` scores every candidate K by

* the **held-out log-likelihood per valid step**, by k-fold cross-validation over recordings
  (each recording is held out once; a model fitted by :func:`hrcjax.hmm.fit_em` on the other
  folds scores it), and
* the **BIC** of a model fitted on all recordings, ``-2 log L + p log S`` with ``p = (K - 1) +
  K (K - 1) + K D`` free parameters and S the number of valid steps (observations),

and returns the table and both choices. All fits of a group of candidates (every candidate x
every fold, plus the all-data fit) run as one vmapped, jitted call: candidates are padded to a
few compiled sizes with :func:`hrcjax.hmm.fit_em`'s inert ``padded_states`` (``buckets``), and a
fold is expressed by masking its recordings out of the training mask, so all folds share one
shape. The fit batch can be sharded over devices (``devices=``, :mod:`hrcjax.sharding`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.hmm import bernoulli, checks
from hrcjax.sharding import shard_runs

Array = jax.Array
ArrayLike = Any

__all__ = ["StateSelection", "DEFAULT_CANDIDATES", "DEFAULT_BUCKETS", "choose_states",
           "num_free_parameters", "select_states", "fits_impl", "fits_jit"]

#: Default candidate numbers of hidden states.
DEFAULT_CANDIDATES: tuple[int, ...] = (8, 16, 32, 64, 128, 256)

#: Default compiled sizes: a candidate K is fitted inside the smallest bucket >= K (K > 64 at
#: its own size). Padding a large K to the largest candidate would multiply its O(K^2) cost
#: (256^2 / 128^2 = 4x for K = 128), while K <= 64 cost little either way and each compilation
#: saved is worth several seconds (``benchmarks/bench_fit_sgd.py``, ``docs/hmm_fitting.md``).
DEFAULT_BUCKETS: tuple[int, ...] = (64,)

_EM_KWARGS = ("initial_pseudocount", "transition_pseudocount", "emission_pseudocount", "unroll")


class StateSelection(NamedTuple):
    """Result of :func:`select_states` (C candidates, F folds), candidates in ascending order.

    Attributes:
        candidates: (C,) int32 numbers of hidden states K.
        heldout_ll_per_step: (C,) mean over folds of the held-out log-likelihood per valid step
            (nats; higher is better).
        heldout_ll_folds: (C, F) held-out log-likelihood per valid step of each fold.
        bic: (C,) BIC of the all-data fit, ``-2 train_ll + num_params log S`` (lower is better).
        train_ll: (C,) total log-likelihood of all recordings under the all-data fit.
        num_params: (C,) free parameters ``(K - 1) + K (K - 1) + K D``.
        choice: the chosen K by held-out log-likelihood (``rule`` of :func:`select_states`).
        choice_bic: the K of lowest BIC (ties: the smaller K).
        heldout_se: (C,) standard error, over folds, of each candidate's per-step held-out
            log-likelihood *difference* to the best candidate (0 for the best itself), the
            yardstick of the one-standard-error rule.
        folds: (N,) int32 fold (0..F-1) of each recording.
    """

    candidates: Array
    heldout_ll_per_step: Array
    heldout_ll_folds: Array
    bic: Array
    train_ll: Array
    num_params: Array
    choice: Any
    choice_bic: Any
    heldout_se: Array
    folds: Array


def num_free_parameters(num_states: ArrayLike, num_features: int) -> Array:
    """Free parameters of a K-state, D-feature Bernoulli HMM: ``(K-1) + K(K-1) + K D``."""
    k = jnp.asarray(num_states)
    return (k - 1) + k * (k - 1) + k * num_features


def choose_states(heldout_ll_folds: ArrayLike, rule: str = "one_se") -> tuple[Array, Array]:
    """Index of the chosen candidate from a held-out table (the rule of :func:`select_states`).

    Args:
        heldout_ll_folds: (C, F) held-out log-likelihood per step, candidates ascending.
        rule: ``"one_se"`` (smallest candidate within one paired standard error of the best
            mean) or ``"max"`` (best mean); ties go to the lower index.

    Returns:
        ``(index, heldout_se)``: int32 scalar index into the candidates and (C,) paired s.e.
    """
    if rule not in ("one_se", "max"):
        raise ValueError(f"rule must be 'one_se' or 'max', got {rule!r}")
    held = jnp.asarray(heldout_ll_folds)
    if held.ndim != 2 or held.shape[1] < 2:
        raise ValueError(f"heldout_ll_folds must have shape (C, F) with F >= 2, got {held.shape}")
    mean = held.mean(-1)
    best = jnp.argmax(mean)
    diff = held - held[best][None]
    se = jnp.std(diff, axis=-1, ddof=1) / jnp.sqrt(jnp.asarray(held.shape[1], held.dtype))
    if rule == "max":
        return best.astype(jnp.int32), se
    # The first (smallest) candidate within one s.e. of the best; the best itself always is.
    return jnp.argmax(mean >= mean[best] - se).astype(jnp.int32), se


def fits_impl(
    batched: tuple[Array, Array, Array],
    obs: Array,
    mask: Array,
    prior: dict[str, Any],
    tol: Array,
    *,
    padded_states: int,
    num_iters: int,
    num_restarts: int,
) -> Array:
    """One vmapped batch of :func:`select_states`'s fits (its pure kernel, no checks).
    batched: keys (B,), K (B,) int32, train masks (B, N, T).

    Returns (B, N) log-likelihoods of every recording (full mask) under each fit.
    """

    def one(key: Array, k: Array, train_mask: Array) -> Array:
        fit = bernoulli.fit_em(key, obs, train_mask, k, num_iters=num_iters, tol=tol,
                               num_restarts=num_restarts, padded_states=padded_states, **prior)
        return bernoulli.log_likelihood(fit.params, obs, mask, num_states=k)

    return jax.vmap(one)(*batched)


#: :func:`fits_impl` compiled; :func:`select_states` calls it through this module attribute.
fits_jit = jax.jit(fits_impl, static_argnames=("padded_states", "num_iters", "num_restarts"))


def _folds_impl(
    key: Array, mask: Array, *, num_folds: int, num_candidates: int
) -> tuple[Array, Array, Array]:
    """Fold of each recording (N,), training masks (F + 1, N, T), fit keys (C, F + 1)."""
    n, f = mask.shape[0], num_folds
    k_fold, k_fit = jax.random.split(key)
    perm = jax.random.permutation(k_fold, n)
    fold_of = jnp.zeros((n,), jnp.int32).at[perm].set(jnp.arange(n, dtype=jnp.int32) % f)
    # Training masks: fold j leaves fold j out; the extra "fold" F keeps every recording.
    keep = fold_of[None, :] != jnp.arange(f + 1, dtype=jnp.int32)[:, None]  # (F + 1, N)
    train_masks = keep[:, :, None] & mask[None]
    return fold_of, train_masks, jax.random.split(k_fit, (num_candidates, f + 1))


_folds_jit = jax.jit(_folds_impl, static_argnames=("num_folds", "num_candidates"))


def _table_impl(
    ll_all: Array, fold_of: Array, mask: Array, ks: Array, *, num_features: int, rule: str
) -> StateSelection:
    """The table from per-recording log-likelihoods ll_all (C, F + 1, N) of every fit."""
    f = ll_all.shape[1] - 1
    dtype = ll_all.dtype
    steps = mask.sum(-1).astype(dtype)  # (N,)
    in_fold = fold_of[None, :] == jnp.arange(f, dtype=jnp.int32)[:, None]  # (F, N)
    fold_steps = jnp.maximum((in_fold * steps).sum(-1), 1.0)  # (F,)
    held = (ll_all[:, :f] * in_fold[None]).sum(-1) / fold_steps  # (C, F)
    train_ll = ll_all[:, f].sum(-1)
    p = num_free_parameters(ks, num_features)
    bic = -2.0 * train_ll + p.astype(dtype) * jnp.log(jnp.maximum(steps.sum(), 1.0))
    chosen, se = choose_states(held, rule)
    return StateSelection(ks, held.mean(-1), held, bic, train_ll, p, ks[chosen],
                          ks[jnp.argmin(bic)], se, fold_of)


_table_jit = jax.jit(_table_impl, static_argnames=("num_features", "rule"))


def _groups(candidates: Sequence[int], buckets: Sequence[int] | None) -> dict[int, list[int]]:
    """Padded size -> indices of the candidates fitted inside it."""
    out: dict[int, list[int]] = {}
    for i, k in enumerate(candidates):
        if buckets is None:
            size = max(candidates)
        else:
            fits = [b for b in buckets if b >= k]
            size = min(fits) if fits else k
        out.setdefault(size, []).append(i)
    return out


def _check_candidates(candidates: Sequence[int]) -> tuple[int, ...]:
    try:
        ks = [checks.check_int(k, "candidates", 1) for k in candidates]
    except TypeError:
        raise ValueError("candidates must be a sequence of integers >= 1") from None
    if not ks:
        raise ValueError("candidates must not be empty")
    if len(set(ks)) != len(ks):
        raise ValueError(f"candidates must be distinct, got {tuple(candidates)}")
    return tuple(sorted(ks))


def select_states(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike | None,
    candidates: Sequence[int] = DEFAULT_CANDIDATES,
    *,
    num_folds: int = 5,
    num_iters: int = 100,
    tol: float | None = 1e-6,
    num_restarts: int = 1,
    rule: str = "one_se",
    buckets: Sequence[int] | None = DEFAULT_BUCKETS,
    devices: Any = None,
    **em_kwargs: Any,
) -> StateSelection:
    """Label-free choice of the number of hidden states: k-fold held-out likelihood and BIC.

    The recordings are split into ``num_folds`` folds of (almost) equal size by a random
    permutation drawn from ``key``. For every candidate K and fold f, :func:`hrcjax.hmm.fit_em`
    fits the recordings outside f (``num_iters``, ``tol``, ``num_restarts`` and the pseudo-counts
    of ``em_kwargs``); the fold's score is the log-likelihood of its recordings per valid step.
    One more fit per candidate on all recordings gives ``train_ll`` and the BIC.

    Choice by held-out likelihood (``rule``):

    * ``"max"``: the candidate with the highest mean held-out log-likelihood per step.
    * ``"one_se"`` (default): the smallest candidate whose mean is within one standard error
      of the best one, the s.e. being that of the per-fold *paired* differences to the best
      (``heldout_se``; pairing removes the fold-to-fold variation that all K share). Where the
      curve has flattened this picks the start of the plateau instead of a K chosen by noise.

    Exact ties go to the smaller K under both rules and for the BIC.

    Args:
        key: ``jax.random`` key (fold split and every fit's random start).
        obs: (N, T, D) binary observations, N >= ``num_folds``.
        mask: (N, T) bool prefix mask, or None (all valid).
        candidates: distinct numbers of hidden states K >= 1 (static; sorted ascending).
        num_folds: F >= 2 (static).
        num_iters: EM iterations per fit (static). tol: EM tolerance per valid step (None: run
            all iterations). num_restarts: EM restarts per fit (static).
        rule: ``"one_se"`` or ``"max"`` (static).
        buckets: compiled sizes (static): candidate K is fitted inside the smallest bucket >=
            K, or at its own size if none; ``()`` fits every K at its own size, None pads all
            candidates to the largest (one compilation). Candidates sharing a size are vmapped
            together with their folds.
        devices: None (one device), or devices / a mesh to shard each group's fits over
            (:func:`hrcjax.sharding.shard_runs`; eager calls only).
        **em_kwargs: ``initial_pseudocount``, ``transition_pseudocount``,
            ``emission_pseudocount`` (scalars, or a pair of scalars for the emissions: one prior
            for every K) and ``unroll``, passed to ``fit_em``.

    Returns:
        :class:`StateSelection`; eager calls return NumPy arrays and Python ints, calls under
        ``jit`` return arrays.

    Raises:
        ValueError: on invalid obs / mask, candidates, fold count, rule or EM options.
    """
    ks = _check_candidates(candidates)
    f = checks.check_int(num_folds, "num_folds", 2)
    iters = checks.check_int(num_iters, "num_iters", 0)
    r = checks.check_int(num_restarts, "num_restarts", 1)
    if rule not in ("one_se", "max"):
        raise ValueError(f"rule must be 'one_se' or 'max', got {rule!r}")
    if buckets is not None:
        buckets = tuple(checks.check_int(b, "buckets", 1) for b in buckets)
    unknown = sorted(set(em_kwargs) - set(_EM_KWARGS))
    if unknown:
        raise ValueError(f"unsupported fit_em options for select_states: {unknown}; "
                         f"allowed: {list(_EM_KWARGS)}")
    prior: dict[str, Any] = {}
    for name in _EM_KWARGS[:3]:
        if name in em_kwargs:
            value = em_kwargs[name]
            parts = value if isinstance(value, tuple | list) else (value,)
            if (name != "emission_pseudocount" and len(parts) != 1) or len(parts) > 2:
                raise ValueError(f"{name} must be a scalar (or, for the emissions, a pair)")
            arrs = []
            for v in parts:
                if np.ndim(v) != 0:
                    raise ValueError(f"{name} must be scalar(s): one prior for every K")
                arrs.append(checks.check_pseudocount(v, (), name))
            prior[name] = tuple(arrs) if isinstance(value, tuple | list) else arrs[0]
    if "unroll" in em_kwargs:
        prior["unroll"] = checks.check_int(em_kwargs["unroll"], "unroll", 1)
    if tol is None:
        tol = -np.inf
    elif checks.is_concrete(tol) and np.isnan(tol):
        raise ValueError("tol must not be NaN")
    o, m = checks.check_obs(obs, mask, binary=True)
    n, _, d = o.shape
    if n < f:
        raise ValueError(f"num_folds must be <= the number of recordings N = {n}, got {f}")
    o, m = jnp.asarray(o), jnp.asarray(m)
    fold_of, train_masks, fit_keys = _folds_jit(key, m, num_folds=f, num_candidates=len(ks))
    tol_arr = jnp.asarray(tol, checks.float_dtype())

    ll = [None] * len(ks)  # per candidate: (F + 1, N)
    for size, idx in _groups(ks, buckets).items():
        g = len(idx)
        batched = (
            fit_keys[jnp.asarray(idx)].reshape(g * (f + 1)),
            jnp.repeat(jnp.asarray([ks[i] for i in idx], jnp.int32), f + 1),
            jnp.tile(train_masks, (g, 1, 1)),
        )
        static = dict(padded_states=size, num_iters=iters, num_restarts=r)
        if devices is None:
            out = fits_jit(batched, o, m, prior, tol_arr, **static)
        else:
            fn = functools.partial(fits_jit, **static)
            out = shard_runs(fn, batched, o, m, prior, tol_arr, devices=devices)
        out = out.reshape(g, f + 1, n)
        for j, i in enumerate(idx):
            ll[i] = out[j]
    res = _table_jit(jnp.stack(ll), fold_of, m, jnp.asarray(ks, jnp.int32), num_features=d,
                     rule=rule)
    if checks.is_concrete(res):
        arrays = [np.asarray(x) for x in res]
        arrays[6], arrays[7] = int(arrays[6]), int(arrays[7])
        res = StateSelection(*arrays)
    return res
