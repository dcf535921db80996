"""Tests of hrcjax.skills (thesis Appendix A), against hand-computed or independent references."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax import skills as sk

# ---------------------------------------------------------------- helpers


def tiny_table(rows=None) -> sk.SkillTable:
    rows = rows or [("A", "s0", "w", "m0", 10.0), ("B", "s1", "w", "m1", 20.0)]
    return sk.make_skill_table(rows)


def dense(durations, prior) -> sk.SkillData:
    d = jnp.asarray(durations, jnp.float32)
    return sk.SkillData(d, jnp.ones(d.shape, bool), jnp.asarray(prior, jnp.float32))


# Two agents, tasks A (skill s0, E = 10 s) and B (skill s1, E = 20 s), both skills use tool w,
# motor classes differ; two demonstrations each. durations[agent, skill, demo].
SMALL = sk.AgentSimConfig(n_agents=4, n_demos=6)  # one config, so the simulator compiles once

TWO_AGENTS = [[[20.0, 20.0], [30.0, 24.0]], [[10.0, 10.0], [25.0, 20.0]]]


# ---------------------------------------------------------------- power fit


def test_power_fit_recovers_planted_parameters_exactly():
    x = jnp.tile(jnp.arange(1.0, 26.0), 3)
    for alpha, beta in [(0.4, -0.25), (-0.1, -0.6), (0.0, 0.3)]:
        y = math.exp(alpha) * x**beta
        a, b = sk.power_fit(x, y, jnp.ones(x.shape, bool))
        assert abs(float(a) - alpha) < 1e-5 and abs(float(b) - beta) < 1e-5


def test_power_fit_matches_numpy_polyfit_and_ignores_masked_points():
    rng = np.random.default_rng(3)
    x = rng.integers(1, 30, 60).astype(np.float32)
    y = np.exp(rng.normal(0.2, 0.3, 60)).astype(np.float32)
    mask = rng.random(60) < 0.7
    y_bad = np.where(mask, y, 1e6).astype(np.float32)  # masked points must not count
    b_ref, a_ref = np.polyfit(np.log(x[mask]), np.log(y[mask]), 1)
    a, b = sk.power_fit(jnp.asarray(x), jnp.asarray(y_bad), jnp.asarray(mask))
    np.testing.assert_allclose([float(a), float(b)], [a_ref, b_ref], atol=2e-4)


def test_power_fit_degenerate_cases():
    x = jnp.full((5,), 3.0)
    y = jnp.asarray([1.0, 2.0, 4.0, 2.0, 1.0])
    a, b = sk.power_fit(x, y, jnp.ones(5, bool))  # one distinct x: slope undefined -> 0
    assert float(b) == 0.0
    assert abs(float(a) - np.log([1, 2, 4, 2, 1]).mean()) < 1e-6
    a, b = sk.power_fit(x, y, jnp.zeros(5, bool))
    assert float(a) == 0.0 and float(b) == 0.0


def test_fit_recovers_planted_curve_for_agents_at_prior():
    table = sk.furniture_skills()
    s, x_n = table.n_skills, 12
    alphas = np.linspace(-0.2, 0.3, s)
    betas = np.linspace(-0.5, -0.05, s)
    x = np.arange(1, x_n + 1)
    prior = np.asarray(table.expected)
    curve = np.exp(alphas)[:, None] * x[None, :] ** betas[:, None]
    d = np.broadcast_to(prior[None, :, None] * curve[None], (3, s, x_n))
    data = dense(d, prior)
    model = sk.fit(data, table, jnp.ones(d.shape, bool), use_proficiency=False)
    np.testing.assert_allclose(np.asarray(model.alpha), alphas, atol=1e-5)
    np.testing.assert_allclose(np.asarray(model.beta), betas, atol=1e-5)


def test_fit_curve_slope_is_exact_with_proficiencies_removed():
    # Agents with different speeds but the same curve: the proficiency-corrected fit must
    # recover beta exactly, and the product xp * (1 + tp + mp) must reproduce the data.
    table = tiny_table([("A", "s0", "w", "m0", 10.0), ("B", "s1", "v", "m1", 20.0)])
    x = np.arange(1, 9)
    speed = np.array([0.7, 1.0, 1.6])
    beta = -0.3
    d = speed[:, None, None] * np.array([10.0, 20.0])[None, :, None] * x**beta
    data = dense(d, [10.0, 20.0])
    model = sk.fit(data, table, jnp.ones(d.shape, bool))
    np.testing.assert_allclose(np.asarray(model.beta), [beta, beta], atol=1e-5)
    np.testing.assert_allclose(np.asarray(sk.predict(model, len(x))), d, rtol=1e-4)


# ---------------------------------------------------------------- proficiencies


def test_tp_mp_zero_for_agent_at_prior():
    table = sk.furniture_skills()
    rng = np.random.default_rng(0)
    prior = np.asarray(table.expected)
    at_prior = np.broadcast_to(prior[:, None], (table.n_skills, 6))
    other = at_prior * rng.uniform(0.5, 2.0, (table.n_skills, 1))
    data = dense(np.stack([at_prior, other]), prior)
    model = sk.fit(data, table, jnp.ones(data.durations.shape, bool), use_curve=False)
    np.testing.assert_allclose(np.asarray(model.tp[0]), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(model.mp[0]), 0.0, atol=1e-6)
    assert np.abs(np.asarray(model.tp[1])).max() > 0.05  # the other agent is not at the prior


def test_agent_proficiency_hand_computed():
    # Skills: s0 (w, m) r=2, s1 (w, n) r=1.5, s2 (v, m) r=1.2, s3 (w, n) r=1.0; untrained
    # s4 (w, q) and s5 (no tool, m). Class means: w 1.5, v 1.2, m 1.6, n 1.25.
    # omega_T = d_M / (d_T + d_M): s0 4/9, s1 1, s2 1, s3 1/3 (omega_M = 1 - omega_T).
    # gamma_T = 1/2 (|T n M|/|T| + 1 - |T n M|/|M|): s0 5/12, s1 1/3, s2 3/4, s3 1/3.
    # tp_w = (4/9*5/12*1 + 1*1/3*0.5 + 1/3*1/3*0) / (4/9 + 1 + 1/3) = 19/96; tp_v = 3/4*0.2.
    # mp_m = (5/9*7/12*1 + 0) / (5/9) = 7/12; mp_n = (0 + 2/3*2/3*0) / (2/3) = 0.
    tool = jnp.asarray([0, 0, 1, 0, 0, -1])
    motor = jnp.asarray([0, 1, 0, 1, 2, 0])
    r = jnp.asarray([2.0, 1.5, 1.2, 1.0, 9.0, 9.0])
    count = jnp.asarray([2, 2, 2, 2, 0, 0])
    tp, mp = sk.agent_proficiency(r * count, count, tool, motor)
    np.testing.assert_allclose(
        np.asarray(tp), [19 / 96, 19 / 96, 0.15, 19 / 96, 19 / 96, 0.0], atol=1e-6
    )
    np.testing.assert_allclose(np.asarray(mp), [7 / 12, 0, 7 / 12, 0, 0, 7 / 12], atol=1e-6)


def test_fit_per_agent_proficiencies_are_independent():
    table = sk.furniture_skills()
    data = sk.simulate(jax.random.PRNGKey(1), table, SMALL)
    train = jnp.ones(data.durations.shape, bool)
    m1 = sk.fit(data, table, train)
    assert m1.tp.shape == m1.mp.shape == (4, table.n_skills) and m1.beta.shape == (23,)
    # Each agent's proficiencies depend on its own data only.
    one = jax.tree_util.tree_map(lambda a: a[2:3], data)
    m3 = sk.fit(sk.SkillData(one.durations, one.observed, data.prior), table, train[2:3])
    np.testing.assert_allclose(np.asarray(m1.tp[2]), np.asarray(m3.tp[0]), atol=1e-6)


# ---------------------------------------------------------------- estimate


def test_estimate_equals_prior_with_default_features():
    table = sk.furniture_skills()
    prior = jnp.asarray(np.linspace(5.0, 50.0, table.n_skills), jnp.float32)
    est = sk.predict(sk.default_model(prior, 4), 6)
    np.testing.assert_allclose(np.asarray(est), np.broadcast_to(prior[None, :, None], (4, 23, 6)))
    data = sk.simulate(jax.random.PRNGKey(0), table, SMALL)
    model = sk.fit(data, table, jnp.zeros(data.durations.shape, bool))  # no training data
    np.testing.assert_allclose(
        np.asarray(sk.predict(model, 6)),
        np.broadcast_to(np.asarray(data.prior)[None, :, None], (4, 23, 6)),
        rtol=1e-6,
    )


def test_estimate_is_eq_a1():
    model = sk.SkillModel(
        prior=jnp.asarray([10.0, 20.0]),
        alpha=jnp.asarray([0.5, 0.0]),
        beta=jnp.asarray([-0.5, 0.0]),
        tp=jnp.asarray([[0.25, -0.1]]),
        mp=jnp.asarray([[0.25, 0.3]]),
    )
    est = np.asarray(sk.predict(model, 4))
    x = np.arange(1, 5)
    np.testing.assert_allclose(est[0, 0], 10 * math.exp(0.5) * x**-0.5 * 1.5, rtol=1e-6)
    np.testing.assert_allclose(est[0, 1], np.full(4, 20 * 1.2), rtol=1e-6)


# ---------------------------------------------------------------- evaluations (hand-made)


def test_cross_task_errors_two_agent_example():
    # Train on the other task only; the target skill has no curve (xp = 1), and the only
    # trained skill t has T_t = M_t = {t}: gamma = omega = 1/2, so tp = (r - 1) / 2, mp = 0.
    # Target B (E = 20): agent 0 r(s0) = 2 -> est 30, errors 0, 6/24; agent 1 r = 1 -> est 20,
    #   errors 5/25, 0.
    # Target A (E = 10), k = 2: agent 0 r(s1) = 1.35 -> est 11.75, errors 8.25/20 twice;
    #   agent 1 r = 1.125 -> est 10.625, errors 0.0625. k = 1: r = 1.5 -> 12.5 (err 0.375),
    #   r = 1.25 -> 11.25 (err 0.125).
    # Prior: target A errors 0.5 / 0; target B (1/3 + 1/6)/2 = 0.25 / 0.1.
    table = tiny_table()
    data = dense(TWO_AGENTS, [10.0, 20.0])
    res = sk.cross_task_transfer(data, table, (1, 2))
    np.testing.assert_allclose(np.asarray(res.no_transfer_by_target), [[0.5, 0.0], [0.25, 0.1]],
                               atol=1e-6)
    np.testing.assert_allclose(np.asarray(res.no_transfer), [0.375, 0.05], atol=1e-6)
    expect_k = {1: [[0.375, 0.125], [0.125, 0.1]], 2: [[0.4125, 0.0625], [0.125, 0.1]]}
    for i, k in enumerate((1, 2)):
        np.testing.assert_allclose(np.asarray(res.multi_by_target[i]), expect_k[k], atol=1e-6)
        np.testing.assert_allclose(np.asarray(res.single_by_target[i]), expect_k[k], atol=1e-6)
        np.testing.assert_allclose(np.asarray(res.multi[i]), np.mean(expect_k[k], 0), atol=1e-6)


def test_extrapolation_errors_two_agent_example():
    table = tiny_table()
    data = dense(TWO_AGENTS, [10.0, 20.0])
    d = np.asarray(TWO_AGENTS)

    def err(est):  # est[agent][skill] constant over demos
        e = np.abs(np.asarray(est)[:, :, None] - d) / d
        return e.mean((1, 2))

    # no transfer, k = 1: each agent's own first demo.
    no_tr = err([[20, 30], [10, 25]])
    # naive transfer: mean over agents of demo 1: s0 15, s1 27.5.
    naive = err([[15, 27.5], [15, 27.5]])
    # experience curve, one demo index: beta = 0, alpha = mean ln(d / E) over agents.
    xp0, xp1 = math.sqrt(2.0 * 1.0), math.sqrt(1.5 * 1.25)
    curve = err([[10 * xp0, 20 * xp1]] * 2)
    # proficiency: both skills trained; T = {s0, s1}, M_s0 = {s0}, M_s1 = {s1}. d_M = 0, so
    # omega_T = 0 for both and tool weights fall back to uniform; gamma_T = 1/4, gamma_M = 3/4.
    # agent 0 (r = 2, 1.5): tp = (1/4*1 + 1/4*0.5)/2 = 0.1875, mp = 0.75, 0.375.
    # agent 1 (r = 1, 1.25): tp = 0.03125, mp = 0, 0.1875.
    f = np.array([[1 + 0.1875 + 0.75, 1 + 0.1875 + 0.375], [1.03125, 1 + 0.03125 + 0.1875]])
    prof = err(np.array([10.0, 20.0]) * f)
    # full model: curve on d / (f E) at x = 1 -> xp = geometric mean over agents.
    y = np.array([[2.0, 1.5], [1.0, 1.25]]) / f
    xp = np.sqrt(y[0] * y[1])
    full = err(np.array([10.0, 20.0]) * xp * f)
    got = np.asarray(sk.extrapolation(data, table, (1,)))[:, 0]
    np.testing.assert_allclose(got, np.stack([no_tr, naive, curve, prof, full]), atol=1e-5)
    np.testing.assert_allclose(no_tr, [0.0625, 0.0625])  # hand check of the helper itself
    np.testing.assert_allclose(naive, [0.7291666667 / 4, 1.475 / 4])
    np.testing.assert_allclose(prof, [0.40625 / 4, 0.30625 / 4])
    # future-only test set: demo 2 only; no transfer errors 0 and 6/24 (agent 0), 0 and 5/20.
    fut = np.asarray(sk.extrapolation(data, table, (1,), test="future"))[0, 0]
    np.testing.assert_allclose(fut, [0.125, 0.125], atol=1e-6)


def test_full_model_beats_cross_agent_methods_on_simulated_data():
    table = sk.furniture_skills()
    data = sk.simulate(jax.random.PRNGKey(4), table, SMALL)
    e = np.asarray(sk.extrapolation(data, table, (3,))).mean(-1)[:, 0]
    by = dict(zip(sk.METHODS, e, strict=True))
    assert by["full model"] < by["proficiency"] < by["naive transfer"]
    assert by["full model"] < by["experience curve"]


# ---------------------------------------------------------------- simulator


def test_furniture_tasks_share_tools_and_motor_skills():
    table = sk.furniture_skills()
    assert table.task_names == ("chair", "table", "shelf")
    assert np.bincount(np.asarray(table.task)).tolist() == [7, 7, 9]
    task, tool, motor = (np.asarray(a) for a in (table.task, table.tool, table.motor))
    for cls in (tool, motor):
        for c in set(cls.tolist()) - {-1}:
            assert len(set(task[cls == c].tolist())) >= 2  # every class spans two tasks


def test_simulate_shapes_and_determinism():
    table = sk.furniture_skills()
    key = jax.random.PRNGKey(7)
    a = sk.simulate(key, table)
    b = sk.simulate(key, table)
    c = sk.simulate(jax.random.PRNGKey(8), table)
    assert a.durations.shape == (20, 23, 25) and bool(a.observed.all())
    np.testing.assert_allclose(np.asarray(a.durations), np.asarray(b.durations), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(a.durations), np.asarray(sk.simulate(key, table)
                                                                     .durations))
    assert not np.allclose(np.asarray(a.durations), np.asarray(c.durations))
    assert np.all(np.asarray(a.durations) > 0) and np.all(np.asarray(a.prior) > 0)
    # experience: later demos are faster on average
    d = np.asarray(a.durations)
    assert d[:, :, -5:].mean() < 0.8 * d[:, :, :5].mean()


# ---------------------------------------------------------------- CSV


def test_traces_csv_round_trip(tmp_path):
    table = sk.furniture_skills()
    data = sk.simulate(jax.random.PRNGKey(2), table, SMALL)
    # drop some executions to exercise the observed mask
    obs = np.asarray(data.observed).copy()
    obs[1, 5, 3] = obs[2, 0, :] = obs[3, 7, 0] = False
    data = sk.SkillData(jnp.where(obs, data.durations, 1.0), jnp.asarray(obs), data.prior)
    traces = sk.data_to_traces(data, table)
    path = tmp_path / "traces.csv"
    sk.save_traces_csv(path, traces, table, agent_names=["ann", "bob", "cy", "dee"])
    header = path.read_text().splitlines()[0]
    assert header == "agent,task,subtask,demo,duration"
    loaded, names = sk.load_traces_csv(path, table)
    assert names == ("ann", "bob", "cy", "dee")
    back = sk.traces_to_data(loaded, table, n_agents=4, n_demos=6, prior=data.prior)
    np.testing.assert_array_equal(np.asarray(back.observed), obs)
    np.testing.assert_array_equal(np.asarray(back.durations), np.asarray(data.durations))

    tpath = tmp_path / "skills.csv"
    sk.save_skill_table_csv(tpath, table)
    t2 = sk.load_skill_table_csv(tpath)
    assert t2.skill_names == table.skill_names and t2.tool_names == table.tool_names
    for f in ("task", "subtask", "tool", "motor", "expected"):
        np.testing.assert_array_equal(np.asarray(getattr(t2, f)), np.asarray(getattr(table, f)))


# ---------------------------------------------------------------- bad input


def _traces(**over):
    base = dict(agent=[0, 1], task=[0, 0], subtask=[0, 1], demo=[1, 1], duration=[5.0, 6.0])
    base.update(over)
    return sk.Traces(*(np.asarray(base[k]) for k in sk.Traces._fields))


@pytest.mark.parametrize(
    "over, match",
    [
        (dict(duration=[5.0, -1.0]), "> 0"),
        (dict(duration=[0.0, 6.0]), "> 0"),
        (dict(duration=[np.nan, 6.0]), "finite"),
        (dict(demo=[0, 1]), "1-based"),
        (dict(subtask=[0, 0], agent=[0, 0]), "duplicate"),
        (dict(task=[0, 5]), "task id"),
        (dict(subtask=[0, 7]), "subtask"),
        (dict(agent=[0, 1, 2]), "equal length"),
    ],
)
def test_traces_bad_input(over, match):
    with pytest.raises(ValueError, match=match):
        sk.traces_to_data(_traces(**over), sk.furniture_skills())


def test_other_bad_input(tmp_path):
    table = sk.furniture_skills()
    path = tmp_path / "t.csv"
    path.write_text("agent,task,subtask,demo,duration\np1,bookcase,0,1,3.0\n")
    with pytest.raises(ValueError, match="unknown task 'bookcase'"):
        sk.load_traces_csv(path, table)
    path.write_text("agent,task,subtask,demo\np1,chair,0,1\n")
    with pytest.raises(ValueError, match="columns"):
        sk.load_traces_csv(path, table)
    path.write_text("agent,task,subtask,demo,duration\np1,chair,0,1,-2\n")
    with pytest.raises(ValueError, match="> 0"):
        sk.load_traces_csv(path, table)
    with pytest.raises(ValueError, match="> 0"):
        sk.make_skill_table([("a", "x", None, "m", 0.0)])
    with pytest.raises(ValueError, match="contiguous"):
        sk.make_skill_table([("a", "x", None, "m", 1.0), ("b", "y", None, "m", 1.0),
                             ("a", "z", None, "m", 1.0)])
    data = sk.simulate(jax.random.PRNGKey(0), table, SMALL)
    with pytest.raises(ValueError, match="shape"):
        sk.check_data(sk.SkillData(data.durations[:, :5], data.observed[:, :5], data.prior),
                      table)
    with pytest.raises(ValueError, match="finite"):
        sk.check_data(sk.SkillData(data.durations.at[0, 0, 0].set(jnp.nan), data.observed,
                                   data.prior), table)
    with pytest.raises(ValueError, match="no executions"):
        sk.traces_to_data(sk.Traces(*(np.zeros(0) for _ in range(5))), table)
    with pytest.raises(ValueError, match="prior"):
        sk.traces_to_data(_traces(), table, prior=jnp.ones(3))
    with pytest.raises(ValueError, match="'all' or 'future'"):
        sk.extrapolation(data, table, (1,), test="past")
    with pytest.raises(ValueError, match="two tasks"):
        sk.cross_task_transfer(data, tiny_table([("A", "s", "w", "m", 1.0)]), (1,))
    with pytest.raises(ValueError, match=">= 0"):
        sk.AgentSimConfig(noise_sd=-0.1)


# ---------------------------------------------------------------- reproduction (slow)


@pytest.mark.slow
def test_appa_quick_reproduction_writes_results(tmp_path):
    import json

    from hrcjax.experiments.appa import run

    summary = run(tmp_path, quick=True, seed=1)
    for name in ("appa_results.json", "appa_cross_task.csv", "appa_extrapolation.csv",
                 "figA3a_cross_task.png", "figA3b_extrapolation.png", "appa_skills.csv",
                 "appa_traces_run0.csv"):
        assert (tmp_path / name).stat().st_size > 0
    res = json.loads((tmp_path / "appa_results.json").read_text())
    assert res["seed"] == 1 and res["versions"]["jax"]
    values = np.asarray(res["cross_task"]["conditions"]["all other tasks"]["values"])
    assert values.shape == (2, 5, 20)  # runs x training amounts x agents
    np.testing.assert_allclose(summary["cross_task"]["all other tasks"]["mean"],
                               values[:, -1].mean())
    ct = summary["cross_task"]
    assert ct["no transfer"]["mean"] > ct["single task"]["mean"] > ct["all other tasks"]["mean"]
