"""Tests of hrcjax.hmm against independent references (brute force, NumPy float64 recursions)."""

from __future__ import annotations

import itertools

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.special import logsumexp

from hrcjax import hmm
from hrcjax.hmm.bernoulli import em as bernoulli_em
from hrcjax.hmm.bernoulli import starts as bernoulli_starts

# ------------------------------------------------------------------------------------------
# independent references (NumPy, float64)


def np_bernoulli_loglik(emission: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(T, D) binary -> (T, K) log p(y_t | k), feature by feature."""
    p = np.asarray(emission, np.float64)
    out = np.zeros((y.shape[0], p.shape[0]))
    for t in range(y.shape[0]):
        for k in range(p.shape[0]):
            out[t, k] = np.sum(np.where(y[t] == 1, np.log(p[k]), np.log1p(-p[k])))
    return out


def brute_force(initial, transition, log_lik):
    """Enumerate all K^T paths of one sequence: loglik, filtered (T, K), smoothed (T, K)."""
    initial, transition = np.asarray(initial, float), np.asarray(transition, float)
    lik = np.exp(np.asarray(log_lik, float))
    t_len, k = lik.shape

    def joint(path):
        pr = initial[path[0]] * lik[0, path[0]]
        for t in range(1, len(path)):
            pr *= transition[path[t - 1], path[t]] * lik[t, path[t]]
        return pr

    smoothed = np.zeros((t_len, k))
    total = 0.0
    for path in itertools.product(range(k), repeat=t_len):
        pr = joint(path)
        total += pr
        for t, h in enumerate(path):
            smoothed[t, h] += pr
    filtered = np.zeros((t_len, k))
    for t in range(t_len):
        for path in itertools.product(range(k), repeat=t + 1):
            filtered[t, path[-1]] += joint(path)
        filtered[t] /= filtered[t].sum()
    return np.log(total), filtered, smoothed / total


def reference_em_step(p0, seqs, a_init=0.0, a_trans=0.0, a_em=0.0, b_em=0.0):
    """One textbook Baum-Welch step (Rabiner 1989, unscaled, float64) on a list of sequences.

    Returns (objective of p0 = sum log P + log prior, initial, transition, emission).
    """
    pi, a, e = (np.asarray(x, np.float64) for x in p0)
    k, d = e.shape
    c_init, c_trans = np.zeros(k), np.zeros((k, k))
    c_em, c_state = np.zeros((k, d)), np.zeros(k)
    total = 0.0
    for y in seqs:
        t_len = y.shape[0]
        b = np.exp(
            np.array(
                [
                    [np.sum(y[t] * np.log(e[j]) + (1 - y[t]) * np.log(1 - e[j])) for j in range(k)]
                    for t in range(t_len)
                ]
            )
        )
        alpha = np.zeros((t_len, k))
        beta = np.ones((t_len, k))
        alpha[0] = pi * b[0]
        for t in range(1, t_len):
            for j in range(k):
                alpha[t, j] = sum(alpha[t - 1, i] * a[i, j] for i in range(k)) * b[t, j]
        for t in range(t_len - 2, -1, -1):
            for i in range(k):
                beta[t, i] = sum(a[i, j] * b[t + 1, j] * beta[t + 1, j] for j in range(k))
        prob = alpha[-1].sum()
        total += np.log(prob)
        gamma = alpha * beta / prob
        c_init += gamma[0]
        for t in range(t_len - 1):
            for i in range(k):
                for j in range(k):
                    c_trans[i, j] += alpha[t, i] * a[i, j] * b[t + 1, j] * beta[t + 1, j] / prob
        c_em += gamma.T @ y
        c_state += gamma.sum(0)
    log_prior = (
        np.sum(a_init * np.log(pi))
        + np.sum(a_trans * np.log(a))
        + np.sum(a_em * np.log(e))
        + np.sum(b_em * np.log(1 - e))
    )
    new_pi = (c_init + a_init) / (c_init + a_init).sum()
    new_a = (c_trans + a_trans) / (c_trans + a_trans).sum(1, keepdims=True)
    new_e = (c_em + a_em) / (c_state[:, None] + a_em + b_em)
    return total + log_prior, new_pi, new_a, new_e


def random_model(rng, k, d):
    pi = rng.dirichlet(np.ones(k))
    a = rng.dirichlet(np.ones(k), size=k)
    e = rng.uniform(0.1, 0.9, size=(k, d))
    return pi, a, e


def padded_batch(rng, lengths, d, t_max, fill=0):
    obs = np.full((len(lengths), t_max, d), fill, dtype=np.float64)
    mask = np.zeros((len(lengths), t_max), bool)
    seqs = []
    for n, length in enumerate(lengths):
        y = (rng.random((length, d)) < 0.5).astype(np.float64)
        obs[n, :length] = y
        mask[n, :length] = True
        seqs.append(y)
    return obs, mask, seqs


# ------------------------------------------------------------------------------------------
# inference against brute force


def test_brute_force_loglik_filter_smooth_x64():
    rng = np.random.default_rng(0)
    k, d, t_max = 3, 2, 5
    pi, a, e = random_model(rng, k, d)
    lengths = [5, 3, 1]
    obs, mask, seqs = padded_batch(rng, lengths, d, t_max, fill=np.nan)
    with jax.enable_x64(True):
        params = hmm.BernoulliHMMParams.create(pi, a, e)
        ll = np.asarray(hmm.log_likelihood(params, obs, mask))
        filt = np.asarray(hmm.filter(params, obs, mask))
        smo = np.asarray(hmm.smooth(params, obs, mask))
    for n, y in enumerate(seqs):
        ref_ll, ref_f, ref_s = brute_force(pi, a, np_bernoulli_loglik(e, y))
        length = len(y)
        np.testing.assert_allclose(ll[n], ref_ll, rtol=1e-10)
        np.testing.assert_allclose(filt[n, :length], ref_f, atol=1e-10)
        np.testing.assert_allclose(smo[n, :length], ref_s, atol=1e-10)
        assert np.all(filt[n, length:] == 0) and np.all(smo[n, length:] == 0)


def test_brute_force_float32_and_generic_log_lik():
    """Default float32 path, and the emission-agnostic core on arbitrary (non-Bernoulli) log_lik."""
    rng = np.random.default_rng(1)
    k, t_len, n = 2, 6, 3
    pi, a, _ = random_model(rng, k, 1)
    log_lik = rng.normal(scale=3.0, size=(n, t_len, k)) - 5.0
    res = hmm.forward_backward(
        jnp.asarray(log_lik, jnp.float32),
        None,
        jnp.asarray(pi, jnp.float32),
        jnp.asarray(a, jnp.float32),
    )
    for i in range(n):
        ref_ll, ref_f, ref_s = brute_force(pi, a, log_lik[i])
        np.testing.assert_allclose(res.log_likelihood[i], ref_ll, rtol=1e-5)
        np.testing.assert_allclose(res.filtered[i], ref_f, atol=1e-5)
        np.testing.assert_allclose(res.smoothed[i], ref_s, atol=1e-5)
    # E-step counts: transition counts sum to the number of transitions, initial to N.
    st = hmm.posterior_stats(
        jnp.asarray(log_lik, jnp.float32),
        None,
        jnp.asarray(pi, jnp.float32),
        jnp.asarray(a, jnp.float32),
    )
    np.testing.assert_allclose(st.transition_counts.sum(), n * (t_len - 1), rtol=1e-5)
    np.testing.assert_allclose(st.initial_counts, res.smoothed[:, 0].sum(0), rtol=1e-5)


def test_mask_padding_equals_unpadded():
    rng = np.random.default_rng(2)
    k, d = 3, 4
    pi, a, e = random_model(rng, k, d)
    params = hmm.BernoulliHMMParams.create(pi, a, e)
    lengths = [7, 2, 5, 0]
    obs, mask, seqs = padded_batch(rng, lengths, d, 9, fill=5)  # garbage padding
    ll, filt, smo = hmm.posteriors(params, obs, mask)
    np.testing.assert_allclose(ll, hmm.log_likelihood(params, obs, mask), rtol=1e-6)
    np.testing.assert_allclose(filt, hmm.filter(params, obs, mask), atol=1e-6)
    np.testing.assert_allclose(smo, hmm.smooth(params, obs, mask), atol=1e-6)
    for n, y in enumerate(seqs):
        if len(y) == 0:
            assert ll[n] == 0 and np.all(np.asarray(smo[n]) == 0)
            continue
        ll1, filt1, smo1 = hmm.posteriors(params, y[None])
        np.testing.assert_allclose(ll[n], ll1[0], rtol=1e-6)
        np.testing.assert_allclose(smo[n, : len(y)], smo1[0], atol=1e-6)
        np.testing.assert_allclose(filt[n, : len(y)], filt1[0], atol=1e-6)
    # EM: the padding content does not matter either.
    obs2 = np.where(mask[..., None], obs, 0)
    r1 = hmm.fit_em(jax.random.key(0), obs, mask, 3, num_iters=1, tol=None)
    r2 = hmm.fit_em(jax.random.key(0), obs2, mask, 3, num_iters=1, tol=None)
    for x, y in zip(jax.tree_util.tree_leaves(r1), jax.tree_util.tree_leaves(r2), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


# ------------------------------------------------------------------------------------------
# EM


def test_one_em_step_matches_numpy_reference_x64():
    rng = np.random.default_rng(3)
    k, d = 3, 4
    p0 = random_model(rng, k, d)
    obs, mask, seqs = padded_batch(rng, [6, 4, 6, 1, 3], d, 6, fill=0)
    priors = [
        dict(),
        dict(a_init=0.5, a_trans=np.full((k, k), 1.0) + np.eye(k), a_em=0.3, b_em=0.7),
    ]
    for pr in priors:
        ref_obj, ref_pi, ref_a, ref_e = reference_em_step(p0, seqs, **pr)
        with jax.enable_x64(True):
            res = hmm.fit_em(
                jax.random.key(0),
                obs,
                mask,
                k,
                num_iters=1,
                tol=None,
                init_params=hmm.BernoulliHMMParams.create(*p0),
                initial_pseudocount=pr.get("a_init", 0.0),
                transition_pseudocount=pr.get("a_trans", 0.0),
                emission_pseudocount=(pr.get("a_em", 0.0), pr.get("b_em", 0.0)),
            )
            assert res.params.emission.dtype == jnp.float64
        assert int(res.num_updates[0]) == 1
        np.testing.assert_allclose(res.objective[0, 0], ref_obj, rtol=1e-10)
        np.testing.assert_allclose(res.params.initial, ref_pi, atol=1e-10)
        np.testing.assert_allclose(res.params.transition, ref_a, atol=1e-10)
        np.testing.assert_allclose(res.params.emission, ref_e, atol=1e-10)
        # The objective of the returned parameters is the last curve entry.
        with jax.enable_x64(True):
            ll_new = hmm.log_likelihood(res.params, obs, mask).sum()
        if not pr:
            np.testing.assert_allclose(res.objective[0, 1], ll_new, rtol=1e-10)


def test_one_em_step_float32():
    rng = np.random.default_rng(4)
    k, d = 3, 4
    p0 = random_model(rng, k, d)
    # same shapes as the EM call in test_mask_padding_equals_unpadded: no extra compile
    obs, mask, seqs = padded_batch(rng, [9, 4, 6, 1], d, 9, fill=0)
    _, ref_pi, ref_a, ref_e = reference_em_step(p0, seqs)
    res = hmm.fit_em(
        jax.random.key(0),
        obs,
        mask,
        k,
        num_iters=1,
        tol=None,
        init_params=hmm.BernoulliHMMParams.create(*p0),
    )
    np.testing.assert_allclose(res.params.initial, ref_pi, atol=2e-5)
    np.testing.assert_allclose(res.params.transition, ref_a, atol=2e-5)
    np.testing.assert_allclose(res.params.emission, ref_e, atol=2e-5)


@pytest.mark.parametrize("map_prior", [False, True])
def test_objective_never_decreases_x64(map_prior):
    rng = np.random.default_rng(5)
    obs = (rng.random((40, 12, 5)) < 0.4).astype(np.int8)
    kw = (
        dict(transition_pseudocount=0.5, emission_pseudocount=(1.0, 2.0), initial_pseudocount=1.0)
        if map_prior
        else {}
    )
    with jax.enable_x64(True):
        res = hmm.fit_em(
            jax.random.key(1), obs, None, 4, num_iters=25, tol=None, num_restarts=3, **kw
        )
    curve = np.asarray(res.objective)
    assert curve.shape == (3, 26) and np.all(np.isfinite(curve))
    diffs = np.diff(curve, axis=1)
    assert np.all(diffs >= -1e-9 * np.abs(curve[:, 1:])), diffs.min()
    if map_prior:
        # The reported MAP objective is log-likelihood + unnormalised log prior (independent).
        p = [np.asarray(x, np.float64) for x in res.params]
        lp = (
            np.sum(1.0 * np.log(p[0]))
            + np.sum(0.5 * np.log(p[1]))
            + np.sum(1.0 * np.log(p[2]))
            + np.sum(2.0 * np.log(1 - p[2]))
        )
        seqs = [o.astype(float) for o in obs]
        ref_obj, *_ = reference_em_step(p, seqs)
        b = int(res.best_restart)
        np.testing.assert_allclose(res.final_objective[b], ref_obj + lp, rtol=1e-9)


def test_tolerance_stop_and_padding_of_curve():
    rng = np.random.default_rng(6)
    obs = (rng.random((40, 12, 5)) < 0.4).astype(np.int8)
    res = hmm.fit_em(jax.random.key(2), obs, None, 4, num_iters=25, tol=1e-2, num_restarts=3)
    nu = np.asarray(res.num_updates)
    curve = np.asarray(res.objective)
    assert np.all(nu < 25)
    for r in range(3):
        assert np.all(np.isfinite(curve[r, : nu[r] + 1]))
        assert np.all(np.isnan(curve[r, nu[r] + 1 :]))
        assert curve[r, nu[r]] - curve[r, nu[r] - 1] < 1e-2 * obs.shape[0] * obs.shape[1]
    np.testing.assert_allclose(res.final_objective, curve[np.arange(3), nu])
    assert int(res.best_restart) == int(np.argmax(res.final_objective))
    np.testing.assert_allclose(
        hmm.log_likelihood(res.params, obs).sum(),
        res.final_objective[res.best_restart],
        rtol=1e-5,
    )


def test_planted_model_recovered():
    k = 3
    e_true = np.array(
        [
            [0.9, 0.9, 0.1, 0.1, 0.1, 0.1],
            [0.1, 0.1, 0.9, 0.9, 0.1, 0.1],
            [0.1, 0.1, 0.1, 0.1, 0.9, 0.9],
        ]
    )
    a_true = np.array([[0.8, 0.15, 0.05], [0.05, 0.8, 0.15], [0.15, 0.05, 0.8]])
    true = hmm.BernoulliHMMParams.create(np.ones(k) / k, a_true, e_true)
    obs, _ = hmm.sample(jax.random.key(7), true, 200, 25)
    res = hmm.fit_em(jax.random.key(8), obs, None, k, num_iters=100, num_restarts=4)
    e_fit, a_fit = np.asarray(res.params.emission), np.asarray(res.params.transition)
    best = min(
        itertools.permutations(range(k)), key=lambda perm: np.abs(e_fit[list(perm)] - e_true).max()
    )
    perm = list(best)
    np.testing.assert_allclose(e_fit[perm], e_true, atol=0.05)
    np.testing.assert_allclose(a_fit[np.ix_(perm, perm)], a_true, atol=0.05)


def test_no_recompile_on_new_data_and_key(monkeypatch):
    """A second fit of the same shapes (new data, key, mask, tolerance, pseudo-counts) reuses the
    compiled code: the pure kernels may be traced once each."""
    chex.clear_trace_counter()
    monkeypatch.setattr(
        bernoulli_em,
        "fit_em_jit",
        jax.jit(
            chex.assert_max_traces(bernoulli_em.fit_em_impl, n=1),
            static_argnames=("num_iters", "unroll"),
        ),
    )
    monkeypatch.setattr(
        bernoulli_starts,
        "random_params_jit",
        jax.jit(
            chex.assert_max_traces(bernoulli_starts.random_params_impl, n=1),
            static_argnames=("num_states", "num_features", "num_restarts"),
        ),
    )
    rng = np.random.default_rng(9)
    shape = (40, 12, 5)
    kw = dict(num_iters=25, num_restarts=3, tol=1e-4)
    hmm.fit_em(jax.random.key(0), rng.random(shape) < 0.5, None, 4, **kw)
    mask = np.ones(shape[:2], bool)
    mask[3, 6:] = False
    res = hmm.fit_em(
        jax.random.key(1),
        (rng.random(shape) < 0.3).astype(np.float32),
        mask,
        4,
        transition_pseudocount=0.7,
        **{**kw, "tol": 1e-3},
    )
    jax.block_until_ready(res)
    # A new shape does retrace: the counter does count (the check above can fail).
    with pytest.raises(AssertionError, match="traced > 1"):
        hmm.fit_em(jax.random.key(1), np.zeros((2, 3, 5)), None, 4, **kw)


# ------------------------------------------------------------------------------------------
# prediction, sampling, stability


def test_predict_equals_repeated_transitions():
    rng = np.random.default_rng(10)
    pi, a, e = random_model(rng, 4, 3)
    params = hmm.BernoulliHMMParams.create(pi, a, e)
    filt = hmm.filter(params, (rng.random((2, 5, 3)) < 0.5), None)
    f_np = np.asarray(filt, np.float64)
    jitted = jax.jit(lambda f, dt: hmm.predict(f, params, dt))
    for dt in [0, 1, 2, 3, 5, 8, 13]:
        ref = f_np.copy()
        for _ in range(dt):
            ref = ref @ a
        np.testing.assert_allclose(hmm.predict(filt, params, dt), ref, atol=1e-5)
        np.testing.assert_allclose(jitted(filt, dt), ref, atol=1e-5)
    with pytest.raises(ValueError, match="dt"):
        hmm.predict(filt, params, -1)
    with pytest.raises(ValueError, match="dt"):
        hmm.predict(filt, params, 1.5)


def test_sample_statistics():
    e = np.array([[0.2, 0.7], [0.9, 0.4]])
    a = np.array([[0.7, 0.3], [0.4, 0.6]])
    params = hmm.BernoulliHMMParams.create([1.0, 0.0], a, e)
    obs, states = hmm.sample(jax.random.key(3), params, 400, 30)
    obs, states = np.asarray(obs), np.asarray(states)
    assert obs.shape == (400, 30, 2) and states.shape == (400, 30)
    assert set(np.unique(obs)) <= {0, 1} and np.all(states[:, 0] == 0)
    for k in range(2):
        np.testing.assert_allclose(obs[states == k].mean(0), e[k], atol=0.03)
    trans = np.zeros((2, 2))
    np.add.at(trans, (states[:, :-1].ravel(), states[:, 1:].ravel()), 1)
    np.testing.assert_allclose(trans / trans.sum(1, keepdims=True), a, atol=0.03)
    o2, _ = hmm.sample(jax.random.key(3), params, 400, 30)
    np.testing.assert_array_equal(o2, obs)  # explicit keys: reproducible


def np_log_forward(pi, a, log_b):
    """Log-space forward recursion in float64 (independent of the scaled one)."""
    la = np.log(a)
    alpha = np.log(pi) + log_b[0]
    for t in range(1, log_b.shape[0]):
        alpha = logsumexp(alpha[:, None] + la, axis=0) + log_b[t]
    return logsumexp(alpha)


def test_long_sequences_and_many_features_stay_finite():
    rng = np.random.default_rng(11)
    # T = 10,000
    pi, a, e = random_model(rng, 3, 5)
    params = hmm.BernoulliHMMParams.create(pi, a, e)
    obs, _ = hmm.sample(jax.random.key(4), params, 2, 10_000)
    ll, _, smo = (np.asarray(x) for x in hmm.posteriors(params, obs))
    assert np.all(np.isfinite(ll)) and np.all(np.isfinite(smo))
    np.testing.assert_allclose(smo.sum(-1), 1.0, atol=1e-4)
    ref = np_log_forward(pi, a, np_bernoulli_loglik(e, np.asarray(obs[0])))
    np.testing.assert_allclose(ll[0], ref, rtol=1e-4)
    # D = 100, with extreme emission probabilities (log-likelihoods of several hundred nats)
    pi, a, _ = random_model(rng, 4, 1)
    e = np.clip(rng.random((4, 100)), 0.001, 0.999) ** 3
    params = hmm.BernoulliHMMParams.create(pi, a, e)
    obs, _ = hmm.sample(jax.random.key(5), params, 3, 50)
    ll, _, smo = (np.asarray(x) for x in hmm.posteriors(params, obs))
    assert np.all(np.isfinite(ll)) and np.all(np.isfinite(smo)) and ll.max() < -100
    np.testing.assert_allclose(smo.sum(-1), 1.0, atol=1e-4)
    for n in range(3):
        ref = np_log_forward(pi, a, np_bernoulli_loglik(e, np.asarray(obs[n])))
        np.testing.assert_allclose(ll[n], ref, rtol=1e-4)
    res = hmm.fit_em(jax.random.key(6), obs, None, 4, num_iters=3, tol=None)
    assert np.all(np.isfinite(np.asarray(res.objective)))


# ------------------------------------------------------------------------------------------
# input validation


def test_bad_inputs_raise_clear_errors():
    good = np.zeros((2, 3, 2))
    key = jax.random.key(0)
    with pytest.raises(ValueError, match="binary"):
        hmm.fit_em(key, good + 0.5, None, 2)
    with pytest.raises(ValueError, match="NaN"):
        hmm.fit_em(key, np.where(good == 0, np.nan, 0), None, 2)
    with pytest.raises(ValueError, match="mask must have shape"):
        hmm.fit_em(key, good, np.ones((2, 4), bool), 2)
    with pytest.raises(ValueError, match="prefix"):
        hmm.fit_em(key, good, np.array([[1, 0, 1], [1, 1, 1]], bool), 2)
    with pytest.raises(ValueError, match="num_states"):
        hmm.fit_em(key, good, None, 0)
    with pytest.raises(ValueError, match=r"\(N, T, D\)"):
        hmm.fit_em(key, np.zeros((3, 2)), None, 2)
    with pytest.raises(ValueError, match="pseudocount"):
        hmm.fit_em(key, good, None, 2, transition_pseudocount=-1.0)
    p = hmm.BernoulliHMMParams.create([0.5, 0.5], np.eye(2), [[0.1, 0.2], [0.3, 0.4]])
    with pytest.raises(ValueError, match="binary"):
        hmm.log_likelihood(p, good + 2)
    with pytest.raises(ValueError, match="features"):
        hmm.smooth(p, np.zeros((2, 3, 5)))
    # NaN at masked steps is fine (ignored)
    obs = good.copy()
    obs[0, 2] = np.nan
    mask = np.array([[1, 1, 0], [1, 1, 1]], bool)
    assert np.all(np.isfinite(hmm.log_likelihood(p, obs, mask)))
    # parameter constructor
    with pytest.raises(ValueError, match="sum to 1"):
        hmm.BernoulliHMMParams.create([0.5, 0.6], np.eye(2), [[0.1], [0.2]])
    with pytest.raises(ValueError, match="rows must sum to 1"):
        hmm.BernoulliHMMParams.create([0.5, 0.5], [[0.5, 0.4], [0, 1]], [[0.1], [0.2]])
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        hmm.BernoulliHMMParams.create([0.5, 0.5], np.eye(2), [[1.1], [0.2]])
    with pytest.raises(ValueError, match="NaN"):
        hmm.BernoulliHMMParams.create([0.5, 0.5], np.eye(2), [[np.nan], [0.2]])
    with pytest.raises(ValueError, match="shape"):
        hmm.BernoulliHMMParams.create([0.5, 0.5], np.eye(3) / 1.0, [[0.1], [0.2]])
    with pytest.raises(ValueError, match="num_states"):
        hmm.random_params(key, 0, 3)
