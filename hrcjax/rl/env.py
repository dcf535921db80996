"""A vectorised HTM environment for model-free learning (thesis Ch 5, SPEC §5).

Build time (Python, once per task and preference set) enumerates every reachable task state
and tabulates the dynamics; run time (:func:`reset`, :func:`step`) is a few array gathers,
pure, jittable and vmappable, in the style of gymnax. The exact semantics are in
``docs/rl_environment.md``; in short:

Leaf-level hypotheses
    ``(completed leaves D, current leaf c or -1 between leaves, index k within c's pair
    list)`` (SPEC §5). Each leaf has a list of joint (robot, human) pairs, one per time step
    (Table 5.2); a label preference set (``SB``, single-agent baseline) becomes one
    (behaviour, "no action") pair per wanted behaviour, in the set's behaviour order, with
    position rules evaluated from ``D``.

Task state
    The set of hypotheses consistent with the joint pairs executed so far (weighted by the HTM
    sampler), plus the observation it shows. Usually one hypothesis; several when leaves share
    their first pairs (after (bring dowel, no action) the human may be gathering leg 3 or
    leg 4): the thesis's validity test is whether ``s'`` is "a valid next state in accordance
    with the HTM", which such a state is for either leaf.

Joint action ``(r, h)``
    valid iff it is the next pair of some hypothesis; the next state keeps the hypotheses it
    continues. An invalid joint action leaves the state unchanged. The human's probability
    of each valid pair follows the HTM sampler (uniform at every parallel node; an
    alternative's child by its probability): the human follows a random HTM trajectory.

Who picks first (``scheme``, static)
    ``"human_watch"`` (Algs 1, 2, 5): the robot acts; the human, seeing it, completes a valid
    pair whose robot part matches (by the human's probabilities); if none matches, the human
    does its own intended pair's part (an invalid joint action). ``"robot_watch"`` (Alg 3):
    the human's pair is drawn first and its human action is shown to the robot.
    ``"communicative"`` (Alg 4): as robot watch but hidden; a communicative robot action
    (indices ``>= R``) asks, the reply enters the observation, the task does not move, and the
    human is committed to the announced action on the next step.

Observation
    ``"objects"``: the object-presence features of :mod:`hrcjax.tasks.observations` (19 for the
    chair) computed pair by pair: cumulative "more than k of object brought" over every
    "bring X" action of either agent; "hold active" when the last pair held or completed a leaf
    the object model marks as a hold leaf; one "brought at this step" flag per flagged object
    for the last pair. ``"objects+last"`` (default) adds the last joint action (which the
    robot did, which the human did), without which the 19 features alias states with
    different valid actions (back left vs back right done; the last step of the seat block vs
    of the back block). ``"state"``: every task state observed exactly. States with equal
    features share an observation index ``x`` (the Q-table row).

Options (HMAB-RL, Tables 5.4-5.5): see :mod:`hrcjax.rl.options`; a joint option is valid when
its whole pair sequence is executable from the state, and then runs to termination.

Episodes are capped at ``max_steps`` decision epochs (default ``20 * longest path``).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hrcjax.tasks.htm import (
    Leaf,
    Node,
    Parallel,
    Task,
    enabled_leaves,
    next_leaf_probabilities,
)
from hrcjax.tasks.observations import object_feature_names, object_model
from hrcjax.tasks.preference_sets import (
    JointPreferenceSet,
    PreferenceSet,
    compile_preferences,
    joint_pair_table,
    label_matrix,
)

__all__ = [
    "SCHEMES",
    "HTMEnv",
    "EnvParams",
    "EnvState",
    "Obs",
    "StepInfo",
    "build_env",
    "reset",
    "reset_u",
    "step",
    "step_u",
    "next_leaf_probabilities",
]

SCHEMES = ("human_watch", "robot_watch", "communicative")
OBSERVATIONS = ("objects+last", "objects", "state")


# --------------------------------------------------------------------------------------------
# Pair lists


def _joint_pair_fn(prefs: JointPreferenceSet, task: Task) -> Callable:
    table, counts = joint_pair_table(prefs, task)
    lists = [tuple((int(r), int(h)) for r, h in table[leaf, : counts[leaf]])
             for leaf in range(task.num_leaves)]
    return lambda done, leaf: lists[leaf]


def _label_pair_fn(prefs: PreferenceSet, task: Task) -> Callable:
    if any(r.ref is not None for r in prefs.rules):
        raise ValueError(
            "position rules with a reference leaf depend on the order of past leaves, which the "
            "task state (completed leaves) does not hold; the RL environment cannot use them"
        )
    arrays = compile_preferences(prefs, task)
    L = task.num_leaves
    no_action = prefs.behaviours.index(prefs.no_action) if prefs.no_action else None

    @functools.cache
    def pairs(done: frozenset[int], leaf: int) -> tuple[tuple[int, int], ...]:
        seq = sorted(done) + [leaf]
        leaves = np.full((1, L), -1, np.int32)
        leaves[0, : len(seq)] = seq
        mask = leaves >= 0
        row = np.asarray(label_matrix(arrays, jnp.asarray(leaves), jnp.asarray(mask)))[0, len(seq)]
        wanted = [b for b in range(len(prefs.behaviours)) if row[b] > 0.5]
        if not wanted:
            if no_action is None:
                raise ValueError(
                    f"leaf {task.leaf_names[leaf]!r} has no wanted behaviour and preference set "
                    f"{prefs.name!r} has no 'no action' behaviour"
                )
            wanted = [no_action]
        return tuple((b, 0) for b in wanted)

    return lambda done, leaf: pairs(frozenset(done), leaf)


# --------------------------------------------------------------------------------------------
# Tables


class EnvParams(struct.PyTreeNode):
    """Dynamics tables (jnp arrays). ``S`` true states, ``K`` continuations, ``R`` robot and
    ``H`` human actions, ``J`` next-state candidates, ``X`` observations, ``OR``/``OH`` robot
    and human options (1 dummy option when the env has none)."""

    start: jax.Array  # () int32 start state
    terminal: jax.Array  # (S,) bool
    obs: jax.Array  # (S,) int32 observation index
    cont_pair: jax.Array  # (S, K, 2) int32 valid joint pairs (-1 pad)
    cont_p: jax.Array  # (S, K) float32 the human's probability of each pair
    valid: jax.Array  # (S, R, H) bool
    robot_valid: jax.Array  # (S, R) bool: some human action makes r valid
    trans_next: jax.Array  # (S, R, H, J) int32 (s itself where invalid / padded)
    trans_cdf: jax.Array  # (S, R, H, J) float32 cumulative choice probabilities
    bonus: jax.Array  # (S, R, H, J) float32: 1 on the step completing the preferred block first
    hw_cdf: jax.Array  # (S, R, H*J) float32: human-watch (h, j) given r
    h_cdf: jax.Array  # (S, H) float32: human's own action (robot watch, communicative)
    opt_valid: jax.Array  # (S, OR, OH) bool
    opt_next: jax.Array  # (S, OR, OH, J) int32
    opt_final: jax.Array  # (S, OR, OH, J) bool: the option ends the task
    opt_hw_cdf: jax.Array  # (S, OR, OH*J) float32
    opt_len: jax.Array  # (OR, OH) int32 primitive steps of each joint option
    opt_pairs: jax.Array  # (OR, OH, Lo, 2) int32 joint pairs (-1 pad)
    hyp_cur: jax.Array  # (Y,) int32 current leaf of each leaf-level hypothesis (-1 between)
    hyp_leaf: jax.Array  # (Y, Kh) int32 leaf of each continuation (-1 pad)
    hyp_pair: jax.Array  # (Y, Kh, 2) int32
    hyp_next: jax.Array  # (Y, Kh) int32
    hyp_terminal: jax.Array  # (Y,) bool


class EnvState(struct.PyTreeNode):
    """Per-episode environment state (all int32 scalars)."""

    s: jax.Array  # true state index
    h: jax.Array  # the human's pending action (robot watch / communicative), -1 otherwise
    reply: jax.Array  # the human's reply to a communicative action, -1 if none
    t: jax.Array  # decision epochs so far


class Obs(NamedTuple):
    """What the robot sees: observation index ``x`` and ``human`` (the pending human action in
    robot watch, the reply after a communicative action, else -1)."""

    x: jax.Array
    human: jax.Array


class StepInfo(NamedTuple):
    s: jax.Array  # true state before the step
    s_next: jax.Array
    h: jax.Array  # the human's action (or human option) in the executed joint action
    valid: jax.Array
    final: jax.Array  # the step completed the task
    communicated: jax.Array
    option: jax.Array  # the action was an option
    primitive_steps: jax.Array  # primitive time steps the action took
    bonus: jax.Array  # 1.0 on the step completing the preferred root block first (float32)


@dataclasses.dataclass(frozen=True, eq=False)
class HTMEnv:
    """A built environment: static metadata plus numpy tables (hashable by identity, so it can
    be a static argument of jitted functions).

    Attributes:
        task, prefs: what it was built from. scheme: who picks first (see module docstring).
        robot_actions, human_actions: action names (``R``, ``H``).
        num_comm: communicative robot actions (indices ``R .. R+num_comm-1``).
        states: ``(S,)`` descriptions ``(completed leaf indices, current leaf, k)``.
        obs_features: ``(X, D)`` 0/1 features of each observation index; feature_names (D,).
        obs_leaves: ``(X,)`` frozensets of leaves a state with that observation may be in
            (the current leaf, or the enabled leaves between leaves).
        robot_options, human_options: option names (empty without options).
        max_steps: decision-epoch cap per episode; max_path: most pair steps of a trajectory.
        order_block: index of the root child the ordering preference rewards (-1: none).
        tables: :class:`EnvParams` as numpy arrays.
    """

    task: Task
    prefs: Any
    scheme: str
    robot_actions: tuple[str, ...]
    human_actions: tuple[str, ...]
    num_comm: int
    states: tuple
    hyps: tuple
    obs_features: np.ndarray
    feature_names: tuple[str, ...]
    obs_leaves: tuple
    robot_options: tuple[str, ...]
    human_options: tuple[str, ...]
    max_steps: int
    max_path: int
    order_block: int
    tables: EnvParams
    observation: str = "objects+last"

    @property
    def num_states(self) -> int:
        return len(self.states)

    @property
    def num_obs(self) -> int:
        return int(self.obs_features.shape[0])

    @property
    def R(self) -> int:
        return len(self.robot_actions)

    @property
    def H(self) -> int:
        return len(self.human_actions)

    @property
    def num_robot_options(self) -> int:
        return len(self.robot_options)

    @property
    def num_human_options(self) -> int:
        return len(self.human_options)

    @property
    def has_options(self) -> bool:
        return bool(self.robot_options)

    def params(self) -> EnvParams:
        """The tables as jnp arrays (pass to :func:`reset` / :func:`step`)."""
        return jax.tree.map(jnp.asarray, self.tables)

    def describe_state(self, s: int) -> str:
        parts = []
        for done, cur, k in self.states[s]:
            names = [self.task.leaf_names[i] for i in sorted(done)]
            where = "between leaves" if cur < 0 else f"in {self.task.leaf_names[cur]!r} step {k}"
            parts.append(f"done={names}, {where}")
        return " OR ".join(parts)


def _objects_of(action_names: Sequence[str], inventory: Sequence[str]) -> list[int]:
    out = []
    for a in action_names:
        obj = a[len("bring "):] if a.startswith("bring ") else None
        out.append(list(inventory).index(obj) if obj in inventory else -1)
    return out


def build_env(
    task: Task,
    prefs: JointPreferenceSet | PreferenceSet,
    scheme: str = "human_watch",
    *,
    observation: str = "objects+last",
    num_comm: int = 0,
    options: Any = None,
    order_preference: str | int | None = None,
    max_steps: int | None = None,
) -> HTMEnv:
    """Enumerates the reachable task states of ``task`` under ``prefs`` and tabulates the
    dynamics (see the module docstring).

    Args:
        task: the HTM.
        prefs: a :class:`JointPreferenceSet` (Table 5.2) or a label :class:`PreferenceSet`
            (single-agent baseline: the human always does "no action").
        scheme: ``"human_watch"``, ``"robot_watch"`` or ``"communicative"``.
        observation: ``"objects+last"`` (default: the object-presence features plus the last
            joint action), ``"objects"`` (the object-presence features only; needs the task's
            object model like the default) or ``"state"`` (every task state observed exactly).
        num_comm: number of communicative robot actions (``"communicative"`` only; >= 1 there).
        options: an :class:`hrcjax.rl.options.OptionSet` (HMAB-RL), or None.
        order_preference: ordering preference (Alg 1): ``"legs_first"`` / ``"back_first"``
            (the root child holding ``gather parts leg 1`` / ``gather parts back left``), a
            root-child index, or None / ``"none"``.
        max_steps: decision epochs per episode (default ``20 * max_path``).
    """
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; expected one of {SCHEMES}")
    if scheme == "communicative" and num_comm < 1:
        raise ValueError("the communicative scheme needs num_comm >= 1")
    if scheme != "communicative" and num_comm:
        raise ValueError("communicative actions need scheme='communicative'")
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
    if isinstance(prefs, JointPreferenceSet):
        robot_actions, human_actions = prefs.robot_actions, prefs.human_actions
        pair_fn = _joint_pair_fn(prefs, task)
    elif isinstance(prefs, PreferenceSet):
        robot_actions, human_actions = prefs.behaviours, ("no action",)
        pair_fn = _label_pair_fn(prefs, task)
    else:
        raise TypeError(f"prefs must be a (Joint)PreferenceSet, got {type(prefs).__name__}")
    R, H = len(robot_actions), len(human_actions)

    order_block = _order_block(task, order_preference)
    blocks = [frozenset(task.leaf_index(lf.name) for lf in _iter_leaves(c))
              for c in task.root.children] if order_block >= 0 else []

    # ---- leaf-level hypotheses (D, cur, k): the HTM executed pair by pair
    def enabled_probs(done: frozenset[int]) -> dict[int, float]:
        probs = next_leaf_probabilities(task, sorted(done))
        return {task.leaf_index(n): p for n, p in probs.items() if p > 0}

    hyps: list[tuple] = [(frozenset(), -1, 0)]
    hindex = {hyps[0]: 0}
    hconts: list[list[tuple[int, int, int, float, int, bool]]] = []
    i = 0
    while i < len(hyps):
        done, cur, k = hyps[i]
        row = []
        items = sorted(enabled_probs(done).items()) if cur < 0 else [(cur, 1.0)]
        for leaf, p in items:
            pairs = pair_fn(done, leaf)
            kk = 0 if cur < 0 else k
            r, h = pairs[kk]
            completes = kk + 1 == len(pairs)
            nxt = (done | {leaf}, -1, 0) if completes else (done, leaf, kk + 1)
            if nxt not in hindex:
                hindex[nxt] = len(hyps)
                hyps.append(nxt)
            row.append((leaf, r, h, p, hindex[nxt], completes))
        hconts.append(row)
        i += 1
        if len(hyps) > 200_000:
            raise ValueError("task has more than 200000 reachable states; too large to tabulate")
    Y = len(hyps)
    for (done, cur, _), row in zip(hyps, hconts, strict=True):
        if cur < 0 and Y < 5000:
            want = enabled_leaves(task, sorted(done))
            if {task.leaf_names[c[0]] for c in row} != set(want):
                raise AssertionError("next-leaf distribution disagrees with enabled_leaves")

    # ---- observation model
    use_objects = observation in ("objects", "objects+last")
    if use_objects:
        model = object_model(task)
        inventory = list(model.inventory)
        caps = [model.inventory[o] for o in inventory]
        robj = _objects_of(robot_actions, inventory)
        hobj = _objects_of(human_actions, inventory)
        hold_leaf = {task.leaf_index(n) for n in model.hold}
        flags = [inventory.index(o) for o in model.step_flags]
        feature_names = tuple(object_feature_names(model))
        if observation == "objects+last":
            feature_names += tuple(f"robot did {a}" for a in robot_actions)
            feature_names += tuple(f"human did {a}" for a in human_actions)
    else:
        caps, feature_names = [], ()

    def features(counts, last) -> tuple:
        if not use_objects:
            return ()
        f = [int(counts[j] > k) for j, c in enumerate(caps) for k in range(c)]
        hold, now_flags, last_r, last_h = 0, [0] * len(flags), [0] * R, [0] * H
        if last is not None:
            (r, h), held_leaf = last
            hold = int(robot_actions[r] == "hold" or human_actions[h] == "hold" or held_leaf)
            now = {robj[r], hobj[h]}
            now_flags = [int(o in now) for o in flags]
            last_r[r], last_h[h] = 1, 1
        out = (*f, hold, *now_flags)
        if observation == "objects+last":
            out += (*last_r, *last_h)
        return out

    # ---- belief states: the hypotheses consistent with the executed pairs (weighted by the
    # HTM sampler), plus the observation
    def bkey(weights: dict[int, float], counts, last) -> tuple:
        tot = sum(weights.values())
        hw_ = tuple(sorted((y, round(w / tot, 9)) for y, w in weights.items()))
        return (hw_, counts, features(counts, last))

    start = bkey({0: 1.0}, (0,) * len(caps), None)
    keys: list[tuple] = [start]
    index = {start: 0}
    conts: list[list[tuple[int, int, int, float]]] = []  # per belief: (-1, r, h, p)
    nexts: list[list[int]] = []
    k_i = 0
    while k_i < len(keys):
        hw_, counts, _ = keys[k_i]
        acc: dict[tuple[int, int], dict[int, float]] = {}
        held: dict[tuple[int, int], bool] = {}
        for y, w in hw_:
            for leaf, r, h, p, ny, completes in hconts[y]:
                d = acc.setdefault((r, h), {})
                d[ny] = d.get(ny, 0.0) + w * p
                held[(r, h)] = held.get((r, h), False) or (completes and use_objects
                                                          and leaf in hold_leaf)
        row_c, row_n = [], []
        for (r, h), d in sorted(acc.items()):
            c = list(counts)
            if use_objects:
                for o in (robj[r], hobj[h]):
                    if o >= 0:
                        c[o] = min(c[o] + 1, caps[o])
            nkey = bkey(d, tuple(c), ((r, h), held[(r, h)]))
            if nkey not in index:
                index[nkey] = len(keys)
                keys.append(nkey)
            row_c.append((-1, r, h, float(sum(d.values()))))
            row_n.append(index[nkey])
        conts.append(row_c)
        nexts.append(row_n)
        k_i += 1
        if len(keys) > 200_000:
            raise ValueError("task has more than 200000 reachable states; too large to tabulate")

    S = len(keys)
    K = max(1, max(len(c) for c in conts))
    terminal = np.array([len(c) == 0 for c in conts])

    # observations
    if use_objects:
        uniq: dict[tuple, int] = {}
        obs = np.array([uniq.setdefault(key[2], len(uniq)) for key in keys], np.int32)
        obs_features = np.array(list(uniq), np.int8).reshape(len(uniq), -1)
    else:
        obs = np.arange(S, dtype=np.int32)
        obs_features = np.eye(S, dtype=np.int8)
    X = obs_features.shape[0]
    obs_leaves = [set() for _ in range(X)]
    for s, key in enumerate(keys):
        for y, _ in key[0]:
            obs_leaves[obs[s]].update(task.leaf_names[c[0]] for c in hconts[y])

    cont_pair = np.full((S, K, 2), -1, np.int32)
    cont_p = np.zeros((S, K), np.float32)
    for s in range(S):
        for j, (_, r, h, p) in enumerate(conts[s]):
            cont_pair[s, j], cont_p[s, j] = (r, h), p

    def block_state(s: int) -> tuple[bool, bool]:
        """(preferred block finished in every hypothesis, some other block finished)."""
        ds = [hyps[y][0] for y, _ in keys[s][0]]
        pref = all(blocks[order_block] <= d for d in ds)
        other = any(b <= d for d in ds for j, b in enumerate(blocks) if j != order_block)
        return pref, other

    valid = np.zeros((S, R, H), bool)
    trans_next = np.tile(np.arange(S, dtype=np.int32)[:, None, None, None], (1, R, H, 1))
    bonus = np.zeros((S, R, H, 1), np.float32)
    h_marg = np.zeros((S, H), np.float64)
    hw = np.zeros((S, R, H), np.float64)
    for s in range(S):
        for (_, r, h, p), n in zip(conts[s], nexts[s], strict=True):
            valid[s, r, h] = True
            trans_next[s, r, h, 0] = n
            h_marg[s, h] += p
            hw[s, r, h] += p
            if order_block >= 0:
                p0, o0 = block_state(s)
                p1, _ = block_state(n)
                bonus[s, r, h, 0] = float(p1 and not p0 and not o0)
    h_marg[terminal, -1] = 1.0
    for s in range(S):
        for r in range(R):
            if hw[s, r].sum() > 0:
                hw[s, r] /= hw[s, r].sum()
            else:  # no continuation for r: the human does its own intended action
                hw[s, r] = h_marg[s] / h_marg[s].sum()
    hw_cdf = np.cumsum(hw, axis=-1).astype(np.float32)
    hw_cdf[..., -1] = 1.0
    h_cdf = np.cumsum(h_marg / h_marg.sum(-1, keepdims=True), axis=-1).astype(np.float32)
    h_cdf[:, -1] = 1.0

    # hypothesis tables (test paths follow one leaf-level trajectory)
    Kh = max(1, max(len(c) for c in hconts))
    hyp_cur = np.array([y[1] for y in hyps], np.int32)
    hyp_leaf = np.full((Y, Kh), -1, np.int32)
    hyp_pair = np.full((Y, Kh, 2), -1, np.int32)
    hyp_next = np.tile(np.arange(Y, dtype=np.int32)[:, None], (1, Kh))
    for y, row in enumerate(hconts):
        for j, (leaf, r, h, _, ny, _) in enumerate(row):
            hyp_leaf[y, j], hyp_pair[y, j], hyp_next[y, j] = leaf, (r, h), ny
    hyp_terminal = np.array([len(c) == 0 for c in hconts])

    longest = np.zeros(S, np.int64)
    for s in reversed(_topo(nexts)):
        longest[s] = 0 if terminal[s] else 1 + max(longest[n] for n in nexts[s])
    max_path = int(longest[0])

    if options is not None:
        from hrcjax.rl.options import tabulate_options

        ot = tabulate_options(options, robot_actions, human_actions, conts, nexts, terminal)
        robot_options, human_options = ot["robot_names"], ot["human_names"]
        opt_arrays = {k: ot[k] for k in ("opt_valid", "opt_next", "opt_final", "opt_hw_cdf",
                                         "opt_len", "opt_pairs")}
    else:
        robot_options, human_options = (), ()
        opt_arrays = {
            "opt_valid": np.zeros((S, 1, 1), bool),
            "opt_next": np.tile(np.arange(S, dtype=np.int32)[:, None, None, None], (1, 1, 1, 1)),
            "opt_final": np.zeros((S, 1, 1, 1), bool),
            "opt_hw_cdf": np.ones((S, 1, 1), np.float32),
            "opt_len": np.ones((1, 1), np.int32),
            "opt_pairs": np.full((1, 1, 1, 2), -1, np.int32),
        }

    tables = EnvParams(
        start=np.int32(0), terminal=terminal, obs=obs, cont_pair=cont_pair, cont_p=cont_p,
        valid=valid, robot_valid=valid.any(-1), trans_next=trans_next,
        trans_cdf=np.ones((S, R, H, 1), np.float32), bonus=bonus, hw_cdf=hw_cdf, h_cdf=h_cdf,
        hyp_cur=hyp_cur, hyp_leaf=hyp_leaf, hyp_pair=hyp_pair, hyp_next=hyp_next,
        hyp_terminal=hyp_terminal, **opt_arrays,
    )
    if max_steps is None:
        max_steps = 20 * max(1, max_path)
    if max_steps < max_path:
        raise ValueError(f"max_steps={max_steps} is below the longest path {max_path}")
    return HTMEnv(
        task=task, prefs=prefs, scheme=scheme, robot_actions=tuple(robot_actions),
        human_actions=tuple(human_actions), num_comm=int(num_comm),
        states=tuple(tuple(hyps[y] for y, _ in key[0]) for key in keys),
        hyps=tuple(hyps), obs_features=obs_features, feature_names=feature_names,
        obs_leaves=tuple(frozenset(o) for o in obs_leaves),
        robot_options=tuple(robot_options), human_options=tuple(human_options),
        max_steps=int(max_steps), max_path=max_path, order_block=order_block, tables=tables,
        observation=observation,
    )


def _iter_leaves(node: Node):
    if isinstance(node, Leaf):
        yield node
    else:
        for c in node.children:
            yield from _iter_leaves(c)


def _order_block(task: Task, pref: str | int | None) -> int:
    if pref is None or pref == "none":
        return -1
    root = task.root
    if isinstance(root, Leaf) or len(root.children) < 2 or not isinstance(root, Parallel):
        raise ValueError("an ordering preference needs a parallel root with >= 2 children")
    if isinstance(pref, int | np.integer):
        if not 0 <= pref < len(root.children):
            raise ValueError(f"order_preference block {pref} out of range")
        return int(pref)
    anchors = {"legs_first": "gather parts leg 1", "back_first": "gather parts back left"}
    name = anchors.get(pref, pref)
    for i, c in enumerate(root.children):
        if any(lf.name == name for lf in _iter_leaves(c)):
            return i
    raise ValueError(
        f"unknown order_preference {pref!r}: use 'legs_first', 'back_first', 'none', a root "
        "child index, or a leaf name"
    )


def _topo(nexts: list[list[int]]) -> list[int]:
    """A topological order of the (acyclic) state graph."""
    order, seen = [], [False] * len(nexts)
    for root in range(len(nexts)):
        if seen[root]:
            continue
        stack = [(root, iter(nexts[root]))]
        seen[root] = True
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                order.append(node)
                stack.pop()
            elif not seen[nxt]:
                seen[nxt] = True
                stack.append((nxt, iter(nexts[nxt])))
    return order[::-1]


# --------------------------------------------------------------------------------------------
# Run time


def _sample(cdf: jax.Array, u: jax.Array) -> jax.Array:
    """Index drawn from a cumulative distribution with one uniform ``u``."""
    return jnp.minimum(jnp.sum(cdf <= u), cdf.shape[-1] - 1).astype(jnp.int32)


def _observe(env: HTMEnv, p: EnvParams, st: EnvState) -> Obs:
    x = p.obs[st.s]
    if env.scheme == "robot_watch":
        return Obs(x, st.h)
    if env.scheme == "communicative":
        return Obs(x, st.reply)
    return Obs(x, jnp.int32(-1))


def reset(key: jax.Array, env: HTMEnv, params: EnvParams) -> tuple[Obs, EnvState]:
    """Starts an episode. ``env`` is static. Returns (observation, state)."""
    return reset_u(jax.random.uniform(key), env, params)


def reset_u(u: jax.Array, env: HTMEnv, params: EnvParams) -> tuple[Obs, EnvState]:
    """:func:`reset` driven by one uniform ``u`` instead of a key."""
    s = params.start
    h = _sample(params.h_cdf[s], u) if env.scheme != "human_watch" else jnp.int32(-1)
    st = EnvState(s=s, h=h, reply=jnp.int32(-1), t=jnp.int32(0))
    return _observe(env, params, st), st


def step(
    key: jax.Array, env: HTMEnv, state: EnvState, action: jax.Array, params: EnvParams
) -> tuple[Obs, EnvState, jax.Array, StepInfo]:
    """One decision epoch.

    Args:
        key: PRNG key of this step (the human's choices).
        env: the environment (static).
        state: :class:`EnvState`.
        action: int32 robot action: ``0..R-1`` primitives, ``R..R+num_comm-1`` communicative
            (communicative scheme), ``R..R+OR-1`` robot options (env with options).
        params: :meth:`HTMEnv.params`.

    Returns:
        ``(obs, state', done, info)``; ``done`` is True when the task finished or the episode
        cap was reached. Rewards are the algorithm's (:mod:`hrcjax.rl.algorithms`), computed
        from ``info``.
    """
    return step_u(jax.random.uniform(key, (3,)), env, state, action, params)


def step_u(
    u: jax.Array, env: HTMEnv, state: EnvState, action: jax.Array, params: EnvParams
) -> tuple[Obs, EnvState, jax.Array, StepInfo]:
    """:func:`step` driven by three uniforms ``u (3,)`` instead of a key."""
    u_h, u_j, u_next = u[0], u[1], u[2]
    s = state.s
    R, _H = env.R, env.H
    J = params.trans_next.shape[-1]
    prim = action < R
    a = jnp.clip(action, 0, R - 1)
    communicated = jnp.bool_(False)
    option = jnp.bool_(False)
    n_prim = jnp.int32(1)
    if env.scheme == "human_watch":
        hj = _sample(params.hw_cdf[s, a], u_h)
        h, j = hj // J, hj % J
        s_prim = params.trans_next[s, a, h, j]
        v_prim = params.valid[s, a, h]
        bonus = params.bonus[s, a, h, j]
        if env.has_options:
            o = jnp.clip(action - R, 0, env.num_robot_options - 1)
            Jo = params.opt_next.shape[-1]
            ohj = _sample(params.opt_hw_cdf[s, o], u_h)
            oh, oj = ohj // Jo, ohj % Jo
            v_opt = params.opt_valid[s, o, oh]
            s_opt = params.opt_next[s, o, oh, oj]
            option = ~prim
            h = jnp.where(prim, h, oh)
            s_next = jnp.where(prim, s_prim, s_opt)
            valid = jnp.where(prim, v_prim, v_opt)
            n_prim = jnp.where(prim | ~v_opt, 1, params.opt_len[o, oh])
            bonus = jnp.where(prim, bonus, 0.0)
        else:
            s_next, valid = s_prim, v_prim
    else:
        h = state.h
        j = _sample(params.trans_cdf[s, a, h], u_j)
        s_next = params.trans_next[s, a, h, j]
        valid = params.valid[s, a, h]
        bonus = params.bonus[s, a, h, j]
        if env.scheme == "communicative":
            communicated = ~prim
            s_next = jnp.where(communicated, s, s_next)
            valid = valid | communicated
            bonus = jnp.where(communicated, 0.0, bonus)
    final = params.terminal[s_next] & ~params.terminal[s]
    t = state.t + 1
    if env.scheme == "human_watch":
        h_next = jnp.int32(-1)
        reply = jnp.int32(-1)
    else:
        fresh = _sample(params.h_cdf[s_next], u_next)
        h_next = jnp.where(communicated, h, fresh)
        reply = jnp.where(communicated, h, -1)
    new = EnvState(s=s_next, h=h_next, reply=reply, t=t)
    done = params.terminal[s_next] | (t >= env.max_steps)
    info = StepInfo(s=s, s_next=s_next, h=h, valid=valid, final=final,
                    communicated=communicated, option=option, primitive_steps=n_prim,
                    bonus=bonus)
    return _observe(env, params, new), new, done, info
