"""save_model / load_model (hrcjax.support.model_file): exact round trip, the documented layout
(NumPy opens it), atomic writes, and a clear error naming the file for a newer, truncated,
corrupt or inconsistent file."""

from __future__ import annotations

import io
import json
import os
import zipfile

import jax
import numpy as np
import pytest
from model_files import make_model

from hrcjax.support.model_file import (
    FORMAT_NAME,
    MODEL_FORMAT_VERSION,
    ModelFileError,
    load_model,
    save_model,
)


def assert_identical(a, b):
    assert jax.tree.structure(a) == jax.tree.structure(b)  # every static field equal
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape
        assert x.tobytes() == y.tobytes()  # bit-identical, NaN payloads included


@pytest.mark.parametrize("B", [2, 0])
def test_round_trip_is_exact(tmp_path, B):
    model = make_model(B=B)
    path = tmp_path / "m.npz"
    save_model(path, model)
    back = load_model(path)
    assert_identical(back, model)
    for field in ("feature_names", "behaviour_names", "task_name", "rule", "threshold", "dt",
                  "start_row", "fit_settings", "version"):
        assert getattr(back, field) == getattr(model, field)
        assert type(getattr(back, field)) is type(getattr(model, field))
    assert os.listdir(tmp_path) == ["m.npz"]  # no temporary file left


def test_layout_is_npz_plus_json(tmp_path):
    path = tmp_path / "m.npz"
    save_model(path, make_model())
    with np.load(path) as z:  # NumPy reads the arrays without hrcjax
        np.testing.assert_array_equal(z["hmm_emission"], make_model().hmm.emission)
        assert z["preference_num"].shape == (3, 2)
    with zipfile.ZipFile(path) as z:
        meta = json.loads(z.read("metadata.json"))
    assert meta["format"] == FORMAT_NAME and meta["format_version"] == MODEL_FORMAT_VERSION
    assert meta["behaviour_names"][0] == "bring part 0 – ü" and meta["dt"] == 2
    assert meta["arrays"]["hmm_transition"] == {"file": "hmm_transition.npy", "shape": [3, 3],
                                                "dtype": "<f4"}


def _rewrite(src, dst, *, meta=None, drop=(), replace=None):
    """Copies the archive ``src`` to ``dst`` with metadata edited / members dropped or
    replaced."""
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    if meta is not None:
        m = json.loads(members["metadata.json"])
        meta(m)
        members["metadata.json"] = json.dumps(m).encode()
    for n, data in (replace or {}).items():
        members[n] = data
    with zipfile.ZipFile(dst, "w") as z:
        for n, data in members.items():
            if n not in drop:
                z.writestr(n, data)


def _npy(a):
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def _bump(m):
    m["format_version"] = MODEL_FORMAT_VERSION + 1


@pytest.mark.parametrize("edit, match", [
    (lambda s, d: _rewrite(s, d, meta=_bump), "format version 2 is newer than this hrcjax reads"),
    (lambda s, d: d.write_bytes(s.read_bytes()[: len(s.read_bytes()) // 2]), "truncated"),
    (lambda s, d: d.write_bytes(b"hello"), "not an hrcjax model file"),
    (lambda s, d: _rewrite(s, d, meta=lambda m: m.pop("rule")), "missing key.*'rule'"),
    (lambda s, d: _rewrite(s, d, drop=("hmm_emission.npy",)), "missing array 'hmm_emission'"),
    (lambda s, d: _rewrite(s, d, drop=("metadata.json",)), "no metadata.json"),
    (lambda s, d: _rewrite(s, d, meta=lambda m: m.update(format="other")),
     "not an hrcjax model file"),
    (lambda s, d: _rewrite(s, d, meta=lambda m: m["feature_names"].pop()),
     r"'hmm_emission' has shape \(3, 4\), expected \(3, 3\) \(K = 3 states, D = 3"),
    (lambda s, d: _rewrite(s, d, replace={"preference_den.npy": _npy(np.ones(4, np.float32))},
                           meta=lambda m: m["arrays"]["preference_den"].update(shape=[4])),
     r"'preference_den' has shape \(4,\), expected \(3,\)"),
    (lambda s, d: _rewrite(s, d, replace={"hmm_initial.npy": _npy(np.ones(2, np.float32))}),
     r"'hmm_initial' has shape \(2,\) but metadata.json declares \[3\]"),
    (lambda s, d: _rewrite(s, d, replace={"metadata.json": b'{"format": '}),
     r"metadata.json: line 1: not valid JSON: .*\(column 12\)"),
    (lambda s, d: _rewrite(s, d, meta=lambda m: m.update(rule="max")), "rule must be"),
    (lambda s, d: _rewrite(s, d, meta=lambda m: m.update(dt=-1)), "dt must be"),
    (lambda s, d: _rewrite(s, d, replace={"hmm_transition.npy": _npy(np.ones((3, 3), "f4"))}),
     "invalid HMM parameters: transition rows must sum to 1"),
])
def test_bad_file_names_the_file_and_the_problem(tmp_path, edit, match):
    good = tmp_path / "good.npz"
    save_model(good, make_model())
    bad = tmp_path / "bad.npz"
    edit(good, bad)
    with pytest.raises(ModelFileError, match=match) as err:
        load_model(bad)
    assert str(bad) in str(err.value)


def test_flipped_byte_is_caught_by_the_crc(tmp_path):
    path = tmp_path / "m.npz"
    save_model(path, make_model())
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("hmm_emission.npy")
    pos = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.file_size - 2
    data[pos] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ModelFileError, match=r"m\.npz.*(corrupt|CRC)"):
        load_model(path)


def test_missing_file_names_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.npz"):
        load_model(tmp_path / "nope.npz")


def test_failed_save_leaves_no_file_and_keeps_the_old_one(tmp_path):
    path = tmp_path / "m.npz"
    bad = make_model().replace(fit_settings=(("optimizer", object()),))
    with pytest.raises(ValueError, match="JSON"):
        save_model(path, bad)
    assert os.listdir(tmp_path) == []
    save_model(path, make_model())
    before = path.read_bytes()
    with pytest.raises(ValueError, match="feature_names"):
        save_model(path, make_model().replace(feature_names=("a",)))
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["m.npz"]
    save_model(path, make_model(seed=1))  # replacing works
    assert_identical(load_model(path), make_model(seed=1))
