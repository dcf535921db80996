"""hrcjax.io.recordings: the recordings / labels / leaves files against hand-written contents,
and every bad input refused with the file, the line (or array index) and the column. Leaves are
read through :func:`hrcjax.tasks.recorded_leaves.read_leaves`, which also checks them against
the task's HTM."""

from __future__ import annotations

import numpy as np
import pytest

from hrcjax.io.recordings import (
    RecordingsError,
    check_features,
    read_labels,
    read_leaf_table,
    read_recordings,
    write_labels,
    write_leaves,
    write_recordings,
)
from hrcjax.tasks.htm import Leaf, Parallel, Sequential, Task
from hrcjax.tasks.recorded_leaves import read_leaves

# Two recordings, 3 and 2 steps, features a, b; rows out of order, a "1.0" and spaces.
OBS_CSV = """recording,step,a,b
walk,2,0,1
walk,1,1,0
run,1, 1 ,1.0

walk,3,0,0
run,2,0,1
"""
OBS = np.array([[[1, 0], [0, 1], [0, 0]],
                [[1, 1], [0, 1], [0, 0]]], np.float32)
MASK = np.array([[1, 1, 1], [1, 1, 0]], bool)


def _write(path, text):
    path.write_text(text)
    return path


def test_read_csv_by_hand(tmp_path):
    rec = read_recordings(_write(tmp_path / "o.csv", OBS_CSV))
    assert rec.ids == ("walk", "run")  # order of first appearance
    assert rec.feature_names == ("a", "b")
    np.testing.assert_array_equal(rec.obs, OBS)
    np.testing.assert_array_equal(rec.mask, MASK)
    np.testing.assert_array_equal(rec.lengths, [3, 2])


def test_read_npz_by_hand(tmp_path):
    obs = OBS.copy()
    obs[1, 2] = np.nan  # unrecorded: ignored
    np.savez(tmp_path / "o.npz", obs=obs, mask=MASK.astype(np.int8))
    rec = read_recordings(tmp_path / "o.npz")
    assert rec.ids == ("0", "1") and rec.feature_names is None
    np.testing.assert_array_equal(rec.obs, OBS)
    np.testing.assert_array_equal(rec.mask, MASK)
    np.savez(tmp_path / "p.npz", obs=OBS.astype(bool))  # no mask: every step recorded
    assert read_recordings(tmp_path / "p.npz").mask.all()


def test_writers_by_hand(tmp_path):
    write_recordings(tmp_path / "o.csv", OBS, MASK, feature_names=["a", "b"], ids=["walk", "run"])
    assert (tmp_path / "o.csv").read_text() == (
        "recording,step,a,b\nwalk,1,1,0\nwalk,2,0,1\nwalk,3,0,0\nrun,1,1,1\nrun,2,0,1\n")
    write_recordings(tmp_path / "o.npz", OBS, MASK, ids=["walk", "run"])
    with np.load(tmp_path / "o.npz") as z:
        assert sorted(z.files) == ["mask", "obs", "recordings"]
        np.testing.assert_array_equal(z["obs"], OBS)
        assert z["recordings"].tolist() == ["walk", "run"]
    labels = np.zeros((2, 3, 3))
    labels[0, 1, [0, 2]] = 1
    labels[0, 2, 2] = 1
    labels[1, 2, 0] = 1  # unrecorded step: not written
    write_labels(tmp_path / "l.csv", labels, MASK, ["x", "y", "z"], ids=["walk", "run"])
    # "run" has nothing on: one row with an empty behaviour keeps it labelled.
    assert (tmp_path / "l.csv").read_text() == (
        "recording,step,behaviour\nwalk,2,x\nwalk,2,z\nwalk,3,z\nrun,1,\n")
    write_leaves(tmp_path / "v.csv", [[2, 0, 1], [1, 0, -1]], MASK, ["p", "q", "r"],
                 ids=["walk", "run"])
    assert (tmp_path / "v.csv").read_text() == (
        "recording,step,leaf\nwalk,1,r\nwalk,2,p\nwalk,3,q\nrun,1,q\nrun,2,p\n")


def test_read_labels_by_hand(tmp_path):
    rec = read_recordings(_write(tmp_path / "o.csv", OBS_CSV))
    lab = read_labels(_write(tmp_path / "l.csv", "step,behaviour,recording\n"
                             "3,z,walk\n1,x,walk\n1,z,walk\n"), rec, ["x", "y", "z"])
    expected = np.zeros((2, 3, 3), np.float32)
    expected[0, 0, [0, 2]] = 1
    expected[0, 2, 2] = 1
    np.testing.assert_array_equal(lab.labels, expected)
    np.testing.assert_array_equal(lab.labelled, [True, False])
    marker = read_labels(_write(tmp_path / "m.csv", "recording,step,behaviour\nrun,1,\n"), rec,
                         ["x", "y", "z"])
    np.testing.assert_array_equal(marker.labelled, [False, True])
    assert marker.labels.sum() == 0


def test_check_features_reorders_named_columns(tmp_path):
    rec = read_recordings(_write(tmp_path / "o.csv", OBS_CSV))
    swapped = check_features(rec, ["b", "a"])
    np.testing.assert_array_equal(swapped.obs, OBS[..., ::-1])
    assert swapped.feature_names == ("b", "a")


TASK = Task("t", Sequential((Parallel((Leaf("p"), Leaf("q"))), Leaf("r"))))


def test_read_leaves_by_hand(tmp_path):
    rec = read_recordings(_write(tmp_path / "o.csv", OBS_CSV))
    leaves = read_leaves(_write(tmp_path / "v.csv", "recording,step,leaf\n"
                                "walk,1,q\nwalk,2,p\nwalk,3,r\nrun,2,q\nrun,1,p\n"), rec, TASK)
    np.testing.assert_array_equal(leaves, [[1, 0, 2], [0, 1, -1]])


def test_read_leaf_table_keeps_the_lines_and_leaves_the_order_to_the_task(tmp_path):
    rec = read_recordings(_write(tmp_path / "o.csv", OBS_CSV))
    # 'r' before 'q' breaks the task's order, which only read_leaves checks.
    path = _write(tmp_path / "v.csv", "recording,step,leaf\n"
                  "walk,1,p\nwalk,2,r\nwalk,3,q\nrun,2,q\nrun,1,p\n")
    table = read_leaf_table(path, rec, TASK.leaf_names, TASK.name)
    np.testing.assert_array_equal(table.leaves, [[0, 2, 1], [0, 1, -1]])
    np.testing.assert_array_equal(table.lines, [[2, 3, 4], [6, 5, -1]])
    assert table.source == str(path)


# ---------------------------------------------------------------------------------------------
# bad inputs: (file text, the parts the message must contain)

BAD_OBS_CSV = [
    ("recording,step,a,b\nwalk,1,0,2\n", ["line 2", "column 'b'", "'2' is not 0 or 1"]),
    ("recording,step,a,b\nwalk,1,nan,0\n", ["line 2", "column 'a'", "NaN"]),
    ("recording,step,a,b\nwalk,1,,0\n", ["line 2", "column 'a'", "empty"]),
    ("recording,step,a,b\nwalk,1,0,1\nwalk,3,0,0\n", ["line 3", "column 'step'", "no step 2"]),
    ("recording,step,a,b\nwalk,2,0,1\n", ["line 2", "column 'step'", "no step 1"]),
    ("recording,step,a,b\nwalk,1,0,1\nrun,1,0,0\nwalk,1,1,1\n",
     ["line 4", "repeats line 2", "recording 'walk', step 1"]),
    ("recording,step,a,b\nwalk,0,0,1\n", ["line 2", "column 'step'", "start at 1"]),
    ("recording,step,a,b\nwalk,1.5,0,1\n", ["line 2", "column 'step'", "'1.5'"]),
    ("recording,step,a,b\nwalk,1,0\n", ["line 2", "3 fields", "header (line 1) has 4"]),
    ("recording,step,a,b\n,1,0,1\n", ["line 2", "column 'recording'", "empty recording id"]),
    ("", ["empty"]),
    ("recording,step,a,b\n", ["no data rows"]),
    ("recording,a,b\nwalk,0,1\n", ["line 1", "'recording' and 'step'"]),
    ("recording,step\nwalk,1\n", ["line 1", "no feature columns"]),
    ("recording,step,a,a\nwalk,1,0,1\n", ["line 1", "column 'a' appears twice"]),
    ('recording,step,a\n"walk,1,0\n', ["not a valid CSV"]),
]


@pytest.mark.parametrize("text,parts", BAD_OBS_CSV)
def test_bad_obs_csv(tmp_path, text, parts):
    path = _write(tmp_path / "bad.csv", text)
    with pytest.raises(RecordingsError) as e:
        read_recordings(path)
    for part in [str(path), *parts]:
        assert part in str(e.value)


def _bad_npz(tmp_path, **arrays):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    return path


BAD_NPZ = [
    (dict(mask=MASK), ["no array 'obs'"]),
    (dict(obs=OBS, masks=MASK), ["unexpected array 'masks'"]),
    (dict(obs=OBS[0]), ["'obs' must be (N, T, D)"]),
    (dict(obs=np.zeros((0, 3, 2))), ["'obs' is empty"]),
    (dict(obs=np.where(np.arange(3)[None, :, None] == 1, np.nan, OBS)),
     ["array 'obs' index [0, 1, 0]", "step 2", "column 'feature_1'", "NaN"]),
    (dict(obs=OBS * 3, feature_names=np.array(["a", "b"])),
     ["array 'obs' index [0, 0, 0]", "recording '0'", "step 1", "column 'a'", "not 0 or 1"]),
    (dict(obs=OBS, mask=np.array([[1, 0, 1], [1, 1, 0]])),
     ["array 'mask' index [0, 2]", "step 3 is recorded after unrecorded step 2"]),
    (dict(obs=OBS, mask=np.array([[1, 1, 1], [0, 0, 0]])),
     ["array 'mask' index [1]", "no recorded step"]),
    (dict(obs=OBS, mask=np.array([[1, 1, 1], [1, 2, 0]])),
     ["array 'mask' index [1, 1]", "not 0/1"]),
    (dict(obs=OBS, mask=MASK[:, :2]), ["'mask' must have shape (N, T) = (2, 3)"]),
    (dict(obs=OBS, feature_names=np.array(["a"])), ["'feature_names' must have shape (D,)"]),
    (dict(obs=OBS, recordings=np.array(["x", "x"])),
     ["array 'recordings' index [1]", "repeats index [0]"]),
    (dict(obs=OBS, recordings=np.array([1, 2])), ["'recordings' must hold strings"]),
    (dict(obs=np.array([[["a"]]])), ["'obs' must be bool, integer or float"]),
]


@pytest.mark.parametrize("arrays,parts", BAD_NPZ)
def test_bad_npz(tmp_path, arrays, parts):
    path = _bad_npz(tmp_path, **arrays)
    with pytest.raises(RecordingsError) as e:
        read_recordings(path)
    for part in [str(path), *parts]:
        assert part in str(e.value)


def test_npz_with_pickled_objects_or_not_a_zip(tmp_path):
    path = tmp_path / "obj.npz"
    np.savez(path, obs=OBS, recordings=np.array(["a", None], dtype=object))
    with pytest.raises(RecordingsError, match="array 'recordings' cannot be read"):
        read_recordings(path)
    _write(tmp_path / "text.npz", "not a zip")
    with pytest.raises(RecordingsError, match="text.npz: not an NPZ file"):
        read_recordings(tmp_path / "text.npz")
    with pytest.raises(RecordingsError, match="unknown recordings format '.txt'"):
        read_recordings(_write(tmp_path / "o.txt", OBS_CSV))
    with pytest.raises(FileNotFoundError):
        read_recordings(tmp_path / "missing.npz")


BAD_LABELS = [
    ("recording,step,behaviour\nwalk,1,w\n",
     ["line 2", "column 'behaviour'", "unknown behaviour 'w'", "x, y, z"]),
    ("recording,step,behaviour\nwalk,1,x\nsit,1,x\n",
     ["line 3", "column 'recording'", "recording 'sit' is not in", "o.csv"]),
    ("recording,step,behaviour\nrun,3,x\n",
     ["line 2", "column 'step'", "step 3 is beyond recording 'run'", "2 recorded steps"]),
    ("recording,step,behaviour\nwalk,1,x\nwalk,2,x\nwalk,1,x\n",
     ["line 4", "repeats line 2", "behaviour 'x'"]),
    ("recording,behaviour\nwalk,x\n", ["line 1", "missing column 'step'"]),
    ("recording,step,behaviour,leaf\nwalk,1,x,p\n", ["line 1", "unexpected column 'leaf'"]),
    ("", ["empty"]),
    ("recording,step,behaviour\n", ["no data rows"]),
    ("recording,step,behaviour\nwalk,-1,x\n", ["line 2", "column 'step'", "'-1'"]),
]


@pytest.mark.parametrize("text,parts", BAD_LABELS)
def test_bad_labels(tmp_path, text, parts):
    rec = read_recordings(_write(tmp_path / "o.csv", OBS_CSV))
    path = _write(tmp_path / "labels.csv", text)
    with pytest.raises(RecordingsError) as e:
        read_labels(path, rec, ["x", "y", "z"])
    for part in [str(path), *parts]:
        assert part in str(e.value)


BAD_LEAVES = [
    ("recording,step,leaf\nwalk,1,p\nwalk,2,r\nwalk,3,q\nrun,1,p\nrun,2,q\n",
     ["line 3", "column 'leaf'", "'r' cannot come at step 2 of recording 'walk'", "allows: q"]),
    ("recording,step,leaf\nwalk,1,p\nwalk,2,q\nwalk,3,s\n", ["line 4", "task 't' has no leaf 's'"]),
    ("recording,step,leaf\nwalk,1,p\nwalk,2,q\nwalk,3,r\nrun,1,p\n",
     ["recording 'run' has no row for step 2"]),
]


@pytest.mark.parametrize("text,parts", BAD_LEAVES)
def test_bad_leaves(tmp_path, text, parts):
    rec = read_recordings(_write(tmp_path / "o.csv", OBS_CSV))
    path = _write(tmp_path / "leaves.csv", text)
    with pytest.raises(RecordingsError) as e:
        read_leaves(path, rec, TASK)
    for part in [str(path), *parts]:
        assert part in str(e.value)


def test_features_that_do_not_match_a_model(tmp_path):
    csv_path = _write(tmp_path / "o.csv", OBS_CSV)
    with pytest.raises(RecordingsError) as e:
        read_recordings(csv_path, feature_names=["a", "c"])
    assert all(p in str(e.value) for p in [str(csv_path), "line 1", "missing 'c'",
                                           "unexpected 'b'"])
    npz_path = tmp_path / "o.npz"
    np.savez(npz_path, obs=OBS)
    with pytest.raises(RecordingsError) as e:
        read_recordings(npz_path, feature_names=["a", "b", "c"])
    assert all(p in str(e.value) for p in [str(npz_path), "array 'obs'", "2 feature columns",
                                           "has 3"])
    # Unnamed (NPZ) features of the right count are accepted against named ones.
    assert read_recordings(npz_path, feature_names=["u", "v"]).num_features == 2


def test_writers_refuse_bad_data_and_leave_no_file(tmp_path):
    with pytest.raises(ValueError, match="obs must be 0/1"):
        write_recordings(tmp_path / "o.csv", OBS * 2)
    with pytest.raises(ValueError, match="mask must mark a non-empty prefix"):
        write_recordings(tmp_path / "o.npz", OBS, [[1, 0, 1], [1, 1, 1]])
    with pytest.raises(ValueError, match="feature_names must be 2 unique"):
        write_recordings(tmp_path / "o.csv", OBS, feature_names=["a", "a"])
    with pytest.raises(ValueError, match="behaviour_names must be 3"):
        write_labels(tmp_path / "l.csv", np.zeros((2, 3, 3)), None, ["x", "y"])
    with pytest.raises(ValueError, match="leaves must index leaf_names"):
        write_leaves(tmp_path / "v.csv", [[0, 5, 1], [0, 1, 2]], None, ["p", "q", "r"])
    assert list(tmp_path.iterdir()) == []


def test_empty_npz_file(tmp_path):
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(RecordingsError, match="empty.npz: not an NPZ file"):
        read_recordings(tmp_path / "empty.npz")
