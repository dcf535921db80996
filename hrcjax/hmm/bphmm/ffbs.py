"""Forward passes of the BP-HMM: marginal likelihoods and forward-filtering backward-sampling.

Gibbs step 1 of the sampler (thesis Sec 3.4.2) and every likelihood its moves need run the
shared engine (:func:`hrcjax.hmm.core.forward_filter_time_major`) per recording, over the
recording's own Markov chain (:func:`recording_markov`). Two forms: full passes over all L
primitives with the inactive ones masked to ``-inf`` (:func:`loglik_all`, :func:`ffbs_one`), and
compact passes (``fit(max_active=)``) over a recording's active primitives only, gathered into a
ladder of slot counts (:func:`cap_ladder`) and optionally grouped by recording length
(:func:`length_buckets_of`) -- :func:`batch_logliks`, :func:`batch_ffbs`; the same values.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from hrcjax.hmm import core
from hrcjax.hmm.bphmm import niw
from hrcjax.hmm.bphmm.conjugate import cdf_index, uniforms
from hrcjax.hmm.bphmm.model import Array, ArrayLike, BPHMMState, SamplerData
from hrcjax.hmm.gaussian import emission_log_likelihoods

__all__ = [
    "recording_markov",
    "masked_logliks",
    "emission_logliks",
    "loglik_one",
    "loglik_all",
    "ffbs_one",
    "CHAIN_AXIS",
    "Passes",
    "length_buckets_of",
    "cap_ladder",
    "batch_logliks",
    "batch_ffbs",
    "active_slots",
    "switch_caps",
]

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


def masked_logliks(ll: Array, features: Array) -> Array:
    """Emission log-likelihoods (T, L) with the inactive primitives (``features`` (L,) False)
    at ``-inf``, so that the forward pass runs over the active ones only."""
    return jnp.where(features[None, :], ll, -jnp.inf)


def _forward_one(ll: Array, mask: Array, features: Array, eta: Array) -> tuple[Array, Array]:
    """Forward pass of one recording: ll (T, L), mask (T,) -> (loglik, filtered (T, L))."""
    init, trans = recording_markov(features, eta)
    lik, alpha = core.forward_filter_time_major(masked_logliks(ll, features)[:, None],
                                                mask[:, None], init, trans)
    return lik[0], alpha[:, 0]


def loglik_one(ll: Array, mask: Array, features: Array, eta: Array) -> Array:
    """Marginal log-likelihood ``log p(x_i | f_i, theta, eta_i)`` of one recording (scalar)
    from its emission log-likelihoods ll (T, L), mask (T,), features (L,), eta (L, L)."""
    return _forward_one(ll, mask, features, eta)[0]


#: :func:`loglik_one` vmapped over recordings: ll (N, T, L), mask (N, T), features (N, L),
#: eta (N, L, L) -> (N,).
loglik_all = jax.vmap(loglik_one)


def _backward_sample(key: Array, alpha: Array, mask: Array, trans: Array,
                     u: Array | None = None) -> Array:
    """Backward sampling of one recording from its filtered posteriors (T, L); -1 masked.
    ``u``: its (T,) uniforms (None: drawn from ``key``)."""
    el = alpha.shape[-1]
    u = uniforms(key, mask.shape, alpha.dtype) if u is None else u
    m_next = jnp.concatenate([mask[1:], jnp.zeros((1,), bool)])

    def step(z_next: Array, xs: tuple[Array, Array, Array, Array]) -> tuple[Array, Array]:
        a_t, u_t, m_t, mn = xs
        # P(z_t = j | z_{t+1}, x_1..t) ~ alpha_t(j) A(j, z_{t+1}); inverse-CDF draw
        w = a_t * jnp.where(mn, trans @ jax.nn.one_hot(z_next, el, dtype=a_t.dtype), 1.0)
        c = jnp.cumsum(w)
        z = cdf_index(c, u_t)
        z = jnp.where(m_t, z, z_next)
        return z, jnp.where(m_t, z, -1)

    _, zs = lax.scan(step, jnp.int32(0), (alpha, u, mask, m_next), reverse=True)
    return zs


def ffbs_one(key: Array, ll: Array, mask: Array, features: Array, eta: Array,
             u: Array | None = None) -> tuple[Array, Array]:
    """Gibbs step 1 for one recording: forward filtering over its active primitives, then
    backward sampling. ll (T, L), mask (T,), features (L,), eta (L, L); ``u``: the (T,)
    uniforms of the backward pass (None: drawn from ``key``).

    Returns:
        ``(loglik, z)``: the marginal log-likelihood and (T,) int32 states, -1 at masked steps.
    """
    lik, alpha = _forward_one(ll, mask, features, eta)
    _, trans = recording_markov(features, eta)
    return lik, _backward_sample(key, alpha, mask, trans, u)


def emission_logliks(means: Array, variances: Array, x: Array, fmask: Array) -> Array:
    """Gaussian log-likelihoods of ``x`` (..., T, D) under the emission table ``means`` (L, D)
    over the channels of ``fmask`` (D,): (..., T, L). ``variances`` (L, D) is a diagonal table
    (:func:`hrcjax.hmm.gaussian.emission_log_likelihoods`), (L, D, D) a table of full
    covariances (:func:`hrcjax.hmm.bphmm.niw.emission_logliks`)."""
    if variances.ndim == means.ndim + 1:
        return niw.emission_logliks(means, variances, x, fmask)
    return emission_log_likelihoods(means, variances, x, fmask)


# --------------------------------------------------------------------------------------------
# compact passes (``max_active``): each recording's forward pass over its active slots only


#: Name of the vmapped chain axis of :func:`hrcjax.hmm.bphmm.fit`: the compact passes take
#: their pass size as the maximum over it, so they must run inside a ``vmap`` with this name.
CHAIN_AXIS = "bphmm_chains"


class Passes(NamedTuple):
    """Static plan of the compact forward passes (:func:`hrcjax.hmm.bphmm.fit`'s ``max_active`` and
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


def cap_ladder(cap: int, el: int) -> tuple[int, ...]:
    """The slot counts of the compact passes: ``cap``, doubled while well below L, then L."""
    caps = [cap]
    while caps[-1] * 2 < 0.75 * el:
        caps.append(caps[-1] * 2)
    return tuple(caps) + (el,)


def switch_caps(compact: Callable[[int, None], Any], features: Array, plan: Passes
                ) -> tuple[Any, Array]:
    """``compact(c, None)`` for the smallest ``c`` of the ladder that holds every recording's
    primitives (in every chain; ``lax.switch``, so one branch runs) and whether it is not the
    first. The branch index is the maximum over the vmapped chains: batched, the switch would
    become a select that runs every branch."""
    caps = cap_ladder(plan.cap, features.shape[-1])
    most = lax.pmax(features.sum(-1).max(), CHAIN_AXIS)
    idx = jnp.sum(jnp.asarray(caps[:-1]) < most).astype(jnp.int32)
    out = lax.switch(idx, [partial(compact, c) for c in caps], None)
    return out, idx > 0


def _over_buckets(plan: Passes, run, n: int, t: int) -> Any:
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


def active_slots(features: Array, cap: int) -> tuple[Array, Array]:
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
    idx, ok = active_slots(features, cap)
    ll = emission_logliks(means[idx], variances[idx], x, fmask)
    return ll, ok, eta[idx[:, None], idx[None, :]], idx


def batch_logliks(data: SamplerData, features: Array, eta: Array, means: Array,
                  variances: Array, plan: Passes) -> tuple[Array, Array]:
    """Marginal log-likelihoods (N,) of all recordings and whether the pass overflowed.

    ``means, variances``: (L, D) shared, or (N, L, D) per recording (a proposed birth). The
    compact pass (per length bucket) runs over ``plan.cap`` slots when no recording has more
    primitives, else over the next size of the ladder that holds them (the same value;
    ``switch_caps``)."""
    per = means.ndim == 3
    m_ax = 0 if per else None
    n = data.mask.shape[0]

    def compact(cap: int, _: None) -> Array:
        def one(x, m, f, e, mu, v):
            ll, ok, ec, _ = _compact_one(x, f, e, mu, v, data.fmask, cap)
            return loglik_one(ll, m, ok, ec)

        def run(sel, steps):
            return jax.vmap(one, in_axes=(0, 0, 0, 0, m_ax, m_ax))(
                data.x[sel, :steps], data.mask[sel, :steps], features[sel], eta[sel],
                means[sel] if per else means, variances[sel] if per else variances)

        return _over_buckets(plan, run, n, data.mask.shape[1])

    return switch_caps(compact, features, plan)


def batch_ffbs(keys: Array, data: SamplerData, st: BPHMMState, plan: Passes
               ) -> tuple[tuple[Array, Array], Array]:
    """Step 1 for all recordings with compact passes: ``((loglik (N,), z (N, T)), overflowed)``;
    ``keys`` (N,), one per recording; ``z`` holds slot indices (-1 at masked steps). The
    backward sampler's uniforms are drawn for all T steps and cut to the bucket's, so length
    buckets sample the same states."""
    n, t = data.mask.shape

    # drawn for all recordings at once: a batched "rbg" draw depends on the batch
    u = jax.vmap(lambda k: uniforms(k, (t,), data.x.dtype))(keys)

    def compact(cap: int, _: None) -> tuple[Array, Array]:
        def one(u_i, x, m, f, e):
            ll, ok, ec, idx = _compact_one(x, f, e, st.means, st.variances, data.fmask, cap)
            lik, zc = ffbs_one(None, ll, m, ok, ec, u_i)
            return lik, jnp.where(zc >= 0, idx[jnp.maximum(zc, 0)], -1)

        def run(sel, steps):
            return jax.vmap(one)(u[sel, :steps], data.x[sel, :steps], data.mask[sel, :steps],
                                 st.features[sel], st.eta[sel])

        return _over_buckets(plan, run, n, t)

    return switch_caps(compact, st.features, plan)
