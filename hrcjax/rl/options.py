"""Options for HMAB-RL (thesis Tables 5.4-5.5, Alg 5).

An option is a named, fixed sequence of primitive actions of one agent. A *joint option*
``(robot option, human option)`` is the pairwise sequence of their primitives (both must have
the same length). Reading of the thesis's initiation sets and termination conditions adopted
here (documented in ``docs/rl_environment.md``):

- a joint option is available in a state when its whole pair sequence is executable from that
  state along the HTM and the preference set (every pair is the next pair of the leaf under
  way, or the first pair of an enabled leaf). The initiation set of Tables 5.4-5.5, the states
  from which one of the gather parts legs states can be accessed, is the same set for the chair;
- it terminates after its last primitive (the termination conditions of Tables 5.4-5.5: bring
  back bracket has been executed, hold has been executed, ...);
- in Human Watch the human, seeing the robot's option, picks a human option that makes the
  joint option executable, choosing among the possible leaf paths with the human's usual
  probabilities; if none exists the human option is uniform and the joint option is invalid
  (one invalid primitive step, state unchanged).

Options of any task (:func:`derive_options`, what :func:`hrcjax.rl.make_env` gives HMAB-RL on
a task unless ``options=`` is passed): every sequential sub-task of the HTM under a joint
preference set is one joint option, split into its robot and its human option: each maximal
run of two or more consecutive leaf children of a sequential node (their pair lists one after
the other), and each leaf whose own pair list has two or more steps. Equal robot (human)
sequences are one robot (human) option. On the chair with the Table 5.2 pairs this gives the
four robot and three human options of Tables 5.4-5.5, in their order (legs 3 and 4: "gather
parts leg back type 1 / 2"; gather parts seat + assemble seat: "assemble seat"; gather parts
back top + assemble back: "assemble back"; the human's "do nothing" is leg 4's and the seat's
(no action, no action)), and :func:`default_options` then returns :func:`chair_options` with
the thesis's names.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from hrcjax.tasks.htm import Leaf, Node, Sequential, Task
from hrcjax.tasks.preference_sets import JointPreferenceSet, PreferenceSet

__all__ = ["OptionSet", "chair_options", "default_options", "derive_options", "same_options",
           "tabulate_options"]


@dataclasses.dataclass(frozen=True)
class OptionSet:
    """Robot and human options: name -> tuple of primitive action names."""

    robot: tuple[tuple[str, tuple[str, ...]], ...]
    human: tuple[tuple[str, tuple[str, ...]], ...]

    def __post_init__(self) -> None:
        for side in (self.robot, self.human):
            for name, prims in side:
                if not prims:
                    raise ValueError(f"option {name!r} has no primitive actions")
        if not self.robot or not self.human:
            raise ValueError("an option set needs at least one robot and one human option")


def chair_options() -> OptionSet:
    """The options of Tables 5.4 (robot) and 5.5 (human)."""
    return OptionSet(
        robot=(
            ("gather parts leg back type 1", ("bring dowel", "no action", "bring back bracket")),
            ("gather parts leg back type 2", ("bring dowel", "bring back bracket")),
            ("assemble seat", ("bring seat", "hold")),
            ("assemble back", ("bring long dowel", "no action")),
        ),
        human=(
            ("gather parts leg back type 1", ("no action", "bring screwdriver", "no action")),
            ("do nothing", ("no action", "no action")),
            ("assemble back", ("bring back", "no action")),
        ),
    )


def _leaf_runs(node: Node) -> list[tuple[Leaf, ...]]:
    """The sequential sub-tasks of ``node`` in tree order: each maximal run of >= 2
    consecutive leaf children of a sequential node, then those of its leaves (and every other
    leaf) on their own."""
    if isinstance(node, Leaf):
        return [(node,)]
    out: list[tuple[Leaf, ...]] = []
    if not isinstance(node, Sequential):
        for c in node.children:
            out += _leaf_runs(c)
        return out
    run: list[Leaf] = []

    def flush() -> None:
        if len(run) >= 2:
            out.append(tuple(run))
        out.extend((lf,) for lf in run)
        run.clear()

    for c in node.children:
        if isinstance(c, Leaf):
            run.append(c)
        else:
            flush()
            out.extend(_leaf_runs(c))
    flush()
    return out


def derive_options(task: Task, prefs: JointPreferenceSet | PreferenceSet) -> OptionSet:
    """HMAB-RL options of ``task`` under the joint preference set ``prefs`` (thesis Sec 5.5.3,
    Tables 5.4-5.5 generalised): every sequential sub-task of two or more pair steps is a
    joint option (module docstring). Robot options first met first, named after their
    sub-task (``"leaf a + leaf b"``); human options likewise.

    Raises:
        ValueError: ``prefs`` is a label preference set (its pairs depend on the leaves done
            before, so a sub-task has no one pair sequence), names leaves ``task`` lacks, or
            no sub-task has two or more steps; the message says to pass ``options=``.
    """
    hint = ("pass options=OptionSet(robot=..., human=...) (hrcjax.rl.options) to make_env / "
            "make_gymnax_env / build_env")
    if not isinstance(prefs, JointPreferenceSet):
        raise ValueError(
            f"HMAB-RL options are derived from a joint preference set's (robot, human) pairs; "
            f"preference set {getattr(prefs, 'name', prefs)!r} is a label set: {hint}")
    unknown = sorted(set(prefs.pairs) - set(task.leaf_names))
    if unknown:
        raise ValueError(f"joint preference set {prefs.name!r} names leaves that task "
                         f"{task.name!r} does not have: {unknown}")
    default = ((prefs.no_action_robot, prefs.no_action_human),)
    robot: dict[tuple[str, ...], str] = {}
    human: dict[tuple[str, ...], str] = {}
    for run in _leaf_runs(task.root):
        seq = [pair for lf in run for pair in prefs.pairs.get(lf.name, default)]
        if len(seq) < 2:
            continue
        name = " + ".join(lf.name for lf in run)
        robot.setdefault(tuple(r for r, _ in seq), name)
        human.setdefault(tuple(h for _, h in seq), name)
    if not robot:
        raise ValueError(f"task {task.name!r} has no sequential sub-task of two or more steps "
                         f"under preference set {prefs.name!r}, so it has no options: {hint}")
    return OptionSet(robot=tuple((n, s) for s, n in robot.items()),
                     human=tuple((n, s) for s, n in human.items()))


def same_options(a: OptionSet, b: OptionSet) -> bool:
    """Whether two option sets hold the same primitive sequences in the same order (names
    aside): they give the same option tables."""
    return ([p for _, p in a.robot] == [p for _, p in b.robot]
            and [p for _, p in a.human] == [p for _, p in b.human])


def default_options(task: Task, prefs: JointPreferenceSet | PreferenceSet) -> OptionSet:
    """The options HMAB-RL uses on ``task`` unless told: :func:`derive_options`, named as
    Tables 5.4-5.5 (:func:`chair_options`) where they are the thesis's options (the chair
    with the Table 5.2 pairs). Raises as :func:`derive_options`."""
    derived = derive_options(task, prefs)
    thesis = chair_options()
    return thesis if same_options(derived, thesis) else derived


def _paths(s: int, seq: Sequence[tuple[int, int]], conts, nexts) -> list[tuple[int, float]]:
    """End states (and path probabilities) of executing the joint pair sequence from ``s``."""
    if not seq:
        return [(s, 1.0)]
    r, h = seq[0]
    row = conts[s]
    tot = sum(c[3] for c in row)
    out = []
    for j, (_leaf, cr, ch, p) in enumerate(row):
        if (cr, ch) == (r, h):
            for end, q in _paths(nexts[s][j], seq[1:], conts, nexts):
                out.append((end, (p / tot) * q))
    return out


def tabulate_options(
    options: OptionSet,
    robot_actions: Sequence[str],
    human_actions: Sequence[str],
    conts: list,
    nexts: list,
    terminal: np.ndarray,
) -> dict:
    """Option tables for :func:`hrcjax.rl.builder.build_env` (see
    :class:`~hrcjax.rl.env.EnvParams`)."""
    ri = {a: i for i, a in enumerate(robot_actions)}
    hi = {a: i for i, a in enumerate(human_actions)}
    for side, names, what in ((options.robot, ri, "robot"), (options.human, hi, "human")):
        for name, prims in side:
            for a in prims:
                if a not in names:
                    raise ValueError(f"{what} option {name!r}: unknown {what} action {a!r}")
    S = len(conts)
    OR, OH = len(options.robot), len(options.human)
    Lo = max(len(p) for _, p in (*options.robot, *options.human))
    opt_len = np.ones((OR, OH), np.int32)
    opt_pairs = np.full((OR, OH, Lo, 2), -1, np.int32)
    seqs: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for o, (_, rp) in enumerate(options.robot):
        for q, (_, hp) in enumerate(options.human):
            if len(rp) != len(hp):
                continue
            seq = [(ri[a], hi[b]) for a, b in zip(rp, hp, strict=True)]
            seqs[(o, q)] = seq
            opt_len[o, q] = len(seq)
            opt_pairs[o, q, : len(seq)] = seq
    ends: dict[tuple[int, int, int], list[tuple[int, float]]] = {}
    for s in range(S):
        for (o, q), seq in seqs.items():
            paths = _paths(s, seq, conts, nexts)
            if paths:
                merged: dict[int, float] = {}
                for end, p in paths:
                    merged[end] = merged.get(end, 0.0) + p
                ends[(s, o, q)] = sorted(merged.items())
    Jo = max([1] + [len(v) for v in ends.values()])
    opt_valid = np.zeros((S, OR, OH), bool)
    opt_next = np.tile(np.arange(S, dtype=np.int32)[:, None, None, None], (1, OR, OH, Jo))
    weight = np.zeros((S, OR, OH, Jo), np.float64)
    for (s, o, q), lst in ends.items():
        opt_valid[s, o, q] = True
        for m, (end, p) in enumerate(lst):
            opt_next[s, o, q, m] = end
            weight[s, o, q, m] = p
    opt_final = terminal[opt_next] & ~terminal[:, None, None, None] & opt_valid[..., None]
    hw = np.zeros((S, OR, OH * Jo))
    for s in range(S):
        for o in range(OR):
            w = weight[s, o].reshape(-1)
            if w.sum() > 0:
                hw[s, o] = w / w.sum()
            else:
                hw[s, o, ::Jo] = 1.0 / OH
    hw_cdf = np.cumsum(hw, axis=-1).astype(np.float32)
    hw_cdf[..., -1] = 1.0
    return {
        "robot_names": tuple(n for n, _ in options.robot),
        "human_names": tuple(n for n, _ in options.human),
        "opt_valid": opt_valid,
        "opt_next": opt_next,
        "opt_final": opt_final,
        "opt_hw_cdf": hw_cdf,
        "opt_len": opt_len,
        "opt_pairs": opt_pairs,
    }
