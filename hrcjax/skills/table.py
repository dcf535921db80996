"""Skill tables of thesis Appendix A: the skills of a set of tasks, each with its tool and motor
class and the heuristic prior E(s) (Sec A.4); the three furniture tasks; CSV files."""

from __future__ import annotations

import csv
import pathlib
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct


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
