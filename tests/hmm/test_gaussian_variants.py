"""Every public Gaussian-HMM function, eagerly and under jit (chex.variants), against independent
references: brute force over all state paths with SciPy densities (K = 3, T = 4), a float64 NumPy
Baum-Welch step, known clusters, a known sampling model.

The jit variant traces the arrays (observations, mask, feature mask, parameters, keys,
tolerance), so it also checks that the public API is jit-safe.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
from hmm_oracles import brute_force, gaussian_log_lik, prefix_mask, random_markov

from hrcjax.hmm import gaussian as G

K, D, T = 3, 2, 4
LENGTHS = np.array([4, 3, 1])
TOL32 = dict(atol=2e-5, rtol=2e-5)


class GaussianVariantsTest(chex.TestCase):
    def setUp(self):
        super().setUp()
        rng = np.random.default_rng(1)
        self.pi, self.a = random_markov(rng, K)
        self.mu = rng.normal(0, 1.5, (K, D))
        self.var = rng.uniform(0.3, 2.0, (K, D))
        self.params = G.GaussianHMMParams.create(self.pi, self.a, self.mu, self.var)
        self.mask = prefix_mask(LENGTHS, T)
        y = rng.normal(0, 1.5, (len(LENGTHS), T, D)).astype(np.float32)
        self.y = y
        self.obs = np.where(self.mask[..., None], y, np.nan)
        self.ref = [
            brute_force(self.pi, self.a, gaussian_log_lik(self.mu, self.var, y[n, :length]))
            for n, length in enumerate(LENGTHS)
        ]

    @chex.variants(with_jit=True, without_jit=True)
    def test_inference_and_decoding(self):
        args = (self.params, self.obs, self.mask)
        ll = self.variant(G.log_likelihood)(*args)
        post = self.variant(G.posteriors)(*args)
        path = self.variant(G.viterbi)(*args)
        path_post = self.variant(lambda p, o, m: G.decode(p, o, m, method="posterior"))(*args)
        chex.assert_shape([ll, post.log_likelihood], (len(LENGTHS),))
        chex.assert_shape([post.filtered, post.smoothed], (len(LENGTHS), T, K))
        chex.assert_type([path, path_post], jnp.int32)
        for n, length in enumerate(LENGTHS):
            ref = self.ref[n]
            np.testing.assert_allclose(ll[n], ref.log_likelihood, **TOL32)
            np.testing.assert_allclose(post.log_likelihood[n], ref.log_likelihood, **TOL32)
            np.testing.assert_allclose(post.filtered[n, :length], ref.filtered, **TOL32)
            np.testing.assert_allclose(post.smoothed[n, :length], ref.smoothed, **TOL32)
            np.testing.assert_array_equal(path[n, :length], ref.path)
            np.testing.assert_array_equal(path_post[n, :length], ref.smoothed.argmax(1))
            assert np.all(np.asarray(path[n, length:]) == -1)
            assert np.all(np.asarray(path_post[n, length:]) == -1)
        chex.assert_trees_all_close(post, G.posteriors(*args), **TOL32)

    @chex.variants(with_jit=True, without_jit=True)
    def test_feature_mask(self):
        fmask = np.array([False, True])
        ll = self.variant(lambda p, o, m, f: G.log_likelihood(p, o, m, feature_mask=f))(
            self.params, self.obs, self.mask, fmask
        )
        for n, length in enumerate(LENGTHS):
            le = gaussian_log_lik(self.mu[:, 1:], self.var[:, 1:], self.y[n, :length, 1:])
            np.testing.assert_allclose(ll[n], brute_force(self.pi, self.a, le).log_likelihood,
                                       **TOL32)

    @chex.variants(with_jit=True, without_jit=True)
    def test_sample_known_states_and_noise(self):
        perm = np.array([1, 2, 0])
        var = np.array([[0.25, 1.0], [1.0, 4.0], [0.5, 0.5]])
        params = G.GaussianHMMParams.create([0.0, 0.0, 1.0], np.eye(K)[perm], self.mu, var)
        sample = self.variant(lambda key, p: G.sample(key, p, 200, 4))
        obs, states = sample(jax.random.key(2), params)
        chex.assert_shape(obs, (200, 4, D))
        want = [2]
        for _ in range(3):
            want.append(perm[want[-1]])
        np.testing.assert_array_equal(states, np.broadcast_to(want, (200, 4)))
        z = (np.asarray(obs) - self.mu[want]) / np.sqrt(var[want])  # standard normal
        assert abs(z.mean()) < 0.1 and abs(z.std() - 1.0) < 0.1
        key = jax.random.key(3)
        chex.assert_trees_all_close(sample(key, self.params), G.sample(key, self.params, 200, 4),
                                    rtol=1e-6)

    @chex.variants(with_jit=True, without_jit=True)
    def test_kmeans_init_and_create(self):
        centres = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 6.0]])
        rng = np.random.default_rng(2)
        labels = rng.integers(0, K, (8, 6))
        obs = (centres[labels] + rng.normal(0, 0.3, (8, 6, D))).astype(np.float32)
        mask = prefix_mask(rng.integers(3, 7, 8), 6)
        init = self.variant(lambda key, o, m: G.kmeans_init(key, o, m, K, num_points=64))(
            jax.random.key(0), obs, mask
        )
        order = np.lexsort(np.round(np.asarray(init.means)).T[::-1])
        np.testing.assert_allclose(np.asarray(init.means)[order], centres[[0, 2, 1]], atol=0.2)
        np.testing.assert_allclose(init.initial, np.full(K, 1 / K), rtol=1e-6)
        np.testing.assert_allclose(np.diag(init.transition), 0.9, rtol=1e-6)
        np.testing.assert_allclose(init.transition.sum(1), 1.0, rtol=1e-6)
        made = self.variant(G.GaussianHMMParams.create)(self.pi, self.a, self.mu, self.var)
        chex.assert_trees_all_close(made, G.GaussianHMMParams(self.pi, self.a, self.mu, self.var),
                                    rtol=1e-6)

    @chex.variants(with_jit=True, without_jit=True)
    def test_fit_em_one_step(self):
        # fit_em starts from kmeans_init with the restart's key; one update from there must be
        # the Baum-Welch step computed from brute-force expected counts.
        kw = dict(num_points=32, kmeans_iters=3)
        key = jax.random.key(5)
        start = G.kmeans_init(jax.random.split(key, 1)[0], self.obs, self.mask, K,
                              var_floor=1e-3, num_points=32, num_iters=3)
        fit = self.variant(
            lambda key, o, m: G.fit_em(key, o, m, K, num_iters=1, tol=None,
                                       transition_pseudocount=0.5, **kw)
        )(key, self.obs, self.mask)
        pi0, a0, mu0, var0 = (np.asarray(x, np.float64) for x in start)
        refs = [brute_force(pi0, a0, gaussian_log_lik(mu0, var0, self.y[n, :length]))
                for n, length in enumerate(LENGTHS)]
        c_init = sum(r.smoothed[0] for r in refs)
        c_trans = sum(r.transition_counts for r in refs) + 0.5
        gam = np.concatenate([r.smoothed for r in refs])  # (sum L, K)
        ys = np.concatenate([self.y[n, :length] for n, length in enumerate(LENGTHS)])
        nk = gam.sum(0)[:, None]
        mu = gam.T @ ys / nk
        var = np.stack([(gam[:, k, None] * (ys - mu[k]) ** 2).sum(0) for k in range(K)]) / nk
        want = G.GaussianHMMParams(c_init / c_init.sum(), c_trans / c_trans.sum(1, keepdims=True),
                                   mu, np.maximum(var, 1e-3))
        chex.assert_trees_all_close(fit.params, want, atol=1e-4, rtol=1e-4)
        obj0 = sum(r.log_likelihood for r in refs) + (0.5 * np.log(a0)).sum()
        np.testing.assert_allclose(fit.objective[0, 0], obj0, rtol=1e-5)

    @chex.variants(with_jit=True, without_jit=True)
    def test_fit_em_tolerance_stop(self):
        kw = dict(num_iters=8, num_restarts=2, num_points=32, kmeans_iters=3)
        key = jax.random.key(6)
        full = G.fit_em(key, self.obs, self.mask, K, tol=None, **kw)
        curve = np.asarray(full.objective, np.float64)
        gains = np.diff(curve, axis=1)
        n_valid = int(LENGTHS.sum())
        tol_total = 1.1 * gains[0, 2]
        assert tol_total > 0 and np.all(np.abs(gains - tol_total) > 1e-3 * tol_total)
        stop = np.array([1 + int(np.argmax(g < tol_total)) if np.any(g < tol_total) else 8
                         for g in gains])
        assert stop[0] <= 3
        res = self.variant(lambda key, o, m, tol: G.fit_em(key, o, m, K, tol=tol, **kw))(
            key, self.obs, self.mask, tol_total / n_valid
        )
        np.testing.assert_array_equal(res.num_updates, stop)
        for r in range(2):
            np.testing.assert_allclose(res.objective[r, : stop[r] + 1], curve[r, : stop[r] + 1],
                                       rtol=1e-6)
        eager = G.fit_em(key, self.obs, self.mask, K, tol=tol_total / n_valid, **kw)
        chex.assert_trees_all_close(res, eager, rtol=1e-6)

    @chex.variants(with_jit=True, without_jit=True)
    def test_groups_equal_single_fits(self):
        # Group 1 switches its second channel off. Each group's reported objective is the
        # log-likelihood of its parameters, and its paths are the single-model Viterbi paths.
        kw = dict(num_iters=3, tol=None, num_points=32, kmeans_iters=3)
        obs = np.stack([self.obs, self.obs[..., ::-1]])
        fmask = np.array([[True, True], [True, False]])
        key = jax.random.key(7)
        fit = self.variant(lambda key, o, m, f: G.fit_em_groups(key, o, m, f, K, **kw))(
            key, obs, self.mask, fmask
        )
        paths = self.variant(G.viterbi_groups)(fit.params, obs, self.mask, fmask)
        chex.assert_shape(paths, (2, len(LENGTHS), T))
        for g in range(2):
            p_g = jax.tree_util.tree_map(lambda x, g=g: x[g], fit.params)
            ll = G.log_likelihood(p_g, obs[g], self.mask, feature_mask=fmask[g]).sum()
            np.testing.assert_allclose(fit.final_objective[g, fit.best_restart[g]], ll, rtol=1e-5)
            assert np.all(np.diff(np.asarray(fit.objective[g]), axis=-1) >= -1e-4)
            np.testing.assert_array_equal(paths[g], G.viterbi(p_g, obs[g], self.mask, fmask[g]))
        # switched-off channel: group 1's likelihood ignores it
        p1 = jax.tree_util.tree_map(lambda x: x[1], fit.params)
        p1_cut = G.GaussianHMMParams(p1.initial, p1.transition, p1.means[:, :1],
                                     p1.variances[:, :1])
        np.testing.assert_allclose(G.log_likelihood(p1, obs[1], self.mask, feature_mask=fmask[1]),
                                   G.log_likelihood(p1_cut, obs[1][..., :1], self.mask), rtol=1e-5)
