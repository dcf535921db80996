"""Queries on BP-HMM samples: picking a sample, posteriors, likelihoods, move ratios, decoding.

Thesis Sec 3.4.2 and Framework 1 (lines 6-7): :func:`select` picks one sample of a fit;
:func:`masked_posteriors`, :func:`marginal_log_likelihoods`, :func:`flip_log_ratios`,
:func:`birth_death_log_ratios` and :func:`log_joint` evaluate the sampler's own kernels on a
state (jitted, for checks and diagnostics); :func:`training_states` and :func:`decode` give the
primitive sequences of training and held-out recordings (:func:`population_markov`: the pooled
transition matrix for recordings outside the training set).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.hmm import checks, core
from hrcjax.hmm.bphmm.ffbs import emission_logliks, loglik_all, masked_logliks, recording_markov
from hrcjax.hmm.bphmm.hyper import log_joint_from_likelihoods
from hrcjax.hmm.bphmm.model import (
    Array,
    ArrayLike,
    BPHMMFit,
    BPHMMPrior,
    BPHMMState,
    NIGPosterior,
    SamplerData,
    check_fmask,
    check_prior,
    check_state,
)
from hrcjax.hmm.bphmm.moves import birth_death_ratio, birth_windows, flip_log_ratio_one

__all__ = [
    "select",
    "masked_posteriors",
    "marginal_log_likelihoods",
    "flip_log_ratios",
    "birth_death_log_ratios",
    "log_joint",
    "training_states",
    "population_markov",
    "decode",
]

_float = checks.float_dtype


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
    st = check_state(state, o.shape[0] if own else None, o.shape[-1])
    return st, o, m, check_fmask(feature_mask, o.shape[-1])


@jax.jit
def _posteriors_jit(st: BPHMMState, x: Array, mask: Array, fmask: Array
                    ) -> core.ForwardBackwardResult:
    ll = emission_logliks(st.means, st.variances, x, fmask)

    def one(ll_i, m_i, f_i, eta_i):
        init, trans = recording_markov(f_i, eta_i)
        r = core.forward_backward(masked_logliks(ll_i, f_i)[None], m_i[None], init, trans)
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
    return loglik_all(emission_logliks(st.means, st.variances, x, fmask), mask, st.features, st.eta)


def marginal_log_likelihoods(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None = None,
                             feature_mask: ArrayLike | None = None) -> Array:
    """``log p(x_i | f_i, theta, eta_i)`` of every recording (z marginalised): (N,)."""
    st, o, m, fm = _prep(state, obs, mask, feature_mask, True)
    return _marginal_jit(st, o, m, fm)


@jax.jit
def _flip_ratios_jit(st: BPHMMState, x: Array, mask: Array, fmask: Array) -> Array:
    ll = emission_logliks(st.means, st.variances, x, fmask)
    cur = loglik_all(ll, mask, st.features, st.eta)
    el = st.features.shape[-1]

    def per_rec(ll_i, m_i, f_i, eta_i, c_i):
        return jax.vmap(lambda k: flip_log_ratio_one(ll_i, m_i, f_i, eta_i, k, st.log_b,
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
    data = SamplerData(x, mask, fmask, win_post, win_ok)
    ll = emission_logliks(st.means, st.variances, x, fmask)
    lik = loglik_all(ll, mask, st.features, st.eta)
    n = st.features.shape[0]
    m = st.features.sum(0)
    birth = m[slots] == 0
    death = (m[slots] == 1) & st.features[jnp.arange(n), slots]
    ratio = birth_death_ratio(st, ll, data, lik, slots, birth, mu_new, v_new, prior)[0]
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
    pr = check_prior(BPHMMPrior() if prior is None else prior)
    width = checks.check_int(birth_window, "birth_window", 1)
    n, el = st.features.shape
    sl = np.asarray(slots) if checks.is_concrete(slots) else slots
    if np.shape(sl) != (n,):
        raise ValueError(f"slots must have shape (N,) = ({n},), got {np.shape(sl)}")
    if checks.is_concrete(sl) and (np.any(sl < 0) or np.any(sl >= el)):
        raise ValueError(f"slots must lie in [0, {el})")
    post, ok = birth_windows(jnp.asarray(o), jnp.asarray(m), width, pr)
    return _birth_ratios_jit(st, o, m, fm, jnp.asarray(sl, jnp.int32),
                             jnp.asarray(means, _float()), jnp.asarray(variances, _float()), pr,
                             post, ok)


def log_joint(state: BPHMMState, obs: ArrayLike, mask: ArrayLike | None = None,
              prior: BPHMMPrior | None = None, resample: tuple[str, ...] = ("gamma",),
              feature_mask: ArrayLike | None = None, moves: str = "truncated") -> Array:
    """The joint log-probability that :func:`fit` traces (:mod:`hrcjax.hmm.bphmm`), scalar;
    ``moves``: the move set's model (``fit(moves=)``), truncated or the toolbox's untruncated
    beta process."""
    if moves not in ("truncated", "toolbox"):
        raise ValueError(f"moves must be 'truncated' or 'toolbox', got {moves!r}")
    st, o, m, fm = _prep(state, obs, mask, feature_mask, True)
    pr = check_prior(BPHMMPrior() if prior is None else prior)
    lik = _marginal_jit(st, o, m, fm)
    return log_joint_from_likelihoods(st, lik, pr, fm, tuple(sorted(set(resample))), moves)


def _viterbi_one(ll: Array, mask: Array, init: Array, trans: Array, active: Array) -> Array:
    return core.viterbi_time_major(masked_logliks(ll, active)[:, None], mask[:, None], init,
                                   trans)[:, 0]


@jax.jit
def _training_states_jit(st: BPHMMState, x: Array, mask: Array, fmask: Array) -> Array:
    ll = emission_logliks(st.means, st.variances, x, fmask)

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
    ll = emission_logliks(st.means, st.variances, x, fmask)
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
