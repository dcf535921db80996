"""Motion-capture simulator: determinism, label/segment consistency, physics, I/O, splits."""

from __future__ import annotations

import numpy as np
import pytest

from hrcjax.primitives import mocap
from hrcjax.primitives.mocap.simulator import draw_scripts, host_rng, trial_counts

SMALL = dict(num_participants=4, total_trials=None, min_trials=2, max_trials=3,
             time_scale=0.2)


@pytest.fixture(scope="module")
def data():
    return mocap.simulate(7, **SMALL)


def _segments(labels_row: np.ndarray, length: int):
    """(label, start, end) runs of a label row (independent of the simulator's scripts)."""
    lab = labels_row[:length]
    cut = np.flatnonzero(np.diff(lab)) + 1
    starts = np.concatenate([[0], cut])
    ends = np.concatenate([cut, [length]])
    return [(int(lab[s]), int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def test_deterministic_per_seed(data):
    again = mocap.simulate(7, **SMALL)
    for name in ("rh", "lh", "obj", "labels", "lengths", "participant", "trial"):
        np.testing.assert_array_equal(getattr(data, name), getattr(again, name))
    other = mocap.simulate(8, **SMALL)
    assert not np.array_equal(other.lengths, data.lengths) or not np.allclose(
        other.rh, data.rh)


def test_shapes_sizes_and_padding(data):
    n, t = data.labels.shape
    assert data.rh.shape == (n, t, 3) and data.lh.shape == (n, t, 3)
    assert data.obj.shape == (n, t, 6) and t % 400 == 0
    counts = np.bincount(data.participant)
    assert counts.size == 4 and np.all((counts >= 2) & (counts <= 3))
    for p in range(4):
        np.testing.assert_array_equal(np.sort(data.trial[data.participant == p]),
                                      np.arange(counts[p]))
    valid = data.mask
    assert np.all(data.labels[valid] >= 0) and np.all(data.labels[~valid] == -1)
    assert np.all(np.isfinite(data.rh)) and np.all(data.rh[~valid] == 0)


def test_thesis_trial_counts():
    import jax

    cfg = mocap.MocapSimConfig()
    counts = trial_counts(host_rng(jax.random.key(0)), cfg)
    assert counts.size == 28 and counts.sum() == 158
    assert counts.min() >= 5 and counts.max() <= 10
    with pytest.raises(ValueError, match="impossible"):
        trial_counts(np.random.default_rng(0),
                     mocap.MocapSimConfig(num_participants=2, total_trials=50))


def test_task_script_consistency(data):
    """Every trial picks up each peg/nut/screw twice, the screwdriver and the frame once, and
    its pick-ups happen in the task order of Sec 3.3 (frame before screws before the
    screwdriver)."""
    pu = {v: k for k, v in mocap.PICK_UP.items()}
    for n in range(data.num_trials):
        segs = _segments(data.labels[n], int(data.lengths[n]))
        picks = [pu[lab] for lab, _, _ in segs if lab in pu]
        for obj, c in (("peg", 2), ("nut", 2), ("screw", 2), ("screwdriver", 1), ("frame", 1)):
            assert picks.count(obj) == c, (n, picks)
        assert picks.count("main_component") <= 2
        assert picks.index("frame") < picks.index("screw") < picks.index("screwdriver")
        assert max(i for i, p in enumerate(picks) if p in ("peg", "nut")) < picks.index("frame")
        # every pick-up is preceded by a reach and followed by a transport
        labs = [lab for lab, _, _ in segs]
        for i, lab in enumerate(labs):
            if lab in pu:
                assert mocap.PRIMITIVES[labs[i - 1]] == "reach"
                assert mocap.PRIMITIVES[labs[i + 1]] == "transport"
        assert mocap.PRIMITIVES[labs[0]] == "idle"


def test_signals_follow_the_labels(data):
    """Big-object pick-ups + transports move that object; small pick-ups move no object but
    dip the hand towards the table."""
    name = mocap.PRIMITIVES
    for n in range(data.num_trials):
        segs = _segments(data.labels[n], int(data.lengths[n]))
        for i, (lab, s, e) in enumerate(segs):
            if name[lab] == "pick_up_frame":
                _, s2, e2 = segs[i + 1]  # transport
                move = np.linalg.norm(data.obj[n, e2 - 1, :3] - data.obj[n, s, :3])
                assert move > 0.1
            if name[lab] in ("pick_up_peg", "pick_up_nut", "pick_up_screw"):
                seg_obj = data.obj[n, s:e]
                assert np.ptp(seg_obj, axis=0).max() < 0.02
                # one hand dips below the chord between its start and end heights
                dips = []
                for hand in (data.rh[n, s:e, 2], data.lh[n, s:e, 2]):
                    chord = np.linspace(hand[0], hand[-1], hand.size)
                    dips.append(np.max(chord - hand))
                assert max(dips) > 0.02


def test_default_size_matches_thesis():
    import jax

    # the segment scripts alone give the trial lengths (no rendering needed)
    scr, _ = draw_scripts(jax.random.key(0), mocap.MocapSimConfig())
    lengths = scr["steps"].sum(1)
    assert lengths.size == 158 and np.unique(scr["participant"]).size == 28
    sec = lengths / mocap.RATE_HZ
    assert 45 < sec.min() and sec.max() < 300 and 100 < sec.mean() < 160
    assert 20 < np.mean(np.ceil(lengths / 400)) < 35


def test_level_labels_table_3_1():
    idx = mocap.PRIMITIVE_INDEX
    lab = np.array([idx["idle"], idx["pick_up_screw"], idx["pick_up_nut"], idx["pick_up_peg"],
                    idx["pick_up_frame"], idx["pick_up_screwdriver"], -1])
    expect = {
        "low_2": [0, 1, 0, 0, 0, 0, -1],
        "low_3": [0, 1, 2, 0, 0, 0, -1],
        "intermediate_2": [0, 1, 1, 1, 0, 1, -1],
        "high_2": [0, 1, 1, 1, 1, 1, -1],
        "high_3": [0, 1, 1, 1, 2, 1, -1],
    }
    for level, want in expect.items():
        np.testing.assert_array_equal(mocap.level_labels(lab, level), want)
    with pytest.raises(ValueError, match="unknown granularity level"):
        mocap.level_labels(lab, "medium")


def test_holdout_split():
    part = np.array([0, 0, 1, 1, 1, 2, 0, 2])
    tr, te = mocap.holdout_split(part, 3)
    assert np.array_equal(np.sort(part[te]), [0, 1, 2])
    assert np.array_equal(np.sort(np.concatenate([tr, te])), np.arange(8))
    tr2, te2 = mocap.holdout_split(part, 3)
    assert np.array_equal(te, te2)


def test_npz_round_trip_and_validation(data, tmp_path):
    path = mocap.save_npz(tmp_path / "rec.npz", data)
    back = mocap.load_npz(path)
    for name in ("rh", "lh", "obj", "labels", "lengths", "participant", "trial"):
        np.testing.assert_array_equal(getattr(back, name), getattr(data, name))
    assert back.rate_hz == data.rate_hz and back.primitive_names == data.primitive_names
    np.savez(tmp_path / "bad.npz", rh=data.rh, lh=data.lh, obj=data.obj)
    with pytest.raises(ValueError, match="missing"):
        mocap.load_npz(tmp_path / "bad.npz")
    np.savez(tmp_path / "bad2.npz", rh=data.rh, lh=data.lh, obj=data.obj,
             lengths=data.lengths * 0, participant=data.participant)
    with pytest.raises(ValueError, match="lengths"):
        mocap.load_npz(tmp_path / "bad2.npz")


def test_from_trials_pads_with_last_value():
    rh = [np.arange(15.0).reshape(5, 3), np.ones((3, 3))]
    obj = [np.zeros((5, 1)), np.full((3, 1), 2.0)]
    d = mocap.from_trials(rh, rh, obj, [4, 4], labels=[np.zeros(5, int), np.ones(3, int)])
    assert d.rh.shape == (2, 400, 3) and list(d.lengths) == [5, 3] and list(d.trial) == [0, 1]
    np.testing.assert_array_equal(d.rh[0, 4:], np.tile([12.0, 13.0, 14.0], (396, 1)))
    np.testing.assert_array_equal(d.obj[1, :], np.full((400, 1), 2.0))
    assert np.all(d.labels[0, 5:] == -1) and np.all(d.labels[1, :3] == 1)
    with pytest.raises(ValueError, match="same length"):
        mocap.from_trials([np.zeros((4, 3))], [np.zeros((5, 3))], [np.zeros((4, 1))], [0])
    with pytest.raises(ValueError, match="NaN"):
        mocap.from_trials([np.full((4, 3), np.nan)], [np.zeros((4, 3))], [np.zeros((4, 1))],
                          [0])


def test_subset(data):
    idx = np.array([2, 0])
    sub = mocap.subset(data, idx)
    assert sub.num_trials == 2 and sub.rh.shape[1] % 400 == 0
    assert sub.rh.shape[1] >= sub.lengths.max()
    np.testing.assert_array_equal(sub.labels, data.labels[idx, : sub.rh.shape[1]])
    np.testing.assert_array_equal(sub.participant, data.participant[idx])
