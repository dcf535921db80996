"""The online step API (hrcjax.support.online) against a float64 NumPy forward filter written
here, against the whole-sequence hrcjax filter at every step (also T = 10,000), eagerly and
under jit (chex.variants), under vmap, compiled once per shape, and its input checks."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from absl.testing import parameterized
from compile_events import compilations

from hrcjax.hmm import bernoulli
from hrcjax.hmm.bernoulli import BernoulliHMMParams
from hrcjax.support import decisions, kernels, online
from hrcjax.support.model import SupportModel, model_predictions


def make_model(seed=0, K=3, D=4, B=2, *, start_row=True, rule="single", threshold=0.5, dt=1,
               sharp=False):
    """A random SupportModel built directly (no fit), float32."""
    rng = np.random.default_rng(seed)
    init = rng.dirichlet(np.ones(K))
    A = rng.dirichlet(np.ones(K), K)
    E = rng.random((K, D))
    if sharp:  # near-deterministic emissions: large log-likelihood gaps between states
        E = np.where(E > 0.5, 0.999, 0.001)
    num = rng.random((K, B)) * 3
    den = num.max(-1) + rng.random(K) * 2 + 0.1
    f = np.float32
    return SupportModel(
        hmm=BernoulliHMMParams(jnp.asarray(init, f), jnp.asarray(A, f), jnp.asarray(E, f)),
        preference_num=jnp.asarray(num, f), preference_den=jnp.asarray(den, f),
        log_likelihood_trace=jnp.zeros(3, f), feature_names=tuple(f"f{i}" for i in range(D)),
        behaviour_names=tuple(f"b{j}" for j in range(B)), task_name="t", rule=rule,
        threshold=threshold, dt=dt, start_row=start_row, fit_settings=(("method", "em"),),
        version="test")


def np_params(model):
    h = model.hmm
    return (np.asarray(h.initial, np.float64), np.asarray(h.transition, np.float64),
            np.asarray(h.emission, np.float64),
            np.asarray(model.preference_num, np.float64)
            / np.asarray(model.preference_den, np.float64)[:, None])


def ref_filter(init, A, E, obs):
    """Float64 forward filter P(H_t | y_1..t), t = 1..T, by the textbook recursion."""
    out, alpha = [], None
    for t, y in enumerate(np.asarray(obs, np.float64)):
        lik = np.prod(E**y * (1 - E) ** (1 - y), axis=1)
        prior = init if t == 0 else alpha @ A
        a = prior * lik
        alpha = a / a.sum()
        out.append(alpha)
    return np.array(out)


def with_start(obs, start_row):
    obs = np.asarray(obs)
    return np.concatenate([np.zeros((1, obs.shape[-1]), obs.dtype), obs]) if start_row else obs


class OnlineVariantsTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters(True, False)
    def test_update_is_the_forward_filter_at_every_step(self, start_row):
        model = make_model(1, start_row=start_row)
        init, A, E, P = np_params(model)
        obs = np.random.default_rng(2).integers(0, 2, (9, 4))
        ref = ref_filter(init, A, E, with_start(obs, start_row))
        full = np.asarray(bernoulli.filter(model.hmm, with_start(obs, start_row)[None]))[0]
        upd = self.variant(online.update)
        belief = online.init_belief(model)
        if start_row:  # the belief after the zero start row
            np.testing.assert_allclose(belief, ref[0], rtol=1e-5, atol=1e-7)
            ref, full = ref[1:], full[1:]
        else:
            chex.assert_trees_all_equal(belief, jnp.zeros(3))
        pred = self.variant(online.predict)
        for t in range(len(obs)):
            belief = upd(model, belief, obs[t])
            np.testing.assert_allclose(belief, ref[t], rtol=1e-5, atol=1e-7)
            np.testing.assert_allclose(belief, full[t], rtol=1e-5, atol=1e-7)
            for dt in (0, 1, 3):  # Eqs 4.2-4.4 in float64
                want = ref[t] @ np.linalg.matrix_power(A, dt) @ P
                np.testing.assert_allclose(pred(model, belief, dt), want, rtol=1e-5, atol=1e-7)

    @chex.variants(with_jit=True, without_jit=True)
    def test_empty_belief_predicts_from_the_initial_distribution(self):
        model = make_model(3, start_row=False)
        init, A, _, P = np_params(model)
        pred = self.variant(online.predict)
        empty = online.empty_belief(model)
        np.testing.assert_allclose(pred(model, empty, 0), np.zeros(2))
        for dt in (1, 2, 4):  # the prediction for step dt: P(H_dt) = initial A^(dt-1)
            want = init @ np.linalg.matrix_power(A, dt - 1) @ P
            np.testing.assert_allclose(pred(model, empty, dt), want, rtol=1e-5)

    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters(("single", 0.5), ("threshold", 0.5), ("threshold", 0.3))
    def test_decide_is_the_rule(self, rule, threshold):
        model = make_model(4, B=4, rule=rule, threshold=threshold)
        probs = np.array([[0.1, 0.7, 0.35, 0.7], [0.6, 0.2, 0.25, 0.0]], np.float32)
        got = np.asarray(self.variant(online.decide)(model, probs))
        if rule == "single":  # first maximum, as hrcjax.support.decisions
            want = np.array([[0, 1, 0, 0], [1, 0, 0, 0]], bool)
        else:
            want = probs > threshold
        np.testing.assert_array_equal(got, want)
        if threshold == 0.5:
            np.testing.assert_array_equal(got, np.asarray(decisions.decide(probs, rule)) > 0)

    @chex.variants(with_jit=True, without_jit=True)
    def test_step_fuses_update_predict_decide(self):
        model = make_model(5, rule="threshold")
        obs = np.array([1, 0, 1, 1])
        b0 = online.init_belief(model)
        b, p, a = self.variant(online.step)(model, b0, obs, 2)
        b1 = online.update(model, b0, obs)
        p1 = online.predict(model, b1, 2)
        np.testing.assert_allclose(b, b1, rtol=1e-6)
        np.testing.assert_allclose(p, p1, rtol=1e-6)
        np.testing.assert_array_equal(a, online.decide(model, p1))


def test_online_equals_batch_filter_on_a_long_recording_without_underflow():
    """T = 10,000 steps of sharp emissions: every step finite, equal to the whole-sequence
    hrcjax filter and to the float64 reference (float32 tolerance)."""
    model = make_model(6, start_row=False, sharp=True)
    init, A, E, _ = np_params(model)
    obs, _ = bernoulli.sample(jax.random.key(0), model.hmm, 1, 10_000)
    obs = np.asarray(obs)
    step = jax.jit(lambda b, o: kernels.update(online.prepare(model), b, o))
    _, online_all = jax.lax.scan(lambda b, o: (step(b, o), step(b, o)),
                                 online.init_belief(model), jnp.asarray(obs[0]))
    online_all = np.asarray(online_all)
    assert np.isfinite(online_all).all()
    full = np.asarray(bernoulli.filter(model.hmm, obs))[0]
    np.testing.assert_allclose(online_all, full, atol=2e-5)
    np.testing.assert_allclose(online_all, ref_filter(init, A, E, obs[0]), atol=2e-5)
    # the public eager API on the last 50 steps, from the scan's belief
    b = jnp.asarray(online_all[-51])
    for t in range(9_950, 10_000):
        b = online.update(model, b, obs[0, t])
    np.testing.assert_allclose(b, full[-1], atol=2e-5)


def test_batch_model_predictions_equal_the_online_loop():
    for start_row, dt in ((True, 2), (False, 1)):
        model = make_model(7, start_row=start_row, dt=dt)
        obs = np.random.default_rng(8).integers(0, 2, (2, 6, 4))
        mask = np.ones((2, 6), bool)
        mask[1, 4:] = False
        made = np.asarray(model_predictions(model, obs, mask, aligned=False))
        aligned = np.asarray(model_predictions(model, obs, mask))
        for n in range(2):
            belief = online.init_belief(model)
            history = [online.predict(model, belief)]  # the prediction for step dt
            for t in range(int(mask[n].sum())):
                belief = online.update(model, belief, obs[n, t])
                history.append(online.predict(model, belief))
                np.testing.assert_allclose(made[n, t], history[-1], rtol=1e-5, atol=1e-7)
                if t + 1 >= dt:  # the prediction for step t+1, made after step t+1-dt
                    np.testing.assert_allclose(aligned[n, t], history[t + 1 - dt], rtol=1e-5,
                                               atol=1e-7)
                else:
                    np.testing.assert_array_equal(aligned[n, t], 0.0)
            np.testing.assert_array_equal(made[n, int(mask[n].sum()):], 0.0)


def test_vmap_over_robots_and_users():
    model = make_model(9)
    rng = np.random.default_rng(10)
    obs = rng.integers(0, 2, (4, 4))
    beliefs = jnp.broadcast_to(online.init_belief(model), (4, 3))
    got = jax.vmap(online.update, in_axes=(None, 0, 0))(model, beliefs, obs)
    for r in range(4):
        np.testing.assert_allclose(got[r], online.update(model, beliefs[r], obs[r]), rtol=1e-6)
    # many users: one HMM, per-user preference sums
    nums = jnp.asarray(rng.random((5, 3, 2)), jnp.float32)
    models = model.replace(preference_num=nums)  # only the sums carry a user axis
    axes = jax.tree.map(lambda _: None, model).replace(preference_num=0)
    probs = jax.vmap(online.predict, in_axes=(axes, None))(models, got[0])
    for u in range(5):
        want = online.predict(model.replace(preference_num=nums[u]), got[0])
        np.testing.assert_allclose(probs[u], want, rtol=1e-6)


def test_each_step_function_compiles_once_per_shape():
    """New beliefs, observations, dt and model values of the same shapes reuse one compiled
    step; a longer stream never recompiles (unlike filtering a growing prefix)."""
    model = make_model(11)
    other = make_model(12)  # same static fields, other values

    def run(m, belief, t):
        belief = online.update(m, belief, np.array([t % 2, 1, 0, 1]))
        online.decide(m, online.predict(m, belief, t))
        online.step(m, belief, [1, 0, 1, 1])
        return online.update(m, belief, np.array([0, 0, 1, 0]))  # belief as a jax.Array

    for m in (model, online.prepare(model)):  # warm up both model kinds
        run(m, online.init_belief(m), 0)
    with compilations() as compiled:
        for t, m in enumerate((model, other, online.prepare(other), model, other)):
            run(m, online.init_belief(m), t)
    assert compiled == [], compiled


def test_prepared_model_gives_the_same_results():
    model = make_model(15)
    om = online.prepare(model)
    assert om.num_states == 3 and om.num_features == 4 and om.num_behaviours == 2
    np.testing.assert_allclose(om.preference_probs, model.preference_probs)
    b1 = b2 = online.init_belief(model)
    np.testing.assert_array_equal(online.init_belief(om), b1)
    for o in np.random.default_rng(16).integers(0, 2, (5, 4)):
        b1, b2 = online.update(model, b1, o), online.update(om, b2, o)
        np.testing.assert_allclose(b1, b2, rtol=1e-6)
        p1, p2 = online.predict(model, b1, 2), online.predict(om, b2, 2)
        np.testing.assert_allclose(p1, p2, rtol=1e-6)
        np.testing.assert_array_equal(online.decide(model, p1), online.decide(om, p1))


def test_impossible_observation_keeps_the_prediction():
    """All states give the observation probability ~0: the belief becomes belief @ A."""
    f = np.float32
    model = make_model(13, K=2, D=2).replace(hmm=BernoulliHMMParams(
        jnp.asarray([0.5, 0.5], f), jnp.asarray([[0.9, 0.1], [0.2, 0.8]], f),
        jnp.asarray([[0.0, 0.0], [0.0, 0.0]], f)))
    belief = jnp.asarray([0.25, 0.75], f)
    got = online.update(model, belief, [1, 1])
    np.testing.assert_allclose(got, [0.25 * 0.9 + 0.75 * 0.2, 0.25 * 0.1 + 0.75 * 0.8],
                               rtol=1e-6)


@pytest.mark.parametrize("call, match", [
    (lambda m: online.update(m, online.init_belief(m), [0, 1]), r"obs_t .*D = 4"),
    (lambda m: online.update(m, online.init_belief(m), [0, 1, 2, 0]), r"feature 2 \('f2'\)"),
    (lambda m: online.update(m, np.ones(2) / 2, [0, 1, 1, 0]), r"belief .*K = 3"),
    (lambda m: online.update(m, np.array([0.5, 0.6, 0.2]), [0, 1, 1, 0]), "belief must sum"),
    (lambda m: online.predict(m, online.init_belief(m), -1), "dt must be an integer"),
    (lambda m: online.predict(m, online.init_belief(m), 1.5), "dt must be an integer"),
    (lambda m: online.decide(m, np.zeros(3)), r"probs .*B = 2"),
    (lambda m: online.init_belief(object()), "model must be a SupportModel"),
    (lambda m: online.update(m.replace(feature_names=("a",)), np.zeros(3), [0, 1, 1, 0]),
     "feature_names"),
])
def test_bad_input_names_the_problem(call, match):
    with pytest.raises(ValueError, match=match):
        call(make_model(14))


def test_prepared_default_dt_is_eq_4_4_with_the_models_dt():
    """predict(prepare(model), belief) uses the precomputed A^dt P (and the empty belief's
    initial A^(dt-1) P): float64 reference for dt = 0, 1, 3."""
    for dt in (0, 1, 3):
        model = make_model(17, start_row=False, dt=dt)
        init, A, _, P = np_params(model)
        om = online.prepare(model)
        empty = online.init_belief(om)
        want_empty = np.zeros(2) if dt == 0 else init @ np.linalg.matrix_power(A, dt - 1) @ P
        np.testing.assert_allclose(online.predict(om, empty), want_empty, rtol=1e-5, atol=1e-7)
        belief = online.update(om, empty, [1, 0, 0, 1])
        want = np.asarray(belief, np.float64) @ np.linalg.matrix_power(A, dt) @ P
        np.testing.assert_allclose(online.predict(om, belief), want, rtol=1e-5)
        np.testing.assert_allclose(online.predict(model, belief), want, rtol=1e-5)
        _, probs, _ = online.step(om, empty, [1, 0, 0, 1])
        np.testing.assert_allclose(probs, want, rtol=1e-5)
