"""Sharding a batched computation's leading (runs / seeds) axis across devices.

Infrastructure shared by the Ch 4 sweeps (:mod:`hrcjax.experiments.ch4`) and the Ch 5 learners
(:mod:`hrcjax.rl`); it implements no thesis section itself.

Sweeps in hrcjax are functions vmapped over a leading axis of independent runs (one PRNG key
per run). :func:`shard_runs` runs such a function with that axis split across a list of devices
(or a 1-D mesh): it pads the axis to a multiple of the device count by repeating the last run,
places the inputs with a ``NamedSharding`` over a ``"runs"`` mesh axis, calls the jitted
function (its computation follows the inputs' sharding), and cuts the padding off again. Each
run computes exactly what it computes on one device, so results are identical to the unsharded
call for the same keys.

Test it on a CPU-only machine with forced host devices::

    XLA_FLAGS=--xla_force_host_platform_device_count=4 python -m pytest tests/test_sharding.py
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

__all__ = ["make_mesh", "shard_runs"]

_AXIS = "runs"


def make_mesh(devices: Sequence[jax.Device] | Mesh | None = None) -> Mesh:
    """A 1-D mesh named ``"runs"`` over ``devices`` (default: all local devices)."""
    if isinstance(devices, Mesh):
        if devices.axis_names != (_AXIS,):
            # Flatten any mesh into a 1-D runs mesh over the same devices.
            return Mesh(np.asarray(devices.devices).reshape(-1), (_AXIS,))
        return devices
    devs = list(jax.devices() if devices is None else devices)
    if not devs:
        raise ValueError("shard_runs needs at least one device")
    return Mesh(np.asarray(devs), (_AXIS,))


def _pad(x: Any, n_pad: int) -> Any:
    if n_pad == 0:
        return x
    return jnp.concatenate([x, jnp.repeat(x[-1:], n_pad, axis=0)], axis=0)


def shard_runs(
    fn: Callable[..., Any],
    batched: Any,
    *static_args: Any,
    devices: Sequence[jax.Device] | Mesh | None = None,
) -> Any:
    """Calls ``fn(batched, *static_args)`` with ``batched``'s leading axis split across devices.

    Args:
        fn: a jitted function whose first argument is a pytree of arrays sharing a leading
            runs axis ``R`` (e.g. PRNG keys ``(R,)``) and whose outputs all have that leading
            axis, typically ``jax.jit(jax.vmap(per_run))`` kept at module level so repeated
            calls reuse its compilation. The remaining arguments are passed through unchanged.
        batched: pytree of arrays with leading axis ``R``.
        *static_args: further arguments of ``fn``.
        devices: device list or mesh; ``None`` uses every local device. With one device this
            is a plain jitted call.

    Returns:
        ``fn``'s output, leading axis ``R``, identical to the unsharded call.
    """
    mesh = make_mesh(devices)
    n_dev = mesh.devices.size
    sizes = {x.shape[0] for x in jax.tree.leaves(batched)}
    if len(sizes) != 1:
        raise ValueError(f"all batched inputs need the same leading axis, got sizes {sizes}")
    (r,) = sizes
    n_pad = (-r) % n_dev
    padded = jax.tree.map(lambda x: _pad(x, n_pad), batched)
    sharding = NamedSharding(mesh, PartitionSpec(_AXIS))
    padded = jax.device_put(padded, sharding)
    # A jitted ``fn`` compiles once per input sharding and follows the inputs' placement.
    out = fn(padded, *static_args)
    return jax.tree.map(lambda x: x[:r], out)
