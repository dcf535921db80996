"""Chapter 4: one task model shared by every preference set / test task.

The reference is training each configuration on its own (:func:`ch4.sweep_states`): for the
same run keys, the shared model's errors must be equal (the HMM is user-independent, Sec 4.1;
only Eq 4.1 sees the labels).
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from hrcjax.experiments import ch4
from hrcjax.experiments.ch4 import engine, stages

_SMALL = dict(num_train=12, runs=3, num_test=2, em_iters=4)


def _cfg(name: str, **kw) -> ch4.Ch4Config:
    return dataclasses.replace(ch4.apply_profile(ch4.EXPERIMENTS[name], "thesis"),
                               **{**_SMALL, **kw})


def test_shared_task_model_equals_separate_training():
    # user 1, user 2 and a transfer test task on one task model (Figs 4.5, 4.6, 4.8).
    cfgs = [_cfg("fig4_5", label_counts=(2, 4)), _cfg("fig4_6", label_counts=(2, 4)),
            _cfg("fig4_8_transfer", label_counts=(3,))]
    assert len(ch4.group_configs(cfgs)) == 1
    keys = jax.random.split(jax.random.key(7), 3)
    shared = ch4.sweep_group_states(cfgs, 5, keys, buckets=())
    for cfg, got in zip(cfgs, shared, strict=True):
        want = ch4.sweep_states(cfg, 5, keys, buckets=())
        assert set(got) == set(want)
        for field in want:
            np.testing.assert_array_equal(got[field], want[field], err_msg=cfg.name + field)
    # user 1 and user 2 differ (the test is not comparing a config with itself)
    assert not np.array_equal(shared[0]["errors"], shared[1]["errors"])


def test_shared_model_objects_with_baseline_and_lenient():
    cfgs = [_cfg("fig4_12", label_counts=(2,)), _cfg("fig4_13_sbprime", label_counts=(2,))]
    keys = jax.random.split(jax.random.key(1), 3)
    shared = ch4.sweep_group_states(cfgs, 6, keys, buckets=())
    for cfg, got in zip(cfgs, shared, strict=True):
        want = ch4.sweep_states(cfg, 6, keys, buckets=())
        assert set(got) == set(want) and "errors_lenient" in got
        for field in want:
            np.testing.assert_array_equal(got[field], want[field], err_msg=cfg.name + field)
    assert "baseline" in shared[0] and "baseline" not in shared[1]


def test_the_task_model_is_trained_once_per_group(monkeypatch):
    calls = []
    real = stages.fit_task_model

    def counting(*args, **kwargs):
        calls.append(kwargs["cfg"].name)
        return real(*args, **kwargs)

    monkeypatch.setattr(engine, "fit_task_model", counting)
    # em_iters=3 is used by no other test: a fresh compiled fit stage, built on `counting`
    cfgs = [_cfg("fig4_5", label_counts=(2,), runs=2, em_iters=3),
            _cfg("fig4_6", label_counts=(2,), runs=2, em_iters=3)]
    ch4.sweep_group_states(cfgs, 3, jax.random.split(jax.random.key(0), 2), buckets=())
    assert len(calls) == 1  # traced once for both members


def test_configurations_that_cannot_share_are_refused_and_grouped_apart():
    a = _cfg("fig4_5", label_counts=(2,))
    b = _cfg("fig4_8_self")  # trained on another task
    c = dataclasses.replace(a, name="more_iters", em_iters=5)
    groups = ch4.group_configs([a, b, c, _cfg("fig4_6", label_counts=(2,))])
    assert [[x.name for x in g] for g in groups] == [["fig4_5", "fig4_6"], ["fig4_8_self"],
                                                      ["more_iters"]]
    with pytest.raises(ValueError, match="differs in train_task"):
        ch4.sweep_group_states([a, b], 3, jax.random.split(jax.random.key(0), 3))
    with pytest.raises(ValueError, match="em_iters"):
        ch4.sweep_group_states([a, c], 3, jax.random.split(jax.random.key(0), 3))


def test_figures_on_other_tasks_share_the_fit_and_score_compilations():
    # Figs 4.8 and 4.9 trained on their own tasks: other data stages, the same EM and scoring
    # (em_iters=2 is used by no other test, so the first call compiles every stage).
    compiled: list[str] = []

    def listener(event: str, duration: float, **kw: object) -> None:
        if event == "/jax/core/compile/backend_compile_duration":
            compiled.append(str(kw.get("fun_name")))

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        a, b = (_cfg(n, label_counts=(2,), em_iters=2) for n in ("fig4_8_self", "fig4_9_self"))
        keys = jax.random.split(jax.random.key(4), 3)
        ch4.sweep_states(a, 3, keys)
        first = list(compiled)
        compiled.clear()
        got = ch4.sweep_states(b, 3, keys)
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert {"jit(fit_task_model)", "jit(score)"} <= set(first)
    assert "jit(fit_task_model)" not in compiled and "jit(score)" not in compiled
    assert {"jit(train_data)", "jit(test_data)"} <= set(compiled)  # another task's data
    assert got["errors"].shape == (3, 1)
