"""Many processes: 2 processes on 127.0.0.1 (CPU, gloo collectives) give the 1-process results.

The workers run the same script as the 1-process reference (:data:`WORKER`): a toy vmapped
function through :func:`hrcjax.sharding.shard_runs`, a tiny :func:`hrcjax.experiments.ch4.
sweep_states` and :func:`hrcjax.rl.train_curves`, each twice (the repeat must compile
nothing). The reference is one process with as many forced host devices as the two workers
have together (the learner: on one device, as a plain one-process run), and must agree bit
for bit. The reference also runs the toy on one device: identical with ``runs_per_device``,
to rounding without (floats round with the number of runs per device, :mod:`hrcjax.sharding`).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from hrcjax import distributed as hd

WORKER = textwrap.dedent("""
    import dataclasses, sys
    pid, port, ndev, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    import jax
    jax.config.update("jax_num_cpu_devices", ndev)
    from hrcjax import distributed as hd
    if pid >= 0:
        assert hd.initialize(f"127.0.0.1:{port}", 2, pid, timeout_s=60)
        assert hd.initialize() is True  # a second call is a no-op
        assert hd.process_count() == 2 and hd.process_index() == pid
        assert len(jax.devices()) == 2 * ndev and len(jax.local_devices()) == ndev
    else:
        assert hd.initialize() is False and hd.process_count() == 1
    import jax.numpy as jnp, numpy as np
    from jax import monitoring
    from hrcjax.experiments import ch4
    from hrcjax.rl import algorithm_config, build_env, train_curves
    from hrcjax.sharding import shard_runs
    from hrcjax.tasks.htm import Leaf, Parallel, Sequential, Task
    from hrcjax.tasks.preference_sets import JointPreferenceSet

    compiles = []
    monitoring.register_event_duration_secs_listener(
        lambda ev, d, **kw: compiles.append(ev)
        if ev == "/jax/core/compile/backend_compile_duration" else None)
    res = {}
    if pid >= 0:
        res["agree_some"] = hd.agree_any(pid == 1)
        res["agree_none"] = hd.agree_any(False)
        res["broadcast"] = hd.broadcast({"v": np.array([pid, 7], np.int32)})["v"]
        hd.barrier("start")

    def per_run(b):
        x = jax.random.normal(b["key"], (104, 16)) + b["shift"]
        return {"sum": x.sum(), "x": x, "key": jax.random.split(b["key"])[0],
                "count": (x > 0).sum()}

    toy = jax.jit(jax.vmap(per_run))
    cfg = dataclasses.replace(ch4.EXPERIMENTS["fig4_5"], num_train=8, label_counts=(2,),
                              states=(4,), runs=4, num_test=2, em_iters=3)
    task = Task("t", Sequential((Parallel((Leaf("a"), Leaf("b"))), Leaf("c"))))
    prefs = JointPreferenceSet("p", ("x", "y", "no action"), ("u", "no action"),
        {"a": (("x", "u"),), "b": (("y", "no action"),), "c": (("x", "no action"),)})
    env = build_env(task, prefs, "human_watch", observation="state")
    acfg = algorithm_config("human_watch")
    parts = sys.argv[5].split(",")
    # The reference (one process) computes the toy also on one device, and the learner on one
    # device only (the plain one-process run; its outputs are integers).
    toy_devices = {"": jax.devices()} | ({"one_": jax.devices()[:1]} if pid < 0 else {})
    rl_devices = jax.devices() if pid >= 0 else jax.devices()[:1]

    def run_all(seed, k, tag):
        if "toy" in parts:
            for name, d in toy_devices.items():
                b = {"key": jax.random.split(jax.random.key(seed), 7),
                     "shift": jnp.arange(7.0, dtype=jnp.float32)}
                for rpd in (None, 2):   # toy_*: one step, toy2_*: 2 runs per device per step
                    o = shard_runs(toy, b, devices=d, runs_per_device=rpd)
                    o["key"] = jax.random.key_data(o["key"])
                    res.update({f"{tag}{name}toy{rpd or ''}_{n}": np.asarray(v)
                                for n, v in o.items()})
        if "ch4" in parts:
            o = ch4.sweep_states(cfg, k, jax.random.split(jax.random.key(seed), 4), jax.devices())
            res.update({f"{tag}ch4_{n}": v for n, v in o.items()})
        if "rl" in parts:
            o = train_curves(jax.random.key(seed), env, acfg, [1, 3], n_seeds=4, n_test=2,
                             devices=rl_devices)
            res.update({f"{tag}rl_{n}": v for n, v in o.items()})

    run_all(0, 4, "")
    n_first = len(compiles)
    run_all(1, 5, "again_")  # new keys; K = 5 pads to the same number of states as K = 4
    res["compiles_first"] = n_first
    res["compiles_again"] = len(compiles) - n_first
    if pid <= 0:
        assert hd.is_writer()
        np.savez(out, **res)
    else:
        assert not hd.is_writer()
        np.savez(out.replace(".npz", f"_{pid}.npz"), **res)
    if pid >= 0:
        hd.barrier("end")
    print("OK", flush=True)
""")

_TIMEOUT = 150  # s, each launch: a hung collective fails the test instead of hanging


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("JAX_", "SLURM_", "OMPI_")) and k != "XLA_FLAGS"}
    env.update(JAX_PLATFORMS="cpu", HRCJAX_CACHE="off")
    return env


def _launch(script, tmp_path, pids, ndev, out, parts):
    """Starts one worker per process id; waits for all (killing all on a timeout or a
    failure) and returns their combined logs."""
    port = _free_port()
    procs, logs = [], []
    for pid in pids:
        log = open(tmp_path / f"log_{pid}_{ndev}.txt", "w+")  # closed below
        logs.append(log)
        procs.append(subprocess.Popen(
            [sys.executable, str(script), str(pid), str(port), str(ndev), str(out), parts],
            env=_env(), stdout=log, stderr=subprocess.STDOUT, text=True))
    try:
        for p in procs:
            p.wait(timeout=_TIMEOUT)
    except subprocess.TimeoutExpired:
        pass
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    text = []
    for pid, log in zip(pids, logs, strict=True):
        log.seek(0)
        text.append(f"--- process {pid} ---\n{log.read()[-4000:]}")
        log.close()
    codes = [p.returncode for p in procs]
    assert all(c == 0 for c in codes), f"exit codes {codes}\n" + "\n".join(text)
    return "\n".join(text)


def _cpu_collectives_available() -> bool:
    try:
        # private: jaxlib has no public test for its CPU (gloo) collectives
        from jax._src.lib import _jax
    except ImportError:
        return False
    return (hasattr(_jax, "make_gloo_tcp_collectives")
            and jax.config.jax_cpu_collectives_implementation is not None)


@pytest.mark.integration
@pytest.mark.parametrize(("ndev", "parts"), [(1, "toy,ch4,rl"), (2, "toy")])
def test_two_processes_give_one_process_results(tmp_path, ndev, parts):
    """Two processes with ``ndev`` CPU devices each against one process with ``2 * ndev``."""
    if not _cpu_collectives_available():
        pytest.skip("this jaxlib has no gloo CPU collectives (cross-process CPU computations)")
    script = tmp_path / "worker.py"
    script.write_text(WORKER)
    _launch(script, tmp_path, [0, 1], ndev, tmp_path / "two.npz", parts)
    _launch(script, tmp_path, [-1], 2 * ndev, tmp_path / "one.npz", parts)
    two, two_1, ref = (np.load(tmp_path / f) for f in ("two.npz", "two_1.npz", "one.npz"))

    # Both processes hold the whole results; process 0 wrote them.
    assert set(two.files) == set(two_1.files)
    for k in two.files:
        np.testing.assert_array_equal(two[k], two_1[k], err_msg=k)
    assert bool(two["agree_some"]) and not bool(two["agree_none"])
    np.testing.assert_array_equal(two["broadcast"], [0, 7])
    # Identical to one process over the same number of devices (the learner: on one device),
    # bit for bit.
    sharded = [k for k in ref.files
               if not k.removeprefix("again_").startswith(("one_", "compiles"))]
    assert "toy2_sum" in sharded and "again_toy_x" in sharded
    if "ch4" in parts:
        assert "ch4_log_likelihood" in sharded and "again_rl_errors" in sharded
    for k in sharded:
        np.testing.assert_array_equal(two[k], ref[k], err_msg=k)
    # The toy on one device: identical with runs_per_device (the same number of runs per
    # device on any number of devices) and for elementwise / integer outputs; its float sums
    # round with the number of runs per device, so they agree to rounding.
    for k in sharded:
        if "toy" not in k:
            continue
        tag = "again_" if k.startswith("again_") else ""
        one = ref[tag + "one_" + k[len(tag):]]
        if "toy2_" in k or not k.endswith("_sum"):
            np.testing.assert_array_equal(two[k], one, err_msg=k)
        else:
            np.testing.assert_allclose(two[k], one, rtol=2e-6, err_msg=k)
    # The toy against NumPy and the unsharded key split.
    for tag, seed in (("", 0), ("again_", 1)):
        x, shift = two[tag + "toy_x"].astype(np.float64), np.arange(7.0)
        np.testing.assert_allclose(two[tag + "toy_sum"], x.sum(axis=(1, 2)), rtol=1e-5)
        np.testing.assert_array_equal(two[tag + "toy_count"], (x > 0).sum(axis=(1, 2)))
        z = x - shift[:, None, None]  # the standard normals
        assert abs(z.mean()) < 0.05 and abs(z.std() - 1) < 0.05
        keys = jax.random.split(jax.random.key(seed), 7)
        split0 = jax.random.key_data(jax.vmap(lambda k: jax.random.split(k)[0])(keys))
        np.testing.assert_array_equal(two[tag + "toy2_key"], np.asarray(split0))
    # A repeat call (new keys, same shapes) compiles nothing, in both set-ups.
    assert int(two["compiles_first"]) > 0 and int(ref["compiles_first"]) > 0
    assert int(two["compiles_again"]) == 0, int(two["compiles_again"])
    assert int(ref["compiles_again"]) == 0, int(ref["compiles_again"])


def test_initialize_validates_its_arguments(monkeypatch):
    for k in list(os.environ):
        if k.startswith(("JAX_COORDINATOR", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID", "SLURM_",
                         "OMPI_")):
            monkeypatch.delenv(k)
    monkeypatch.setattr(hd, "initialize_state", {})
    with pytest.raises(ValueError, match="missing num_processes, process_id"):
        hd.initialize("127.0.0.1:1234")
    with pytest.raises(ValueError, match="missing coordinator"):
        hd.initialize(None, 2, 0)
    with pytest.raises(ValueError, match="HOST:PORT"):
        hd.initialize("127.0.0.1", 2, 0)
    with pytest.raises(ValueError, match="process_id < num_processes"):
        hd.initialize("127.0.0.1:1234", 2, 2)
    monkeypatch.setenv("JAX_COORDINATOR_ADDRESS", "10.0.0.1:1234")
    with pytest.raises(ValueError, match="missing JAX_NUM_PROCESSES, JAX_PROCESS_ID"):
        hd.initialize()
    monkeypatch.setenv("JAX_NUM_PROCESSES", "two")
    with pytest.raises(ValueError, match="must be an integer"):
        hd.initialize()
    assert hd.initialize_state == {}  # nothing was decided by the failed calls
    monkeypatch.setenv("JAX_NUM_PROCESSES", "1")
    assert hd.initialize() is False
    assert hd.initialize("127.0.0.1:1234", 2, 1) is False  # no-op once initialised
    monkeypatch.setattr(hd, "initialize_state", {})
    assert hd.initialize("127.0.0.1:1234", 1, 0) is False  # one process: no process group
    monkeypatch.setattr(hd, "initialize_state", {})
    monkeypatch.delenv("JAX_NUM_PROCESSES")
    monkeypatch.delenv("JAX_COORDINATOR_ADDRESS")
    assert hd.initialize() is False  # no multi-process environment
    # A SLURM step of one task is one process; of two, it is a job that initialize would join.
    slurm = {"SLURM_JOB_ID": "7", "SLURM_STEP_NODELIST": "n1", "SLURM_NTASKS": "1",
             "SLURM_PROCID": "0", "SLURM_LOCALID": "0"}
    for k, v in slurm.items():
        monkeypatch.setenv(k, v)
    assert not hd.cluster_job()
    monkeypatch.setenv("SLURM_NTASKS", "2")
    assert hd.cluster_job()


def test_initialize_after_jax_started_is_a_clear_error(monkeypatch):
    jax.devices()  # the backends run in this (test) process
    monkeypatch.setattr(hd, "initialize_state", {})
    with pytest.raises(RuntimeError, match="must run before any other JAX call"):
        hd.initialize(f"127.0.0.1:{_free_port()}", 2, 1, timeout_s=5)


def test_one_process_helpers():
    tree = {"a": np.arange(3)}
    assert hd.process_index() == 0 and hd.process_count() == 1 and hd.is_writer()
    assert hd.agree_any(True) is True and hd.agree_any(False) is False
    assert hd.broadcast(tree) is tree
    hd.barrier("nothing to wait for")
