"""Chapter 4 readings (docs/reproduction.md, Chapter 4): the ``thesis`` / ``data-start`` /
``previous`` profiles, the covering labelled set inside the protocol, scoring from leaf 2 (it
can only drop errors of the same fitted models), and the calibrated reference under each
reading."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from hrcjax.experiments import ch4
from hrcjax.experiments.ch4 import stages
from hrcjax.support.labelled import select_labelled
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.datasets import make_dataset

_TINY = dict(num_train=12, label_counts=(2, 4), states=(3,), runs=2, num_test=3, em_iters=2)


def test_profiles_set_the_readings():
    run = ch4.default_config()
    assert run.profile == "thesis"
    figs = run.figures()
    f12, f5 = figs["fig4_12"], figs["fig4_5"]
    assert (f12.init, f12.labelled, f12.first_row, f12.objects, f12.mode) == (
        "hmmlearn", "cover", 1, "cumulative", "tolerant")
    assert (f5.init, f5.labelled, f5.first_row) == ("hmmlearn", "random", 1)
    for cfg in figs.values():  # hmmlearn 0.2.0 / 0.2.1 defaults: n_iter, tol (total), priors 1
        assert (cfg.em_iters, cfg.em_tol, cfg.em_tol_scale, cfg.em_pseudocounts,
                cfg.restarts) == (10, 0.01, "total", (0.0, 0.0, 0.0), 1)
    assert figs == ch4.EXPERIMENTS  # the registry holds the default (thesis) readings
    own = ch4.Ch4RunConfig(profile="data-start").figures()
    for name, cfg in own.items():  # the thesis profile but hrcjax's EM: 50 updates, no stop
        assert (cfg.init, cfg.em_iters, cfg.em_tol, cfg.em_tol_scale) == (
            "data" if cfg.observation == "objects" else "random", 50, None, "step")
        assert dataclasses.replace(cfg, init="hmmlearn", em_iters=10, em_tol=0.01,
                                   em_tol_scale="total") == ch4.EXPERIMENTS[name]
    prev = ch4.Ch4RunConfig(profile="previous").figures()
    for name, cfg in prev.items():
        assert cfg == ch4.apply_profile(ch4.EXPERIMENTS[name], "previous")
        assert (cfg.init, cfg.labelled, cfg.first_row, cfg.objects) == (
            "random", "random", 0, "cumulative")
        assert ch4.apply_profile(cfg, "thesis") == ch4.EXPERIMENTS[name]
    with pytest.raises(ValueError, match="profile"):
        ch4.apply_profile(f12, "mine")
    with pytest.raises(ValueError, match="objects"):
        dataclasses.replace(f12, objects="sometimes").validate()


def test_covering_labelled_set_then_random_rest():
    cfg = dataclasses.replace(ch4.EXPERIMENTS["fig4_12"], num_train=30, label_counts=(3, 5, 8),
                              labelled="cover", cover_upto=5)
    ds = make_dataset(jax.random.key(0), get_task("chair"), "objects", 30, get_preferences("SB"))
    key = jax.random.key(5)
    idx = np.asarray(stages.labelled_indices(key, ds.obs, ds.mask, cfg))
    assert idx.shape == (8,) and len(set(idx.tolist())) == 8
    np.testing.assert_array_equal(idx[:5], select_labelled(key, ds.obs, ds.mask, 5, "cover"))
    perm = np.asarray(jax.random.permutation(key, 30))
    rest = [i for i in perm if i not in idx[:5]][:3]  # the random order, cover removed
    np.testing.assert_array_equal(idx[5:], rest)
    rnd = dataclasses.replace(cfg, labelled="random")
    np.testing.assert_array_equal(stages.labelled_indices(key, ds.obs, ds.mask, rnd), perm[:8])


def test_scoring_from_leaf_two_only_drops_errors():
    """Same keys, same data, same fits: first_row = 1 scores a subset of the steps of
    first_row = 0, and every step's error is >= 0, so no run's count can grow; the random
    baseline drops by its (non-negative) leaf-1 errors."""
    base = dataclasses.replace(ch4.EXPERIMENTS["fig4_12"], init="data", labelled="cover",
                               first_row=0, **_TINY)
    keys = jax.random.split(jax.random.key(3), base.runs)
    a = ch4.sweep_states(base, 3, keys, buckets=())
    b = ch4.sweep_states(dataclasses.replace(base, first_row=1), 3, keys, buckets=())
    np.testing.assert_array_equal(a["log_likelihood"], b["log_likelihood"])
    assert (b["errors"] <= a["errors"] + 1e-6).all()
    assert (b["errors_lenient"] <= a["errors_lenient"] + 1e-6).all()
    assert (b["errors_lenient"] <= b["errors"] + 1e-6).all()  # lenient forgives more
    assert (b["baseline"] <= a["baseline"] + 1e-6).all()
    assert (b["baseline"] < a["baseline"] - 0.5).all()  # the random agent errs at leaf 1


def test_calibrated_reference_under_each_reading():
    """Hand values: the exact predictor's one error per trajectory at leaf 1 (two equally
    likely blocks, no bracket above 0.5) goes when leaf 1 is not scored: 13/6 -> 7/6."""
    f12 = ch4.apply_profile(ch4.EXPERIMENTS["fig4_12"], "previous")
    assert ch4.calibrated_reference(f12)["mean"] == pytest.approx(13 / 6)
    thesis = ch4.apply_profile(f12, "thesis")
    ref = ch4.calibrated_reference(thesis)
    assert ref["mean"] == pytest.approx(7 / 6) and ref["lenient"] == 0.0
