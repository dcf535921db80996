"""Skill-duration prediction for collaborative tasks (thesis Appendix A).

Predicts how long an agent ``a`` takes for skill (subtask) ``s`` at its ``x``-th demonstration,
Eq. A.1::

    estimate(a, s, x) = E(s) * xp(s, x) * (1 + tp(a, s) + mp(a, s))

with ``E(s)`` a heuristic prior (agent-agnostic expected duration), ``xp(s, x) = exp(alpha_s) *
x ** beta_s`` the skill's experience curve (log-log least-squares fit across agents, proficiency
effects removed) and ``tp``/``mp`` the agent's tool and motor-skill proficiencies (weights omega
and credit split gamma of Sec. A.4.2). The module also holds a seeded agent simulator for the
three furniture tasks of the appendix and the two evaluations of Sec. A.5 (cross-task transfer,
extrapolation with five methods).

Data layout
-----------
A :class:`SkillTable` lists the ``S`` skills, ordered by task and then subtask, each annotated
with the tool and the motor skill that dominates it (``-1`` = none). Skill ids are global over
tasks; tools and motor skills are shared across tasks.

Execution traces are flat arrays (:class:`Traces`): ``(agent, task, subtask, demo, duration)``,
one entry per skill execution. ``demo`` is the 1-based demonstration number of that agent on
that task (the ``x`` of Eq. A.1), ``duration`` is in seconds (> 0). For fitting they are
scattered into a dense :class:`SkillData` of shape ``(A, S, X)`` with an ``observed`` mask.

CSV layouts (comma separated, one header row; see ``docs/reproduction.md``):

* traces: ``agent,task,subtask,demo,duration`` -- ``agent`` any label (agents are numbered in
  order of first appearance), ``task`` a task name of the skill table, ``subtask`` the 0-based
  subtask index within the task, ``demo`` 1-based, ``duration`` seconds (end - start of the
  thesis's (agent, subtask, start, end) tuples).
* skill table: ``task,subtask,name,tool,motor,expected_duration`` -- ``tool``/``motor`` are
  free-text class names (empty or ``none`` = no tool / no motor class), ``expected_duration``
  the heuristic prior E(s) in seconds.

Readings of the appendix adopted here (also in ``docs/reproduction.md``):

* omega: the printed class means divide ``r(a, t)`` by ``E(t)`` a second time; ``r`` is already
  a ratio, so the class means are plain means of ``r`` over the class (the text: "the mean of all
  skills utilizing the same tool"). When both distances are zero omega is 1/2.
* All sets T_s, M_s (in omega, gamma and tp/mp) are restricted to skills the agent has performed
  in the training data (Sec. A.4.2: "a set of skills or subtasks that agent has performed"). For
  a skill with no tool, tp = 0 and its credit goes to the motor class (gamma = 0), and vice versa.
  If all weights of a class are zero the weights are taken uniform; an empty class gives 0.
* Order of the fit: tp/mp first, from the raw ratios d / E(s) of all training demonstrations,
  then the experience curve on d / ((1 + tp + mp) E(s)). The thesis's "sample only leveled-off
  demonstrations" rule would need the curve first; the product xp * (1 + tp + mp) of a trained
  skill does not depend on how the overall scale is split between the two factors.
* A skill without training data keeps the default curve xp = 1 (alpha = beta = 0); with
  training demonstrations at a single demo index only, beta = 0 and alpha = mean ln y.
  ``1 + tp + mp`` is clipped below at ``MIN_FACTOR`` so that logs stay finite.
"""

from __future__ import annotations

import csv
import dataclasses
import pathlib
from collections.abc import Sequence
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

MIN_FACTOR = 1e-3
METHODS = ("no transfer", "naive transfer", "experience curve", "proficiency", "full model")
CROSS_CONDITIONS = ("no transfer", "single task", "all other tasks")


# --------------------------------------------------------------------------------------------
# Skill tables
# --------------------------------------------------------------------------------------------


@struct.dataclass
class SkillTable:
    """The skills of a set of tasks, ordered by task and then subtask.

    Attributes:
        task: (S,) int32 task id of each skill.
        subtask: (S,) int32 index of the skill within its task.
        tool: (S,) int32 dominant tool id, -1 = no tool.
        motor: (S,) int32 dominant motor-skill id, -1 = none.
        expected: (S,) float32 heuristic prior E(s) in seconds (for the built-in tasks the
            simulator's nominal first-demonstration duration of an average agent).
        task_names, skill_names, tool_names, motor_names: static name tuples.
    """

    task: jax.Array
    subtask: jax.Array
    tool: jax.Array
    motor: jax.Array
    expected: jax.Array
    task_names: tuple[str, ...] = struct.field(pytree_node=False, default=())
    skill_names: tuple[str, ...] = struct.field(pytree_node=False, default=())
    tool_names: tuple[str, ...] = struct.field(pytree_node=False, default=())
    motor_names: tuple[str, ...] = struct.field(pytree_node=False, default=())

    @property
    def n_skills(self) -> int:
        return len(self.skill_names)

    @property
    def n_tasks(self) -> int:
        return len(self.task_names)


def make_skill_table(rows: Sequence[tuple[str, str, str | None, str | None, float]]) -> SkillTable:
    """Build a :class:`SkillTable` from ``(task, name, tool, motor, expected_duration)`` rows.

    Rows must be grouped by task (subtasks in order); ``tool``/``motor`` ``None``, ``""`` or
    ``"none"`` mean no tool / no motor class. Raises ValueError on empty input, a task whose rows
    are not contiguous, or a non-positive / non-finite expected duration.
    """
    if len(rows) == 0:
        raise ValueError("a skill table needs at least one skill")
    task_names: list[str] = []
    tool_names: list[str] = []
    motor_names: list[str] = []
    task, subtask, tool, motor, expected, names = [], [], [], [], [], []

    def class_id(value, names_list):
        if value is None or str(value).strip().lower() in ("", "none"):
            return -1
        value = str(value).strip()
        if value not in names_list:
            names_list.append(value)
        return names_list.index(value)

    for row in rows:
        if len(row) != 5:
            raise ValueError(f"skill row must be (task, name, tool, motor, expected): {row!r}")
        t_name, s_name, t_tool, t_motor, e = row
        if not task_names or task_names[-1] != t_name:
            if t_name in task_names:
                raise ValueError(f"rows of task {t_name!r} are not contiguous")
            task_names.append(t_name)
        e = float(e)
        if not np.isfinite(e) or e <= 0:
            raise ValueError(f"expected duration of {t_name}/{s_name} must be > 0, got {e}")
        task.append(len(task_names) - 1)
        subtask.append(sum(1 for k in task if k == len(task_names) - 1) - 1)
        tool.append(class_id(t_tool, tool_names))
        motor.append(class_id(t_motor, motor_names))
        expected.append(e)
        names.append(f"{t_name}/{s_name}")
    return SkillTable(
        task=jnp.asarray(task, jnp.int32),
        subtask=jnp.asarray(subtask, jnp.int32),
        tool=jnp.asarray(tool, jnp.int32),
        motor=jnp.asarray(motor, jnp.int32),
        expected=jnp.asarray(expected, jnp.float32),
        task_names=tuple(task_names),
        skill_names=tuple(names),
        tool_names=tuple(tool_names),
        motor_names=tuple(motor_names),
    )


# Chair, table (IKEA Laett) and shelf (IKEA Kallax): 7, 7 and 9 subtasks, each dominated by one
# tool (or none) and one motor skill; nominal first-demonstration durations in seconds for an
# average agent (a chair takes about 10 minutes for a novice).
FURNITURE_SKILLS: tuple[tuple[str, str, str | None, str, float], ...] = (
    ("chair", "insert dowels in seat frame", None, "peg in hole", 60.0),
    ("chair", "attach side rails", "hex wrench", "secure bolts", 110.0),
    ("chair", "slide in seat slats", None, "slide in place", 70.0),
    ("chair", "secure board A", "hex wrench", "secure bolts", 90.0),
    ("chair", "attach backrest", "screwdriver", "align parts", 100.0),
    ("chair", "secure frame", "hex wrench", "secure bolts", 80.0),
    ("chair", "attach legs", "screwdriver", "peg in hole", 90.0),
    ("table", "insert dowels in legs", None, "peg in hole", 50.0),
    ("table", "attach apron rails", "hex wrench", "align parts", 120.0),
    ("table", "secure corner brackets", "screwdriver", "secure bolts", 110.0),
    ("table", "slide in top boards", None, "slide in place", 80.0),
    ("table", "secure table top", "screwdriver", "secure bolts", 130.0),
    ("table", "tap in leg caps", "hammer", "press fit", 40.0),
    ("table", "turn table upright", None, "flip heavy", 30.0),
    ("shelf", "insert dowels in top panel", None, "peg in hole", 60.0),
    ("shelf", "attach side panels", "screwdriver", "align parts", 120.0),
    ("shelf", "insert cam bolts", "screwdriver", "secure bolts", 90.0),
    ("shelf", "tap in shelf dowels", "hammer", "peg in hole", 70.0),
    ("shelf", "slide in dividers", None, "slide in place", 100.0),
    ("shelf", "attach bottom panel", "hex wrench", "align parts", 110.0),
    ("shelf", "turn unit upright", None, "flip heavy", 40.0),
    ("shelf", "nail back panel", "hammer", "press fit", 90.0),
    ("shelf", "secure wall bracket", "hex wrench", "secure bolts", 60.0),
)


def furniture_skills() -> SkillTable:
    """The appendix's three tasks: chair (7 subtasks), table (7) and shelf (9); S = 23."""
    return make_skill_table(FURNITURE_SKILLS)


def save_skill_table_csv(path: str | pathlib.Path, table: SkillTable) -> None:
    """Write ``table`` as ``task,subtask,name,tool,motor,expected_duration`` rows."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["task", "subtask", "name", "tool", "motor", "expected_duration"])
        for i in range(table.n_skills):
            tool, motor = int(table.tool[i]), int(table.motor[i])
            w.writerow([
                table.task_names[int(table.task[i])],
                int(table.subtask[i]),
                table.skill_names[i].split("/", 1)[1],
                table.tool_names[tool] if tool >= 0 else "none",
                table.motor_names[motor] if motor >= 0 else "none",
                repr(float(table.expected[i])),
            ])


def load_skill_table_csv(path: str | pathlib.Path) -> SkillTable:
    """Read a skill table CSV (layout in the module docstring); rows sorted by task, subtask."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        need = {"task", "subtask", "name", "tool", "motor", "expected_duration"}
        if reader.fieldnames is None or not need <= set(reader.fieldnames):
            raise ValueError(f"skill table CSV needs columns {sorted(need)}")
        raw = list(reader)
    order: list[str] = []
    for r in raw:
        if r["task"] not in order:
            order.append(r["task"])
    raw.sort(key=lambda r: (order.index(r["task"]), int(r["subtask"])))
    for t in order:
        idx = [int(r["subtask"]) for r in raw if r["task"] == t]
        if idx != list(range(len(idx))):
            raise ValueError(f"subtasks of task {t!r} must be numbered 0..n-1, got {idx}")
    return make_skill_table(
        [(r["task"], r["name"], r["tool"], r["motor"], float(r["expected_duration"])) for r in raw]
    )


# --------------------------------------------------------------------------------------------
# Traces and dense data
# --------------------------------------------------------------------------------------------


class Traces(NamedTuple):
    """Flat execution traces, one entry per skill execution; all fields shape (N,).

    agent: int agent id; task: int task id (index into ``SkillTable.task_names``); subtask: int
    0-based index within the task; demo: int 1-based demonstration number; duration: seconds.
    """

    agent: np.ndarray
    task: np.ndarray
    subtask: np.ndarray
    demo: np.ndarray
    duration: np.ndarray


@struct.dataclass
class SkillData:
    """Dense durations for fitting and evaluation.

    Attributes:
        durations: (A, S, X) float32 seconds; 1.0 where not observed (ignored there).
        observed: (A, S, X) bool, which executions exist.
        prior: (S,) float32 heuristic prior E(s) in seconds.
    """

    durations: jax.Array
    observed: jax.Array
    prior: jax.Array


def _skill_index(table: SkillTable, task: np.ndarray, subtask: np.ndarray) -> np.ndarray:
    t_task = np.asarray(table.task)
    n_sub = np.bincount(t_task, minlength=table.n_tasks)
    if np.any((task < 0) | (task >= table.n_tasks)):
        raise ValueError("task id out of range of the skill table")
    if np.any((subtask < 0) | (subtask >= n_sub[task])):
        raise ValueError("subtask index out of range for its task")
    first = np.array([np.flatnonzero(t_task == k)[0] for k in range(table.n_tasks)])
    return first[task] + subtask


def traces_to_data(
    traces: Traces,
    table: SkillTable,
    n_agents: int | None = None,
    n_demos: int | None = None,
    prior: jax.Array | None = None,
) -> SkillData:
    """Scatter flat traces (N,) into a dense :class:`SkillData` of shape (A, S, X).

    ``n_agents``/``n_demos`` default to the largest id / demo number present; ``prior`` (S,)
    defaults to ``table.expected``. Raises ValueError on mismatched lengths, non-positive or
    non-finite durations, demo numbers < 1, ids out of range, or duplicate executions.
    """
    arrays = [np.asarray(a) for a in traces]
    n = len(arrays[0])
    if any(a.ndim != 1 or len(a) != n for a in arrays):
        raise ValueError("all trace fields must be 1-D arrays of equal length")
    agent, task, subtask, demo = (a.astype(np.int64) for a in arrays[:4])
    duration = arrays[4].astype(np.float64)
    if not np.all(np.isfinite(duration)) or np.any(duration <= 0):
        raise ValueError("durations must be finite and > 0")
    if np.any(demo < 1):
        raise ValueError("demo numbers are 1-based (the first demonstration is 1)")
    if np.any(agent < 0):
        raise ValueError("agent ids must be >= 0")
    if n == 0:
        raise ValueError("traces hold no executions")
    a_n = int(agent.max()) + 1 if n_agents is None else int(n_agents)
    x_n = int(demo.max()) if n_demos is None else int(n_demos)
    if agent.max() >= a_n or demo.max() > x_n:
        raise ValueError("agent id or demo number exceeds n_agents / n_demos")
    skill = _skill_index(table, task, subtask)
    flat = (agent * table.n_skills + skill) * x_n + (demo - 1)
    if len(np.unique(flat)) != n:
        raise ValueError("duplicate (agent, task, subtask, demo) executions in traces")
    dur = np.ones(a_n * table.n_skills * x_n, np.float32)
    obs = np.zeros(a_n * table.n_skills * x_n, bool)
    dur[flat] = duration
    obs[flat] = True
    shape = (a_n, table.n_skills, x_n)
    p = table.expected if prior is None else prior
    p = _check_prior(p, table.n_skills)
    return SkillData(jnp.asarray(dur.reshape(shape)), jnp.asarray(obs.reshape(shape)), p)


def data_to_traces(data: SkillData, table: SkillTable) -> Traces:
    """The observed executions of ``data`` (A, S, X) as flat :class:`Traces` (N,)."""
    obs = np.asarray(data.observed)
    a, s, x = np.nonzero(obs)
    return Traces(
        agent=a.astype(np.int32),
        task=np.asarray(table.task)[s].astype(np.int32),
        subtask=np.asarray(table.subtask)[s].astype(np.int32),
        demo=(x + 1).astype(np.int32),
        duration=np.asarray(data.durations)[a, s, x].astype(np.float32),
    )


def save_traces_csv(
    path: str | pathlib.Path,
    traces: Traces,
    table: SkillTable,
    agent_names: Sequence[str] | None = None,
) -> None:
    """Write traces as ``agent,task,subtask,demo,duration`` rows (task by name)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["agent", "task", "subtask", "demo", "duration"])
        for a, t, s, x, d in zip(*(np.asarray(v).tolist() for v in traces), strict=True):
            label = agent_names[a] if agent_names is not None else str(a)
            w.writerow([label, table.task_names[t], s, x, repr(float(d))])


def load_traces_csv(
    path: str | pathlib.Path, table: SkillTable
) -> tuple[Traces, tuple[str, ...]]:
    """Read a traces CSV (layout in the module docstring).

    Returns ``(traces, agent_names)``; agents are numbered in order of first appearance. Raises
    ValueError for missing columns, unknown task names, bad numbers or non-positive durations.
    """
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        need = ["agent", "task", "subtask", "demo", "duration"]
        if reader.fieldnames is None or not set(need) <= set(reader.fieldnames):
            raise ValueError(f"traces CSV needs columns {need}")
        rows = list(reader)
    names: list[str] = []
    index: dict[str, int] = {}
    cols: list[list] = [[], [], [], [], []]
    for i, r in enumerate(rows):
        if r["task"] not in table.task_names:
            raise ValueError(
                f"row {i + 2}: unknown task {r['task']!r}; known: {', '.join(table.task_names)}"
            )
        if r["agent"] not in index:
            index[r["agent"]] = len(names)
            names.append(r["agent"])
        try:
            vals = (
                index[r["agent"]],
                table.task_names.index(r["task"]),
                int(r["subtask"]),
                int(r["demo"]),
                float(r["duration"]),
            )
        except ValueError as e:
            raise ValueError(f"row {i + 2}: {e}") from e
        for c, v in zip(cols, vals, strict=True):
            c.append(v)
    duration = np.asarray(cols[4], np.float32)
    if not np.all(np.isfinite(duration)) or np.any(duration <= 0):
        raise ValueError("durations must be finite and > 0")
    traces = Traces(*(np.asarray(c, np.int32) for c in cols[:4]), duration)
    _skill_index(table, traces.task, traces.subtask)  # range check
    return traces, tuple(names)


def _check_prior(prior, n_skills: int) -> jax.Array:
    p = np.asarray(prior, np.float64)
    if p.shape != (n_skills,):
        raise ValueError(f"prior must have shape ({n_skills},), got {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p <= 0):
        raise ValueError("prior durations must be finite and > 0")
    return jnp.asarray(p, jnp.float32)


def check_data(data: SkillData, table: SkillTable) -> None:
    """Raise ValueError unless ``data`` matches ``table`` and holds valid durations.

    Not jittable (it inspects values); call it once on loaded data before fitting.
    """
    d = np.asarray(data.durations)
    o = np.asarray(data.observed)
    if d.ndim != 3 or d.shape[1] != table.n_skills or o.shape != d.shape:
        raise ValueError(
            f"durations/observed must have shape (A, {table.n_skills}, X), got {d.shape}, {o.shape}"
        )
    if not np.all(np.isfinite(d[o])) or np.any(d[o] <= 0):
        raise ValueError("observed durations must be finite and > 0")
    _check_prior(data.prior, table.n_skills)


# --------------------------------------------------------------------------------------------
# Agent simulator
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SimConfig:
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
    key: jax.Array, table: SkillTable, n_agents: int, config: SimConfig, scale: float = 1.0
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


def agent_factor(agents: AgentParams, table: SkillTable, config: SimConfig) -> jax.Array:
    """True proficiency factor ``max(1 + tau + mu, min_factor)``, shape (A, S)."""
    tau = jnp.where(table.tool >= 0, agents.tool_prof[:, jnp.maximum(table.tool, 0)], 0.0)
    mu = jnp.where(table.motor >= 0, agents.motor_prof[:, jnp.maximum(table.motor, 0)], 0.0)
    return jnp.maximum(1.0 + tau + mu, config.min_factor)


def simulate_durations(
    key: jax.Array, table: SkillTable, agents: AgentParams, n_demos: int, config: SimConfig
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
def simulate(key: jax.Array, table: SkillTable, config: SimConfig = SimConfig()) -> SkillData:
    """Simulate ``config.n_agents`` agents x ``config.n_demos`` demos of every task.

    Returns :class:`SkillData` with durations (A, S, X), all observed, and the prior E(s) (S,)
    from the simulated reference recordings (see :class:`SimConfig`). Jitted with ``table``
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


# --------------------------------------------------------------------------------------------
# Model (Eq. A.1)
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Evaluations (Sec. A.5)
# --------------------------------------------------------------------------------------------


def agent_errors(estimate: jax.Array, durations: jax.Array, test: jax.Array) -> jax.Array:
    """Mean of |estimate - actual| / actual per agent over the ``test`` executions.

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
    multi: (K, A) all other tasks; *_by_target: the same before averaging, target axis after K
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
