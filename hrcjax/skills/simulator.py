"""Seeded agent simulator of thesis Appendix A: agents with their own tool and motor
proficiencies performing the furniture tasks with experience curves (Sec A.5 data)."""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from hrcjax.skills.table import SkillTable
from hrcjax.skills.traces import SkillData


@dataclasses.dataclass(frozen=True)
class AgentSimConfig:
    """Settings of the agent simulator (hashable; pass as a static argument).

    Durations: ``d(a, s, x) = base_s * max(1 + tau_a[tool_s] + mu_a[motor_s], min_factor)
    * x ** (beta_s * lambda_a) * exp(noise_sd * eps)``, eps ~ N(0, 1); ``base_s`` is
    ``SkillTable.expected``. Per dataset each subtask draws ``beta_s ~ U(beta_low, beta_high)``;
    each agent draws tool and motor proficiencies ``tau ~ N(0, tool_sd)``, ``mu ~ N(0,
    motor_sd)`` and a learning-speed factor ``lambda_a ~ LogNormal(0, learn_sd)``. The heuristic
    prior E(s) is the mean duration of ``n_reference`` separately drawn "recorded" participants
    (proficiency spread scaled by ``reference_scale``) over their first ``reference_demos``
    demonstrations, mirroring the four video-recorded participants of Sec. A.3.1.
    """

    n_agents: int = 20
    n_demos: int = 25
    tool_sd: float = 0.3
    motor_sd: float = 0.3
    beta_low: float = -0.3
    beta_high: float = -0.1
    learn_sd: float = 0.2
    noise_sd: float = 0.1
    n_reference: int = 4
    reference_demos: int = 8
    reference_scale: float = 0.5
    min_factor: float = 0.3

    def __post_init__(self):
        if self.n_agents < 1 or self.n_demos < 1 or self.n_reference < 1:
            raise ValueError("n_agents, n_demos and n_reference must be >= 1")
        if self.reference_demos < 1:
            raise ValueError("reference_demos must be >= 1")
        sds = (self.tool_sd, self.motor_sd, self.learn_sd, self.noise_sd, self.reference_scale)
        if min(sds) < 0:
            raise ValueError("standard deviations must be >= 0")
        if self.beta_low > self.beta_high:
            raise ValueError("beta_low must be <= beta_high")
        if self.min_factor <= 0:
            raise ValueError("min_factor must be > 0")


class AgentParams(NamedTuple):
    """Simulated agents' ground truth: tool (A, n_tools), motor (A, n_motors) proficiencies,
    learning-speed factors (A,), and the skills' curve exponents (S,)."""

    tool_prof: jax.Array
    motor_prof: jax.Array
    learn: jax.Array
    beta: jax.Array


def sample_agents(
    key: jax.Array, table: SkillTable, n_agents: int, config: AgentSimConfig, scale: float = 1.0
) -> AgentParams:
    """Draw ``n_agents`` (static) agents; proficiency spreads multiplied by ``scale``."""
    k_tool, k_motor, k_learn, k_beta = jax.random.split(key, 4)
    n_tools, n_motors = max(len(table.tool_names), 1), max(len(table.motor_names), 1)
    return AgentParams(
        tool_prof=scale * config.tool_sd * jax.random.normal(k_tool, (n_agents, n_tools)),
        motor_prof=scale * config.motor_sd * jax.random.normal(k_motor, (n_agents, n_motors)),
        learn=jnp.exp(config.learn_sd * jax.random.normal(k_learn, (n_agents,))),
        beta=jax.random.uniform(
            k_beta, (table.n_skills,), minval=config.beta_low, maxval=config.beta_high
        ),
    )


def agent_factor(agents: AgentParams, table: SkillTable, config: AgentSimConfig) -> jax.Array:
    """True proficiency factor ``max(1 + tau + mu, min_factor)``, shape (A, S)."""
    tau = jnp.where(table.tool >= 0, agents.tool_prof[:, jnp.maximum(table.tool, 0)], 0.0)
    mu = jnp.where(table.motor >= 0, agents.motor_prof[:, jnp.maximum(table.motor, 0)], 0.0)
    return jnp.maximum(1.0 + tau + mu, config.min_factor)


def simulate_durations(
    key: jax.Array, table: SkillTable, agents: AgentParams, n_demos: int, config: AgentSimConfig
) -> jax.Array:
    """Noisy durations (A, S, X) of ``agents`` for demos 1..n_demos (static)."""
    x = jnp.arange(1, n_demos + 1, dtype=jnp.float32)
    exponent = agents.learn[:, None, None] * agents.beta[None, :, None]
    curve = x[None, None, :] ** exponent
    n_agents = agents.learn.shape[0]
    noise = jnp.exp(config.noise_sd * jax.random.normal(key, (n_agents, table.n_skills, n_demos)))
    factor = agent_factor(agents, table, config)[:, :, None]
    return table.expected[None, :, None] * factor * curve * noise


@partial(jax.jit, static_argnames=("config",))
def simulate(
    key: jax.Array, table: SkillTable, config: AgentSimConfig = AgentSimConfig()
) -> SkillData:
    """Simulate ``config.n_agents`` agents x ``config.n_demos`` demos of every task.

    Returns :class:`SkillData` with durations (A, S, X), all observed, and the prior E(s) (S,)
    from the simulated reference recordings (see :class:`AgentSimConfig`). Jitted with ``table``
    as a regular argument and ``config`` static; deterministic for a key.
    """
    k_agents, k_dur, k_ref, k_ref_dur = jax.random.split(key, 4)
    agents = sample_agents(k_agents, table, config.n_agents, config)
    durations = simulate_durations(k_dur, table, agents, config.n_demos, config)
    ref = sample_agents(k_ref, table, config.n_reference, config, scale=config.reference_scale)
    ref = ref._replace(beta=agents.beta)  # same skills, same curves
    ref_d = simulate_durations(k_ref_dur, table, ref, config.reference_demos, config)
    prior = ref_d.mean(axis=(0, 2))
    return SkillData(durations, jnp.ones(durations.shape, bool), prior)
