"""Input validation shared by the HMM emission models (thesis Secs 4.1.2-4.1.3, 3.4.2).

The Bernoulli task model (:mod:`hrcjax.hmm.bernoulli`) and the Gaussian motion-primitive model
(:mod:`hrcjax.hmm.gaussian`) take the same kinds of input: observations (N, T, D), a prefix mask
(N, T), Markov parameters, Dirichlet pseudo-counts and static sizes. This module checks them in
one way for both, so that both APIs behave alike and both run eagerly and under ``jit``/``vmap``:

* Host checks (values, NaN, 0/1, prefix masks, probabilities summing to 1) run only on
  *concrete* inputs (NumPy arrays, Python numbers, committed ``jax.Array`` s); a traced input
  gets only the checks its static shape allows. Errors are ``ValueError`` s naming the argument
  and, where it helps, the sequence / step / feature index of the first bad entry.
* Concrete inputs come back as NumPy arrays in JAX's default float type (they go straight into
  the jitted kernels, which is cheaper than eager ``jnp`` conversions); traced inputs come back
  as traced arrays of the same dtype. Observations at masked steps are replaced by 0 either way,
  so NaN padding cannot leak into a matrix product.
"""

from __future__ import annotations

import operator
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hrcjax.io.limits import check_size
from hrcjax.tracing import is_concrete

Array = jax.Array
ArrayLike = Any

__all__ = [
    "float_dtype",
    "is_concrete",
    "check_int",
    "check_mask",
    "check_obs",
    "check_pseudocount",
    "check_markov",
    "check_matrix",
    "check_sample_sizes",
    "check_fit_memory",
    "fit_memory_bytes",
]


def float_dtype() -> Any:
    """JAX's default float type: float32, or float64 inside ``jax.enable_x64(True)``."""
    return jnp.result_type(float)


def check_int(value: Any, name: str, minimum: int = 0) -> int:
    """A static integer ``>= minimum`` (Python or NumPy int, or an integral float).

    Raises:
        ValueError: naming ``name`` when ``value`` is traced, not integral or too small.
    """
    if not is_concrete(value):
        raise ValueError(f"{name} must be a static Python integer, got a traced value")
    try:
        iv = operator.index(value) if not isinstance(value, float) else int(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}") from None
    if iv != value or iv < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return iv


def check_sample_sizes(num_sequences: Any, num_steps: Any) -> tuple[int, int]:
    """``(N, T)`` for ``sample``: static integers, both >= 1 (the same rule for every model)."""
    return check_int(num_sequences, "num_sequences", 1), check_int(num_steps, "num_steps", 1)


def fit_memory_bytes(num_states: int, num_sequences: int, num_steps: int, num_features: int,
                     num_restarts: int = 1, itemsize: int | None = None) -> int:
    """The working set of an EM fit (Sec 4.1.3) in bytes, counted from its largest arrays:
    per restart the forward, backward and posterior messages ``3 N T K``, the emission terms
    ``N T K``, and the ``(K, K)`` transition matrix with its expected counts, ``(K, D)``
    emissions, times ``num_restarts`` (restarts run side by side)."""
    size = float_dtype().itemsize if itemsize is None else itemsize
    k, n, t, d = num_states, num_sequences, num_steps, num_features
    return int(size * num_restarts * (4 * n * t * k + 3 * k * k + 2 * k * d))


def check_fit_memory(num_states: int, num_sequences: int, num_steps: int, num_features: int,
                     num_restarts: int = 1, what: str = "num_states") -> None:
    """Refuses a fit whose arrays (:func:`fit_memory_bytes`) would exceed the memory limit
    (:func:`hrcjax.io.limits.memory_limit`, ``$HRCJAX_MEMORY_LIMIT``), before any is allocated.

    Raises:
        hrcjax.io.limits.SizeLimitError: (a ``ValueError``) naming ``what`` (the argument or
            option), the sizes, the memory needed and the limit.
    """
    check_size(fit_memory_bytes(num_states, num_sequences, num_steps, num_features,
                                num_restarts),
               f"{what} {num_states}: the fit of K = {num_states} states to N = "
               f"{num_sequences} recordings x T = {num_steps} steps x D = {num_features} "
               f"features ({num_restarts} restart{'s' if num_restarts != 1 else ''})")


def _first_index(bad: np.ndarray) -> tuple[int, ...]:
    return tuple(int(i) for i in np.unravel_index(int(np.argmax(bad)), bad.shape))


def check_mask(mask: ArrayLike | None, n: int, t: int, name: str = "mask") -> Array:
    """A boolean (N, T) prefix mask; None means every step is valid.

    Concrete masks must be boolean or 0/1 and every row a prefix (True for the first L_n steps,
    then False); a traced mask only has its shape checked.
    """
    if mask is None:
        return np.ones((n, t), bool)
    if not is_concrete(mask):
        if mask.shape != (n, t):
            raise ValueError(f"{name} must have shape (N, T) = ({n}, {t}), got {mask.shape}")
        return mask.astype(bool)
    m = np.asarray(mask)
    if m.shape != (n, t):
        raise ValueError(f"{name} must have shape (N, T) = ({n}, {t}) to match obs, got {m.shape}")
    if m.dtype != bool:
        if not np.all(np.isin(m, (0, 1))):
            raise ValueError(f"{name} must be boolean (or 0/1)")
        m = m.astype(bool)
    if t > 1:
        rise = m[:, 1:] & ~m[:, :-1]
        if np.any(rise):
            row, step = _first_index(rise)
            raise ValueError(
                f"{name} rows must be prefixes (True for the first L_n steps, then False); "
                f"sequence {row} has a valid step {step + 1} after a masked one"
            )
    return m


def check_obs(
    obs: ArrayLike, mask: ArrayLike | None, *, binary: bool, name: str = "obs"
) -> tuple[Array, Array]:
    """Observations (N, T, D) and their mask; returns ``(obs as float, zero at masked, mask)``.

    Args:
        obs: (N, T, D) numeric or bool array, N, T, D >= 1.
        mask: (N, T) prefix mask or None (see :func:`check_mask`).
        binary: True: values at valid steps must be 0 or 1 (Bernoulli); False: they must be
            finite (Gaussian).
        name: the argument's name in error messages.

    Raises:
        ValueError: wrong rank, empty axes, non-numeric dtype, a bad mask, or (concrete obs and
            mask only) a NaN / non-binary / non-finite value at a valid step, naming its
            sequence, step and feature.
    """
    f = float_dtype()
    shape = tuple(np.shape(obs))
    if len(shape) != 3:
        raise ValueError(f"{name} must have shape (N, T, D) (3 dimensions), got shape {shape}")
    if min(shape) < 1:
        raise ValueError(f"{name} must have N, T, D >= 1, got shape {shape}")
    n, t, _ = shape
    m = check_mask(mask, n, t)
    if not is_concrete(obs, m):
        dtype = jnp.result_type(obs)
        if not (jnp.issubdtype(dtype, jnp.number) or dtype == jnp.bool_):
            raise ValueError(f"{name} must be numeric, got dtype {dtype}")
        return jnp.where(m[..., None], obs, 0).astype(f), m
    o = np.asarray(obs)
    if not (np.issubdtype(o.dtype, np.number) or o.dtype == bool):
        raise ValueError(f"{name} must be numeric, got dtype {o.dtype}")
    valid = np.broadcast_to(m[..., None], o.shape)
    if np.issubdtype(o.dtype, np.inexact):
        bad = valid & ~np.isfinite(o)
        if np.any(bad):
            s, st, d = _first_index(bad)
            raise ValueError(
                f"{name} contains NaN or inf at a valid (unmasked) step: sequence {s}, step "
                f"{st}, feature {d}"
            )
    if binary:
        bad = valid & (o != 0) & (o != 1)
        if np.any(bad):
            s, st, d = _first_index(bad)
            raise ValueError(
                f"{name} must be binary (0/1) at valid steps; sequence {s}, step {st}, feature "
                f"{d} holds {o[s, st, d]!r}"
            )
    return np.where(m[..., None], o, 0).astype(f), m


def check_pseudocount(value: ArrayLike, shape: tuple[int, ...], name: str) -> Array:
    """Dirichlet / Beta pseudo-counts broadcast to ``shape``; concrete values must be >= 0."""
    f = float_dtype()
    if not is_concrete(value):
        try:
            return jnp.broadcast_to(jnp.asarray(value, f), shape)
        except ValueError:
            raise ValueError(
                f"{name} must broadcast to shape {shape}, got {jnp.shape(value)}"
            ) from None
    a = np.asarray(value, dtype=np.float64)
    try:
        a = np.broadcast_to(a, shape)
    except ValueError:
        raise ValueError(f"{name} must broadcast to shape {shape}, got {a.shape}") from None
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"{name} must be finite and >= 0")
    return np.ascontiguousarray(a, f)


def _check_probabilities(a: np.ndarray, name: str, atol: float) -> None:
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    if np.any(a < 0) or np.any(a > 1):
        raise ValueError(f"{name} entries must be probabilities in [0, 1]")
    sums = a.sum(-1)
    if np.any(np.abs(sums - 1.0) > atol):
        if a.ndim == 1:
            raise ValueError(f"{name} must sum to 1, sums to {sums:.6g}")
        bad = int(np.argmax(np.abs(sums - 1.0)))
        raise ValueError(f"{name} rows must sum to 1; row {bad} sums to {sums[bad]:.6g}")


def check_markov(
    initial: ArrayLike, transition: ArrayLike, atol: float = 1e-4
) -> tuple[Array, Array]:
    """The Markov part of a ``create()``: ``initial`` (K,) and ``transition`` (K, K).

    Shapes are always checked; concrete values must be finite probabilities with ``initial``
    and every transition row summing to 1 within ``atol``. Returns both in the default float
    type (NumPy for concrete inputs).
    """
    f = float_dtype()
    init_shape, trans_shape = tuple(np.shape(initial)), tuple(np.shape(transition))
    if len(init_shape) != 1:
        raise ValueError(f"initial must have 1 dimension(s), got shape {init_shape}")
    if len(trans_shape) != 2:
        raise ValueError(f"transition must have 2 dimension(s), got shape {trans_shape}")
    k = init_shape[0]
    if k < 1:
        raise ValueError("initial must have at least one state (K >= 1)")
    if trans_shape != (k, k):
        raise ValueError(f"transition must have shape (K, K) = ({k}, {k}), got {trans_shape}")
    out = []
    for name, x in (("initial", initial), ("transition", transition)):
        if is_concrete(x):
            a = np.asarray(x, np.float64)
            _check_probabilities(a, name, atol)
            out.append(a.astype(f))
        else:
            out.append(jnp.asarray(x, f))
    return out[0], out[1]


def check_matrix(
    x: ArrayLike, name: str, k: int, d: int | None = None, *, probabilities: bool = False
) -> Array:
    """A (K, D) parameter matrix (D >= 1; D free when ``d`` is None); concrete values finite
    (and in [0, 1] when ``probabilities``)."""
    got = tuple(np.shape(x))
    if len(got) != 2:
        raise ValueError(f"{name} must have 2 dimension(s), got shape {got}")
    want_d = got[1] if d is None else d
    if got[0] != k or got[1] != want_d or got[1] < 1:
        raise ValueError(
            f"{name} must have shape (K, D) with K = {k}"
            + ("" if d is None else f", D = {d}")
            + f", D >= 1, got {got}"
        )
    if not is_concrete(x):
        return jnp.asarray(x, float_dtype())
    a = np.asarray(x, np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    if probabilities and (np.any(a < 0) or np.any(a > 1)):
        raise ValueError(f"{name} entries must be probabilities in [0, 1]")
    return a.astype(float_dtype())
