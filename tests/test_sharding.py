"""Sharded runs equal unsharded runs (with forced host CPU devices in a subprocess)."""

from __future__ import annotations

import textwrap

import jax
import numpy as np
import pytest
from host_devices import run_with_host_devices

from hrcjax.experiments.results import summarise
from hrcjax.sharding import shard_runs

SCRIPT = textwrap.dedent("""
    import jax, jax.numpy as jnp, numpy as np
    from hrcjax.sharding import shard_runs
    assert len(jax.devices()) == 4, jax.devices()
    def per_run(key):
        x = jax.random.normal(key, (16,))
        return jnp.cumsum(x) @ jnp.sin(x), x[:3]
    keys = jax.random.split(jax.random.key(0), 7)   # 7 runs: padding to 8 is exercised
    single = jax.jit(jax.vmap(per_run))(keys)
    sharded = shard_runs(jax.jit(jax.vmap(per_run)), keys, devices=jax.devices())
    for a, b in zip(single, sharded):
        assert a.shape == b.shape, (a.shape, b.shape)
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # per_device: a loop whose trip count depends on the run (Collatz steps of n + offset)
    from hrcjax.sharding import per_device
    def collatz(ns, offset):
        def body(c):
            x, k = c
            go = x > 1
            return jnp.where(go, jnp.where(x % 2 == 0, x // 2, 3 * x + 1), x), k + go
        return jax.lax.while_loop(lambda c: jnp.any(c[0] > 1), body, (ns + offset, 0 * ns))[1]
    ns = jnp.array([1, 6, 7, 27, 2, 3, 97], jnp.int32)
    expected = [0, 8, 16, 111, 1, 7, 118]          # Collatz step counts of ns
    fn = jax.jit(per_device(collatz, jax.devices(), num_replicated=1))
    np.testing.assert_array_equal(shard_runs(fn, ns, np.int32(0), devices=jax.devices()),
                                  expected)
    assert "all-reduce" not in fn.lower(jnp.arange(8), np.int32(0)).compile().as_text()
    print("OK")
""")


STEPS_SCRIPT = textwrap.dedent("""
    import jax, jax.numpy as jnp, numpy as np
    from jax import monitoring
    from hrcjax.sharding import shard_runs
    assert len(jax.devices()) == 4, jax.devices()
    compiles = []
    monitoring.register_event_duration_secs_listener(
        lambda ev, d, **kw: compiles.append(ev)
        if ev == "/jax/core/compile/backend_compile_duration" else None)
    def per_run(b):
        x = jax.random.normal(b["key"], (104, 16)) + b["shift"]   # a long reduction per run
        return {"sum": x.sum(), "key": jax.random.split(b["key"])[0]}
    f = jax.jit(jax.vmap(per_run))
    def batch(seed, r=7):
        return {"key": jax.random.split(jax.random.key(seed), r),
                "shift": jnp.arange(r, dtype=jnp.float32)}
    def plain_in_twos(b):   # one device, runs two at a time, no shard_runs
        outs = [f(jax.tree.map(lambda x: x[i:i + 2], b)) for i in range(0, 7, 2)]
        return {"sum": np.concatenate([np.asarray(o["sum"]) for o in outs]),
                "key": np.concatenate([np.asarray(jax.random.key_data(o["key"])) for o in outs])}
    ref = plain_in_twos(batch(0))
    for devs in (jax.devices(), jax.devices()[:2], jax.devices()[:1]):
        out = shard_runs(f, batch(0), devices=devs, runs_per_device=2)
        assert out["sum"].shape == (7,) and out["key"].shape == (7,)
        np.testing.assert_array_equal(np.asarray(out["sum"]), ref["sum"])
        np.testing.assert_array_equal(np.asarray(jax.random.key_data(out["key"])), ref["key"])
    # Repeat calls with the same shapes compile nothing (with and without runs_per_device).
    for rpd in (None, 2):
        shard_runs(f, batch(1), devices=jax.devices(), runs_per_device=rpd)
        n = len(compiles)
        again = shard_runs(f, batch(2), devices=jax.devices(), runs_per_device=rpd)
        jax.block_until_ready(again)
        assert len(compiles) == n, (rpd, compiles[n:])
    try:
        shard_runs(f, batch(0), devices=jax.devices(), runs_per_device=0)
    except ValueError as e:
        assert "runs_per_device" in str(e)
    else:
        raise AssertionError("runs_per_device=0 must raise")
    print("OK")
""")


@pytest.mark.integration
def test_runs_per_device_is_independent_of_the_device_count_and_compiles_once():
    res = run_with_host_devices(STEPS_SCRIPT, 4, timeout=300)
    assert res.returncode == 0 and "OK" in res.stdout, res.stderr[-3000:]


@pytest.mark.integration
def test_sharded_equals_single_device_on_forced_host_devices():
    res = run_with_host_devices(SCRIPT, 4, timeout=300)
    assert res.returncode == 0 and "OK" in res.stdout, res.stderr[-3000:]


def test_shard_runs_one_device_and_errors():
    def per_run(x):
        return x * 2.0

    out = shard_runs(jax.jit(jax.vmap(per_run)), np.arange(5.0), devices=jax.devices()[:1])
    np.testing.assert_array_equal(out, np.arange(5.0) * 2)
    try:
        shard_runs(lambda b: b, {"a": np.zeros(3), "b": np.zeros(4)})
    except ValueError as e:
        assert "same leading axis" in str(e)
    else:
        raise AssertionError("mismatched leading axes must raise")


def test_summarise_against_hand_computation():
    s = summarise([1.0, 2.0, 3.0, 6.0])
    assert s["mean"] == 3.0 and s["n"] == 4
    assert abs(s["sd"] - np.sqrt(3.5)) < 1e-12  # population s.d.: mean sq. dev. = 14/4
    # t(0.975, 3) = 3.182446305; sample s.d. = sqrt(14/3)
    half = 3.182446305284263 * np.sqrt(14 / 3) / 2
    assert abs(s["ci95_high"] - (3.0 + half)) < 1e-9
