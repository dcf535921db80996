"""Every public Bernoulli-HMM function, eagerly and under jit (chex.variants), against brute force
over all state paths (float64 NumPy) on a tiny model: K = 3 states, T = 4 steps, variable lengths.

The jit variant traces the arrays (observations, mask, parameters, keys, tolerance), so it also
checks that the public API is jit-safe: host checks skipped, the tolerance counted in the graph.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
from hmm_oracles import bernoulli_log_lik, brute_force, prefix_mask, random_markov

from hrcjax import hmm

K, D, T = 3, 2, 4
LENGTHS = np.array([4, 2, 1])
TOL32 = dict(atol=2e-5, rtol=2e-5)


def _padded(params: hmm.BernoulliHMMParams, kp: int) -> hmm.BernoulliHMMParams:
    """The same model inside kp states (inert padding: no initial mass, no transitions in)."""
    k = params.initial.shape[0]
    pi = np.concatenate([np.asarray(params.initial), np.zeros(kp - k)])
    a = np.eye(kp)
    a[:k, :k] = params.transition
    e = np.full((kp, params.emission.shape[1]), 0.5)
    e[:k] = params.emission
    return hmm.BernoulliHMMParams.create(pi, a, e)


class BernoulliVariantsTest(chex.TestCase):
    def setUp(self):
        super().setUp()
        rng = np.random.default_rng(0)
        self.pi, self.a = random_markov(rng, K)
        self.e = rng.uniform(0.1, 0.9, (K, D))
        self.params = hmm.BernoulliHMMParams.create(self.pi, self.a, self.e)
        self.mask = prefix_mask(LENGTHS, T)
        obs = (rng.random((len(LENGTHS), T, D)) < 0.5).astype(np.float32)
        self.obs = np.where(self.mask[..., None], obs, np.nan)  # NaN at masked steps is ignored
        self.ref = [
            brute_force(self.pi, self.a, bernoulli_log_lik(self.e, obs[n, :length]))
            for n, length in enumerate(LENGTHS)
        ]

    def _check_posteriors(self, ll, filt, smo):
        chex.assert_shape(ll, (len(LENGTHS),))
        chex.assert_shape([filt, smo], (len(LENGTHS), T, K))
        for n, length in enumerate(LENGTHS):
            np.testing.assert_allclose(ll[n], self.ref[n].log_likelihood, **TOL32)
            np.testing.assert_allclose(filt[n, :length], self.ref[n].filtered, **TOL32)
            np.testing.assert_allclose(smo[n, :length], self.ref[n].smoothed, **TOL32)
            assert np.all(np.asarray(filt[n, length:]) == 0)
            assert np.all(np.asarray(smo[n, length:]) == 0)

    @chex.variants(with_jit=True, without_jit=True)
    def test_inference(self):
        args = (self.params, self.obs, self.mask)
        post = self.variant(hmm.posteriors)(*args)
        self._check_posteriors(*post)
        ll = self.variant(hmm.log_likelihood)(*args)
        filt = self.variant(hmm.filter)(*args)
        smo = self.variant(hmm.smooth)(*args)
        self._check_posteriors(ll, filt, smo)
        eager = hmm.posteriors(*args)
        chex.assert_trees_all_close(post, eager, **TOL32)

    @chex.variants(with_jit=True, without_jit=True)
    def test_viterbi_and_padding_states(self):
        path = self.variant(hmm.viterbi)(self.params, self.obs, self.mask)
        chex.assert_shape(path, (len(LENGTHS), T))
        chex.assert_type(path, jnp.int32)
        for n, length in enumerate(LENGTHS):
            np.testing.assert_array_equal(path[n, :length], self.ref[n].path)
            assert np.all(np.asarray(path[n, length:]) == -1)
        # num_states (traced under jit) masks the padding states: same path, same posteriors.
        padded = _padded(self.params, 5)
        k = jnp.int32(K)
        path_p = self.variant(lambda p, o, m, k: hmm.viterbi(p, o, m, num_states=k))(
            padded, self.obs, self.mask, k
        )
        np.testing.assert_array_equal(path_p, path)
        ll, filt, smo = self.variant(lambda p, o, m, k: hmm.posteriors(p, o, m, num_states=k))(
            padded, self.obs, self.mask, k
        )
        self._check_posteriors(ll, filt[..., :K], smo[..., :K])
        assert np.all(np.asarray(smo[..., K:]) == 0)

    @chex.variants(with_jit=True, without_jit=True)
    def test_predict(self):
        filt = np.asarray(hmm.filter(self.params, self.obs, self.mask))
        for dt in (0, 1, 3, 6):
            got = self.variant(hmm.predict)(filt, self.params, dt)
            ref = filt.astype(np.float64)
            for _ in range(dt):
                ref = ref @ self.a
            np.testing.assert_allclose(got, ref, **TOL32)

    @chex.variants(with_jit=True, without_jit=True)
    def test_sample_deterministic_model(self):
        # One-hot start, a permutation as transition and 0/1 emissions: the draw is known.
        perm = np.array([2, 0, 1])
        e = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
        params = hmm.BernoulliHMMParams.create([0.0, 1.0, 0.0], np.eye(K)[perm], e)
        sample = self.variant(lambda key, p: hmm.sample(key, p, 3, 5))
        obs, states = sample(jax.random.key(4), params)
        chex.assert_shape(obs, (3, 5, D))
        chex.assert_type([obs, states], jnp.int32)
        want = [1]
        for _ in range(4):
            want.append(perm[want[-1]])
        np.testing.assert_array_equal(states, np.broadcast_to(want, (3, 5)))
        np.testing.assert_array_equal(obs, e[np.asarray(states)])
        # Random model: jit and eager give the same draw for the same key.
        key = jax.random.key(5)
        chex.assert_trees_all_equal(sample(key, self.params), hmm.sample(key, self.params, 3, 5))

    @chex.variants(with_jit=True, without_jit=True)
    def test_random_params_and_create(self):
        p = self.variant(lambda key: hmm.random_params(key, K, D, num_restarts=4))(
            jax.random.key(1)
        )
        chex.assert_shape([p.initial, p.transition, p.emission], [(4, K), (4, K, K), (4, K, D)])
        np.testing.assert_allclose(p.initial.sum(-1), 1.0, rtol=1e-6)
        np.testing.assert_allclose(p.transition.sum(-1), 1.0, rtol=1e-6)
        assert np.all((np.asarray(p.emission) >= 0.01) & (np.asarray(p.emission) <= 0.99))
        # Dirichlet(1, 1, 1) rows: distinct restarts differ
        assert np.ptp(np.asarray(p.initial[:, 0])) > 0
        chex.assert_trees_all_close(
            p, hmm.random_params(jax.random.key(1), K, D, num_restarts=4), rtol=1e-6
        )
        made = self.variant(hmm.BernoulliHMMParams.create)(self.pi, self.a, self.e)
        chex.assert_trees_all_close(made, hmm.BernoulliHMMParams(self.pi, self.a, self.e),
                                    rtol=1e-6)

    @chex.variants(with_jit=True, without_jit=True)
    def test_fit_em_one_step(self):
        # One Baum-Welch step from given parameters = normalised brute-force expected counts.
        a_trans = np.full((K, K), 0.5) + np.eye(K)
        fit = self.variant(
            lambda o, m, init: hmm.fit_em(
                jax.random.key(0), o, m, K, num_iters=1, tol=None, init_params=init,
                transition_pseudocount=a_trans, emission_pseudocount=(0.3, 0.7),
            )
        )(self.obs, self.mask, self.params)
        c_init = sum(r.smoothed[0] for r in self.ref)
        c_trans = sum(r.transition_counts for r in self.ref) + a_trans
        y = np.nan_to_num(self.obs)
        gam = [r.smoothed for r in self.ref]
        c_one = sum(g.T @ y[n, : len(g)] for n, g in enumerate(gam)) + 0.3
        c_all = sum(g.sum(0) for g in gam)[:, None] + 1.0
        want = hmm.BernoulliHMMParams(
            c_init / c_init.sum(), c_trans / c_trans.sum(1, keepdims=True), c_one / c_all
        )
        chex.assert_trees_all_close(fit.params, want, **TOL32)
        log_prior = (a_trans * np.log(self.a)).sum() + (
            0.3 * np.log(self.e) + 0.7 * np.log1p(-self.e)
        ).sum()
        obj0 = sum(r.log_likelihood for r in self.ref) + log_prior
        np.testing.assert_allclose(fit.objective[0, 0], obj0, **TOL32)
        chex.assert_shape(fit.objective, (1, 2))

    @chex.variants(with_jit=True, without_jit=True)
    def test_fit_em_tolerance_stop(self):
        kw = dict(num_iters=10, num_restarts=2)
        fit = self.variant(lambda key, o, m, tol: hmm.fit_em(key, o, m, K, tol=tol, **kw))
        key = jax.random.key(3)
        full = hmm.fit_em(key, self.obs, self.mask, K, tol=None, **kw)
        curve = np.asarray(full.objective, np.float64)
        assert np.all(np.isfinite(curve))
        n_valid = int(LENGTHS.sum())
        # A tolerance 10% above the third increase of restart 0: the stop index follows from the
        # full curve (the first update whose gain is below tol * number of valid steps).
        tol_total = 1.1 * (curve[0, 3] - curve[0, 2])
        gains = np.diff(curve, axis=1)
        assert np.all(np.abs(gains - tol_total) > 1e-3 * tol_total)  # no borderline case
        stop = np.array([1 + int(np.argmax(g < tol_total)) if np.any(g < tol_total) else 10
                         for g in gains])
        assert stop[0] <= 3
        res = fit(key, self.obs, self.mask, tol_total / n_valid)
        np.testing.assert_array_equal(res.num_updates, stop)
        for r in range(2):
            np.testing.assert_allclose(res.objective[r, : stop[r] + 1], curve[r, : stop[r] + 1],
                                       rtol=1e-6)
            assert np.all(np.isnan(np.asarray(res.objective[r, stop[r] + 1 :])))
        # the same iteration and numbers as the eager call
        eager = hmm.fit_em(key, self.obs, self.mask, K, tol=tol_total / n_valid, **kw)
        chex.assert_trees_all_close(res, eager, rtol=1e-6)
