"""The skill-duration model of thesis Appendix A, Eq A.1: experience curves by a power fit,
tool and motor proficiency (Sec A.4.2), fit and prediction."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from flax import struct

from hrcjax.skills.table import SkillTable
from hrcjax.skills.traces import SkillData

MIN_FACTOR = 1e-3


@struct.dataclass
class SkillModel:
    """Fitted features of Eq. A.1.

    Attributes:
        prior: (S,) heuristic prior E(s).
        alpha, beta: (S,) experience-curve parameters, xp(s, x) = exp(alpha) x**beta.
        tp, mp: (A, S) tool and motor proficiency of each agent for each skill.
    """

    prior: jax.Array
    alpha: jax.Array
    beta: jax.Array
    tp: jax.Array
    mp: jax.Array


def default_model(prior: jax.Array, n_agents: int) -> SkillModel:
    """Default features (xp = 1, tp = mp = 0): estimates equal E(s). ``n_agents`` static."""
    s = prior.shape[0]
    z = jnp.zeros((n_agents, s), prior.dtype)
    return SkillModel(prior, jnp.zeros(s, prior.dtype), jnp.zeros(s, prior.dtype), z, z)


def power_fit(x: jax.Array, y: jax.Array, mask: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Least-squares fit of ``ln y = alpha + beta ln x`` over the points where ``mask``.

    Args: x (N,) > 0, y (N,) > 0, mask (N,) bool. Returns scalars (alpha, beta) with the
    closed forms of Sec. A.4.1. No points: (0, 0); all points at one x: beta = 0.
    """
    w = mask.astype(jnp.float32)
    lx = jnp.log(jnp.where(mask, x, 1.0))
    ly = jnp.log(jnp.where(mask, y, 1.0))
    n = w.sum()
    sx, sy = (w * lx).sum(), (w * ly).sum()
    sxy, sxx = (w * lx * ly).sum(), (w * lx * lx).sum()
    den = n * sxx - sx * sx
    # Centered spread decides whether the slope is defined (den is 0 up to rounding otherwise).
    mean_x = sx / jnp.maximum(n, 1.0)
    spread = (w * (lx - mean_x) ** 2).sum()
    ok = spread > 1e-8 * jnp.maximum(sxx, 1e-30)
    beta = jnp.where(ok, (n * sxy - sx * sy) / jnp.where(ok, den, 1.0), 0.0)
    alpha = jnp.where(n > 0, (sy - beta * sx) / jnp.maximum(n, 1.0), 0.0)
    return alpha, beta


def agent_proficiency(
    ratio: jax.Array, count: jax.Array, tool: jax.Array, motor: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Tool and motor proficiency of one agent (Sec. A.4.2).

    Args:
        ratio: (S,) sum over the agent's training demos of d / E(s) (any value where count 0).
        count: (S,) number of training demos per skill.
        tool, motor: (S,) class ids, -1 = none.
    Returns:
        (tp, mp), each (S,): tp(a, s) for every skill, trained or not.
    """
    trained = count > 0
    r = jnp.where(trained, ratio / jnp.maximum(count, 1), 1.0)
    same_t = (tool[:, None] == tool[None, :]) & (tool[:, None] >= 0) & trained[None, :]
    same_m = (motor[:, None] == motor[None, :]) & (motor[:, None] >= 0) & trained[None, :]
    n_t = same_t.sum(1).astype(r.dtype)
    n_m = same_m.sum(1).astype(r.dtype)
    n_tm = (same_t & same_m).sum(1).astype(r.dtype)
    mean_t = (same_t * r[None, :]).sum(1) / jnp.maximum(n_t, 1.0)
    mean_m = (same_m * r[None, :]).sum(1) / jnp.maximum(n_m, 1.0)
    d_t, d_m = jnp.abs(r - mean_t), jnp.abs(r - mean_m)
    total = d_t + d_m
    omega_t = jnp.where(total > 0, d_m / jnp.where(total > 0, total, 1.0), 0.5)
    omega_t = jnp.where(n_m == 0, 1.0, jnp.where(n_t == 0, 0.0, omega_t))
    omega_m = jnp.where(n_t == 0, 1.0, jnp.where(n_m == 0, 0.0, 1.0 - omega_t))
    gamma_t = 0.5 * (n_tm / jnp.maximum(n_t, 1.0) + 1.0 - n_tm / jnp.maximum(n_m, 1.0))
    gamma_t = jnp.where(n_t == 0, 0.0, jnp.where(n_m == 0, 1.0, gamma_t))
    gamma_m = 1.0 - gamma_t

    def pool(members, gamma, omega):
        w_sum = (members * omega[None, :]).sum(1)
        uniform = members.astype(r.dtype)
        weights = jnp.where(w_sum[:, None] > 0, members * omega[None, :], uniform)
        num = (weights * (gamma * (r - 1.0))[None, :]).sum(1)
        den = weights.sum(1)
        return jnp.where(den > 0, num / jnp.where(den > 0, den, 1.0), 0.0)

    return pool(same_t, gamma_t, omega_t), pool(same_m, gamma_m, omega_m)


@partial(jax.jit, static_argnames=("use_curve", "use_proficiency"))
def fit(
    data: SkillData,
    table: SkillTable,
    train: jax.Array,
    use_curve: bool = True,
    use_proficiency: bool = True,
) -> SkillModel:
    """Fit Eq. A.1 on the executions where ``train & data.observed``.

    Args:
        data: durations (A, S, X), observed (A, S, X), prior (S,).
        table: the skills' tool / motor annotation.
        train: (A, S, X) bool training mask.
        use_curve, use_proficiency: static; switch the experience curve / the proficiencies off
            (the "proficiency" and "experience curve" methods of Sec. A.5.2; with the curve alone
            it is fitted to the unmodified ratios d / E(s)).
    Returns:
        :class:`SkillModel`. Proficiencies are vmapped over agents; jitted.
    """
    mask = train & data.observed
    ratio = data.durations / data.prior[None, :, None]
    n_agents, n_skills, n_demos = data.durations.shape
    if use_proficiency:
        tp, mp = jax.vmap(agent_proficiency, in_axes=(0, 0, None, None))(
            jnp.where(mask, ratio, 0.0).sum(-1), mask.sum(-1), table.tool, table.motor
        )
    else:
        tp = mp = jnp.zeros((n_agents, n_skills), ratio.dtype)
    if use_curve:
        y = ratio / jnp.maximum(1.0 + tp + mp, MIN_FACTOR)[:, :, None]
        x = jnp.broadcast_to(jnp.arange(1, n_demos + 1, dtype=ratio.dtype), y.shape)

        def by_skill(arr):
            return jnp.swapaxes(arr, 0, 1).reshape(n_skills, -1)

        alpha, beta = jax.vmap(power_fit)(by_skill(x), by_skill(y), by_skill(mask))
    else:
        alpha = beta = jnp.zeros(n_skills, ratio.dtype)
    return SkillModel(data.prior, alpha, beta, tp, mp)


def experience_curve(model: SkillModel, demo: jax.Array) -> jax.Array:
    """xp(s, x) for demo numbers ``demo`` (X,) (1-based); shape (S, X)."""
    x = jnp.asarray(demo, jnp.float32)
    return jnp.exp(model.alpha)[:, None] * x[None, :] ** model.beta[:, None]


@partial(jax.jit, static_argnames=("n_demos",))
def predict(model: SkillModel, n_demos: int) -> jax.Array:
    """Eq. A.1 for every agent, skill and demo 1..n_demos (static); shape (A, S, X)."""
    xp = experience_curve(model, jnp.arange(1, n_demos + 1))
    factor = jnp.maximum(1.0 + model.tp + model.mp, MIN_FACTOR)
    return model.prior[None, :, None] * xp[None] * factor[:, :, None]
