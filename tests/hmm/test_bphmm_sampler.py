"""BP-HMM (hrcjax.hmm.bphmm), the sampler: compact passes follow the full chain, planted
primitives are recovered, traces are reproducible, held-out recordings decode, bad arguments
are refused."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from bphmm_helpers import match, planted, random_state

from hrcjax.hmm import bphmm


def test_fit_with_max_active_follows_the_full_chain():
    # same key, same chain: compact passes change only float rounding (features identical,
    # joint within float32 noise), with and without overflowing passes
    x, _, _, _ = planted(0, n=5, t=80)
    mask = np.arange(80)[None] < np.array([80, 47, 66, 30, 71])[:, None]  # ragged
    x = np.where(mask[..., None], x, 0.0)
    kw = dict(num_primitives=8, num_sweeps=8, num_chains=2, num_flip_moves=3)
    ref = bphmm.fit(jax.random.key(4), x, mask, **kw)
    assert np.all(np.asarray(ref.trace.overflows) == 0)
    # counts entering the sweeps; within a sweep flips and births add at most 3 + 1
    most = int(np.asarray(ref.trace.feature_counts).max())
    hi, lo = most + 4, most - 1
    for cap, buckets in ((hi, 3), (lo, 2)):
        got = bphmm.fit(jax.random.key(4), x, mask, max_active=cap, length_buckets=buckets,
                        **kw)
        np.testing.assert_array_equal(np.asarray(got.last.features),
                                      np.asarray(ref.last.features))
        np.testing.assert_allclose(got.trace.log_joint, ref.trace.log_joint, rtol=1e-5)
        over = int(np.asarray(got.trace.overflows).sum())
        assert (over > 0) == (cap == lo), (cap, over)
    with pytest.raises(ValueError, match="max_active"):
        bphmm.fit(jax.random.key(0), x, max_active=0, **kw)
    with pytest.raises(ValueError, match="length_buckets"):
        bphmm.fit(jax.random.key(0), x, max_active=3, length_buckets=0, **kw)


# --------------------------------------------------------------------------------------------
# the sampler on planted data

FIT_KW = dict(num_primitives=12, num_sweeps=80, num_chains=3)


@pytest.fixture(scope="module")
def planted_fits():
    out = []
    for seed in (0, 1):
        x, z, feats, mu = planted(seed)
        out.append((x, z, feats, mu, bphmm.fit(jax.random.key(seed), x, **FIT_KW)))
    return out


def _assert_recovered(res, x, z, feats) -> list[np.ndarray]:
    """Every chain's last sample: Hamming < 10% of the matched Viterbi paths and >= 90% of the
    feature matrix right; returns the chains' estimated feature matrices."""
    k, el = feats.shape[1], FIT_KW["num_primitives"]
    out = []
    for c in range(FIT_KW["num_chains"]):
        st = bphmm.select(res, "last", c)
        ham, slot = match(z, np.asarray(bphmm.training_states(st, x)), k, el)
        assert ham < 0.10, (c, ham)
        f_est = np.asarray(st.features)
        assert (f_est[:, slot] == feats).mean() >= 0.9, (c, f_est, feats)
        out.append(f_est)
    return out


def test_planted_primitives_recovered_from_several_seeds(planted_fits):
    for x, z, feats, _, res in planted_fits:
        for f_est in _assert_recovered(res, x, z, feats):
            # nothing much beyond the planted primitives stays in use
            assert f_est.any(0).sum() <= feats.shape[1] + 1


@pytest.mark.slow
def test_planted_primitives_recovered_under_the_npbayeshmm_prior():
    # the Chapter 3 default (thesis profile): NPBayesHMM's broad prior, beta, gamma and kappa
    # resampled; the planted truth is recovered as under the tighter default prior
    kw = dict(FIT_KW, prior=bphmm.NPBAYESHMM_PRIOR, resample=bphmm.NPBAYESHMM_RESAMPLE)
    for seed in (0, 1):
        x, z, feats, _ = planted(seed)
        _assert_recovered(bphmm.fit(jax.random.key(seed), x, **kw), x, z, feats)



def test_traces_and_reproducibility(planted_fits):
    x, _, _, _, res = planted_fits[0]
    s, c, n = FIT_KW["num_sweeps"], FIT_KW["num_chains"], x.shape[0]
    tr = res.trace
    assert tr.log_joint.shape == (c, s) and tr.feature_counts.shape == (c, s, n)
    assert np.all(np.isfinite(np.asarray(tr.log_joint)))
    np.testing.assert_array_equal(np.asarray(tr.feature_counts)[:, 0], 2)  # init_features
    assert np.all(np.asarray(tr.feature_counts) >= 1)
    assert np.all(np.asarray(tr.num_active) <= FIT_KW["num_primitives"])
    # the chain climbs from its start; the MAP is the best traced state
    lj = np.asarray(tr.log_joint)
    assert np.all(lj[:, -10:].mean(1) > lj[:, 0])
    np.testing.assert_allclose(res.map_log_joint, lj.max(1), rtol=1e-6)
    assert int(res.best_chain) == int(np.argmax(lj.max(1)))
    again = bphmm.fit(jax.random.key(0), x, **FIT_KW)
    np.testing.assert_array_equal(np.asarray(again.trace.log_joint), lj)
    np.testing.assert_array_equal(np.asarray(again.last.features), np.asarray(res.last.features))
    # the traced joint of the state entering a sweep equals log_joint() of that state
    st_map = bphmm.select(res, "map")
    np.testing.assert_allclose(bphmm.log_joint(st_map, x), res.map_log_joint[res.best_chain],
                               rtol=1e-4)


def test_decode_held_out_recordings(planted_fits):
    x, z, feats, mu, res = planted_fits[0]
    st = bphmm.select(res, "last")
    k, el = feats.shape[1], FIT_KW["num_primitives"]
    _, slot = match(z, np.asarray(bphmm.training_states(st, x)), k, el)
    # held-out recordings from the same primitives (another seed's walks on the same means)
    x2, z2, feats2, _ = planted(11, n=3)
    for method in ("all", "features"):
        path, f_hat = bphmm.decode(st, x2, method=method, return_features=True)
        path = np.asarray(path)
        ham = 1.0 - (path == slot[z2]).mean()
        assert ham < 0.10, (method, ham)
    np.testing.assert_array_equal(np.asarray(f_hat)[:, slot], feats2)


def test_fit_validates_arguments():
    x = np.zeros((2, 5, 1), np.float32)
    with pytest.raises(ValueError, match="num_primitives"):
        bphmm.fit(jax.random.key(0), x, num_primitives=0)
    with pytest.raises(ValueError, match="init_features"):
        bphmm.fit(jax.random.key(0), x, num_primitives=3, init_features=4)
    with pytest.raises(ValueError, match="num_flip_moves"):
        bphmm.fit(jax.random.key(0), x, num_primitives=3, num_flip_moves=4)
    with pytest.raises(ValueError, match="resample"):
        bphmm.fit(jax.random.key(0), x, resample=("alpha",))
    with pytest.raises(ValueError, match="prior.kappa0"):
        bphmm.fit(jax.random.key(0), x, prior=bphmm.BPHMMPrior(kappa0=-1.0))
    with pytest.raises(ValueError, match="obs"):
        bphmm.fit(jax.random.key(0), np.full((2, 5, 1), np.nan))
    with pytest.raises(ValueError, match="mask"):
        bphmm.fit(jax.random.key(0), x, mask=np.ones((2, 4), bool))
    with pytest.raises(ValueError, match="method"):
        st = random_state(np.random.default_rng(0), 2, 3, 1, np.ones((2, 3), bool))
        bphmm.decode(st, x, method="viterbi")


