"""Chapter 3 config: the BP-HMM hyperparameter profiles (hrcjax.experiments.ch3).

The thesis profile must hand the sampler NPBayesHMM's defaults (the implementation the thesis
used), the previous profile the earlier prior; the variance-prior fields override either.
"""

from __future__ import annotations

import dataclasses

import pytest

from hrcjax.experiments import ch3, runner
from hrcjax.hmm import bphmm


def test_thesis_profile_is_npbayeshmm_defaults():
    cfg = ch3.default_config(quick=True)
    assert cfg.profile == "thesis" and ch3.default_config().profile == "thesis"
    opts = ch3.bp_options(cfg)
    # NPBayesHMM: NIW(mu0 = 0, precMu = 1, nu = D + 2, S = I) -> per channel InvGamma(1.5, 0.5)
    pr = opts["prior"]
    assert (pr.mu0, pr.kappa0, pr.a0, pr.b0) == (0.0, 1.0, 1.5, 0.5)
    assert (pr.gamma, pr.beta, pr.alpha, pr.kappa) == (5.0, 1.0, 1.0, 25.0)
    assert (pr.gamma_shape, pr.gamma_rate, pr.beta_shape, pr.kappa_rate) == (0.01,) * 4
    assert sorted(opts["resample"]) == ["beta", "gamma", "kappa"]
    # and its move set, emission model and run length (defaultMCMCParams_BPHMM.m: Niter = 50,
    # RJ windows of 15-100 steps)
    assert (opts["moves"], opts["emission"], opts["num_sweeps"]) == ("toolbox", "full", 50)
    assert opts["window_lengths"] == (15, 100)
    # the truncated reading keeps the same prior on the truncated, diagonal model
    tr = ch3.bp_options(dataclasses.replace(cfg, profile="truncated"))
    assert tr["prior"] == pr and (tr["moves"], tr["emission"]) == ("truncated", "diag")
    # bp_truncation / bp_sweeps override the profile's
    own = ch3.bp_options(dataclasses.replace(cfg, bp_truncation=30, bp_sweeps=7))
    assert (own["num_primitives"], own["num_sweeps"]) == (30, 7)
    assert ch3.bp_options(dataclasses.replace(cfg, bp_emission="diag"))["emission"] == "diag"
    bad = dataclasses.replace(cfg, profile="truncated", bp_emission="full")
    with pytest.raises(runner.InvalidField, match="needs the toolbox moves"):
        bad.validate()


def test_previous_profile_and_overrides():
    cfg = dataclasses.replace(ch3.default_config(quick=True), profile="previous")
    opts = ch3.bp_options(cfg)
    assert opts["prior"] == bphmm.BPHMMPrior() and opts["resample"] == ("gamma",)
    assert (opts["prior"].a0, opts["prior"].b0) == (2.0, 0.05)
    over = ch3.bp_options(dataclasses.replace(cfg, bp_var_shape=20.0, bp_var_scale=2.0))
    assert (over["prior"].a0, over["prior"].b0, over["prior"].kappa0) == (20.0, 2.0, 0.1)
    # an override keeps the rest of the thesis profile
    th = ch3.bp_options(dataclasses.replace(cfg, profile="thesis", bp_var_scale=0.7))["prior"]
    assert (th.a0, th.b0, th.gamma) == (1.5, 0.7, 5.0)


@pytest.mark.parametrize("field, value, problem", [
    ("profile", "npb", "must be one of thesis, truncated, previous"),
    ("bp_sweeps", 0, "must be None or >= 1"),
    ("bp_emission", "ar1", "must be None, 'diag' or 'full'"),
    ("bp_var_shape", 0.0, "must be None or > 0"),
    ("bp_var_scale", -1.0, "must be None or > 0"),
    ("bp_max_active", 0, "must be None or >= 1"),
    ("bp_length_buckets", 0, "must be >= 1"),
])
def test_invalid_fields_are_refused(field, value, problem):
    cfg = dataclasses.replace(ch3.default_config(quick=True), **{field: value})
    with pytest.raises(runner.InvalidField, match=problem) as err:
        cfg.validate()
    assert err.value.field == field


def test_cli_profile_reaches_the_config():
    assert runner.resolve("ch3", True, cli={"profile": "previous"}).profile == "previous"
    assert runner.resolve("ch3", True).profile == "thesis"


def test_bphmm_passes_and_resume_settings_reach_the_sampler(monkeypatch, tmp_path, capsys):
    # the compact-pass settings go to bphmm.fit through learn_primitives, with a unit store
    seen = {}

    def fake_learn(*args, **kw):
        seen.update(kw)
        raise RuntimeError("stop here")

    monkeypatch.setattr(ch3.gr, "learn_primitives", fake_learn)
    cfg = dataclasses.replace(ch3.default_config(quick=True), primitives="bphmm",
                              bp_max_active=7, bp_length_buckets=3)
    with pytest.raises(RuntimeError, match="stop here"):
        ch3.run_config(tmp_path, cfg)
    opts = seen["bphmm_options"]
    assert (opts["max_active"], opts["length_buckets"]) == (7, 3)
    assert seen["store"] is not None and (tmp_path / ".units" / "manifest.json").exists()
    # the Gaussian run keeps no units and says that a profile does not change it
    seen.clear()
    cfg = dataclasses.replace(ch3.default_config(quick=True), profile="previous")
    with pytest.raises(RuntimeError, match="stop here"):
        ch3.run_config(tmp_path / "g", cfg)
    assert seen["store"] is None
    assert "sets the BP-HMM's hyperparameters only" in capsys.readouterr().err
