"""Framework 1: windows, normalisation, window labels, the search, bootstrap, participants."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hrcjax.primitives import granularity as gr
from hrcjax.primitives import mocap

IDX = mocap.PRIMITIVE_INDEX


def test_pad_last_by_hand():
    x = np.array([[1, 2, 3, 0], [4, 5, 0, 0]])
    np.testing.assert_array_equal(gr.pad_last(x, np.array([3, 2]), 6),
                                  [[1, 2, 3, 3, 3, 3], [4, 5, 5, 5, 5, 5]])
    with pytest.raises(ValueError):
        gr.pad_last(x, np.array([3, 0]), 6)


def test_make_windows_by_hand():
    # G = 2 groups, N = 2 trials of lengths 5 and 9, window 4
    states = np.zeros((2, 2, 9))
    states[0, 0, :5] = [1, 2, 3, 4, 5]
    states[1, 0, :5] = [9, 8, 7, 6, 5]
    states[0, 1] = np.arange(9)
    states[1, 1] = np.arange(9) * 10
    w = gr.make_windows(states, np.array([5, 9]), window=4)
    np.testing.assert_array_equal(w.trial, [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(w.start, [0, 4, 0, 4, 8])
    np.testing.assert_array_equal(w.valid, [4, 1, 4, 4, 1])
    np.testing.assert_array_equal(w.values[1], [[5, 5, 5, 5], [5, 5, 5, 5]])
    np.testing.assert_array_equal(w.values[4], [[8, 8, 8, 8], [80, 80, 80, 80]])
    np.testing.assert_array_equal(w.values[2, 1], [0, 10, 20, 30])
    w1 = gr.make_windows(states, np.array([5, 9]), trials=np.array([1]), window=4)
    np.testing.assert_array_equal(w1.values, w.values[2:])


def test_znormalise_by_hand():
    v = np.array([[[0.0, 2.0], [1.0, 1.0]], [[4.0, 6.0], [3.0, 3.0]]])  # (W=2, G=2, L=2)
    z, stats = gr.znormalise_windows(v, "global")
    # group 0 values 0, 2, 4, 6: mean 3, sd sqrt(5); group 1 values 1, 1, 3, 3: mean 2, sd 1
    s5 = np.sqrt(5.0)
    np.testing.assert_allclose(z, [[-3 / s5, -1 / s5, -1, -1], [1 / s5, 3 / s5, 1, 1]],
                               rtol=1e-6)
    np.testing.assert_allclose(stats[0], [3.0, 2.0])
    z2, _ = gr.znormalise_windows(v[:1], "global", stats)  # reuses the training statistics
    np.testing.assert_allclose(z2, z[:1], rtol=1e-6)
    zw, none = gr.znormalise_windows(v, "window")
    assert none is None
    np.testing.assert_allclose(zw, [[-1, 1, 0, 0], [-1, 1, 0, 0]])  # constant group -> 0
    with pytest.raises(ValueError, match="znorm"):
        gr.znormalise_windows(v, "per-trial")


def test_window_labels_by_hand():
    lab = np.full((1, 12), IDX["idle"])
    lab[0, 1:4] = IDX["pick_up_screw"]  # window 0: 3 screw steps, 1 nut step
    lab[0, 0] = IDX["pick_up_nut"]
    lab[0, 4:6] = IDX["pick_up_nut"]  # window 1: 2 nut, 2 screw -> tie -> lower class
    lab[0, 6:8] = IDX["pick_up_screw"]
    lab[0, 8] = IDX["pick_up_frame"]  # window 2 (valid steps 8..9 only)
    lab[0, 10:] = IDX["pick_up_screw"]  # beyond the trial's length: ignored
    states = np.zeros((3, 1, 12))
    w = gr.make_windows(states, np.array([10]), window=4)
    np.testing.assert_array_equal(gr.window_labels(lab, w, "low_3", 4), [1, 1, 0])
    np.testing.assert_array_equal(gr.window_labels(lab, w, "low_2", 4), [1, 1, 0])
    np.testing.assert_array_equal(gr.window_labels(lab, w, "high_3", 4), [1, 1, 2])
    np.testing.assert_array_equal(gr.window_labels(lab, w, "intermediate_2", 4), [1, 1, 0])
    np.testing.assert_array_equal(gr.window_labels(lab, w, "low_3", 4, min_steps=3),
                                  [1, 0, 0])
    with pytest.raises(ValueError, match="unknown granularity"):
        gr.window_labels(lab, w, "fine", 4)


THESIS = {"low_2": 0.31, "intermediate_2": 0.82, "high_2": 0.81}


def test_search_on_thesis_table():
    res = gr.search_granularity(THESIS, subclass_scores={"high_3": [0.78, 0.82],
                                                         "low_3": [0.40, 0.46]})
    assert res["chosen"] == "intermediate_2"
    assert [s["significant"] for s in res["steps"]] == [False, True]
    assert res["separable"] == {"high_3": True, "low_3": False}


@pytest.mark.parametrize(
    ("scores", "p_values", "chosen"),
    [
        ({"high_2": 0.9, "intermediate_2": 0.88, "low_2": 0.85}, None, "low_2"),
        ({"high_2": 0.9, "intermediate_2": 0.7, "low_2": 0.69}, None, "high_2"),
        ({"high_2": 0.4, "intermediate_2": 0.9, "low_2": 0.9}, None, None),
        # a large drop that the bootstrap does not confirm is not significant
        ({"high_2": 0.9, "intermediate_2": 0.85, "low_2": 0.6},
         {("intermediate_2", "low_2"): 0.2}, "low_2"),
        ({"high_2": 0.9, "intermediate_2": 0.85, "low_2": 0.6},
         {("intermediate_2", "low_2"): 0.01}, "intermediate_2"),
        # small steps that each stay under min_drop are accepted one by one
        ({"high_2": 0.9, "intermediate_2": 0.82, "low_2": 0.74}, None, "low_2"),
    ],
)
def test_search_hand_made_tables(scores, p_values, chosen):
    assert gr.search_granularity(scores, p_values=p_values)["chosen"] == chosen


def test_search_validation():
    with pytest.raises(ValueError, match="no score"):
        gr.search_granularity({"high_2": 0.9})
    with pytest.raises(ValueError, match="not finite"):
        gr.search_granularity({"high_2": np.nan, "intermediate_2": 0.1, "low_2": 0.1})


def test_positive_f1_by_hand():
    y = np.array([1, 1, 0, 0, 2, 2])
    p = np.array([1, 0, 1, 0, 2, 1])
    # class 1: tp 1, fp 2, fn 1 -> F1 = 2/5; class 2: tp 1, fp 0, fn 1 -> 2/3
    np.testing.assert_allclose(gr.positive_f1(y, p, 3), (0.4 + 2 / 3) / 2)
    np.testing.assert_allclose(gr.positive_f1(y, p, 2), 0.4)  # label 1 only
    w = np.array([[1, 1, 1, 1, 1, 1], [2, 0, 0, 1, 1, 1]], float)
    # weighted: class 1 tp 2, fp 1, fn 0 -> 4/5; class 2 tp 1, fp 0, fn 1 -> 2/3
    np.testing.assert_allclose(gr.positive_f1(y, p, 3, weights=w),
                               [(0.4 + 2 / 3) / 2, (0.8 + 2 / 3) / 2])


def test_bootstrap_drop():
    rng = np.random.default_rng(0)
    groups = np.repeat(np.arange(10), 6)
    y = rng.integers(0, 2, 60)
    same = gr.bootstrap_drop(jax.random.key(0), groups, (y, y, 2), (y, y, 2), 200)
    assert same[0] == 0.0 and same[1] == 1.0
    worse = gr.bootstrap_drop(jax.random.key(0), groups, (y, y, 2), (y, 1 - y, 2), 200)
    assert worse[0] == pytest.approx(1.0) and worse[1] < 0.01


def test_participant_classification_planted():
    rng = np.random.default_rng(1)
    # 3 participants with distinctive primitive patterns at their own speed; 4 trials each
    pattern = {0: [0, 1, 2, 1], 1: [3, 3, 0, 2], 2: [2, 0, 3, 1]}
    seqs, part, lengths = [], [], []
    for p, pat in pattern.items():
        for _ in range(4):
            reps = rng.integers(8, 14, size=len(pat)) * (1 + p)
            s = np.repeat(pat, reps)
            seqs.append(s)
            part.append(p)
            lengths.append(s.size)
    t = max(lengths)
    states = np.zeros((3, len(seqs), t))
    for n, s in enumerate(seqs):
        for g in range(3):
            states[g, n, : s.size] = (s + g) % 4
    part = np.array(part)
    test = np.array([0, 4, 8])
    train = np.setdiff1d(np.arange(12), test)
    series = gr.participant_series(states, np.array(lengths), downsample=2, train_idx=train)
    assert series.shape == (12, 3 * (-(-t // 2)))
    res = gr.classify_participants(series, part, train, test, k=3)
    assert res["correct"] == 3 and res["true"] == [0, 1, 2]


def test_learn_primitives_and_windows_end_to_end():
    data = mocap.simulate(3, num_participants=3, total_trials=None, min_trials=2, max_trials=2,
                          time_scale=0.15)
    train, test = mocap.holdout_split(data.participant, 0)
    model = gr.learn_primitives(jax.random.key(0), data, train, num_states=5, num_iters=8,
                                stride=2)
    g, n, t = model.states.shape
    assert (g, n, t) == (3, data.num_trials, data.labels.shape[1])
    assert np.all(model.states[:, ~data.mask] == -1)
    assert np.all((model.states[:, data.mask] >= 0) & (model.states[:, data.mask] < 5))
    obj = model.objective[:, ~np.isnan(model.objective).any(0)]
    assert np.all(np.diff(obj, axis=1) >= -1e-3 * np.abs(obj[:, 1:]))
    # stride 2: decoded states come in pairs
    both = data.mask[:, 0:t:2] & data.mask[:, 1:t:2]
    assert np.all((model.states[:, :, 0:t:2] == model.states[:, :, 1:t:2])[:, both])
    w = gr.make_windows(model.states, data.lengths, test)
    assert w.values.shape == (int(np.sum(-(-data.lengths[test] // 400))), 3, 400)
    x, _ = gr.znormalise_windows(w.values)
    ys = {lv: gr.window_labels(data.labels, w, lv) for lv in mocap.LEVEL_ORDER}
    reps, dist, _ = gr.classify_levels(x, x, ys, ys, radius=20)
    assert dist.shape == (x.shape[0], x.shape[0]) and np.allclose(np.diag(dist), 0, atol=1e-3)
    for lv in mocap.LEVEL_ORDER:  # self-classification of identical windows
        assert reps[lv]["k"] == (3 if mocap.LEVELS[lv].n_classes == 2 else 5)
