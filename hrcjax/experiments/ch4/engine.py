"""Chapter 4's compiled engine: every run of a figure column in four jitted, vmapped calls.

For one number of hidden states ``K`` a whole figure column -- every run and every number of
labelled trajectories -- is computed by the four stages of :mod:`hrcjax.experiments.ch4.stages`,
each jitted and vmapped over the runs (:func:`sweep_states`; ``fit_runs="map"`` runs the fit
stage's runs one after another, as fast or faster on one device from 64 states on,
:data:`FIT_RUNS`). Each stage is compiled once per setting it reads
(:data:`hrcjax.experiments.ch4.config.FIT_FIELDS` etc.) and input shape, so figures that differ
elsewhere (tasks, preference sets) share its compilations. ``K`` sets shapes, so :func:`sweep`
loops over it in Python; ``K`` is padded with inert states to a few compiled sizes
(:data:`STATE_BUCKETS`) and the compiled functions are cached (and compiled in the background
while earlier ``K`` run, :func:`precompile_groups`). The runs axis can be sharded over devices
(``devices=``, also of several processes), with identical errors (the log-likelihood's float
rounding can depend on the runs per device unless ``runs_per_device`` fixes it; a mapped fit
stage's does not). :func:`sweep_group_states` scores several configurations on one shared task
model per run.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.compile_options import brief_program
from hrcjax.experiments.ch4.config import (
    FIT_FIELDS,
    SCORE_FIELDS,
    TEST_DATA_FIELDS,
    TRAIN_DATA_FIELDS,
    TRAINING_FIELDS,
    Ch4Config,
    stage_config,
    training_key,
)
from hrcjax.experiments.ch4.stages import (
    fit_task_model,
    score,
    stage_inputs,
    test_data,
    train_data,
)
from hrcjax.experiments.compiles import background_compiles, submit_compile, wait_all
from hrcjax.experiments.results import progress
from hrcjax.sharding import shard_runs
from hrcjax.tasks import get_task

__all__ = ["DATA_COMPILER_OPTIONS", "FIT_COMPILER_OPTIONS", "FIT_RUNS", "SCORE_COMPILER_OPTIONS",
           "STATE_BUCKETS", "check_fit_runs", "compiled_fit", "compiled_score",
           "compiled_test_data", "compiled_train_data", "data_configs", "labelled_inputs",
           "padded_size", "precompile_groups", "run_data", "run_keys", "scored_inputs", "sweep",
           "sweep_group_states", "sweep_states"]


#: Default padding of the number of hidden states: K is fitted inside the smallest of these
#: sizes that holds it (K <= 16 -> 16 states, 16 < K <= 64 -> 64), larger K unpadded. Padding
#: states are exactly inert (:func:`hrcjax.hmm.fit_em`'s ``padded_states``), so results equal
#: the unpadded model's up to float rounding, and the 8 K of a figure need 4 compilations
#: instead of 8 (each is about 2-3 s of XLA time on 2 CPU cores, more than running K <= 64
#: padded costs). Override per call with ``buckets=`` (``()``: no padding).
STATE_BUCKETS: tuple[int, ...] = (16, 64)


def padded_size(num_states: int, buckets: Sequence[int] | None = None) -> int:
    """The compiled number of states for ``num_states``: the smallest bucket >= it, or itself.

    Args:
        num_states: K >= 1.
        buckets: padding sizes (default :data:`STATE_BUCKETS`; empty: no padding).
    """
    k = int(num_states)
    fits = [b for b in (STATE_BUCKETS if buckets is None else buckets) if b >= k]
    return min(fits) if fits else k



# does not: its log-likelihoods would change in the last bit.
# XLA backend (LLVM) optimisation levels, measured on 2 CPU cores (docs/benchmarks.md): the
# data stages (sampling, a few ms to run) compile in 1.6 s at level 0 instead of 6 s, and
# faster again with the elemental emitters (hrcjax.compile_options), with bit-identical
# output; the model stages (matrix products in library calls) compile about 20%
# faster at level 1 than at the default with the same run time and results. The score stage
# also takes the elemental emitters (same bits, about 1 s less per program); the fit stage
DATA_COMPILER_OPTIONS = brief_program(level=0)
FIT_COMPILER_OPTIONS = {"xla_backend_optimization_level": 1}
SCORE_COMPILER_OPTIONS = brief_program(level=1)


@functools.lru_cache(maxsize=64)
def compiled_train_data(cfg: Ch4Config):
    """``(keys (R,), prefs, objects) -> training data``, for a :func:`data_configs` key."""
    fn = functools.partial(train_data, cfg=cfg, train_task=get_task(cfg.train_task))
    return jax.jit(jax.vmap(fn, in_axes=(0, None, None)), compiler_options=DATA_COMPILER_OPTIONS)


@functools.lru_cache(maxsize=64)
def compiled_test_data(cfg: Ch4Config):
    """``(keys (R,), labelled subset, prefs, objects) -> test data``."""
    fn = functools.partial(test_data, cfg=cfg, test_task=get_task(cfg.test_task))
    return jax.jit(jax.vmap(fn, in_axes=(0, 0, None, None)),
                   compiler_options=DATA_COMPILER_OPTIONS)


def data_configs(cfg: Ch4Config) -> tuple[Ch4Config, Ch4Config]:
    """The keys of ``cfg``'s two data-stage compilations (:data:`TRAIN_DATA_FIELDS`, with
    the label counts reduced to their maximum, and :data:`TEST_DATA_FIELDS`)."""
    train = dataclasses.replace(stage_config(cfg, TRAIN_DATA_FIELDS),
                                label_counts=(max(cfg.label_counts),))
    return train, stage_config(cfg, TEST_DATA_FIELDS)


def labelled_inputs(cfg: Ch4Config, train: dict[str, Any]) -> dict[str, Any]:
    """What the test data stage reads of the training data: the labelled labels and masks
    for the random baseline, nothing otherwise."""
    return {k: train[k] for k in ("lab_labels", "lab_mask")} if cfg.baseline else {}


def run_data(cfg: Ch4Config, keys: Any, run: Any = None) -> dict[str, Any]:
    """Every run's data of ``cfg`` (both data stages; ``run(fn, batched)`` calls a stage,
    e.g. sharded; default: a plain call)."""
    run = run or (lambda fn, batched: fn(batched))
    p_train, p_test, o_train, o_test = stage_inputs(cfg)
    train_cfg, test_cfg = data_configs(cfg)
    train_fn, test_fn = compiled_train_data(train_cfg), compiled_test_data(test_cfg)
    train = run(lambda ks: train_fn(ks, p_train, o_train), keys)
    test = run(lambda b: test_fn(*b, p_test, o_test), (keys, labelled_inputs(cfg, train)))
    return {**train, **test}


#: How the fit stage goes over the runs (``fit_runs`` of :func:`sweep` and
#: :func:`sweep_states`): ``"vmap"`` (default) as one batch, ``"map"`` one after another
#: (``lax.map``). Batched, every array of the EM loop has a runs axis ((R, N, T, K)
#: posteriors: 20 MB per array for 10 Fig 4.12 runs at K = 128, 200 MB for 100), streamed
#: through memory at every step; one run at a time stays in cache. Fit stage on 2 CPU cores,
#: vmap time / map time (``benchmarks/bench_ch4.py --fit-runs``, docs/benchmarks.md): on one
#: device 1.44-1.59 at K = 64-128 with 100 Fig 4.12 runs and 0.96-1.42 at K = 64-256 with 10
#: runs (at K = 16 0.83-1.32); sharded over the two CPU devices that ``hrcjax reproduce``
#: makes, 0.65-0.94 at K = 64-256 (the two devices' unbatched products slow each other down).
#: ``"vmap"`` stays the default: it is the faster one where the reproductions run, and the two
#: modes differ in float rounding, which a 256-state EM can carry into an error count, so
#: switching would move the reproductions' results.
FIT_RUNS: tuple[str, ...] = ("vmap", "map")


def check_fit_runs(fit_runs: str) -> bool:
    """Whether ``fit_runs`` (a :data:`FIT_RUNS` name) maps the runs; ValueError otherwise."""
    if fit_runs not in FIT_RUNS:
        raise ValueError(f"fit_runs must be one of {FIT_RUNS}, got {fit_runs!r}")
    return fit_runs == "map"


@functools.lru_cache(maxsize=64)
def compiled_fit(fit_cfg: Ch4Config, padded_states: int, mapped: bool):
    """``(keys (R,), train_obs, train_mask, K) -> (params, log_likelihood (R,))``; the runs
    vmapped, or mapped one after another (``mapped``, :data:`FIT_RUNS`; no default, so that
    every caller hits the same cache entry)."""
    fn = functools.partial(fit_task_model, cfg=fit_cfg, padded_states=padded_states)
    if mapped:
        def over_runs(keys, obs, mask, k):
            return jax.lax.map(lambda run: fn(*run, k), (keys, obs, mask))
    else:
        over_runs = jax.vmap(fn, in_axes=(0, 0, 0, None))
    return jax.jit(over_runs, compiler_options=FIT_COMPILER_OPTIONS)


@functools.lru_cache(maxsize=64)
def compiled_score(score_cfg: Ch4Config):
    """``(params, log_likelihood (R,), scored data, K) -> scores`` (:func:`scored_inputs`)."""
    fn = functools.partial(score, cfg=score_cfg)
    return jax.jit(jax.vmap(fn, in_axes=(0, 0, 0, None)),
                   compiler_options=SCORE_COMPILER_OPTIONS)


def scored_inputs(data: dict[str, Any]) -> dict[str, Any]:
    """The data-stage outputs the score stage reads (not the training trajectories nor the
    baseline, whose shapes would otherwise key its compilations)."""
    return {k: v for k, v in data.items() if k not in ("train_obs", "train_mask", "baseline")}



def run_keys(master: jax.Array, num_states: int, runs: int) -> jax.Array:
    """The ``(runs,)`` keys of the runs at ``num_states``: ``split(fold_in(master, K), runs)``
    (a K's results do not depend on which other K are swept, nor run ``r`` on the runs
    computed beside it)."""
    return jax.random.split(jax.random.fold_in(master, num_states), runs)


def sweep_states(
    cfg: Ch4Config,
    num_states: int,
    keys: jax.Array,
    devices: Sequence[jax.Device] | jax.sharding.Mesh | None = None,
    *,
    buckets: Sequence[int] | None = None,
    runs_per_device: int | None = None,
    fit_runs: str = "vmap",
) -> dict[str, np.ndarray]:
    """Every run and label count for one number of hidden states: four jitted, vmapped calls.

    The two data stages (compiled once per data setting and shape) draw each run's training
    and test data; the fit stage (compiled once per EM setting, padded number of states,
    :func:`padded_size`, and training data shape) trains the HMMs; the score stage (once per
    scoring setting and data shape) scores them.

    Args:
        cfg: the experiment.
        num_states: K (a traced argument of the compiled stages; its padded size is static).
        keys: ``(R,)`` one PRNG key per run.
        devices: device list or mesh to shard the runs over (default: one device).
        buckets: state padding sizes (default :data:`STATE_BUCKETS`; ``()``: no padding).
        runs_per_device: with ``devices``, runs per device per call
            (:func:`hrcjax.sharding.shard_runs`: fixed, the float rounding of
            ``log_likelihood`` does not depend on the number of devices or processes; the
            errors never do).
        fit_runs: how the fit stage goes over the runs, ``"vmap"`` (default) or ``"map"``
            (:data:`FIT_RUNS`: ``"map"`` is as fast or faster on one device from K = 64 on, slower
            sharded over the CPU devices of one host; its float rounding differs from
            ``"vmap"``'s, and a mapped run's fit does not depend on the runs beside it).

    Returns:
        ``errors`` ``(R, len(label_counts))`` mean errors per test trajectory (for tolerant
        threshold experiments also ``errors_lenient``, the lenient count of
        :mod:`hrcjax.support.decisions`), ``log_likelihood`` ``(R,)`` final EM objective, and
        ``baseline`` ``(R,)`` if asked for.
    """
    return sweep_group_states([cfg], num_states, keys, devices, buckets=buckets,
                              runs_per_device=runs_per_device, fit_runs=fit_runs)[0]


def sweep_group_states(
    cfgs: Sequence[Ch4Config],
    num_states: int,
    keys: jax.Array,
    devices: Sequence[jax.Device] | jax.sharding.Mesh | None = None,
    *,
    buckets: Sequence[int] | None = None,
    runs_per_device: int | None = None,
    fit_runs: str = "vmap",
) -> list[dict[str, np.ndarray]]:
    """:func:`sweep_states` for configurations that share one task model: each run's HMM is
    trained once (on the first member's training trajectories, which every member's data
    stage draws identically from the same run key) and every member (preference set, test
    task, label counts, rule, ...) is scored on it (one data-stage and one score-stage call
    per member, one fit-stage call).

    Args:
        cfgs: configurations with equal :func:`training_key` (else ValueError).
        num_states, keys, devices, buckets, runs_per_device, fit_runs: as
            :func:`sweep_states`.

    Returns:
        One :func:`sweep_states` result per member, in order; for the same keys the errors
        equal those of training each member separately.
    """
    cfgs = tuple(cfgs)
    mapped = check_fit_runs(fit_runs)
    if not cfgs:
        raise ValueError("sweep_group_states needs at least one configuration")
    for c in cfgs:
        c.validate()
        if training_key(c) != training_key(cfgs[0]):
            diff = [f for f in TRAINING_FIELDS if getattr(c, f) != getattr(cfgs[0], f)]
            raise ValueError(f"{c.name}: cannot share {cfgs[0].name}'s task model, it differs "
                             f"in {', '.join(diff)}")
    k = int(num_states)
    k_arr = jnp.asarray(k, jnp.int32)

    def run(fn: Any, batched: Any) -> Any:
        if devices is None:
            return fn(batched)
        return shard_runs(fn, batched, devices=devices, runs_per_device=runs_per_device)

    datas = [run_data(c, keys, run) for c in cfgs]
    fit_fn = compiled_fit(stage_config(cfgs[0], FIT_FIELDS), padded_size(k, buckets), mapped)
    params, log_lik = run(lambda b: fit_fn(*b, k_arr),
                          (keys, datas[0]["train_obs"], datas[0]["train_mask"]))
    results = []
    for c, data in zip(cfgs, datas, strict=True):
        score_fn = compiled_score(stage_config(c, SCORE_FIELDS))
        out = run(lambda b, f=score_fn: f(*b, k_arr), (params, log_lik, scored_inputs(data)))
        if "baseline" in data:
            out = {**out, "baseline": data["baseline"]}
        results.append({name: np.asarray(v) for name, v in out.items()})
    return results


def precompile_groups(
    pool: ThreadPoolExecutor,
    plan: Sequence[tuple[Sequence[Ch4Config], int]],
    batch: int,
    buckets: Sequence[int] | None = None,
    fit_runs: str = "vmap",
) -> dict[tuple[Any, ...], list[Future]]:
    """Traces the compiled stages of :func:`sweep_group_states` for every ``(members, K)`` of
    ``plan`` at ``batch`` runs and submits their XLA compilations to ``pool`` (they run while
    earlier units execute; XLA compiles without the GIL, and the later calls find the
    executables in JAX's in-memory cache). Returns ``{(member names, K): futures to wait
    for}``; stages (with their input shapes) already submitted are skipped."""
    keys = jax.ShapeDtypeStruct((batch,), jax.random.key(0).dtype)
    k_shape = jax.ShapeDtypeStruct((), jnp.int32)

    def submit(tag: tuple[Any, ...], fn: Any, *args: Any) -> tuple[Future | None, Any]:
        return submit_compile(pool, (*tag, batch), fn, *args)

    mapped = check_fit_runs(fit_runs)
    ready: dict[tuple[Any, ...], list[Future]] = {}
    for members, k in plan:
        members = tuple(members)
        futs, datas = [], []
        for c in members:
            p_train, p_test, o_train, o_test = stage_inputs(c)
            train_cfg, test_cfg = data_configs(c)
            fut, train = submit(("train", train_cfg), compiled_train_data(train_cfg), keys,
                                p_train, o_train)
            fut2, test = submit(("test", test_cfg), compiled_test_data(test_cfg), keys,
                                labelled_inputs(c, train), p_test, o_test)
            futs += [fut, fut2]
            datas.append({**train, **test})
        fit_cfg, kp = stage_config(members[0], FIT_FIELDS), padded_size(k, buckets)
        fut, (params, log_lik) = submit(("fit", fit_cfg, kp, mapped),
                                        compiled_fit(fit_cfg, kp, mapped), keys,
                                        datas[0]["train_obs"], datas[0]["train_mask"], k_shape)
        futs.append(fut)
        for c, data in zip(members, datas, strict=True):
            score_cfg = stage_config(c, SCORE_FIELDS)
            futs.append(submit(("score", score_cfg), compiled_score(score_cfg), params,
                               log_lik, scored_inputs(data), k_shape)[0])
        ready[(tuple(c.name for c in members), k)] = [f for f in futs if f is not None]
    return ready


def sweep(
    cfg: Ch4Config,
    seed: int = 0,
    devices: Sequence[jax.Device] | jax.sharding.Mesh | None = None,
    show_progress: bool = True,
    *,
    buckets: Sequence[int] | None = None,
    precompile: bool = True,
    fit_runs: str = "vmap",
) -> dict[str, Any]:
    """The whole experiment: every K of ``cfg.states``, ``cfg.runs`` runs each.

    Runs use keys ``split(fold_in(key(seed), K), runs)``, so a K's results do not depend on
    which other K are swept (nor, beyond float rounding, on the state padding ``buckets``, see
    :func:`sweep_states`). With ``precompile`` (and no ``devices``), every compiled shape is
    traced up front and compiled on two background threads while the earlier K run.
    ``fit_runs``: as :func:`sweep_states` (``"map"``: as fast or faster on one device from
    K = 64 on).

    Returns:
        ``{"errors": (S, R, C), "log_likelihood": (S, R), ["baseline": (S, R)], "seconds": (S,)}``
        for ``S`` states, ``R`` runs, ``C`` label counts.
    """
    cfg.validate()
    check_fit_runs(fit_runs)
    master = jax.random.key(seed)
    results: dict[str, list] = {}
    items = progress(cfg.states, cfg.name) if show_progress else cfg.states
    with background_compiles(precompile and devices is None) as pool:
        ready = (precompile_groups(pool, [((cfg,), k) for k in cfg.states], cfg.runs, buckets,
                                   fit_runs) if pool is not None else {})
        for k in items:
            keys = run_keys(master, k, cfg.runs)
            t0 = time.perf_counter()
            wait_all(ready.pop(((cfg.name,), k), ()))
            out = sweep_states(cfg, k, keys, devices, buckets=buckets, fit_runs=fit_runs)
            results.setdefault("seconds", []).append(time.perf_counter() - t0)
            for name, v in out.items():
                results.setdefault(name, []).append(v)
    return {k: np.asarray(v) for k, v in results.items()}
