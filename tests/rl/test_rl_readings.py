"""The Chapter 5 readings against independent references: the random training
start state (Algs 1-5, "Start in state s"), the HMAB-RL test inside options (Sec 5.6) and the
communicative visit counter (Sec 5.5.2)."""

from __future__ import annotations

import collections
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hrcjax.rl import algorithm_config, build_env, init_learner, make_env, paths, train, training
from hrcjax.rl.evaluation import path_scores
from hrcjax.rl.options import chair_options
from hrcjax.rl.paths import sample_start
from hrcjax.rl.policy import row_index
from hrcjax.rl.rng import episode_reset, step_uniforms
from hrcjax.rl.steps import reference_step
from hrcjax.tasks.htm import Leaf, Parallel, Sequential, Task, enumerate_trajectories
from hrcjax.tasks.preference_sets import JointPreferenceSet, joint_pair_table


@pytest.fixture(scope="module")
def chair():
    env = make_env(algorithm_config("human_watch"))
    return env, env.params()


def _walk(env, traj):
    """Plain Python: the task states a leaf sequence passes through, one per joint pair
    (the state before each pair), checking that every pair is valid there."""
    table, counts = joint_pair_table(env.prefs, env.task)
    T = env.tables
    s, out = 0, []
    for leaf in traj:
        for k in range(counts[leaf]):
            r, h = (int(v) for v in table[leaf, k])
            assert T.valid[s, r, h]
            out.append(s)
            s = int(T.trans_next[s, r, h, 0])
    assert T.terminal[s]
    return out


def _chi2_pvalue(counts: np.ndarray, probs: np.ndarray) -> float:
    """Chi-square goodness of fit, bins with expected count < 5 merged into one."""
    n = counts.sum()
    exp = probs * n
    small = exp < 5
    obs_b = np.append(counts[~small], counts[small].sum())
    exp_b = np.append(exp[~small], exp[small].sum())
    if exp_b[-1] == 0:
        obs_b, exp_b = obs_b[:-1], exp_b[:-1]
    return float(stats.chisquare(obs_b, exp_b).pvalue)


def _draw_starts(env, params, start, n, seed=0):
    keys = jax.random.split(jax.random.key(seed), n)
    f = jax.jit(jax.vmap(lambda k: sample_start(k, env, params, start)))
    return np.asarray(f(keys))


def test_path_start_is_a_reachable_state_distributed_as_documented(chair):
    env, params = chair
    # documented: a uniform trajectory (the chair has no alternatives), a uniform position
    # i < L of its L pairs, the state before pair i
    trajs = enumerate_trajectories(env.task)
    probs = np.zeros(env.num_states)
    for traj in trajs:
        path = _walk(env, traj)
        for s in path:
            probs[s] += 1.0 / (len(path) * len(trajs))
    draws = _draw_starts(env, params, "path", 4000)
    assert set(draws.tolist()) <= set(np.flatnonzero(probs > 0).tolist())  # on some HTM path
    assert not env.tables.terminal[draws].any()
    counts = np.bincount(draws, minlength=env.num_states)
    assert _chi2_pvalue(counts, probs) > 1e-3


def test_uniform_start_is_uniform_over_the_non_terminal_states(chair):
    env, params = chair
    probs = (~env.tables.terminal).astype(float)
    probs /= probs.sum()
    draws = _draw_starts(env, params, "uniform", 4000, seed=1)
    assert not env.tables.terminal[draws].any()
    assert _chi2_pvalue(np.bincount(draws, minlength=env.num_states), probs) > 1e-3


def test_initial_start_is_the_start_state(chair):
    env, params = chair
    assert set(_draw_starts(env, params, "initial", 8).tolist()) == {0}


def test_random_starts_agree_between_the_flat_and_the_scanned_loop(monkeypatch):
    """The flat loop draws start states in chunks of episodes (4 here, traced afresh for
    this test's environment); the scanned loop one per episode. Budgets past several chunks
    give the same tables and curves."""
    monkeypatch.setattr(training, "START_CHUNK", 4)
    task = Task("t", Sequential((Parallel((Leaf("a"), Leaf("b"))), Leaf("c"))))
    prefs = JointPreferenceSet("p", ("x", "y", "no action"), ("u", "no action"),
                               {"a": (("x", "u"), ("y", "no action")), "b": (("y", "u"),),
                                "c": (("x", "no action"),)})
    env = build_env(task, prefs, "human_watch", observation="state")
    cfg = algorithm_config("human_watch")  # thesis profile: start="path"
    a, la = train(jax.random.key(4), env, cfg, [3, 20, 45], inner="while")
    b, lb = train(jax.random.key(4), env, cfg, [3, 20, 45], inner="scan")
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]))
    np.testing.assert_array_equal(np.asarray(la.q), np.asarray(lb.q))
    # episodes started mid-task: fewer decision epochs than 45 full episodes need
    assert int(a["decisions"][-1]) < 45 * 4


def _option_spans(env, pairs, live):
    """Plain Python: the option spans of a test path, left to right (at each state the
    longest joint option of Tables 5.4-5.5 whose primitives coincide with the path's next
    pairs); returns the states strictly inside a span."""
    opts = chair_options()
    joint = [tuple(zip(rp, hp, strict=True)) for _, rp in opts.robot for _, hp in opts.human
             if len(rp) == len(hp)]
    names = [(env.robot_actions[r], env.human_actions[h]) for r, h in pairs]
    n = int(live.sum())
    inside, t = set(), 0
    while t < n:
        lens = [len(j) for j in joint if t + len(j) <= n and tuple(names[t:t + len(j)]) == j]
        if lens:
            inside.update(range(t + 1, t + max(lens)))
            t += max(lens)
        else:
            t += 1
    return inside


def test_option_test_skip_never_scores_a_state_inside_an_option_span():
    cfg = algorithm_config("hmab")  # thesis profile: option_test="skip"
    assert cfg.option_test == "skip"
    env = make_env(cfg)
    p = env.params()
    states, pairs, live = paths.test_paths(jax.random.key(3), env, p, 30)
    scores = jax.jit(jax.vmap(
        lambda c, lrn, k, s, pr, lv: path_scores(k, env, c, p, lrn, s, pr, lv),
        in_axes=(None, None, 0, 0, 0, 0)), static_argnums=0)
    keys = jax.random.split(jax.random.key(5), 30)
    untrained = init_learner(env)  # greedy: any action (all values 0)
    options_first = untrained.replace(q_opt=jnp.ones_like(untrained.q_opt))  # greedy: options
    n_inside = 0
    for lrn in (untrained, options_first):
        _, _, scored = scores(cfg, lrn, keys, states, pairs, live)
        scored = np.asarray(scored)
        for i in range(30):
            inside = _option_spans(env, np.asarray(pairs[i]), np.asarray(live[i]))
            n_inside += len(inside)
            want = np.asarray(live[i]).copy()
            want[sorted(inside)] = False
            np.testing.assert_array_equal(scored[i], want)
    assert n_inside > 0
    # the "executed" reading does test inner states (where the greedy action is no option)
    _, _, scored_ex = scores(dataclasses.replace(cfg, option_test="executed"), untrained, keys,
                             states, pairs, live)
    extra = sum(int(np.asarray(scored_ex[i])[sorted(_option_spans(
        env, np.asarray(pairs[i]), np.asarray(live[i])))].sum()) for i in range(30))
    assert extra > 0


@pytest.mark.parametrize("frequency", ["visits", "asked"])
def test_frequency_counter_equals_a_plain_count_over_an_episode(frequency):
    cfg = algorithm_config("communicative", frequency=frequency, greedy=0.3)  # ask often
    env = make_env(cfg)
    p = env.params()
    N, T = 2, 80
    ek = jax.random.split(jax.random.key(8), N)
    lrn = jax.tree.map(lambda a: jnp.broadcast_to(a, (N,) + a.shape), init_learner(env))
    obs, st = jax.vmap(lambda k: episode_reset(k, env, p, "path"))(ek)

    @jax.jit
    def run(lrn, obs, st):
        def body(c, t):
            lrn, obs, st, done = c
            u = jax.vmap(lambda k: step_uniforms(k, t))(ek)
            lrn2, obs2, st2, done2, info, _ = reference_step(env, cfg, p, lrn, obs, st, u, ~done)
            rec = (row_index(env, obs.x, obs.human), info.h, info.communicated, ~done)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), b, a)  # noqa: E731
            return (lrn2, jax.tree.map(keep, obs2, obs), jax.tree.map(keep, st2, st),
                    done | done2), rec

        return jax.lax.scan(body, (lrn, obs, st, jnp.zeros(N, bool)), jnp.arange(T))

    (lrn_end, _, _, _), (rows, hs, asked, live) = run(lrn, obs, st)
    rows, hs, asked, live = (np.asarray(a) for a in (rows, hs, asked, live))
    for n in range(N):
        count = collections.Counter()
        for t in range(T):
            if live[t, n] and (frequency == "visits" or asked[t, n]):
                count[(int(rows[t, n]), int(hs[t, n]))] += 1
        want = np.zeros(lrn_end.freq.shape[1:])
        for (r, h), c in count.items():
            want[r, h] = c
        np.testing.assert_array_equal(np.asarray(lrn_end.freq[n]), want)
        assert sum(count.values()) > 0


def test_profiles_and_reading_validation():
    thesis, prev = algorithm_config("hmab"), algorithm_config("hmab", profile="previous")
    assert (thesis.start, thesis.option_test, thesis.frequency) == ("path", "skip", "visits")
    assert (prev.start, prev.option_test, prev.frequency) == ("initial", "executed", "asked")
    with pytest.raises(ValueError, match="profile"):
        algorithm_config("hmab", profile="best")
    for field in ("start", "option_test", "frequency"):
        with pytest.raises(ValueError, match=field):
            algorithm_config("hmab", **{field: "sometimes"})
