"""Full-covariance Gaussian emissions of the BP-HMM with a Normal-Inverse-Wishart prior.

Thesis Sec 3.4.2: every primitive ``k`` emits ``x_it ~ N(mu_k, Sigma_k)``. The thesis ran
NPBayesHMM, whose default Gaussian emission has a full covariance under a
Normal-Inverse-Wishart prior with ``mu0 = 0``, ``precMu = 1``, ``nu = max(3, D + 2)`` and scale
``Scoef * I``, ``Scoef = 1``. This module is that family (``emission="full"``,
:data:`hrcjax.hmm.bphmm.emissions.FULL`); its prior comes from the fields of
:class:`~hrcjax.hmm.bphmm.model.BPHMMPrior`:

* ``Sigma ~ IW(nu0, Psi0)`` (SciPy's ``invwishart(df=nu0, scale=Psi0)``) with
  ``nu0 = 2 a0 + D - 1`` and ``Psi0 = 2 b0 I_D``; ``mu | Sigma ~ N(mu0 1, Sigma / kappa0)``.
  One diagonal entry of ``IW(nu0, Psi0)`` is ``InvGamma(a0, b0)``, the per-channel prior of the
  diagonal family, and :data:`~hrcjax.hmm.bphmm.model.NPBAYESHMM_PRIOR` (``a0 = 1.5``,
  ``b0 = 0.5``, ``kappa0 = 1``) gives NPBayesHMM's ``nu0 = D + 2``, ``Psi0 = I``.

Channel mask ``fmask`` (D,) bool (may be traced): the posteriors and draws live on all D
channels, with the data of the channels that are off taken as zero. The kept block of
``IW(nu, Psi)`` is ``IW(nu - D_off, Psi_kept)``, the same Normal-Inverse-Wishart law the kept
channels alone would have, so the kept block of a draw has the right law;
:func:`log_density`, :func:`log_marginal` and :func:`emission_logliks` are those of the kept
channels only (dimension ``D_on``, degrees of freedom ``nu - D_off``).

Shapes: ``means`` (..., D), ``covs`` (..., D, D); a :class:`NIWPosterior` has batch shape
(...). Draws are loop-free (Bartlett decomposition with the Gamma draws of
:mod:`hrcjax.hmm.bphmm.conjugate`).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.scipy.special import gammaln, ndtri

from hrcjax.hmm import checks
from hrcjax.hmm.bphmm.conjugate import _GAMMA_TRIES, _log_gamma_from_uniforms, uniforms
from hrcjax.hmm.bphmm.model import Array, BPHMMPrior, EmissionStats

__all__ = [
    "NIWPosterior",
    "stats_by_label",
    "stats_weighted",
    "posterior",
    "prior_params",
    "sample",
    "log_density",
    "log_marginal",
    "emission_logliks",
]

_LOG2PI = float(np.log(2.0 * np.pi))
_LOGPI = float(np.log(np.pi))
_LOG2 = float(np.log(2.0))


class NIWPosterior(NamedTuple):
    """Normal-Inverse-Wishart parameters, batch shape (...): ``Sigma ~ IW(nu, psi)``,
    ``mu | Sigma ~ N(m, Sigma / k)``; ``m`` (..., D), ``k`` (...), ``nu`` (...),
    ``psi`` (..., D, D)."""

    m: Array
    k: Array
    nu: Array
    psi: Array


# --------------------------------------------------------------------------------------------
# sufficient statistics


def stats_by_label(x: Array, z: Array, num_primitives: int) -> EmissionStats:
    """Sufficient statistics of the steps assigned to each primitive (Gibbs step 2, Sec 3.4.2).

    Args:
        x: (N, T, D) observations. z: (N, T) int labels, ``-1`` at masked steps (ignored).
        num_primitives: L (static).

    Returns:
        :class:`~hrcjax.hmm.bphmm.model.EmissionStats`: count (L,), total (L, D) (sum of x),
        second (L, D, D) (sum of ``x x^T``).
    """
    d = x.shape[-1]
    zf = z.reshape(-1)
    idx = jnp.where(zf >= 0, zf, num_primitives)
    xf = x.reshape(-1, d)
    seg = lambda v: jax.ops.segment_sum(v, idx, num_primitives + 1)[:num_primitives]  # noqa
    return EmissionStats(seg(jnp.ones_like(zf, x.dtype)), seg(xf),
                         seg(xf[:, :, None] * xf[:, None, :]))


def stats_weighted(x: Array, w: Array) -> EmissionStats:
    """Weighted sufficient statistics: x (N, T, D), weights w (..., N, T) -> count (...),
    total (..., D), second (..., D, D) (Sec 3.4.2; e.g. soft assignments of a proposal)."""
    return EmissionStats(w.sum((-2, -1)), jnp.einsum("...nt,ntd->...d", w, x),
                         jnp.einsum("...nt,ntd,nte->...de", w, x, x))


# --------------------------------------------------------------------------------------------
# conjugate update and prior


def _mask2(fmask: Array) -> Array:
    fm = jnp.asarray(fmask, bool)
    return fm[:, None] & fm[None, :]


def _prior_nu(prior: BPHMMPrior, d: int) -> Array:
    return 2.0 * jnp.asarray(prior.a0) + (d - 1)


def prior_params(prior: BPHMMPrior, batch_shape: tuple[int, ...], d: int, fmask: Array
                 ) -> NIWPosterior:
    """The prior's parameters broadcast to ``batch_shape`` (Sec 3.4.2): ``m = mu0``,
    ``k = kappa0``, ``nu = 2 a0 + D - 1``, ``psi = 2 b0 I_D`` on all D channels (``fmask``
    (D,) is not needed: the kept block of this prior is the prior of the kept channels)."""
    del fmask
    f = checks.float_dtype()
    batch = tuple(batch_shape)
    full = lambda v, s: jnp.broadcast_to(jnp.asarray(v, f), s)  # noqa: E731
    psi = 2.0 * jnp.asarray(prior.b0, f) * jnp.eye(d, dtype=f)
    return NIWPosterior(full(prior.mu0, batch + (d,)), full(prior.kappa0, batch),
                        full(_prior_nu(prior, d), batch), full(psi, batch + (d, d)))


def posterior(stats: EmissionStats, prior: BPHMMPrior, fmask: Array) -> NIWPosterior:
    """Normal-Inverse-Wishart posterior from sufficient statistics (Gibbs step 2, Sec 3.4.2).

    ``k = k0 + n``, ``m = (k0 mu0 + S) / k``, ``nu = nu0 + n``, ``psi = Psi0 + Q + k0 mu0 mu0^T
    - k m m^T`` (symmetrised), with the statistics of the channels that ``fmask`` switches
    off taken as zero.

    Args:
        stats: :class:`~hrcjax.hmm.bphmm.model.EmissionStats`, count (...), total (..., D),
            second (..., D, D).
        prior: :class:`~hrcjax.hmm.bphmm.model.BPHMMPrior`. fmask: (D,) bool.

    Returns:
        :class:`NIWPosterior` with batch shape (...).
    """
    d = stats.total.shape[-1]
    fm = jnp.asarray(fmask, bool)
    n = jnp.asarray(stats.count)
    s = jnp.where(fm, stats.total, 0.0)
    q = jnp.where(_mask2(fm), stats.second, 0.0)
    k0 = jnp.asarray(prior.kappa0, s.dtype)
    mu0 = jnp.full((d,), prior.mu0, s.dtype)
    k = k0 + n
    km = k0 * mu0 + s
    m = km / k[..., None]
    psi = (2.0 * prior.b0 * jnp.eye(d, dtype=s.dtype) + q + k0 * jnp.outer(mu0, mu0)
           - km[..., :, None] * m[..., None, :])
    psi = 0.5 * (psi + jnp.swapaxes(psi, -1, -2))
    return NIWPosterior(m, k, _prior_nu(prior, d).astype(s.dtype) + n, psi)


# --------------------------------------------------------------------------------------------
# draws


def _cholesky(mat: Array) -> Array:
    """Lower Cholesky factor of symmetric positive definite ``mat`` (..., D, D), column by
    column in elementwise JAX operations (D is small). XLA:CPU's LAPACK kernels for batched
    Cholesky and triangular solves split a batch over the intra-op thread pool and wait for
    the parts; two of them running at once in a program's parallel branches can each hold a
    pool thread while waiting for the other's parts -- on a two-core machine a deadlock."""
    d = mat.shape[-1]
    tiny = jnp.finfo(mat.dtype).tiny
    low = jnp.zeros_like(mat)
    for j in range(d):
        s = mat[..., j, j] - jnp.sum(low[..., j, :j] ** 2, -1)
        ljj = jnp.sqrt(jnp.maximum(s, tiny))
        low = low.at[..., j, j].set(ljj)
        if j + 1 < d:
            below = mat[..., j + 1:, j] - jnp.einsum("...ik,...k->...i", low[..., j + 1:, :j],
                                                     low[..., j, :j])
            low = low.at[..., j + 1:, j].set(below / ljj[..., None])
    return low


def _solve_lower(low: Array, rhs: Array) -> Array:
    """``X`` with ``low @ X = rhs``: ``low`` (..., D, D) lower triangular, ``rhs`` (..., D, K);
    forward substitution in elementwise JAX operations (see :func:`_cholesky` for why)."""
    d = low.shape[-1]
    rows: list[Array] = []
    for i in range(d):
        r = rhs[..., i, :]
        if i:
            r = r - jnp.einsum("...k,...kj->...j", low[..., i, :i], jnp.stack(rows, -2))
        rows.append(r / low[..., i, i][..., None])
    return jnp.stack(rows, -2)


def sample(key: Array, post: NIWPosterior) -> tuple[Array, Array]:
    """``(means (..., D), covs (..., D, D))`` drawn from :class:`NIWPosterior` ``post``
    (Gibbs step 2, Sec 3.4.2).

    Bartlett decomposition: with ``psi = C C^T`` and ``A`` lower triangular, ``A_ii^2 ~
    chi^2(nu - i)`` (i = 0..D-1, as ``2 Gamma((nu - i) / 2)``) and ``A_ij ~ N(0, 1)`` below
    the diagonal, ``A A^T ~ W(nu, I)``, so ``Sigma = B B^T`` with ``B = C A^{-T}`` is
    ``IW(nu, psi)``; then ``mu = m + B e / sqrt(k)``, ``e ~ N(0, I)``. One uniform draw, no
    loop.
    """
    d = post.m.shape[-1]
    batch = post.m.shape[:-1]
    dt = post.m.dtype
    r = 2 * _GAMMA_TRIES + 1
    u = uniforms(key, (r + d + 1,) + batch + (d,), dt)
    shape = 0.5 * (post.nu[..., None] - jnp.arange(d, dtype=dt))        # (..., D)
    diag = jnp.sqrt(2.0 * jnp.exp(_log_gamma_from_uniforms(u[:r], shape)))
    e = ndtri(u[r:])                                                    # (D + 1, ..., D)
    lower = jnp.tril(jnp.moveaxis(e[:d], 0, -1), -1)                   # (..., D, D) [i, j]
    a = lower + diag[..., None] * jnp.eye(d, dtype=dt)
    c = _cholesky(post.psi)
    # B^T = A^{-1} C^T (A lower triangular)
    bt = _solve_lower(a, jnp.swapaxes(c, -1, -2))
    b = jnp.swapaxes(bt, -1, -2)
    cov = b @ bt
    cov = 0.5 * (cov + jnp.swapaxes(cov, -1, -2))
    mean = post.m + jnp.einsum("...ij,...j->...i", b, e[d]) / jnp.sqrt(post.k)[..., None]
    return mean, cov


# --------------------------------------------------------------------------------------------
# densities over the kept channels


def _embed(mat: Array, fmask: Array) -> Array:
    """``mat`` (..., D, D) on the kept block, the identity elsewhere."""
    d = mat.shape[-1]
    return jnp.where(_mask2(fmask), mat, jnp.eye(d, dtype=mat.dtype))


def _chol_logdet(mat: Array) -> tuple[Array, Array]:
    """Lower Cholesky factor of SPD ``mat`` (..., D, D) and ``log det`` (...)."""
    c = _cholesky(mat)
    return c, 2.0 * jnp.sum(jnp.log(jnp.diagonal(c, axis1=-2, axis2=-1)), -1)


def _mvgammaln(a: Array, p: Array, d: int) -> Array:
    """``log Gamma_p(a)`` for a traced dimension ``p <= d`` (``a`` (...), ``a > (p - 1) / 2``)."""
    j = jnp.arange(d, dtype=a.dtype)
    on = j < p
    arg = jnp.where(on, a[..., None] - 0.5 * j, 1.0)
    return 0.25 * p * (p - 1.0) * _LOGPI + jnp.sum(jnp.where(on, gammaln(arg), 0.0), -1)


def _counts(fmask: Array, dt: jnp.dtype) -> tuple[Array, Array]:
    """``(D_on, D_off)`` as floats."""
    fm = jnp.asarray(fmask, bool)
    on = jnp.sum(fm).astype(dt)
    return on, fm.shape[-1] - on


def log_density(means: Array, covs: Array, post: NIWPosterior, fmask: Array) -> Array:
    """Normal-Inverse-Wishart log density of ``(mu, Sigma)`` over the kept channels (Sec 3.4.2).

    The kept block of ``(mu, Sigma)`` under ``N(m, Sigma / k) IW(nu - D_off, psi_kept)``, the
    law of the kept block of ``post``; the other channels' parameters are ignored.

    Args:
        means: (..., D). covs: (..., D, D) symmetric positive definite on the kept block.
        post: :class:`NIWPosterior` with batch shape (...). fmask: (D,) bool.

    Returns:
        (...) log densities.
    """
    d = means.shape[-1]
    fm = jnp.asarray(fmask, bool)
    dt = means.dtype
    p, d_off = _counts(fm, dt)
    nu = post.nu - d_off
    c, logdet_s = _chol_logdet(_embed(covs, fm))
    _, logdet_psi = _chol_logdet(_embed(post.psi, fm))
    shape = jnp.broadcast_shapes(c.shape, post.psi.shape)
    c = jnp.broadcast_to(c, shape)
    # tr(psi Sigma^{-1}) = ||C^{-1} psi_kept C^{-T}|| via two triangular solves
    psi0 = jnp.broadcast_to(jnp.where(_mask2(fm), post.psi, 0.0), shape)
    y = _solve_lower(c, psi0)                                # C^-1 psi
    y = _solve_lower(c, jnp.swapaxes(y, -1, -2))
    trace = jnp.trace(y, axis1=-2, axis2=-1)
    diff = jnp.where(fm, means - post.m, 0.0)
    diff = jnp.broadcast_to(diff, shape[:-1])
    w = _solve_lower(c, diff[..., None])[..., 0]
    maha = jnp.sum(w * w, -1)
    log_iw = (0.5 * nu * logdet_psi - 0.5 * nu * p * _LOG2 - _mvgammaln(0.5 * nu, p, d)
              - 0.5 * (nu + p + 1.0) * logdet_s - 0.5 * trace)
    log_n = -0.5 * p * (_LOG2PI - jnp.log(post.k)) - 0.5 * logdet_s - 0.5 * post.k * maha
    return log_iw + log_n


def log_marginal(stats: EmissionStats, prior: BPHMMPrior, fmask: Array) -> Array:
    """Log marginal likelihood of the data summarised by ``stats`` under the
    Normal-Inverse-Wishart prior, over the kept channels (Sec 3.4.2; for split-merge moves).

    ``-n p / 2 log pi + log Gamma_p(nu_n / 2) - log Gamma_p(nu_0 / 2) + nu_0 / 2 log|Psi_0|
    - nu_n / 2 log|Psi_n| + p / 2 log(k_0 / k_n)`` on the kept block (``p = D_on``, degrees of
    freedom ``nu - D_off``).

    Args:
        stats: count (...), total (..., D), second (..., D, D) (counts may be fractional).
        prior: :class:`~hrcjax.hmm.bphmm.model.BPHMMPrior`. fmask: (D,) bool.

    Returns:
        (...) log marginal likelihoods.
    """
    d = stats.total.shape[-1]
    fm = jnp.asarray(fmask, bool)
    post = posterior(stats, prior, fm)
    dt = post.psi.dtype
    p, d_off = _counts(fm, dt)
    nu_n = post.nu - d_off
    nu_0 = _prior_nu(prior, d).astype(dt) - d_off
    _, logdet_n = _chol_logdet(_embed(post.psi, fm))
    logdet_0 = p * jnp.log(2.0 * jnp.asarray(prior.b0, dt))
    n = jnp.asarray(stats.count, dt)
    return (-0.5 * n * p * _LOGPI + _mvgammaln(0.5 * nu_n, p, d)
            - _mvgammaln(jnp.broadcast_to(0.5 * nu_0, nu_n.shape), p, d)
            + 0.5 * nu_0 * logdet_0 - 0.5 * nu_n * logdet_n
            + 0.5 * p * (jnp.log(jnp.asarray(prior.kappa0, dt)) - jnp.log(post.k)))


def emission_logliks(means: Array, covs: Array, x: Array, fmask: Array) -> Array:
    """Full-covariance Gaussian log-likelihoods over the kept channels (Sec 3.4.2).

    Whitened by the Cholesky factor ``C_l`` of each covariance: ``log N(x | mu_l, Sigma_l) =
    -1/2 |C_l^{-1} x - C_l^{-1} mu_l|^2 - sum log diag C_l - D_on / 2 log 2 pi``, the squared
    norm accumulated one whitened coordinate at a time (a scan of D matrix products
    (..., T, D) @ (D, L)), so no (..., T, L, D) array is formed. As fast as expanding the
    quadratic form into ``x x^T`` products on the CPU, and far more accurate in float32 for
    ill-conditioned covariances.

    Args:
        means: (L, D). covs: (L, D, D) (positive definite on the kept block).
        x: (..., T, D) observations. fmask: (D,) bool.

    Returns:
        (..., T, L) log-likelihoods.
    """
    el, d = means.shape
    fm = jnp.asarray(fmask, bool)
    dt = means.dtype
    c, logdet = _chol_logdet(_embed(covs, fm))
    eye = jnp.broadcast_to(jnp.eye(d, dtype=dt), (el, d, d))
    inv = _solve_lower(c, eye)                                                 # (L, D, D)
    b = jnp.einsum("lij,lj->li", inv, jnp.where(fm, means, 0.0))             # (L, D)
    xm = jnp.where(fm, x, 0.0).astype(dt)

    def coordinate(acc: Array, row: tuple[Array, Array]) -> tuple[Array, None]:
        w, bk = row                                                            # (L, D), (L,)
        y = xm @ w.T - bk
        return acc + y * y, None

    sq, _ = lax.scan(coordinate, jnp.zeros(x.shape[:-1] + (el,), dt),
                     (jnp.swapaxes(inv, 0, 1), b.T))
    p, _ = _counts(fm, dt)
    return -0.5 * sq - 0.5 * logdet - 0.5 * p * _LOG2PI
