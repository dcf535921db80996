"""BP-HMM (hrcjax.hmm.bphmm) as Chapter 3's primitive learner: learned primitives from
simulated motion capture, and resumption from the kept group fits."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hrcjax.hmm import bphmm
from hrcjax.io.units import UnitStore
from hrcjax.primitives import granularity as gr
from hrcjax.primitives import mocap


def test_learn_primitives_with_the_bphmm():
    data = mocap.simulate(3, num_participants=3, total_trials=None, min_trials=2, max_trials=2,
                          time_scale=0.15)
    train, test = mocap.holdout_split(data.participant, 0)
    opts = dict(num_primitives=10, num_sweeps=15, num_flip_moves=4)
    model = gr.learn_primitives(jax.random.key(0), data, train, stride=4, method="bphmm",
                                bphmm_options=opts)
    g, n, t = model.states.shape
    assert (g, n, t) == (3, data.num_trials, data.labels.shape[1]) and model.method == "bphmm"
    assert np.all(model.states[:, ~data.mask] == -1)
    valid = model.states[:, data.mask]
    assert np.all((valid >= 0) & (valid < 10))
    assert model.objective.shape == (3, 15) and model.num_active_trace.shape == (3, 15)
    # the truncated move set never runs out of slots
    assert sorted(model.move_counts) == ["births", "deaths", "no_slot"]
    np.testing.assert_array_equal(model.move_counts["no_slot"], np.zeros(3))
    # every decoded primitive is one the sample uses, and they number num_primitives
    for i in range(g):
        seen = np.unique(model.states[i, train][data.mask[train]])
        assert seen.size <= model.num_primitives[i] <= 10
    with pytest.raises(ValueError, match="bphmm_options"):
        gr.learn_primitives(jax.random.key(0), data, train, method="bphmm",
                            bphmm_options={"num_state": 3})


def test_learn_primitives_resumes_from_kept_group_fits(tmp_path, monkeypatch):
    data = mocap.simulate(4, num_participants=2, total_trials=None, min_trials=2, max_trials=2,
                          time_scale=0.1)
    train, _ = mocap.holdout_split(data.participant, 0)
    kw = dict(stride=4, method="bphmm",
              bphmm_options=dict(num_primitives=6, num_sweeps=4, num_flip_moves=2))
    store = UnitStore(tmp_path, "digest-1")
    first = gr.learn_primitives(jax.random.key(1), data, train, store=store, **kw)
    files = sorted(p.name for p in (tmp_path / ".units").glob("unit-*.npz"))
    assert len(files) == 3, files
    (tmp_path / ".units" / files[1]).unlink()  # as if stopped after two groups
    calls = []
    real_fit = bphmm.fit
    monkeypatch.setattr(bphmm, "fit", lambda *a, **k: calls.append(1) or real_fit(*a, **k))
    resumed = gr.learn_primitives(jax.random.key(1), data, train, store=store, **kw)
    assert len(calls) == 1  # only the missing group ran again
    np.testing.assert_array_equal(resumed.states, first.states)
    np.testing.assert_array_equal(resumed.objective, first.objective)
    np.testing.assert_array_equal(resumed.params.means, first.params.means)
    np.testing.assert_array_equal(resumed.num_primitives, first.num_primitives)
    for k, v in first.move_counts.items():
        np.testing.assert_array_equal(resumed.move_counts[k], v)
