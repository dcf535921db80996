"""Bernoulli hidden Markov model (thesis Sec 4.1.3): inference, sampling and Baum-Welch EM.

The task model of thesis Chapter 4 is an HMM whose observation at each step is a vector of D
independent binary features, ``p(y_t | H_t = k) = prod_d p_kd^y_td (1 - p_kd)^(1 - y_td)``.
This package supplies the Bernoulli part (parameters, emission log-likelihoods as one matrix
product, emission M-step, sampling) on top of the emission-agnostic engine in
:mod:`hrcjax.hmm.core` (recursions, Viterbi, EM driver, :class:`~hrcjax.hmm.core.FitResult`)
and the shared input checks of :mod:`hrcjax.hmm.checks`. :func:`fit_em` starts from random
parameters (default) or from the data-driven start of :func:`data_params` (``init="data"``:
one state per (observation, previous observation) context, :func:`observation_contexts`),
which the Sec 4.2 reproduction uses for its noise-free object features, or from hmmlearn's start
(``init="hmmlearn"``, :func:`hmmlearn_params`; with ``tol_scale="total"`` hmmlearn's stop).

Shapes: N sequences, T steps, D binary features, K hidden states. ``obs`` is (N, T, D) with
values 0/1 (any numeric or bool dtype), ``mask`` is (N, T) bool with the valid steps of every row
forming a prefix (None means all steps valid). Observations at masked steps are ignored (they
may hold any value, NaN included). Every public function works eagerly and under
``jit``/``vmap``: concrete inputs are validated on the host (``ValueError`` naming the argument
and the bad sequence/step/feature), traced ones only by shape. The compiled kernels are
module-level ``jax.jit`` functions of pure functions, so each shape compiles once per process.

Precision: computations run in JAX's default float type (float32, or float64 inside
``jax.enable_x64(True)``). Emission probabilities of exactly 0 or 1 are floored at the float
type's smallest normal number inside the logarithms, so log-likelihoods stay finite.

Modules: :mod:`~hrcjax.hmm.bernoulli.model` (parameters, emissions, sampling, input checks),
:mod:`~hrcjax.hmm.bernoulli.inference` (likelihood, filtering, smoothing, Viterbi,
prediction), :mod:`~hrcjax.hmm.bernoulli.starts` (random and data-driven starting parameters)
and :mod:`~hrcjax.hmm.bernoulli.em` (Baum-Welch); their public functions are re-exported here.
"""

from hrcjax.hmm.bernoulli import em, inference, model, starts
from hrcjax.hmm.bernoulli.em import fit_em
from hrcjax.hmm.bernoulli.inference import (
    filter,
    log_likelihood,
    posteriors,
    predict,
    smooth,
    viterbi,
)
from hrcjax.hmm.bernoulli.model import (
    BernoulliHMMParams,
    emission_log_likelihoods,
    sample,
    state_mask,
)
from hrcjax.hmm.bernoulli.starts import (
    data_params,
    hmmlearn_params,
    observation_contexts,
    padded_random_params,
    random_params,
)
from hrcjax.hmm.core import FitResult

__all__ = [
    "BernoulliHMMParams",
    "FitResult",
    "emission_log_likelihoods",
    "log_likelihood",
    "filter",
    "smooth",
    "posteriors",
    "viterbi",
    "predict",
    "sample",
    "random_params",
    "padded_random_params",
    "state_mask",
    "fit_em",
    "observation_contexts",
    "data_params",
    "hmmlearn_params",
    "em",
    "inference",
    "model",
    "starts",
]
