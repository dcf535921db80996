"""Framework 1 of thesis Ch 3, automated: primitives -> windows -> DTW k-NN -> granularity.

Pipeline (Sec 3.4):

1. **Primitive learning** (:func:`learn_primitives`, lines 4-7). Each signal group (RH, LH,
   Obj) is z-normalised with the mean and standard deviation of its channels over the
   training trials' valid steps, and a primitive model is fitted on the training trials:
   ``method="gaussian"`` -- a diagonal-Gaussian HMM with K states by EM
   (:mod:`hrcjax.hmm.gaussian`); ``method="bphmm"`` -- the thesis's beta-process HMM by
   blocked Gibbs sampling (:mod:`hrcjax.hmm.bphmm`, Sec 3.4.2), whose number of primitives is
   learned. Every trial, training and held-out, is then decoded (Viterbi) with the trained
   parameters, giving one primitive (state) sequence per group and trial (BP-HMM: the last
   sample's primitives, every trial decoded by :func:`hrcjax.hmm.bphmm.decode`,
   ``method="features"``, training and held-out alike). ``stride`` > 1 fits and decodes on every
   ``stride``-th step and repeats each decoded state ``stride`` times (the primitives last
   seconds, far longer than ``stride / rate``); ``stride = 1`` is the plain full-rate model.
2. **Windows** (:func:`make_windows`, Sec 3.4.3). Each trial's primitive sequences are cut into
   non-overlapping windows of 400 steps from the start, the last window padded with the
   sequence's last value. The primitive indices are z-normalised per group (``znorm="global"``:
   mean/sd of the group's training windows -- "normalized all the data"; ``"window"``: every
   window and group on its own, constant windows become 0) and concatenated RH + LH + Obj into
   series of 1200 steps.
3. **Labels** (:func:`window_labels`, Table 3.1). A window is labelled with the pick-up class of
   the level whose primitives cover the most of its valid steps (at least ``min_steps``); no
   such pick-up -> 0 ("rest"); equal coverage -> the lower class number.
4. **Classification** (:func:`classify_levels`, lines 10-17). One DTW distance matrix (test x
   train windows, :func:`hrcjax.primitives.dtw.dtw_distance_matrix`, optional Sakoe-Chiba radius)
   serves
   every level; k-NN with k = 3 (2 classes) or 5 (3 classes), ties broken by decreasing k
   (:func:`hrcjax.primitives.knn.knn_predict`); per-class precision, recall, F1
   (:mod:`hrcjax.primitives.metrics`).
5. **Search** (:func:`search_granularity`, lines 18-20). The 2-class experiments are ordered
   from the coarsest (high) to the finest (low). The coarsest must reach ``min_score`` (F1 of
   label 1), else no level is chosen. Walking down, a finer level is accepted unless its F1 is
   a *significant drop* from the last accepted level's: the drop is at least ``min_drop``
   (absolute F1, default 0.1) **and**, when per-window predictions are available, a paired
   cluster bootstrap over held-out trials (:func:`bootstrap_drop`, resampling whole trials,
   i.e. participants) puts the drop above 0 with one-sided p < ``alpha`` (0.05). The search
   stops at the first significant drop and reports the last accepted (lowest high-performing)
   level. The 3-class experiments are reported as the thesis's interpretation: whether the
   coarse level's positive class hides two separable subclasses (both of high_3's F1 >=
   ``min_score``) and whether the low level's subclasses are separable.
6. **Participants** (:func:`classify_participants`, Sec 3.5.3). Whole primitive sequences
   (every ``downsample``-th step, padded with the last value to a common length, z-normalised
   per group, RH_LH_Obj concatenated), DTW k-NN (k = 3, ties by decreasing k) of each held-out
   trial against the training trials, labels = participant ids.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.hmm import bphmm
from hrcjax.hmm import gaussian as ghmm
from hrcjax.io.units import UnitStore, run_units
from hrcjax.primitives.dtw import dtw_distance_matrix
from hrcjax.primitives.knn import default_k, knn_predict
from hrcjax.primitives.metrics import classification_report
from hrcjax.primitives.mocap import LEVELS, GranularityLevel, MocapDataset, level_labels

__all__ = [
    "GROUPS",
    "WINDOW",
    "BPHMM_DEFAULTS",
    "PrimitiveModel",
    "Windows",
    "zscore_stats",
    "learn_primitives",
    "pad_last",
    "make_windows",
    "window_labels",
    "znormalise_windows",
    "classify_levels",
    "positive_f1",
    "bootstrap_drop",
    "search_granularity",
    "classify_participants",
    "participant_series",
]

GROUPS = ("RH", "LH", "Obj")
WINDOW = 400

#: :func:`hrcjax.hmm.bphmm.fit` settings of ``learn_primitives(method="bphmm")`` (override
#: any with ``bphmm_options``; ``"prior"`` takes a :class:`hrcjax.hmm.bphmm.BPHMMPrior`).
BPHMM_DEFAULTS: dict[str, Any] = {"num_primitives": 80, "num_sweeps": 150, "num_chains": 1,
                                  "init_features": 2, "num_flip_moves": 8,
                                  "num_birth_moves": 1, "birth_window": 20,
                                  "max_active": 48, "length_buckets": 4}


# --------------------------------------------------------------------------------------------
# primitive learning


@dataclasses.dataclass(frozen=True)
class PrimitiveModel:
    """Trained primitive models of the three signal groups.

    Attributes:
        params: :class:`hrcjax.hmm.gaussian.GaussianHMMParams` with a leading G = 3 axis,
            channels padded to D = max channel count (unused ones switched off by
            ``feature_mask``; a BP-HMM with full covariances keeps their diagonals).
        feature_mask: (G, D) bool.
        mean, std: (G, D) z-normalisation statistics of the training trials.
        stride: decoding stride (see the module docstring).
        objective: (G, I + 1) EM objective curve of the best restart of each group
            (BP-HMM: (G, S) joint log-probability trace of the sampler).
        states: (G, N, T) int32 decoded primitive of every trial and step (-1 padding).
        method: ``"gaussian"`` or ``"bphmm"``.
        num_primitives: (G,) primitives in use per group (Gaussian: K; BP-HMM: the
            sample's primitives used by at least one training trial).
        num_active_trace: BP-HMM only, (G, S) used primitives per sweep (None otherwise).
        features_per_trial: BP-HMM only, (G, N_train) primitives of each training trial in
            the sample (None otherwise).
        overflows: BP-HMM only, (G,) compact forward passes that overflowed ``max_active``
            (:class:`hrcjax.hmm.bphmm.BPHMMTrace`; None otherwise).
        move_counts: BP-HMM only, ``{"births", "deaths", "no_slot"}``, each (G,): accepted
            births and deaths of the best chain over all sweeps, and births refused because
            all L slots were in use (not 0: the count is the capacity's); None otherwise (or
            for group fits stored without these traces).
    """

    params: ghmm.GaussianHMMParams
    feature_mask: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    stride: int
    objective: np.ndarray
    states: np.ndarray
    method: str = "gaussian"
    num_primitives: np.ndarray | None = None
    num_active_trace: np.ndarray | None = None
    features_per_trial: np.ndarray | None = None
    overflows: np.ndarray | None = None
    move_counts: dict[str, np.ndarray] | None = None


def zscore_stats(x: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel mean and standard deviation over valid steps.

    Args:
        x: (N, T, C). mask: (N, T) bool.

    Returns:
        ``(mean (C,), std (C,))``; a constant channel gets std 1.
    """
    x = np.asarray(x, np.float64)
    v = x[np.asarray(mask, bool)]
    if v.size == 0:
        raise ValueError("no valid steps to normalise")
    mu, sd = v.mean(0), v.std(0)
    return mu, np.where(sd > 0, sd, 1.0)


def _stack_groups(data: MocapDataset) -> tuple[np.ndarray, np.ndarray]:
    gs = [data.rh, data.lh, data.obj]
    d = max(g.shape[-1] for g in gs)
    n, t = data.rh.shape[:2]
    out = np.zeros((len(gs), n, t, d), np.float32)
    fmask = np.zeros((len(gs), d), bool)
    for i, g in enumerate(gs):
        out[i, ..., : g.shape[-1]] = g
        fmask[i, : g.shape[-1]] = True
    return out, fmask


def learn_primitives(
    key: jax.Array,
    data: MocapDataset,
    train_idx: np.ndarray,
    *,
    num_states: int = 20,
    num_iters: int = 40,
    num_restarts: int = 1,
    stride: int = 4,
    var_floor: float = 1e-2,
    transition_pseudocount: float = 0.0,
    tol: float | None = 1e-5,
    method: str = "gaussian",
    bphmm_options: Mapping[str, Any] | None = None,
    store: UnitStore | None = None,
) -> PrimitiveModel:
    """Fits the RH, LH and Obj primitive HMMs on the training trials and decodes every trial.

    Args:
        key: ``jax.random`` key (k-means++ starts).
        data: :class:`hrcjax.primitives.mocap.MocapDataset` (N trials).
        train_idx: indices of the training trials.
        num_states: K primitives per group. num_iters / num_restarts / tol: EM budget.
        stride: fit and decode on every ``stride``-th step (>= 1).
        var_floor: variance floor on the z-normalised signals.
        transition_pseudocount: Dirichlet pseudo-count on the transition rows.
        method: ``"gaussian"`` (the arguments above) or ``"bphmm"`` (the BP-HMM sampler;
            ``num_states`` ... ``tol`` are then unused, ``stride`` still applies).
        bphmm_options: overrides of :data:`BPHMM_DEFAULTS` (keyword arguments of
            :func:`hrcjax.hmm.bphmm.fit`).
        store: BP-HMM only: a :class:`hrcjax.io.units.UnitStore` that keeps each
            group's finished sampler run (unit ``bphmm-<group>``), so that an interrupted run
            resumes at the next group with the same results (None: nothing kept). The
            caller's digest must cover everything that determines the fits.

    Returns:
        :class:`PrimitiveModel` with ``states`` (3, N, T) at the data's full rate.
    """
    train_idx = np.asarray(train_idx)
    if train_idx.size == 0:
        raise ValueError("train_idx is empty")
    if int(stride) != stride or stride < 1:
        raise ValueError(f"stride must be an integer >= 1, got {stride!r}")
    if method not in ("gaussian", "bphmm"):
        raise ValueError(f"method must be 'gaussian' or 'bphmm', got {method!r}")
    obs, fmask = _stack_groups(data)
    mask = data.mask
    g, n, t, d = obs.shape
    mean = np.zeros((g, d))
    std = np.ones((g, d))
    for i in range(g):
        mu, sd = zscore_stats(obs[i, train_idx], mask[train_idx])
        mean[i], std[i] = np.where(fmask[i], mu, 0.0), np.where(fmask[i], sd, 1.0)
    z = ((obs - mean[:, None, None]) / std[:, None, None]).astype(np.float32)
    z = np.where(mask[None, ..., None] & fmask[:, None, None], z, 0.0)
    zs = z[:, :, ::stride]
    lengths_s = -(-data.lengths // stride)
    mask_s = np.arange(zs.shape[2])[None] < lengths_s[:, None]
    if method == "bphmm":
        return _learn_bphmm(key, zs, mask_s, fmask, train_idx, mean, std, int(stride), t,
                            mask, bphmm_options, store)
    # One model per group, all with the same padded shapes (D channels, feature mask), so
    # the fit and the decoder compile once and run three times (compiles faster than a
    # vmap over groups, :func:`hrcjax.hmm.gaussian.fit_em_groups`, at the same results).
    params, objs, states_s = [], [], []
    for i, k_g in enumerate(jax.random.split(key, g)):
        fit = ghmm.fit_em(
            k_g, zs[i, train_idx], mask_s[train_idx], num_states, num_iters=num_iters, tol=tol,
            num_restarts=num_restarts, var_floor=var_floor,
            transition_pseudocount=transition_pseudocount, feature_mask=fmask[i],
        )
        params.append(jax.tree_util.tree_map(np.asarray, fit.params))
        objs.append(np.asarray(fit.objective)[int(fit.best_restart)])
        states_s.append(np.asarray(ghmm.viterbi(fit.params, zs[i], mask_s, fmask[i])))
    stacked = jax.tree_util.tree_map(lambda *a: np.stack(a), *params)
    states = np.repeat(np.stack(states_s), stride, axis=2)[:, :, :t]
    states = np.where(mask[None], states, -1).astype(np.int32)
    return PrimitiveModel(stacked, fmask, mean, std, int(stride), np.stack(objs), states,
                          num_primitives=np.full(g, num_states))


def _learn_bphmm(key: jax.Array, zs: np.ndarray, mask_s: np.ndarray, fmask: np.ndarray,
                 train_idx: np.ndarray, mean: np.ndarray, std: np.ndarray, stride: int,
                 t: int, mask: np.ndarray, options: Mapping[str, Any] | None,
                 store: UnitStore | None = None) -> PrimitiveModel:
    """BP-HMM branch of :func:`learn_primitives` (one sampler run per signal group)."""
    opts = {**BPHMM_DEFAULTS, **(options or {})}
    unknown = set(opts) - set(BPHMM_DEFAULTS) - {"prior", "resample", "hyper_steps", "moves",
                                                 "emission", "window_lengths",
                                                 "max_candidates"}
    if unknown:
        raise ValueError(f"bphmm_options has unknown keys {sorted(unknown)}")
    g = zs.shape[0]
    keys = jax.random.split(key, g)
    units = [f"bphmm-{name}" for name in GROUPS[:g]]

    def fit_group(unit: str) -> dict[str, np.ndarray]:
        i = units.index(unit)
        res = bphmm.fit(keys[i], zs[i, train_idx], mask_s[train_idx], feature_mask=fmask[i],
                        **opts)
        c = int(res.best_chain)
        st = bphmm.select(res, "last")
        return {**{f: np.asarray(v) for f, v in st._asdict().items()},
                **{f"trace_{f}": np.asarray(v)[c] for f, v in res.trace._asdict().items()}}

    if store is None:
        fits = {u: fit_group(u) for u in units}
    else:
        fits = run_units(units, fit_group, store, desc="BP-HMM groups")
    params, objs, states_s, used, active, per_trial, overflows = [], [], [], [], [], [], []
    for i, unit in enumerate(units):
        arr = fits[unit]
        st = bphmm.BPHMMState(*(jnp.asarray(arr[f]) for f in bphmm.BPHMMState._fields))
        # every trial, training and held-out, decoded alike (estimated features, pooled
        # transitions), so that training and test windows are comparable
        states_s.append(np.asarray(bphmm.decode(st, zs[i], mask_s, method="features",
                                                feature_mask=fmask[i])))
        in_use, init, trans = bphmm.population_markov(st)
        var = np.asarray(st.variances)
        if var.ndim == 3:  # full covariances: the table keeps their diagonals
            var = np.diagonal(var, axis1=-2, axis2=-1)
        params.append(ghmm.GaussianHMMParams(np.asarray(init), np.asarray(trans),
                                             np.asarray(st.means), var))
        objs.append(arr["trace_log_joint"])
        active.append(arr["trace_num_active"])
        per_trial.append(arr["features"].sum(-1))
        overflows.append(int(arr["trace_overflows"].sum()))
        used.append(int(np.asarray(in_use).sum()))
    moves = ("births", "deaths", "no_slot")
    kept = all(f"trace_{k}" in fits[u] for u in units for k in moves)
    move_counts = {k: np.array([int(fits[u][f"trace_{k}"].sum()) for u in units])
                   for k in moves} if kept else None
    stacked = jax.tree_util.tree_map(lambda *a: np.stack(a), *params)
    states = np.repeat(np.stack(states_s), stride, axis=2)[:, :, :t]
    states = np.where(mask[None], states, -1).astype(np.int32)
    return PrimitiveModel(stacked, fmask, mean, std, stride, np.stack(objs), states,
                          method="bphmm", num_primitives=np.asarray(used),
                          num_active_trace=np.stack(active),
                          features_per_trial=np.stack(per_trial),
                          overflows=np.asarray(overflows),
                          move_counts=move_counts)


# --------------------------------------------------------------------------------------------
# windows


def pad_last(x: np.ndarray, lengths: np.ndarray, total: int) -> np.ndarray:
    """Pads each row of ``x`` (N, T, ...) after its length with its last valid value.

    Returns (N, total, ...) (``total`` >= max length; extra columns are cut if T > total).
    """
    x = np.asarray(x)
    lengths = np.asarray(lengths)
    if np.any(lengths < 1) or np.any(lengths > x.shape[1]):
        raise ValueError("lengths must lie in [1, T]")
    if total < lengths.max():
        raise ValueError("total must be >= the longest length")
    t = np.arange(total)
    src = np.minimum(t[None, :], lengths[:, None] - 1)  # (N, total)
    return np.take_along_axis(x, src.reshape(src.shape + (1,) * (x.ndim - 2)), axis=1)


@dataclasses.dataclass(frozen=True)
class Windows:
    """Non-overlapping windows of every trial.

    Attributes:
        values: (W, G, window) float primitive indices per group (before normalisation).
        trial: (W,) index of the trial each window comes from. start: (W,) first step.
        valid: (W,) number of valid (unpadded) steps in each window.
    """

    values: np.ndarray
    trial: np.ndarray
    start: np.ndarray
    valid: np.ndarray


def make_windows(states: np.ndarray, lengths: np.ndarray, trials: np.ndarray | None = None,
                 window: int = WINDOW) -> Windows:
    """Cuts primitive sequences into windows of ``window`` steps, padding with the last value.

    Args:
        states: (G, N, T) per-group sequences (any numeric values; steps after ``lengths`` are
            ignored). lengths: (N,) valid steps. trials: which of the N trials (default all).
        window: window length (thesis: 400).

    Returns:
        :class:`Windows`; trial ``n`` gives ``ceil(lengths[n] / window)`` windows.
    """
    states = np.asarray(states)
    if states.ndim != 3:
        raise ValueError(f"states must have shape (G, N, T), got {states.shape}")
    if int(window) != window or window < 1:
        raise ValueError("window must be an integer >= 1")
    lengths = np.asarray(lengths)
    trials = np.arange(states.shape[1]) if trials is None else np.asarray(trials)
    nwin = -(-lengths[trials] // window)
    total = int(nwin.max()) * window
    g = states.shape[0]
    x = np.moveaxis(states[:, trials], 0, -1)  # (n, T, G)
    if x.shape[1] < total:
        x = np.concatenate([x, np.repeat(x[:, -1:], total - x.shape[1], 1)], 1)
    padded = pad_last(x, lengths[trials], total)  # (n, total, G)
    per = padded.reshape(len(trials), -1, window, g)  # (n, wmax, window, G)
    keep = np.arange(per.shape[1])[None] < nwin[:, None]  # (n, wmax)
    vals = np.moveaxis(per[keep], -1, 1).astype(np.float64)  # (W, G, window)
    trial = np.repeat(trials, nwin)
    start = np.concatenate([np.arange(k) * window for k in nwin])
    valid = np.minimum(lengths[trial] - start, window)
    return Windows(vals, trial, start, valid)


def window_labels(labels: np.ndarray, win: Windows, level: str | GranularityLevel,
                  window: int = WINDOW, min_steps: int = 1,
                  primitive_names: Sequence[str] | None = None) -> np.ndarray:
    """Class of each window at a granularity level (module docstring, step 3).

    Args:
        labels: (N, T) primitive indices per step (-1 unknown). win: from :func:`make_windows`.
        level: a :data:`hrcjax.primitives.mocap.LEVELS` name or level.
        min_steps: least number of steps of a pick-up for the window to count as including it.

    Returns:
        (W,) int class labels in [0, n_classes).
    """
    kw = {} if primitive_names is None else {"primitive_names": primitive_names}
    lv = LEVELS[level] if isinstance(level, str) and level in LEVELS else level
    if isinstance(lv, str):
        raise ValueError(f"unknown granularity level {level!r}; known: {sorted(LEVELS)}")
    cls = level_labels(labels, lv, **kw)  # (N, T)
    total = int(win.start.max()) + window
    if cls.shape[1] < total:
        cls = np.concatenate([cls, np.full((cls.shape[0], total - cls.shape[1]), -1)], 1)
    idx = win.start[:, None] + np.arange(window)[None]  # (W, window)
    c = cls[win.trial[:, None], idx]
    c = np.where(np.arange(window)[None] < win.valid[:, None], c, -1)
    counts = np.stack([(c == k).sum(1) for k in range(1, lv.n_classes)], 1)  # (W, n-1)
    best = np.argmax(counts, 1)  # ties -> lower class
    return np.where(counts.max(1) >= min_steps, best + 1, 0).astype(np.int32)


def znormalise_windows(values: np.ndarray, mode: str = "global",
                       stats: tuple[np.ndarray, np.ndarray] | None = None
                       ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """z-normalises windows per group and concatenates the groups.

    Args:
        values: (W, G, L) windows. mode: ``"global"`` (per group over all given windows, or
            with ``stats`` = (mean (G,), std (G,)) from the training windows) or ``"window"``
            (each window and group separately; constant windows become 0).

    Returns:
        ``(series (W, G * L) float32, stats)`` (stats None in "window" mode).
    """
    v = np.asarray(values, np.float64)
    if v.ndim != 3:
        raise ValueError(f"values must have shape (W, G, L), got {v.shape}")
    if mode == "global":
        if stats is None:
            mu = v.mean(axis=(0, 2))
            sd = v.std(axis=(0, 2))
            stats = (mu, np.where(sd > 0, sd, 1.0))
        z = (v - stats[0][None, :, None]) / stats[1][None, :, None]
    elif mode == "window":
        mu = v.mean(2, keepdims=True)
        sd = v.std(2, keepdims=True)
        z = np.where(sd > 0, (v - mu) / np.where(sd > 0, sd, 1.0), 0.0)
        stats = None
    else:
        raise ValueError(f"znorm mode must be 'global' or 'window', got {mode!r}")
    return z.reshape(v.shape[0], -1).astype(np.float32), stats


# --------------------------------------------------------------------------------------------
# classification at every level


def classify_levels(
    train_x: np.ndarray,
    test_x: np.ndarray,
    train_labels: Mapping[str, np.ndarray],
    test_labels: Mapping[str, np.ndarray],
    *,
    radius: int | None = None,
    distances: np.ndarray | None = None,
) -> tuple[dict[str, dict[str, Any]], np.ndarray, dict[str, np.ndarray]]:
    """k-NN with DTW at every level from one distance matrix.

    Args:
        train_x: (Ntr, L) series. test_x: (Nte, L). train_labels / test_labels: level name ->
            (Ntr,) / (Nte,) class labels. radius: Sakoe-Chiba radius of the DTW.
        distances: optional precomputed (Nte, Ntr) matrix (then x arrays are unused).

    Returns:
        ``(reports, distances, predictions)``: per level the
        :func:`hrcjax.primitives.metrics.classification_report` dict plus ``k``; the (Nte, Ntr)
        matrix;
        per level the (Nte,) predictions.
    """
    if distances is None:
        distances = np.asarray(dtw_distance_matrix(test_x, train_x, radius=radius))
    reports, preds = {}, {}
    for name, ytr in train_labels.items():
        lv = LEVELS[name]
        k = min(default_k(lv.n_classes), distances.shape[1])
        pred = np.asarray(knn_predict(distances, np.asarray(ytr, np.int32),
                                      n_classes=lv.n_classes, k=k))
        rep = classification_report(np.asarray(test_labels[name], np.int32), pred, lv.n_classes)
        rep["k"] = k
        reports[name], preds[name] = rep, pred
    return reports, distances, preds


def _f1_positive(tp: np.ndarray, fp: np.ndarray, fn: np.ndarray) -> np.ndarray:
    """Mean over positive classes of F1 = 2TP / (2TP + FP + FN) (0/0 -> 0); (..., C-1)."""
    den = 2 * tp + fp + fn
    f1 = np.where(den > 0, 2 * tp / np.where(den > 0, den, 1), 0.0)
    return f1.mean(-1)


def positive_f1(y_true: np.ndarray, y_pred: np.ndarray, n_classes: int,
                weights: np.ndarray | None = None) -> np.ndarray:
    """Mean F1 of the classes 1..n_classes-1 (label 1 alone for 2 classes), optionally for
    several weightings of the items at once: weights (B, M) -> (B,)."""
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    w = np.ones((1, y_true.size)) if weights is None else np.atleast_2d(weights)
    cs = np.arange(1, n_classes)
    t = (y_true[None] == cs[:, None]).astype(float)  # (C-1, M)
    p = (y_pred[None] == cs[:, None]).astype(float)
    tp = w @ (t * p).T
    fp = w @ ((1 - t) * p).T
    fn = w @ (t * (1 - p)).T
    out = _f1_positive(tp, fp, fn)
    return out if weights is not None else out[0]



def bootstrap_drop(
    key: jax.Array,
    groups: np.ndarray,
    coarse: tuple[np.ndarray, np.ndarray, int],
    fine: tuple[np.ndarray, np.ndarray, int],
    num_boot: int = 2000,
) -> tuple[float, float]:
    """Paired cluster bootstrap of the F1 drop from a coarser to a finer level.

    Whole clusters (held-out trials, i.e. participants) are resampled with replacement; both
    levels are scored on the same resample (their windows are the same).

    Args:
        key: ``jax.random`` key. groups: (M,) cluster id of each test window.
        coarse, fine: ``(y_true, y_pred, n_classes)`` of the two levels over the same windows.
        num_boot: bootstrap resamples B.

    Returns:
        ``(observed_drop, p_value)`` with p the one-sided bootstrap probability that the drop
        is <= 0 (``(1 + #{drop_b <= 0}) / (B + 1)``).
    """
    groups = np.asarray(groups)
    uniq, inv = np.unique(groups, return_inverse=True)
    picks = np.asarray(jax.random.randint(key, (num_boot, uniq.size), 0, uniq.size))
    mult = np.zeros((num_boot, uniq.size))
    np.add.at(mult, (np.repeat(np.arange(num_boot), uniq.size), picks.ravel()), 1.0)
    w = mult[:, inv]  # (B, M)
    obs = positive_f1(*coarse) - positive_f1(*fine)
    boot = positive_f1(*coarse, weights=w) - positive_f1(*fine, weights=w)
    p = (1.0 + np.sum(boot <= 0)) / (num_boot + 1.0)
    return float(obs), float(p)


def search_granularity(
    scores: Mapping[str, float],
    *,
    chain: Sequence[str] = ("high_2", "intermediate_2", "low_2"),
    min_score: float = 0.5,
    min_drop: float = 0.1,
    p_values: Mapping[tuple[str, str], float] | None = None,
    alpha: float = 0.05,
    subclass_scores: Mapping[str, Sequence[float]] | None = None,
) -> dict[str, Any]:
    """Framework 1 lines 18-20: walk from the coarsest level down, stop at a significant drop.

    Args:
        scores: level name -> F1 of the positive class (2-class levels of ``chain``).
        chain: levels from the coarsest to the finest.
        min_score: the coarsest level must reach it ("good performance", lines 16-17).
        min_drop: smallest absolute F1 decrease that counts as a drop.
        p_values: optional ``(coarser, finer) -> p`` of the drop (:func:`bootstrap_drop`); a
            drop is then significant only if also ``p < alpha``. Missing pairs: threshold only.
        subclass_scores: optional level name -> per-subclass F1 of the 3-class experiments
            (e.g. ``{"high_3": [0.78, 0.82], "low_3": [0.40, 0.46]}``) for the report.

    Returns:
        dict with ``chosen`` (level name or None), ``steps`` (one record per comparison:
        coarser, finer, scores, drop, p, significant), ``reason`` and, when given,
        ``separable`` (3-class level -> all subclass F1 >= min_score).
    """
    chain = list(chain)
    if not chain:
        raise ValueError("chain must list at least one level")
    for name in chain:
        if name not in scores:
            raise ValueError(f"no score for level {name!r}")
        if not np.isfinite(scores[name]):
            raise ValueError(f"score of {name!r} is not finite")
    out: dict[str, Any] = {"steps": [], "chain": chain, "min_score": min_score,
                           "min_drop": min_drop, "alpha": alpha}
    if subclass_scores is not None:
        out["separable"] = {k: bool(np.all(np.asarray(v) >= min_score))
                            for k, v in subclass_scores.items()}
    if scores[chain[0]] < min_score:
        out.update(chosen=None, reason=f"coarsest level {chain[0]} scores "
                   f"{scores[chain[0]]:.3f} < min_score {min_score}")
        return out
    chosen = chain[0]
    reason = f"no significant drop down to {chain[-1]}"
    for finer in chain[1:]:
        drop = float(scores[chosen] - scores[finer])
        p = None if p_values is None else p_values.get((chosen, finer))
        significant = drop >= min_drop and (p is None or p < alpha)
        out["steps"].append({"coarser": chosen, "finer": finer, "coarser_score":
                             float(scores[chosen]), "finer_score": float(scores[finer]),
                             "drop": drop, "p_value": p, "significant": bool(significant)})
        if significant:
            reason = f"significant drop from {chosen} to {finer}"
            break
        chosen = finer
    out.update(chosen=chosen, reason=reason)
    return out


# --------------------------------------------------------------------------------------------
# participants


def participant_series(states: np.ndarray, lengths: np.ndarray, downsample: int = 20,
                       train_idx: np.ndarray | None = None) -> np.ndarray:
    """Whole-trial RH_LH_Obj series for participant classification (Sec 3.5.3).

    Every ``downsample``-th step of each group's primitive sequence, padded with its last
    value to the longest trial, z-normalised per group (statistics of ``train_idx`` trials,
    default all), groups concatenated.

    Args:
        states: (G, N, T) primitive sequences. lengths: (N,).

    Returns:
        (N, G * L) float32 with ``L = ceil(max(lengths) / downsample)``.
    """
    states = np.asarray(states)
    if states.ndim != 3:
        raise ValueError(f"states must have shape (G, N, T), got {states.shape}")
    if int(downsample) != downsample or downsample < 1:
        raise ValueError("downsample must be an integer >= 1")
    ls = -(-np.asarray(lengths) // downsample)
    x = np.moveaxis(states[:, :, ::downsample], 0, -1).astype(np.float64)  # (N, Ts, G)
    padded = pad_last(x, ls, int(ls.max()))  # (N, L, G)
    ref = padded if train_idx is None else padded[np.asarray(train_idx)]
    mu, sd = ref.mean((0, 1)), ref.std((0, 1))
    z = (padded - mu) / np.where(sd > 0, sd, 1.0)
    return np.moveaxis(z, -1, 1).reshape(z.shape[0], -1).astype(np.float32)


def classify_participants(
    series: np.ndarray,
    participant: np.ndarray,
    train_idx: np.ndarray,
    test_idx: np.ndarray,
    *,
    k: int = 3,
    radius: int | None = None,
) -> dict[str, Any]:
    """DTW k-NN of each held-out trial's participant (Sec 3.5.3).

    Args:
        series: (N, L) whole-trial series (:func:`participant_series`). participant: (N,).
        train_idx, test_idx: trial indices. k: neighbours (ties broken by decreasing k).
        radius: Sakoe-Chiba radius (None: full DTW).

    Returns:
        dict with ``correct``, ``total``, ``accuracy``, ``predicted`` and ``true`` ids, ``k``
        and ``correct_1nn`` (the same distances with k = 1, for comparison).
    """
    participant = np.asarray(participant)
    train_idx, test_idx = np.asarray(train_idx), np.asarray(test_idx)
    if train_idx.size == 0 or test_idx.size == 0:
        raise ValueError("need training and test trials")
    ids, inv = np.unique(participant, return_inverse=True)
    dist = np.asarray(dtw_distance_matrix(series[test_idx], series[train_idx], radius=radius))
    pred = np.asarray(knn_predict(dist, inv[train_idx].astype(np.int32), n_classes=ids.size,
                                  k=min(k, train_idx.size)))
    nearest = np.asarray(knn_predict(dist, inv[train_idx].astype(np.int32),
                                     n_classes=ids.size, k=1))
    true = inv[test_idx]
    correct = int(np.sum(pred == true))
    return {"correct": correct, "total": int(test_idx.size),
            "accuracy": correct / test_idx.size, "predicted": ids[pred].tolist(),
            "true": ids[true].tolist(), "k": int(min(k, train_idx.size)),
            "correct_1nn": int(np.sum(nearest == true))}

