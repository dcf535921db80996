"""Hostile but realistic inputs: every refusal is one line naming the file (and line, key or
array) or the option as typed, nothing is silently coerced, sizes are refused before they are
allocated, seeds are range-checked where they enter, and one output folder has one writer.

No test here compiles a JAX program (the refusals come before any work)."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import threading
import time
import zipfile

import jax
import numpy as np
import pytest
from model_files import make_model

from hrcjax.cli import main
from hrcjax.cli.common import error_message
from hrcjax.experiments import runner
from hrcjax.hmm.checks import check_fit_memory, fit_memory_bytes
from hrcjax.io.documents import DocumentError, parse_json, parse_yaml
from hrcjax.io.limits import SizeLimitError
from hrcjax.io.lock import LOCK_NAME, FolderLockedError, lock_folder
from hrcjax.io.recordings import RecordingsError, read_recordings
from hrcjax.support.model_file import ModelFileError, load_model, save_model
from hrcjax.tasks.htm import HTMError, Leaf, Task, load_task
from hrcjax.tasks.preference_sets.files import PreferenceFileError, load_preferences

TASK = {"name": "t", "root": {"kind": "alternative", "probabilities": [0.5, 0.5], "children": [
    {"kind": "leaf", "name": "a"}, {"kind": "leaf", "name": "b"}]}}


def _one_line_error(capsys, argv, *parts):
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hrcjax: error: "), err
    for p in parts:
        assert str(p) in err, (p, err)
    return err


def _argparse_error(capsys, argv, part):
    with pytest.raises(SystemExit) as e:
        main([str(a) for a in argv])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert part in err, err


# ---------------------------------------------------------------------------------------------
# seeds


def test_jax_keys_wrap_seeds_modulo_2_32_which_is_why_seeds_are_checked():
    # The reason for the range: key(2**32) is key(0), so provenance would disagree.
    same = jax.random.key_data(jax.random.key(2**32)) == jax.random.key_data(jax.random.key(0))
    assert bool(np.all(same))


@pytest.mark.parametrize("seed", ["4294967296", "-1", str(2**63), "18446744073709551616", "٣",
                                  "7.0"])
@pytest.mark.parametrize("cmd", [["tasks", "show", "chair", "--seed"],
                                 ["simulate", "--task", "chair", "--observation", "signature",
                                  "-n", "1", "--out", "x", "--seed"],
                                 ["simulate", "--task", "chair", "--observation", "signature",
                                  "-n", "1", "--out", "x", "--signature-seed"],
                                 ["fit", "--task", "chair", "--obs", "o.npz", "--out", "m.npz",
                                  "--seed"],
                                 ["reproduce", "appA", "--quick", "--seed"]])
def test_cli_seeds_outside_0_to_2_32_minus_1_are_refused(capsys, cmd, seed):
    _argparse_error(capsys, [*cmd, seed], f"argument {cmd[-1]}: must be an integer in "
                    "0..4294967295")


def test_cli_seed_bounds_are_accepted(capsys):
    assert main(["tasks", "show", "chair_simple", "--seed", "4294967295"]) == 0
    assert "seed 4294967295" in capsys.readouterr().out


@pytest.mark.parametrize("seed", [2**32, 2**63, -1, True, 7.0, "7"])
def test_python_seed_check_refuses_what_would_wrap(seed):
    with pytest.raises(ValueError, match="seed must be an integer in 0..4294967295"):
        runner.check_seed(seed)


def test_python_seed_check_accepts_numpy_integers():
    assert runner.check_seed(np.uint32(2**32 - 1)) == 2**32 - 1
    assert runner.check_seed(0) == 0


def test_runner_refuses_a_wrapping_seed_before_writing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="seed must be an integer in 0..4294967295, got "
                       "4294967303"):
        runner.run_resolved("appA", runner.resolve("appA", quick=True), out, seed=2**32 + 7)
    assert not out.exists()  # no result whose provenance could disagree with its numbers


def test_sweep_refuses_a_wrapping_seed_before_writing(tmp_path):
    import dataclasses

    from hrcjax.experiments.sweeps import example, load_sweep, run_sweep

    cfg = tmp_path / "s.yaml"
    cfg.write_text(example("learning"))
    sweep = dataclasses.replace(load_sweep(cfg), seed=2**32)
    with pytest.raises(ValueError, match=r"s\.yaml: seed must be an integer in 0..4294967295"):
        run_sweep(sweep, tmp_path / "out")
    assert not (tmp_path / "out").exists()
    cfg.write_text(example("learning").replace("seed: 0", f"seed: {2**32}"))
    with pytest.raises(ValueError, match="seed: must be <= 4294967295"):
        load_sweep(cfg)


# ---------------------------------------------------------------------------------------------
# YAML aliases, nesting, the metadata repr


def _alias_bomb(levels: int = 9, width: int = 9) -> str:
    lines = ["name: bomb", "root: {kind: leaf, name: a}", "metadata:",
             "  a0: &a0 [" + ", ".join(["x"] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


def test_a_9x9_yaml_alias_bomb_is_refused_at_its_first_anchor(tmp_path, capsys):
    path = tmp_path / "bomb.yaml"
    path.write_text(_alias_bomb())
    # refused at the first anchor (line 4), before any alias is expanded
    with pytest.raises(HTMError, match=r"bomb\.yaml: line 4: not valid YAML: found anchor &a0: "
                       "YAML anchors and aliases are not accepted"):
        load_task(path)
    _one_line_error(capsys, ["tasks", "show", path], "bomb.yaml: line 4", "anchor &a0")
    prefs = tmp_path / "bomb_prefs.yaml"
    prefs.write_text("name: p\nbehaviours: &b [x]\nlabels: {a: *b}\n")
    with pytest.raises(PreferenceFileError, match=r"bomb_prefs\.yaml: line 2: .*anchor &b"):
        load_preferences(prefs)
    sweep = tmp_path / "bomb_sweep.yaml"
    sweep.write_text("kind: learning\nx:\n" + _alias_bomb().split("metadata:\n")[1])
    _one_line_error(capsys, ["sweep", sweep], "bomb_sweep.yaml: line 3", "anchor &a0")


def test_an_alias_alone_is_refused_too():
    with pytest.raises(DocumentError, match=r"f\.yaml: line 1: .*found (undefined )?alias|"
                       r"f\.yaml: line 1: not valid YAML"):
        parse_yaml("a: *x\n", "f.yaml")


def test_task_metadata_is_not_in_the_repr_or_the_hash():
    # A 9^9 tree of shared references: a repr would take minutes and gigabytes.
    meta: list = ["x"] * 9
    for _ in range(8):
        meta = [meta] * 9
    task = Task("t", Leaf("a"), metadata={"objects": meta})
    text = repr(task)
    assert "objects" not in text and len(text) < 200  # the metadata is not walked
    assert task == Task("t", Leaf("a")) and hash(task) == hash(Task("t", Leaf("a")))


def test_json_nesting_limit_and_numbers_are_strict():
    with pytest.raises(DocumentError, match=r"f\.json: line 1: nested more than 64 levels"):
        parse_json("[" * 100000 + "]" * 100000, "f.json")
    with pytest.raises(DocumentError, match="NaN is not a JSON number"):
        parse_json('{"p": NaN}', "f.json")
    with pytest.raises(DocumentError, match="1e999 is too large"):
        parse_json('{"p": 1e999}', "f.json")
    with pytest.raises(DocumentError, match="key 'p' is given twice"):
        parse_json('{"p": 1, "p": 2}', "f.json")
    assert parse_json('{"p": [1, 2.5, "x"]}', "f.json") == {"p": [1, 2.5, "x"]}
    assert parse_yaml("p: 1e-3\n", "f.yaml") == {"p": 1e-3}  # a number, as in YAML 1.2


# ---------------------------------------------------------------------------------------------
# task and preference files: strict schemas


@pytest.mark.parametrize("mutate, part", [
    (lambda d: d["root"].update(probabilities=["0.5", "0.5"]),
     "probabilities[0] must be a number, got a string '0.5'"),
    (lambda d: d["root"].update(probabilities=[True, False]),
     "probabilities[0] must be a number, got true"),
    (lambda d: d["root"]["children"][0].update(name=3), "'name' must be a string, got 3"),
    (lambda d: d["root"]["children"][0].update(children=[]),
     "unknown key 'children' (a leaf has no children)"),
    (lambda d: d.update(extra=1), "unknown key 'extra' at the top level"),
    (lambda d: d["root"].update(kind=1), "'kind' must be a string, got 1"),
    (lambda d: d.update(name=["t"]), "'name' must be a string, got a list"),
    (lambda d: d.update(metadata=[1]), "'metadata' must be a mapping, got a list"),
])
def test_task_files_are_not_coerced(tmp_path, mutate, part):
    d = json.loads(json.dumps(TASK))
    mutate(d)
    path = tmp_path / "t.json"
    path.write_text(json.dumps(d))
    with pytest.raises(HTMError) as e:
        load_task(path)
    assert str(e.value).startswith(f"{path}: ") and part in str(e.value)


def test_task_file_duplicate_keys_and_bad_bytes_name_the_file(tmp_path, capsys):
    path = tmp_path / "dup.json"
    path.write_text('{"name": "t", "name": "u", "root": {"kind": "leaf", "name": "a"}}')
    with pytest.raises(HTMError, match=r"dup\.json: key 'name' is given twice"):
        load_task(path)
    bad = tmp_path / "latin1.json"
    bad.write_bytes(b'{"name": "t\x80", "root": {"kind": "leaf", "name": "a"}}')
    _one_line_error(capsys, ["tasks", "show", bad], f"{bad}: line 1: not UTF-8 text "
                    "(byte 0x80 at column 12)")
    yaml_dup = tmp_path / "dup.yaml"
    yaml_dup.write_text("name: t\nroot: {kind: leaf, name: a}\nname: u\n")
    with pytest.raises(HTMError, match=r"dup\.yaml: line 3: .*duplicate key 'name'"):
        load_task(yaml_dup)


PREFS = {"name": "p", "kind": "labels", "behaviours": ["x"], "labels": {"a": ["x"]},
         "rules": [{"add": ["x"], "at": ["a"], "group": ["a"], "rank": 1, "ref": None}]}


@pytest.mark.parametrize("mutate, part", [
    (lambda d: d["rules"][0].update(rank="1"), "rules[0].rank must be an integer >= 1, got a "
                                               "string '1'"),
    (lambda d: d["rules"][0].update(rank=True), "rules[0].rank must be an integer >= 1, got true"),
    (lambda d: d.update(behaviours=[1]), "behaviours[0] must be a string, got 1"),
    (lambda d: d.update(colour="red"), "unknown key 'colour'"),
    (lambda d: d["rules"][0].update(when=1), "rules[0]: unknown key 'when'"),
    (lambda d: d.update(labels=[]), "labels must be a mapping of leaf names, got a list"),
    (lambda d: d.update(no_action=0), "no_action must be a string, got 0"),
])
def test_preference_files_are_not_coerced(tmp_path, mutate, part):
    d = json.loads(json.dumps(PREFS))
    mutate(d)
    path = tmp_path / "p.json"
    path.write_text(json.dumps(d))
    with pytest.raises(PreferenceFileError) as e:
        load_preferences(path)
    assert str(e.value).startswith(f"{path}: ") and part in str(e.value)


def test_valid_preference_file_still_loads(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps(PREFS))
    p = load_preferences(path)
    assert p.behaviours == ("x",) and p.rules[0].rank == 1


def test_non_utf8_preference_file_names_the_file(tmp_path, capsys):
    bad = tmp_path / "p.json"
    bad.write_bytes(b'{"name": "p\xff"}')
    _one_line_error(capsys, ["preferences", "show", bad], f"{bad}: line 1: not UTF-8 text")


# ---------------------------------------------------------------------------------------------
# recordings: tracebacks that became one-line errors


def test_npy_renamed_npz_is_a_one_line_error(tmp_path):
    path = tmp_path / "obs.npz"
    np.save(tmp_path / "obs.npy", np.zeros((2, 3, 4)))
    os.rename(tmp_path / "obs.npy", path)
    with pytest.raises(RecordingsError, match=r"obs\.npz: not an NPZ file"):
        read_recordings(path)


def _npz_with_header(path, name, shape, descr="<f8", extra=64, compress=False):
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False,
                                               "shape": shape})
    kind = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(path, "w", kind) as z:
        z.writestr(name, buf.getvalue() + b"\0" * extra)
    return path


def test_npz_header_claiming_a_huge_shape_is_refused_before_allocation(tmp_path):
    path = _npz_with_header(tmp_path / "huge.npz", "obs.npy", (10**6, 10**6, 5))
    with pytest.raises(RecordingsError, match=r"huge\.npz: array 'obs' of shape \(1000000, "
                       r"1000000, 5\) \(float64\) would need 36\.4 TiB, over the limit of 8\.0 "
                       "GiB .*HRCJAX_MEMORY_LIMIT"):
        read_recordings(path)
    short = _npz_with_header(tmp_path / "short.npz", "obs.npy", (10, 10, 5))
    with pytest.raises(RecordingsError, match=r"short\.npz: array 'obs' declares shape "
                       r"\(10, 10, 5\) .* but the member holds 64 bytes"):
        read_recordings(short)


def test_csv_steps_are_ascii_digits(tmp_path):
    for step in ("²", "٣", "３"):
        path = tmp_path / "o.csv"
        path.write_text(f"recording,step,f\nr,{step},1\n", encoding="utf-8")
        with pytest.raises(RecordingsError, match=rf"o\.csv: line 2, column 'step': '{step}' is "
                           "not a step number"):
            read_recordings(path)


def test_fit_refuses_bad_csv_steps_naming_file_and_line(tmp_path, capsys):
    path = tmp_path / "o.csv"
    path.write_text("recording,step,f\nr,1,1\nr,²,0\n", encoding="utf-8")
    _one_line_error(capsys, ["fit", "--task", "chair_simple", "--obs", path, "--out",
                             tmp_path / "m.npz"], f"{path}: line 3, column 'step': '²'")


# ---------------------------------------------------------------------------------------------
# sizes refused with the memory they would need


def test_fit_memory_is_counted_and_refused_before_allocation(monkeypatch):
    assert fit_memory_bytes(100000, 6, 13, 5, itemsize=4) == 4 * (4 * 6 * 13 * 100000
                                                                  + 3 * 10**10 + 2 * 500000)
    with pytest.raises(SizeLimitError, match=r"--states 100000: the fit of K = 100000 states "
                       r".* would need 111\.9 GiB, over the limit of 8\.0 GiB \(set "
                       "HRCJAX_MEMORY_LIMIT"):
        check_fit_memory(100000, 6, 13, 5, what="--states")
    monkeypatch.setenv("HRCJAX_MEMORY_LIMIT", "200G")  # the user raises the limit
    check_fit_memory(100000, 6, 13, 5, what="--states")
    monkeypatch.setenv("HRCJAX_MEMORY_LIMIT", "lots")
    with pytest.raises(ValueError, match="HRCJAX_MEMORY_LIMIT must be a size"):
        check_fit_memory(2, 1, 1, 1)


def test_cli_fit_states_100000_is_refused_with_the_memory_needed(tmp_path, capsys):
    obs = tmp_path / "o.npz"
    np.savez(obs, obs=np.zeros((6, 12, 5)))
    _one_line_error(capsys, ["fit", "--task", "chair_simple", "--obs", obs, "--states",
                             "100000", "--out", tmp_path / "m.npz"],
                    "--states 100000: the fit of K = 100000 states to N = 6 recordings x "
                    "T = 13 steps x D = 5 features (1 restart) would need 111.9 GiB, over the "
                    "limit of 8.0 GiB", "HRCJAX_MEMORY_LIMIT")
    assert not (tmp_path / "m.npz").exists()


@pytest.mark.parametrize("argv, part", [
    (["--tol", "-1"], "argument --tol: must lie in [0, inf), got -1"),
    (["--tol", "nan"], "argument --tol: must be a finite number"),
    (["--iters", "0"], "argument --iters: must be >= 1, got 0"),
    (["--restarts", "0"], "argument --restarts: must be >= 1, got 0"),
    (["--folds", "1"], "argument --folds: must be >= 2, got 1"),
    (["--threshold", "1.5"], "argument --threshold: must lie in [0, 1], got 1.5"),
    (["--dt", "-1"], "argument --dt: must be >= 0, got -1"),
])
def test_fit_options_are_refused_as_typed(capsys, argv, part):
    _argparse_error(capsys, ["fit", "--task", "chair", "--obs", "o.npz", "--out", "m.npz",
                             *argv], part)


# ---------------------------------------------------------------------------------------------
# model files: meaning, dtypes, sizes


def _rewrite(src, dst, change, compress=False):
    kind = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(dst, "w", kind) as b:
        for info in a.infolist():
            data = change(info.filename, a.read(info.filename))
            if data is not None:
                b.writestr(info.filename, data)
    return dst


def _npy(a):
    buf = io.BytesIO()
    np.lib.format.write_array(buf, a)
    return buf.getvalue()


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "m.npz"
    save_model(path, make_model())
    return path


def test_model_with_num_above_den_is_refused(model_path, tmp_path):
    def change(name, data):
        if name == "preference_num.npy":
            return _npy(np.lib.format.read_array(io.BytesIO(data)) + 10)
        return data
    bad = _rewrite(model_path, tmp_path / "b.npz", change)
    with pytest.raises(ModelFileError, match=r"b\.npz: array 'preference_num' index \[0, 0\] is "
                       r".*more than preference_den\[0\]"):
        load_model(bad)


def test_model_float16_is_refused(model_path, tmp_path):
    def change(name, data):
        if name == "hmm_emission.npy":
            return _npy(np.lib.format.read_array(io.BytesIO(data)).astype(np.float16))
        if name == "metadata.json":
            meta = json.loads(data)
            meta["arrays"]["hmm_emission"]["dtype"] = "<f2"
            return json.dumps(meta).encode()
        return data
    bad = _rewrite(model_path, tmp_path / "f16.npz", change)
    with pytest.raises(ModelFileError, match=r"f16\.npz: array 'hmm_emission' has dtype <f2 "
                       r"\(float16\); allowed: <f4, <f8"):
        load_model(bad)


def test_model_member_claiming_a_huge_shape_is_refused_before_reading(model_path, tmp_path):
    def change(name, data):
        if name == "hmm_emission.npy":
            buf = io.BytesIO()
            np.lib.format.write_array_header_1_0(buf, {"descr": "<f4", "fortran_order": False,
                                                       "shape": (10**7, 10**6)})
            return buf.getvalue()
        return data
    bad = _rewrite(model_path, tmp_path / "h.npz", change)
    with pytest.raises(ModelFileError, match=r"h\.npz: array 'hmm_emission' of shape "
                       r"\(10000000, 1000000\) \(float32\) would need 36\.4 TiB"):
        load_model(bad)


def test_compressed_member_sizes_are_checked_before_inflating(model_path, tmp_path,
                                                               monkeypatch):
    k, d = 3, 200000  # 2.3 MiB of zeros, a few KiB compressed

    def change(name, data):
        if name == "hmm_emission.npy":
            return _npy(np.zeros((k, d), np.float32))
        if name == "metadata.json":
            meta = json.loads(data)
            meta["arrays"]["hmm_emission"]["shape"] = [k, d]
            return json.dumps(meta).encode()
        return data
    bad = _rewrite(model_path, tmp_path / "z.npz", change, compress=True)
    assert os.path.getsize(bad) < 100_000
    monkeypatch.setenv("HRCJAX_MEMORY_LIMIT", "1M")
    with pytest.raises(ModelFileError, match=r"z\.npz: array 'hmm_emission' of shape "
                       r"\(3, 200000\) \(float32\) would need 2\.3 MiB, over the limit of "
                       r"1\.0 MiB"):
        load_model(bad)


def test_model_metadata_nested_100000_deep_is_one_line(model_path, tmp_path, capsys):
    def change(name, data):
        return (b"[" * 100000 + b"]" * 100000) if name == "metadata.json" else data
    bad = _rewrite(model_path, tmp_path / "deep.npz", change)
    with pytest.raises(ModelFileError, match=r"deep\.npz: metadata\.json: line 1: nested more "
                       "than 16 levels deep"):
        load_model(bad)
    _one_line_error(capsys, ["predict", "--model", bad, "--obs", "o.npz"],
                    f"{bad}: metadata.json: line 1: nested more than 16 levels deep")


def test_model_bad_dt_names_the_file(model_path, tmp_path, capsys):
    def change(name, data):
        if name == "metadata.json":
            meta = json.loads(data)
            meta["dt"] = 10**9
            return json.dumps(meta).encode()
        return data
    bad = _rewrite(model_path, tmp_path / "dt.npz", change)
    obs = tmp_path / "o.npz"
    np.savez(obs, obs=np.zeros((1, 5, 4)))
    _one_line_error(capsys, ["predict", "--model", bad, "--obs", obs],
                    f"{bad}: the model's dt 1000000000 is beyond the longest recording of "
                    f"{obs} (5 steps)")


def test_save_model_refuses_float16(tmp_path):
    m = make_model()
    m = m.replace(preference_den=m.preference_den.astype(np.float16))
    with pytest.raises(ValueError, match="must be float32 or float64, got float16"):
        save_model(tmp_path / "m.npz", m)
    assert not (tmp_path / "m.npz").exists()


# ---------------------------------------------------------------------------------------------
# the CLI's error boundary


def test_unexpected_exceptions_keep_their_traceback(monkeypatch):
    import hrcjax.cli.parser as parser

    def boom(_):
        raise TypeError("a bug")
    monkeypatch.setattr(parser, "cmd_tasks_list", boom)
    with pytest.raises(TypeError, match="a bug"):
        main(["tasks"])


def test_a_closed_pipe_ends_quietly(monkeypatch, capsys):
    class Closed(io.StringIO):
        def write(self, _):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["tasks"]) == 141
    assert capsys.readouterr().err == ""


def test_error_messages_are_one_line():
    assert error_message(ValueError("a\n  b")) == "a b"
    assert error_message(KeyError("unknown task 'x'")) == "unknown task 'x'"
    assert error_message(FileNotFoundError(2, "No such file or directory", "x.json")) == (
        "x.json: No such file or directory")


def test_missing_file_names_it(tmp_path, capsys):
    _one_line_error(capsys, ["fit", "--task", "chair_simple", "--obs", tmp_path / "nope.npz",
                             "--out", tmp_path / "m.npz"], "nope.npz")


# ---------------------------------------------------------------------------------------------
# one writer per output folder


def test_a_second_lock_on_a_folder_is_refused_naming_the_holder(tmp_path):
    out = tmp_path / "out"
    with lock_folder(out, "hrcjax sweep a.yaml"):
        assert (out / LOCK_NAME).read_text() == f"{os.getpid()} hrcjax sweep a.yaml\n"
        with pytest.raises(FolderLockedError) as e:
            with lock_folder(out, "hrcjax sweep b.yaml"):
                pass
        assert str(e.value) == (f"{out}: another hrcjax process, pid {os.getpid()} (hrcjax "
                                "sweep a.yaml), is writing into this folder; wait for it to "
                                "finish (or pass --wait), or choose another --out")
    with lock_folder(out):  # free again once released
        pass
    assert (out / LOCK_NAME).read_text() == ""  # emptied: reruns leave identical folders


def test_wait_waits_for_the_holder(tmp_path, capsys):
    out = tmp_path / "out"
    order = []

    def hold():
        with lock_folder(out, "first"):
            order.append("first in")
            time.sleep(0.3)
            order.append("first out")

    t = threading.Thread(target=hold)
    t.start()
    while not order:
        time.sleep(0.01)
    with lock_folder(out, "second", wait=True):
        order.append("second in")
    t.join()
    assert order == ["first in", "first out", "second in"]
    assert "waiting for pid" in capsys.readouterr().err


def test_sweep_and_reproduce_refuse_a_locked_folder(tmp_path, capsys):
    from hrcjax.experiments.sweeps import example

    cfg = tmp_path / "s.yaml"
    cfg.write_text(example("learning"))
    out = tmp_path / "out"
    with lock_folder(out, "hrcjax sweep other.yaml"):
        _one_line_error(capsys, ["sweep", cfg, "--out", out, "--quiet"],
                        f"{out}: another hrcjax process, pid {os.getpid()} (hrcjax sweep "
                        "other.yaml)")
    with lock_folder(out / "appA", "hrcjax reproduce appA"):
        _one_line_error(capsys, ["reproduce", "appA", "--quick", "--out", out],
                        f"{out / 'appA'}: another hrcjax process, pid {os.getpid()}")
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME, "appA"]
    assert sorted(p.name for p in (out / "appA").iterdir()) == [LOCK_NAME]


_HOLDER = ("import sys; from hrcjax.io.lock import lock_folder\n"
           "with lock_folder(sys.argv[1], 'hrcjax sweep held.yaml'):\n"
           "    print('locked', flush=True); sys.stdin.read()\n")


@pytest.mark.integration
def test_a_lock_held_by_another_process_is_refused_and_released_when_it_ends(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(FolderLockedError, match=rf"pid {proc.pid} \(hrcjax sweep "
                           r"held\.yaml\)"):
            with lock_folder(out):
                pass
    finally:
        proc.stdin.close()
        proc.wait(30)
    with lock_folder(out):  # released when the holder ended
        pass
    proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    proc.kill()  # SIGKILL: the operating system releases the lock
    proc.wait(30)
    with lock_folder(out):
        pass


@pytest.mark.integration
def test_a_closed_pipe_ends_quietly_in_a_real_pipe():
    proc = subprocess.Popen([sys.executable, "-m", "hrcjax.cli", "tasks", "show", "chair"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()  # like `| head -1`
    err = proc.stderr.read().decode()
    proc.wait(60)
    assert "Broken pipe" not in err and "Traceback" not in err
