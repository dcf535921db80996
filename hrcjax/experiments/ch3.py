"""Chapter 3 reproduction: primitives, Table 3.2, the granularity search, participants, Fig 3.4.

``hrcjax reproduce ch3 [--quick] [--out DIR] [--seed S]`` runs :func:`run_config` with the
:class:`Ch3Config` that :mod:`hrcjax.experiments.runner` resolves (every field is an option of
:func:`run`; ``--runs`` / ``--seeds`` do not apply: one simulated data set, one evaluation). It

1. simulates the motion-capture data set (:mod:`hrcjax.primitives.mocap`; thesis size: 28
   participants,
   158 trials of about 1-4 minutes at 80 Hz) and holds out one random trial per participant;
2. learns RH, LH and Obj primitives on the training trials -- ``primitives="gaussian"``:
   diagonal-Gaussian HMMs with K states by EM; ``primitives="bphmm"``: the thesis's
   beta-process HMM by Gibbs sampling (:mod:`hrcjax.hmm.bphmm`, Sec 3.4.2), which learns
   the number of primitives (thesis: 55 RH, 51 LH, 86 Obj) -- and decodes every trial with
   the trained parameters (:func:`hrcjax.primitives.granularity.learn_primitives`);
3. cuts 400-step windows, z-normalises them, concatenates RH + LH + Obj, computes one DTW
   distance matrix (held-out windows x training windows) and runs k-NN at the five
   granularity experiments of Table 3.1 (:func:`hrcjax.primitives.granularity.classify_levels`);
4. runs the automated granularity search (:func:`hrcjax.primitives.granularity.search_granularity`,
   with
   paired cluster-bootstrap p-values over held-out trials);
5. classifies the participant of each held-out trial from whole sequences (Sec 3.5.3);
6. plots the learned primitives over one held-out trial (like Fig 3.4).

Files written to ``out_dir``: ``table3_2.json/.csv`` (one row per level, label and metric,
with the thesis value beside it), ``granularity_search.json``, ``participants.json/.csv``,
``fig3_4.png`` and ``summary.json``.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import jax
import numpy as np

from hrcjax import __version__
from hrcjax.experiments import runner
from hrcjax.experiments.configuration import check
from hrcjax.experiments.results import (
    config_digest,
    log,
    new_figure,
    save_figure,
    write_json,
    write_results,
)
from hrcjax.hmm import bphmm
from hrcjax.io.units import UnitStore
from hrcjax.primitives import granularity as gr
from hrcjax.primitives import mocap

__all__ = ["Ch3Config", "THESIS_TABLE_3_2", "default_config", "quick_config", "pipeline", "run",
           "run_config"]

#: Thesis Table 3.2: level -> metric -> per-label values (label 1, label 2, label 0; None: —).
THESIS_TABLE_3_2: dict[str, dict[str, list[float | None]]] = {
    "low_2": {"precision": [0.33, None, 0.93], "recall": [0.29, None, 0.94],
              "f1": [0.31, None, 0.93]},
    "low_3": {"precision": [0.50, 0.40, 0.95], "recall": [0.40, 0.43, 1.0],
              "f1": [0.40, 0.46, 0.98]},
    "intermediate_2": {"precision": [0.81, None, 0.94], "recall": [0.84, None, 0.93],
                       "f1": [0.82, None, 0.93]},
    "high_2": {"precision": [0.81, None, 0.93], "recall": [0.81, None, 0.81],
               "f1": [0.81, None, 0.93]},
    "high_3": {"precision": [0.78, 0.82, 0.98], "recall": [0.88, 0.75, 0.95],
               "f1": [0.78, 0.82, 0.97]},
}
THESIS_PARTICIPANTS = (21, 28)
#: Thesis Sec 3.5.1: BP-HMM primitives per signal group.
THESIS_NUM_PRIMITIVES = {"RH": 55, "LH": 51, "Obj": 86}
#: The BP-HMM's readings, by profile: :func:`hrcjax.hmm.bphmm.fit` settings (config values).
#: "thesis": the implementation the thesis used (Sec 3.4.2, NPBayesHMM) with its defaults --
#: its prior and resampled hyperparameters, its moves on the untruncated beta process, full
#: covariances under its Normal-Inverse-Wishart prior and its ``Niter = 50`` sweeps; L = 150
#: is only the capacity and ``max_active`` a speed setting (a trial has about 15 primitives);
#: ``max_candidates``: at most 64 of the features other trials use are proposed per trial and
#: sweep (every one of them in a group with up to 64). "truncated": the same prior with the
#: truncated beta process, diagonal emissions and 150 sweeps. "previous": hrcjax's own
#: tighter prior (InvGamma(2, 0.05) variances, gamma alone resampled) on the truncated model.
BP_PROFILES: dict[str, dict[str, Any]] = {
    "thesis": {"prior": bphmm.NPBAYESHMM_PRIOR, "resample": bphmm.NPBAYESHMM_RESAMPLE,
               "moves": "toolbox", "emission": "full", "num_sweeps": 50,
               "num_primitives": 150, "window_lengths": (15, 100), "max_active": 24,
               "max_candidates": 64},
    "truncated": {"prior": bphmm.NPBAYESHMM_PRIOR, "resample": bphmm.NPBAYESHMM_RESAMPLE,
                  "moves": "truncated", "emission": "diag", "num_sweeps": 150,
                  "num_primitives": 100, "max_active": 48},
    "previous": {"prior": bphmm.BPHMMPrior(), "resample": ("gamma",), "moves": "truncated",
                 "emission": "diag", "num_sweeps": 150, "num_primitives": 100,
                 "max_active": 48},
}


@dataclasses.dataclass(frozen=True)
class Ch3Config:
    """Sizes and hyperparameters of the Chapter 3 run (defaults: thesis size).

    Attributes:
        num_participants, total_trials, time_scale: simulator
        (:class:`hrcjax.primitives.mocap.MocapSimConfig`).
        primitives: primitive learner, ``"gaussian"`` (finite HMM, EM) or ``"bphmm"``
            (beta-process HMM, Gibbs sampler).
        num_states: Gaussian-HMM primitives per group. em_iters, em_restarts: EM budget.
        bp_truncation: BP-HMM candidate primitives L per group (the toolbox moves: the
            capacity; None: the profile's). bp_sweeps: Gibbs sweeps (None: the profile's).
        bp_flip_moves: feature-flip proposals per trial and sweep. bp_max_active: the
            sampler's compact forward passes, over at most this many primitives per trial
            (``max_active`` of :func:`hrcjax.hmm.bphmm.fit`; a speed setting: a pass with a
            trial above it runs at the next size of the sampler's ladder; None: the profile's;
            ``>= bp_truncation``: every pass over all L).
            bp_length_buckets: those passes over this many groups of trials of similar length,
            each scanning only its longest trial's steps (``length_buckets`` of
            :func:`hrcjax.hmm.bphmm.fit`; the same values, less padding).
            profile: the BP-HMM's reading (``BP_PROFILES``): ``"thesis"`` -- the
            implementation the thesis used with its defaults (Sec 3.4.2 "We used the
            implementation made available online by [94]"), ``"truncated"`` -- its prior on
            the truncated model, or ``"previous"`` (:class:`hrcjax.hmm.bphmm.BPHMMPrior`'s
            defaults, gamma alone resampled).
            bp_emission: ``"diag"`` or ``"full"`` (``emission`` of :func:`hrcjax.hmm.bphmm.fit`;
            None: the profile's; ``"full"`` needs the toolbox moves of the thesis profile).
            bp_var_shape, bp_var_scale: override the profile's Inverse-Gamma prior ``(a0,
            b0)`` of the primitives' variances (z-normalised units; None: the profile's).
        stride: HMM fitting / decoding stride (steps).
        var_floor: variance floor (z-normalised units).
        window: window length (thesis 400). znorm: ``"global"`` or ``"window"``.
        radius: Sakoe-Chiba radius of the window DTW (None: full DTW).
        part_downsample, part_radius: participant-classification series stride and DTW radius.
        part_k: k of the participant k-NN.
        min_score, min_drop, alpha, num_boot: granularity-search settings.
        fresh: discard BP-HMM group fits that ``out_dir/.units`` holds from a run with other
            settings (``--fresh``; otherwise such a cache is refused). With
            ``primitives="bphmm"`` each finished group's sampler run is kept there, so that an
            interrupted run resumes at the next group with the same results.
        quick: the ``--quick`` sizes (:func:`quick_config`; set by the runner, not an option).
    """

    num_participants: int = 28
    total_trials: int | None = 158
    time_scale: float = 1.25
    primitives: str = "gaussian"
    num_states: int = 20
    bp_truncation: int | None = None
    bp_sweeps: int | None = None
    bp_flip_moves: int = 8
    bp_max_active: int | None = None
    bp_emission: str | None = None
    bp_length_buckets: int = 4
    profile: str = "thesis"
    bp_var_shape: float | None = None
    bp_var_scale: float | None = None
    em_iters: int = 40
    em_restarts: int = 1
    stride: int = 4
    var_floor: float = 1e-2
    window: int = 400
    znorm: str = "global"
    radius: int | None = 40
    part_downsample: int = 20
    part_radius: int | None = None
    part_k: int = 3
    min_score: float = 0.5
    min_drop: float = 0.1
    alpha: float = 0.05
    num_boot: int = 2000
    fresh: bool = False
    quick: bool = False

    def validate(self) -> None:
        """Refuses impossible values (:class:`~hrcjax.experiments.configuration.InvalidField`)."""
        check(self.num_participants >= 2, "num_participants", "must be >= 2 (one trial of "
              "each is held out, the others train)")
        sim = mocap.MocapSimConfig()
        lo, hi = sim.min_trials * self.num_participants, sim.max_trials * self.num_participants
        check(self.total_trials is None or lo <= self.total_trials <= hi, "total_trials",
              f"must be None or lie in {lo}..{hi} ({sim.min_trials}-{sim.max_trials} trials "
              f"per participant)")
        check(self.time_scale > 0, "time_scale", "must be > 0")
        check(self.primitives in ("gaussian", "bphmm"), "primitives",
              "must be 'gaussian' or 'bphmm'")
        for name in ("bp_truncation", "bp_sweeps"):
            check(getattr(self, name) is None or getattr(self, name) >= 1, name,
                  "must be None or >= 1")
        check(self.profile in BP_PROFILES, "profile",
              f"must be one of {', '.join(BP_PROFILES)}")
        trunc = self.bp_truncation or BP_PROFILES[self.profile]["num_primitives"]
        check(0 <= self.bp_flip_moves <= trunc, "bp_flip_moves",
              "must lie in 0..bp_truncation")
        check(self.bp_max_active is None or self.bp_max_active >= 1, "bp_max_active",
              "must be None or >= 1")
        check(self.bp_length_buckets >= 1, "bp_length_buckets", "must be >= 1")
        check(self.bp_emission in (None, "diag", "full"), "bp_emission",
              "must be None, 'diag' or 'full'")
        check(not (self.bp_emission == "full"
                   and BP_PROFILES[self.profile]["moves"] != "toolbox"), "bp_emission",
              "'full' needs the toolbox moves (profile thesis)")
        for name in ("bp_var_shape", "bp_var_scale"):
            check(getattr(self, name) is None or getattr(self, name) > 0, name,
                  "must be None or > 0")
        for name in ("num_states", "em_iters", "em_restarts", "stride", "window",
                     "part_downsample", "part_k", "num_boot"):
            check(getattr(self, name) >= 1, name, "must be >= 1")
        check(self.var_floor > 0, "var_floor", "must be > 0")
        check(self.znorm in ("global", "window"), "znorm", "must be 'global' or 'window'")
        for name in ("radius", "part_radius"):
            check(getattr(self, name) is None or getattr(self, name) >= 0, name,
                  "must be None or >= 0")
        check(0 < self.alpha < 1, "alpha", "must lie in (0, 1)")


def bp_options(cfg: Ch3Config) -> dict[str, Any]:
    """The :func:`hrcjax.hmm.bphmm.fit` settings of ``cfg``: its profile's
    (:data:`BP_PROFILES`) with the config's overrides (``bp_truncation``, ``bp_sweeps``,
    ``bp_max_active``, ``bp_emission``, ``bp_var_shape``, ``bp_var_scale``)."""
    opts = dict(BP_PROFILES[cfg.profile])
    over = {k: v for k, v in (("a0", cfg.bp_var_shape), ("b0", cfg.bp_var_scale))
            if v is not None}
    opts["prior"] = opts["prior"]._replace(**over)
    for key, value in (("num_primitives", cfg.bp_truncation), ("num_sweeps", cfg.bp_sweeps),
                       ("max_active", cfg.bp_max_active), ("emission", cfg.bp_emission)):
        if value is not None:
            opts[key] = value
    return opts


def quick_config() -> Ch3Config:
    """CI size: 8 participants x 5 trials of about 25 s."""
    return Ch3Config(num_participants=8, total_trials=40, time_scale=0.25, em_iters=15,
                     num_boot=500, quick=True)


def default_config(quick: bool = False) -> Ch3Config:
    """The thesis size, or :func:`quick_config`."""
    return quick_config() if quick else Ch3Config()


def pipeline(cfg: Ch3Config, seed: int = 0, store: UnitStore | None = None) -> dict[str, Any]:
    """Runs steps 1-5 of the module docstring; returns every intermediate result (in memory).
    ``store``: keeps the BP-HMM group fits
    (:func:`hrcjax.primitives.granularity.learn_primitives`)."""
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    k_sim, k_split, k_hmm, k_boot = jax.random.split(jax.random.key(seed), 4)
    data = mocap.simulate(k_sim, num_participants=cfg.num_participants,
                          total_trials=cfg.total_trials, time_scale=cfg.time_scale)
    train, test = mocap.holdout_split(data.participant, k_split)
    timings["simulate"] = time.perf_counter() - t0
    mean_s = data.lengths.mean() / data.rate_hz
    log("ch3", f"simulated {data.num_trials} trials ({mean_s:.0f} s mean), {train.size} train / "
        f"{test.size} test, {timings['simulate']:.1f} s")

    t = time.perf_counter()
    bp_opts = {"num_flip_moves": cfg.bp_flip_moves, "length_buckets": cfg.bp_length_buckets,
               **bp_options(cfg)}
    model = gr.learn_primitives(k_hmm, data, train, num_states=cfg.num_states,
                                num_iters=cfg.em_iters, num_restarts=cfg.em_restarts,
                                stride=cfg.stride, var_floor=cfg.var_floor,
                                method=cfg.primitives, bphmm_options=bp_opts, store=store)
    timings["primitives"] = time.perf_counter() - t
    counts = ", ".join(f"{g} {k}" for g, k in zip(gr.GROUPS, model.num_primitives,
                                                   strict=True))
    log("ch3", f"learned {cfg.primitives} primitives ({counts}), "
        f"{timings['primitives']:.1f} s")
    refused = {} if model.move_counts is None else {
        g: int(v) for g, v in zip(gr.GROUPS, model.move_counts["no_slot"], strict=True) if v}
    if refused:
        log("ch3", "births refused for want of a free slot ("
            + ", ".join(f"{g} {v}" for g, v in refused.items())
            + "): those counts are the capacity's; raise bp_truncation to see the model's")

    t = time.perf_counter()
    w_tr = gr.make_windows(model.states, data.lengths, train, cfg.window)
    w_te = gr.make_windows(model.states, data.lengths, test, cfg.window)
    x_tr, stats = gr.znormalise_windows(w_tr.values, cfg.znorm)
    x_te, _ = gr.znormalise_windows(w_te.values, cfg.znorm, stats)
    y_tr = {lv: gr.window_labels(data.labels, w_tr, lv, cfg.window) for lv in mocap.LEVEL_ORDER}
    y_te = {lv: gr.window_labels(data.labels, w_te, lv, cfg.window) for lv in mocap.LEVEL_ORDER}
    reports, dist, preds = gr.classify_levels(x_tr, x_te, y_tr, y_te, radius=cfg.radius)
    timings["windows_knn"] = time.perf_counter() - t
    log("ch3", f"{x_te.shape[0]} x {x_tr.shape[0]} window DTW + k-NN, "
        f"{timings['windows_knn']:.1f} s")

    scores = {lv: float(gr.positive_f1(y_te[lv], preds[lv], mocap.LEVELS[lv].n_classes))
              for lv in mocap.LEVEL_ORDER}
    chain = ("high_2", "intermediate_2", "low_2")
    p_values = {}
    keys = jax.random.split(k_boot, len(chain) - 1)
    for i, (a, b) in enumerate(zip(chain[:-1], chain[1:], strict=True)):
        # the drop is tested against the level it would be compared with in the walk
        _, p = gr.bootstrap_drop(keys[i], w_te.trial, (y_te[a], preds[a], 2),
                                 (y_te[b], preds[b], 2), cfg.num_boot)
        p_values[(a, b)] = p
    # the walk compares with the last accepted level; also test high -> low directly
    _, p_hl = gr.bootstrap_drop(keys[-1], w_te.trial, (y_te["high_2"], preds["high_2"], 2),
                                (y_te["low_2"], preds["low_2"], 2), cfg.num_boot)
    p_values[("high_2", "low_2")] = p_hl
    sub = {lv: [float(x) for x in reports[lv]["f1"][1:]] for lv in ("low_3", "high_3")}
    search = gr.search_granularity(scores, chain=chain, min_score=cfg.min_score,
                                   min_drop=cfg.min_drop, p_values=p_values, alpha=cfg.alpha,
                                   subclass_scores=sub)
    log("ch3", f"granularity search chose {search['chosen']} ({search['reason']})")

    t = time.perf_counter()
    series = gr.participant_series(model.states, data.lengths, cfg.part_downsample, train)
    part = gr.classify_participants(series, data.participant, train, test, k=cfg.part_k,
                                    radius=cfg.part_radius)
    timings["participants"] = time.perf_counter() - t
    log("ch3", f"participants {part['correct']}/{part['total']}, {timings['participants']:.1f} s")
    timings["total"] = time.perf_counter() - t0
    return dict(data=data, train=train, test=test, model=model, windows=(w_tr, w_te),
                labels=(y_tr, y_te), reports=reports, predictions=preds, scores=scores,
                search=search, p_values=p_values, participants=part, timings=timings,
                distances=dist)


def _table_rows(reports: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for lv in mocap.LEVEL_ORDER:
        level = mocap.LEVELS[lv]
        rep = reports[lv]
        for metric in ("precision", "recall", "f1"):
            for label in (1, 2, 0):
                if label >= level.n_classes:
                    continue
                thesis = THESIS_TABLE_3_2[lv][metric][(1, 2, 0).index(label)]
                rows.append({"level": lv, "granularity": level.granularity,
                             "n_classes": level.n_classes, "metric": metric, "label": label,
                             "class": level.class_names[label],
                             "support": int(rep["support"][label]), "thesis": thesis,
                             "values": [float(rep[metric][label])]})
    return rows


def plot_fig3_4(path: Path, res: dict[str, Any], trial: int | None = None) -> Path:
    """Learned primitives (RH, Obj) above the raw RH, frame and main-component signals."""
    data, model = res["data"], res["model"]
    n = int(res["test"][0] if trial is None else trial)
    ln = int(data.lengths[n])
    tt = np.arange(ln) / data.rate_hz
    fig, axes = new_figure((11, 7), 3, 1, sharex=True,
                           gridspec_kw={"height_ratios": [1.2, 0.6, 3]})
    k = model.params.means.shape[1]
    strips = np.stack([model.states[0, n, :ln], model.states[2, n, :ln]])
    axes[0].imshow(strips, aspect="auto", interpolation="nearest", cmap="tab20",
                   vmin=0, vmax=max(k - 1, 1), extent=(0, ln / data.rate_hz, 1.5, -0.5))
    axes[0].set_yticks([0, 1], ["rh", "rb"])
    name = ("Gaussian HMM" if model.method == "gaussian" else
            f"BP-HMM, {'/'.join(str(v) for v in model.num_primitives)} primitives")
    axes[0].set_title(f"learned primitives ({name}, K={k}) - held-out trial {n}, "
                      f"participant {int(data.participant[n])}")
    lab = data.labels[n, :ln]
    axes[1].imshow(lab[None], aspect="auto", interpolation="nearest", cmap="tab20", vmin=0,
                   vmax=len(data.primitive_names) - 1, extent=(0, ln / data.rate_hz, 0.5, -0.5))
    axes[1].set_yticks([0], ["truth"])
    pick = np.isin(lab, list(mocap.PICK_UP.values()))
    for t0 in np.flatnonzero(np.diff(pick.astype(int)) == 1):
        axes[1].text(t0 / data.rate_hz, 0, data.primitive_names[lab[t0 + 1]][8:], fontsize=6,
                     rotation=90, va="center", ha="right")
    colors = ("tab:red", "tab:green", "tab:blue")
    for sig, name, style in ((data.rh[n, :ln], "rh", "-"), (data.obj[n, :ln, :3], "f", "--"),
                             (data.obj[n, :ln, 3:], "mc", ":")):
        for c in range(3):
            axes[2].plot(tt, sig[:, c], style, color=colors[c], lw=0.8,
                         label=f"{name} {'xyz'[c]}")
    axes[2].set_xlabel("time (s)")
    axes[2].set_ylabel("position (m)")
    axes[2].legend(ncol=3, fontsize=7, loc="upper right")
    return save_figure(fig, path, dpi=110)


def run(out_dir: Path, quick: bool = False, seed: int = 0, **options: Any) -> dict:
    """Runs the Chapter 3 reproduction and writes its files to ``out_dir``.

    Args:
        out_dir: output folder (created if missing).
        quick: CI size (:func:`quick_config`) instead of the thesis size.
        seed: master seed.
        options: :class:`Ch3Config` field overrides, validated before any work
            (:func:`hrcjax.experiments.runner.resolve`).

    Returns:
        Summary dict (scores, chosen level, participants, timings, file names).
    """
    return runner.run("ch3", out_dir, quick, seed, **options)


def run_config(out_dir: Path, cfg: Ch3Config, seed: int = 0) -> dict:
    """The work of :func:`run` for a resolved, validated ``cfg``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if cfg.primitives == "gaussian" and cfg.profile != "thesis":
        log("ch3", f"profile {cfg.profile!r} sets the BP-HMM's hyperparameters only; the "
            "Gaussian HMM run has no alternative readings")
    store = None
    if cfg.primitives == "bphmm":
        keep = {k: v for k, v in dataclasses.asdict(cfg).items() if k != "fresh"}
        digest = config_digest({"ch3": keep, "seed": seed, "hrcjax": __version__})
        store = UnitStore(out_dir, digest, fresh=cfg.fresh,
                          meta={"reproduce": "ch3", "primitives": "bphmm", "seed": seed})
    res = pipeline(cfg, seed, store)
    config = {**dataclasses.asdict(cfg),
              "num_trials": res["data"].num_trials, "num_train": int(res["train"].size),
              "num_test": int(res["test"].size),
              "test_windows": int(res["windows"][1].trial.size),
              "train_windows": int(res["windows"][0].trial.size)}
    write_results(out_dir, "table3_2", _table_rows(res["reports"]), config, seed)
    part = res["participants"]
    write_results(out_dir, "participants", [
        {"metric": "correct", "thesis": THESIS_PARTICIPANTS[0], "values": [part["correct"]]},
        {"metric": "total", "thesis": THESIS_PARTICIPANTS[1], "values": [part["total"]]},
        {"metric": "accuracy", "thesis": THESIS_PARTICIPANTS[0] / THESIS_PARTICIPANTS[1],
         "values": [part["accuracy"]]},
        {"metric": "correct_1nn", "thesis": None, "values": [part["correct_1nn"]]},
    ], config, seed)
    search = dict(res["search"])
    search["p_values"] = {f"{a}->{b}": p for (a, b), p in res["p_values"].items()}
    search["scores"] = res["scores"]
    search["thesis_chosen"] = "intermediate_2"
    write_json(out_dir / "granularity_search.json", search)
    plot_fig3_4(out_dir / "fig3_4.png", res)
    model = res["model"]
    summary = {
        "primitives": cfg.primitives,
        "profile": cfg.profile,
        "num_primitives": {g: int(v) for g, v in zip(gr.GROUPS, model.num_primitives,
                                                                  strict=True)},
        "thesis_num_primitives": THESIS_NUM_PRIMITIVES,
        # BP-HMM: a group that uses every one of the L candidates is bound by the truncation
        "at_truncation": ({g: int(v) >= bp_options(cfg)["num_primitives"] for g, v in zip(
            gr.GROUPS, model.num_primitives, strict=True)} if cfg.primitives == "bphmm" else None),
        "features_per_trial": ({g: {"mean": float(f.mean()), "max": int(f.max())} for g, f in zip(
            gr.GROUPS, model.features_per_trial, strict=True)}
            if model.features_per_trial is not None else None),
        "overflowed_passes": ({g: int(v) for g, v in zip(gr.GROUPS, model.overflows, strict=True)}
                              if model.overflows is not None else None),
        # accepted births / deaths, births refused for want of a slot (count = capacity)
        "bp_moves": ({g: {k: int(v[i]) for k, v in model.move_counts.items()}
                      for i, g in enumerate(gr.GROUPS)} if model.move_counts is not None else None),
        "chosen_level": search["chosen"],
        "positive_f1": res["scores"],
        "participants_correct": part["correct"],
        "participants_total": part["total"],
        "timings_s": res["timings"],
        "config": config,
        "files": ["table3_2.json", "table3_2.csv", "granularity_search.json",
                  "participants.json", "participants.csv", "fig3_4.png", "summary.json"],
    }
    write_json(out_dir / "summary.json", summary)
    return summary
