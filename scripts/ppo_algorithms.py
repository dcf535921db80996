"""PPO through the gymnax adapter on every Ch 5 algorithm (thesis Algs 1-5), on the chair and on
a task file of its own, end to end through gymnax's five-value ``LegacyStepAPIWrapper``.

For each task (the built-in chair with Table 5.2 / SB, and ``scripts/tasks/stool.yaml`` with
``stool_pairs.yaml`` / ``stool_labels.yaml``, passed as paths) and each algorithm of
:data:`hrcjax.rl.configs.ALGORITHMS` (Q-learning's single agent with and without the ordering
preference, MAB-RL Human Watch, Robot Watch and Communicative, HMAB-RL with the options derived
from the task's HTM), the PureJaxRL-style PPO of ``scripts/ppo_chair.py`` (:func:`make_train`)
trains on the adapter with its defaults (whole-task episodes, the thesis's rewards). After the
first and after the last update the sampled policy is run for one whole-task episode in each of
64 environments (to the task's end or the episode cap) and the mean return printed, with the
mean return of the training episodes that ended during that update (means over seeds; the last
update's return per seed too). ``single_pref`` on the
stool rewards finishing the leg-and-seat block first (``order_preference="leg 1"``).

    .venv/bin/python scripts/ppo_algorithms.py [--updates 200] [--seeds 3] [--tasks chair stool]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time

# as scripts/ppo_chair.py: one intra-op thread (set before jax is imported)
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                      "intra_op_parallelism_threads=1")

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from gymnax.wrappers import LegacyStepAPIWrapper, LogWrapper  # noqa: E402
from ppo_chair import CONFIG, ActorCritic, make_train  # noqa: E402

from hrcjax.rl.configs import ALGORITHMS, LABELS, algorithm_config  # noqa: E402
from hrcjax.rl.gymnax_env import make_gymnax_env  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
TASKS = {
    "chair": ("chair", None, None),  # the algorithm's own preference set (Table 5.2 or SB)
    "stool": (HERE / "tasks" / "stool.yaml", HERE / "tasks" / "stool_pairs.yaml",
              HERE / "tasks" / "stool_labels.yaml"),
}
PPO = {**CONFIG, "num_envs": 16, "num_steps": 64}  # 1024 steps per update
N_EVAL = 64


def environment(task: str, name: str):
    """The adapter of algorithm ``name`` on ``task`` (files passed as paths)."""
    path, pairs, labels = TASKS[task]
    overrides = {"order_preference": "leg 1"} if task == "stool" and name == "single_pref" else {}
    cfg = algorithm_config(name, **overrides)
    prefs = None if pairs is None else (labels if cfg.preferences == "SB" else pairs)
    return make_gymnax_env(cfg, path, prefs)


def make_eval(genv, env_params, hidden: int):
    """``returns(net_params, key)``: mean return of one whole-task episode of the sampled
    policy in each of :data:`N_EVAL` environments (five-value steps; the cap ends it)."""
    env = LegacyStepAPIWrapper(LogWrapper(genv))
    net = ActorCritic(genv.num_actions, hidden)
    horizon = int(env_params.max_steps_in_episode)

    @jax.jit
    def returns(net_params, key):
        k0, key = jax.random.split(key)
        obs, st = jax.vmap(env.reset, (0, None))(jax.random.split(k0, N_EVAL), env_params)

        def body(c, _):
            obs, st, acc, live, key = c
            key, ka, ke = jax.random.split(key, 3)
            pi, _ = net.apply(net_params, obs)
            a = pi.sample(seed=ka)
            obs, st, r, done, _ = jax.vmap(env.step, (0, 0, 0, None))(
                jax.random.split(ke, N_EVAL), st, a, env_params)
            return (obs, st, acc + jnp.where(live, r, 0.0), live & ~done, key), None

        init = (obs, st, jnp.zeros(N_EVAL), jnp.ones(N_EVAL, bool), key)
        (_, _, acc, live, _), _ = jax.lax.scan(body, init, None, horizon)
        return acc.mean(), live.any()

    return returns


def run_one(task: str, name: str, updates: int, seeds: int) -> dict:
    genv, env_params = environment(task, name)
    init, chunk, _ = make_train(PPO, genv, env_params, evaluate=False)
    carry = jax.jit(jax.vmap(init))(jax.random.split(jax.random.key(0), seeds))
    step = jax.jit(jax.vmap(chunk, (0, None)), static_argnums=1)
    evaluate = jax.vmap(make_eval(genv, env_params, PPO["hidden"]), (0, None))
    out = {}
    for u in range(updates):
        carry, (_, _, (ret_sum, n_ended)) = step(carry, 1)
        if u in (0, updates - 1):
            ret, unfinished = evaluate(carry[0], jax.random.key(u))
            n = np.asarray(n_ended).sum()
            out["first" if u == 0 else "last"] = dict(
                eval=float(np.mean(ret)), per_seed=np.asarray(ret).round(2).tolist(),
                unfinished=bool(np.any(unfinished)),
                train=float(np.asarray(ret_sum).sum() / n) if n else float("nan"),
                ended=int(n))
    out["steps"] = updates * PPO["num_envs"] * PPO["num_steps"]
    out["actions"], out["obs_dim"] = genv.num_actions, genv.obs_dim
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=200)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    ap.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS),
                    choices=list(ALGORITHMS))
    args = ap.parse_args()
    t_all = time.perf_counter()
    print(f"PPO, {PPO['num_envs']} envs x {PPO['num_steps']} steps per update, "
          f"{args.updates} updates, {args.seeds} seed(s); return of one whole-task episode of "
          f"the sampled policy ({N_EVAL} envs) after the first and the last update "
          f"[mean return of the training episodes ending in that update, their count]")
    for task in args.tasks:
        for name in args.algorithms:
            t0 = time.perf_counter()
            r = run_one(task, name, args.updates, args.seeds)
            f, la = r["first"], r["last"]
            print(f"{task:5s} {name:13s} first {f['eval']:9.2f} [{f['train']:8.2f}, "
                  f"{f['ended']:3d}]  last {la['eval']:9.2f} [{la['train']:8.2f}, "
                  f"{la['ended']:3d}]  seeds {la['per_seed']}  ({LABELS[name]}; "
                  f"{r['actions']} actions, obs {r['obs_dim']}; "
                  f"{time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"total {time.perf_counter() - t_all:.0f} s")


if __name__ == "__main__":
    main()
