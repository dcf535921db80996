"""Training of the Ch 5 algorithms (Algs 1-5) as one jitted call per batch of seeds, with the
Sec 5.6 evaluation at every checkpoint budget.

Training is ``lax.scan`` over checkpoint budgets and, between checkpoints, either

- ``inner="while"`` (default): one flat bounded ``while_loop`` of decision epochs in which
  every seed runs its own episodes back to back (auto-reset) until it has completed the
  segment's episodes; with ``unvisited="robot"`` each epoch is
  :func:`hrcjax.rl.steps.cached_step` and the uniforms come from the written-out threefry
  (:class:`hrcjax.rl.rng.RawRNG`), otherwise :func:`hrcjax.rl.steps.reference_step`; or
- ``inner="scan"``: a ``fori_loop`` over the episodes, each one :func:`run_episodes` call (a
  fixed-length, done-masked ``lax.scan`` of ``env.max_steps`` decision epochs of
  :func:`hrcjax.rl.steps.reference_step`).

All give bit-identical results (same keys per episode and step, :mod:`hrcjax.rl.rng`; masked
steps change nothing). Each episode starts where ``cfg.start`` says (Algs 1-5 "Start in state
s ∈ S", :mod:`hrcjax.rl.paths`); the flat loop draws random start states for
``START_CHUNK`` episodes of every seed at a time. :func:`train_curves` vmaps over seeds and
shards them across devices, each device running the loop of its own seeds
(:func:`hrcjax.sharding.per_device`).
The Q tables are evaluated (:mod:`hrcjax.rl.evaluation`) at every budget of one long run;
``protocol="independent"`` trains a fresh run per budget instead (the thesis's protocol).

Compilation: one program per (env, cfg, seeds, number of budgets, n_test). Sweeps of at most
:data:`SMALL_SWEEP_EPISODES` seed-episodes compile at XLA optimisation level 1 with the
elemental emitters (:func:`hrcjax.compile_options.brief_program`: faster to compile, the same
bits), larger ones with XLA's defaults (faster to run);
:func:`compile_curves` compiles a sweep's program ahead of the call, on a thread pool if given.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh

from hrcjax.compile_options import brief_program
from hrcjax.rl import evaluation
from hrcjax.rl.configs import AlgoConfig
from hrcjax.rl.env import EnvParams, EnvState, HTMEnv, Obs, observed_human
from hrcjax.rl.policy import Learner, init_learner
from hrcjax.rl.rng import RawRNG, episode_reset, step_uniforms, step_width, uses_threefry
from hrcjax.rl.rng import fold_in as rng_fold_in
from hrcjax.rl.rng import split as rng_split
from hrcjax.rl.steps import cached_step, init_row_values, reference_step
from hrcjax.sharding import make_mesh, per_device, shard_runs

__all__ = ["START_CHUNK", "EpisodeStats", "SMALL_SWEEP_EPISODES", "batch_for", "compile_curves",
           "per_device_batch", "run_episode", "run_episodes", "train", "train_batch",
           "train_batch_small", "train_curves"]


class EpisodeStats(NamedTuple):
    """Per-episode counts (int32): decision epochs, primitive steps, invalid actions, whether
    the task was completed; and the return (float32)."""

    decisions: jax.Array
    primitive_steps: jax.Array
    invalid: jax.Array
    completed: jax.Array
    ret: jax.Array


def _masked(done, new, old):
    """Per seed: ``old`` where ``done (N,)``, else ``new`` (pytrees with leading axis N)."""
    return jax.tree.map(
        lambda n, o: jnp.where(done.reshape(done.shape + (1,) * (n.ndim - done.ndim)), o, n),
        new, old)


def _varying(env: HTMEnv, obs: Obs, st: EnvState) -> tuple:
    """The fields of ``(obs, st)`` that can change under ``env``'s scheme: the observation,
    state and epoch, the pending human action but under human watch, the reply under
    communicative (the others are -1 throughout, and ``obs.human`` repeats ``h`` or the reply;
    :func:`hrcjax.rl.env.reset_u`, :func:`hrcjax.rl.env.step_u`). The flat loop carries only
    these: carried, a constant field cost a select and a copy per decision epoch."""
    return (obs.x, st.s, st.t, None if env.scheme == "human_watch" else st.h,
            st.reply if env.scheme == "communicative" else None)


def _rebuild(env: HTMEnv, v: tuple) -> tuple[Obs, EnvState]:
    """``(obs, st)`` from :func:`_varying`'s fields."""
    x, s, t, h, reply = v
    none = jnp.full_like(s, -1)
    st = EnvState(s=s, h=none if h is None else h, reply=none if reply is None else reply, t=t)
    return Obs(x, observed_human(env, st)), st


def _batch_step(env: HTMEnv, cfg: AlgoConfig, params: EnvParams, carry, t, ep_keys):
    """One decision epoch of :func:`run_episodes` (leading axis ``N`` on every carry leaf)."""
    obs, st, learner, stats, done = carry
    u = jax.vmap(lambda k: step_uniforms(k, t))(ep_keys)
    learner2, obs2, st2, done2, info, reward = reference_step(env, cfg, params, learner, obs,
                                                              st, u, ~done)
    live = (~done).astype(jnp.int32)
    stats2 = EpisodeStats(
        decisions=stats.decisions + live,
        primitive_steps=stats.primitive_steps + live * info.primitive_steps,
        invalid=stats.invalid + live * (~info.valid).astype(jnp.int32),
        completed=stats.completed | (live * info.final.astype(jnp.int32)),
        ret=stats.ret + jnp.where(done, 0.0, reward),
    )
    obs2, st2 = _masked(done, (obs2, st2), (obs, st))
    return (obs2, st2, learner2, stats2, done | done2)


def run_episodes(
    keys: jax.Array, env: HTMEnv, cfg: AlgoConfig, params: EnvParams, learner: Learner, *,
    inner: str = "while",
) -> tuple[Learner, EpisodeStats]:
    """One training episode for each of ``N`` seeds (``keys (N,)``, ``learner`` with leading
    axis ``N``), at most ``env.max_steps`` decision epochs each.

    ``env``, ``cfg`` and ``inner`` are static. ``inner="while"`` stops when every seed's
    episode has ended, ``"scan"`` always runs ``max_steps`` steps; steps after a seed's
    episode ended are masked out (only the touched table entries are masked, never whole
    tables), so both give identical results.
    """
    N = keys.shape[0]
    ep_keys = keys
    obs, st = jax.vmap(lambda k: episode_reset(k, env, params, cfg.start))(keys)
    zero = jnp.zeros(N, jnp.int32)
    stats = EpisodeStats(zero, zero, zero, zero, jnp.zeros(N, jnp.float32))
    carry = (obs, st, learner, stats, jnp.zeros(N, bool))
    if inner == "scan":
        carry, _ = jax.lax.scan(
            lambda c, t: (_batch_step(env, cfg, params, c, t, ep_keys), None), carry,
            jnp.arange(env.max_steps))
    elif inner == "while":
        def body(c):
            t, inner_c = c
            return t + 1, _batch_step(env, cfg, params, inner_c, t, ep_keys)

        _, carry = jax.lax.while_loop(lambda c: ~jnp.all(c[1][4]), body, (jnp.int32(0), carry))
    else:
        raise ValueError(f"inner must be 'while' or 'scan', got {inner!r}")
    return carry[2], carry[3]


def run_episode(key: jax.Array, env: HTMEnv, cfg: AlgoConfig, params: EnvParams,
                learner: Learner, *, inner: str = "while") -> tuple[Learner, EpisodeStats]:
    """One training episode of one seed (see :func:`run_episodes`)."""
    lrn, st = run_episodes(key[None], env, cfg, params, jax.tree.map(lambda a: a[None], learner),
                           inner=inner)
    return jax.tree.map(lambda a: a[0], lrn), jax.tree.map(lambda a: a[0], st)


def _check_budgets(budgets: Sequence[int]) -> np.ndarray:
    b = np.asarray(budgets, dtype=np.int64).reshape(-1)
    if b.size == 0:
        raise ValueError("budgets must not be empty")
    if np.any(b < 0) or np.any(np.diff(b) <= 0):
        raise ValueError(f"budgets must be non-negative and strictly increasing, got {list(b)}")
    return b.astype(np.int32)


# --------------------------------------------------------------------------------------------
# Training through the checkpoint budgets

#: Random start states are drawn this many episodes of a seed at a time (the flat loop).
START_CHUNK = 128
"""Episodes per seed whose random start states the flat loop draws at a time (read when the
loop is traced)."""

Totals = tuple[jax.Array, jax.Array, jax.Array]  # (decisions, primitive steps, completed), (N,)
EvaluateAt = Callable[[Learner, jax.Array], dict]  # (learner, budget) -> evaluation


def _train_by_episodes(env: HTMEnv, cfg: AlgoConfig, params: EnvParams, k_train: jax.Array,
                       learner0: Learner, budgets: jax.Array, evaluate_at: EvaluateAt
                       ) -> tuple[Learner, dict, Totals]:
    """``inner="scan"``: a ``fori_loop`` over the episodes of :func:`run_episodes` (scanned
    steps) up to each budget, evaluating there."""
    zero = jnp.zeros(k_train.shape[0], jnp.int32)

    def episode(e, c):
        learner, totals = c
        ep_keys = jax.vmap(lambda k: jax.random.fold_in(k, e))(k_train)
        learner, st = run_episodes(ep_keys, env, cfg, params, learner, inner="scan")
        return learner, (totals[0] + st.decisions, totals[1] + st.primitive_steps,
                         totals[2] + st.completed)

    def segment(c, b):
        learner, e0, totals = c
        learner, totals = jax.lax.fori_loop(e0, b, episode, (learner, totals))
        return (learner, b, totals), (evaluate_at(learner, b), totals)

    (learner, _, _), (ev, totals) = jax.lax.scan(
        segment, (learner0, jnp.int32(0), (zero, zero, zero)), budgets)
    return learner, ev, totals


def _train_flat(env: HTMEnv, cfg: AlgoConfig, params: EnvParams, k_train: jax.Array,
                learner0: Learner, budgets: jax.Array, evaluate_at: EvaluateAt
                ) -> tuple[Learner, dict, Totals]:
    """``inner="while"``: per budget segment one flat loop of decision epochs in which every
    seed runs its own episodes back to back (auto-reset) until it has completed the segment's
    episodes, the loop ending when every seed has. The first iteration only resets every seed
    to its episode 0 (its step is masked)."""
    N = k_train.shape[0]
    zero = jnp.zeros(N, jnp.int32)
    rng = RawRNG(None if uses_threefry(k_train) else jax.random.key_impl(k_train))
    kd_train = jax.random.key_data(k_train)
    fast = cfg.unvisited == "robot"
    width = step_width(env)  # the uniforms a step reads: the others are not hashed
    random_start = cfg.start != "initial"
    n = jnp.arange(N)

    def fill(base):
        """Start states ``(N, C)`` and raw keys ``(N, C, 2)`` of episodes ``base .. base + C
        - 1`` of every seed."""
        eks = jax.vmap(lambda k, b0: jax.vmap(lambda c: rng.fold_in(k, b0 + c))(
            jnp.arange(START_CHUNK)))(kd_train, base)
        return rng.start_states(env, params, eks, cfg.start), eks

    # Jitted so that its three uses (two shape queries and the loop body) trace the sampler
    # once; XLA inlines the call, so the compiled program is unchanged.
    fill = jax.jit(fill)

    def uniforms(sk, t):
        return jax.vmap(lambda k, tt: rng.step_uniforms(k, tt, width))(sk, t)

    def episode_starts(ep, reset, starts):
        """(obs, env state, raw key) of episode ``ep (N,)`` of every seed, and the chunks
        (refilled when a seed in ``reset (N,)`` is past its chunk)."""
        if not random_start:
            return jax.vmap(lambda k, e: rng.episode_start(env, params, k, e))(kd_train, ep), None
        buf, base = starts
        need = jnp.any(reset & (ep - base >= START_CHUNK))
        buf, base = jax.lax.cond(need, lambda: (fill(ep), ep), lambda: (buf, base))
        i = jnp.clip(ep - base, 0, START_CHUNK - 1)
        return jax.vmap(lambda k, s: rng.reset_episode(env, params, k, s))(
            buf[1][n, i], buf[0][n, i]), (buf, base)

    # Random start states (and their episodes' keys) are drawn START_CHUNK episodes at a
    # time (refilled when some seed has used its chunk), not once per decision epoch: the
    # start of episode e is that of rng.start_state(k, e) however it is batched.
    # The sampler, the reset and the uniforms each appear at one site, in the loop body (XLA
    # compiles every site apart): the loop starts from placeholders (an empty chunk) with
    # ``first`` set, an iteration whose step is masked and which resets every seed to its
    # episode 0.
    def placeholder(tree):
        return jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), tree)

    starts0 = None
    if random_start:
        starts0 = (placeholder(jax.eval_shape(fill, zero)), zero - START_CHUNK)
    obs0, st0, sk0 = placeholder(
        jax.eval_shape(lambda: episode_starts(zero, zero > 0, starts0)[0]))
    # per seed: episode index in ep; the uniforms of the coming step are carried (computed at
    # the end of the previous iteration) so that XLA materialises them once
    u0 = placeholder(jax.eval_shape(uniforms, sk0, st0.t))
    run0 = (_varying(env, obs0, st0), sk0, zero, (zero, zero, zero), u0, starts0,
            jnp.bool_(True))
    learner0 = (learner0, init_row_values(env, N) if fast else None)

    def body(c, b):
        (learner, rv), (v, sk, ep, totals, u, starts, first) = c
        obs, st = _rebuild(env, v)
        active = (ep < b) & ~first
        if fast:
            learner, rv, obs2, st2, done, info = cached_step(env, cfg, params, learner, rv,
                                                             obs, st, u, active)
        else:
            learner, obs2, st2, done, info, _ = reference_step(env, cfg, params, learner, obs,
                                                               st, u, active)
        live = active.astype(jnp.int32)
        totals = (totals[0] + live, totals[1] + live * info.primitive_steps,
                  totals[2] + live * info.final.astype(jnp.int32))
        ended = done & active
        ep2 = ep + ended.astype(jnp.int32)
        reset = ended | first
        new, starts = episode_starts(ep2, reset, starts)
        obs2, st2 = _masked(~active, (obs2, st2), (obs, st))
        obs2, st2, sk2 = _masked(~reset, new, (obs2, st2, sk))
        u2 = uniforms(sk2, st2.t)
        return (learner, rv), (_varying(env, obs2, st2), sk2, ep2, totals, u2, starts,
                               jnp.bool_(False))

    def segment(c, b):
        lrn, run = jax.lax.while_loop(lambda c: jnp.any(c[1][2] < b), lambda c: body(c, b), c)
        return (lrn, run), (evaluate_at(lrn[0], b), run[3])

    ((learner, _), _), (ev, totals) = jax.lax.scan(segment, (learner0, run0), budgets)
    return learner, ev, totals


def _train_impl(keys: jax.Array, budgets: jax.Array, env: HTMEnv, cfg: AlgoConfig, n_test: int,
                inner: str) -> tuple[dict, Learner]:
    """A batch of seeds ``keys (N,)``: train through the budgets, evaluating at each (the key
    stream of :mod:`hrcjax.rl.rng`). Returns the ``(N, K, ...)`` outputs and the learners."""
    params = env.params()
    N = keys.shape[0]
    ks = jax.vmap(lambda k: rng_split(k, 2))(keys)
    k_train, k_eval = ks[:, 0], ks[:, 1]
    learner0 = jax.tree.map(lambda a: jnp.broadcast_to(a, (N,) + a.shape),
                            init_learner(env, unvisited=cfg.unvisited))

    def evaluate_at(learner, b):
        return jax.vmap(lambda k, lrn: evaluation.evaluate(
            rng_fold_in(k, b), env, cfg, params, lrn, n_test=n_test))(k_eval, learner)

    if inner == "scan":
        loop = _train_by_episodes
    elif inner == "while":
        loop = _train_flat
    else:
        raise ValueError(f"inner must be 'while' or 'scan', got {inner!r}")
    learner, ev, totals = loop(env, cfg, params, k_train, learner0, jnp.asarray(budgets),
                               evaluate_at)
    outs = {"errors": ev["errors"], "asks": ev["asks"], "order_ok": ev["order_ok"],
            "decisions": totals[0], "primitive_steps": totals[1], "completed": totals[2]}
    outs = jax.tree.map(lambda a: jnp.swapaxes(a, 0, 1), outs)  # (N, K, ...)
    return outs, learner


_STATIC = ("env", "cfg", "n_test", "inner")
train_batch = jax.jit(_train_impl, static_argnames=_STATIC)
"""The jitted batch of seeds at XLA's default options: ``train_batch(keys (N,), budgets (K,),
env, cfg, n_test, inner)`` -> ``(outs, learner)``, the ``(N, K, ...)`` curves and the learners
after the last budget (``env``, ``cfg``, ``n_test``, ``inner`` static)."""
# Small sweeps run for a fraction of a second, so their compilation is what a user waits for:
# they compile at XLA backend optimisation level 1 with the elemental emitters
# (hrcjax.compile_options; together about 45% less compile time; the same bits, checked for
# every algorithm and profile in tests/rl/test_rl_compile.py), larger ones with XLA's
# defaults, which run up to a third faster (docs/benchmarks.md).
_SMALL_OPTIONS = brief_program(level=1)
train_batch_small = jax.jit(_train_impl, static_argnames=_STATIC,
                            compiler_options=_SMALL_OPTIONS)
""":data:`train_batch` compiled at XLA optimisation level 1 with the elemental emitters (the
same bits), for small sweeps (:func:`batch_for`)."""

SMALL_SWEEP_EPISODES = 100_000
"""Seeds x largest budget up to which a sweep counts as small (:func:`batch_for`)."""


def batch_for(n_seeds: int, max_budget: int) -> Callable[..., Any]:
    """The jitted batch a sweep of ``n_seeds`` seeds trained to ``max_budget`` episodes uses:
    :data:`train_batch_small` up to :data:`SMALL_SWEEP_EPISODES` seed-episodes, else
    :data:`train_batch`."""
    small = int(n_seeds) * max(int(max_budget), 1) <= SMALL_SWEEP_EPISODES
    return train_batch_small if small else train_batch


@functools.lru_cache(maxsize=64)
def per_device_batch(mesh: Mesh, env: HTMEnv, cfg: AlgoConfig, n_test: int, inner: str,
                     small: bool, learner: bool = True) -> Callable[..., Any]:
    """The batch of :func:`batch_for` (``small``: ``train_batch_small``'s compile options)
    for seeds sharded over ``mesh``, as each device's own program
    (:func:`hrcjax.sharding.per_device`): every device runs the flat loop of its own seeds
    until they are done. Jitted as a whole the loop's condition (some seed of any device
    still running) was reduced across devices at every decision epoch: 1.3-2.0 M steps/s on
    two CPU devices against 3.9-4.5 M on one (Human Watch, 1024 seeds; docs/benchmarks.md).
    Cached, so a repeat call reuses its compilation. Without ``learner`` it returns the curves
    only, ``(outs, None)``: :func:`hrcjax.sharding.shard_runs` hands back every output as
    NumPy arrays, and the tables of 1024 chair seeds (34 MB) took 20-30 ms to gather."""
    def body(keys, budgets):
        outs, lrn = _train_impl(keys, budgets, env=env, cfg=cfg, n_test=n_test, inner=inner)
        return outs, (lrn if learner else None)

    return jax.jit(per_device(body, mesh, num_replicated=1),
                   compiler_options=_SMALL_OPTIONS if small else None)


def train(key: jax.Array, env: HTMEnv, cfg: AlgoConfig, budgets: Sequence[int], *,
          n_test: int = 5, inner: str = "while") -> tuple[dict, Learner]:
    """One seed: returns (curve dict of ``(K, ...)`` arrays, learner after the last budget)."""
    b = _check_budgets(budgets)
    batch = batch_for(1, b[-1])
    outs, learner = batch(key[None], jnp.asarray(b), env, cfg, int(n_test), inner)
    return jax.tree.map(lambda a: a[0], outs), jax.tree.map(lambda a: a[0], learner)


def train_curves(
    key: jax.Array,
    env: HTMEnv,
    cfg: AlgoConfig,
    budgets: Sequence[int],
    n_seeds: int,
    n_test: int = 5,
    *,
    protocol: str = "checkpoint",
    inner: str = "while",
    devices: Any = None,
    return_learner: bool = False,
    first_seed: int = 0,
    runs_per_device: int | None = None,
) -> dict[str, np.ndarray]:
    """Errors-vs-episodes curves of ``n_seeds`` seeds in one jitted call.

    Args:
        key: master key; seed ``i`` uses ``fold_in(key, i)``.
        env, cfg: environment and algorithm (static).
        budgets: strictly increasing episode budgets ``(K,)``.
        n_seeds: number of independent training runs.
        n_test: random test trajectories per trained table (Sec 5.6: 5).
        protocol: ``"checkpoint"`` (evaluate one long run at every budget) or
            ``"independent"`` (a fresh run per budget, the thesis's protocol; seed ``i`` at
            budget ``B`` uses ``fold_in(fold_in(key, i), B)``).
        inner: ``"while"`` or ``"scan"`` (see :func:`run_episodes`).
        devices: a device list or mesh to shard the seeds across (None: default device).
        first_seed: the seeds are ``first_seed .. first_seed + n_seeds - 1`` (a block of a
            larger sweep gives exactly the rows of the whole sweep's call).
        runs_per_device: with ``devices``, seeds per device per call
            (:func:`hrcjax.sharding.shard_runs`; fixed, results do not depend on the number of
            devices or processes even in float rounding).

    Returns:
        numpy arrays: ``errors (n_seeds, K, n_test)`` errors per test trajectory, ``asks``
        (same shape, communicative actions at test time), ``order_ok (n_seeds, K)``,
        ``decisions``, ``primitive_steps``, ``completed`` ``(n_seeds, K)`` cumulative over the
        training episodes; with ``return_learner`` also ``learner`` (tables after the last
        budget, leading axis ``n_seeds``).
    """
    b = _check_budgets(budgets)
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be >= 1, got {n_seeds}")
    if n_test < 1:
        raise ValueError(f"n_test must be >= 1, got {n_test}")
    if protocol not in ("checkpoint", "independent"):
        raise ValueError(f"protocol must be 'checkpoint' or 'independent', got {protocol!r}")
    if first_seed < 0:
        raise ValueError(f"first_seed must be >= 0, got {first_seed}")
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(
        jnp.arange(first_seed, first_seed + n_seeds))

    batch = batch_for(n_seeds, b[-1])

    def call(ks, bud):
        if devices is None:
            return batch(ks, jnp.asarray(bud), env, cfg, int(n_test), inner)
        mesh = make_mesh(devices)
        fn = per_device_batch(mesh, env, cfg, int(n_test), inner, batch is train_batch_small,
                               return_learner)
        return shard_runs(fn, ks, np.asarray(bud, np.int32), devices=mesh,
                          runs_per_device=runs_per_device)

    if protocol == "checkpoint":
        outs, learner = call(keys, b)
        res = {k: np.asarray(v) for k, v in outs.items()}
    else:
        parts = []
        for B in b:
            kb = jax.vmap(lambda k, B=B: jax.random.fold_in(k, int(B)))(keys)
            outs, learner = call(kb, np.array([B], np.int32))
            parts.append({k: np.asarray(v) for k, v in outs.items()})
        res = {k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[0]}
    if return_learner:
        res["learner"] = jax.tree.map(np.asarray, learner)
    return res


def compile_curves(env: HTMEnv, cfg: AlgoConfig, budgets: Sequence[int], n_seeds: int,
                   n_test: int = 5, *, protocol: str = "checkpoint", inner: str = "while",
                   pool: Executor | None = None) -> Future | None:
    """Compiles, ahead of the call, the program that :func:`train_curves` (no ``devices``)
    runs for these ``budgets`` and ``n_seeds`` seeds; the call then finds it in JAX's
    in-memory cache. Tracing happens here, on the calling thread; with ``pool`` the XLA
    compilation is submitted to it (XLA compiles without the GIL, so it runs while the
    caller goes on) and its future returned, else it is done here (None)."""
    if protocol not in ("checkpoint", "independent"):
        raise ValueError(f"protocol must be 'checkpoint' or 'independent', got {protocol!r}")
    b = _check_budgets(budgets)
    keys = jax.ShapeDtypeStruct((int(n_seeds),), jax.random.key(0).dtype)
    shape = jax.ShapeDtypeStruct((len(b) if protocol == "checkpoint" else 1,), jnp.int32)
    batch = batch_for(n_seeds, b[-1])
    lowered = batch.trace(keys, shape, env, cfg, int(n_test), inner).lower()
    if pool is None:
        lowered.compile()
        return None
    return pool.submit(lowered.compile)
