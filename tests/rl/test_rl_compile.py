"""How the Ch 5 learners are compiled: small sweeps at XLA optimisation level 1
with the elemental emitters (``hrcjax.compile_options.brief_program``) give the same bits as
XLA's defaults, ahead-of-time compilation is reused by the call, and
the written-out key functions equal ``jax.random``'s."""

from __future__ import annotations

import os
import sys

import jax
import numpy as np
import pytest

from hrcjax.compile_options import XLA_CPU_DEFAULTS
from hrcjax.experiments.ch5 import ALGOS
from hrcjax.rl import rng
from hrcjax.rl.builder import build_env
from hrcjax.rl.configs import algorithm_config, make_env
from hrcjax.rl.training import (
    SMALL_SWEEP_EPISODES,
    batch_for,
    compile_curves,
    train_batch,
    train_batch_small,
    train_curves,
)
from hrcjax.tasks.htm import Leaf, Parallel, Sequential, Task
from hrcjax.tasks.preference_sets import JointPreferenceSet

_COMPILES: list[str] = []


def _count(event: str, duration: float, **kw: object) -> None:
    if event == "/jax/core/compile/backend_compile_duration":
        _COMPILES.append(str(kw.get("fun_name")))


jax.monitoring.register_event_duration_secs_listener(_count)


def _small_env(scheme: str):
    task = Task("t", Sequential((Parallel((Leaf("a"), Leaf("b"))), Leaf("c"))))
    prefs = JointPreferenceSet("p", ("x", "y", "no action"), ("u", "no action"),
                               {"a": (("x", "u"),), "b": (("y", "no action"),),
                                "c": (("x", "no action"),)})
    return build_env(task, prefs, scheme, observation="state",
                     num_comm=1 if scheme == "communicative" else 0)


def _both_levels(env, cfg, budgets, n_seeds, key):
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(np.arange(n_seeds))
    b = np.asarray(budgets, np.int32)
    out = []
    # train_batch at XLA's own defaults, whatever XLA_FLAGS the test run sets
    default = train_batch.lower(keys, b, env, cfg, 5, "while").compile(XLA_CPU_DEFAULTS)
    out.append(jax.tree.leaves(default(keys, b)))
    out.append(jax.tree.leaves(train_batch_small(keys, b, env, cfg, 5, "while")))
    return out


def test_small_sweeps_are_compiled_at_level_1_and_large_ones_at_the_default():
    assert batch_for(8, 50) is train_batch_small
    assert batch_for(1, SMALL_SWEEP_EPISODES) is train_batch_small
    assert batch_for(2, SMALL_SWEEP_EPISODES // 2 + 1) is train_batch
    assert batch_for(1024, 400) is train_batch


@pytest.mark.parametrize("scheme", ["communicative"])
def test_level_1_gives_the_default_levels_bits(scheme):
    cfg = algorithm_config(scheme)  # the thesis profile: random starts, visit counts
    env = _small_env(scheme)
    default, small = _both_levels(env, cfg, (1, 4, 9), 3, jax.random.key(7))
    assert len(default) == len(small)
    for a, b in zip(default, small, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.slow
@pytest.mark.parametrize("profile", ["thesis", "previous"])
@pytest.mark.parametrize("name", ALGOS)
def test_level_1_gives_the_default_levels_bits_on_the_chair(name, profile):
    cfg = algorithm_config(name, profile=profile)
    default, small = _both_levels(make_env(cfg), cfg, (1, 5, 20, 60), 4, jax.random.key(3))
    for a, b in zip(default, small, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_compile_curves_is_reused_by_the_call():
    cfg = algorithm_config("human_watch", alpha=0.37)  # a program no other test compiles
    env = _small_env("human_watch")
    with pytest.raises(ValueError, match="protocol"):
        compile_curves(env, cfg, (2, 5), 3, protocol="bootstrap")
    _COMPILES.clear()
    assert compile_curves(env, cfg, (2, 5), 3) is None
    assert "jit(_train_impl)" in _COMPILES
    _COMPILES.clear()
    res = train_curves(jax.random.key(0), env, cfg, (2, 5), 3)
    assert "jit(_train_impl)" not in _COMPILES, _COMPILES
    assert res["errors"].shape == (3, 2, 5)


def test_written_out_key_functions_equal_jax_random():
    key = jax.random.key(11)
    np.testing.assert_array_equal(jax.random.key_data(rng.split(key, 5)),
                                  jax.random.key_data(jax.random.split(key, 5)))
    np.testing.assert_array_equal(jax.random.key_data(rng.fold_in(key, 123456)),
                                  jax.random.key_data(jax.random.fold_in(key, 123456)))
    for shape in ((), (3,), (13, 2)):
        np.testing.assert_array_equal(rng.uniform(key, shape), jax.random.uniform(key, shape))
    # under jit and vmap too
    keys = jax.random.split(key, 4)
    got = jax.jit(jax.vmap(lambda k: rng.uniform(rng.fold_in(k, 9), (6,))))(keys)
    want = jax.vmap(lambda k: jax.random.uniform(jax.random.fold_in(k, 9), (6,)))(keys)
    np.testing.assert_array_equal(got, want)
    # other key implementations go through jax.random
    rk = jax.random.key(11, impl="rbg")
    np.testing.assert_array_equal(jax.random.key_data(rng.split(rk, 3)),
                                  jax.random.key_data(jax.random.split(rk, 3)))
    np.testing.assert_array_equal(rng.uniform(rk, (4,)), jax.random.uniform(rk, (4,)))


def test_ch5_warm_up_compiles_in_the_background_and_the_run_reuses_it():
    from concurrent.futures import ThreadPoolExecutor

    from hrcjax.experiments import ch5

    cfg = ch5.Ch5Config(algorithms=("human_watch",), budgets=(1, 3), seeds=2, runs=2,
                        profiles=("thesis",), hp={"alpha": 0.29}, quick=True)
    _COMPILES.clear()
    ch5.warm_up(cfg)
    ch5.warm_up(cfg)  # a second call starts nothing new
    pending = ch5.warm_up_futures()
    (key,) = [k for k in pending if k[:2] == ("thesis", "human_watch") and k[3] == 2
              and k[6] == (("alpha", 0.29),)]
    fut = pending[key]
    with ThreadPoolExecutor(1) as pool:
        got = ch5.start_compiles(pool, cfg)
    assert got == {("thesis", "human_watch", "checkpoint"): fut}  # waited for, not redone
    assert key not in ch5.warm_up_futures()
    assert fut.result(timeout=120) is None
    assert _COMPILES.count("jit(_train_impl)") == 1
    acfg = algorithm_config("human_watch", profile="thesis", alpha=0.29)
    train_curves(jax.random.key(0), make_env(acfg), acfg, (1, 3), 2)
    assert _COMPILES.count("jit(_train_impl)") == 1, _COMPILES


@pytest.mark.skipif(not hasattr(os, "setpriority") or sys.platform != "linux",
                    reason="per-thread priorities are Linux's")
def test_warm_up_threads_take_the_lowest_priority_and_leave_the_caller_alone():
    import threading

    from hrcjax.experiments.compiles import lowest_priority

    seen = {}

    def worker() -> None:
        lowest_priority()
        seen["worker"] = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    before = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen["worker"] == 19
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == before
