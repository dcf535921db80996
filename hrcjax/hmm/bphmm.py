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
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.scipy.special import gammaln, logsumexp, ndtri

from hrcjax.hmm import checks, core
from hrcjax.hmm.gaussian import emission_log_likelihoods

Array = jax.Array
ArrayLike = Any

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
]

_LOG2PI = float(np.log(2.0 * np.pi))
_float = checks.float_dtype

#: Hyperparameters that :func:`fit` can resample (``resample=``).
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
    """One sample of the BP-HMM (a pytree; :func:`fit` returns it with a leading chain axis).

    Attributes:
        features: (N, L) bool, ``f_ik``.
        log_b, log1m_b: (L,) ``log b_k`` and ``log(1 - b_k)``.
        means, variances: (L, D) emission table.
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
            than ``max_active`` slots (the next size of the ladder, :func:`fit`) because some
            recording had more primitives (always 0 when :func:`fit` runs without
            ``max_active``).
    """

    log_joint: Array
    num_active: Array
    feature_counts: Array
    gamma: Array
    flip_accept: Array
    births: Array
    deaths: Array
    overflows: Array


class BPHMMFit(NamedTuple):
    """Result of :func:`fit` (a pytree).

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


_GAMMA_TRIES = 6


def _log_gamma_from_uniforms(u: Array, a: Array) -> Array:
    """``log g``, ``g ~ Gamma(a, 1)`` elementwise (any ``a > 0``), from ``2 R + 1`` uniforms
    ``u`` (leading axis) per entry, without a while loop.

    Marsaglia-Tsang squeeze/rejection on ``a + 1`` with ``R = _GAMMA_TRIES`` vectorised tries
    (normals by the inverse CDF; the first accepted try is kept; each is accepted with
    probability > 0.95, so all fail with probability < 1e-7, and then the mode is used),
    boosted back to ``a`` by ``U^(1/a)`` (Marsaglia & Tsang 2000), in log space so tiny shapes
    do not underflow. ``jax.random.gamma`` gives the same law but compiles to a rejection
    ``while_loop`` costing seconds of compile time per call site.
    """
    r = _GAMMA_TRIES
    d = a + 1.0 - 1.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    x = ndtri(u[:r])
    v = 1.0 + c * x
    v3 = v * v * v
    ok = (v > 0) & (jnp.log(u[r:2 * r]) < 0.5 * x * x + d - d * v3
                    + d * jnp.log(jnp.maximum(v3, 1e-30)))
    first = jnp.argmax(ok, axis=0)
    v_acc = jnp.take_along_axis(v3, first[None], 0)[0]
    v_acc = jnp.where(ok.any(0), v_acc, 1.0)
    return jnp.log(d) + jnp.log(v_acc) + jnp.log(u[2 * r]) / a


def _uniforms(key: Array, shape: tuple[int, ...], dtype: Any) -> Array:
    """Uniforms in (0, 1) (never exactly 0 or 1)."""
    eps = jnp.finfo(dtype).eps
    return jax.random.uniform(key, shape, dtype, minval=eps, maxval=1.0 - eps)


def _log_gamma_draw(key: Array, a: Array) -> Array:
    """``log g`` with ``g ~ Gamma(a, 1)`` elementwise (:func:`_log_gamma_from_uniforms`)."""
    a = jnp.asarray(a)
    a = a.astype(a.dtype if jnp.issubdtype(a.dtype, jnp.floating) else _float())
    return _log_gamma_from_uniforms(_uniforms(key, (2 * _GAMMA_TRIES + 1,) + a.shape, a.dtype),
                                    a)


def _gamma_draw(key: Array, a: Array) -> Array:
    """``g ~ Gamma(a, 1)`` elementwise (:func:`_log_gamma_draw`)."""
    return jnp.exp(_log_gamma_draw(key, a))


# --------------------------------------------------------------------------------------------
# conjugate pieces


def emission_posterior(counts: Array, sums: Array, sumsq: Array, prior: BPHMMPrior
                       ) -> NIGPosterior:
    """NIG posterior of diagonal-Gaussian parameters from sufficient statistics.

    ``k = kappa0 + n``, ``m = (kappa0 mu0 + S) / k``, ``a = a0 + n / 2``, ``b = b0 + (Q +
    kappa0 mu0^2 - k m^2) / 2`` with ``n`` steps, ``S = sum x``, ``Q = sum x^2`` (per channel).

    Args:
        counts: (...,) steps per primitive. sums, sumsq: (..., D).
        prior: :class:`BPHMMPrior`.

    Returns:
        :class:`NIGPosterior` with fields (..., D).
    """
    n = jnp.asarray(counts)[..., None]
    k = prior.kappa0 + n
    m = (prior.kappa0 * prior.mu0 + sums) / k
    a = prior.a0 + 0.5 * n + jnp.zeros_like(sums)
    b = prior.b0 + 0.5 * jnp.maximum(sumsq + prior.kappa0 * prior.mu0**2 - k * m * m, 0.0)
    return NIGPosterior(m + 0 * k, k + jnp.zeros_like(sums), a, b)


def _prior_nig(prior: BPHMMPrior, shape: tuple[int, ...]) -> NIGPosterior:
    f = _float()
    full = lambda v: jnp.full(shape, v, f)  # noqa: E731
    return NIGPosterior(full(prior.mu0), full(prior.kappa0), full(prior.a0), full(prior.b0))


def _nig_sample(key: Array, p: NIGPosterior) -> tuple[Array, Array]:
    """``(mu, v)`` drawn from NIG parameters (elementwise)."""
    r = 2 * _GAMMA_TRIES + 1
    u = _uniforms(key, (r + 1,) + p.a.shape, p.a.dtype)
    log_g = _log_gamma_from_uniforms(u[:r], p.a)
    v = p.b * jnp.exp(-log_g)
    mu = p.m + jnp.sqrt(v / p.k) * ndtri(u[r])
    return mu, v


def _nig_logpdf(mu: Array, v: Array, p: NIGPosterior) -> Array:
    """Elementwise log density of ``(mu, v)`` under NIG parameters."""
    return (-0.5 * (_LOG2PI + jnp.log(v / p.k)) - 0.5 * p.k * (mu - p.m) ** 2 / v
            + p.a * jnp.log(p.b) - gammaln(p.a) - (p.a + 1.0) * jnp.log(v) - p.b / v)


def _stats(x: Array, z: Array, num_primitives: int) -> tuple[Array, Array, Array]:
    """Counts (L,), sums and sums of squares (L, D) of the steps assigned to each primitive
    (``z`` (N, T), -1 at masked steps)."""
    d = x.shape[-1]
    zf = z.reshape(-1)
    idx = jnp.where(zf >= 0, zf, num_primitives)
    xf = x.reshape(-1, d)
    seg = lambda v: jax.ops.segment_sum(v, idx, num_primitives + 1)[:num_primitives]  # noqa
    return seg(jnp.ones_like(zf, x.dtype)), seg(xf), seg(xf * xf)


def sample_emissions(key: Array, counts: Array, sums: Array, sumsq: Array, prior: BPHMMPrior
                     ) -> tuple[Array, Array]:
    """Gibbs step 2: ``(means, variances)`` (L, D) from their NIG posteriors (prior if unused)."""
    return _nig_sample(key, emission_posterior(counts, sums, sumsq, prior))


def transition_posterior(counts: Array, features: Array, alpha: Array | float,
                         kappa: Array | float) -> tuple[Array, Array]:
    """Gibbs conditional of the transition weights of one recording.

    Args:
        counts: (L, L) transition counts ``n_jk`` of the recording's state sequence.
        features: (L,) bool, its active primitives. alpha, kappa: Gamma shapes.

    Returns:
        ``(dirichlet (L, L), scale_shape (L,))``: the active part of row ``j`` of ``eta`` is
        ``s_j * Dir(dirichlet[j, active])`` with ``s_j ~ Gamma(scale_shape[j])``;
        ``dirichlet = alpha + kappa I + n`` (all entries; the inactive ones are the prior
        Gamma shapes of their weights) and ``scale_shape[j] = sum_{k active} (alpha + kappa
        [j = k])``.
    """
    el = counts.shape[-1]
    base = alpha + kappa * jnp.eye(el, dtype=counts.dtype)
    scale = jnp.sum(base * features[None, :], -1)
    return base + counts, scale


def sample_transitions(key: Array, counts: Array, features: Array, alpha: Array | float,
                       kappa: Array | float) -> Array:
    """Gibbs step 3 for one recording: ``eta`` (L, L) from :func:`transition_posterior`."""
    shape, scale_shape = transition_posterior(counts, features, alpha, kappa)
    tiny = jnp.finfo(shape.dtype).tiny
    both = _gamma_draw(key, jnp.concatenate([shape, jnp.maximum(scale_shape, tiny)[:, None]],
                                            -1))
    g, s = both[:, :-1], both[:, -1:]
    act = features[None, :]
    gsum = jnp.sum(jnp.where(act, g, 0.0), -1, keepdims=True)
    return jnp.where(act, s * g / jnp.maximum(gsum, jnp.finfo(g.dtype).tiny), g)


def _sample_log_beta(key: Array, a: Array, b: Array) -> tuple[Array, Array]:
    """``(log x, log(1 - x))`` with ``x ~ Beta(a, b)``, stable for tiny ``a``."""
    a, b = jnp.broadcast_arrays(jnp.asarray(a, _float()), jnp.asarray(b, _float()))
    la, lb = _log_gamma_draw(key, jnp.stack([a, b]))
    tot = jnp.logaddexp(la, lb)
    return la - tot, lb - tot


def recording_markov(features: Array, eta: Array) -> tuple[Array, Array]:
    """``(initial (L,), transition (L, L))`` of a recording: uniform over its active
    primitives, rows ``eta_j * f / sum(eta_j * f)`` (zero columns for inactive primitives)."""
    f = features.astype(eta.dtype)
    w = eta * f[None, :]
    tot = w.sum(-1, keepdims=True)
    el = eta.shape[-1]
    trans = jnp.where(tot > 0, w / jnp.where(tot > 0, tot, 1.0), 1.0 / el)
    cnt = f.sum()
    init = jnp.where(cnt > 0, f / jnp.maximum(cnt, 1.0), 1.0 / el)
    return init, trans


# --------------------------------------------------------------------------------------------
# per-recording forward passes (vmapped over recordings)


def _masked_ll(ll: Array, features: Array) -> Array:
    return jnp.where(features[None, :], ll, -jnp.inf)


def _forward_one(ll: Array, mask: Array, features: Array, eta: Array) -> tuple[Array, Array]:
    """Forward pass of one recording: ll (T, L), mask (T,) -> (loglik, filtered (T, L))."""
    init, trans = recording_markov(features, eta)
    lik, alpha = core.forward_filter_time_major(_masked_ll(ll, features)[:, None],
                                                mask[:, None], init, trans)
    return lik[0], alpha[:, 0]


def _loglik_one(ll: Array, mask: Array, features: Array, eta: Array) -> Array:
    return _forward_one(ll, mask, features, eta)[0]


_loglik_all = jax.vmap(_loglik_one)


def _backward_sample(key: Array, alpha: Array, mask: Array, trans: Array,
                     u: Array | None = None) -> Array:
    """Backward sampling of one recording from its filtered posteriors (T, L); -1 masked.
    ``u``: its (T,) uniforms (None: drawn from ``key``)."""
    el = alpha.shape[-1]
    u = _uniforms(key, mask.shape, alpha.dtype) if u is None else u
    m_next = jnp.concatenate([mask[1:], jnp.zeros((1,), bool)])

    def step(z_next: Array, xs: tuple[Array, Array, Array, Array]) -> tuple[Array, Array]:
        a_t, u_t, m_t, mn = xs
        # P(z_t = j | z_{t+1}, x_1..t) ~ alpha_t(j) A(j, z_{t+1}); inverse-CDF draw
        w = a_t * jnp.where(mn, trans @ jax.nn.one_hot(z_next, el, dtype=a_t.dtype), 1.0)
        c = jnp.cumsum(w)
        z = _cdf_index(c, u_t)
        z = jnp.where(m_t, z, z_next)
        return z, jnp.where(m_t, z, -1)

    _, zs = lax.scan(step, jnp.int32(0), (alpha, u, mask, m_next), reverse=True)
    return zs


def _cdf_index(c: Array, u: Array) -> Array:
    """Index drawn from unnormalised cumulative weights ``c`` (last axis) with uniform ``u``:
    the first ``j`` with ``c_j > u c_last`` (zero-weight entries are never drawn)."""
    n = c.shape[-1]
    return jnp.minimum(jnp.sum(c <= u[..., None] * c[..., -1:], -1), n - 1).astype(jnp.int32)


def _ffbs_one(key: Array, ll: Array, mask: Array, features: Array, eta: Array,
              u: Array | None = None) -> tuple[Array, Array]:
    lik, alpha = _forward_one(ll, mask, features, eta)
    _, trans = recording_markov(features, eta)
    return lik, _backward_sample(key, alpha, mask, trans, u)


def _emissions(means: Array, variances: Array, x: Array, fmask: Array) -> Array:
    return emission_log_likelihoods(means, variances, x, fmask)


# --------------------------------------------------------------------------------------------
# compact passes (``max_active``): each recording's forward pass over its active slots only


_CHAINS = "bphmm_chains"  # the vmapped chain axis of fit


class _Passes(NamedTuple):
    """Static plan of the compact forward passes (:func:`fit`'s ``max_active`` and
    ``length_buckets``, :func:`length_buckets_of`): at most ``cap`` slots per recording;
    ``buckets``: per bucket the indices of its recordings and its number of steps (their
    longest), or None (all T)."""

    cap: int
    buckets: tuple[tuple[tuple[int, ...], int], ...] | None = None


def length_buckets_of(lengths: ArrayLike, num_buckets: int
                      ) -> tuple[tuple[tuple[int, ...], int], ...]:
    """Recordings grouped by length for the compact passes: ``num_buckets`` groups of about
    equal size in order of length, each ``(indices, steps)`` with ``steps`` its longest length
    (>= 1). A pass over a group scans ``steps`` steps instead of the longest recording's T."""
    lengths = np.asarray(lengths, int)
    order = np.argsort(lengths, kind="stable")
    out = []
    for part in np.array_split(order, min(num_buckets, lengths.size)):
        if part.size:
            out.append((tuple(int(i) for i in np.sort(part)),
                        max(int(lengths[part].max()), 1)))
    return tuple(out)


def _cap_ladder(cap: int, el: int) -> tuple[int, ...]:
    """The slot counts of the compact passes: ``cap``, doubled while well below L, then L."""
    caps = [cap]
    while caps[-1] * 2 < 0.75 * el:
        caps.append(caps[-1] * 2)
    return tuple(caps) + (el,)


def _switch_caps(compact, features: Array, plan: _Passes) -> tuple[Any, Array]:
    """``compact(c, None)`` for the smallest ``c`` of the ladder that holds every recording's
    primitives (in every chain; ``lax.switch``, so one branch runs) and whether it is not the
    first. The branch index is the maximum over the vmapped chains: batched, the switch would
    become a select that runs every branch."""
    caps = _cap_ladder(plan.cap, features.shape[-1])
    most = lax.pmax(features.sum(-1).max(), _CHAINS)
    idx = jnp.sum(jnp.asarray(caps[:-1]) < most).astype(jnp.int32)
    out = lax.switch(idx, [partial(compact, c) for c in caps], None)
    return out, idx > 0


def _over_buckets(plan: _Passes, run, n: int, t: int) -> Any:
    """``run(indices, steps)`` for each length bucket, the results put back in recording order:
    leaves (N_b,) -> (N,), leaves (N_b, steps) -> (N, T) padded with -1 (integers) or 0.
    Without buckets, ``run(slice(None), None)`` over all recordings and steps."""
    if plan.buckets is None:
        return run(slice(None), None)
    parts = [(np.asarray(idx), run(np.asarray(idx), steps)) for idx, steps in plan.buckets]

    def place(*leaves: Array) -> Array:
        pad = -1 if jnp.issubdtype(leaves[0].dtype, jnp.integer) else 0
        out = jnp.full((n,) + ((t,) if leaves[0].ndim > 1 else ()), pad, leaves[0].dtype)
        for (sel, _), leaf in zip(parts, leaves, strict=True):
            out = out.at[sel, :leaf.shape[1]].set(leaf) if leaf.ndim > 1 else (
                out.at[sel].set(leaf))
        return out

    return jax.tree_util.tree_map(place, *(res for _, res in parts))


def _active_slots(features: Array, cap: int) -> tuple[Array, Array]:
    """The first ``cap`` active slots of one recording, ascending: ``(idx (cap,), ok (cap,))``,
    padding entries ``idx = 0`` with ``ok = False``."""
    el = features.shape[-1]
    idx = jnp.nonzero(features, size=cap, fill_value=el)[0].astype(jnp.int32)
    ok = idx < el
    return jnp.where(ok, idx, 0), ok


def _compact_one(x: Array, features: Array, eta: Array, means: Array, variances: Array,
                 fmask: Array, cap: int) -> tuple[Array, Array, Array, Array]:
    """One recording restricted to its active primitives (at most ``cap``): its emission
    log-likelihoods (T, cap), the slot mask (cap,), transition weights (cap, cap) and the
    slots (cap,). With at most ``cap`` active primitives its Markov chain is the full one with
    the inactive states (which have zero probability) removed."""
    idx, ok = _active_slots(features, cap)
    ll = _emissions(means[idx], variances[idx], x, fmask)
    return ll, ok, eta[idx[:, None], idx[None, :]], idx


def _batch_logliks(data: _Data, features: Array, eta: Array, means: Array, variances: Array,
                   plan: _Passes) -> tuple[Array, Array]:
    """Marginal log-likelihoods (N,) of all recordings and whether the pass overflowed.

    ``means, variances``: (L, D) shared, or (N, L, D) per recording (a proposed birth). The
    compact pass (per length bucket) runs over ``plan.cap`` slots when no recording has more
    primitives, else over the next size of the ladder that holds them (the same value;
    :func:`_switch_caps`)."""
    per = means.ndim == 3
    m_ax = 0 if per else None
    n = data.mask.shape[0]

    def compact(cap: int, _: None) -> Array:
        def one(x, m, f, e, mu, v):
            ll, ok, ec, _ = _compact_one(x, f, e, mu, v, data.fmask, cap)
            return _loglik_one(ll, m, ok, ec)

        def run(sel, steps):
            return jax.vmap(one, in_axes=(0, 0, 0, 0, m_ax, m_ax))(
                data.x[sel, :steps], data.mask[sel, :steps], features[sel], eta[sel],
                means[sel] if per else means, variances[sel] if per else variances)

        return _over_buckets(plan, run, n, data.mask.shape[1])

    return _switch_caps(compact, features, plan)


def _batch_ffbs(keys: Array, data: _Data, st: BPHMMState, plan: _Passes
                ) -> tuple[tuple[Array, Array], Array]:
    """Step 1 for all recordings with compact passes: ``((loglik (N,), z (N, T)), overflowed)``;
    ``z`` holds slot indices (-1 at masked steps). The backward sampler's uniforms are drawn for
    all T steps and cut to the bucket's, so length buckets sample the same states."""
    n, t = data.mask.shape

    # drawn for all recordings at once: a batched "rbg" draw depends on the batch
    u = jax.vmap(lambda k: _uniforms(k, (t,), data.x.dtype))(keys)

    def compact(cap: int, _: None) -> tuple[Array, Array]:
        def one(u_i, x, m, f, e):
            ll, ok, ec, idx = _compact_one(x, f, e, st.means, st.variances, data.fmask, cap)
            lik, zc = _ffbs_one(None, ll, m, ok, ec, u_i)
            return lik, jnp.where(zc >= 0, idx[jnp.maximum(zc, 0)], -1)

        def run(sel, steps):
            return jax.vmap(one)(u[sel, :steps], data.x[sel, :steps], data.mask[sel, :steps],
                                 st.features[sel], st.eta[sel])

        return _over_buckets(plan, run, n, t)

    return _switch_caps(compact, st.features, plan)


# --------------------------------------------------------------------------------------------
# feature moves


def _flip_log_ratio_one(ll: Array, mask: Array, features: Array, eta: Array, k: Array,
                        log_b: Array, log1m_b: Array, cur: Array) -> tuple[Array, Array]:
    """Log MH ratio of flipping ``f_ik`` (one recording; ``cur`` its current marginal
    log-likelihood); returns ``(log_ratio, loglik_new)``; -inf when no primitive would be
    left."""
    new = features ^ (jnp.arange(features.shape[-1]) == k)
    lik = _loglik_one(ll, mask, new, eta)
    on = new[k]
    prior = jnp.where(on, log_b[k] - log1m_b[k], log1m_b[k] - log_b[k])
    ratio = jnp.where(new.any(), lik - cur + prior, -jnp.inf)
    return ratio, lik


def betaln(a: Array, b: Array) -> Array:
    """``log B(a, b)`` from three ``gammaln`` s (``jax.scipy.special.betaln`` is accurate for
    huge arguments too, but compiles to a much larger graph)."""
    return gammaln(a) + gammaln(b) - gammaln(a + b)


def _log_beta_fn_ratio(a: Array, beta: Array, n: int) -> Array:
    """``log B(a + 1, beta + N - 1) - log B(a, beta + N)`` (birth of a slot nobody uses)."""
    return betaln(a + 1.0, beta + n - 1.0) - betaln(a, beta + n)


class _Data(NamedTuple):
    x: Array        # (N, T, D), zero at masked steps
    mask: Array     # (N, T)
    fmask: Array    # (D,) bool
    win_post: NIGPosterior  # (N, W, D) NIG posterior of each birth window
    win_ok: Array   # (N, W) bool window has valid steps


def _windows(x: Array, mask: Array, width: int, prior: BPHMMPrior) -> tuple[NIGPosterior, Array]:
    n, t, d = x.shape
    w = -(-t // width)
    pad = w * width - t
    xp = jnp.pad(x, ((0, 0), (0, pad), (0, 0))).reshape(n, w, width, d)
    mp = jnp.pad(mask, ((0, 0), (0, pad))).reshape(n, w, width)
    mf = mp.astype(x.dtype)[..., None]
    cnt = mp.sum(-1).astype(x.dtype)
    post = emission_posterior(cnt, (xp * mf).sum(2), (xp * xp * mf).sum(2), prior)
    return post, cnt > 0


def _log_q(theta_mu: Array, theta_v: Array, post: NIGPosterior, ok: Array, fmask: Array
           ) -> Array:
    """Birth proposal density of one recording: mixture over its windows. theta (D,)."""
    lp = jnp.sum(jnp.where(fmask, _nig_logpdf(theta_mu[None], theta_v[None], post), 0.0), -1)
    lp = jnp.where(ok, lp, -jnp.inf)
    return logsumexp(lp) - jnp.log(jnp.maximum(ok.sum(), 1).astype(lp.dtype))


def _log_prior_theta(mu: Array, v: Array, prior: BPHMMPrior, fmask: Array) -> Array:
    p = _prior_nig(prior, mu.shape)
    return jnp.sum(jnp.where(fmask, _nig_logpdf(mu, v, p), 0.0), -1)


def _flip_moves(key: Array, st: BPHMMState, ll: Array | None, data: _Data, lik: Array,
                num_moves: int, plan: _Passes) -> tuple[Array, Array, Array, Array]:
    """Step 5: ``num_moves`` MH flips per recording (batched over recordings); ``ll`` (N, T, L)
    for full passes, None for compact ones (``plan.cap < L``). Returns the features, their
    marginal log-likelihoods, the acceptance rate and the number of overflowed passes."""
    n, el = st.features.shape
    u = _uniforms(key, (n, el + num_moves), lik.dtype)
    order = jnp.argsort(u[:, :el], -1)[:, :num_moves]  # (N, M) random slots, no repeats
    logu = jnp.log(u[:, el:]).T
    if plan.cap < el:
        return _flip_moves_compact(st, data, lik, order, logu, plan)
    flip = jax.vmap(_flip_log_ratio_one, in_axes=(0, 0, 0, 0, 0, None, None, 0))

    def step(carry: tuple[Array, Array, Array], xs: tuple[Array, Array]
             ) -> tuple[tuple[Array, Array, Array], None]:
        f, cur, acc_n = carry
        ks, lu = xs
        ratio, new_lik = flip(ll, data.mask, f, st.eta, ks, st.log_b, st.log1m_b, cur)
        acc = lu < ratio
        f = jnp.where(acc[:, None], f ^ (jnp.arange(el)[None] == ks[:, None]), f)
        return (f, jnp.where(acc, new_lik, cur), acc_n + acc.sum()), None

    (f, lik, acc_n), _ = lax.scan(step, (st.features, lik, jnp.int32(0)), (order.T, logu))
    return f, lik, acc_n.astype(ll.dtype) / max(num_moves * n, 1), jnp.int32(0)


def _flip_moves_compact(st: BPHMMState, data: _Data, lik: Array, order: Array, logu: Array,
                        plan: _Passes) -> tuple[Array, Array, Array, Array]:
    """:func:`_flip_moves` with compact forward passes (the same proposals and ratios)."""
    n, el = st.features.shape
    rows = jnp.arange(n)

    def step(carry: tuple[Array, Array, Array, Array], xs: tuple[Array, Array]
             ) -> tuple[tuple[Array, Array, Array, Array], None]:
        f, cur, acc_n, n_over = carry
        ks, lu = xs
        new = f ^ (jnp.arange(el)[None] == ks[:, None])
        new_lik, over = _batch_logliks(data, new, st.eta, st.means, st.variances, plan)
        lb, l1b = st.log_b[ks], st.log1m_b[ks]
        prior = jnp.where(new[rows, ks], lb - l1b, l1b - lb)
        ratio = jnp.where(new.any(-1), new_lik - cur + prior, -jnp.inf)
        acc = lu < ratio
        f = jnp.where(acc[:, None], new, f)
        return (f, jnp.where(acc, new_lik, cur), acc_n + acc.sum(),
                n_over + over.astype(jnp.int32)), None

    init = (st.features, lik, jnp.int32(0), jnp.int32(0))
    (f, lik, acc_n, n_over), _ = lax.scan(step, init, (order.T, logu))
    return f, lik, acc_n.astype(lik.dtype) / max(order.shape[1] * n, 1), n_over


def _birth_moves(key: Array, st: BPHMMState, ll: Array | None, data: _Data, lik: Array,
                 prior: BPHMMPrior, plan: _Passes
                 ) -> tuple[BPHMMState, Array | None, Array, Array, Array, Array]:
    """Step 6, one round: births / deaths on slots picked by exactly one recording (``ll``
    None with compact passes, ``plan.cap < L``)."""
    n, el = st.features.shape
    ks = jax.random.split(key, 6)
    u = _uniforms(ks[0], (3, n), lik.dtype)
    picks = jnp.minimum((u[0] * el).astype(jnp.int32), el - 1)
    claims = jax.ops.segment_sum(jnp.ones((n,), jnp.int32), picks, el)
    alone = claims[picks] == 1
    m = st.features.sum(0)
    f_own = st.features[jnp.arange(n), picks]
    birth = alone & (m[picks] == 0)
    death = alone & (m[picks] == 1) & f_own
    # proposals: birth from a random window's NIG posterior, death from the prior
    w = _cdf_index(jnp.cumsum(data.win_ok, -1).astype(lik.dtype), u[1])  # (N,) valid window
    wpost = jax.tree_util.tree_map(lambda a: a[jnp.arange(n), w], data.win_post)  # (N, D)
    both = jax.tree_util.tree_map(lambda w_, p_: jnp.stack([w_, p_]), wpost,
                                  _prior_nig(prior, wpost.m.shape))
    (mu_b, mu_d), (v_b, v_d) = _nig_sample(ks[2], both)
    mu_new = jnp.where(birth[:, None], mu_b, mu_d)
    v_new = jnp.where(birth[:, None], v_b, v_d)
    ratio, lik_new, col, f_new, onehot, a, over = _birth_death_ratio(
        st, ll, data, lik, picks, birth, mu_new, v_new, prior, plan)
    ok = (birth | death) & f_new.any(-1)
    acc = ok & (jnp.log(u[2]) < ratio)
    # b_k of the moved slot from its conditional given the new column of F
    lb, l1b = _sample_log_beta(ks[5], jnp.where(birth, a + 1.0, a),
                               jnp.where(birth, st.beta + n - 1.0, st.beta + n))
    tgt = jnp.where(acc, picks, el)  # out of range: dropped
    st = st._replace(
        features=jnp.where(acc[:, None], f_new, st.features),
        means=st.means.at[tgt].set(mu_new, mode="drop"),
        variances=st.variances.at[tgt].set(v_new, mode="drop"),
        log_b=st.log_b.at[tgt].set(lb, mode="drop"),
        log1m_b=st.log1m_b.at[tgt].set(l1b, mode="drop"),
    )
    if ll is not None:
        ll = jnp.where((acc & birth)[:, None, None] & onehot[:, None, :], col[:, :, None], ll)
    lik = jnp.where(acc, lik_new, lik)
    return st, ll, lik, (acc & birth).sum(), (acc & death).sum(), over.astype(jnp.int32)


def _birth_death_ratio(st: BPHMMState, ll: Array | None, data: _Data, lik: Array,
                       picks: Array, birth: Array, mu_new: Array, v_new: Array,
                       prior: BPHMMPrior, plan: _Passes | None = None
                       ) -> tuple[Array, Array, Array | None, Array, Array, Array, Array]:
    """Log acceptance ratio of moving slot ``picks[i]`` in recording ``i`` (a birth where
    ``birth``, else a death) with proposed ``theta' = (mu_new, v_new)`` (N, D); returns
    ``(ratio, new marginal log-likelihoods, the new emission columns (N, T) (None with compact
    passes), new features, one-hot slots, a = gamma beta / L, overflowed)``. Full passes on
    ``ll`` (N, T, L) unless ``plan.cap < L`` (compact passes; ``ll`` unused)."""
    n, el = st.features.shape
    mu_old, v_old = st.means[picks], st.variances[picks]
    log_q = jax.vmap(jax.vmap(_log_q, in_axes=(0, 0, None, None, None)),
                     in_axes=(0, 0, 0, 0, None))
    mus, vs = jnp.stack([mu_new, mu_old], 1), jnp.stack([v_new, v_old], 1)  # (N, 2, D)
    lq_new, lq_old = log_q(mus, vs, data.win_post, data.win_ok, data.fmask).T
    lp_new, lp_old = _log_prior_theta(mus, vs, prior, data.fmask).T
    a = st.gamma * st.beta / el
    lbr = _log_beta_fn_ratio(a, st.beta, n)
    onehot = jnp.arange(el)[None] == picks[:, None]  # (N, L)
    f_new = st.features ^ onehot
    if plan is not None and plan.cap < el:
        # the proposed theta' in the slot, per recording
        put = (birth[:, None] & onehot)[..., None]
        lik_new, over = _batch_logliks(data, f_new, st.eta,
                                       jnp.where(put, mu_new[:, None], st.means[None]),
                                       jnp.where(put, v_new[:, None], st.variances[None]),
                                       plan)
        col = None
    else:
        # new likelihoods: births replace the emission column of the slot
        col = jax.vmap(lambda mu, v, x: _emissions(mu[None], v[None], x, data.fmask)[:, 0])(
            mu_new, v_new, data.x)  # (N, T)
        ll_new = jnp.where(birth[:, None, None] & onehot[:, None, :], col[:, :, None], ll)
        lik_new = _loglik_all(ll_new, data.mask, f_new, st.eta)
        over = jnp.asarray(False)
    ratio = jnp.where(birth, lik_new - lik + lbr + lp_new - lq_new,
                      lik_new - lik - lbr + lq_old - lp_old)
    ratio = jnp.where(f_new.any(-1), ratio, -jnp.inf)
    return ratio, lik_new, col, f_new, onehot, a, over


# --------------------------------------------------------------------------------------------
# hyperparameters and the joint


def _log_p_b(log_b: Array, log1m_b: Array, gamma: Array, beta: Array) -> Array:
    el = log_b.shape[-1]
    a = gamma * beta / el
    return jnp.sum((a - 1.0) * log_b + (beta - 1.0) * log1m_b - betaln(a, beta))


def _log_gamma_prior(x: Array, shape: float, rate: float) -> Array:
    return (shape - 1.0) * jnp.log(x) - rate * x


def _log_p_eta_kappa(eta: Array, alpha: Array, kappa: Array) -> Array:
    """Terms of ``log p(eta | alpha, kappa)`` that depend on kappa (the diagonals)."""
    diag = jnp.diagonal(eta, axis1=-2, axis2=-1)
    c = alpha + kappa
    return jnp.sum((c - 1.0) * jnp.log(jnp.maximum(diag, jnp.finfo(diag.dtype).tiny))
                   - gammaln(c))


def _mh_log_scale(key: Array, x: Array, target, steps: int) -> Array:
    """Random-walk MH on ``log x`` (step 0.5) for ``steps`` steps; ``target(x)`` unnormalised."""
    u = _uniforms(key, (max(steps, 1), 2), x.dtype)

    def body(i, x):
        y = x * jnp.exp(0.5 * ndtri(u[i, 0]))
        r = target(y) + jnp.log(y) - target(x) - jnp.log(x)
        return jnp.where(jnp.log(u[i, 1]) < r, y, x)

    return lax.fori_loop(0, steps, body, x)


def _hyper_step(key: Array, st: BPHMMState, prior: BPHMMPrior, resample: tuple[str, ...],
                steps: int) -> BPHMMState:
    kg, kb, kk = jax.random.split(key, 3)
    if "gamma" in resample:
        g = _mh_log_scale(kg, st.gamma, lambda g: _log_gamma_prior(
            g, prior.gamma_shape, prior.gamma_rate) + _log_p_b(st.log_b, st.log1m_b, g,
                                                               st.beta), steps)
        st = st._replace(gamma=g)
    if "beta" in resample:
        b = _mh_log_scale(kb, st.beta, lambda b: _log_gamma_prior(
            b, prior.beta_shape, prior.beta_rate) + _log_p_b(st.log_b, st.log1m_b, st.gamma,
                                                             b), steps)
        st = st._replace(beta=b)
    if "kappa" in resample:
        k = _mh_log_scale(kk, st.kappa, lambda k: _log_gamma_prior(
            k, prior.kappa_shape, prior.kappa_rate) + _log_p_eta_kappa(st.eta, prior.alpha, k),
            steps)
        st = st._replace(kappa=k)
    return st


def _log_joint(st: BPHMMState, lik: Array, prior: BPHMMPrior, fmask: Array,
               resample: tuple[str, ...]) -> Array:
    f = st.features
    used = f.any(0)
    lj = lik.sum()
    # log p(F | gamma, beta) with b integrated out (the sampled b_k of unused slots are tiny
    # and their Beta densities would swamp the trace)
    n = f.shape[0]
    m = f.sum(0).astype(lik.dtype)
    a = st.gamma * st.beta / f.shape[-1]
    lj += jnp.sum(betaln(a + m, st.beta + n - m) - betaln(a, st.beta))
    lj += jnp.sum(jnp.where(used, _log_prior_theta(st.means, st.variances, prior, fmask), 0.0))
    # Dirichlet densities of the active transition rows
    el = f.shape[-1]
    _, trans = jax.vmap(recording_markov)(f, st.eta)
    conc = prior.alpha + st.kappa * jnp.eye(el, dtype=trans.dtype)  # (L, L)
    act = f[:, None, :]  # (N, 1, L) columns
    lt = jnp.where(act, (conc - 1.0) * jnp.log(jnp.maximum(trans, jnp.finfo(trans.dtype).tiny))
                   - gammaln(conc), 0.0).sum(-1)
    lt += gammaln(jnp.sum(jnp.where(act, conc, 0.0), -1))
    lj += jnp.sum(jnp.where(f, lt, 0.0))
    for name in resample:
        lj += _log_gamma_prior(getattr(st, name), getattr(prior, name + "_shape"),
                               getattr(prior, name + "_rate"))
    return lj


# --------------------------------------------------------------------------------------------
# the sweep and the chains


def _sweep(key: Array, st: BPHMMState, data: _Data, prior: BPHMMPrior, *, num_flip_moves: int,
           num_birth_moves: int, resample: tuple[str, ...], hyper_steps: int,
           passes: _Passes) -> tuple[BPHMMState, Array, tuple[Array, ...]]:
    n, el = st.features.shape
    compact = passes.cap < el
    ks = jax.random.split(key, 8)
    if compact:
        (lik, z), over = _batch_ffbs(jax.random.split(ks[0], n), data, st, passes)
        n_over = over.astype(jnp.int32)
    else:
        ll = _emissions(st.means, st.variances, data.x, data.fmask)  # (N, T, L)
        lik, z = jax.vmap(_ffbs_one)(jax.random.split(ks[0], n), ll, data.mask, st.features,
                                     st.eta)
        n_over = jnp.int32(0)
    lj = _log_joint(st, lik, prior, data.fmask, resample)
    # emissions, transitions, b
    cnt, s, ss = _stats(data.x, z, el)
    means, variances = sample_emissions(ks[1], cnt, s, ss, prior)
    pair = jnp.where((z[:, :-1] >= 0) & (z[:, 1:] >= 0), z[:, :-1] * el + z[:, 1:], el * el)
    tc = jax.vmap(lambda p: jax.ops.segment_sum(jnp.ones(p.shape, data.x.dtype), p,
                                                el * el + 1)[:-1].reshape(el, el))(pair)
    eta = jax.vmap(sample_transitions, in_axes=(0, 0, 0, None, None))(
        jax.random.split(ks[2], n), tc, st.features, prior.alpha, st.kappa)
    m = st.features.sum(0).astype(data.x.dtype)
    a = st.gamma * st.beta / el
    log_b, log1m_b = _sample_log_beta(ks[3], a + m, st.beta + n - m)
    st = st._replace(means=means, variances=variances, eta=eta, log_b=log_b, log1m_b=log1m_b)
    st = _hyper_step(ks[4], st, prior, resample, hyper_steps)
    # features (z marginalised)
    if compact:
        ll = None
        lik, over = _batch_logliks(data, st.features, st.eta, st.means, st.variances, passes)
        n_over += over.astype(jnp.int32)
    else:
        ll = _emissions(st.means, st.variances, data.x, data.fmask)
        lik = _loglik_all(ll, data.mask, st.features, st.eta)
    f, lik, flip_acc, o_ = _flip_moves(ks[5], st, ll, data, lik, num_flip_moves, passes)
    st = st._replace(features=f)

    def birth_round(i, carry):
        s_, ll_, lik_, nb, nd, no = carry
        s_, ll_, lik_, b_, d_, o = _birth_moves(jax.random.fold_in(ks[6], i), s_, ll_, data,
                                                lik_, prior, passes)
        return s_, ll_, lik_, nb + b_, nd + d_, no + o

    st, _, _, nb, nd, n_over = lax.fori_loop(
        0, num_birth_moves, birth_round,
        (st, ll, lik, jnp.int32(0), jnp.int32(0), n_over + o_))
    return st, lj, (flip_acc, nb, nd, n_over)


def _init_state(key: Array, data: _Data, prior: BPHMMPrior, num_primitives: int,
                init_features: int) -> BPHMMState:
    """Slots ``< init_features`` from the NIG posteriors of random windows, used by every
    recording; the other slots from the prior, unused."""
    n, _, d = data.x.shape
    el = num_primitives
    f = _float()
    ks = jax.random.split(key, 6)
    flat_ok = data.win_ok.reshape(-1)
    pick = _cdf_index(jnp.broadcast_to(jnp.cumsum(flat_ok).astype(f), (el, flat_ok.shape[0])),
                      _uniforms(ks[0], (el,), f))
    post = jax.tree_util.tree_map(lambda a: a.reshape(-1, d)[pick], data.win_post)
    mu_w, v_w = _nig_sample(ks[1], post)
    mu_p, v_p = _nig_sample(ks[2], _prior_nig(prior, (el, d)))
    on = jnp.arange(el) < init_features
    means = jnp.where(on[:, None], mu_w, mu_p)
    variances = jnp.where(on[:, None], v_w, v_p)
    features = jnp.broadcast_to(on[None], (n, el))
    gamma, beta, kappa = (jnp.asarray(v, f) for v in (prior.gamma, prior.beta, prior.kappa))
    m = features.sum(0).astype(f)
    log_b, log1m_b = _sample_log_beta(ks[3], gamma * beta / el + m, beta + n - m)
    eta = _gamma_draw(ks[4], jnp.broadcast_to(prior.alpha + kappa * jnp.eye(el, dtype=f),
                                                (n, el, el)))
    return BPHMMState(features, log_b, log1m_b, means, variances, eta, gamma, beta, kappa)


def _chain(key: Array, data: _Data, prior: BPHMMPrior, num_primitives: int, num_sweeps: int,
           init_features: int, num_flip_moves: int, num_birth_moves: int,
           resample: tuple[str, ...], hyper_steps: int, passes: _Passes
           ) -> tuple[BPHMMState, BPHMMState, Array, BPHMMTrace]:
    k_init, k_run = jax.random.split(key)
    st0 = _init_state(k_init, data, prior, num_primitives, init_features)
    kw = dict(num_flip_moves=num_flip_moves, num_birth_moves=num_birth_moves,
              resample=resample, hyper_steps=hyper_steps, passes=passes)
    dtype = data.x.dtype

    def body(carry, k):
        st, best, best_lj = carry
        new, lj, (fa, nb, nd, no) = _sweep(k, st, data, prior, **kw)
        better = lj > best_lj
        best = jax.tree_util.tree_map(lambda a, b: jnp.where(better, a, b), st, best)
        best_lj = jnp.where(better, lj, best_lj)
        used = st.features.any(0).sum().astype(jnp.int32)
        out = BPHMMTrace(lj, used, st.features.sum(-1).astype(jnp.int32), st.gamma, fa, nb, nd,
                         no)
        return (new, best, best_lj), out

    init = (st0, st0, jnp.asarray(-jnp.inf, dtype))
    (last, best, best_lj), trace = lax.scan(body, init, jax.random.split(k_run, num_sweeps))
    return last, best, best_lj, trace


_STATIC = ("num_primitives", "num_sweeps", "init_features", "num_flip_moves",
           "num_birth_moves", "resample", "hyper_steps", "passes")


def _fit_core(keys: Array, data: _Data, prior: BPHMMPrior, num_primitives: int,
              num_sweeps: int, init_features: int, num_flip_moves: int, num_birth_moves: int,
              resample: tuple[str, ...], hyper_steps: int, passes: _Passes) -> BPHMMFit:
    one = lambda k: _chain(k, data, prior, num_primitives, num_sweeps, init_features,  # noqa
                           num_flip_moves, num_birth_moves, resample, hyper_steps, passes)
    run = jax.vmap(one, axis_name=_CHAINS)
    last, best, best_lj, trace = run(keys)
    return BPHMMFit(last, best, best_lj, trace, jnp.argmax(best_lj).astype(jnp.int32))


def _make_data(x: Array, mask: Array, fmask: Array, prior: BPHMMPrior, width: int) -> _Data:
    post, ok = _windows(x, mask, width, prior)
    return _Data(x, mask, fmask, post, ok)


def _rbg_key(key: Array) -> Array:
    """A key of JAX's ``"rbg"`` generator (XLA ``RngBitGenerator``) seeded by ``key``: the
    sampler draws all its random numbers from it, because each threefry draw site costs a
    second or more of XLA compile time on CPU and an RBG one a fraction of that. Same key, same
    chain (on a given backend and JAX version; CPU and GPU streams differ)."""
    return jax.random.wrap_key_data(jax.random.bits(key, (4,), jnp.uint32), impl="rbg")


def _fit_entry(keys, x, mask, fmask, prior, birth_window, **static):
    keys = jax.vmap(_rbg_key)(keys)
    return _fit_core(keys, _make_data(x, mask, fmask, prior, birth_window), prior, **static)


_fit_jit = jax.jit(_fit_entry, static_argnames=("birth_window",) + _STATIC)


# --------------------------------------------------------------------------------------------
# validation helpers


def _check_prior(prior: BPHMMPrior) -> BPHMMPrior:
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


def _check_fmask(feature_mask: ArrayLike | None, d: int) -> Array:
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


def _check_state(state: BPHMMState, n: int | None, d: int) -> BPHMMState:
    if not isinstance(state, BPHMMState):
        raise ValueError("state must be a BPHMMState (use select() on a BPHMMFit)")
    el = state.log_b.shape[-1]
    if state.means.shape != (el, d) or state.variances.shape != (el, d):
        raise ValueError(f"state emission tables must have shape (L, D) = ({el}, {d}), got "
                         f"{state.means.shape}")
    if n is not None and (state.features.shape != (n, el) or state.eta.shape != (n, el, el)):
        raise ValueError(f"state must describe N = {n} recordings and L = {el} primitives, "
                         f"got features {state.features.shape}, eta {state.eta.shape}")
    return state


# --------------------------------------------------------------------------------------------
# public API


def fit(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike | None = None,
    *,
    num_primitives: int = 40,
    num_sweeps: int = 200,
    num_chains: int = 1,
    prior: BPHMMPrior | None = None,
    init_features: int = 2,
    num_flip_moves: int = 8,
    num_birth_moves: int = 1,
    birth_window: int = 20,
    resample: tuple[str, ...] = ("gamma",),
    hyper_steps: int = 5,
    feature_mask: ArrayLike | None = None,
    max_active: int | None = None,
    length_buckets: int = 1,
) -> BPHMMFit:
    """Runs ``num_chains`` blocked-Gibbs chains of the BP-HMM (module docstring), vmapped.

    One jitted call; static: L, the sweep and move counts, ``birth_window``, ``resample``,
    ``hyper_steps``, ``max_active`` (and the shapes). The same key gives the same chains.

    ``max_active`` is a speed setting, not a model change: each forward pass (state sampling,
    flip and birth ratios) then runs over a recording's active primitives only, gathered into
    ``max_active`` slots, instead of over all L (the inactive states have zero probability, so
    the marginal likelihood and the sampled states are the same up to float rounding). A pass
    in which some recording of some chain has more primitives runs, in every chain, over the
    next size of the ladder ``A, 2A, 4A, ...`` (while below 3/4 of L), then L (one branch of a
    ``lax.switch``; counted in ``trace.overflows``; raise ``max_active`` if that is not rare).
    A pass costs about ``T A^2`` per recording instead of ``T L^2``.

    Args:
        key: ``jax.random`` key (split into one key per chain).
        obs: (N, T, D) signals (z-normalised in the thesis). mask: (N, T) prefix mask or None.
        num_primitives: L, the truncation (candidate primitives).
        num_sweeps: S. num_chains: C.
        prior: :class:`BPHMMPrior` (default values when None).
        init_features: primitives every recording starts with (drawn from random windows).
        num_flip_moves: MH flip proposals per recording and sweep (<= L).
        num_birth_moves: birth/death rounds per sweep.
        birth_window: steps per window of the data-driven birth proposal.
        resample: hyperparameters resampled by MH, a subset of :data:`RESAMPLABLE`; the others
            stay at their ``prior`` values.
        hyper_steps: MH steps per resampled hyperparameter and sweep.
        feature_mask: (D,) bool, channels to use (others ignored).
        max_active: compact forward passes over at most this many primitives per recording
            (see above); None or >= L: every pass over all L slots.
        length_buckets: with ``max_active``, compact passes over this many groups of
            recordings of similar length, each scanning only its longest recording's steps
            instead of all T (:func:`length_buckets_of`; the same values, less padding); needs a
            concrete ``mask``; 1: one group.

    Returns:
        :class:`BPHMMFit`.
    """
    o, m = checks.check_obs(obs, mask, binary=False)
    n, t, d = o.shape
    el = checks.check_int(num_primitives, "num_primitives", 1)
    s = checks.check_int(num_sweeps, "num_sweeps", 1)
    c = checks.check_int(num_chains, "num_chains", 1)
    init = checks.check_int(init_features, "init_features", 1)
    if init > el:
        raise ValueError(f"init_features must be <= num_primitives ({el}), got {init}")
    flips = checks.check_int(num_flip_moves, "num_flip_moves", 0)
    if flips > el:
        raise ValueError(f"num_flip_moves must be <= num_primitives ({el}), got {flips}")
    births = checks.check_int(num_birth_moves, "num_birth_moves", 0)
    width = checks.check_int(birth_window, "birth_window", 1)
    hs = checks.check_int(hyper_steps, "hyper_steps", 0)
    cap = el if max_active is None else min(checks.check_int(max_active, "max_active", 1), el)
    nb = checks.check_int(length_buckets, "length_buckets", 1)
    buckets = None
    if cap < el and nb > 1:
        if not checks.is_concrete(m):
            raise ValueError("length_buckets > 1 needs a concrete mask (not traced)")
        buckets = length_buckets_of(np.asarray(m).sum(1), nb)
    resample = tuple(sorted(set(resample)))
    bad = [r for r in resample if r not in RESAMPLABLE]
    if bad:
        raise ValueError(f"resample must name only {RESAMPLABLE}, got {bad}")
    pr = _check_prior(BPHMMPrior() if prior is None else prior)
    fm = _check_fmask(feature_mask, d)
    keys = jax.random.split(key, c)
    return _fit_jit(keys, o, m, fm, pr, birth_window=width, num_primitives=el, num_sweeps=s,
                    init_features=init, num_flip_moves=flips, num_birth_moves=births,
                    resample=resample, hyper_steps=hs, passes=_Passes(cap, buckets))


def select(result: BPHMMFit, which: str = "last", chain: int | None = None) -> BPHMMState:
    """One sample of a fit: ``which="last"`` (the state after the last sweep) or ``"map"``
    (the highest traced joint log-probability), of ``chain`` (default: the best chain,
    :attr:`BPHMMFit.best_chain`).

    The last sample is the default for decoding: the joint of point parameters rewards
    duplicated primitives (two slightly different Gaussians fit better than one), so the MAP
    state often comes from an early sweep that still has a duplicate.
    """
    if which not in ("map", "last"):
        raise ValueError(f"which must be 'map' or 'last', got {which!r}")
    c = int(result.best_chain) if chain is None else int(chain)
    states = result.map if which == "map" else result.last
    num = states.log_b.shape[0]
    if not 0 <= c < num:
        raise ValueError(f"chain must lie in [0, {num}), got {c}")
    return jax.tree_util.tree_map(lambda a: a[c], states)


def _prep(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None,
          feature_mask: ArrayLike | None, own: bool) -> tuple[BPHMMState, Array, Array, Array]:
    o, m = checks.check_obs(obs, mask, binary=False)
    st = _check_state(state, o.shape[0] if own else None, o.shape[-1])
    return st, o, m, _check_fmask(feature_mask, o.shape[-1])


@jax.jit
def _posteriors_jit(st: BPHMMState, x: Array, mask: Array, fmask: Array
                    ) -> core.ForwardBackwardResult:
    ll = _emissions(st.means, st.variances, x, fmask)

    def one(ll_i, m_i, f_i, eta_i):
        init, trans = recording_markov(f_i, eta_i)
        r = core.forward_backward(_masked_ll(ll_i, f_i)[None], m_i[None], init, trans)
        return jax.tree_util.tree_map(lambda a: a[0], r)

    return jax.vmap(one)(ll, mask, st.features, st.eta)


def masked_posteriors(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None = None,
                      feature_mask: ArrayLike | None = None) -> core.ForwardBackwardResult:
    """Forward-backward of each recording over its active primitives only.

    The shared (L, D) emission table with the inactive primitives' log-likelihoods at ``-inf``
    and the recording's own transitions (:func:`recording_markov`); the result equals a
    forward-backward on the model with the inactive states removed (their posteriors are 0).

    Returns:
        :class:`hrcjax.hmm.core.ForwardBackwardResult`: (N,), (N, T, L), (N, T, L).
    """
    st, o, m, fm = _prep(state, obs, mask, feature_mask, True)
    return _posteriors_jit(st, o, m, fm)


@jax.jit
def _marginal_jit(st: BPHMMState, x: Array, mask: Array, fmask: Array) -> Array:
    return _loglik_all(_emissions(st.means, st.variances, x, fmask), mask, st.features, st.eta)


def marginal_log_likelihoods(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None = None,
                             feature_mask: ArrayLike | None = None) -> Array:
    """``log p(x_i | f_i, theta, eta_i)`` of every recording (z marginalised): (N,)."""
    st, o, m, fm = _prep(state, obs, mask, feature_mask, True)
    return _marginal_jit(st, o, m, fm)


@jax.jit
def _flip_ratios_jit(st: BPHMMState, x: Array, mask: Array, fmask: Array) -> Array:
    ll = _emissions(st.means, st.variances, x, fmask)
    cur = _loglik_all(ll, mask, st.features, st.eta)
    el = st.features.shape[-1]

    def per_rec(ll_i, m_i, f_i, eta_i, c_i):
        return jax.vmap(lambda k: _flip_log_ratio_one(ll_i, m_i, f_i, eta_i, k, st.log_b,
                                                      st.log1m_b, c_i)[0])(jnp.arange(el))

    return jax.vmap(per_rec)(ll, mask, st.features, st.eta, cur)


def flip_log_ratios(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None = None,
                    feature_mask: ArrayLike | None = None) -> Array:
    """Log Metropolis-Hastings ratio of flipping each ``f_ik`` (Gibbs step 5): (N, L).

    ``log p(x_i | f_i^(k), theta, eta_i) - log p(x_i | f_i, theta, eta_i) + log(b_k / (1 -
    b_k))`` (switching on; the inverse prior odds when switching off), vectorised over
    recordings and candidates; ``-inf`` where the flip would leave no primitive. The sampler
    evaluates exactly this kernel for the candidate each recording proposes; the acceptance
    probability is ``min(1, exp(ratio))``.
    """
    st, o, m, fm = _prep(state, obs, mask, feature_mask, True)
    return _flip_ratios_jit(st, o, m, fm)


@jax.jit
def _birth_ratios_jit(st: BPHMMState, x: Array, mask: Array, fmask: Array, slots: Array,
                      mu_new: Array, v_new: Array, prior: BPHMMPrior, win_post: NIGPosterior,
                      win_ok: Array) -> Array:
    data = _Data(x, mask, fmask, win_post, win_ok)
    ll = _emissions(st.means, st.variances, x, fmask)
    lik = _loglik_all(ll, mask, st.features, st.eta)
    n = st.features.shape[0]
    m = st.features.sum(0)
    birth = m[slots] == 0
    death = (m[slots] == 1) & st.features[jnp.arange(n), slots]
    ratio = _birth_death_ratio(st, ll, data, lik, slots, birth, mu_new, v_new, prior)[0]
    return jnp.where(birth | death, ratio, jnp.nan)


def birth_death_log_ratios(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None,
                           slots: ArrayLike, means: ArrayLike, variances: ArrayLike, *,
                           prior: BPHMMPrior | None = None, birth_window: int = 20,
                           feature_mask: ArrayLike | None = None) -> Array:
    """Log MH ratio of the birth / death move (Gibbs step 6) of ``slots[i]`` in recording ``i``.

    A birth where no recording uses the slot (proposed emission ``(means[i], variances[i])``,
    (N, D) each), a death where recording ``i`` is its only user (the proposed values are then
    the prior redraw, which the ratio does not depend on); NaN where the move is neither.

    Returns:
        (N,) log acceptance ratios (``-inf`` where no primitive would be left).
    """
    st, o, m, fm = _prep(state, obs, mask, feature_mask, True)
    pr = _check_prior(BPHMMPrior() if prior is None else prior)
    width = checks.check_int(birth_window, "birth_window", 1)
    n, el = st.features.shape
    sl = np.asarray(slots) if checks.is_concrete(slots) else slots
    if np.shape(sl) != (n,):
        raise ValueError(f"slots must have shape (N,) = ({n},), got {np.shape(sl)}")
    if checks.is_concrete(sl) and (np.any(sl < 0) or np.any(sl >= el)):
        raise ValueError(f"slots must lie in [0, {el})")
    post, ok = _windows(jnp.asarray(o), jnp.asarray(m), width, pr)
    return _birth_ratios_jit(st, o, m, fm, jnp.asarray(sl, jnp.int32),
                             jnp.asarray(means, _float()), jnp.asarray(variances, _float()), pr,
                             post, ok)


def log_joint(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None = None,
              prior: BPHMMPrior | None = None, resample: tuple[str, ...] = ("gamma",),
              feature_mask: ArrayLike | None = None) -> Array:
    """The joint log-probability that :func:`fit` traces (module docstring), scalar."""
    st, o, m, fm = _prep(state, obs, mask, feature_mask, True)
    pr = _check_prior(BPHMMPrior() if prior is None else prior)
    lik = _marginal_jit(st, o, m, fm)
    return _log_joint(st, lik, pr, fm, tuple(sorted(set(resample))))


def _viterbi_one(ll: Array, mask: Array, init: Array, trans: Array, active: Array) -> Array:
    return core.viterbi_time_major(_masked_ll(ll, active)[:, None], mask[:, None], init,
                                   trans)[:, 0]


@jax.jit
def _training_states_jit(st: BPHMMState, x: Array, mask: Array, fmask: Array) -> Array:
    ll = _emissions(st.means, st.variances, x, fmask)

    def one(ll_i, m_i, f_i, eta_i):
        init, trans = recording_markov(f_i, eta_i)
        return _viterbi_one(ll_i, m_i, init, trans, f_i)

    return jax.vmap(one)(ll, mask, st.features, st.eta)


def training_states(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None = None,
                    feature_mask: ArrayLike | None = None) -> Array:
    """Viterbi path of each training recording over its own active primitives: (N, T) int32
    primitive slots (indices into the emission table), -1 at masked steps."""
    st, o, m, fm = _prep(state, obs, mask, feature_mask, True)
    return _training_states_jit(st, o, m, fm)


def population_markov(state: BPHMMState) -> tuple[Array, Array, Array]:
    """``(used (L,) bool, initial (L,), transition (L, L))`` for recordings outside the
    training set: the used primitives (active in at least one recording), the uniform initial
    distribution over them, and each row the average of the training recordings' transition
    rows (over the recordings that have the primitive), renormalised over the used primitives
    (rows of unused primitives: uniform over the used ones)."""
    f = state.features
    used = f.any(0)
    _, trans = jax.vmap(recording_markov)(f, state.eta)  # (N, L, L)
    w = f.astype(trans.dtype)[:, :, None]
    rows = (trans * w).sum(0) / jnp.maximum(w.sum(0), 1.0)
    rows = rows * used[None]
    tot = rows.sum(-1, keepdims=True)
    uni = used / jnp.maximum(used.sum(), 1)
    trans = jnp.where(tot > 0, rows / jnp.where(tot > 0, tot, 1.0), uni[None])
    return used, uni.astype(trans.dtype), trans


def _restrict(trans: Array, active: Array) -> tuple[Array, Array]:
    w = trans * active[None]
    tot = w.sum(-1, keepdims=True)
    uni = active / jnp.maximum(active.sum(), 1)
    return uni.astype(trans.dtype), jnp.where(tot > 0, w / jnp.where(tot > 0, tot, 1.0),
                                              uni[None])


@jax.jit
def _decode_jit(st: BPHMMState, x: Array, mask: Array, fmask: Array, min_fraction: Array
                ) -> tuple[Array, Array]:
    ll = _emissions(st.means, st.variances, x, fmask)
    used, init, trans = population_markov(st)
    el = used.shape[0]

    def one(ll_i, m_i):
        path = _viterbi_one(ll_i, m_i, init, trans, used)
        occ = jax.ops.segment_sum(m_i.astype(ll.dtype), jnp.where(path >= 0, path, el),
                                  el + 1)[:el]
        feat = used & (occ >= min_fraction * jnp.maximum(m_i.sum(), 1)) & (occ > 0)
        i2, t2 = _restrict(trans, feat)
        return path, _viterbi_one(ll_i, m_i, i2, t2, feat), feat

    p_all, p_feat, feats = jax.vmap(one)(ll, mask)
    return p_all, p_feat, feats


def decode(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None = None, *,
           method: str = "features", min_fraction: float = 0.01,
           feature_mask: ArrayLike | None = None, return_features: bool = False
           ) -> Array | tuple[Array, Array]:
    """Primitive sequences of new (held-out) recordings with a sample's primitives.

    Args:
        state: a :class:`BPHMMState` (e.g. :func:`select`); any N.
        obs: (N', T, D). mask: (N', T) or None.
        method: ``"all"`` -- Viterbi over all used primitives with :func:`population_markov`;
            ``"features"`` -- the primitives that the ``"all"`` path occupies for at least
            ``min_fraction`` of the recording's valid steps are its estimated features, and the
            path is decoded again over those only (transitions restricted and renormalised).
        return_features: also return the (N', L) bool estimated features (``"all"``: the used
            primitives that its path visits).

    Returns:
        (N', T) int32 primitive slots, -1 at masked steps (and the features if asked).
    """
    if method not in ("all", "features"):
        raise ValueError(f"method must be 'all' or 'features', got {method!r}")
    if not (0.0 <= float(min_fraction) <= 1.0):
        raise ValueError(f"min_fraction must lie in [0, 1], got {min_fraction!r}")
    st, o, m, fm = _prep(state, obs, mask, feature_mask, False)
    p_all, p_feat, feats = _decode_jit(st, o, m, fm, jnp.asarray(min_fraction, _float()))
    if method == "all":
        el = st.log_b.shape[-1]
        feats = jax.vmap(lambda p: jnp.zeros(el, bool).at[jnp.where(p >= 0, p, el)].set(
            True, mode="drop"))(p_all)
        path = p_all
    else:
        path = p_feat
    return (path, feats) if return_features else path
