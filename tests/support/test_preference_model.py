"""Eq 4.1 (fit_preferences), Eq 4.4 (predict_behaviours) and label_mask, eagerly and under jit
(``chex.variants``), against float64 loops written from the thesis formulas; one compilation
per shape (``chex.assert_max_traces``)."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from absl.testing import parameterized

from hrcjax.support.decisions import align_predictions, trajectory_errors
from hrcjax.support.preference_model import fit_preferences, label_mask, predict_behaviours


def ref_fit(smoothed, labels, mask, pseudocount=0.0, fallback="marginal"):
    """Eq 4.1 by loops: sum_{n,t labelled} gamma_{ntk} u_{ntb} / sum gamma_{ntk}, a state with
    no mass -> the marginal label frequency (or 0), pseudocount a towards the marginal."""
    g, u, m = np.asarray(smoothed, np.float64), np.asarray(labels, np.float64), np.asarray(mask)
    _, _, K = g.shape
    B = u.shape[-1]
    rows = [(n, t) for n, t in zip(*np.nonzero(m), strict=True)]
    marginal = [sum(u[n, t, b] for n, t in rows) / max(len(rows), 1) for b in range(B)]
    out = np.zeros((K, B))
    for k in range(K):
        den = sum(g[n, t, k] for n, t in rows) + pseudocount
        for b in range(B):
            if den > 1e-8:
                num = sum(g[n, t, k] * u[n, t, b] for n, t in rows) + pseudocount * marginal[b]
                out[k, b] = num / den
            else:
                out[k, b] = marginal[b] if fallback == "marginal" else 0.0
    return out


def _posteriors(seed, N=3, T=5, K=3, B=2):
    """Random posteriors in which state K-1 never has mass, with random labels and mask."""
    rng = np.random.default_rng(seed)
    g = rng.dirichlet(np.ones(K - 1), (N, T))
    g = np.concatenate([g, np.zeros((N, T, 1))], axis=-1)
    u = rng.integers(0, 2, (N, T, B)).astype(np.float32)
    m = rng.random((N, T)) < 0.7
    m[0, 1] = True
    return g.astype(np.float32), u, m


class PreferenceModelVariantsTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters((0.0, "marginal"), (0.0, "zero"), (1.5, "marginal"))
    def test_fit_preferences_is_eq_4_1(self, pseudocount, fallback):
        g, u, m = _posteriors(0)
        fit = self.variant(fit_preferences, static_argnames=("fallback",))
        got = fit(jnp.asarray(g), jnp.asarray(u), jnp.asarray(m), pseudocount=pseudocount,
                  fallback=fallback)
        chex.assert_shape(got, (3, 2))
        np.testing.assert_allclose(got, ref_fit(g, u, m, pseudocount, fallback), rtol=1e-5,
                                   atol=1e-7)
        if pseudocount == 0.0:  # the empty state K-1 gets the fallback, not 0/0
            want = u[m].mean(0) if fallback == "marginal" else np.zeros(2)
            np.testing.assert_allclose(got[2], want, rtol=1e-6)

    @chex.variants(with_jit=True, without_jit=True)
    @parameterized.parameters(0, 1, 3)
    def test_predict_behaviours_is_eq_4_4(self, dt):
        rng = np.random.default_rng(1)
        filtered = rng.dirichlet(np.ones(3), (2, 4)).astype(np.float32)
        A = rng.dirichlet(np.ones(3), 3).astype(np.float32)
        P = rng.random((3, 2)).astype(np.float32)
        pred = self.variant(predict_behaviours)  # dt is traced in the jit variant
        got = pred(jnp.asarray(filtered), jnp.asarray(A), jnp.asarray(P), dt)
        want = np.asarray(filtered, np.float64) @ np.linalg.matrix_power(
            A.astype(np.float64), dt) @ P.astype(np.float64)
        chex.assert_shape(got, (2, 4, 2))
        np.testing.assert_allclose(got, want, rtol=1e-5)

    @chex.variants(with_jit=True, without_jit=True)
    def test_label_mask_drops_row_0_only(self):
        m = np.array([[True, True, False], [True, False, True]])
        want = m.copy()
        want[:, 0] = False
        chex.assert_trees_all_equal(self.variant(label_mask)(jnp.asarray(m)), want)


def test_one_compilation_serves_every_dt_and_pseudocount():
    """predict_behaviours with a traced dt and fit_preferences with a traced pseudocount
    compile once per shape; a new shape traces again."""
    chex.clear_trace_counter()
    pred = jax.jit(chex.assert_max_traces(predict_behaviours, n=1))
    fit = jax.jit(chex.assert_max_traces(fit_preferences, n=1), static_argnames=("fallback",))
    f = jnp.full((2, 4, 3), 1 / 3)
    A, P = jnp.eye(3), jnp.ones((3, 2))
    for dt in (1, 2, 5):
        pred(f, A, P, dt)
    for seed, a in ((0, 0.0), (1, 2.0)):
        g, u, m = _posteriors(seed)
        fit(g, u, m, pseudocount=a, fallback="marginal")
    with pytest.raises(AssertionError, match="traced > 1"):
        pred(f[:1], A, P, 1)
    chex.clear_trace_counter()


def test_ch4_scoring_chain_compiles_once_per_shape():
    """Eq 4.1 -> Eq 4.4 -> alignment -> errors, jitted as the Ch 4 experiment does, with new
    values (posteriors, labels, masks, pseudocount) of the same shapes: one trace."""
    chex.clear_trace_counter()

    def chain(smoothed, labels, mask, filtered, transition, test_labels, test_mask, a):
        pref = fit_preferences(smoothed, labels, label_mask(mask), pseudocount=a)
        pred = predict_behaviours(filtered, transition, pref, 1)
        pred, ok = align_predictions(pred, test_mask, 1)
        return trajectory_errors(pred, test_labels, ok, "threshold")

    run = jax.jit(chex.assert_max_traces(chain, n=1))
    for seed in (0, 1):
        rng = np.random.default_rng(seed)
        g, u, m = _posteriors(seed)
        filt = rng.dirichlet(np.ones(3), (2, 5)).astype(np.float32)
        A = rng.dirichlet(np.ones(3), 3).astype(np.float32)
        tl = rng.integers(0, 2, (2, 4, 2)).astype(np.float32)
        tm = np.ones((2, 5), bool)
        e = run(g, u, m, filt, A, tl, tm, float(seed))
        chex.assert_shape(e, (2,))
    chex.clear_trace_counter()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: fit_preferences(jnp.ones((1, 2, 3)), jnp.ones((1, 2, 2)), jnp.ones((1, 2), bool),
                                 pseudocount=-1.0), "pseudocount"),
        (lambda: fit_preferences(jnp.ones((1, 2, 3)), jnp.ones((1, 2, 2)), jnp.ones((1, 2), bool),
                                 fallback="mean"), "fallback"),
        (lambda: fit_preferences(jnp.ones((1, 2, 3)), jnp.ones((1, 3, 2)), jnp.ones((1, 2), bool)),
         "share"),
        (lambda: predict_behaviours(jnp.ones((2, 3)), jnp.eye(2), jnp.ones((3, 1))),
         "transition"),
        (lambda: label_mask(jnp.ones(3, bool)), "mask"),
    ],
)
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()
