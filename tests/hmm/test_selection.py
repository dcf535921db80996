"""``hmm.select_states``: label-free choice of K by k-fold held-out likelihood and BIC.

Independent references: for K = 1 the (MAP) fit has a closed form (every emission probability is
the smoothed fraction of ones among the training steps), so the held-out table, the all-data
likelihood and the BIC are recomputed in float64 NumPy from the returned fold split; the choice
rule is checked on a hand-made table against ``statistics.stdev``; and on data from a planted
8-state model the choice lands within one grid step of 8.
"""

from __future__ import annotations

import math
import statistics

import chex
import jax
import numpy as np
import pytest
from hmm_oracles import prefix_mask
from host_devices import run_with_host_devices

from hrcjax import hmm
from hrcjax.hmm import selection

# One tiny shape for the closed-form, variant and trace-count tests (shared compilations).
TINY = dict(candidates=(1, 2), num_folds=3, num_iters=3, tol=None, buckets=None,
            emission_pseudocount=(0.5, 1.0))


def _tiny_data(seed):
    rng = np.random.default_rng(seed)
    lengths = rng.integers(0, 7, 9)
    lengths[0] = 6
    mask = prefix_mask(lengths, 6)
    obs = (rng.random((9, 6, 4)) < 0.3).astype(np.float32)
    return obs, mask


def _k1_reference(obs, mask, train_rows, test_rows, a=0.5, b=1.0):
    """float64 log-likelihood of the test rows under the K = 1 MAP fit on the train rows."""
    y = obs.astype(np.float64)
    w = mask[..., None] * train_rows[:, None, None]
    p = ((w * y).sum((0, 1)) + a) / (w.sum((0, 1)) + a + b)
    ll = y * np.log(p) + (1 - y) * np.log1p(-p)
    return float((ll * mask[..., None] * test_rows[:, None, None]).sum())


class SelectionVariantsTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    def test_k1_table_equals_closed_form(self):
        obs, mask = _tiny_data(0)
        select = self.variant(lambda key, o, m: selection.select_states(key, o, m, **TINY))
        res = select(jax.random.key(1), obs, mask)
        folds = np.asarray(res.folds)
        n, f = len(obs), TINY["num_folds"]
        # A partition into folds of sizes 3, 3, 3.
        assert sorted(np.bincount(folds, minlength=f)) == [3, 3, 3]
        steps = mask.sum(-1)
        held = np.array([
            _k1_reference(obs, mask, folds != j, folds == j) / max(steps[folds == j].sum(), 1)
            for j in range(f)
        ])
        np.testing.assert_allclose(np.asarray(res.heldout_ll_folds)[0], held, rtol=1e-5)
        np.testing.assert_allclose(float(res.heldout_ll_per_step[0]), held.mean(), rtol=1e-5)
        everything = np.ones(n, bool)
        train_ll = _k1_reference(obs, mask, everything, everything)
        np.testing.assert_allclose(float(res.train_ll[0]), train_ll, rtol=1e-5)
        d = obs.shape[-1]
        np.testing.assert_array_equal(np.asarray(res.num_params), [d, 1 + 2 + 2 * d])
        total = mask.sum()
        np.testing.assert_allclose(float(res.bic[0]), -2 * train_ll + d * math.log(total),
                                   rtol=1e-5)
        np.testing.assert_array_equal(np.asarray(res.candidates), [1, 2])
        assert int(res.choice) in (1, 2) and int(res.choice_bic) in (1, 2)


def _planted(seed, k=8, d=10):
    rng = np.random.default_rng(seed)
    a = 0.5 * rng.dirichlet(np.full(k, 0.3), size=k) + 0.5 * np.eye(k)
    e = (rng.random((k, d)) < 0.5) * 0.8 + 0.1
    return hmm.BernoulliHMMParams.create(np.ones(k) / k, a, e)


def _sample(rng, params, n, t):
    """NumPy draw of n sequences of t steps: (n, t, D) float32."""
    pi, a, e = (np.asarray(x, np.float64) for x in params)
    h = np.zeros((n, t), int)
    h[:, 0] = rng.choice(len(pi), n, p=pi / pi.sum())
    cum = np.cumsum(a, 1)
    for s in range(1, t):
        h[:, s] = np.minimum((rng.random(n)[:, None] > cum[h[:, s - 1]]).sum(1), len(pi) - 1)
    return (rng.random((n, t, e.shape[1])) < e[h]).astype(np.float32)


def test_recovers_planted_number_of_states_within_one_grid_step(monkeypatch):
    """Issue 14: 60 recordings of 30 steps from an 8-state model; grid 2 .. 32 in one padded
    size. A second call with other data and key reuses the compilation (one trace); a new shape
    retraces (so the counter can fail)."""
    chex.clear_trace_counter()
    monkeypatch.setattr(
        selection, "fits_jit",
        jax.jit(chex.assert_max_traces(selection.fits_impl, n=1),
                static_argnames=("padded_states", "num_iters", "num_restarts")),
    )
    grid = (2, 4, 8, 16, 32)
    kw = dict(num_folds=3, num_iters=40, buckets=None)
    step = {k: i for i, k in enumerate(grid)}
    for seed in (0, 1):
        obs = _sample(np.random.default_rng(seed), _planted(seed), 60, 30)
        res = hmm.select_states(jax.random.key(10 + seed), obs, None, grid, **kw)
        assert isinstance(res.choice, int) and isinstance(res.choice_bic, int)
        assert abs(step[res.choice] - step[8]) <= 1, res
        assert abs(step[res.choice_bic] - step[8]) <= 1, res
        by_max = int(res.candidates[int(selection.choose_states(res.heldout_ll_folds, "max")[0])])
        assert abs(step[by_max] - step[8]) <= 1, res
        # More states fit the training data at least about as well (nested models).
        assert np.all(np.diff(res.train_ll) > -1.0)
        assert res.heldout_ll_folds.shape == (5, 3)
    with pytest.raises(AssertionError, match="traced > 1"):
        hmm.select_states(jax.random.key(3), obs[:59], None, grid, **kw)


def test_choice_rule_on_a_hand_made_table():
    folds = np.array([[-5.00, -5.20, -4.80],
                      [-4.50, -4.60, -4.40],
                      [-4.49, -4.61, -4.38]])
    idx_max, se = selection.choose_states(folds, "max")
    assert int(idx_max) == 2
    diffs = folds[1] - folds[2]
    se1 = statistics.stdev(diffs.tolist()) / math.sqrt(3)  # 0.00882
    np.testing.assert_allclose(float(se[1]), se1, rtol=1e-5)
    assert float(se[2]) == 0.0
    # Candidate 1's mean (-4.5) is within one s.e. of the best (-4.4933 - 0.0088 = -4.5022).
    idx_1se, _ = selection.choose_states(folds, "one_se")
    assert int(idx_1se) == 1
    # With a wider gap it is not: the best is kept.
    folds2 = folds.copy()
    folds2[1] -= 0.05
    assert int(selection.choose_states(folds2, "one_se")[0]) == 2
    # Exact ties go to the smaller candidate.
    tie = np.array([[-1.0, -2.0], [-1.0, -2.0]])
    assert int(selection.choose_states(tie, "max")[0]) == 0


def test_input_checks_name_the_argument():
    obs, mask = _tiny_data(6)
    key = jax.random.key(0)
    with pytest.raises(ValueError, match="candidates must be distinct"):
        selection.select_states(key, obs, mask, (2, 2))
    with pytest.raises(ValueError, match="candidates"):
        selection.select_states(key, obs, mask, (0, 2))
    with pytest.raises(ValueError, match="num_folds"):
        selection.select_states(key, obs, mask, (1, 2), num_folds=10)
    with pytest.raises(ValueError, match="num_folds"):
        selection.select_states(key, obs, mask, (1, 2), num_folds=1)
    with pytest.raises(ValueError, match="rule"):
        selection.select_states(key, obs, mask, (1, 2), rule="best")
    with pytest.raises(ValueError, match="unsupported fit_em options"):
        selection.select_states(key, obs, mask, (1, 2), init_params=None)
    with pytest.raises(ValueError, match="transition_pseudocount must be scalar"):
        selection.select_states(key, obs, mask, (1, 2), transition_pseudocount=np.ones(2))
    with pytest.raises(ValueError, match="obs must be binary"):
        selection.select_states(key, obs + 0.5, None, (1, 2))
    with pytest.raises(ValueError, match="heldout_ll_folds"):
        selection.choose_states(np.zeros((3, 1)))


SHARD_SCRIPT = """
import jax, numpy as np
from hrcjax import hmm
assert len(jax.devices()) == 2, jax.devices()
rng = np.random.default_rng(0)
obs = (rng.random((9, 6, 4)) < 0.3).astype(np.float32)
kw = dict(num_folds=3, num_iters=3, tol=None, buckets=None)
one = hmm.select_states(jax.random.key(1), obs, None, (1, 2), **kw)
two = hmm.select_states(jax.random.key(1), obs, None, (1, 2), devices=jax.devices(), **kw)
np.testing.assert_allclose(two.heldout_ll_folds, one.heldout_ll_folds, rtol=1e-6)
np.testing.assert_allclose(two.bic, one.bic, rtol=1e-6)
assert (two.choice, two.choice_bic) == (one.choice, one.choice_bic)
print("OK")
"""


@pytest.mark.slow
def test_sharded_fits_equal_single_device():
    """The fit batch (2 candidates x 4 fits = 8, padded to the devices) sharded over 2 forced
    host devices gives the single-device table."""
    res = run_with_host_devices(SHARD_SCRIPT, 2, timeout=300)
    assert res.returncode == 0 and "OK" in res.stdout, res.stderr[-3000:]
