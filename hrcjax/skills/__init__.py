"""Skill-duration prediction for collaborative tasks (thesis Appendix A).

Modules: :mod:`~hrcjax.skills.table` (skills, tools, motor classes, priors),
:mod:`~hrcjax.skills.traces` (execution traces and dense data), :mod:`~hrcjax.skills.simulator`
(seeded agents), :mod:`~hrcjax.skills.model` (Eq A.1 fit and prediction),
:mod:`~hrcjax.skills.evaluation` (Sec A.5). Everything public is re-exported here.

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

from hrcjax.skills.evaluation import (
    CROSS_CONDITIONS,
    METHODS,
    CrossTaskResult,
    agent_errors,
    cross_task_transfer,
    extrapolation,
    mean_estimate,
)
from hrcjax.skills.model import (
    MIN_FACTOR,
    SkillModel,
    agent_proficiency,
    default_model,
    experience_curve,
    fit,
    power_fit,
    predict,
)
from hrcjax.skills.simulator import (
    AgentParams,
    AgentSimConfig,
    agent_factor,
    sample_agents,
    simulate,
    simulate_durations,
)
from hrcjax.skills.table import (
    SkillTable,
    furniture_skills,
    load_skill_table_csv,
    make_skill_table,
    save_skill_table_csv,
)
from hrcjax.skills.traces import (
    SkillData,
    Traces,
    check_data,
    data_to_traces,
    load_traces_csv,
    save_traces_csv,
    traces_to_data,
)

__all__ = [
    "AgentParams",
    "AgentSimConfig",
    "CROSS_CONDITIONS",
    "CrossTaskResult",
    "METHODS",
    "MIN_FACTOR",
    "SkillData",
    "SkillModel",
    "SkillTable",
    "Traces",
    "agent_errors",
    "agent_factor",
    "agent_proficiency",
    "check_data",
    "cross_task_transfer",
    "data_to_traces",
    "default_model",
    "experience_curve",
    "extrapolation",
    "fit",
    "furniture_skills",
    "load_skill_table_csv",
    "load_traces_csv",
    "make_skill_table",
    "mean_estimate",
    "power_fit",
    "predict",
    "sample_agents",
    "save_skill_table_csv",
    "save_traces_csv",
    "simulate",
    "simulate_durations",
    "traces_to_data",
]
