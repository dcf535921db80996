"""Random draws and conjugate pieces of the BP-HMM's Gibbs sampler (thesis Sec 3.4.2).

Loop-free Gamma / Beta draws in log space (Marsaglia-Tsang with vectorised tries, so tiny
shapes do not underflow and no rejection ``while_loop`` is compiled), inverse-CDF index draws,
the Normal-Inverse-Gamma emission posterior and its draws and densities (Gibbs step 2), the
Dirichlet conditional of a recording's transition weights (step 3) and the Beta draw of the
inclusion probabilities (step 4).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import gammaln, ndtri

from hrcjax.hmm import checks
from hrcjax.hmm.bphmm.model import Array, BPHMMPrior, NIGPosterior

__all__ = [
    "uniforms",
    "log_gamma_draw",
    "gamma_draw",
    "cdf_index",
    "betaln",
    "emission_posterior",
    "prior_nig",
    "nig_sample",
    "nig_logpdf",
    "log_prior_theta",
    "primitive_stats",
    "sample_emissions",
    "transition_posterior",
    "sample_transitions",
    "sample_log_beta",
]

_LOG2PI = float(np.log(2.0 * np.pi))
_float = checks.float_dtype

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


def uniforms(key: Array, shape: tuple[int, ...], dtype: Any) -> Array:
    """Uniforms in (0, 1) (never exactly 0 or 1)."""
    eps = jnp.finfo(dtype).eps
    return jax.random.uniform(key, shape, dtype, minval=eps, maxval=1.0 - eps)


def log_gamma_draw(key: Array, a: Array) -> Array:
    """``log g`` with ``g ~ Gamma(a, 1)`` elementwise (``_log_gamma_from_uniforms``)."""
    a = jnp.asarray(a)
    a = a.astype(a.dtype if jnp.issubdtype(a.dtype, jnp.floating) else _float())
    return _log_gamma_from_uniforms(uniforms(key, (2 * _GAMMA_TRIES + 1,) + a.shape, a.dtype),
                                    a)


def gamma_draw(key: Array, a: Array) -> Array:
    """``g ~ Gamma(a, 1)`` elementwise (:func:`log_gamma_draw`)."""
    return jnp.exp(log_gamma_draw(key, a))


def cdf_index(c: Array, u: Array) -> Array:
    """Index drawn from unnormalised cumulative weights ``c`` (last axis) with uniform ``u``:
    the first ``j`` with ``c_j > u c_last`` (zero-weight entries are never drawn)."""
    n = c.shape[-1]
    return jnp.minimum(jnp.sum(c <= u[..., None] * c[..., -1:], -1), n - 1).astype(jnp.int32)


def betaln(a: Array, b: Array) -> Array:
    """``log B(a, b)`` from three ``gammaln`` s (``jax.scipy.special.betaln`` is accurate for
    huge arguments too, but compiles to a much larger graph)."""
    return gammaln(a) + gammaln(b) - gammaln(a + b)


# --------------------------------------------------------------------------------------------
# conjugate posteriors and Gibbs draws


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


def prior_nig(prior: BPHMMPrior, shape: tuple[int, ...]) -> NIGPosterior:
    """The prior's NIG parameters broadcast to ``shape`` (fields ``shape``, default float)."""
    f = _float()
    full = lambda v: jnp.full(shape, v, f)  # noqa: E731
    return NIGPosterior(full(prior.mu0), full(prior.kappa0), full(prior.a0), full(prior.b0))


def nig_sample(key: Array, p: NIGPosterior) -> tuple[Array, Array]:
    """``(mu, v)`` drawn from NIG parameters (elementwise)."""
    r = 2 * _GAMMA_TRIES + 1
    u = uniforms(key, (r + 1,) + p.a.shape, p.a.dtype)
    log_g = _log_gamma_from_uniforms(u[:r], p.a)
    v = p.b * jnp.exp(-log_g)
    mu = p.m + jnp.sqrt(v / p.k) * ndtri(u[r])
    return mu, v


def nig_logpdf(mu: Array, v: Array, p: NIGPosterior) -> Array:
    """Elementwise log density of ``(mu, v)`` under NIG parameters."""
    return (-0.5 * (_LOG2PI + jnp.log(v / p.k)) - 0.5 * p.k * (mu - p.m) ** 2 / v
            + p.a * jnp.log(p.b) - gammaln(p.a) - (p.a + 1.0) * jnp.log(v) - p.b / v)


def primitive_stats(x: Array, z: Array, num_primitives: int) -> tuple[Array, Array, Array]:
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
    return nig_sample(key, emission_posterior(counts, sums, sumsq, prior))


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
    both = gamma_draw(key, jnp.concatenate([shape, jnp.maximum(scale_shape, tiny)[:, None]],
                                           -1))
    g, s = both[:, :-1], both[:, -1:]
    act = features[None, :]
    gsum = jnp.sum(jnp.where(act, g, 0.0), -1, keepdims=True)
    return jnp.where(act, s * g / jnp.maximum(gsum, jnp.finfo(g.dtype).tiny), g)


def sample_log_beta(key: Array, a: Array, b: Array) -> tuple[Array, Array]:
    """``(log x, log(1 - x))`` with ``x ~ Beta(a, b)``, stable for tiny ``a``."""
    a, b = jnp.broadcast_arrays(jnp.asarray(a, _float()), jnp.asarray(b, _float()))
    la, lb = log_gamma_draw(key, jnp.stack([a, b]))
    tot = jnp.logaddexp(la, lb)
    return la - tot, lb - tot


def log_prior_theta(mu: Array, v: Array, prior: BPHMMPrior, fmask: Array) -> Array:
    """Prior log density of emission parameters ``mu, v`` (..., D) over the channels of
    ``fmask`` (D,): (...,)."""
    p = prior_nig(prior, mu.shape)
    return jnp.sum(jnp.where(fmask, nig_logpdf(mu, v, p), 0.0), -1)
