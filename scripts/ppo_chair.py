"""PureJaxRL-style PPO on the chair through the gymnax adapter (thesis Ch 5, Sec 5.6 metric),
beside hrcjax's tabular MAB-RL Human Watch (Alg 2).

The whole PPO run is one jitted ``train(rng)`` (optax Adam, distrax categorical policy, a flax
MLP actor-critic), vmapped over seeds; the environment is
:class:`hrcjax.rl.gymnax_env.HTMGymnaxEnv` of MAB-RL Human Watch (its rewards: final 10,
invalid -1, else 0; the thesis profile's start states, ``start="path"``) behind gymnax's
``LogWrapper`` and ``LegacyStepAPIWrapper`` (the five-value ``step`` the learner is written
for). :func:`make_train` takes any adapter (``scripts/ppo_algorithms.py`` runs it on every
algorithm, on the chair and on a task file). After
every PPO update the greedy policy (argmax of the logits) is scored with the Sec 5.6 metric
(:func:`hrcjax.rl.gymnax_env.policy_errors`: errors per random HTM test trajectory), against
the training episodes completed so far. The tabular curves come from
:func:`hrcjax.rl.training.train_curves` on the same environment (thesis and previous profiles).

Writes ``docs/figures/ppo_chair.png`` and ``docs/results/ppo_chair.json`` (or under ``--out``)::

    .venv/bin/python scripts/ppo_chair.py [--seeds 4] [--updates 60] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import time
from typing import Any, NamedTuple

# XLA's multi-threaded CPU runtime stalled (idle, no progress) on this vmapped loop on 2 cores;
# one intra-op thread runs it steadily (set before jax is imported).
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                      "intra_op_parallelism_threads=1")

import distrax  # noqa: E402
import flax.linen as nn  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402
from gymnax.wrappers import LegacyStepAPIWrapper, LogWrapper  # noqa: E402

from hrcjax.experiments.results import new_figure, package_versions, save_figure, write_json  # noqa: E402
from hrcjax.rl import algorithm_config, train_curves  # noqa: E402
from hrcjax.rl.gymnax_env import make_gymnax_env, policy_errors  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]

CONFIG = dict(
    num_envs=32, num_steps=32, update_epochs=4, num_minibatches=4, gamma=0.9, gae_lambda=0.95,
    clip_eps=0.2, ent_coef=0.01, vf_coef=0.5, lr=2.5e-3, max_grad_norm=0.5, hidden=64,
    n_test=5,
)


class ActorCritic(nn.Module):
    """Two-layer tanh MLP policy (categorical over the robot's actions) and value."""

    action_dim: int
    hidden: int = 64

    @nn.compact
    def __call__(self, x: jax.Array) -> tuple[distrax.Categorical, jax.Array]:
        init = nn.initializers.orthogonal
        a = nn.tanh(nn.Dense(self.hidden, kernel_init=init(np.sqrt(2)))(x))
        a = nn.tanh(nn.Dense(self.hidden, kernel_init=init(np.sqrt(2)))(a))
        logits = nn.Dense(self.action_dim, kernel_init=init(0.01))(a)
        v = nn.tanh(nn.Dense(self.hidden, kernel_init=init(np.sqrt(2)))(x))
        v = nn.tanh(nn.Dense(self.hidden, kernel_init=init(np.sqrt(2)))(v))
        v = nn.Dense(1, kernel_init=init(1.0))(v)
        return distrax.Categorical(logits=logits), jnp.squeeze(v, -1)


class Transition(NamedTuple):
    done: jax.Array
    action: jax.Array
    value: jax.Array
    reward: jax.Array
    log_prob: jax.Array
    obs: jax.Array
    ended_return: jax.Array  # the return of the episode that ended at this step (else 0)


def make_train(cfg: dict[str, Any], genv: Any = None, env_params: Any = None,
               evaluate: bool = True):
    """``(init, chunk, env)``: ``init(rng)`` the PPO carry (network, optimiser, environments,
    episode count) and ``chunk(carry, n)`` ``n`` PPO updates, returning per update the episodes
    completed so far, the Sec 5.6 errors of the greedy policy after it (zeros unless
    ``evaluate``), and the summed returns and count of the episodes that ended during it.
    ``jit(vmap(...))`` over seeds, ``train(rng)`` is ``init`` then ``chunk``s (run in chunks:
    one long call stalled XLA's CPU runtime here). ``genv``: the adapter (default: MAB-RL Human
    Watch on the chair from the thesis profile's start states); stepped through
    ``LegacyStepAPIWrapper(LogWrapper(genv))``, the five-value ``step``."""
    if genv is None:
        genv, env_params = make_gymnax_env("human_watch", start="path")
    env = LegacyStepAPIWrapper(LogWrapper(genv))
    net = ActorCritic(genv.num_actions, cfg["hidden"])
    E, T = cfg["num_envs"], cfg["num_steps"]
    batch = E * T
    mb = batch // cfg["num_minibatches"]
    if batch & (batch - 1) or batch % cfg["num_minibatches"]:
        raise ValueError(f"num_envs * num_steps must be a power of 2 divisible by "
                         f"num_minibatches, got {batch}")

    def train(rng: jax.Array):
        rng, k_init, k_reset = jax.random.split(rng, 3)
        params = net.init(k_init, jnp.zeros((genv.obs_dim,)))
        tx = optax.chain(optax.clip_by_global_norm(cfg["max_grad_norm"]),
                         optax.adam(cfg["lr"], eps=1e-5))
        opt = tx.init(params)
        obs, st = jax.vmap(env.reset, (0, None))(jax.random.split(k_reset, E), env_params)

        def env_step(c, _):
            params, obs, st, rng, n_ep = c
            rng, k_act, k_env = jax.random.split(rng, 3)
            pi, value = net.apply(params, obs)
            action = pi.sample(seed=k_act)
            obs2, st2, reward, done, info = jax.vmap(env.step, (0, 0, 0, None))(
                jax.random.split(k_env, E), st, action, env_params)
            ended = jnp.where(done, info["returned_episode_returns"], 0.0)
            tr = Transition(done, action, value, reward, pi.log_prob(action), obs, ended)
            return (params, obs2, st2, rng, n_ep + done.sum()), tr

        def gae(traj: Transition, last_value: jax.Array):
            def body(c, tr):
                adv, next_value = c
                nonterm = 1.0 - tr.done
                delta = tr.reward + cfg["gamma"] * next_value * nonterm - tr.value
                adv = delta + cfg["gamma"] * cfg["gae_lambda"] * nonterm * adv
                return (adv, tr.value), adv

            _, adv = jax.lax.scan(body, (jnp.zeros_like(last_value), last_value), traj,
                                  reverse=True)
            return adv, adv + traj.value

        def loss_fn(params, tr: Transition, adv, target):
            pi, value = net.apply(params, tr.obs)
            v_clip = tr.value + jnp.clip(value - tr.value, -cfg["clip_eps"], cfg["clip_eps"])
            v_loss = 0.5 * jnp.maximum((value - target) ** 2, (v_clip - target) ** 2).mean()
            ratio = jnp.exp(pi.log_prob(tr.action) - tr.log_prob)
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            pg = -jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - cfg["clip_eps"],
                                                    1 + cfg["clip_eps"]) * adv).mean()
            return pg + cfg["vf_coef"] * v_loss - cfg["ent_coef"] * pi.entropy().mean()

        def greedy(params):
            return lambda o: jnp.argmax(net.apply(params, o)[0].logits, axis=-1)

        def update(c, u):
            params, opt, obs, st, rng, n_ep = c
            (params, obs, st, rng, n_ep), traj = jax.lax.scan(
                env_step, (params, obs, st, rng, n_ep), None, T)
            _, last_value = net.apply(params, obs)
            adv, target = gae(traj, last_value)
            flat = jax.tree.map(lambda a: a.reshape((batch,) + a.shape[2:]),
                                (traj, adv, target))

            def epoch(c, _):
                params, opt, rng = c
                rng, k = jax.random.split(rng)
                # an affine shuffle (odd multiplier, batch a power of 2): a sort-based
                # permutation here stalled XLA's CPU runtime under the seed vmap (2 cores)
                ka, kb = jax.random.split(k)
                mult = 2 * jax.random.randint(ka, (), 0, batch // 2) + 1
                perm = (mult * jnp.arange(batch) + jax.random.randint(kb, (), 0, batch)) % batch
                shuf = jax.tree.map(lambda a: a[perm].reshape((-1, mb) + a.shape[1:]), flat)

                def minibatch(c, b):
                    params, opt = c
                    grads = jax.grad(loss_fn)(params, *b)
                    upd, opt = tx.update(grads, opt, params)
                    return (optax.apply_updates(params, upd), opt), None

                (params, opt), _ = jax.lax.scan(minibatch, (params, opt), shuf)
                return (params, opt, rng), None

            (params, opt, rng), _ = jax.lax.scan(epoch, (params, opt, rng), None,
                                                 cfg["update_epochs"])
            rng, k_eval = jax.random.split(rng)
            if evaluate:
                errs = policy_errors(k_eval, genv, env_params, greedy(params), cfg["n_test"])
            else:
                errs = jnp.zeros(cfg["n_test"], jnp.int32)
            returns = (traj.ended_return.sum(), traj.done.sum())
            return (params, opt, obs, st, rng, n_ep), (n_ep, errs, returns)

        return (params, opt, obs, st, rng, jnp.int32(0)), update

    def init(rng: jax.Array):
        return train(rng)[0]

    def chunk(carry, n: int):
        """``n`` PPO updates from ``carry``: (carry', (episodes (n,), errors (n, n_test),
        (summed returns (n,), episodes ended (n,)) of the episodes ending in each update))."""
        return jax.lax.scan(train(jax.random.key(0))[1], carry, jnp.arange(n))

    return init, chunk, genv


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--updates", type=int, default=60, help="a multiple of --chunk")
    ap.add_argument("--chunk", type=int, default=10, help="PPO updates per jitted call")
    ap.add_argument("--tabular-seeds", type=int, default=20)
    ap.add_argument("--out", type=pathlib.Path, default=None,
                    help="folder of the figure and the JSON (default: docs/figures, docs/results)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    init, chunk, genv = make_train(CONFIG)
    seeds = jax.random.split(jax.random.key(0), args.seeds)
    carry = jax.jit(jax.vmap(init))(seeds)
    run = jax.jit(jax.vmap(chunk, (0, None)), static_argnums=1)
    parts = []
    for _ in range(args.updates // args.chunk):
        carry, out = run(carry, args.chunk)
        parts.append(jax.tree.map(np.asarray, out))
    episodes = np.concatenate([p[0] for p in parts], axis=1)
    errors = np.concatenate([p[1] for p in parts], axis=1)
    t_ppo = time.perf_counter() - t0
    errors = errors.mean(-1)  # (seeds, U): errors per test trajectory
    budgets = sorted({int(b) for b in np.geomspace(1, max(2, episodes.max()), 14)})
    tabular = {}
    for profile in ("thesis", "previous"):
        cfg = algorithm_config("human_watch", profile=profile)
        res = train_curves(jax.random.key(1), genv.env, cfg, budgets, args.tabular_seeds,
                           CONFIG["n_test"])
        e = res["errors"].mean(-1)  # (seeds, K)
        tabular[profile] = {"mean": e.mean(0).tolist(), "sd": e.std(0).tolist()}
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()

    fig, ax = new_figure((6.4, 4.0))
    ep_mean, err_mean, err_sd = episodes.mean(0), errors.mean(0), errors.std(0)
    ax.plot(ep_mean, err_mean, "-", color="C3",
            label=f"PPO through the gymnax adapter ({args.seeds} seeds)")
    ax.fill_between(ep_mean, np.maximum(err_mean - err_sd, 0), err_mean + err_sd, color="C3",
                    alpha=0.2)
    for i, (profile, style) in enumerate((("thesis", "o-"), ("previous", "s--"))):
        m, sd = np.asarray(tabular[profile]["mean"]), np.asarray(tabular[profile]["sd"])
        ax.errorbar(budgets, m, yerr=sd, fmt=style, ms=3, color=f"C{i}", capsize=2,
                    label=f"tabular MAB-RL Human Watch, {profile} profile "
                          f"({args.tabular_seeds} seeds)")
    ax.set_xscale("log")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("errors per test trajectory (Sec 5.6)")
    ax.set_title("Chair, Human Watch rewards (Alg 2)")
    ax.legend(fontsize=7)
    fig_dir = args.out or ROOT / "docs" / "figures"
    res_dir = args.out or ROOT / "docs" / "results"
    fig_dir.mkdir(parents=True, exist_ok=True)
    res_dir.mkdir(parents=True, exist_ok=True)
    save_figure(fig, fig_dir / "ppo_chair.png")
    doc = {
        "what": "errors per Sec 5.6 test trajectory vs training episodes on the chair "
                "(MAB-RL Human Watch rewards, thesis-profile starts)",
        "script": "scripts/ppo_chair.py", "ppo_config": CONFIG, "updates": args.updates,
        "ppo_seeds": args.seeds, "tabular_seeds": args.tabular_seeds,
        "ppo": {"episodes_mean": ep_mean.tolist(), "errors_mean": err_mean.tolist(),
                "errors_sd": err_sd.tolist(), "episodes": episodes.tolist(),
                "errors": errors.tolist()},
        "tabular": {"budgets": budgets, **tabular},
        "timing": {"ppo_s": round(t_ppo, 2), "total_s": round(wall, 2),
                   "loadavg_start": load0, "loadavg_end": load1, "cpus": os.cpu_count()},
        "versions": package_versions(),
    }
    write_json(res_dir / "ppo_chair.json", doc)
    print(f"PPO: {ep_mean[-1]:.0f} episodes, {err_mean[-1]:.2f} errors/trajectory "
          f"(first update {err_mean[0]:.2f}); tabular thesis at {budgets[-1]} episodes "
          f"{tabular['thesis']['mean'][-1]:.2f}; {t_ppo:.1f} s PPO, {wall:.1f} s total; "
          f"load {load0[0]:.2f} -> {load1[0]:.2f}")


if __name__ == "__main__":
    main()
