"""The two evaluations of thesis Appendix A, Sec A.5: cross-task transfer and extrapolation
with the five methods."""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from hrcjax.skills.model import fit, predict
from hrcjax.skills.table import SkillTable
from hrcjax.skills.traces import SkillData

METHODS = ("no transfer", "naive transfer", "experience curve", "proficiency", "full model")
CROSS_CONDITIONS = ("no transfer", "single task", "all other tasks")


def agent_errors(estimate: jax.Array, durations: jax.Array, test: jax.Array) -> jax.Array:
    """Mean of ``|estimate - actual| / actual`` per agent over the ``test`` executions.

    Args: estimate, durations, test: (A, S, X). Returns (A,); NaN for an agent with no test
    execution.
    """
    err = jnp.abs(estimate - durations) / durations
    n = test.sum((1, 2))
    return jnp.where(test, err, 0.0).sum((1, 2)) / jnp.where(n > 0, n, jnp.nan)


def mean_estimate(data: SkillData, train: jax.Array, pool_agents: bool) -> jax.Array:
    """Mean training duration per (agent, skill) or, if ``pool_agents`` (static), per skill
    across agents, broadcast to (A, S, X); the prior where a skill has no training data."""
    mask = train & data.observed
    axes = (0, 2) if pool_agents else (2,)
    total = jnp.where(mask, data.durations, 0.0).sum(axes, keepdims=True)
    n = mask.sum(axes, keepdims=True)
    mean = jnp.where(n > 0, total / jnp.maximum(n, 1), data.prior[None, :, None])
    return jnp.broadcast_to(mean, data.durations.shape)


class CrossTaskResult(NamedTuple):
    """Per-agent mean errors of the cross-task evaluation (averaged over target tasks).

    no_transfer: (A,) heuristic prior; single: (K, A) one other task (averaged over the choice);
    multi: (K, A) all other tasks; ``*_by_target``: the same before averaging, target axis after K
    (no_transfer_by_target (T, A), single_by_target (K, T, A), multi_by_target (K, T, A)).
    """

    no_transfer: jax.Array
    single: jax.Array
    multi: jax.Array
    no_transfer_by_target: jax.Array
    single_by_target: jax.Array
    multi_by_target: jax.Array


@partial(jax.jit, static_argnames=("train_amounts",))
def cross_task_transfer(
    data: SkillData, table: SkillTable, train_amounts: tuple[int, ...]
) -> CrossTaskResult:
    """Leave-one-task-out transfer (Sec. A.5.1) with the full model.

    For each target task, train on the first k demos (k in ``train_amounts``, static) of one
    other task or of all other tasks, and score every execution of the target task. Needs at
    least two tasks. Configurations are vmapped; jitted (``train_amounts`` static).
    """
    n_tasks = table.n_tasks
    if n_tasks < 2:
        raise ValueError("cross-task transfer needs at least two tasks")
    n_demos = data.durations.shape[-1]
    # Static configuration list: (sources, target); multi first, then the single-task ones.
    configs = [(tuple(u != t for u in range(n_tasks)), t) for t in range(n_tasks)]
    singles = [(tuple(u == v for u in range(n_tasks)), t)
               for t in range(n_tasks) for v in range(n_tasks) if v != t]
    configs += singles
    sources = jnp.asarray([c[0] for c in configs])
    targets = jnp.asarray([c[1] for c in configs])
    amounts = jnp.asarray(train_amounts)
    demo = jnp.arange(1, n_demos + 1)

    def one(src, target, k):
        train = src[table.task][None, :, None] & (demo <= k)[None, None, :]
        train = jnp.broadcast_to(train, data.durations.shape)
        est = predict(fit(data, table, train), n_demos)
        test = data.observed & (table.task == target)[None, :, None]
        return agent_errors(est, data.durations, test)

    errs = jax.vmap(jax.vmap(one, (None, None, 0)), (0, 0, None))(sources, targets, amounts)
    multi_t = jnp.swapaxes(errs[:n_tasks], 0, 1)  # (K, T, A)
    single_t = errs[n_tasks:].reshape(n_tasks, n_tasks - 1, len(train_amounts), -1)
    single_t = jnp.swapaxes(single_t.mean(1), 0, 1)

    prior_est = jnp.broadcast_to(data.prior[None, :, None], data.durations.shape)

    def prior_err(target):
        test = data.observed & (table.task == target)[None, :, None]
        return agent_errors(prior_est, data.durations, test)

    none_t = jax.vmap(prior_err)(jnp.arange(n_tasks))
    return CrossTaskResult(
        none_t.mean(0), single_t.mean(1), multi_t.mean(1), none_t, single_t, multi_t
    )


@partial(jax.jit, static_argnames=("train_amounts", "test"))
def extrapolation(
    data: SkillData, table: SkillTable, train_amounts: tuple[int, ...], test: str = "all"
) -> jax.Array:
    """Extrapolation evaluation (Sec. A.5.2) with the five methods of :data:`METHODS`.

    Each method is trained on the first k demos of every task (k in ``train_amounts``, static)
    and scored on every execution (``test="all"``, the thesis: "the entire collected data set")
    or only on demos after k (``test="future"``, static). Returns per-agent mean errors (5, K,
    A). Jitted.
    """
    if test not in ("all", "future"):
        raise ValueError(f"test must be 'all' or 'future', got {test!r}")
    n_demos = data.durations.shape[-1]
    demo = jnp.arange(1, n_demos + 1)

    def one(k):
        train = jnp.broadcast_to((demo <= k)[None, None, :], data.durations.shape)
        tmask = data.observed if test == "all" else data.observed & ~train
        ests = (
            mean_estimate(data, train, pool_agents=False),
            mean_estimate(data, train, pool_agents=True),
            predict(fit(data, table, train, use_curve=True, use_proficiency=False), n_demos),
            predict(fit(data, table, train, use_curve=False, use_proficiency=True), n_demos),
            predict(fit(data, table, train), n_demos),
        )
        return jnp.stack([agent_errors(e, data.durations, tmask) for e in ests])

    return jnp.swapaxes(jax.vmap(one)(jnp.asarray(train_amounts)), 0, 1)
