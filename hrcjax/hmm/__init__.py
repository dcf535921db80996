"""Hidden Markov models in pure JAX (thesis Ch 4 task model).

* :mod:`hrcjax.hmm.core` -- emission-agnostic engine: scaled forward-backward on a per-step
  log-emission-likelihood array (N, T, K) with a prefix mask, E-step expected counts, k-step
  prediction, Markov-chain M-step and the jitted ``lax.while_loop`` EM driver. Other emission
  models (e.g. Gaussian motion primitives) reuse it.
* :mod:`hrcjax.hmm.bernoulli` -- the Bernoulli HMM: parameters, inference (``log_likelihood``,
  ``filter``, ``smooth``, ``posteriors``, ``predict``), ``sample`` and Baum-Welch ``fit_em``
  with restarts; ``fit_em(..., padded_states=)`` fits K real states inside a larger compiled
  shape (inert padding states), ``num_states=`` masks them in the inference functions.

The Bernoulli API is re-exported here: ``from hrcjax import hmm; hmm.fit_em(...)``.
"""

from hrcjax.hmm import core
from hrcjax.hmm.bernoulli import (
    BernoulliHMMParams,
    FitResult,
    emission_log_likelihoods,
    filter,
    fit_em,
    log_likelihood,
    posteriors,
    predict,
    random_params,
    sample,
    smooth,
    state_mask,
)
from hrcjax.hmm.core import (
    ForwardBackwardResult,
    PosteriorStats,
    em_loop,
    forward_backward,
    forward_filter,
    markov_m_step,
    posterior_stats,
    predict_states,
    transition_power,
)

__all__ = [
    "BernoulliHMMParams",
    "FitResult",
    "ForwardBackwardResult",
    "PosteriorStats",
    "core",
    "em_loop",
    "emission_log_likelihoods",
    "filter",
    "fit_em",
    "forward_backward",
    "forward_filter",
    "log_likelihood",
    "markov_m_step",
    "posterior_stats",
    "posteriors",
    "predict",
    "predict_states",
    "random_params",
    "sample",
    "smooth",
    "state_mask",
    "transition_power",
]
