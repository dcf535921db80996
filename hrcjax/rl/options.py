"""Options for HMAB-RL (thesis Tables 5.4-5.5, Alg 5).

An option is a named, fixed sequence of primitive actions of one agent. A *joint option*
``(robot option, human option)`` is the pairwise sequence of their primitives (both must have
the same length). Reading of the thesis's initiation sets and termination conditions adopted
here (documented in ``docs/rl_environment.md``):

- a joint option is available in a state when its whole pair sequence is executable from that
  state along the HTM and the preference set (every pair is the next pair of the leaf under
  way, or the first pair of an enabled leaf). The thesis's "one of the gather-parts-leg states
  can be accessed from s" is the same set for the chair;
- it terminates after its last primitive (the termination conditions of Tables 5.4-5.5: "bring
  back bracket has been executed", "hold has been executed", ...);
- in Human Watch the human, seeing the robot's option, picks a human option that makes the
  joint option executable, choosing among the possible leaf paths with the human's usual
  probabilities; if none exists the human option is uniform and the joint option is invalid
  (one invalid primitive step, state unchanged).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

__all__ = ["OptionSet", "chair_options", "tabulate_options"]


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
