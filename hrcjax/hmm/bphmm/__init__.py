"""Beta-process hidden Markov model (BP-HMM) with a blocked Gibbs sampler, for motion primitives.

Thesis Sec 3.4.2 (Eq 3.1) learns the motion primitives of Chapter 3 with the BP-HMM of Fox et
al. and Hughes et al.: a beta process ``B ~ BP(beta, gamma B_0)`` gives every primitive
(feature) ``k`` an inclusion probability ``b_k``; recording ``i`` switches primitive ``k`` on with
``f_ik ~ Bernoulli(b_k)``; its hidden primitive sequence ``z_i`` is a Markov chain over its
active primitives ``{k : f_ik = 1}`` only, and primitive ``k`` emits ``x_it ~ theta_k``. The number
of primitives is not fixed in advance. :mod:`hrcjax.hmm.gaussian` is the finite baseline;
this module is the nonparametric model itself, in JAX, with every step jitted and vmapped.

Model (N recordings, T steps, D channels, L candidate primitives; all sizes static)
-----------------------------------------------------------------------------------
* **Truncated beta process.** ``L`` candidate primitives with ``b_k ~ Beta(gamma beta / L,
  beta)``. As ``L -> inf`` this tends to the beta process of Eq 3.1 (mass ``gamma``,
  concentration ``beta``): the number of primitives of a recording is ``Binomial(L, E b)`` with
  mean ``gamma L / (gamma + L) -> gamma`` (the Poisson(gamma) of the thesis), and a larger
  ``beta`` makes recordings share fewer primitives. ``L`` must exceed the number of primitives
  the data need (the trace of active primitives shows whether it does: it must stay below L).
* **Emissions.** Primitive ``k`` is a diagonal Gaussian, ``x_itd ~ N(mu_kd, v_kd)``, with the
  conjugate Normal-Inverse-Gamma prior ``v_kd ~ InvGamma(a0, b0)``, ``mu_kd | v_kd ~ N(mu0,
  v_kd / kappa0)`` (:class:`BPHMMPrior`). The emission table is shared by all recordings.
* **Transitions.** Recording ``i`` has unnormalised weights ``eta_ijk ~ Gamma(alpha + kappa
  [j = k], 1)`` for all ``L x L`` pairs; its transition matrix is ``pi_ij = eta_ij * f_i /
  sum_k eta_ijk f_ik`` (columns of inactive primitives masked out), so that the active part of
  every row is ``Dirichlet(alpha + kappa e_j)`` -- the sticky self-transition ``kappa`` of
  Fox et al. The first state is uniform over the active primitives.

Blocked Gibbs sweep (:func:`fit`; one jitted ``lax.scan`` over sweeps, chains vmapped)
------------------------------------------------------------------------------------------
1. ``z_i | f_i, theta, eta_i``: forward filtering (the shared engine,
   :func:`hrcjax.hmm.core.forward_filter_time_major`, on the shared emission table with the
   inactive primitives' log-likelihoods set to ``-inf``; with ``max_active`` on the
   recording's active primitives only, gathered into ``max_active`` slots -- the same
   values, see :func:`fit`) and backward sampling, vmapped over recordings.
2. ``theta_k | z, x``: the Normal-Inverse-Gamma posterior of each primitive's statistics
   (:func:`emission_posterior`); a primitive no recording uses is drawn from the prior.
3. ``eta_i | z_i, f_i``: the active part of every row is drawn from its Dirichlet posterior
   ``Dir(alpha + kappa e_j + n_ij)`` (transition counts ``n``) times an independent
   ``Gamma(sum_k active (alpha + kappa [j = k]))`` scale; all other entries from the prior
   (:func:`transition_posterior`). This is the exact conditional: the likelihood sees only the
   normalised active rows.
4. ``b_k | F ~ Beta(gamma beta / L + m_k, beta + N - m_k)`` (``m_k`` = recordings using k),
   kept in log space (log-Gamma draws) so tiny ``b_k`` do not underflow.
5. ``f_ik | theta, eta, b`` with ``z`` marginalised: ``num_flip_moves`` Metropolis-Hastings
   steps, each proposing to flip one primitive per recording (a random slot order, without
   replacement, drawn independently of the state). The acceptance ratio is the recording's
   marginal likelihood (a forward pass) with and without primitive ``k`` times ``b_k / (1 -
   b_k)`` or its inverse (:func:`flip_log_ratios`; the flips of all recordings are one batched
   forward pass -- they are conditionally independent given ``b, theta, eta``). A flip that
   would leave a recording without primitives is rejected.
6. **Births and deaths**, ``num_birth_moves`` rounds: every recording picks a random slot; a
   slot picked by exactly one recording (so that simultaneous moves touch disjoint parts of the
   model and stay exact) is born if no recording uses it -- ``f_ik = 1``, ``theta_k`` drawn from
   a data-driven proposal ``q_i`` (the NIG posterior given one random ``birth_window``-step
   window of the recording; ``q_i`` is the mixture over all its windows, evaluated in closed
   form) and ``b_k`` from its conditional -- and dies if the picking recording is its only
   user (``f_ik = 0``, ``theta_k`` and ``b_k`` redrawn from the prior / conditional). The
   acceptance ratio of a birth is ``p(x_i | f_i', theta') / p(x_i | f_i, theta) * B(a + 1,
   beta + N - 1) / B(a, beta + N) * p(theta'_k) / q_i(theta'_k)`` with ``a = gamma beta / L``
   (the ``b_k`` proposal collapses to the ratio of Beta functions); a death uses the inverse.
7. **Hyperparameters.** ``gamma`` (default) and optionally ``beta`` and ``kappa`` by
   random-walk MH on their logarithm (``hyper_steps`` steps, step size 0.5), targeting
   ``Gamma(shape, rate)`` priors times ``p(b | gamma, beta)`` (for gamma, beta) or ``p(eta |
   alpha, kappa)`` (for kappa); parameters not named in ``resample`` stay fixed at their
   :class:`BPHMMPrior` values.

Step 5 conditions on ``theta, eta, b`` with ``z`` marginalised and step 1 of the next sweep
redraws ``z`` before anything uses it, so this is a valid partially collapsed Gibbs sampler.

Outputs (:class:`BPHMMFit`; :func:`select` picks one sample, by default the last): per chain
the last state and the MAP state (highest joint
log-probability over the sweeps), and traces of the joint log-probability, the number of
active primitives (used by at least one recording), each recording's number of primitives,
``gamma``, and the acceptance of flips and births. The joint log-probability (:func:`log_joint`)
is ``log p(x | F, theta, eta)`` (``z`` marginalised, forward passes) ``+ log p(F | gamma, beta)``
(``b`` integrated out: ``sum_k log B(a + m_k, beta + N - m_k) - log B(a, beta)``) ``+ log
p(theta_k)`` over the used primitives ``+`` the Dirichlet log densities of
the recordings' active transition rows ``+`` the log priors of the resampled hyperparameters;
it is evaluated on the state entering each sweep (from that sweep's forward pass).

Decoding: :func:`training_states` -- Viterbi of each training recording with its own
features and transitions; :func:`decode` -- held-out recordings (Framework 1, lines 6-7) by
Viterbi over all the sample's used primitives (``method="all"``) with the pooled transition
matrix (:func:`population_markov`), or (``method="features"``) first estimating the
recording's features as the primitives that the ``"all"`` path occupies for at least
``min_fraction`` of its steps, then decoding again over those only.

Numerics: the default float type (float32; float64 under ``jax.enable_x64``). Statistics are
sums over steps; on z-normalised data (as in the thesis) float32 is ample.

Modules
-------
* :mod:`~hrcjax.hmm.bphmm.model` -- :class:`BPHMMPrior` (and :data:`NPBAYESHMM_PRIOR`),
  :class:`BPHMMState`, :class:`BPHMMTrace`, :class:`BPHMMFit` and the input checks.
* :mod:`~hrcjax.hmm.bphmm.conjugate` -- loop-free Gamma / Beta draws, the Normal-Inverse-Gamma
  emission posterior, the transition conditional (steps 2-4).
* :mod:`~hrcjax.hmm.bphmm.ffbs` -- forward passes and FFBS (step 1), full and compact
  (``max_active``, length buckets).
* :mod:`~hrcjax.hmm.bphmm.moves` -- flips, births and deaths (steps 5-6).
* :mod:`~hrcjax.hmm.bphmm.toolbox` -- NPBayesHMM's moves on the untruncated beta process
  (``fit(moves="toolbox")``): shared-feature flips with the collapsed odds, unique features
  by reversible jump, the collapsed IBP probability of F.
* :mod:`~hrcjax.hmm.bphmm.emissions`, :mod:`~hrcjax.hmm.bphmm.niw` -- the diagonal and
  full-covariance (Normal-Inverse-Wishart) emission families (``fit(emission=)``).
* :mod:`~hrcjax.hmm.bphmm.planted` -- recordings with known primitives, for checks.
* :mod:`~hrcjax.hmm.bphmm.hyper` -- hyperparameter moves (step 7) and the joint.
* :mod:`~hrcjax.hmm.bphmm.sampler` -- the sweep, the chains and :func:`fit`.
* :mod:`~hrcjax.hmm.bphmm.queries` -- :func:`select`, the diagnostic kernels and the decoders.
"""

from hrcjax.hmm.bphmm import (
    conjugate,
    emissions,
    ffbs,
    hyper,
    model,
    moves,
    niw,
    planted,
    queries,
    sampler,
    toolbox,
)
from hrcjax.hmm.bphmm.conjugate import (
    betaln,
    emission_posterior,
    sample_emissions,
    sample_transitions,
    transition_posterior,
)
from hrcjax.hmm.bphmm.ffbs import length_buckets_of, recording_markov
from hrcjax.hmm.bphmm.model import (
    NPBAYESHMM_PRIOR,
    NPBAYESHMM_RESAMPLE,
    RESAMPLABLE,
    BPHMMFit,
    BPHMMPrior,
    BPHMMState,
    BPHMMTrace,
    NIGPosterior,
)
from hrcjax.hmm.bphmm.queries import (
    birth_death_log_ratios,
    decode,
    flip_log_ratios,
    log_joint,
    marginal_log_likelihoods,
    masked_posteriors,
    population_markov,
    select,
    training_states,
)
from hrcjax.hmm.bphmm.sampler import fit

__all__ = [
    "BPHMMPrior",
    "BPHMMState",
    "BPHMMTrace",
    "BPHMMFit",
    "NIGPosterior",
    "RESAMPLABLE",
    "NPBAYESHMM_PRIOR",
    "NPBAYESHMM_RESAMPLE",
    "emission_posterior",
    "sample_emissions",
    "transition_posterior",
    "sample_transitions",
    "recording_markov",
    "masked_posteriors",
    "marginal_log_likelihoods",
    "flip_log_ratios",
    "birth_death_log_ratios",
    "log_joint",
    "fit",
    "length_buckets_of",
    "select",
    "training_states",
    "population_markov",
    "decode",
    "betaln",
    "conjugate",
    "ffbs",
    "hyper",
    "model",
    "moves",
    "queries",
    "sampler",
    "emissions",
    "niw",
    "planted",
    "toolbox",
]
