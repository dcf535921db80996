"""Running one hrcjax job on several processes (hosts, GPUs) with ``jax.distributed``.

Infrastructure for the many-process sweeps (``docs/cluster.md``); it implements no thesis
section. Every process runs the same program on the same inputs;
:func:`hrcjax.sharding.shard_runs` then splits the runs of each sharded call over the devices
of *all* processes (the global ``jax.devices()``) and hands every process the whole result, and
only the writer (process 0, :func:`is_writer`) writes files.

:func:`initialize` must be called before any other JAX computation (even ``jax.devices()``):
JAX fixes its device list, and with it the process group, when its backends start. It takes
the coordinator (process 0's ``HOST:PORT``), the number of processes and this process's id,
either as arguments or from the environment:

* ``JAX_COORDINATOR_ADDRESS``, ``JAX_NUM_PROCESSES``, ``JAX_PROCESS_ID`` (``jax.distributed``
  itself reads the first, and ``JAX_LOCAL_DEVICE_IDS``; the other two are read here), or
* a SLURM step with more than one task (``srun``: ``SLURM_NTASKS`` > 1) or an Open MPI job
  (``mpirun``: ``OMPI_COMM_WORLD_SIZE`` > 1), whose parameters JAX's own cluster detection
  reads.

On CPU, cross-process computations need CPU collectives; :func:`initialize` selects gloo
(``jax_cpu_collectives_implementation``, this JAX's default) unless another implementation
was configured. With one process every function here is a cheap no-op.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import jax
import numpy as np

__all__ = ["agree_any", "barrier", "broadcast", "cluster_job", "initialize", "initialize_state",
           "is_writer", "process_count", "process_index"]

_ENV_VARS = ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID")
initialize_state: dict[str, bool] = {}
"""What :func:`initialize` decided: empty until it succeeds, then ``{"done": True, "multi": M}``
(M: it started or found a process group). Replacing it with ``{}`` makes the next call decide
again (tests)."""


def _env_int(name: str) -> int | None:
    value = os.environ.get(name, "").strip()
    if not value:
        return None
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"${name} must be an integer, got {value!r}") from None


def cluster_job() -> bool:
    """Whether a SLURM step or an Open MPI job of more than one task launched this process."""
    slurm = ("SLURM_JOB_ID", "SLURM_STEP_NODELIST", "SLURM_NTASKS", "SLURM_PROCID",
             "SLURM_LOCALID")
    if all(v in os.environ for v in slurm) and (_env_int("SLURM_NTASKS") or 1) > 1:
        return True
    return "OMPI_MCA_orte_hnp_uri" in os.environ and (_env_int("OMPI_COMM_WORLD_SIZE") or 1) > 1


def _explicit(coordinator: str | None, num_processes: int | None, process_id: int | None,
              names: Sequence[str]) -> tuple[str, int, int] | None:
    """The three parameters, all given (validated) or none (None); partial: ValueError."""
    given = {n: v for n, v in zip(names, (coordinator, num_processes, process_id), strict=True)
             if v is not None}
    if not given:
        return None
    missing = [n for n in names if n not in given]
    if missing:
        raise ValueError(f"multi-process runs need all of {', '.join(names)}; missing "
                         f"{', '.join(missing)}")
    assert coordinator is not None and num_processes is not None and process_id is not None
    host, _, port = coordinator.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"the coordinator must be HOST:PORT (process 0's address), got "
                         f"{coordinator!r}")
    if num_processes < 1 or not 0 <= process_id < num_processes:
        raise ValueError(f"need num_processes >= 1 and 0 <= process_id < num_processes, got "
                         f"num_processes={num_processes}, process_id={process_id}")
    return coordinator, int(num_processes), int(process_id)


def initialize(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    *,
    local_device_ids: int | Sequence[int] | None = None,
    timeout_s: int = 300,
) -> bool:
    """Joins this process to a multi-process JAX job (``jax.distributed.initialize``).

    Call it first, before any other JAX call; every process of the job calls it.

    Args:
        coordinator: ``HOST:PORT`` of process 0, which serves the coordination service there.
        num_processes: the number of processes ``P``.
        process_id: this process's id in ``0 .. P-1``.
        local_device_ids: restricts this process to these local devices (e.g. its GPU, when
            several processes share a node; default: JAX's choice, all local devices, or one
            GPU per task under SLURM / Open MPI).
        timeout_s: how long to wait for all processes to connect.

    Give all of ``coordinator``, ``num_processes`` and ``process_id`` or none. With none, the
    environment decides: ``JAX_NUM_PROCESSES=1`` is one process; in a SLURM step or Open MPI
    job of several tasks JAX's cluster detection supplies the parameters (any of the
    ``JAX_*`` variables that are set take precedence); elsewhere ``JAX_COORDINATOR_ADDRESS``,
    ``JAX_NUM_PROCESSES`` and ``JAX_PROCESS_ID`` give all three, or, unset, a one-process
    run. One process (``P = 1``) starts no process group.

    Returns:
        whether this is a multi-process run. A second call is a no-op returning the same.

    Raises:
        ValueError: some but not all of the three parameters were given (as arguments, or as
            the ``JAX_*`` variables), or they are malformed.
        RuntimeError: JAX's backends already started in this process (some JAX computation,
            or ``jax.devices()``, ran before this call), so it cannot join a process group.
    """
    if initialize_state.get("done"):
        return initialize_state["multi"]
    if jax.distributed.is_initialized():  # someone called jax.distributed.initialize directly
        initialize_state.update(done=True, multi=jax.process_count() > 1)
        return initialize_state["multi"]
    params = _explicit(coordinator, num_processes, process_id,
                       ("coordinator", "num_processes", "process_id"))
    auto = False
    if params is None:
        if _env_int("JAX_NUM_PROCESSES") == 1:
            params = ("", 1, 0)
        elif cluster_job():
            # SLURM / Open MPI: JAX's cluster detection fills in what the JAX_* variables
            # leave unset (jax.distributed itself reads $JAX_COORDINATOR_ADDRESS).
            auto = True
            n_env, id_env = _env_int("JAX_NUM_PROCESSES"), _env_int("JAX_PROCESS_ID")
        else:
            params = _explicit(os.environ.get("JAX_COORDINATOR_ADDRESS") or None,
                               _env_int("JAX_NUM_PROCESSES"), _env_int("JAX_PROCESS_ID"),
                               _ENV_VARS)
            if params is None:
                params = ("", 1, 0)
    if params is not None and params[1] == 1:
        initialize_state.update(done=True, multi=False)
        return False
    # Cross-process computations on CPU devices need a CPU collectives implementation; gloo
    # (over TCP, via the coordination service) needs nothing beyond jaxlib.
    if jax.config.jax_cpu_collectives_implementation is None:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    kwargs: dict[str, Any] = {"local_device_ids": local_device_ids,
                              "initialization_timeout": int(timeout_s)}
    if auto:
        kwargs.update(num_processes=n_env, process_id=id_env)
    else:
        assert params is not None
        kwargs.update(coordinator_address=params[0], num_processes=params[1],
                      process_id=params[2])
    try:
        jax.distributed.initialize(**kwargs)
    except RuntimeError as e:
        if "must be called before" in str(e):
            raise RuntimeError(
                "hrcjax.distributed.initialize() must run before any other JAX call (a "
                "computation, jax.devices(), jax.device_put, ...): JAX's backends already "
                "started in this process, so it cannot join a multi-process job") from e
        raise
    initialize_state.update(done=True, multi=True)
    return True


def process_index() -> int:
    """This process's index (0 in a one-process run)."""
    return jax.process_index()


def process_count() -> int:
    """The number of processes of the job (1 in a one-process run)."""
    return jax.process_count()


def is_writer() -> bool:
    """Whether this process writes the job's files (process 0)."""
    return jax.process_index() == 0


def agree_any(flag: bool) -> bool:
    """True on every process if any process passed True (a cross-process all-gather; every
    process must call it). With one process: ``flag``."""
    if jax.process_count() == 1:
        return bool(flag)
    from jax.experimental import multihost_utils

    flags = multihost_utils.process_allgather(np.asarray(bool(flag), np.int32))
    return bool(np.any(flags))


def broadcast(tree: Any) -> Any:
    """Process 0's values of a pytree of arrays (same shapes and dtypes on every process),
    returned on every process as NumPy arrays; every process must call it. With one process:
    ``tree`` itself."""
    if jax.process_count() == 1:
        return tree
    from jax.experimental import multihost_utils

    return multihost_utils.broadcast_one_to_all(tree)


def barrier(name: str) -> None:
    """Waits until every process reached the barrier of the same ``name``. With one
    process: returns at once."""
    if jax.process_count() == 1:
        return
    from jax.experimental import multihost_utils

    multihost_utils.sync_global_devices(name)
