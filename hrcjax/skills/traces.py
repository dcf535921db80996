"""Execution traces ``(agent, task, subtask, demo, duration)`` and the dense ``(A, S, X)``
:class:`SkillData` they scatter into (thesis Appendix A, Sec A.3); CSV files and checks."""

from __future__ import annotations

import csv
import pathlib
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrcjax.skills.table import SkillTable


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
