"""Your own task through the command line: simulate -> fit -> predict -> score, on a task file
that is not built in, and every bad input refused with no output file left behind."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from hrcjax.cli import main
from hrcjax.support.model_file import load_model

# Sequential root; a parallel node of two look-alike legs (same types, same objects); an
# alternative seat, glued (one leaf) or screwed and tightened (two leaves), so recordings have
# 6 or 7 steps; a last leaf. Every step is determined by the past except step 1 (which leg)
# and step 5 (glue or screw).
STOOL = {
    "name": "stool",
    "root": {"kind": "sequential", "children": [
        {"kind": "parallel", "children": [
            {"kind": "sequential", "children": [
                {"kind": "leaf", "name": "gather leg 1", "type": "gather leg"},
                {"kind": "leaf", "name": "attach leg 1", "type": "attach leg"}]},
            {"kind": "sequential", "children": [
                {"kind": "leaf", "name": "gather leg 2", "type": "gather leg"},
                {"kind": "leaf", "name": "attach leg 2", "type": "attach leg"}]}]},
        {"kind": "alternative", "probabilities": [0.5, 0.5], "children": [
            {"kind": "leaf", "name": "glue seat"},
            {"kind": "sequential", "children": [
                {"kind": "leaf", "name": "screw seat"}, {"kind": "leaf", "name": "tighten"}]}]},
        {"kind": "leaf", "name": "inspect"}]},
    "metadata": {"objects": {
        "inventory": {"leg": 2, "glue": 1, "screwdriver": 1, "checklist": 1},
        "needs": {"gather leg 1": {"leg": 1}, "gather leg 2": {"leg": 1},
                  "glue seat": {"glue": 1}, "screw seat": {"screwdriver": 1},
                  "inspect": {"checklist": 1}},
        "hold": ["attach leg 1", "attach leg 2", "tighten"],
        "step_flags": ["leg"]}},
}
BEHAVIOURS = ["bring leg", "bring screws", "hold", "bring glue", "bring screwdriver", "no action"]
PREFS = {
    "name": "stool user", "kind": "labels", "behaviours": BEHAVIOURS, "no_action": "no action",
    "labels": {"gather leg 1": ["bring leg"], "gather leg 2": ["bring leg"],
               "attach leg 1": ["hold"], "attach leg 2": ["hold"],
               "glue seat": ["bring glue"], "screw seat": ["bring screwdriver"],
               "tighten": ["hold"]},
    "rules": [{"add": ["bring screws"], "at": ["gather leg 1", "gather leg 2"],
               "group": ["gather leg 1", "gather leg 2"], "rank": 1, "ref": None}],
}
FEATURES = ["leg >0", "leg >1", "glue >0", "screwdriver >0", "checklist >0", "hold active",
            "leg brought now"]
OPEN = {1, 5}


def run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def rows(path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def stool(tmp_path_factory):
    """Task and preference files, a training set (40 recordings, 5 labelled, NPZ), a test set
    (40 other recordings, all labelled, CSV; the same size shares one compilation) and a model
    fitted on the training set."""
    d = tmp_path_factory.mktemp("stool")
    (d / "stool.json").write_text(json.dumps(STOOL))
    (d / "prefs.json").write_text(json.dumps(PREFS))
    common = ["--task", d / "stool.json", "-p", d / "prefs.json", "--observation", "objects"]
    assert run("simulate", *common, "-n", 40, "--labelled", 5, "--out", d / "train")[0] == 0
    assert run("simulate", *common, "-n", 40, "--seed", 1, "--format", "csv",
               "--out", d / "test")[0] == 0
    code, out, err = run("fit", "--task", d / "stool.json", "--obs", d / "train" / "obs.npz",
                         "--labels", d / "train" / "labels.csv", "-p", d / "prefs.json",
                         "--states", 16, "--restarts", 2, "--iters", 40,
                         "--out", d / "model.npz")
    assert code == 0, err
    assert "wrote" in out
    return d


def _by_step(path, key: str = "behaviour") -> dict[tuple[str, int], set[str]]:
    out: dict[tuple[str, int], set[str]] = {}
    for r in rows(path):
        out.setdefault((r["recording"], int(r["step"])), set()).add(r[key])
    return out


def test_simulate_writes_the_recorded_steps_as_derived_by_hand(stool):
    leaves = {k: v.pop() for k, v in _by_step(stool / "test" / "leaves.csv", "leaf").items()}
    labels = _by_step(stool / "test" / "labels.csv")
    obs = rows(stool / "test" / "obs.csv")
    assert list(obs[0]) == ["recording", "step", *FEATURES]
    steps = {(r["recording"], int(r["step"])): r for r in obs}
    assert set(steps) == set(leaves)
    length = {rid: 6 + (leaves[rid, 5] == "screw seat") for rid, _ in steps}
    assert len(length) == 40 and set(length.values()) == {6, 7}  # both seats were drawn
    assert len(obs) == sum(length.values())  # steps 1..T, no "before the task" row
    for rid, n in length.items():
        legs = glue = screw = check = 0
        for s in range(1, n + 1):
            leaf = leaves[rid, s]
            gather = leaf.startswith("gather")
            legs += gather
            glue += leaf == "glue seat"
            screw += leaf == "screw seat"
            check += leaf == "inspect"
            want = [legs > 0, legs > 1, glue > 0, screw > 0, check > 0,
                    leaf.startswith("attach") or leaf == "tighten", gather]
            assert [steps[rid, s][f] for f in FEATURES] == [str(int(v)) for v in want]
            expected = {"bring leg"} | ({"bring screws"} if gather and legs == 1 else set())
            if not gather:
                expected = {"attach leg 1": {"hold"}, "attach leg 2": {"hold"},
                            "glue seat": {"bring glue"}, "screw seat": {"bring screwdriver"},
                            "tighten": {"hold"}, "inspect": {"no action"}}[leaf]
            assert labels[rid, s] == expected
        assert leaves[rid, 1].replace("gather", "") == leaves[rid, 2].replace("attach", "")


def test_simulate_labels_only_the_first_recordings(stool):
    assert {r["recording"] for r in rows(stool / "train" / "labels.csv")} == set("01234")
    with np.load(stool / "train" / "obs.npz") as z:
        assert z["obs"].shape == (40, 7, 7)
        assert z["feature_names"].tolist() == FEATURES
        lengths = z["mask"].sum(1)
    assert set(lengths.tolist()) == {6, 7}
    assert len(rows(stool / "train" / "leaves.csv")) == lengths.sum()


def test_model_file_round_trips_exactly(stool, tmp_path):
    path = stool / "model.npz"
    model = load_model(path)
    assert model.num_states == 16
    assert model.feature_names == tuple(FEATURES)
    assert model.behaviour_names == tuple(BEHAVIOURS)
    assert (model.task_name, model.rule, model.threshold, model.dt) == ("stool", "threshold",
                                                                       0.5, 1)
    assert model.labelled
    with zipfile.ZipFile(path) as z:
        meta = json.loads(z.read("metadata.json"))
        for name, info in meta["arrays"].items():
            stored = np.lib.format.read_array(io.BytesIO(z.read(info["file"])))
            got = {"hmm_initial": model.hmm.initial, "hmm_transition": model.hmm.transition,
                   "hmm_emission": model.hmm.emission}.get(name, getattr(model, name, None))
            assert np.asarray(got).tobytes() == stored.tobytes(), name
    from hrcjax.support.model_file import save_model

    save_model(tmp_path / "again.npz", model)
    again = load_model(tmp_path / "again.npz")
    assert again.fit_settings == model.fit_settings and again.version == model.version
    for a, b in zip(again.hmm, model.hmm, strict=True):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_predict_and_score_end_to_end(stool):
    test = stool / "test"
    code, out, err = run("predict", "--model", stool / "model.npz", "--obs", test / "obs.csv")
    assert code == 0, err
    pred = list(csv.DictReader(io.StringIO(out)))
    assert list(pred[0]) == ["recording", "step", "predicted", *BEHAVIOURS]
    labels = _by_step(test / "labels.csv")
    assert len(pred) == len(labels)  # every recorded step, each with labels ("no action")
    # Errors by hand (Sec 4.2: false positives + false negatives) from predict's output.
    errors = {s: 0 for s in range(1, 8)}
    for r in pred:
        chosen = set(filter(None, r["predicted"].split("; ")))
        probs = {b: float(r[b]) for b in BEHAVIOURS}
        assert chosen == {b for b, p in probs.items() if p > 0.5}
        errors[int(r["step"])] += len(chosen ^ labels[r["recording"], int(r["step"])])
    determined = sum(e for s, e in errors.items() if s not in OPEN)
    n_determined = sum(int(r["step"]) not in OPEN for r in pred)
    assert determined <= 2  # "near zero": 40-odd determined steps, noise-free objects

    code, out, err = run("score", "--model", stool / "model.npz", "--obs", test / "obs.csv",
                         "--labels", test / "labels.csv", "--leaves", test / "leaves.csv",
                         "--task", stool / "stool.json", "-p", stool / "prefs.json",
                         "--format", "json")
    assert code == 0, err
    score = json.loads(out)
    assert score["strict"]["errors"] == sum(errors.values())
    assert score["strict"]["scored_steps"] == len(pred)
    assert score["strict_at_determined_steps"] == {"errors": determined,
                                                   "scored_steps": n_determined}
    # Tolerant: at steps 1 and 5 a prediction right for any leaf the task allows is right; by
    # hand, step 1's labels are the same for both legs, step 5's are {glue} or {screwdriver}.
    tolerant = determined + errors[1]
    for r in pred:
        if r["step"] == "5":
            chosen = set(filter(None, r["predicted"].split("; ")))
            tolerant += min(len(chosen ^ {"bring glue"}), len(chosen ^ {"bring screwdriver"}))
    assert score["tolerant"]["errors"] == tolerant
    assert score["lenient"]["errors"] <= score["tolerant"]["errors"] <= score["strict"]["errors"]
    assert score["log_likelihood"]["steps"] == len(pred)
    assert np.isfinite(score["log_likelihood"]["per_step"])

    code, out, _ = run("predict", "--model", stool / "model.npz", "--obs", test / "obs.csv",
                       "--format", "json", "--dt", 1)
    doc = json.loads(out)
    first = doc["recordings"][0]["steps"][0]
    assert first["step"] == 1 and set(first["probabilities"]) == set(BEHAVIOURS)
    assert first["predicted"] == [b for b in pred[0]["predicted"].split("; ") if b]


def test_score_without_leaves_gives_strict_only(stool):
    test = stool / "test"
    code, out, err = run("score", "--model", stool / "model.npz", "--obs", test / "obs.csv",
                         "--labels", test / "labels.csv")
    assert code == 0, err
    assert "strict" in out and "tolerant" not in out and "log-likelihood" in out


# ---------------------------------------------------------------------------------------------
# bad inputs: exit status 2, a message naming the problem, no output file


def _bad_obs_csv(path, value="2"):
    path.write_text("recording,step," + ",".join(FEATURES) + "\n"
                    f"a,1,1,0,0,0,0,0,{value}\n")
    return path


def test_fit_refuses_bad_recordings_and_labels(stool, tmp_path):
    out = tmp_path / "m.npz"
    base = ["fit", "--task", stool / "stool.json", "--states", 2, "--iters", 2, "--out", out]
    code, _, err = run(*base, "--obs", _bad_obs_csv(tmp_path / "o.csv"))
    assert code == 2 and "o.csv: line 2, column 'leg brought now'" in err
    for text, part in [("recording,step,behaviour\n0,1,bring hammer\n",
                        "line 2, column 'behaviour': unknown behaviour 'bring hammer'"),
                       ("recording,step,behaviour\n0,7,hold\n", "step 7 is beyond recording"),
                       ("recording,step,behaviour\n99,1,hold\n", "recording '99' is not in")]:
        (tmp_path / "l.csv").write_text(text)
        code, _, err = run(*base, "--obs", stool / "train" / "obs.npz", "--labels",
                           tmp_path / "l.csv", "-p", stool / "prefs.json")
        assert code == 2 and part in err and "l.csv" in err
    code, _, err = run(*base, "--obs", stool / "train" / "obs.npz", "--labels",
                       stool / "train" / "labels.csv")
    assert code == 2 and "--labels needs --preferences" in err
    code, _, err = run(*base[:-1], tmp_path / "missing" / "m.npz", "--obs",
                       stool / "train" / "obs.npz")
    assert code == 2 and "does not exist" in err
    code, _, err = run(*base[:4], 0, "--out", out, "--obs", stool / "train" / "obs.npz")
    assert code == 2 and "--states must be >= 1" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["l.csv", "o.csv"]


def test_predict_and_score_refuse_data_that_do_not_match_the_model(stool, tmp_path):
    out = tmp_path / "pred.csv"
    model = ["--model", stool / "model.npz"]
    renamed = tmp_path / "renamed.csv"
    text = (stool / "test" / "obs.csv").read_text().replace("checklist >0", "clipboard >0", 1)
    renamed.write_text(text)
    code, _, err = run("predict", *model, "--obs", renamed, "--out", out)
    assert code == 2
    assert "renamed.csv: line 1" in err and "missing 'checklist >0'" in err
    assert "unexpected 'clipboard >0'" in err
    np.savez(tmp_path / "short.npz", obs=np.zeros((2, 3, 5)))
    code, _, err = run("predict", *model, "--obs", tmp_path / "short.npz", "--out", out)
    assert code == 2 and "short.npz: array 'obs': 5 feature columns, but the model has 7" in err
    (tmp_path / "l.csv").write_text("recording,step,behaviour\n0,1,hold\n0,1,hold\n")
    code, _, err = run("score", *model, "--obs", stool / "test" / "obs.csv", "--labels",
                       tmp_path / "l.csv")
    assert code == 2 and "line 3: repeats line 2" in err
    code, _, err = run("predict", "--model", tmp_path / "l.csv", "--obs", renamed)
    assert code == 2 and "l.csv" in err
    assert not out.exists()


def test_simulate_refuses_bad_requests_and_writes_nothing(stool, tmp_path):
    out = tmp_path / "sim"
    code, _, err = run("simulate", "--task", "chair", "-p", "joint", "--observation", "objects",
                       "-n", 3, "--out", out)
    assert code == 2 and "'joint' is a (robot, human) pair set" in err
    no_objects = dict(STOOL, metadata={})
    (tmp_path / "plain.json").write_text(json.dumps(no_objects))
    code, _, err = run("simulate", "--task", tmp_path / "plain.json", "-p", stool / "prefs.json",
                       "--observation", "objects", "-n", 3, "--out", out)
    assert code == 2 and "has no object model" in err
    code, _, err = run("simulate", "--task", tmp_path / "plain.json", "-p", "SB",
                       "--observation", "signature", "-n", 3, "--out", out)
    assert code == 2 and "names leaves that task 'stool' does not have" in err
    code, _, err = run("simulate", "--task", tmp_path / "plain.json", "-p", stool / "prefs.json",
                       "--observation", "signature", "-n", 3, "--labelled", 4, "--out", out)
    assert code == 2 and "--labelled must lie in 0..3" in err
    assert not out.exists()


def test_deep_task_file_is_an_error_not_a_crash(tmp_path):
    text = '{"kind": "leaf", "name": "a"}'
    for _ in range(4999):
        text = '{"kind": "parallel", "children": [' + text + "]}"
    (tmp_path / "deep.json").write_text('{"name": "deep", "root": ' + text + "}")
    out = tmp_path / "sim"
    code, _, err = run("simulate", "--task", tmp_path / "deep.json", "-p", "SB",
                       "--observation", "signature", "-n", 2, "--out", out)
    assert code == 2 and "nested more than 100 levels deep" in err and "root/children[0]" in err
    assert not out.exists()


@pytest.mark.integration
def test_subprocess_smoke(tmp_path):
    """The command as a user runs it, once, in its own process (a two-leaf task file,
    signature observations, CSV)."""
    (tmp_path / "tiny.json").write_text(json.dumps(
        {"name": "tiny", "root": {"kind": "parallel", "children": [
            {"kind": "leaf", "name": "a"}, {"kind": "leaf", "name": "b"}]}}))
    (tmp_path / "p.json").write_text(json.dumps(
        {"name": "p", "behaviours": ["x", "y"], "labels": {"a": ["x"], "b": ["y"]}}))
    out = tmp_path / "sim"
    proc = subprocess.run(
        [sys.executable, "-m", "hrcjax.cli", "simulate", "--task", str(tmp_path / "tiny.json"),
         "-p", str(tmp_path / "p.json"), "--observation", "signature", "-n", "3",
         "--format", "csv", "--out", str(out)],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    obs = rows(out / "obs.csv")
    assert len(obs) == 3 * 2 and list(obs[0])[2:] == [f"feature_{j}" for j in range(1, 6)]
    assert {v for r in obs for k, v in r.items() if k.startswith("feature")} <= {"0", "1"}
    leaves = _by_step(out / "leaves.csv", "leaf")
    assert {(r, s): {"a": {"x"}, "b": {"y"}}[leaf.pop()] for (r, s), leaf in leaves.items()} \
        == _by_step(out / "labels.csv")


def test_an_unlabelled_model_predicts_nothing(stool, tmp_path):
    from hrcjax.support.model_file import save_model

    m = load_model(stool / "model.npz")
    unlabelled = m.replace(preference_num=m.preference_num[:, :0], behaviour_names=(),
                           preference_den=0 * m.preference_den)
    save_model(tmp_path / "unlabelled.npz", unlabelled)
    for cmd in (["predict"], ["score", "--labels", stool / "test" / "labels.csv"]):
        code, out, err = run(*cmd, "--model", tmp_path / "unlabelled.npz", "--obs",
                             stool / "test" / "obs.csv")
        assert code == 2 and "no labelled recordings" in err and not out


@pytest.mark.slow
def test_fit_states_auto(stool, tmp_path):
    out = tmp_path / "auto.npz"
    code, text, err = run("fit", "--task", stool / "stool.json", "--obs",
                          stool / "train" / "obs.npz", "--states", "auto", "--candidates", "2,4",
                          "--folds", 2, "--iters", 5, "--out", out)
    assert code == 0, err
    assert "K=2:" in text and "K=4:" in text
    chosen = int(text.split("chose K = ")[1].split()[0])
    model = load_model(out)
    assert chosen in (2, 4) and model.num_states == chosen and not model.labelled


@pytest.mark.slow
def test_fit_by_sgd(stool, tmp_path):
    out = tmp_path / "sgd.npz"
    code, _, err = run("fit", "--task", stool / "stool.json", "--obs",
                       stool / "train" / "obs.npz", "--labels", stool / "train" / "labels.csv",
                       "-p", stool / "prefs.json", "--method", "sgd", "--states", 4,
                       "--iters", 5, "--out", out)
    assert code == 0, err
    model = load_model(out)
    assert model.settings["method"] == "sgd" and model.labelled
