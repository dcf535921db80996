"""Emission families of the BP-HMM: one interface for diagonal and full-covariance Gaussians.

Thesis Sec 3.4.2: every primitive ``k`` emits ``x_it ~ N(mu_k, Sigma_k)``. The sampler's
conjugate steps (the emission posterior, prior draws, the birth proposals and their densities)
go through an :class:`EmissionFamily`, chosen by name (``fit(emission=...)``):

* ``"diag"`` -- ``Sigma_k = diag(v_k)``, a Normal-Inverse-Gamma prior per channel
  (:mod:`hrcjax.hmm.bphmm.conjugate`); ``variances`` (L, D).
* ``"full"`` -- a full covariance with the Normal-Inverse-Wishart prior of NPBayesHMM
  (:mod:`hrcjax.hmm.bphmm.niw`); ``variances`` holds the covariances (L, D, D).

The emission log-likelihood tables (:func:`hrcjax.hmm.bphmm.ffbs.emission_logliks`) tell the
two apart by the rank of ``variances``, so forward passes and queries take either.

A family's functions (all jittable, batched over leading axes ``...``):

* ``stats_by_label(x (N, T, D), z (N, T) int, L) ->``
  :class:`~hrcjax.hmm.bphmm.model.EmissionStats` with batch shape (L,)
  (steps with ``z < 0`` ignored);
* ``stats_weighted(x (N, T, D), w (..., N, T)) -> EmissionStats`` with batch shape (...);
* ``posterior(stats, prior: BPHMMPrior, fmask (D,)) -> post`` (a pytree, batch shape of stats);
* ``prior_params(prior, batch_shape, D, fmask) -> post``;
* ``sample(key, post) -> (means (..., D), variances (..., D) or (..., D, D))``;
* ``log_density(means, variances, post, fmask) -> (...)``: the log density of the parameters
  over the channels of ``fmask`` (the others' parameters are ignored).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax.numpy as jnp

from hrcjax.hmm.bphmm import niw
from hrcjax.hmm.bphmm.conjugate import (
    emission_posterior,
    nig_logpdf,
    nig_sample,
    primitive_stats,
    prior_nig,
)
from hrcjax.hmm.bphmm.model import Array, BPHMMPrior, EmissionStats, NIGPosterior

__all__ = ["EmissionFamily", "DIAG", "FULL", "family"]


class EmissionFamily(NamedTuple):
    """A Gaussian emission family (static: a tuple of functions; see the module docstring)."""

    name: str
    stats_by_label: Callable[[Array, Array, int], EmissionStats]
    stats_weighted: Callable[[Array, Array], EmissionStats]
    posterior: Callable[[EmissionStats, BPHMMPrior, Array], Any]
    prior_params: Callable[[BPHMMPrior, tuple[int, ...], int, Array], Any]
    sample: Callable[[Array, Any], tuple[Array, Array]]
    log_density: Callable[[Array, Array, Any, Array], Array]


# --------------------------------------------------------------------------------------------
# diagonal family (Normal-Inverse-Gamma per channel)


def _diag_stats_by_label(x: Array, z: Array, num_primitives: int) -> EmissionStats:
    return EmissionStats(*primitive_stats(x, z, num_primitives))


def _diag_stats_weighted(x: Array, w: Array) -> EmissionStats:
    return EmissionStats(w.sum((-2, -1)), jnp.einsum("...nt,ntd->...d", w, x),
                         jnp.einsum("...nt,ntd->...d", w, x * x))


def _diag_posterior(stats: EmissionStats, prior: BPHMMPrior, fmask: Array) -> NIGPosterior:
    del fmask
    return emission_posterior(stats.count, stats.total, stats.second, prior)


def _diag_prior(prior: BPHMMPrior, batch: tuple[int, ...], d: int, fmask: Array
                ) -> NIGPosterior:
    del fmask
    return prior_nig(prior, tuple(batch) + (d,))


def _diag_log_density(means: Array, variances: Array, post: NIGPosterior, fmask: Array
                      ) -> Array:
    return jnp.sum(jnp.where(fmask, nig_logpdf(means, variances, post), 0.0), -1)


#: The diagonal-Gaussian family (Normal-Inverse-Gamma per channel).
DIAG = EmissionFamily("diag", _diag_stats_by_label, _diag_stats_weighted, _diag_posterior,
                      _diag_prior, nig_sample, _diag_log_density)

#: The full-covariance family (Normal-Inverse-Wishart, :mod:`hrcjax.hmm.bphmm.niw`).
FULL = EmissionFamily("full", niw.stats_by_label, niw.stats_weighted, niw.posterior,
                      niw.prior_params, niw.sample, niw.log_density)


def family(name: str) -> EmissionFamily:
    """The :class:`EmissionFamily` called ``name`` (``"diag"`` or ``"full"``)."""
    if name == "diag":
        return DIAG
    if name == "full":
        return FULL
    raise ValueError(f"emission must be 'diag' or 'full', got {name!r}")
