"""The BP-HMM's types: hyperparameters, samples, traces, fit results and their checks.

Thesis Sec 3.4.2 (Eq 3.1): :class:`BPHMMPrior` holds the beta-process, transition and
Normal-Inverse-Gamma emission hyperparameters (and :data:`NPBAYESHMM_PRIOR`, the defaults of the
implementation the thesis used); :class:`BPHMMState` is one sample of the model,
:class:`BPHMMTrace` and :class:`BPHMMFit` what :func:`hrcjax.hmm.bphmm.fit` returns;
:class:`NIGPosterior` the conjugate emission parameters and :class:`SamplerData` the observations
as the moves see them. The ``check_*`` functions validate user inputs on the host.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.hmm import checks

Array = jax.Array
ArrayLike = Any

__all__ = [
    "RESAMPLABLE",
    "BPHMMPrior",
    "NPBAYESHMM_PRIOR",
    "NPBAYESHMM_RESAMPLE",
    "BPHMMState",
    "BPHMMTrace",
    "BPHMMFit",
    "NIGPosterior",
    "EmissionStats",
    "SamplerData",
    "check_prior",
    "check_fmask",
    "check_state",
]

_float = checks.float_dtype

#: Hyperparameters that :func:`~hrcjax.hmm.bphmm.fit` can resample (``resample=``).
RESAMPLABLE = ("gamma", "beta", "kappa")


class BPHMMPrior(NamedTuple):
    """Hyperparameters (a pytree of scalars: changing them does not recompile).

    Attributes:
        gamma: beta-process mass (Eq 3.1; the mean number of primitives per recording as
            ``L -> inf``); the starting value when resampled.
        beta: beta-process concentration (larger: less sharing); starting value when resampled.
        alpha: Gamma shape of every transition weight.
        kappa: sticky extra Gamma shape of the self-transition weights (starting value when
            resampled).
        mu0, kappa0, a0, b0: Normal-Inverse-Gamma emission prior, per channel: ``v ~
            InvGamma(a0, b0)`` (mean ``b0 / (a0 - 1)``), ``mu | v ~ N(mu0, v / kappa0)``.
            Defaults suit z-normalised signals.
        gamma_shape, gamma_rate, beta_shape, beta_rate, kappa_shape, kappa_rate: Gamma priors
            of the resampled hyperparameters.
    """

    gamma: float = 2.0
    beta: float = 1.0
    alpha: float = 1.0
    kappa: float = 25.0
    mu0: float = 0.0
    kappa0: float = 0.1
    a0: float = 2.0
    b0: float = 0.05
    gamma_shape: float = 1.0
    gamma_rate: float = 0.2
    beta_shape: float = 1.0
    beta_rate: float = 1.0
    kappa_shape: float = 1.0
    kappa_rate: float = 0.02


#: The Gaussian-observation defaults of NPBayesHMM (M. C. Hughes's MATLAB BP-HMM sampler,
#: ``defaultModelParams_BPHMM.m`` / ``defaultMCMCParams_BPHMM.m``), the implementation the
#: thesis used ("We used the implementation made available online by [94]", Sec 3.4.2, which
#: states no hyperparameters of its own). There the emission prior is a Normal-Inverse-Wishart
#: with ``mu0 = 0``, ``precMu = 1`` and ``nu = max(3, D + 2)`` degrees of freedom around
#: ``Scoef * I = I``, i.e. a prior mean covariance of ``I`` (one z-unit variance per channel).
#: In this model's per-channel form the variance of channel d under that Inverse-Wishart is
#: ``InvGamma((nu - D + 1) / 2, 1 / 2) = InvGamma(1.5, 0.5)`` for every D, with mean 1, hence
#: ``kappa0 = 1, a0 = 1.5, b0 = 0.5``. Beta process: mass ``gamma = 5`` and concentration
#: ``beta = 1`` (NPBayesHMM's ``c``), both resampled under ``Gamma(0.01, rate 0.01)`` priors;
#: transitions ``alpha = 1``, ``kappa = 25``, kappa resampled under ``Gamma(0.01, 0.01)``
#: (:data:`NPBAYESHMM_RESAMPLE`; NPBayesHMM also resamples alpha, which stays fixed here).
NPBAYESHMM_PRIOR = BPHMMPrior(gamma=5.0, beta=1.0, alpha=1.0, kappa=25.0, mu0=0.0,
                              kappa0=1.0, a0=1.5, b0=0.5, gamma_shape=0.01, gamma_rate=0.01,
                              beta_shape=0.01, beta_rate=0.01, kappa_shape=0.01,
                              kappa_rate=0.01)
#: The hyperparameters NPBayesHMM resamples that this sampler can (``fit(resample=)``).
NPBAYESHMM_RESAMPLE = ("beta", "gamma", "kappa")


class BPHMMState(NamedTuple):
    """One sample of the BP-HMM (a pytree; :func:`~hrcjax.hmm.bphmm.fit` returns it with a
    leading chain axis).

    Attributes:
        features: (N, L) bool, ``f_ik``.
        log_b, log1m_b: (L,) ``log b_k`` and ``log(1 - b_k)``.
        means: (L, D) emission means. variances: (L, D) diagonal variances, or (L, D, D)
            covariances (``fit(emission="full")``).
        eta: (N, L, L) unnormalised transition weights (:func:`recording_markov`).
        gamma, beta, kappa: scalar hyperparameters (resampled or fixed).
    """

    features: Array
    log_b: Array
    log1m_b: Array
    means: Array
    variances: Array
    eta: Array
    gamma: Array
    beta: Array
    kappa: Array

    @property
    def num_primitives(self) -> int:
        """L (the truncation)."""
        return int(self.log_b.shape[-1])


class BPHMMTrace(NamedTuple):
    """Per-sweep traces, leading axes (C chains, S sweeps).

    Attributes:
        log_joint: (C, S) joint log-probability of the state entering each sweep.
        num_active: (C, S) int32, primitives used by at least one recording.
        feature_counts: (C, S, N) int32, number of primitives of each recording.
        gamma: (C, S) beta-process mass.
        flip_accept: (C, S) fraction of accepted flip proposals.
        births, deaths: (C, S) int32 accepted births / deaths in the sweep.
        overflows: (C, S) int32, batched forward passes of the sweep that ran over more
            than ``max_active`` slots (the next size of the ladder,
            :func:`~hrcjax.hmm.bphmm.fit`) because some recording had more primitives (always 0
            when :func:`~hrcjax.hmm.bphmm.fit` runs without ``max_active``).
        no_slot: (C, S) int32, births of the toolbox move set rejected because every slot
            of the capacity L was in use (always 0 with the truncated move set; raise L if
            not 0).
    """

    log_joint: Array
    num_active: Array
    feature_counts: Array
    gamma: Array
    flip_accept: Array
    births: Array
    deaths: Array
    overflows: Array
    no_slot: Array


class BPHMMFit(NamedTuple):
    """Result of :func:`~hrcjax.hmm.bphmm.fit` (a pytree).

    Attributes:
        last: :class:`BPHMMState` after the last sweep, leading chain axis C.
        map: the MAP state of each chain (highest ``log_joint`` over the sweeps), axis C.
        map_log_joint: (C,) its joint log-probability.
        trace: :class:`BPHMMTrace`.
        best_chain: int32 scalar, the chain with the highest MAP joint log-probability.
    """

    last: BPHMMState
    map: BPHMMState
    map_log_joint: Array
    trace: BPHMMTrace
    best_chain: Array


class NIGPosterior(NamedTuple):
    """Normal-Inverse-Gamma parameters per (primitive, channel): ``v ~ InvGamma(a, b)``,
    ``mu | v ~ N(m, v / k)``; each field (..., D)."""

    m: Array
    k: Array
    a: Array
    b: Array


class EmissionStats(NamedTuple):
    """Sufficient statistics of Gaussian emissions, batch shape (...): ``count`` (...),
    ``total`` (..., D) (sum of x) and ``second`` (..., D) (sum of x^2, diagonal family) or
    (..., D, D) (sum of x x^T, full family)."""

    count: Array
    total: Array
    second: Array


class SamplerData(NamedTuple):
    """The observations as the sampler's moves see them (built once per fit by
    :func:`hrcjax.hmm.bphmm.sampler.make_data`; a pytree)."""

    x: Array        # (N, T, D), zero at masked steps
    mask: Array     # (N, T)
    fmask: Array    # (D,) bool
    win_post: NIGPosterior  # (N, W, D) NIG posterior of each birth window
    win_ok: Array   # (N, W) bool window has valid steps


# --------------------------------------------------------------------------------------------
# validation


def check_prior(prior: BPHMMPrior) -> BPHMMPrior:
    """Validated :class:`BPHMMPrior` (host checks when concrete: ``mu0`` finite, every other
    field finite and > 0) with every field a scalar array of the default float type."""
    if not isinstance(prior, BPHMMPrior):
        raise ValueError("prior must be a BPHMMPrior")
    if checks.is_concrete(prior):
        for name, v in prior._asdict().items():
            if name == "mu0":
                if not np.isfinite(v):
                    raise ValueError("prior.mu0 must be finite")
            elif not (np.isfinite(v) and v > 0):
                raise ValueError(f"prior.{name} must be finite and > 0, got {v!r}")
    f = _float()
    return BPHMMPrior(*(jnp.asarray(v, f) for v in prior))


def check_fmask(feature_mask: ArrayLike | None, d: int) -> Array:
    """The (D,) bool channel mask (all True for None); a concrete one must keep a channel."""
    if feature_mask is None:
        return np.ones((d,), bool)
    if np.shape(feature_mask) != (d,):
        raise ValueError(f"feature_mask must have shape (D,) = ({d},), got "
                         f"{np.shape(feature_mask)}")
    if not checks.is_concrete(feature_mask):
        return feature_mask.astype(bool)
    fm = np.asarray(feature_mask).astype(bool)
    if not fm.any():
        raise ValueError("feature_mask switches every channel off")
    return fm


def check_state(state: BPHMMState, n: int | None, d: int) -> BPHMMState:
    """``state`` after checking it is a :class:`BPHMMState` with (L, D) emission means,
    (L, D) or (L, D, D) variances and,
    unless ``n`` is None, (N, L) features and (N, L, L) transition weights."""
    if not isinstance(state, BPHMMState):
        raise ValueError("state must be a BPHMMState (use select() on a BPHMMFit)")
    el = state.log_b.shape[-1]
    if state.means.shape != (el, d) or state.variances.shape not in ((el, d), (el, d, d)):
        raise ValueError(f"state emission tables must have shape (L, D) = ({el}, {d}) (and "
                         f"variances (L, D) or (L, D, D)), got means {state.means.shape}, "
                         f"variances {state.variances.shape}")
    if n is not None and (state.features.shape != (n, el) or state.eta.shape != (n, el, el)):
        raise ValueError(f"state must describe N = {n} recordings and L = {el} primitives, "
                         f"got features {state.features.shape}, eta {state.eta.shape}")
    return state
