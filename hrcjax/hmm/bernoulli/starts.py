"""Starting parameters for fitting the Bernoulli HMM: random and data-driven (thesis Sec 4.2).

:func:`random_params` -- Dirichlet(1) initial and transition rows, Uniform(0.01, 0.99)
emissions, the start :func:`hrcjax.hmm.bernoulli.fit_em` uses by default
(:func:`padded_random_params`: the same numbers inside a larger padded shape);
:func:`hmmlearn_params` -- the start of the ``hmmlearn`` library the thesis's Baum-Welch is
"implemented on top of" (Sec 4.1.3): uniform initial and transition rows, emissions drawn
uniformly and normalised per feature as ``hmmlearn.hmm.MultinomialHMM`` does per state;
:func:`data_params` -- one hidden state per observed (observation, previous observation)
context (:func:`observation_contexts`), the start the Sec 4.2 reproduction uses for its
noise-free object features. The ``*_impl`` functions are the pure kernels behind them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hrcjax.hmm import checks
from hrcjax.hmm.bernoulli.model import Array, ArrayLike, BernoulliHMMParams, check_obs

__all__ = [
    "random_params_impl",
    "random_params_jit",
    "padded_random_params",
    "random_params",
    "hmmlearn_params_impl",
    "hmmlearn_params",
    "contexts_impl",
    "observation_contexts",
    "data_params_impl",
    "data_params",
]

_float = checks.float_dtype


# --------------------------------------------------------------------------------------------
# random start


def _state_count(num_states: int | Array, padded_states: int | None) -> int:
    """The (static) number of state rows of a start: ``num_states``, or ``padded_states`` when
    given (``num_states`` may then be traced, and must lie in 1..padded_states)."""
    if padded_states is None:
        if not checks.is_concrete(num_states):
            raise ValueError("num_states must be a static integer unless padded_states is given")
        return checks.check_int(num_states, "num_states", 1)
    kp = checks.check_int(padded_states, "padded_states", 1)
    if checks.is_concrete(num_states) and not 1 <= int(num_states) <= kp:
        raise ValueError(f"num_states must lie in 1..padded_states, got {num_states!r}")
    return kp


def random_params_impl(
    key: Array, num_states: int, num_features: int, num_restarts: int
) -> BernoulliHMMParams:
    """The pure kernel of :func:`random_params` (static sizes K, D, R; no checks): stacked
    parameters (R, K), (R, K, K), (R, K, D)."""
    f = _float()
    r, k, d = num_restarts, num_states, num_features
    # One uniform draw for everything: Dirichlet(1, ..., 1) rows are normalised Exp(1) draws
    # (-log U), which compiles far smaller than jax.random.dirichlet's gamma rejection loops.
    u = jax.random.uniform(key, (r, k + k * k + k * d), f, minval=jnp.finfo(f).tiny, maxval=1.0)
    e_init = -jnp.log(u[:, :k])
    e_trans = -jnp.log(u[:, k : k + k * k]).reshape(r, k, k)
    initial = e_init / e_init.sum(-1, keepdims=True)
    transition = e_trans / e_trans.sum(-1, keepdims=True)
    emission = 0.01 + 0.98 * u[:, k + k * k :].reshape(r, k, d)
    return BernoulliHMMParams(initial, transition, emission)


#: :func:`random_params_impl` compiled (the sizes static); :func:`random_params` and
#: :func:`hrcjax.hmm.bernoulli.fit_em` call it through this module attribute.
random_params_jit = jax.jit(
    random_params_impl, static_argnames=("num_states", "num_features", "num_restarts")
)


def padded_random_params(
    key: Array, num_states: Array, padded_states: int, num_features: int, num_restarts: int
) -> BernoulliHMMParams:
    """:func:`random_params_impl`'s draw for a traced K, padded to ``padded_states`` states.

    The real K-state parameters are the same numbers as the unpadded draw: the threefry bits of
    a flat ``uniform`` draw depend only on the element's flat index (``jax_threefry_partitionable``,
    JAX's default), so the (R, K + K^2 + K D) draw is gathered out of one draw of the padded
    size. Padding states get initial probability 0, no transitions in (a self-loop out) and
    emission 0.5.
    """
    f = _float()
    kp, d, r = padded_states, num_features, num_restarts
    k = jnp.asarray(num_states, jnp.int32)
    n_max = kp + kp * kp + kp * d
    u = jax.random.uniform(key, (r * n_max,), f, minval=jnp.finfo(f).tiny, maxval=1.0)
    i = jnp.arange(kp, dtype=jnp.int32)
    real = i < k
    base = jnp.arange(r, dtype=jnp.int32)[:, None, None] * (k + k * k + k * d)  # (R, 1, 1)

    def take(idx: Array, valid: Array) -> Array:
        return jnp.where(valid, u[jnp.clip(idx, 0, r * n_max - 1)], 1.0)

    e_init = jnp.where(real, -jnp.log(take(base[:, 0] + i, real)), 0.0)  # (R, Kp)
    both = real[:, None] & real[None, :]
    e_trans = jnp.where(both, -jnp.log(take(base + k + i[:, None] * k + i, both)), 0.0)
    initial = e_init / e_init.sum(-1, keepdims=True)
    rows = e_trans.sum(-1, keepdims=True)
    eye = jnp.eye(kp, dtype=f)
    transition = jnp.where(real[:, None], e_trans / jnp.where(real[:, None], rows, 1.0), eye)
    em_idx = base + k + k * k + i[:, None] * d + jnp.arange(d, dtype=jnp.int32)
    emission = jnp.where(real[:, None], 0.01 + 0.98 * take(em_idx, real[:, None]), 0.5)
    return BernoulliHMMParams(initial, transition, emission)


def random_params(
    key: Array, num_states: int, num_features: int, num_restarts: int | None = None
) -> BernoulliHMMParams:
    """Random starting parameters (the initialisation :func:`fit_em` uses).

    ``initial`` and every transition row ~ Dirichlet(1, ..., 1); emissions ~ Uniform(0.01, 0.99).

    Args:
        key: a ``jax.random`` key.
        num_states: K >= 1 (static). num_features: D >= 1 (static).
        num_restarts: R (static) for a stacked (R, ...) batch, or None for a single set.

    Returns:
        :class:`BernoulliHMMParams` with shapes (K,), (K, K), (K, D) (leading R if given).
    """
    k = checks.check_int(num_states, "num_states", 1)
    d = checks.check_int(num_features, "num_features", 1)
    r = 1 if num_restarts is None else checks.check_int(num_restarts, "num_restarts", 1)
    p = random_params_jit(key, k, d, r)
    if num_restarts is None:
        return jax.tree_util.tree_map(lambda x: x[0], p)
    return p


# --------------------------------------------------------------------------------------------
# hmmlearn's start (thesis Sec 4.1.3: "implemented on top of the Python hmm_learn library")


def hmmlearn_params_impl(
    key: Array, num_states: Array, padded_states: int, num_features: int, num_restarts: int
) -> BernoulliHMMParams:
    """The pure kernel of :func:`hmmlearn_params` (K may be traced inside the static
    ``padded_states``; D and R static; no checks): stacked (R, Kp), (R, Kp, Kp), (R, Kp, D).

    One flat uniform draw of R * Kp * D * 2 numbers; restart r, state k < K, feature d and
    symbol s take flat element ``r * K * D * 2 + (k * D + d) * 2 + s``, so the real states get
    the same numbers whatever ``padded_states`` is (threefry bits depend only on the flat
    index, ``jax_threefry_partitionable``)."""
    f = _float()
    kp, d, r = padded_states, num_features, num_restarts
    k = jnp.asarray(num_states, jnp.int32)
    n_max = r * kp * d * 2
    u = jax.random.uniform(key, (n_max,), f)
    i = jnp.arange(kp, dtype=jnp.int32)
    real = i < k
    idx = (jnp.arange(r, dtype=jnp.int32)[:, None, None, None] * (k * d * 2)
           + (i[:, None, None] * d + jnp.arange(d, dtype=jnp.int32)[:, None]) * 2
           + jnp.arange(2, dtype=jnp.int32))  # (R, Kp, D, 2)
    pair = u[jnp.clip(idx, 0, n_max - 1)]
    # MultinomialHMM: rand(K, symbols), each row normalised; here each feature's (0, 1) pair.
    total = pair.sum(-1)
    p1 = jnp.where(total > 0, pair[..., 1] / jnp.where(total > 0, total, 1.0), 0.5)
    emission = jnp.where(real[:, None], p1, 0.5)
    kf = k.astype(f)
    initial = jnp.broadcast_to(jnp.where(real, 1.0 / kf, 0.0), (r, kp))
    both = real[:, None] & real[None, :]
    transition = jnp.where(both, 1.0 / kf, jnp.where(real[:, None], 0.0, jnp.eye(kp, dtype=f)))
    return BernoulliHMMParams(initial.astype(f), jnp.broadcast_to(transition, (r, kp, kp)),
                              emission.astype(f))


_hmmlearn_params_jit = jax.jit(
    hmmlearn_params_impl, static_argnames=("padded_states", "num_features", "num_restarts")
)


def hmmlearn_params(
    key: Array,
    num_states: int | Array,
    num_features: int,
    num_restarts: int | None = None,
    *,
    padded_states: int | None = None,
) -> BernoulliHMMParams:
    """hmmlearn's starting parameters, adapted to Bernoulli emissions (thesis Sec 4.1.3).

    hmmlearn's ``_BaseHMM._init`` (tags 0.2.0 and 0.2.1) sets ``startprob_`` and every row of
    ``transmat_`` to 1/K; ``MultinomialHMM._init`` draws ``emissionprob_`` as
    ``random_state.rand(K, n_symbols)`` and normalises each row. A Bernoulli feature is a
    two-symbol emission (0, 1), so each (state, feature) gets two uniform draws (u0, u1) and
    ``p = u1 / (u0 + u1)``, the probability of a 1.

    Args:
        key: a ``jax.random`` key (the emissions only).
        num_states: K >= 1 (static unless ``padded_states`` is given).
        num_features: D >= 1 (static).
        num_restarts: R (static) for a stacked (R, ...) batch, or None for a single set.
        padded_states: K_pad >= K (static) for a padded model whose states >= K are inert
            (initial 0, self-loop, emission 0.5, as in :func:`fit_em`), or None; the real
            states get the same numbers as the unpadded draw.

    Returns:
        :class:`BernoulliHMMParams` (K,) / (K, K) / (K, D), K_pad with padding, leading R if
        given.
    """
    kp = _state_count(num_states, padded_states)
    d = checks.check_int(num_features, "num_features", 1)
    r = 1 if num_restarts is None else checks.check_int(num_restarts, "num_restarts", 1)
    p = _hmmlearn_params_jit(key, jnp.asarray(num_states, jnp.int32), kp, d, r)
    if num_restarts is None:
        return jax.tree_util.tree_map(lambda x: x[0], p)
    return p


# --------------------------------------------------------------------------------------------
# data-driven start (thesis Sec 4.2; see :func:`data_params`)


def _pack_bits(bits: Array) -> Array:
    """(M, C) 0/1 -> (M, ceil(C / 30)) int32 codes, 30 bits per code (exact, no hashing)."""
    m, c = bits.shape
    chunks = -(-c // 30)
    padded = jnp.pad(bits.astype(jnp.int32), ((0, 0), (0, chunks * 30 - c)))
    weights = (2 ** jnp.arange(30, dtype=jnp.int32))
    return (padded.reshape(m, chunks, 30) * weights).sum(-1)


def contexts_impl(obs: Array, mask: Array, history: int = 1) -> tuple[Array, Array, Array]:
    """The pure kernel of :func:`observation_contexts` on validated obs (N, T, D) float and
    mask (N, T) bool (jittable; ``history`` static): ``(ids (N, T), G, counts (N*T,))``."""
    n, t, d = obs.shape
    y = obs > 0.5
    parts = [y]
    for h in range(1, history + 1):  # static, small: the h-th previous row and its presence
        prev = jnp.concatenate([jnp.zeros((n, min(h, t), d), bool), y[:, : max(t - h, 0)]], 1)
        parts += [prev, jnp.broadcast_to((jnp.arange(t) < h)[None, :, None], (n, t, 1))]
    bits = jnp.concatenate(parts, -1)
    codes = _pack_bits(bits.reshape(n * t, bits.shape[-1]))
    valid = mask.reshape(-1)
    # lexsort: last key is primary; invalid rows sort last.
    keys = [codes[:, i] for i in range(codes.shape[1] - 1, -1, -1)] + [~valid]
    order = jnp.lexsort(keys)
    sc, sv = codes[order], valid[order]
    new = jnp.concatenate([jnp.ones((1,), bool), jnp.any(sc[1:] != sc[:-1], axis=-1)]) & sv
    gid_sorted = jnp.cumsum(new) - 1
    gid = jnp.zeros(n * t, jnp.int32).at[order].set(gid_sorted.astype(jnp.int32))
    gid = jnp.where(valid, gid, -1).reshape(n, t)
    counts = jax.ops.segment_sum(valid.astype(jnp.int32), jnp.where(valid, gid.reshape(-1), 0),
                                 num_segments=n * t)
    return gid, new.sum().astype(jnp.int32), counts


_contexts_jit = jax.jit(contexts_impl, static_argnames=("history",))


def observation_contexts(obs: ArrayLike, mask: ArrayLike | None = None,
                         history: int = 1) -> tuple[Array, Array, Array]:
    """Ids of the (observation, previous observation) pairs of every valid step.

    A step's *context* is its observation together with the previous step's (the first step of
    a sequence has its own "no previous observation" context). A context's bits
    ``[y_t, y_{t-1}, first]`` (2D + 1) are packed 30 to an integer (bit j of a chunk weighs
    2^j) and contexts are numbered 0..G-1 in increasing order of these codes (first chunk
    first), so the numbering depends only on which pairs occur.

    With ``history = h`` a context is the observation with the h previous ones (each with a
    "present" bit); ``h >= T - 1`` numbers whole observation prefixes.

    Args:
        obs: (N, T, D) binary observations. mask: (N, T) bool prefix mask or None.
        history: h >= 1 previous observations in a context (static; default 1: pairs).

    Returns:
        ``(ids, num_contexts, counts)``: ids (N, T) int32 (-1 at masked steps), G () int32, and
        counts (N*T,) int32, the number of valid steps in context g at index g (0 beyond G).
        Jittable; one compilation per shape.
    """
    o, m = check_obs(obs, mask)
    return _contexts_jit(o, m, checks.check_int(history, "history", 1))


def data_params_impl(
    key: Array,
    obs: Array,
    mask: Array,
    num_states: Array,
    padded_states: int,
    smoothing: Array,
    jitter: Array,
    copy_weight: Array,
) -> BernoulliHMMParams:
    """The pure kernel of :func:`data_params` on validated obs (N, T, D) and mask (N, T), K
    traced inside ``padded_states`` (static) states; no checks."""
    f = _float()
    n, t, d = obs.shape
    kp = padded_states
    gid, g, counts = contexts_impl(obs, mask)
    k = jnp.asarray(num_states, jnp.int32)
    m_rows = n * t
    # Contexts by decreasing frequency, ties by context id (their lexicographic order).
    cid = jnp.arange(m_rows, dtype=jnp.int32)
    by_freq = jnp.lexsort((cid, -counts))  # by_freq[r]: context of frequency rank r
    rank = jnp.zeros(m_rows, jnp.int32).at[by_freq].set(cid)
    i = jnp.arange(kp, dtype=jnp.int32)
    real = i < k
    used = jnp.minimum(k, g)  # contexts that get a state
    prim = jnp.where(real, i % jnp.maximum(g, 1), 0)  # the frequency rank state i copies
    copies = jnp.where(prim < used, (k - 1 - prim) // jnp.maximum(g, 1) + 1, 1).astype(f)
    # Share of a context's incoming mass for each of its states: 1 for the first, copy_weight
    # for each copy, normalised.
    dup = (i >= g)[:, None]
    share = jnp.where(dup[:, 0], copy_weight, 1.0) / (1.0 + (copies - 1.0) * copy_weight)
    # One representative observation per context.
    flat_obs = obs.reshape(m_rows, d)
    flat_gid = gid.reshape(-1)
    rep = jnp.zeros((m_rows, d), f).at[jnp.where(flat_gid >= 0, flat_gid, m_rows)].set(
        flat_obs.astype(f), mode="drop")
    y = rep[by_freq[prim]]  # (Kp, D)
    u = jax.random.uniform(key, (kp, d), f)
    y = jnp.where(dup, (1.0 - jitter) * y + jitter * u, y)
    eps = 0.01
    emission = jnp.where(real[:, None], eps + (1.0 - 2 * eps) * y, 0.5)
    # Empirical counts between frequency ranks (only ranks < used have a state).
    st = jnp.where(gid >= 0, rank[jnp.maximum(gid, 0)], kp)  # (N, T) rank, kp if masked
    st = jnp.where(st < used, st, kp)
    a, b = st[:, :-1].reshape(-1), st[:, 1:].reshape(-1)
    ok = (a < kp) & (b < kp)
    pc = jnp.zeros((kp + 1, kp + 1), f).at[jnp.where(ok, a, kp), jnp.where(ok, b, kp)].add(1.0)
    pc = pc[:kp, :kp]
    c0 = jnp.zeros(kp + 1, f).at[st[:, 0]].add(1.0)[:kp]
    both = real[:, None] & real[None, :]
    trans = jnp.where(both, pc[prim[:, None], prim[None, :]] * share[None, :], 0.0)
    kf = k.astype(f)
    uniform = jnp.where(both, 1.0 / kf, 0.0)
    rows = trans.sum(-1, keepdims=True)
    emp = jnp.where(rows > 0, trans / jnp.where(rows > 0, rows, 1.0), uniform)
    transition = jnp.where(real[:, None], (1.0 - smoothing) * emp + smoothing * uniform,
                           jnp.eye(kp, dtype=f))
    init = jnp.where(real, c0[prim] * share, 0.0)
    init_emp = jnp.where(init.sum() > 0, init / jnp.maximum(init.sum(), 1e-30),
                         jnp.where(real, 1.0 / kf, 0.0))
    initial = jnp.where(real, (1.0 - smoothing) * init_emp + smoothing / kf, 0.0)
    return BernoulliHMMParams(initial, transition, emission)


_data_params_jit = jax.jit(data_params_impl, static_argnames=("padded_states",))


def data_params(
    key: Array,
    obs: ArrayLike,
    mask: ArrayLike | None,
    num_states: int | Array,
    *,
    padded_states: int | None = None,
    smoothing: float | Array = 0.01,
    jitter: float | Array = 0.1,
    copy_weight: float | Array = 1.0,
) -> BernoulliHMMParams:
    """Data-driven starting parameters: one hidden state per observed context.

    The statistics are the (observation, previous observation) pairs of the valid steps
    (:func:`observation_contexts`) and the counts of consecutive pairs:

    - contexts are ranked by how many valid steps they cover (ties: lower context id of
      :func:`observation_contexts` first; no randomness);
    - **K <= G** (G distinct contexts): state r is the context of rank r; the G - K rarest
      contexts get no state (EM then explains them with the nearest states);
    - **K > G**: states G, G+1, ... copy contexts 0, 1, ... again (state i copies rank
      ``i mod G``); a context's incoming counts (and first-step counts) are split among its
      states in the ratio 1 : ``copy_weight`` : ``copy_weight`` ... (1: equally), and copies
      get their emissions mixed with ``jitter`` of a uniform draw from ``key`` (the only use
      of the key) so EM can tell them apart;
    - emission of a state: its context's observation mapped to ``0.01 + 0.98 y``;
    - transition row: the empirical successor frequencies, ``(1 - smoothing) * empirical +
      smoothing * uniform`` over the K states (a row without successors, e.g. a last step, is
      uniform); initial: the first steps' contexts, smoothed the same way.

    Args:
        key: ``jax.random`` key (jitter of duplicate states only).
        obs: (N, T, D) binary observations. mask: (N, T) bool prefix mask or None.
        num_states: K >= 1 (static unless ``padded_states`` is given).
        padded_states: K_pad >= K (static) for a padded model whose states >= K are inert
            (initial 0, self-loop, emission 0.5, as in :func:`fit_em`), or None.
        smoothing: weight in [0, 1] of the uniform part of the initial and transition rows.
        jitter: weight in [0, 1] of the uniform draw in duplicate states' emissions.
        copy_weight: weight in [0, 1] of each duplicate state's share of its context's counts
            relative to the first state of that context (1: equal shares).

    Returns:
        :class:`BernoulliHMMParams` with K (or K_pad) states. Jittable; compiles once per shape.
    """
    o, m = check_obs(obs, mask)
    kp = _state_count(num_states, padded_states)
    for name, v in (("smoothing", smoothing), ("jitter", jitter), ("copy_weight", copy_weight)):
        if checks.is_concrete(v) and not 0.0 <= float(v) <= 1.0:
            raise ValueError(f"{name} must lie in [0, 1], got {v!r}")
    f = _float()
    return _data_params_jit(key, o, m, jnp.asarray(num_states, jnp.int32), kp,
                            jnp.asarray(smoothing, f), jnp.asarray(jitter, f),
                            jnp.asarray(copy_weight, f))
