"""Hyperparameter moves and the joint log-probability of the BP-HMM (thesis Sec 3.4.2).

Gibbs step 7 (:func:`hyper_step`): random-walk Metropolis-Hastings on the logarithm of the
beta-process mass ``gamma``, its concentration ``beta`` and the sticky ``kappa``, under Gamma
priors. :func:`log_joint_from_likelihoods` is the joint log-probability the sampler traces and
its MAP state maximises (``b`` integrated out, ``z`` marginalised).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax
from jax.scipy.special import gammaln, ndtri

from hrcjax.hmm.bphmm.conjugate import betaln, uniforms
from hrcjax.hmm.bphmm.emissions import family as emission_family
from hrcjax.hmm.bphmm.ffbs import recording_markov
from hrcjax.hmm.bphmm.model import Array, BPHMMPrior, BPHMMState
from hrcjax.hmm.bphmm.toolbox import ibp_log_prob

__all__ = ["hyper_step", "log_joint_from_likelihoods"]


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
    u = uniforms(key, (max(steps, 1), 2), x.dtype)

    def body(i, x):
        y = x * jnp.exp(0.5 * ndtri(u[i, 0]))
        r = target(y) + jnp.log(y) - target(x) - jnp.log(x)
        return jnp.where(jnp.log(u[i, 1]) < r, y, x)

    return lax.fori_loop(0, steps, body, x)


def hyper_step(key: Array, st: BPHMMState, prior: BPHMMPrior, resample: tuple[str, ...],
               steps: int, moves: str = "truncated") -> BPHMMState:
    """Gibbs step 7: ``steps`` random-walk MH steps on the log of each hyperparameter named in
    ``resample`` (gamma, beta: target ``Gamma prior x p(b | gamma, beta)`` for the truncated
    move set, ``Gamma prior x p(F | gamma, beta)`` with ``b`` integrated out
    (:func:`hrcjax.hmm.bphmm.toolbox.ibp_log_prob`) for the toolbox's; kappa: ``Gamma prior x
    p(eta | alpha, kappa)``); the others are left as they are."""
    kg, kb, kk = jax.random.split(key, 3)
    if moves == "toolbox":
        def p_bp(g, b):
            return ibp_log_prob(st.features, g, b)
    else:
        def p_bp(g, b):
            return _log_p_b(st.log_b, st.log1m_b, g, b)
    if "gamma" in resample:
        g = _mh_log_scale(kg, st.gamma, lambda g: _log_gamma_prior(
            g, prior.gamma_shape, prior.gamma_rate) + p_bp(g, st.beta), steps)
        st = st._replace(gamma=g)
    if "beta" in resample:
        b = _mh_log_scale(kb, st.beta, lambda b: _log_gamma_prior(
            b, prior.beta_shape, prior.beta_rate) + p_bp(st.gamma, b), steps)
        st = st._replace(beta=b)
    if "kappa" in resample:
        k = _mh_log_scale(kk, st.kappa, lambda k: _log_gamma_prior(
            k, prior.kappa_shape, prior.kappa_rate) + _log_p_eta_kappa(st.eta, prior.alpha, k),
            steps)
        st = st._replace(kappa=k)
    return st


def log_joint_from_likelihoods(st: BPHMMState, lik: Array, prior: BPHMMPrior, fmask: Array,
                               resample: tuple[str, ...], moves: str = "truncated") -> Array:
    """The joint log-probability of ``st`` (:func:`hrcjax.hmm.bphmm.log_joint`) given its
    recordings' marginal log-likelihoods ``lik`` (N,): scalar. ``moves``: the model of the
    move set -- the truncated beta process, or the untruncated one of the toolbox's moves."""
    f = st.features
    used = f.any(0)
    lj = lik.sum()
    # log p(F | gamma, beta) with b integrated out (the sampled b_k of unused slots are tiny
    # and their Beta densities would swamp the trace)
    n, el = f.shape
    if moves == "toolbox":
        lj += ibp_log_prob(f, st.gamma, st.beta)
    else:
        m = f.sum(0).astype(lik.dtype)
        a = st.gamma * st.beta / el
        lj += jnp.sum(betaln(a + m, st.beta + n - m) - betaln(a, st.beta))
    fam = emission_family("full" if st.variances.ndim == 3 else "diag")
    d = st.means.shape[-1]
    lp = fam.log_density(st.means, st.variances, fam.prior_params(prior, (el,), d, fmask), fmask)
    lj += jnp.sum(jnp.where(used, lp, 0.0))
    # Dirichlet densities of the active transition rows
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
