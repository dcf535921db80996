"""Hidden Markov models in pure JAX: one engine, two emission models.

* :mod:`hrcjax.hmm.core` -- emission-agnostic engine on a per-step log-emission-likelihood array
  (N, T, K) with a prefix mask: scaled forward-backward, E-step expected counts, Viterbi
  decoding, k-step prediction (thesis Eqs 4.2-4.3), the Markov-chain M-step, the jitted
  ``lax.while_loop`` EM driver with its per-valid-step tolerance computed in the graph, and the
  :class:`~hrcjax.hmm.core.FitResult` that both ``fit_em`` s return.
* :mod:`hrcjax.hmm.checks` -- the input checks both emission models share (observations and
  prefix masks, Markov parameters, pseudo-counts, static sizes): host checks on concrete inputs,
  shape checks only on traced ones, so every public HMM function also runs under ``jit``/``vmap``.
* :mod:`hrcjax.hmm.bernoulli` -- the Bernoulli HMM of the task model (thesis Ch 4: problem in
  Sec 4.1.2, model in Sec 4.1.3): parameters, inference (``log_likelihood``, ``filter``,
  ``smooth``, ``posteriors``, ``viterbi``, ``predict``), ``sample``, ``random_params`` and
  Baum-Welch ``fit_em`` with restarts, from a random start or the data-driven one
  (``fit_em(..., init="data")``, :func:`~hrcjax.hmm.bernoulli.data_params`: one state per
  observed (observation, previous observation) context, Sec 4.2);
  ``fit_em(..., padded_states=)`` fits K real states inside a larger compiled shape (inert
  padding states), ``num_states=`` masks them in the inference functions.
* :mod:`hrcjax.hmm.gaussian` -- the diagonal-Gaussian HMM of the motion primitives (thesis Ch 3,
  Sec 3.4.2): ``log_likelihood``, ``posteriors``, ``viterbi`` / ``decode``, ``sample``,
  ``kmeans_init``, ``fit_em`` and the per-signal-group ``fit_em_groups`` / ``viterbi_groups``.
* :mod:`hrcjax.hmm.bphmm` -- the beta-process HMM the thesis used for the primitives (Sec 3.4.2,
  Eq 3.1): truncated beta process over L candidate primitives, Normal-Inverse-Gamma emissions,
  sticky per-recording transitions, a blocked Gibbs sampler (``fit``, chains vmapped) and the
  decoders ``training_states`` / ``decode``.
* :mod:`hrcjax.hmm.sgd` -- gradient-based fitting of the Bernoulli HMM (``fit_sgd``): minibatch
  MAP on the marginal log-likelihood through softmax / sigmoid logits with an optax optimizer,
  for streams of recordings and for adapting a fitted model (``init_params=``); the same
  objective and :class:`~hrcjax.hmm.core.FitResult` as ``fit_em`` (``docs/hmm_fitting.md``).
* :mod:`hrcjax.hmm.selection` -- label-free choice of the number of hidden states
  (``select_states``, thesis Sec 4.2.4 / Fig 4.12): k-fold held-out log-likelihood per step and
  BIC for every candidate K, all fits of a padded size vmapped in one call.

The Bernoulli API is re-exported here (``from hrcjax import hmm; hmm.fit_em(...)``), together
with the engine's building blocks; the Gaussian model is ``hrcjax.hmm.gaussian``.
"""

from hrcjax.hmm import bernoulli, bphmm, checks, core, gaussian, selection, sgd
from hrcjax.hmm.bernoulli import (
    BernoulliHMMParams,
    data_params,
    emission_log_likelihoods,
    filter,
    fit_em,
    log_likelihood,
    observation_contexts,
    posteriors,
    predict,
    random_params,
    sample,
    smooth,
    state_mask,
    viterbi,
)
from hrcjax.hmm.bphmm import BPHMMFit, BPHMMPrior, BPHMMState
from hrcjax.hmm.core import (
    FitResult,
    ForwardBackwardResult,
    PosteriorStats,
    em_loop,
    em_tolerance,
    forward_backward,
    forward_filter,
    markov_m_step,
    posterior_stats,
    predict_states,
    transition_power,
)
from hrcjax.hmm.gaussian import GaussianFitResult, GaussianHMMParams
from hrcjax.hmm.selection import StateSelection, select_states
from hrcjax.hmm.sgd import fit_sgd

__all__ = [
    "BPHMMFit",
    "BPHMMPrior",
    "BPHMMState",
    "BernoulliHMMParams",
    "FitResult",
    "ForwardBackwardResult",
    "GaussianFitResult",
    "GaussianHMMParams",
    "PosteriorStats",
    "StateSelection",
    "bernoulli",
    "bphmm",
    "checks",
    "core",
    "data_params",
    "em_loop",
    "em_tolerance",
    "emission_log_likelihoods",
    "filter",
    "fit_em",
    "fit_sgd",
    "forward_backward",
    "forward_filter",
    "gaussian",
    "log_likelihood",
    "markov_m_step",
    "observation_contexts",
    "posterior_stats",
    "posteriors",
    "predict",
    "predict_states",
    "random_params",
    "sample",
    "select_states",
    "selection",
    "sgd",
    "smooth",
    "state_mask",
    "transition_power",
    "viterbi",
]
