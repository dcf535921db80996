"""Gaussian-emission hidden Markov model (diagonal covariances) for motion primitives (Ch 3).

The thesis learns motion primitives from the z-normalised hand and object signals with a
BP-HMM (Sec 3.4.2); the baseline here is a finite HMM with K states whose emissions are
Gaussians with diagonal covariances, ``p(y_t | H_t = k) = prod_d N(y_td; mu_kd, v_kd)``. It
plugs its emissions into the emission-agnostic engine :mod:`hrcjax.hmm.core` (one scaled
forward-backward, one EM driver) exactly like :mod:`hrcjax.hmm.bernoulli`; this module only
adds the Gaussian log-likelihoods (three matrix products), the Gaussian M-step with a variance
floor, a k-means++ initialisation and Viterbi decoding.

Shapes: N sequences, T steps, D channels, K states. ``obs`` (N, T, D) float, ``mask`` (N, T)
bool with a prefix of valid steps per row (None: all valid); observations at masked steps are
ignored (any value, NaN included). An optional ``feature_mask`` (D,) bool switches channels
off: their factor is left out of the likelihood (this lets signal groups with different
channel counts share one compiled, vmapped fit, :func:`fit_em_groups`).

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

from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from hrcjax.hmm import core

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


def _float() -> Any:
    return jnp.result_type(float)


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
        """Validated constructor.

        Raises:
            ValueError: wrong shapes, NaN/inf, negative probabilities, rows not summing to 1,
                or non-positive variances.
        """
        a = {}
        for name, x, ndim in (("initial", initial, 1), ("transition", transition, 2),
                              ("means", means, 2), ("variances", variances, 2)):
            arr = np.asarray(x, np.float64)
            if arr.ndim != ndim:
                raise ValueError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN or infinite values")
            a[name] = arr
        k = a["initial"].shape[0]
        if k < 1:
            raise ValueError("need at least one state (K >= 1)")
        if a["transition"].shape != (k, k):
            raise ValueError(f"transition must have shape ({k}, {k}), got {a['transition'].shape}")
        d = a["means"].shape[1]
        if a["means"].shape != (k, d) or d < 1:
            raise ValueError(
                f"means must have shape (K, D) = ({k}, D >= 1), got {a['means'].shape}"
            )
        if a["variances"].shape != (k, d):
            raise ValueError(f"variances must have shape ({k}, {d}), got {a['variances'].shape}")
        if np.any(a["initial"] < 0) or np.any(a["transition"] < 0):
            raise ValueError("initial and transition entries must be >= 0")
        if abs(a["initial"].sum() - 1) > atol:
            raise ValueError(f"initial must sum to 1, sums to {a['initial'].sum():.6g}")
        if np.any(np.abs(a["transition"].sum(1) - 1) > atol):
            raise ValueError("transition rows must sum to 1")
        if np.any(a["variances"] <= 0):
            raise ValueError("variances must be > 0")
        f = _float()
        return cls(*(jnp.asarray(a[n], f) for n in ("initial", "transition", "means",
                                                     "variances")))


class GaussianFitResult(NamedTuple):
    """Result of :func:`fit_em` (R restarts, I iterations; a pytree).

    Attributes:
        params: best restart's :class:`GaussianHMMParams`.
        all_params: every restart's parameters (leading axis R).
        objective: (R, I + 1) objective (log-likelihood + log prior) after 0, 1, ... updates;
            NaN after a restart stopped.
        num_updates: (R,) EM updates applied.
        final_objective: (R,) objective of each restart's final parameters.
        best_restart: index of the best restart.
    """

    params: GaussianHMMParams
    all_params: GaussianHMMParams
    objective: Array
    num_updates: Array
    final_objective: Array
    best_restart: Array


# --------------------------------------------------------------------------------------------
# validation


def _check_obs(obs: ArrayLike, mask: ArrayLike | None) -> tuple[Array, Array]:
    o = np.asarray(obs)
    if o.ndim != 3:
        raise ValueError(f"obs must have shape (N, T, D), got shape {o.shape}")
    n, t, d = o.shape
    if n < 1 or t < 1 or d < 1:
        raise ValueError(f"obs must have N, T, D >= 1, got {o.shape}")
    if not np.issubdtype(o.dtype, np.number):
        raise ValueError(f"obs must be numeric, got dtype {o.dtype}")
    if mask is None:
        m = np.ones((n, t), bool)
    else:
        m = np.asarray(mask)
        if m.shape != (n, t):
            raise ValueError(f"mask must have shape (N, T) = ({n}, {t}), got {m.shape}")
        if m.dtype != bool:
            if not np.all(np.isin(m, (0, 1))):
                raise ValueError("mask must be boolean (or 0/1)")
            m = m.astype(bool)
        if t > 1 and np.any(m[:, 1:] & ~m[:, :-1]):
            raise ValueError("mask rows must be prefixes (True for the first L_n steps)")
    if not np.all(np.isfinite(o[m])):
        raise ValueError("obs contains NaN or inf at valid (unmasked) steps")
    o = np.where(m[..., None], o, 0.0)
    return jnp.asarray(o, _float()), jnp.asarray(m)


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


def _check_fmask(feature_mask: ArrayLike | None, d: int) -> Array:
    if feature_mask is None:
        return jnp.ones((d,), bool)
    f = np.asarray(feature_mask)
    if f.shape != (d,):
        raise ValueError(f"feature_mask must have shape (D,) = ({d},), got {f.shape}")
    if not f.any():
        raise ValueError("feature_mask switches every channel off")
    return jnp.asarray(f.astype(bool))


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


@jax.jit
def _forward_jit(p: GaussianHMMParams, obs: Array, mask: Array, fmask: Array):
    return core.forward_filter(_ll(p, obs, fmask), mask, p.initial, p.transition)


@jax.jit
def _fb_jit(p: GaussianHMMParams, obs: Array, mask: Array, fmask: Array):
    return core.forward_backward(_ll(p, obs, fmask), mask, p.initial, p.transition)


def _viterbi_core(p: GaussianHMMParams, obs: Array, mask: Array, fmask: Array) -> Array:
    """Max-product decoding in log space; time-major scan with int backpointers."""
    ll = jnp.swapaxes(_ll(p, obs, fmask), 0, 1)  # (T, N, K)
    m = jnp.swapaxes(mask, 0, 1)  # (T, N)
    k = p.initial.shape[-1]
    tiny = jnp.finfo(ll.dtype).tiny
    log_a = jnp.log(jnp.maximum(p.transition, tiny))
    delta0 = jnp.log(jnp.maximum(p.initial, tiny))[None] + ll[0]
    ptr_dtype = jnp.int8 if k <= 127 else jnp.int32
    ident = jnp.broadcast_to(jnp.arange(k, dtype=ptr_dtype), delta0.shape)

    def fwd(delta, xs):
        ll_t, m_t = xs
        scores = delta[:, :, None] + log_a[None]  # (N, K_from, K_to)
        best = jnp.argmax(scores, axis=1)
        new = jnp.max(scores, axis=1) + ll_t
        new = new - jnp.max(new, axis=1, keepdims=True)  # keep values bounded
        delta = jnp.where(m_t[:, None], new, delta)
        ptr = jnp.where(m_t[:, None], best.astype(ptr_dtype), ident)
        return delta, ptr

    delta, ptrs = lax.scan(fwd, delta0, (ll[1:], m[1:]))
    last = jnp.argmax(delta, axis=1).astype(jnp.int32)

    def back(state, ptr_t):
        prev = jnp.take_along_axis(ptr_t, state[:, None], axis=1)[:, 0].astype(jnp.int32)
        return prev, state

    first, states = lax.scan(back, last, ptrs, reverse=True)
    path = jnp.concatenate([first[None], states], axis=0)  # (T, N)
    return jnp.where(m, path, -1).swapaxes(0, 1)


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
    """EM with R restarts (keys (R,)) for one model; obs (N, T, D) zero at masked steps."""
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

    trace = jax.vmap(lambda p0: core.em_loop(e_step, m_step, p0, num_iters, tol))(init)
    final = jnp.take_along_axis(trace.objective, trace.num_updates[:, None], axis=1)[:, 0]
    best = jnp.argmax(jnp.where(jnp.isnan(final), -jnp.inf, final))
    best_p = jax.tree_util.tree_map(lambda a: a[best], trace.params)
    return GaussianFitResult(best_p, trace.params, trace.objective, trace.num_updates, final, best)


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
    _check_fit_args(num_states, 0, num_points, self_transition, var_floor)
    return _kmeans_jit(key, o, m, _check_fmask(feature_mask, o.shape[-1]), int(num_states),
                       int(num_points), int(num_iters), float(self_transition),
                       jnp.asarray(var_floor, _float()))


def _check_fit_args(num_states, num_iters, num_points, self_transition, var_floor) -> None:
    if int(num_states) != num_states or num_states < 1:
        raise ValueError(f"num_states must be an integer >= 1, got {num_states!r}")
    if int(num_iters) != num_iters or num_iters < 0:
        raise ValueError(f"num_iters must be an integer >= 0, got {num_iters!r}")
    if int(num_points) < num_states:
        raise ValueError("num_points must be >= num_states")
    if not 0.0 <= self_transition <= 1.0:
        raise ValueError("self_transition must lie in [0, 1]")
    if not var_floor > 0:
        raise ValueError("var_floor must be > 0")


def _fit_args(num_states, num_iters, tol, num_restarts, var_floor, initial_pseudocount,
              transition_pseudocount, num_points, self_transition, num_valid):
    _check_fit_args(num_states, num_iters, num_points, self_transition, var_floor)
    if int(num_restarts) != num_restarts or num_restarts < 1:
        raise ValueError(f"num_restarts must be an integer >= 1, got {num_restarts!r}")
    k = int(num_states)
    f = _float()
    pseudo = []
    for name, v, shape in (("initial_pseudocount", initial_pseudocount, (k,)),
                           ("transition_pseudocount", transition_pseudocount, (k, k))):
        a = np.asarray(v, np.float64)
        try:
            a = np.broadcast_to(a, shape)
        except ValueError:
            raise ValueError(f"{name} must broadcast to {shape}") from None
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(f"{name} must be finite and >= 0")
        pseudo.append(jnp.asarray(a, f))
    tol_total = -np.inf if tol is None else float(tol) * max(num_valid, 1)
    return tuple(pseudo), jnp.asarray(tol_total, f), jnp.asarray(var_floor, f)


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
    step (None: never stop early). The whole fit is one jitted call (static: K, I, the
    initialisation sizes; plus the shapes).

    Args:
        key: ``jax.random`` key. obs: (N, T, D). mask: (N, T) prefix mask or None.
        num_states: K. var_floor: lower bound of every variance (in squared data units; 1e-3
            suits z-normalised data). initial_pseudocount, transition_pseudocount: Dirichlet
            pseudo-counts (MAP; broadcastable to (K,) and (K, K)). feature_mask: (D,) bool.

    Returns:
        :class:`GaussianFitResult`.
    """
    o, m = _check_obs(obs, mask)
    fm = _check_fmask(feature_mask, o.shape[-1])
    pseudo, tol_a, vf = _fit_args(num_states, num_iters, tol, num_restarts, var_floor,
                                  initial_pseudocount, transition_pseudocount, num_points,
                                  self_transition, int(np.asarray(m).sum()))
    keys = jax.random.split(key, int(num_restarts))
    return _fit_jit(keys, o, m, fm, tol_a, vf, pseudo, num_states=int(num_states),
                    num_iters=int(num_iters), num_points=int(num_points),
                    kmeans_iters=int(kmeans_iters), self_transition=float(self_transition))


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
            (G, D). mask: (G, N, T) or (N, T). Other arguments as :func:`fit_em` (shared).

    Returns:
        :class:`GaussianFitResult` whose every leaf has a leading G axis.
    """
    o = np.asarray(obs)
    if o.ndim != 4:
        raise ValueError(f"obs must have shape (G, N, T, D), got {o.shape}")
    g = o.shape[0]
    m = np.asarray(mask)
    if m.ndim == 2:
        m = np.broadcast_to(m, (g, *m.shape))
    fmask = np.asarray(feature_mask, bool)
    if fmask.shape != (g, o.shape[-1]):
        raise ValueError(f"feature_mask must have shape (G, D) = ({g}, {o.shape[-1]})")
    checked = [_check_obs(o[i], m[i]) for i in range(g)]
    for i in range(g):
        _check_fmask(fmask[i], o.shape[-1])
    oo = jnp.stack([c[0] for c in checked])
    mm = jnp.stack([c[1] for c in checked])
    pseudo, tol_a, vf = _fit_args(num_states, num_iters, tol, num_restarts, var_floor,
                                  initial_pseudocount, transition_pseudocount, num_points,
                                  self_transition, int(np.asarray(mm[0]).sum()))
    keys = jax.random.split(key, (g, int(num_restarts)))
    return _fit_groups_jit(keys, oo, mm, jnp.asarray(fmask), tol_a, vf, pseudo,
                           int(num_states), int(num_iters), int(num_points), int(kmeans_iters),
                           float(self_transition))


_viterbi_groups_jit = jax.jit(jax.vmap(_viterbi_core))


def viterbi_groups(params: GaussianHMMParams, obs: ArrayLike, mask: ArrayLike,
                   feature_mask: ArrayLike) -> Array:
    """Viterbi paths of G models at once: params with a leading G axis, obs (G, N, T, D),
    mask (G, N, T) or (N, T), feature_mask (G, D). Returns (G, N, T) int32 (-1 masked)."""
    o = np.asarray(obs)
    if o.ndim != 4:
        raise ValueError(f"obs must have shape (G, N, T, D), got {o.shape}")
    m = np.asarray(mask)
    if m.ndim == 2:
        m = np.broadcast_to(m, o.shape[:3])
    checked = [_check_obs(o[i], m[i]) for i in range(o.shape[0])]
    oo = jnp.stack([c[0] for c in checked])
    mm = jnp.stack([c[1] for c in checked])
    p = GaussianHMMParams(*(jnp.asarray(x, _float()) for x in params))
    if p.means.shape[0] != o.shape[0] or p.means.shape[-1] != o.shape[-1]:
        raise ValueError("params must have a leading G axis and D channels matching obs")
    return _viterbi_groups_jit(p, oo, mm, jnp.asarray(np.asarray(feature_mask, bool)))



@partial(jax.jit, static_argnames=("num_sequences", "num_steps"))
def _sample_jit(key, p: GaussianHMMParams, num_sequences: int, num_steps: int):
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


def sample(key: Array, params: GaussianHMMParams, num_sequences: int, num_steps: int
           ) -> tuple[Array, Array]:
    """Draws ``(obs (N, T, D), states (N, T))`` from the model."""
    if int(num_sequences) < 1 or int(num_steps) < 2:
        raise ValueError("num_sequences must be >= 1 and num_steps >= 2")
    p = _check_params(params, params.means.shape[-1])
    return _sample_jit(key, p, int(num_sequences), int(num_steps))
