"""Build time of the Ch 5 HTM environment (thesis Ch 5, Secs 5.3-5.5): enumerate the
reachable task states of a task under a preference set and tabulate the dynamics.

:func:`build_env` runs once per task, preference set and scheme, in plain Python/NumPy, and
composes one function per phase:

1. ``_action_space`` -- the robot and human actions and each leaf's joint pair list
   (Table 5.2, or one (behaviour, "no action") pair per wanted behaviour of a label set);
2. ``_leaf_hypotheses`` -- the leaf-level hypotheses ``(D, c, k)`` reachable pair by pair,
   with the HTM sampler's probability of each continuation;
3. ``_observation_model`` -- the object-presence features of a pair history;
4. ``_belief_states`` -- the task states: the hypotheses consistent with the executed pairs
   (weighted) plus the observation they show;
5. ``_observation_tables``, ``_continuation_tables``, ``_transition_tables``,
   ``_order_bonus``, ``_hypothesis_tables``, ``_longest_path`` and
   ``_option_tables`` -- the arrays of :class:`hrcjax.rl.env.EnvParams`.

The semantics are in :mod:`hrcjax.rl.env` and ``docs/rl_environment.md``; the run time
(:func:`hrcjax.rl.env.reset`, :func:`hrcjax.rl.env.step`) only gathers from these tables.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from hrcjax.rl.env import OBSERVATIONS, SCHEMES, EnvParams, HTMEnv
from hrcjax.rl.options import OptionSet, tabulate_options
from hrcjax.tasks.htm import Leaf, Node, Parallel, Task, enabled_leaves, next_leaf_probabilities
from hrcjax.tasks.observations import object_feature_names, object_model
from hrcjax.tasks.preference_sets import (
    JointPreferenceSet,
    PreferenceSet,
    compile_preferences,
    joint_pair_table,
    label_matrix,
)
from hrcjax.tasks.resolve import PreferencesLike, TaskLike, resolve_preferences, resolve_task

__all__ = ["build_env"]

_MAX_STATES = 200_000

PairFn = Callable[[frozenset[int], int], tuple[tuple[int, int], ...]]
"""``(completed leaves, leaf) -> the leaf's joint (robot, human) pairs``."""


def build_env(
    task: TaskLike,
    prefs: PreferencesLike,
    scheme: str = "human_watch",
    *,
    observation: str = "objects+last",
    num_comm: int = 0,
    options: OptionSet | None = None,
    order_preference: str | int | None = None,
    max_steps: int | None = None,
) -> HTMEnv:
    """Enumerates the reachable task states of ``task`` under ``prefs`` and tabulates the
    dynamics (see :mod:`hrcjax.rl.env`).

    Args:
        task: the HTM: a :class:`Task`, a built-in task name or a task file's path
            (:func:`hrcjax.tasks.resolve.resolve_task`).
        prefs: a :class:`JointPreferenceSet` (Table 5.2) or a label :class:`PreferenceSet`
            (single-agent baseline: the human always does "no action"), or a built-in
            preference-set name or a preference file's path
            (:func:`hrcjax.tasks.resolve.resolve_preferences`).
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
    _check_arguments(scheme, observation, num_comm)
    task, prefs = resolve_task(task), resolve_preferences(prefs)
    robot_actions, human_actions, pair_fn = _action_space(task, prefs)
    order_block = _order_block(task, order_preference)
    hyps = _leaf_hypotheses(task, pair_fn)
    model = _observation_model(task, observation, robot_actions, human_actions)
    beliefs = _belief_states(hyps, model)
    obs, obs_features, obs_leaves = _observation_tables(task, hyps, beliefs, model)
    max_path = _longest_path(beliefs)
    if max_steps is None:
        max_steps = 20 * max(1, max_path)
    if max_steps < max_path:
        raise ValueError(f"max_steps={max_steps} is below the longest path {max_path}")
    R, H = len(robot_actions), len(human_actions)
    robot_options, human_options, opt_arrays = _option_tables(
        options, robot_actions, human_actions, beliefs)
    valid, trans_next, hw_cdf, h_cdf = _transition_tables(beliefs, R, H)
    tables = EnvParams(
        start=np.int32(0), terminal=beliefs.terminal, obs=obs,
        **_continuation_tables(beliefs), valid=valid, robot_valid=valid.any(-1),
        trans_next=trans_next, trans_cdf=np.ones(trans_next.shape, np.float32),
        bonus=_order_bonus(task, hyps, beliefs, order_block, R, H), hw_cdf=hw_cdf,
        h_cdf=h_cdf, **_hypothesis_tables(hyps), **opt_arrays,
    )
    return HTMEnv(
        task=task, prefs=prefs, scheme=scheme, robot_actions=tuple(robot_actions),
        human_actions=tuple(human_actions), num_comm=int(num_comm),
        states=tuple(tuple(hyps.hyps[y] for y, _ in key[0]) for key in beliefs.keys),
        hyps=tuple(hyps.hyps), obs_features=obs_features, feature_names=model.names,
        obs_leaves=obs_leaves, robot_options=tuple(robot_options),
        human_options=tuple(human_options), max_steps=int(max_steps), max_path=max_path,
        order_block=order_block, tables=tables, observation=observation,
    )


def _check_arguments(scheme: str, observation: str, num_comm: int) -> None:
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; expected one of {SCHEMES}")
    if scheme == "communicative" and num_comm < 1:
        raise ValueError("the communicative scheme needs num_comm >= 1")
    if scheme != "communicative" and num_comm:
        raise ValueError("communicative actions need scheme='communicative'")
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")


# --------------------------------------------------------------------------------------------
# Phase 1: actions and pair lists


def _action_space(
    task: Task, prefs: JointPreferenceSet | PreferenceSet
) -> tuple[tuple[str, ...], tuple[str, ...], PairFn]:
    """(robot actions, human actions, pair list of each leaf)."""
    if isinstance(prefs, JointPreferenceSet):
        return prefs.robot_actions, prefs.human_actions, _joint_pair_fn(prefs, task)
    if isinstance(prefs, PreferenceSet):
        return prefs.behaviours, ("no action",), _label_pair_fn(prefs, task)
    raise TypeError(f"prefs must be a (Joint)PreferenceSet, got {type(prefs).__name__}")


def _joint_pair_fn(prefs: JointPreferenceSet, task: Task) -> PairFn:
    table, counts = joint_pair_table(prefs, task)
    lists = [tuple((int(r), int(h)) for r, h in table[leaf, : counts[leaf]])
             for leaf in range(task.num_leaves)]
    return lambda done, leaf: lists[leaf]


def _label_pair_fn(prefs: PreferenceSet, task: Task) -> PairFn:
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


def _iter_leaves(node: Node):
    if isinstance(node, Leaf):
        yield node
    else:
        for c in node.children:
            yield from _iter_leaves(c)


def _order_block(task: Task, pref: str | int | None) -> int:
    """Index of the root child the ordering preference rewards (-1: none)."""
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


# --------------------------------------------------------------------------------------------
# Phase 2: leaf-level hypotheses


class _Hypotheses(NamedTuple):
    """``hyps[y] = (completed leaves D, current leaf c or -1, k)``; ``conts[y]`` its
    continuations ``(leaf, r, h, probability, next hypothesis, completes the leaf)``."""

    hyps: list[tuple[frozenset[int], int, int]]
    conts: list[list[tuple[int, int, int, float, int, bool]]]


def _leaf_hypotheses(task: Task, pair_fn: PairFn) -> _Hypotheses:
    """The HTM executed pair by pair from the empty hypothesis (breadth first)."""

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
        if len(hyps) > _MAX_STATES:
            raise ValueError("task has more than 200000 reachable states; too large to tabulate")
    Y = len(hyps)
    for (done, cur, _), row in zip(hyps, hconts, strict=True):
        if cur < 0 and Y < 5000:
            want = enabled_leaves(task, sorted(done))
            if {task.leaf_names[c[0]] for c in row} != set(want):
                raise AssertionError("next-leaf distribution disagrees with enabled_leaves")
    return _Hypotheses(hyps, hconts)


# --------------------------------------------------------------------------------------------
# Phase 3: observation model


@dataclasses.dataclass(frozen=True)
class _ObservationModel:
    """Object-presence features of a pair history (``enabled`` False: ``"state"``, no
    features). ``caps``: per inventory object, how many can be brought; ``robj``/``hobj``: the
    object each robot / human action brings (-1: none); ``flags``: the objects with a "brought
    at this step" feature; ``hold_leaf``: leaves whose completion counts as a hold."""

    enabled: bool
    with_last: bool
    robot_actions: tuple[str, ...]
    human_actions: tuple[str, ...]
    caps: tuple[int, ...] = ()
    robj: tuple[int, ...] = ()
    hobj: tuple[int, ...] = ()
    hold_leaf: frozenset[int] = frozenset()
    flags: tuple[int, ...] = ()
    names: tuple[str, ...] = ()

    def counts_after(self, counts: tuple[int, ...], r: int, h: int) -> tuple[int, ...]:
        """The brought-object counts after pair ``(r, h)`` (capped)."""
        c = list(counts)
        if self.enabled:
            for o in (self.robj[r], self.hobj[h]):
                if o >= 0:
                    c[o] = min(c[o] + 1, self.caps[o])
        return tuple(c)

    def holds(self, leaf: int, completes: bool) -> bool:
        return completes and self.enabled and leaf in self.hold_leaf

    def features(self, counts: tuple[int, ...], last: Any) -> tuple:
        """``last``: None at the start, else ``((r, h), the pair completed a hold leaf)``."""
        if not self.enabled:
            return ()
        R, H = len(self.robot_actions), len(self.human_actions)
        f = [int(counts[j] > k) for j, c in enumerate(self.caps) for k in range(c)]
        hold, now_flags, last_r, last_h = 0, [0] * len(self.flags), [0] * R, [0] * H
        if last is not None:
            (r, h), held_leaf = last
            hold = int(self.robot_actions[r] == "hold" or self.human_actions[h] == "hold"
                       or held_leaf)
            now = {self.robj[r], self.hobj[h]}
            now_flags = [int(o in now) for o in self.flags]
            last_r[r], last_h[h] = 1, 1
        out = (*f, hold, *now_flags)
        if self.with_last:
            out += (*last_r, *last_h)
        return out


def _objects_of(action_names: Sequence[str], inventory: Sequence[str]) -> tuple[int, ...]:
    out = []
    for a in action_names:
        obj = a[len("bring "):] if a.startswith("bring ") else None
        out.append(list(inventory).index(obj) if obj in inventory else -1)
    return tuple(out)


def _observation_model(task: Task, observation: str, robot_actions: Sequence[str],
                       human_actions: Sequence[str]) -> _ObservationModel:
    base = dict(with_last=observation == "objects+last", robot_actions=tuple(robot_actions),
                human_actions=tuple(human_actions))
    if observation not in ("objects", "objects+last"):
        return _ObservationModel(enabled=False, **base)
    model = object_model(task)
    inventory = list(model.inventory)
    names = tuple(object_feature_names(model))
    if observation == "objects+last":
        names += tuple(f"robot did {a}" for a in robot_actions)
        names += tuple(f"human did {a}" for a in human_actions)
    return _ObservationModel(
        enabled=True, caps=tuple(model.inventory[o] for o in inventory),
        robj=_objects_of(robot_actions, inventory), hobj=_objects_of(human_actions, inventory),
        hold_leaf=frozenset(task.leaf_index(n) for n in model.hold),
        flags=tuple(inventory.index(o) for o in model.step_flags), names=names, **base)


# --------------------------------------------------------------------------------------------
# Phase 4: task (belief) states


class _Beliefs(NamedTuple):
    """``keys[s] = (((hypothesis, weight), ...), object counts, features)``; ``conts[s]`` the
    valid joint pairs ``(-1, r, h, the human's probability)``; ``nexts[s]`` their next
    states; ``terminal (S,)``."""

    keys: list[tuple]
    conts: list[list[tuple[int, int, int, float]]]
    nexts: list[list[int]]
    terminal: np.ndarray


def _belief_states(hyps: _Hypotheses, model: _ObservationModel) -> _Beliefs:
    """The hypotheses consistent with the executed pairs (weighted by the HTM sampler), plus
    the observation, enumerated breadth first from the start."""

    def bkey(weights: dict[int, float], counts, last) -> tuple:
        tot = sum(weights.values())
        hw_ = tuple(sorted((y, round(w / tot, 9)) for y, w in weights.items()))
        return (hw_, counts, model.features(counts, last))

    start = bkey({0: 1.0}, (0,) * len(model.caps), None)
    keys: list[tuple] = [start]
    index = {start: 0}
    conts: list[list[tuple[int, int, int, float]]] = []
    nexts: list[list[int]] = []
    k_i = 0
    while k_i < len(keys):
        hw_, counts, _ = keys[k_i]
        acc: dict[tuple[int, int], dict[int, float]] = {}
        held: dict[tuple[int, int], bool] = {}
        for y, w in hw_:
            for leaf, r, h, p, ny, completes in hyps.conts[y]:
                d = acc.setdefault((r, h), {})
                d[ny] = d.get(ny, 0.0) + w * p
                held[(r, h)] = held.get((r, h), False) or model.holds(leaf, completes)
        row_c, row_n = [], []
        for (r, h), d in sorted(acc.items()):
            nkey = bkey(d, model.counts_after(counts, r, h), ((r, h), held[(r, h)]))
            if nkey not in index:
                index[nkey] = len(keys)
                keys.append(nkey)
            row_c.append((-1, r, h, float(sum(d.values()))))
            row_n.append(index[nkey])
        conts.append(row_c)
        nexts.append(row_n)
        k_i += 1
        if len(keys) > _MAX_STATES:
            raise ValueError("task has more than 200000 reachable states; too large to tabulate")
    terminal = np.array([len(c) == 0 for c in conts])
    return _Beliefs(keys, conts, nexts, terminal)


# --------------------------------------------------------------------------------------------
# Phase 5: tables


def _observation_tables(
    task: Task, hyps: _Hypotheses, b: _Beliefs, model: _ObservationModel
) -> tuple[np.ndarray, np.ndarray, tuple[frozenset[str], ...]]:
    """``obs (S,)`` observation index of each state, ``obs_features (X, D)`` and
    ``obs_leaves (X,)`` (the leaves a state with that observation may be in)."""
    S = len(b.keys)
    if model.enabled:
        uniq: dict[tuple, int] = {}
        obs = np.array([uniq.setdefault(key[2], len(uniq)) for key in b.keys], np.int32)
        obs_features = np.array(list(uniq), np.int8).reshape(len(uniq), -1)
    else:
        obs = np.arange(S, dtype=np.int32)
        obs_features = np.eye(S, dtype=np.int8)
    obs_leaves = [set() for _ in range(obs_features.shape[0])]
    for s, key in enumerate(b.keys):
        for y, _ in key[0]:
            obs_leaves[obs[s]].update(task.leaf_names[c[0]] for c in hyps.conts[y])
    return obs, obs_features, tuple(frozenset(o) for o in obs_leaves)


def _continuation_tables(b: _Beliefs) -> dict[str, np.ndarray]:
    """``cont_pair (S, K, 2)`` and ``cont_p (S, K)``: each state's valid pairs."""
    S = len(b.keys)
    K = max(1, max(len(c) for c in b.conts))
    cont_pair = np.full((S, K, 2), -1, np.int32)
    cont_p = np.zeros((S, K), np.float32)
    for s in range(S):
        for j, (_, r, h, p) in enumerate(b.conts[s]):
            cont_pair[s, j], cont_p[s, j] = (r, h), p
    return {"cont_pair": cont_pair, "cont_p": cont_p}


def _transition_tables(
    b: _Beliefs, R: int, H: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``valid (S, R, H)``, ``trans_next (S, R, H, 1)`` (``s`` where invalid), the human-watch
    ``hw_cdf (S, R, H)`` (the human's pair given the robot's action; its own intended action
    when none continues ``r``) and ``h_cdf (S, H)`` (the human's own action)."""
    S = len(b.keys)
    valid = np.zeros((S, R, H), bool)
    trans_next = np.tile(np.arange(S, dtype=np.int32)[:, None, None, None], (1, R, H, 1))
    h_marg = np.zeros((S, H), np.float64)
    hw = np.zeros((S, R, H), np.float64)
    for s in range(S):
        for (_, r, h, p), n in zip(b.conts[s], b.nexts[s], strict=True):
            valid[s, r, h] = True
            trans_next[s, r, h, 0] = n
            h_marg[s, h] += p
            hw[s, r, h] += p
    h_marg[b.terminal, -1] = 1.0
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
    return valid, trans_next, hw_cdf, h_cdf


def _order_bonus(task: Task, hyps: _Hypotheses, b: _Beliefs, order_block: int, R: int,
                 H: int) -> np.ndarray:
    """``bonus (S, R, H, 1)``: 1 on the step that completes the preferred root block before
    any other block (Alg 1's ordering preference); zeros without one."""
    S = len(b.keys)
    bonus = np.zeros((S, R, H, 1), np.float32)
    if order_block < 0:
        return bonus
    blocks = [frozenset(task.leaf_index(lf.name) for lf in _iter_leaves(c))
              for c in task.root.children]

    def block_state(s: int) -> tuple[bool, bool]:
        """(preferred block finished in every hypothesis, some other block finished)."""
        ds = [hyps.hyps[y][0] for y, _ in b.keys[s][0]]
        pref = all(blocks[order_block] <= d for d in ds)
        other = any(bl <= d for d in ds for j, bl in enumerate(blocks) if j != order_block)
        return pref, other

    for s in range(S):
        for (_, r, h, _), n in zip(b.conts[s], b.nexts[s], strict=True):
            p0, o0 = block_state(s)
            p1, _ = block_state(n)
            bonus[s, r, h, 0] = float(p1 and not p0 and not o0)
    return bonus


def _hypothesis_tables(hyps: _Hypotheses) -> dict[str, np.ndarray]:
    """The leaf-level hypothesis graph (test paths follow one leaf-level trajectory)."""
    Y = len(hyps.hyps)
    Kh = max(1, max(len(c) for c in hyps.conts))
    hyp_leaf = np.full((Y, Kh), -1, np.int32)
    hyp_pair = np.full((Y, Kh, 2), -1, np.int32)
    hyp_next = np.tile(np.arange(Y, dtype=np.int32)[:, None], (1, Kh))
    for y, row in enumerate(hyps.conts):
        for j, (leaf, r, h, _, ny, _) in enumerate(row):
            hyp_leaf[y, j], hyp_pair[y, j], hyp_next[y, j] = leaf, (r, h), ny
    return {"hyp_cur": np.array([y[1] for y in hyps.hyps], np.int32), "hyp_leaf": hyp_leaf,
            "hyp_pair": hyp_pair, "hyp_next": hyp_next,
            "hyp_terminal": np.array([len(c) == 0 for c in hyps.conts])}


def _longest_path(b: _Beliefs) -> int:
    """Most pair steps from the start to a terminal state."""
    longest = np.zeros(len(b.nexts), np.int64)
    for s in reversed(_topo(b.nexts)):
        longest[s] = 0 if b.terminal[s] else 1 + max(longest[n] for n in b.nexts[s])
    return int(longest[0])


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


def _option_tables(
    options: OptionSet | None, robot_actions: Sequence[str], human_actions: Sequence[str],
    b: _Beliefs,
) -> tuple[tuple[str, ...], tuple[str, ...], dict[str, np.ndarray]]:
    """(robot option names, human option names, the ``opt_*`` tables); one dummy, never
    valid option without options."""
    if options is not None:
        ot = tabulate_options(options, robot_actions, human_actions, b.conts, b.nexts,
                              b.terminal)
        arrays = {k: ot[k] for k in ("opt_valid", "opt_next", "opt_final", "opt_hw_cdf",
                                     "opt_len", "opt_pairs")}
        return ot["robot_names"], ot["human_names"], arrays
    S = len(b.keys)
    return (), (), {
        "opt_valid": np.zeros((S, 1, 1), bool),
        "opt_next": np.tile(np.arange(S, dtype=np.int32)[:, None, None, None], (1, 1, 1, 1)),
        "opt_final": np.zeros((S, 1, 1, 1), bool),
        "opt_hw_cdf": np.ones((S, 1, 1), np.float32),
        "opt_len": np.ones((1, 1), np.int32),
        "opt_pairs": np.full((1, 1, 1, 2), -1, np.int32),
    }
