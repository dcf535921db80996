"""Sharding a batched computation's leading (runs / seeds) axis across devices and processes.

Infrastructure shared by the Ch 4 sweeps (:mod:`hrcjax.experiments.ch4`) and the Ch 5 learners
(:mod:`hrcjax.rl`); it implements no thesis section itself.

Sweeps in hrcjax are functions vmapped over a leading axis of independent runs (one PRNG key
per run). :func:`shard_runs` runs such a function with that axis split across a list of devices
(or a 1-D mesh): it pads the axis to a multiple of the device count by repeating the last run,
places the inputs with a ``NamedSharding`` over a ``"runs"`` mesh axis, calls the jitted
function (its computation follows the inputs' sharding), and cuts the padding off again.
:func:`per_device` makes such a function each device's own program (a ``shard_map``), for
loops whose length depends on the runs.

The devices may belong to several processes (a ``jax.distributed`` job, see
:mod:`hrcjax.distributed` and ``docs/cluster.md``): every process then makes the same call
with the same, whole inputs; each builds the global input arrays from its copy (placing the
rows of its own devices, no communication), and every process gets the whole output back (an
all-gather), as NumPy arrays.

What a run computes does not depend on the other runs, but its float rounding can depend on
how many runs one device computes together: XLA compiles a vmapped reduction (e.g. a sum over
a run's ``(104, 16)`` array) into different code for different batch shapes, so a run's float
sums can differ in the last bits between ``R`` runs on one device and ``R / n`` on each of
``n``. Integers and other exact results are identical. ``runs_per_device=B`` makes every device
compute exactly ``B`` runs per call (the runs are computed in consecutive steps of ``B`` per
device), so results are bit-identical for any number of devices and processes with the same
``B``, and to the unsharded call with batches of ``B`` runs.

Test it on a CPU-only machine with forced host devices::

    XLA_FLAGS=--xla_force_host_platform_device_count=4 python -m pytest tests/test_sharding.py
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

__all__ = ["default_devices", "make_mesh", "per_device", "shard_runs", "use_cpu_cores"]

_AXIS = "runs"


def make_mesh(devices: Sequence[jax.Device] | Mesh | None = None) -> Mesh:
    """A 1-D mesh named ``"runs"`` over ``devices`` (default: ``jax.devices()``, every device
    of every process)."""
    if isinstance(devices, Mesh):
        if devices.axis_names != (_AXIS,):
            # Flatten any mesh into a 1-D runs mesh over the same devices.
            return Mesh(np.asarray(devices.devices).reshape(-1), (_AXIS,))
        return devices
    devs = list(jax.devices() if devices is None else devices)
    if not devs:
        raise ValueError("shard_runs needs at least one device")
    return Mesh(np.asarray(devs), (_AXIS,))


def per_device(fn: Callable[..., Any], devices: Sequence[jax.Device] | Mesh | None = None,
               num_replicated: int = 0) -> Callable[..., Any]:
    """``fn`` as each device's own program (``jax.shard_map`` over the runs axis of
    :func:`make_mesh` ``(devices)``): its first argument is split along the runs axis, the next
    ``num_replicated`` arguments are whole on every device, and every output is split along the
    runs axis. Wrap it in ``jax.jit`` and pass it to :func:`shard_runs`.

    For functions whose runs never interact but whose work depends on the data, e.g. a
    ``while_loop`` that runs until every run is done: under plain ``jit`` of the vmapped
    function XLA's partitioner makes the loop condition global, so every device waits for the
    others (an all-reduce) at every iteration; here each device ends its loop when its own runs
    are done. The results are those of the vmapped function on each device's runs."""
    mesh = make_mesh(devices)
    specs = (PartitionSpec(_AXIS),) + (PartitionSpec(),) * int(num_replicated)
    # check_vma=False: fn has no collectives, and loops whose carry starts from constants (not
    # device-varying) would otherwise need every initial value marked as varying.
    return jax.shard_map(fn, mesh=mesh, in_specs=specs, out_specs=PartitionSpec(_AXIS),
                         check_vma=False)


def default_devices() -> list[jax.Device] | None:
    """This process's devices when it has more than one (several GPUs, or CPU devices made by
    :func:`use_cpu_cores`), else None (a plain one-device call)."""
    devs = jax.local_devices()
    return list(devs) if len(devs) > 1 else None


def use_cpu_cores(num_devices: int | None = None) -> int:
    """Splits the host CPU into ``num_devices`` JAX devices (default: ``$HRCJAX_CPU_DEVICES``,
    else 2 on a machine with at least 2 cores), so that a sweep sharded over them
    (:func:`default_devices`) keeps every core busy: one device's computation of a Ch 4 unit
    (sequential scans of batched products) used 1.5 of 2 cores, two devices 1.9
    (docs/benchmarks.md). A no-op (returning the current count) when the user has
    set the CPU device count (``XLA_FLAGS``' ``xla_force_host_platform_device_count``,
    ``JAX_NUM_CPU_DEVICES``) or JAX's backends have already started; call it before any JAX
    computation. ``HRCJAX_CPU_DEVICES=1`` keeps one device."""
    import os

    if num_devices is None:
        text = os.environ.get("HRCJAX_CPU_DEVICES", "")
        num_devices = int(text) if text.strip() else min(2, os.cpu_count() or 1)
    user_set = ("xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", "")
                or "JAX_NUM_CPU_DEVICES" in os.environ)
    if num_devices > 1 and not user_set:
        try:
            jax.config.update("jax_num_cpu_devices", int(num_devices))
        except RuntimeError:  # backends already initialised: keep them as they are
            pass
    return int(jax.config.jax_num_cpu_devices)


def _pad(x: Any, n_pad: int) -> Any:
    """``x`` with its last row repeated ``n_pad`` times, made on the host (eager jnp ops would
    compile a small program for every new shape)."""
    if n_pad == 0:
        return x
    if _is_key(x):
        kd = _pad(np.asarray(jax.random.key_data(x)), n_pad)
        return jax.random.wrap_key_data(kd, impl=jax.random.key_impl(x))
    h = np.asarray(x)
    return np.concatenate([h, np.repeat(h[-1:], n_pad, axis=0)], axis=0)


def _first(parts: Sequence[Any], r: int) -> Any:
    """The first ``r`` rows of an output's ``parts`` joined along the runs axis: a NumPy
    array (PRNG keys: a key array)."""
    if _is_key(parts[0]):
        return (parts[0] if len(parts) == 1 else jnp.concatenate(parts, axis=0))[:r]
    return np.concatenate([np.asarray(q) for q in parts], axis=0)[:r]


def _spans_processes(mesh: Mesh) -> bool:
    """Whether ``mesh`` holds devices this process cannot address (other processes')."""
    me = jax.process_index()
    return any(d.process_index != me for d in mesh.devices.flat)


def _is_key(x: Any) -> bool:
    return isinstance(x, jax.Array) and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def _host(x: Any) -> np.ndarray:
    """The whole of ``x`` as a NumPy array on this process (PRNG keys: their key data)."""
    if _is_key(x):
        x = jax.random.key_data(x)
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(x, tiled=True)
    return np.asarray(x)


def _global_input(data: np.ndarray, sharding: NamedSharding, impl: Any) -> jax.Array:
    """The global array, split along the runs axis, of ``data``, which every process holds
    whole (identically): each process places the rows of its own devices. ``impl``: the PRNG
    implementation when ``data`` is key data, else None."""
    arr = jax.make_array_from_callback(data.shape, sharding, lambda idx: data[idx])
    return arr if impl is None else jax.random.wrap_key_data(arr, impl=impl)


@functools.lru_cache(maxsize=256)
def _replicate_fn(mesh: Mesh, is_key: tuple[bool, ...]) -> Callable[[list], list]:
    """A jitted copy of every output to every device of ``mesh`` (so to every process), PRNG
    keys as key data; cached, so repeat calls reuse its compilation."""

    def replicate(leaves: list) -> list:
        return [jax.random.key_data(x) if k else x for x, k in zip(leaves, is_key, strict=True)]

    return jax.jit(replicate, out_shardings=NamedSharding(mesh, PartitionSpec()))


def _shard_across_processes(fn: Callable[..., Any], batched: Any, static_args: tuple,
                            mesh: Mesh, r: int, step: int) -> Any:
    sharding = NamedSharding(mesh, PartitionSpec(_AXIS))
    leaves, treedef = jax.tree.flatten(batched)
    impls = [jax.random.key_impl(x) if _is_key(x) else None for x in leaves]
    n_pad = (-r) % step
    host = []
    for x in leaves:
        data = _host(x)
        if n_pad:
            data = np.concatenate([data, np.repeat(data[-1:], n_pad, axis=0)], axis=0)
        host.append(data)
    parts = []
    for start in range(0, r + n_pad, step):
        chunk = [_global_input(h[start:start + step], sharding, impl)
                 for h, impl in zip(host, impls, strict=True)]
        out_leaves, out_tree = jax.tree.flatten(fn(jax.tree.unflatten(treedef, chunk),
                                                   *static_args))
        out_impls = [jax.random.key_impl(x) if _is_key(x) else None for x in out_leaves]
        # Dispatch every step before waiting for any result.
        parts.append(_replicate_fn(mesh, tuple(i is not None for i in out_impls))(out_leaves))
    outs = [np.concatenate([np.asarray(x.addressable_data(0)) for x in p], axis=0)[:r]
            for p in zip(*parts, strict=True)]
    outs = [o if impl is None else jax.random.wrap_key_data(o, impl=impl)
            for o, impl in zip(outs, out_impls, strict=True)]
    return jax.tree.unflatten(out_tree, outs)


def shard_runs(
    fn: Callable[..., Any],
    batched: Any,
    *static_args: Any,
    devices: Sequence[jax.Device] | Mesh | None = None,
    runs_per_device: int | None = None,
) -> Any:
    """Calls ``fn(batched, *static_args)`` with ``batched``'s leading axis split across devices.

    Args:
        fn: a jitted function whose first argument is a pytree of arrays sharing a leading
            runs axis ``R`` (e.g. PRNG keys ``(R,)``) and whose outputs all have that leading
            axis, typically ``jax.jit(jax.vmap(per_run))`` kept at module level so repeated
            calls reuse its compilation. The remaining arguments are passed through unchanged.
        batched: pytree of arrays with leading axis ``R``.
        *static_args: further arguments of ``fn``.
        devices: device list or mesh; ``None`` uses every device (``jax.devices()``: all
            processes' in a multi-process run). With one device this is a plain jitted call.
        runs_per_device: ``B``: call ``fn`` on ``B`` runs per device at a time (consecutive
            steps of ``B * n_devices`` runs, the last padded), so the results do not depend on
            the number of devices or processes, even in float rounding (module docstring).
            ``None``: one call with ``ceil(R / n_devices)`` runs per device.

    Returns:
        ``fn``'s output, leading axis ``R``, as NumPy arrays (PRNG keys as key arrays). When
        the devices span several processes (:mod:`hrcjax.distributed`), every process must
        make the same call with the same ``batched`` (each holds it whole); each then gets the
        whole output (PRNG keys on its default device).
    """
    mesh = make_mesh(devices)
    n_dev = mesh.devices.size
    sizes = {x.shape[0] for x in jax.tree.leaves(batched)}
    if len(sizes) != 1:
        raise ValueError(f"all batched inputs need the same leading axis, got sizes {sizes}")
    (r,) = sizes
    if runs_per_device is not None and int(runs_per_device) < 1:
        raise ValueError(f"runs_per_device must be >= 1, got {runs_per_device}")
    per_device = max(1, -(-r // n_dev)) if runs_per_device is None else int(runs_per_device)
    step = n_dev * per_device  # runs per call of fn
    if _spans_processes(mesh):
        if r == 0:
            raise ValueError("shard_runs across processes needs at least one run")
        return _shard_across_processes(fn, batched, static_args, mesh, r, step)
    sharding = NamedSharding(mesh, PartitionSpec(_AXIS))
    n_pad = (-r) % step
    padded = jax.tree.map(lambda x: _pad(x, n_pad), batched)
    if runs_per_device is None or step == r + n_pad:
        padded = jax.device_put(padded, sharding)
        # A jitted ``fn`` compiles once per input sharding and follows the inputs' placement.
        out = fn(padded, *static_args)
        return jax.tree.map(lambda x: _first([x], r), out)
    parts = []
    for start in range(0, r + n_pad, step):
        # host arrays are sliced on the host; keys by dynamic_slice, one compilation for every
        # step (a static slice compiles per start)
        chunk = jax.tree.map(lambda x, s=start: x[s:s + step] if isinstance(x, np.ndarray)
                             else jax.lax.dynamic_slice_in_dim(x, s, step), padded)
        parts.append(fn(jax.device_put(chunk, sharding), *static_args))
    return jax.tree.map(lambda *p: _first(p, r), *parts)
