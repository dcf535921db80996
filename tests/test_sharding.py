"""Sharded runs equal unsharded runs (with forced host CPU devices in a subprocess)."""

from __future__ import annotations

import textwrap

import jax
import numpy as np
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
    print("OK")
""")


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
