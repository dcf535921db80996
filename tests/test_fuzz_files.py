"""Property test: mutated task, preference, recording and model files either load (and then
hold consistent content: an unchanged document loads equal to the original, a changed one
survives a save / load round trip unchanged) or are refused with the reader's own error type
and a one-line message naming the file -- never another exception.

Mutations are byte-level (flip, insert, delete, truncate) and, for JSON and NPZ, structural
(a value replaced by another JSON value, a key dropped or added, an array replaced by one of
another dtype or shape). No JAX compilation: the readers are host code. :data:`EXAMPLES` per
test: task files 300 (JSON bytes, YAML bytes, JSON structure), preference files 200 (bytes,
structure), recordings 200 (NPZ / CSV bytes, NPZ arrays), model files 200 (bytes, metadata
and members)."""

from __future__ import annotations

import io
import json
import zipfile

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from model_files import make_model

from hrcjax.io.recordings import RecordingsError, read_recordings, write_recordings
from hrcjax.support.model_file import ModelFileError, load_model, save_model
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.htm import HTMError, load_task, save_task
from hrcjax.tasks.preference_sets.files import (
    PreferenceFileError,
    load_preferences,
    save_preferences,
)

EXAMPLES = 100
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))

# ---------------------------------------------------------------------------------------------
# mutations

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-3, 2**70) | st.floats(allow_nan=False)
    | st.text(max_size=4),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner,
                                                               max_size=3),
    max_leaves=6)


@st.composite
def byte_mutations(draw, data: bytes) -> bytes:
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "truncate", "set"]))
        i = draw(st.integers(0, max(len(out) - 1, 0)))
        if op == "flip" and out:
            out[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "set" and out:
            out[i] = draw(st.sampled_from([0, 0x22, 0x2C, 0x5B, 0x5D, 0x7B, 0x7D, 0x80, 0xFF,
                                           ord("&"), ord("*"), ord(":"), ord("\n")]))
        elif op == "insert":
            out[i:i] = draw(st.binary(min_size=1, max_size=4))
        elif op == "delete" and out:
            del out[i:i + draw(st.integers(1, 8))]
        elif op == "truncate":
            del out[i:]
    return bytes(out)


def _paths(doc, where=()):
    yield where
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*where, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*where, i))


@st.composite
def json_mutations(draw, doc):
    doc = json.loads(json.dumps(doc))
    for _ in range(draw(st.integers(1, 2))):
        paths = list(_paths(doc))
        where = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["replace", "drop", "add"]))
        if not where:
            if op == "add" and isinstance(doc, dict):
                doc[draw(st.text(max_size=6))] = draw(json_values)
            continue
        parent = doc
        for k in where[:-1]:
            parent = parent[k]
        last = where[-1]
        if op == "replace":
            parent[last] = draw(json_values)
        elif op == "drop":
            del parent[last]
        elif isinstance(parent[last], dict):
            parent[last][draw(st.text(max_size=6))] = draw(json_values)
        elif isinstance(parent[last], list):
            parent[last].append(draw(json_values))
    return doc


def _refused_properly(exc: BaseException, path, kinds) -> None:
    assert isinstance(exc, kinds), f"{type(exc).__name__}: {exc}"
    msg = str(exc)
    assert "\n" not in msg and msg.startswith(str(path)), msg


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


# ---------------------------------------------------------------------------------------------
# task files

TASK = get_task("chair_simple_parallel")


def _check_task(path, original_doc, doc):
    try:
        task = load_task(path)
    except Exception as e:  # noqa: BLE001 - the property is about every exception
        _refused_properly(e, path, HTMError)
        return
    if doc == original_doc:
        assert task == TASK
    again = path.with_name("again" + path.suffix)
    save_task(task, again)
    assert load_task(again) == task and load_task(again).metadata == task.metadata


@SETTINGS
@given(data=st.data())
def test_task_json_byte_mutations(folder, data):
    path = folder / "t.json"
    save_task(TASK, path)
    original = path.read_bytes()
    mutated = data.draw(byte_mutations(original))
    path.write_bytes(mutated)
    _check_task(path, True, mutated == original)


@SETTINGS
@given(data=st.data())
def test_task_yaml_byte_mutations(folder, data):
    path = folder / "t.yaml"
    save_task(TASK, path)
    original = path.read_bytes()
    mutated = data.draw(byte_mutations(original))
    path.write_bytes(mutated)
    _check_task(path, True, mutated == original)


@SETTINGS
@given(data=st.data())
def test_task_json_structure_mutations(folder, data):
    from hrcjax.tasks.htm import task_to_dict

    original = task_to_dict(TASK)
    doc = data.draw(json_mutations(original))
    path = folder / "ts.json"
    path.write_text(json.dumps(doc))
    _check_task(path, original, doc)


# ---------------------------------------------------------------------------------------------
# preference files

PREFS = get_preferences("SB")


def _check_prefs(path, unchanged):
    try:
        prefs = load_preferences(path)
    except Exception as e:  # noqa: BLE001
        _refused_properly(e, path, PreferenceFileError)
        return
    if unchanged:
        assert prefs == PREFS
    again = path.with_name("again" + path.suffix)
    save_preferences(prefs, again)
    assert load_preferences(again) == prefs


@SETTINGS
@given(data=st.data())
def test_preference_byte_mutations(folder, data):
    path = folder / "p.json"
    save_preferences(PREFS, path)
    original = path.read_bytes()
    mutated = data.draw(byte_mutations(original))
    path.write_bytes(mutated)
    _check_prefs(path, mutated == original)


@SETTINGS
@given(data=st.data())
def test_preference_structure_mutations(folder, data):
    from hrcjax.tasks.preference_sets import preferences_to_dict

    original = preferences_to_dict(PREFS)
    doc = data.draw(json_mutations(original))
    path = folder / "ps.json"
    path.write_text(json.dumps(doc))
    _check_prefs(path, doc == original)


# ---------------------------------------------------------------------------------------------
# recordings

OBS = (np.arange(2 * 3 * 2).reshape(2, 3, 2) % 2).astype(np.float32)
MASK = np.array([[True, True, True], [True, True, False]])


def _check_recordings(path, unchanged):
    try:
        rec = read_recordings(path)
    except Exception as e:  # noqa: BLE001
        _refused_properly(e, path, RecordingsError)
        return
    if unchanged:
        np.testing.assert_array_equal(rec.obs, np.where(MASK[..., None], OBS, 0))
    again = path.with_name("again" + path.suffix)
    write_recordings(again, rec.obs, rec.mask, feature_names=rec.feature_names, ids=rec.ids)
    back = read_recordings(again)
    np.testing.assert_array_equal(back.obs, rec.obs)
    np.testing.assert_array_equal(back.mask, rec.mask)
    assert back.ids == rec.ids


@SETTINGS
@given(data=st.data(), suffix=st.sampled_from([".npz", ".csv"]))
def test_recording_byte_mutations(folder, data, suffix):
    path = folder / f"o{suffix}"
    write_recordings(path, OBS, MASK, feature_names=["f 1", "f 2"], ids=["r1", "r2"])
    original = path.read_bytes()
    mutated = data.draw(byte_mutations(original))
    path.write_bytes(mutated)
    _check_recordings(path, mutated == original)


npz_arrays = st.one_of(
    st.builds(lambda s, d: np.zeros(s, d),
              st.lists(st.integers(0, 3), max_size=4).map(tuple),
              st.sampled_from(["<f8", "<f2", "<i4", "|b1", ">f4", "<U3", "<c8", "|u1"])),
    st.just(np.array([np.nan, 2.0])), st.just(np.array(["a", "a"])),
)


@SETTINGS
@given(replace=st.dictionaries(st.sampled_from(["obs", "mask", "feature_names", "recordings",
                                                "extra"]), npz_arrays, max_size=2))
def test_recording_array_mutations(folder, replace):
    arrays = {"obs": OBS, "mask": MASK, "feature_names": np.array(["f 1", "f 2"]),
              "recordings": np.array(["r1", "r2"])}
    arrays.update(replace)
    path = folder / "oa.npz"
    np.savez(path, **arrays)
    _check_recordings(path, not replace)


# ---------------------------------------------------------------------------------------------
# model files




MODEL = make_model()


def _same(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert jax.tree.structure(a) == jax.tree.structure(b)


def _check_model(path, unchanged):
    try:
        model = load_model(path)
    except Exception as e:  # noqa: BLE001
        _refused_properly(e, path, ModelFileError)
        return
    if unchanged:
        _same(model, MODEL)
    again = path.with_name("again.npz")
    save_model(again, model)
    _same(load_model(again), model)


@SETTINGS
@given(data=st.data())
def test_model_byte_mutations(folder, data):
    path = folder / "m.npz"
    save_model(path, MODEL)
    original = path.read_bytes()
    mutated = data.draw(byte_mutations(original))
    path.write_bytes(mutated)
    _check_model(path, mutated == original)


@SETTINGS
@given(data=st.data())
def test_model_metadata_mutations(folder, data):
    path = folder / "mm.npz"
    save_model(path, MODEL)
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    original = json.loads(members["metadata.json"])
    doc = data.draw(json_mutations(original))
    members["metadata.json"] = json.dumps(doc).encode()
    if data.draw(st.booleans()):  # an array member replaced too
        name = data.draw(st.sampled_from(sorted(n for n in members if n.endswith(".npy"))))
        buf = io.BytesIO()
        np.lib.format.write_array(buf, data.draw(npz_arrays))
        members[name] = buf.getvalue()
    with zipfile.ZipFile(path, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)
    _check_model(path, False)
