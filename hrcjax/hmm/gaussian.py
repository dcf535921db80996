"""Gaussian-emission hidden Markov model (diagonal covariances) for motion primitives (Ch 3).

The thesis learns motion primitives from the z-normalised hand and object signals with a
BP-HMM (Sec 3.4.2); the baseline here is a finite HMM with K states whose emissions are
Gaussians with diagonal covariances, ``p(y_t | H_t = k) = prod_d N(y_td; mu_kd, v_kd)``. It
plugs its emissions into the emission-agnostic engine :mod:`hrcjax.hmm.core` (one scaled
forward-backward, one Viterbi, one EM driver and fit-result type) and uses the input checks of
:mod:`hrcjax.hmm.checks`, exactly like :mod:`hrcjax.hmm.bernoulli`; this module only adds the
Gaussian log-likelihoods (three matrix products), the Gaussian M-step with a variance floor and
a k-means++ initialisation.

Shapes: N sequences, T steps, D channels, K states. ``obs`` (N, T, D) float, ``mask`` (N, T)
bool with a prefix of valid steps per row (None: all valid); observations at masked steps are
ignored (any value, NaN included). An optional ``feature_mask`` (D,) bool switches channels
off: their factor is left out of the likelihood (this lets signal groups with different
channel counts share one compiled, vmapped fit, :func:`fit_em_groups`).

Every public function works eagerly and under ``jit``/``vmap``: concrete inputs are validated on
the host (``ValueError`` naming the argument and the bad sequence/step/feature), traced ones only
by shape; the kernels are module-level ``jax.jit`` functions of pure functions.

EM (Baum-Welch): E-step :func:`hrcjax.hmm.core.posterior_stats_time_major`; M-step
``mu_k = sum_t g_tk y_t / sum_t g_tk``, ``v_k = max(sum_t g_tk (y_t - mu_k)^2 / sum_t g_tk,
var_floor)`` and the Markov update of :func:`hrcjax.hmm.core.markov_m_step` (optional Dirichlet
pseudo-counts, e.g. a sticky diagonal). The floored variance is the exact maximiser of the
expected complete log-likelihood under the constraint ``v >= var_floor`` (the objective is
unimodal in ``v``), so the objective -- log-likelihood plus the Dirichlet log prior -- never
decreases. A state that receives no responsibility keeps its previous parameters.

Precision: the default float type (float32; float64 inside ``jax.enable_x64(True)``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from hrcjax.hmm import checks, core
from hrcjax.hmm.core import FitResult

Array = jax.Array
ArrayLike = Any

__all__ = [
    "GaussianHMMParams",
    "GaussianFitResult",
    "emission_log_likelihoods",
    "log_likelihood",
    "posteriors",
    "viterbi",
    "decode",
    "kmeans_init",
    "fit_em",
    "fit_em_groups",
    "viterbi_groups",
    "sample",
]

_LOG2PI = float(np.log(2.0 * np.pi))


_float = checks.float_dtype

#: The fit-result type shared with the Bernoulli model (:class:`hrcjax.hmm.core.FitResult`);
#: here ``params`` / ``all_params`` are :class:`GaussianHMMParams`.
GaussianFitResult = FitResult


class GaussianHMMParams(NamedTuple):
    """Parameters of a diagonal-Gaussian HMM (a pytree).

    Attributes:
        initial: (K,) ``P(H_1 = k)``.
        transition: (K, K) row-stochastic, ``transition[i, j] = P(H_{t+1} = j | H_t = i)``.
        means: (K, D) emission means.
        variances: (K, D) emission variances (> 0).

    Use :meth:`create` to validate; the bare constructor does no checks (for traced code).
    """

    initial: Array
    transition: Array
    means: Array
    variances: Array

    @property
    def num_states(self) -> int:
        """K."""
        return int(self.initial.shape[-1])

    @property
    def num_features(self) -> int:
        """D."""
        return int(self.means.shape[-1])

    @classmethod
    def create(cls, initial: ArrayLike, transition: ArrayLike, means: ArrayLike,
               variances: ArrayLike, atol: float = 1e-4) -> GaussianHMMParams:
        """Validated constructor (jit-safe: traced arguments get shape checks only).

        Raises:
            ValueError: wrong shapes, NaN/inf, probabilities outside [0, 1], rows not summing
                to 1, or non-positive variances.
        """
        init, trans = checks.check_markov(initial, transition, atol)
        k = init.shape[0]
        mu = checks.check_matrix(means, "means", k)
        var = checks.check_matrix(variances, "variances", k, mu.shape[1])
        if checks.is_concrete(var) and np.any(var <= 0):
            raise ValueError("variances must be > 0")
        f = _float()
        return cls(*(jnp.asarray(x, f) for x in (init, trans, mu, var)))


# --------------------------------------------------------------------------------------------
# validation


def _check_obs(obs: ArrayLike, mask: ArrayLike | None, name: str = "obs"
               ) -> tuple[Array, Array]:
    return checks.check_obs(obs, mask, binary=False, name=name)


def _check_params(params: GaussianHMMParams, d: int) -> GaussianHMMParams:
    if not isinstance(params, GaussianHMMParams):
        raise ValueError("params must be a GaussianHMMParams")
    k = params.initial.shape[-1]
    if params.transition.shape != (k, k) or params.means.shape != (k, d) or (
            params.variances.shape != (k, d)):
        raise ValueError(
            f"parameter shapes {params.initial.shape}, {params.transition.shape}, "
            f"{params.means.shape}, {params.variances.shape} do not match K={k}, D={d}"
        )
    return GaussianHMMParams(*(jnp.asarray(x, _float()) for x in params))


def _check_fmask(feature_mask: ArrayLike | None, d: int, name: str = "feature_mask") -> Array:
    if feature_mask is None:
        return np.ones((d,), bool)
    if np.shape(feature_mask) != (d,):
        raise ValueError(f"{name} must have shape (D,) = ({d},), got {np.shape(feature_mask)}")
    if not checks.is_concrete(feature_mask):
        return feature_mask.astype(bool)
    f = np.asarray(feature_mask).astype(bool)
    if not f.any():
        raise ValueError(f"{name} switches every channel off")
    return f


# --------------------------------------------------------------------------------------------
# kernels


def emission_log_likelihoods(means: Array, variances: Array, obs: Array,
                             feature_mask: Array | None = None) -> Array:
    """Diagonal-Gaussian ``log p(y | H = k)`` as three matrix products.

    ``-1/2 sum_d [log(2 pi v_kd) + (y_d - mu_kd)^2 / v_kd]`` =
    ``-1/2 [y^2 @ (1/v).T - 2 y @ (mu/v).T + sum_d (mu^2/v + log 2 pi v)]``.

    Args:
        means, variances: (K, D). obs: (..., D). feature_mask: optional (D,) bool.

    Returns:
        (..., K) log-likelihoods.
    """
    w = jnp.ones(means.shape[-1], means.dtype) if feature_mask is None else (
        feature_mask.astype(means.dtype))
    prec = w / variances  # (K, D)
    const = jnp.sum(w * (means * means / variances + jnp.log(variances) + _LOG2PI), -1)
    return -0.5 * ((obs * obs) @ prec.T - 2.0 * obs @ (means * prec).T + const)


def _ll(p: GaussianHMMParams, obs: Array, fmask: Array) -> Array:
    return emission_log_likelihoods(p.means, p.variances, obs, fmask)


def _forward_impl(p: GaussianHMMParams, obs: Array, mask: Array, fmask: Array
                  ) -> tuple[Array, Array]:
    return core.forward_filter(_ll(p, obs, fmask), mask, p.initial, p.transition)


def _fb_impl(p: GaussianHMMParams, obs: Array, mask: Array, fmask: Array
             ) -> core.ForwardBackwardResult:
    return core.forward_backward(_ll(p, obs, fmask), mask, p.initial, p.transition)


def _viterbi_core(p: GaussianHMMParams, obs: Array, mask: Array, fmask: Array) -> Array:
    """Max-product decoding (:func:`hrcjax.hmm.core.viterbi`) of the Gaussian emissions."""
    return core.viterbi(_ll(p, obs, fmask), mask, p.initial, p.transition)


_forward_jit = jax.jit(_forward_impl)
_fb_jit = jax.jit(_fb_impl)
_viterbi_jit = jax.jit(_viterbi_core)


def log_likelihood(params: GaussianHMMParams, obs: ArrayLike, mask: ArrayLike | None = None,
                   feature_mask: ArrayLike | None = None) -> Array:
    """``log p(y_1..y_{L_n})`` of each sequence: (N,) (obs (N, T, D), mask (N, T) or None)."""
    o, m = _check_obs(obs, mask)
    p = _check_params(params, o.shape[-1])
    return _forward_jit(p, o, m, _check_fmask(feature_mask, o.shape[-1]))[0]


def posteriors(params: GaussianHMMParams, obs: ArrayLike, mask: ArrayLike | None = None,
               feature_mask: ArrayLike | None = None) -> core.ForwardBackwardResult:
    """Log-likelihoods (N,), filtered and smoothed posteriors (N, T, K) (zeros at masked)."""
    o, m = _check_obs(obs, mask)
    p = _check_params(params, o.shape[-1])
    return _fb_jit(p, o, m, _check_fmask(feature_mask, o.shape[-1]))


def viterbi(params: GaussianHMMParams, obs: ArrayLike, mask: ArrayLike | None = None,
            feature_mask: ArrayLike | None = None) -> Array:
    """Most likely state path of each sequence: (N, T) int32, -1 at masked steps."""
    o, m = _check_obs(obs, mask)
    p = _check_params(params, o.shape[-1])
    return _viterbi_jit(p, o, m, _check_fmask(feature_mask, o.shape[-1]))


def decode(params: GaussianHMMParams, obs: ArrayLike, mask: ArrayLike | None = None,
           method: str = "viterbi", feature_mask: ArrayLike | None = None) -> Array:
    """Primitive (state) sequence of held-out trials with trained parameters (Sec 3.4.2).

    Args:
        method: ``"viterbi"`` (joint MAP path) or ``"posterior"`` (per-step argmax of the
            smoothed posterior).

    Returns:
        (N, T) int32 state indices, -1 at masked steps.
    """
    if method == "viterbi":
        return viterbi(params, obs, mask, feature_mask)
    if method == "posterior":
        o, m = _check_obs(obs, mask)
        g = posteriors(params, o, m, feature_mask).smoothed
        return jnp.where(m, jnp.argmax(g, -1), -1).astype(jnp.int32)
    raise ValueError(f"method must be 'viterbi' or 'posterior', got {method!r}")


# --------------------------------------------------------------------------------------------
# initialisation and EM


def _kmeans_core(key: Array, obs: Array, mask: Array, fmask: Array, num_states: int,
                 num_points: int, num_iters: int, self_transition: float, var_floor: Array
                 ) -> GaussianHMMParams:
    """k-means++ seeding + Lloyd iterations on a random subsample of valid steps."""
    n, t, d = obs.shape
    k = num_states
    flat = obs.reshape(-1, d)
    p_valid = mask.reshape(-1).astype(flat.dtype)
    k_pts, k_first, k_rest = jax.random.split(key, 3)
    # uniform draws over the valid steps by inverse CDF (no (S, N*T) Gumbel array)
    cdf = jnp.cumsum(p_valid)
    u = jax.random.uniform(k_pts, (num_points,), cdf.dtype) * cdf[-1]
    idx = jnp.minimum(jnp.searchsorted(cdf, u, side="right"), cdf.shape[0] - 1)
    x = flat[idx]  # (S, D)
    w = fmask.astype(x.dtype)

    def d2(c):  # (S, K) squared distances over active channels
        return jnp.sum(w * (x[:, None, :] - c[None]) ** 2, -1)

    centers = jnp.zeros((k, d), x.dtype).at[0].set(x[jax.random.randint(k_first, (), 0,
                                                                         num_points)])
    gumbel = jax.random.gumbel(k_rest, (k, num_points), x.dtype)

    def seed(i, c):
        dist = jnp.where(jnp.arange(k)[None] < i, d2(c), jnp.inf).min(1)
        j = jnp.argmax(jnp.log(jnp.maximum(dist, 1e-30)) + gumbel[i])
        return c.at[i].set(x[j])

    centers = lax.fori_loop(1, k, seed, centers)

    def lloyd(_, c):
        z = jax.nn.one_hot(jnp.argmin(d2(c), 1), k, dtype=x.dtype)  # (S, K)
        cnt = z.sum(0)
        new = (z.T @ x) / jnp.maximum(cnt, 1.0)[:, None]
        return jnp.where(cnt[:, None] > 0, new, c)

    centers = lax.fori_loop(0, num_iters, lloyd, centers)
    z = jax.nn.one_hot(jnp.argmin(d2(centers), 1), k, dtype=x.dtype)
    cnt = jnp.maximum(z.sum(0), 1.0)[:, None]
    var = (z.T @ (x * x)) / cnt - centers**2
    gvar = jnp.var(x, 0)
    var = jnp.where(z.sum(0)[:, None] > 1, jnp.maximum(var, var_floor), gvar[None])
    var = jnp.where(fmask[None], var, 1.0)
    centers = jnp.where(fmask[None], centers, 0.0)
    off = (1.0 - self_transition) / max(k - 1, 1)
    trans = jnp.full((k, k), off, x.dtype) + (self_transition - off) * jnp.eye(k, dtype=x.dtype)
    if k == 1:
        trans = jnp.ones((1, 1), x.dtype)
    initial = jnp.full((k,), 1.0 / k, x.dtype)
    return GaussianHMMParams(initial, trans, centers, jnp.maximum(var, var_floor))


def _fit_core(keys: Array, obs: Array, mask: Array, fmask: Array, tol: Array, var_floor: Array,
              pseudo: tuple[Array, Array], num_states: int, num_iters: int, num_points: int,
              kmeans_iters: int, self_transition: float) -> GaussianFitResult:
    """EM with R restarts (keys (R,)) for one model; obs (N, T, D) zero at masked steps; tol
    per valid step (-inf: no early stop)."""
    k, d = num_states, obs.shape[-1]
    init = jax.vmap(lambda kk: _kmeans_core(kk, obs, mask, fmask, k, num_points, kmeans_iters,
                                            self_transition, var_floor))(keys)
    obs_tm = jnp.swapaxes(obs, 0, 1)
    mask_tm = jnp.swapaxes(mask, 0, 1)
    x = obs_tm.reshape(-1, d)
    x2 = x * x
    a_init, a_trans = pseudo

    def e_step(p):
        st = core.posterior_stats_time_major(_ll(p, obs_tm, fmask), mask_tm, p.initial,
                                             p.transition)
        obj = st.log_likelihood.sum() + core.markov_log_prior(p.initial, p.transition, a_init,
                                                              a_trans)
        return obj, st

    def m_step(st, p):
        initial, transition = core.markov_m_step(st.initial_counts, st.transition_counts,
                                                 p.initial, p.transition, a_init, a_trans)
        g = st.smoothed.reshape(-1, k)
        nk = g.sum(0)[:, None]
        ok = nk > 1e-8
        safe = jnp.where(ok, nk, 1.0)
        mu = (g.T @ x) / safe
        var = (g.T @ x2) / safe - mu * mu
        var = jnp.maximum(var, var_floor)
        mu = jnp.where(ok & fmask[None], mu, p.means)
        var = jnp.where(ok & fmask[None], var, p.variances)
        return GaussianHMMParams(initial, transition, mu, var)

    tol_total = core.em_tolerance(tol, mask)
    trace = jax.vmap(lambda p0: core.em_loop(e_step, m_step, p0, num_iters, tol_total))(init)
    return core.best_of_restarts(trace)


# Static: the sizes (K, iterations, k-means subsample) and the Python float used to build the
# starting transition matrix.
_STATIC = ("num_states", "num_iters", "num_points", "kmeans_iters", "self_transition")
_fit_jit = jax.jit(_fit_core, static_argnames=_STATIC)
_fit_groups_jit = jax.jit(
    jax.vmap(_fit_core, in_axes=(0, 0, 0, 0, None, None, None, None, None, None, None, None)),
    static_argnums=(7, 8, 9, 10, 11),
)
_kmeans_jit = jax.jit(_kmeans_core, static_argnames=("num_states", "num_points", "num_iters",
                                                      "self_transition"))


def kmeans_init(key: Array, obs: ArrayLike, mask: ArrayLike | None, num_states: int, *,
                num_points: int = 4096, num_iters: int = 10, self_transition: float = 0.9,
                var_floor: float = 1e-3, feature_mask: ArrayLike | None = None
                ) -> GaussianHMMParams:
    """Starting parameters: k-means++ + Lloyd on ``num_points`` random valid steps.

    Means are the cluster centres, variances the within-cluster variances (floored), the
    initial distribution uniform and the transition matrix ``self_transition`` on the
    diagonal, the rest spread uniformly.
    """
    o, m = _check_obs(obs, mask)
    k, iters, pts, st = _check_fit_args(num_states, num_iters, num_points, self_transition,
                                        var_floor)
    return _kmeans_jit(key, o, m, _check_fmask(feature_mask, o.shape[-1]), k, pts, iters, st,
                       jnp.asarray(var_floor, _float()))


def _check_fit_args(num_states, num_iters, num_points, self_transition, var_floor
                    ) -> tuple[int, int, int, float]:
    """Static sizes (K, I, S) and ``self_transition``; ``var_floor`` checked when concrete."""
    k = checks.check_int(num_states, "num_states", 1)
    iters = checks.check_int(num_iters, "num_iters", 0)
    pts = checks.check_int(num_points, "num_points", 1)
    if pts < k:
        raise ValueError("num_points must be >= num_states")
    if not checks.is_concrete(self_transition) or not 0.0 <= self_transition <= 1.0:
        raise ValueError("self_transition must be a static float in [0, 1]")
    if checks.is_concrete(var_floor) and not var_floor > 0:
        raise ValueError("var_floor must be > 0")
    return k, iters, pts, float(self_transition)


def _fit_args(num_states, num_iters, tol, num_restarts, var_floor, initial_pseudocount,
              transition_pseudocount, num_points, kmeans_iters, self_transition):
    """Checked (pseudo, tol, var_floor) arrays and the static keyword arguments of the fit."""
    k, iters, pts, st = _check_fit_args(num_states, num_iters, num_points, self_transition,
                                        var_floor)
    r = checks.check_int(num_restarts, "num_restarts", 1)
    f = _float()
    pseudo = (checks.check_pseudocount(initial_pseudocount, (k,), "initial_pseudocount"),
              checks.check_pseudocount(transition_pseudocount, (k, k), "transition_pseudocount"))
    if tol is None:
        tol = -np.inf
    elif checks.is_concrete(tol) and np.isnan(tol):
        raise ValueError("tol must not be NaN")
    static = dict(num_states=k, num_iters=iters, num_points=pts,
                  kmeans_iters=checks.check_int(kmeans_iters, "kmeans_iters", 0),
                  self_transition=st)
    return pseudo, jnp.asarray(tol, f), jnp.asarray(var_floor, f), r, static


def fit_em(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike | None,
    num_states: int,
    *,
    num_iters: int = 50,
    tol: float | None = 1e-4,
    num_restarts: int = 1,
    var_floor: float = 1e-3,
    initial_pseudocount: ArrayLike = 0.0,
    transition_pseudocount: ArrayLike = 0.0,
    num_points: int = 4096,
    kmeans_iters: int = 10,
    self_transition: float = 0.9,
    feature_mask: ArrayLike | None = None,
) -> GaussianFitResult:
    """Baum-Welch EM for the diagonal-Gaussian HMM; restarts run together under vmap.

    Each restart starts from :func:`kmeans_init` with its own key and runs at most
    ``num_iters`` updates, stopping when the objective grows by less than ``tol`` per valid
    step (None: never stop early; the valid steps are counted inside the compiled graph, so a
    jitted call stops where an eager one does). The whole fit is one jitted call (static: K,
    I, the initialisation sizes and ``self_transition``; plus the shapes).

    Args:
        key: ``jax.random`` key. obs: (N, T, D). mask: (N, T) prefix mask or None.
        num_states: K. var_floor: lower bound of every variance (in squared data units; 1e-3
            suits z-normalised data). initial_pseudocount, transition_pseudocount: Dirichlet
            pseudo-counts (MAP; broadcastable to (K,) and (K, K)). feature_mask: (D,) bool.

    Returns:
        :class:`hrcjax.hmm.core.FitResult` (alias :data:`GaussianFitResult`) of
        :class:`GaussianHMMParams`.
    """
    o, m = _check_obs(obs, mask)
    fm = _check_fmask(feature_mask, o.shape[-1])
    pseudo, tol_a, vf, r, static = _fit_args(num_states, num_iters, tol, num_restarts,
                                             var_floor, initial_pseudocount,
                                             transition_pseudocount, num_points, kmeans_iters,
                                             self_transition)
    keys = jax.random.split(key, r)
    return _fit_jit(keys, o, m, fm, tol_a, vf, pseudo, **static)


def _check_groups(obs: ArrayLike, mask: ArrayLike, feature_mask: ArrayLike
                  ) -> tuple[Array, Array, Array]:
    """obs (G, N, T, D), mask (G, N, T) or (N, T), feature_mask (G, D), checked group by group
    (concrete) or by shape (traced); returns obs zeroed at masked steps, mask (G, N, T), fmask."""
    shape = tuple(np.shape(obs))
    if len(shape) != 4:
        raise ValueError(f"obs must have shape (G, N, T, D), got {shape}")
    g, d = shape[0], shape[-1]
    if np.ndim(mask) == 2:
        mask = (jnp if not checks.is_concrete(mask) else np).broadcast_to(mask, shape[:3])
    if np.shape(feature_mask) != (g, d):
        raise ValueError(f"feature_mask must have shape (G, D) = ({g}, {d}), got "
                         f"{np.shape(feature_mask)}")
    if checks.is_concrete(obs, mask, feature_mask):
        o, m, fm = np.asarray(obs), np.asarray(mask), np.asarray(feature_mask)
        checked = [_check_obs(o[i], m[i], name=f"obs[{i}]") for i in range(g)]
        fm = np.stack([_check_fmask(fm[i], d, f"feature_mask[{i}]") for i in range(g)])
        return np.stack([c[0] for c in checked]), np.stack([c[1] for c in checked]), fm
    if np.shape(mask) != shape[:3]:
        raise ValueError(f"mask must have shape (G, N, T) or (N, T), got {np.shape(mask)}")
    flat, m = _check_obs(jnp.reshape(obs, (-1, *shape[2:])), jnp.reshape(mask, (-1, shape[2])))
    return flat.reshape(shape), m.reshape(shape[:3]), jnp.asarray(feature_mask).astype(bool)


def fit_em_groups(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike,
    feature_mask: ArrayLike,
    num_states: int,
    *,
    num_iters: int = 50,
    tol: float | None = 1e-4,
    num_restarts: int = 1,
    var_floor: float = 1e-3,
    initial_pseudocount: ArrayLike = 0.0,
    transition_pseudocount: ArrayLike = 0.0,
    num_points: int = 4096,
    kmeans_iters: int = 10,
    self_transition: float = 0.9,
) -> GaussianFitResult:
    """G independent HMMs (one per signal group, e.g. RH, LH, Obj) in one vmapped call.

    Args:
        obs: (G, N, T, D) with unused channels of a group switched off by ``feature_mask``
            (G, D). mask: (G, N, T) or (N, T). Other arguments as :func:`fit_em` (shared; the
            tolerance is per valid step of each group's own mask).

    Returns:
        :class:`hrcjax.hmm.core.FitResult` whose every leaf has a leading G axis.
    """
    oo, mm, fm = _check_groups(obs, mask, feature_mask)
    pseudo, tol_a, vf, r, static = _fit_args(num_states, num_iters, tol, num_restarts,
                                             var_floor, initial_pseudocount,
                                             transition_pseudocount, num_points, kmeans_iters,
                                             self_transition)
    keys = jax.random.split(key, (oo.shape[0], r))
    return _fit_groups_jit(keys, oo, mm, fm, tol_a, vf, pseudo, *static.values())


_viterbi_groups_jit = jax.jit(jax.vmap(_viterbi_core))


def viterbi_groups(params: GaussianHMMParams, obs: ArrayLike, mask: ArrayLike,
                   feature_mask: ArrayLike) -> Array:
    """Viterbi paths of G models at once: params with a leading G axis, obs (G, N, T, D),
    mask (G, N, T) or (N, T), feature_mask (G, D). Returns (G, N, T) int32 (-1 masked)."""
    oo, mm, fm = _check_groups(obs, mask, feature_mask)
    p = GaussianHMMParams(*(jnp.asarray(x, _float()) for x in params))
    if p.means.shape[0] != oo.shape[0] or p.means.shape[-1] != oo.shape[-1]:
        raise ValueError("params must have a leading G axis and D channels matching obs")
    return _viterbi_groups_jit(p, oo, mm, fm)


def _sample_impl(key: Array, p: GaussianHMMParams, num_sequences: int, num_steps: int
                 ) -> tuple[Array, Array]:
    k0, k1, k2 = jax.random.split(key, 3)
    log_a = jnp.log(jnp.maximum(p.transition, jnp.finfo(p.transition.dtype).tiny))
    h0 = jax.random.categorical(k0, jnp.log(jnp.maximum(p.initial, 1e-30)),
                                shape=(num_sequences,))
    g = jax.random.gumbel(k1, (num_steps - 1, num_sequences, p.initial.shape[0]))

    def step(h, g_t):
        h = jnp.argmax(log_a[h] + g_t, -1)
        return h, h

    _, hs = lax.scan(step, h0, g)
    states = jnp.concatenate([h0[None], hs], 0).T.astype(jnp.int32)
    z = jax.random.normal(k2, (num_sequences, num_steps, p.means.shape[-1]))
    return p.means[states] + jnp.sqrt(p.variances[states]) * z, states


# The sizes set the output shapes, hence static.
_sample_jit = jax.jit(_sample_impl, static_argnames=("num_sequences", "num_steps"))


def sample(key: Array, params: GaussianHMMParams, num_sequences: int, num_steps: int
           ) -> tuple[Array, Array]:
    """Draws ``(obs (N, T, D) float, states (N, T) int32)`` from the model.

    Args:
        key: a ``jax.random`` key. params: :class:`GaussianHMMParams`.
        num_sequences: N >= 1 (static). num_steps: T >= 1 (static).
    """
    n, t = checks.check_sample_sizes(num_sequences, num_steps)
    p = _check_params(params, params.means.shape[-1])
    return _sample_jit(key, p, n, t)
