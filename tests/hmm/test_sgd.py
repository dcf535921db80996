"""``hmm.fit_sgd``: minibatch gradient MAP fitting with optax.

Checked against independent references: the objective against a float64 brute-force
likelihood over all state paths plus a NumPy log prior (exact at the start and, with a zero
learning rate, for every epoch's sum of padded minibatch objectives); the optimum against
Baum-Welch (``fit_em``, tested on its own) on a planted model (within 0.02 nats per step); the
MAP objective against EM's MAP fixed point (a stationary point of the same objective, so SGD
started there must stay there). Plus jit / vmap variants, one compilation per shape and the
input checks.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from flax import struct
from hmm_oracles import bernoulli_log_lik, brute_force, prefix_mask

from hrcjax import hmm
from hrcjax.hmm import sgd


def _reference_objective(params, obs, lengths, prior=(0.0, 0.0, 0.0, 0.0)):
    """float64: sum over sequences of brute-force log p(y) + sum a log p (fit_em's prior)."""
    pi, a, e = (np.asarray(x, np.float64) for x in params)
    ll = sum(
        brute_force(pi, a, bernoulli_log_lik(e, obs[n, :length])).log_likelihood
        for n, length in enumerate(lengths) if length > 0
    )
    a_i, a_t, a_e, b_e = prior
    lp = np.sum(a_i * np.log(pi)) + np.sum(a_t * np.log(a)) + np.sum(a_e * np.log(e))
    return ll + lp + np.sum(b_e * np.log1p(-e))


def _planted(seed, k=3, d=6, stay=0.8):
    """K sticky states; state k switches its own block of D / K features on (p = 0.85), the
    rest stay mostly off (0.1, plus noise), so every pair of states differs in 4 features."""
    rng = np.random.default_rng(seed)
    a = np.full((k, k), (1 - stay) / (k - 1))
    np.fill_diagonal(a, stay)
    own = np.arange(d)[None, :] // (d // k) == np.arange(k)[:, None]
    e = np.where(own, 0.85, 0.1) + rng.uniform(-0.05, 0.05, (k, d))
    return hmm.BernoulliHMMParams.create(np.ones(k) / k, a, e)


def _sample(seed, params, n, t):
    """NumPy draw of n sequences of t steps: (n, t, D) float32."""
    rng = np.random.default_rng(seed)
    pi, a, e = (np.asarray(x, np.float64) for x in params)
    h = np.zeros((n, t), int)
    h[:, 0] = rng.choice(len(pi), n, p=pi / pi.sum())
    cum = np.cumsum(a, 1)
    for s in range(1, t):
        h[:, s] = np.minimum((rng.random(n)[:, None] > cum[h[:, s - 1]]).sum(1), len(pi) - 1)
    return (rng.random((n, t, e.shape[1])) < e[h]).astype(np.float32)


# Shared shapes and static options, so that tests reuse each other's compilations.
PLANTED = dict(n=128, t=20)
FIT_B = dict(num_epochs=60, batch_size=32, num_restarts=3)
EM_B = dict(num_iters=300, num_restarts=3)
FIT_A = dict(num_epochs=5, batch_size=8, num_restarts=2)


def test_objective_equals_brute_force_and_compiles_once(monkeypatch):
    """objective[:, 0] is exact; with a zero learning rate every epoch's *running* objective (the
    sum of its minibatch objectives: 10 recordings in batches of 4, so the last one is padded)
    equals the full objective too, so the minibatch scaling and the prior split are unbiased.
    A second fit of the same shapes (new data, mask, key, learning rate, pseudo-counts) reuses
    the compilation; a new shape retraces (so the counter can fail)."""
    chex.clear_trace_counter()
    monkeypatch.setattr(
        sgd, "fit_sgd_jit",
        jax.jit(chex.assert_max_traces(sgd.fit_sgd_impl, n=1),
                static_argnames=("optimizer", "batch_size", "num_epochs", "full_objective",
                                 "unroll")),
    )
    rng = np.random.default_rng(0)
    k, t, d = 3, 5, 4
    lengths = np.array([5, 3, 0, 1, 5, 4, 2, 5, 5, 1])
    mask = prefix_mask(lengths, t)
    obs = (rng.random((len(lengths), t, d)) < 0.5).astype(np.float32)
    init = hmm.random_params(jax.random.key(1), k, d)
    prior = (0.5, 1.0, 0.3, 0.7)
    res = hmm.fit_sgd(
        jax.random.key(2), np.where(mask[..., None], obs, np.nan), mask, k,
        learning_rate=0.0, batch_size=4, num_epochs=3, init_params=init,
        initial_pseudocount=prior[0], transition_pseudocount=prior[1],
        emission_pseudocount=prior[2:], full_objective=False,
    )
    ref = _reference_objective(init, obs, lengths, prior)
    chex.assert_shape(res.objective, (1, 4))
    np.testing.assert_allclose(np.asarray(res.objective[0]), ref, rtol=2e-5)
    np.testing.assert_allclose(float(res.final_objective[0]), ref, rtol=2e-5)
    assert int(res.num_updates[0]) == 3
    obs2 = rng.random(obs.shape) < 0.3
    res2 = hmm.fit_sgd(jax.random.key(5), obs2, prefix_mask(lengths[::-1], t), k,
                       learning_rate=0.2, batch_size=4, num_epochs=3, transition_pseudocount=2.0,
                       full_objective=False)
    assert float(res2.final_objective[0]) > float(res2.objective[0, 0])
    with pytest.raises(AssertionError, match="traced > 1"):
        hmm.fit_sgd(jax.random.key(1), obs[:9], mask[:9], k, batch_size=4, num_epochs=3,
                    full_objective=False)


def test_planted_model_reaches_em_likelihood():
    """Issue 14: on a planted model SGD reaches within 0.02 nats per step of EM's likelihood."""
    true = _planted(3)
    n, t = PLANTED["n"], PLANTED["t"]
    obs = _sample(4, true, n, t)
    steps = n * t
    em = hmm.fit_em(jax.random.key(5), obs, None, 3, **EM_B)
    res = hmm.fit_sgd(jax.random.key(6), obs, None, 3, **FIT_B)
    em_ll = float(em.final_objective.max()) / steps
    sgd_ll = float(res.final_objective[res.best_restart]) / steps
    true_ll = float(hmm.log_likelihood(true, obs).sum()) / steps
    assert sgd_ll >= em_ll - 0.02, (sgd_ll, em_ll)
    assert em_ll >= true_ll - 0.01  # the ML fit is at least as likely as the truth
    # The reported objective is the likelihood of the returned parameters (no prior here).
    np.testing.assert_allclose(float(hmm.log_likelihood(res.params, obs).sum()) / steps, sgd_ll,
                               atol=1e-4)
    curve = np.asarray(res.objective[res.best_restart]) / steps
    assert curve[-1] > curve[0] + 0.1


@struct.dataclass
class _SavedModel:
    """Stand-in for a saved support model: anything with a ``.hmm`` field is accepted."""

    hmm: hmm.BernoulliHMMParams
    note: int = struct.field(pytree_node=False, default=0)


def test_map_fixed_point_of_em_is_kept_and_saved_model_accepted():
    """EM's MAP fixed point is a stationary point of the same objective: SGD started there
    (from a saved-model-like object) must not move away or lose objective."""
    true = _planted(8)
    n, t = PLANTED["n"], PLANTED["t"]
    obs = _sample(9, true, n, t)
    kw = dict(initial_pseudocount=1.0, transition_pseudocount=0.5, emission_pseudocount=(0.5, 2.0))
    em = hmm.fit_em(jax.random.key(10), obs, None, 3, tol=None, **EM_B, **kw)
    em_obj = float(em.final_objective[em.best_restart])
    steps = n * t
    res = hmm.fit_sgd(jax.random.key(11), obs, None, 3, learning_rate=1e-3,
                      init_params=_SavedModel(em.params), **FIT_B, **kw)
    np.testing.assert_allclose(np.asarray(res.objective[:, 0]), em_obj, rtol=1e-5)
    assert float(res.final_objective.min()) / steps >= em_obj / steps - 1e-3
    np.testing.assert_allclose(np.asarray(res.params.emission), np.asarray(em.params.emission),
                               atol=0.01)
    np.testing.assert_allclose(np.asarray(res.params.transition),
                               np.asarray(em.params.transition), atol=0.01)


class SgdVariantsTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    def test_jit_and_eager_agree_and_improve(self):
        true = _planted(12)
        obs = _sample(13, true, 24, 8)
        fit = self.variant(lambda key, o: hmm.fit_sgd(key, o, None, 3, **FIT_A))
        res = fit(jax.random.key(14), obs)
        chex.assert_shape(res.objective, (2, 6))
        chex.assert_shape(res.params.emission, (3, 6))
        init = hmm.random_params(jax.random.split(jax.random.key(14))[0], 3, 6, 2)
        for r in range(2):
            start = hmm.BernoulliHMMParams(*(x[r] for x in init))
            ref0 = _reference_objective(start, np.asarray(obs), [8] * 24)
            np.testing.assert_allclose(float(res.objective[r, 0]), ref0, rtol=2e-5)
        assert np.all(np.asarray(res.final_objective) > np.asarray(res.objective[:, 0]))
        np.testing.assert_allclose(np.asarray(res.params.transition).sum(-1), 1.0, rtol=1e-5)


def test_vmap_over_keys_equals_separate_calls():
    true = _planted(15)
    obs = _sample(16, true, 24, 8)
    keys = jax.random.split(jax.random.key(17), 3)

    def final(key):
        return hmm.fit_sgd(key, obs, None, 3, **FIT_A).final_objective

    batched = np.asarray(jax.vmap(final)(keys))
    single = np.stack([np.asarray(final(k)) for k in keys])
    np.testing.assert_allclose(batched, single, rtol=1e-5)


def test_input_checks_name_the_argument():
    obs = np.zeros((4, 3, 2))
    key = jax.random.key(0)
    with pytest.raises(ValueError, match="obs must be binary"):
        hmm.fit_sgd(key, obs + 0.5, None, 2)
    with pytest.raises(ValueError, match="num_states"):
        hmm.fit_sgd(key, obs, None, 0)
    with pytest.raises(ValueError, match="num_epochs"):
        hmm.fit_sgd(key, obs, None, 2, num_epochs=-1)
    with pytest.raises(ValueError, match="batch_size"):
        hmm.fit_sgd(key, obs, None, 2, batch_size=0)
    with pytest.raises(ValueError, match="optimizer"):
        hmm.fit_sgd(key, obs, None, 2, optimizer="adam")
    with pytest.raises(ValueError, match="learning_rate only applies"):
        hmm.fit_sgd(key, obs, None, 2, optimizer=optax.adam(0.1), learning_rate=0.1)
    with pytest.raises(ValueError, match="learning_rate must be"):
        hmm.fit_sgd(key, obs, None, 2, learning_rate=-1.0)
    with pytest.raises(ValueError, match="init_params shapes"):
        hmm.fit_sgd(key, obs, None, 3, init_params=hmm.random_params(key, 2, 2))
    with pytest.raises(ValueError, match="init_params must be"):
        hmm.fit_sgd(key, obs, None, 2, init_params=object())
    with pytest.raises(ValueError, match="transition_pseudocount"):
        hmm.fit_sgd(key, obs, None, 2, transition_pseudocount=-1.0)
    with pytest.raises(ValueError, match="mask"):
        hmm.fit_sgd(key, obs, np.ones((4, 2), bool), 2)


def test_logit_round_trip():
    rng = np.random.default_rng(3)
    p = hmm.BernoulliHMMParams.create(rng.dirichlet(np.ones(4)), rng.dirichlet(np.ones(4), 4),
                                      rng.uniform(0.01, 0.99, (4, 5)))
    back = sgd.from_logits(sgd.to_logits(p))
    for x, y in zip(back, p, strict=True):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-6)
    z = sgd.to_logits(hmm.BernoulliHMMParams(jnp.array([1.0, 0.0]), jnp.eye(2),
                                             jnp.array([[0.0, 1.0], [0.5, 0.5]])))
    assert all(bool(jnp.all(jnp.isfinite(x))) for x in z)
