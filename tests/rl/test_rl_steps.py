"""Ch 5 learning step: the cached fast step equals the reference step, write by write."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax.compile_options import XLA_CPU_DEFAULTS
from hrcjax.rl import algorithm_config, init_learner, make_env, rng
from hrcjax.rl.env import reset_u
from hrcjax.rl.policy import robot_values
from hrcjax.rl.steps import cached_step, init_row_values, reference_step


# the profiles differ in the step only by the communicative counter (frequency)
@pytest.mark.parametrize("name,profile", [("human_watch", "previous"), ("robot_watch", "previous"),
                                          ("communicative", "previous"), ("hmab", "previous"),
                                          ("communicative", "thesis")])
def test_cached_step_equals_reference_step(name, profile):
    cfg = algorithm_config(name, profile=profile)
    env = make_env(cfg)
    params = env.params()
    N, T = 3, 60
    u = jax.random.uniform(jax.random.key(7), (T, N, 6))
    lrn0 = jax.tree.map(lambda a: jnp.broadcast_to(a, (N,) + a.shape), init_learner(env))
    obs0, st0 = jax.vmap(lambda uu: reset_u(uu, env, params))(u[0, :, 0])
    active = jnp.array([True, True, False])  # a masked seed changes nothing in either form

    # bit for bit is a claim about XLA's default code generation (the suite compiles at
    # level 0, where one write in 20,000 can round differently)
    @jax.jit(compiler_options=XLA_CPU_DEFAULTS)
    def both(lrn0, obs0, st0, u):
        def body(c, uu):
            (lr, o, s), (lc, rv, oc, sc) = c
            lr, o, s, _, ir, _ = reference_step(env, cfg, params, lr, o, s, uu, active)
            lc, rv, oc, sc, _, ic = cached_step(env, cfg, params, lc, rv, oc, sc, uu, active)
            return ((lr, o, s), (lc, rv, oc, sc)), (ir, ic)

        init = ((lrn0, obs0, st0), (lrn0, init_row_values(env, N), obs0, st0))
        return jax.lax.scan(body, init, u)

    ((lr, o, s), (lc, rv, oc, sc)), (ir, ic) = both(lrn0, obs0, st0, u)
    for a, b in zip(jax.tree.leaves((lr, o, s, ir)), jax.tree.leaves((lc, oc, sc, ic)),
                    strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert int(np.isfinite(np.asarray(lr.q)).sum()) > 0  # some entries were written
    # the cache still holds each row's robot-action values
    q = np.asarray(lc.q)
    want = (np.nan_to_num(q, nan=0.0).max(-1) if env.scheme == "robot_watch"
            else np.asarray(robot_values(lc.q)))
    np.testing.assert_array_equal(np.asarray(rv.v), want)
    if env.has_options:
        np.testing.assert_array_equal(np.asarray(rv.vo), np.asarray(robot_values(lc.q_opt)))


@pytest.mark.parametrize("name", ["human_watch", "robot_watch", "communicative", "hmab"])
def test_a_step_reads_the_uniforms_step_width_says(name):
    """The flat loop hashes only the first ``rng.step_width(env)`` of the six uniforms (4
    under human watch): a step reads the robot's three and ``u_h`` under human watch, the
    robot's three, ``u_j`` and ``u_next`` otherwise; it is the same whatever the other
    entries hold (or without them), and differs when a read entry changes."""
    cfg = algorithm_config(name)
    env = make_env(cfg)
    params = env.params()
    read = (0, 1, 2, 3) if env.scheme == "human_watch" else (0, 1, 2, 4, 5)
    width = rng.step_width(env)
    assert width == max(read) + 1
    N, T = 16, 40
    u = jax.random.uniform(jax.random.key(8), (T, N, 6))
    other = jax.random.uniform(jax.random.key(9), (T, N, 6))
    unread = np.isin(np.arange(6), read, invert=True)
    lrn0 = jax.tree.map(lambda a: jnp.broadcast_to(a, (N,) + a.shape), init_learner(env))
    obs0, st0 = jax.vmap(lambda uu: reset_u(uu, env, params))(u[0, :, 0])
    active = jnp.ones(N, bool)

    def run(u):
        def body(c, uu):
            lr, o, s = c
            lr, o, s, done, info, _ = reference_step(env, cfg, params, lr, o, s, uu, active)
            return (lr, o, s), (done, info)
        return jax.tree.leaves(jax.jit(lambda u: jax.lax.scan(body, (lrn0, obs0, st0), u))(u))

    ref = run(u)
    for v in (jnp.where(unread, other, u), u[..., :width]):
        for a, b in zip(ref, run(v), strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    for i in read:  # every read entry matters
        changed = run(u.at[..., i].set(other[..., i]))
        assert any(not np.array_equal(np.asarray(a), np.asarray(b))
                   for a, b in zip(ref, changed, strict=True)), i
