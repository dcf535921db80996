"""BP-HMM (hrcjax.hmm.bphmm) with NPBayesHMM's move set and full covariances, the sampler:
compact passes follow the full chain, the traced joint is the model's, the primitive count on
planted recordings is set by the data and not by the capacity L or the run length. The moves'
acceptance ratios against brute force are in ``test_bphmm_toolbox.py``, the Normal-Inverse-
Wishart pieces against SciPy in ``test_bphmm_niw.py``."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hrcjax.hmm import bphmm
from hrcjax.hmm.bphmm.planted import planted_recordings

THESIS = dict(prior=bphmm.NPBAYESHMM_PRIOR, resample=bphmm.NPBAYESHMM_RESAMPLE,
              moves="toolbox", emission="full")


def _znorm(x: np.ndarray) -> np.ndarray:
    flat = x.reshape(-1, x.shape[-1])
    return ((x - flat.mean(0)) / flat.std(0)).astype(np.float32)


@pytest.fixture(scope="module")
def small():
    p = planted_recordings(3, num_pairs=3, num_steps=60, segment=(8, 12))
    mask = np.arange(60)[None] < np.array([60, 41, 55, 60, 33, 50])[:, None]  # ragged
    return np.where(mask[..., None], _znorm(p.x), 0.0), mask


KW = dict(THESIS, num_primitives=10, num_sweeps=5, num_chains=2, window_lengths=(5, 20))


@pytest.fixture(scope="module")
def small_fit(small):
    x, mask = small
    return bphmm.fit(jax.random.key(2), x, mask, **KW)


def test_traces_joint_and_reproducibility(small, small_fit):
    x, mask = small
    ref = small_fit
    assert ref.last.variances.shape == (2, 10, 3, 3)
    tr = ref.trace
    assert np.all(np.isfinite(np.asarray(tr.log_joint)))
    assert int(np.asarray(tr.no_slot).sum()) == 0
    # the traced joint of the state entering a sweep is log_joint() of the untruncated model
    st = bphmm.select(ref, "map")
    np.testing.assert_allclose(
        bphmm.log_joint(st, x, mask, prior=THESIS["prior"], resample=THESIS["resample"],
                        moves="toolbox"), ref.map_log_joint[ref.best_chain], rtol=1e-4)
    # the same key gives the same chains
    again = bphmm.fit(jax.random.key(2), x, mask, **KW)
    np.testing.assert_array_equal(np.asarray(again.trace.log_joint), np.asarray(tr.log_joint))


@pytest.mark.integration
def test_compact_passes_follow_the_full_chain(small, small_fit):
    x, mask = small
    got = bphmm.fit(jax.random.key(2), x, mask, max_active=6, length_buckets=2, **KW)
    np.testing.assert_array_equal(np.asarray(got.last.features),
                                  np.asarray(small_fit.last.features))
    np.testing.assert_allclose(got.trace.log_joint, small_fit.trace.log_joint, rtol=1e-4)


@pytest.mark.integration
def test_births_without_a_free_slot_are_counted(small):
    # the planted recordings want more than three primitives: with a capacity of three the
    # count stays at three and the refused births are counted
    x, mask = small
    res = bphmm.fit(jax.random.key(5), x, mask, **{**KW, "num_primitives": 3, "num_flip_moves": 3})
    assert int(np.asarray(res.trace.num_active).max()) <= 3
    assert int(np.asarray(res.trace.no_slot).sum()) > 0
    assert int(np.asarray(res.trace.births).sum()) <= KW["num_chains"] + int(
        np.asarray(res.trace.deaths).sum())  # two of three used at the start


def test_toolbox_arguments_are_checked(small):
    x, _ = small
    with pytest.raises(ValueError, match="moves"):
        bphmm.fit(jax.random.key(0), x, moves="split")
    with pytest.raises(ValueError, match="emission"):
        bphmm.fit(jax.random.key(0), x, emission="ar1")
    with pytest.raises(ValueError, match="needs moves='toolbox'"):
        bphmm.fit(jax.random.key(0), x, emission="full")
    with pytest.raises(ValueError, match="window_lengths"):
        bphmm.fit(jax.random.key(0), x, moves="toolbox", window_lengths=(20, 10))
    with pytest.raises(ValueError, match="max_candidates"):
        bphmm.fit(jax.random.key(0), x, moves="toolbox", max_candidates=0)
    with pytest.raises(ValueError, match="moves"):
        bphmm.log_joint(bphmm.select(bphmm.fit(jax.random.key(0), x, num_primitives=4,
                                                num_sweeps=1)), x, moves="split")


@pytest.mark.integration
def test_planted_count_is_set_by_the_data_not_by_l_or_the_run_length():
    # 12 recordings, 8 primitives: correlated, in identical pairs, one used by one recording
    # only and one by two for a short segment each (planted_recordings)
    p = planted_recordings(0)
    x = _znorm(p.x)
    truth = int(p.features.any(0).sum())
    sweeps = 160
    for el in (16, 32):
        res = bphmm.fit(jax.random.key(el), x, num_primitives=el, num_sweeps=sweeps,
                        num_chains=2, **THESIS)
        act = np.asarray(res.trace.num_active).astype(float)  # (C, S)
        second = act[:, sweeps // 2:]
        # within 20% of the truth over the second half, at L and at 2L
        assert abs(second.mean() - truth) <= 0.2 * truth, (el, second.mean(1))
        # flat: the last quarter does not climb above the third
        q3, q4 = act[:, sweeps // 2:3 * sweeps // 4].mean(), act[:, 3 * sweeps // 4:].mean()
        assert abs(q4 - q3) <= 1.0, (el, q3, q4)
        # primitives leave as well as arrive, and the capacity never binds
        assert int(np.asarray(res.trace.deaths).sum()) > 0
        assert int(np.asarray(res.trace.no_slot).sum()) == 0
        assert act.max() < el
