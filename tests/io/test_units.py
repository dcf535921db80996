"""Resumable sweep units: the cache, its refusals, stop requests and resuming.

The subprocess tests run a small sweep script (written to ``tmp_path``) and check its final
result file byte for byte against an uninterrupted run in another folder, after SIGKILL,
SIGTERM and SIGINT.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hrcjax.io.units import (
    FORMAT_VERSION,
    UNITS_DIR,
    Interrupted,
    StaleUnitsError,
    StopRequest,
    UnitStore,
    run_units,
)

ROOT = Path(__file__).resolve().parents[2]
DIGEST_A = "a1" * 32
DIGEST_B = "b2" * 32


def unit_files(out: Path) -> list[str]:
    """Names of the complete unit files in ``out``'s cache (not temporaries, not the manifest)."""
    root = out / UNITS_DIR
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if p.name.endswith(".npz")
                  and not p.name.startswith("."))


class Counting:
    """A compute function returning deterministic arrays and recording its calls."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def __call__(self, unit: str) -> dict:
        self.calls.append(unit)
        seed = sum(unit.encode())
        return {"x": np.arange(4, dtype=np.float32) * seed, "n": np.int32(seed)}


# --------------------------------------------------------------------------- the store


def test_round_trip_preserves_dtypes_and_values(tmp_path):
    store = UnitStore(tmp_path, DIGEST_A)
    arrays = {
        "f32": np.linspace(-1, 1, 6, dtype=np.float32).reshape(2, 3),
        "i32": np.array([-3, 0, 2**31 - 1], dtype=np.int32),
        "b": np.array([True, False, True]),
        "scalar": np.float64(0.1),
        "scalar_int": np.int64(-7),
        "u8": np.arange(5, dtype=np.uint8),
        "text": np.array(["K=2", "K=10"]),
        "empty": np.zeros((0, 3), dtype=np.float32),
        "nested/name": np.ones(2, dtype=np.int16),
    }
    store.save("u", arrays)
    got = UnitStore(tmp_path, DIGEST_A).load("u")
    assert list(got) == list(arrays)
    for key, want in arrays.items():
        want = np.asarray(want)
        assert got[key].dtype == want.dtype, key
        assert got[key].shape == want.shape, key
        np.testing.assert_array_equal(got[key], want)
    assert got["scalar"].shape == ()
    assert (tmp_path / UNITS_DIR / "manifest.json").is_file()
    manifest = json.loads((tmp_path / UNITS_DIR / "manifest.json").read_text())
    assert manifest == {"format": FORMAT_VERSION, "digest": DIGEST_A, "meta": None}


def test_awkward_ids_never_collide_or_escape(tmp_path):
    # "a/b", "a b", "a?b", "a_b" and "a\\b" all slug to "a_b"; ".." must not leave the folder
    ids = ["a/b", "a b", "a?b", "a_b", "a\\b", "../escape", ".", "x" * 600, "ünïcode ✓", "A/B"]
    store = UnitStore(tmp_path / "out", DIGEST_A)
    for i, unit in enumerate(ids):
        store.save(unit, {"i": np.int32(i)})
    root = tmp_path / "out" / UNITS_DIR
    names = unit_files(tmp_path / "out")
    assert len(names) == len(ids)
    assert all(len(n) < 200 for n in names)
    assert sorted(p.name for p in root.iterdir()) == sorted([*names, "manifest.json"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    reopened = UnitStore(tmp_path / "out", DIGEST_A)
    for i, unit in enumerate(ids):
        assert reopened.has(unit)
        assert int(reopened.load(unit)["i"]) == i
    assert reopened.finished() == set(ids)
    assert not reopened.has("a-b")
    with pytest.raises(KeyError, match="a-b"):
        reopened.load("a-b")


def test_bad_ids_and_arrays_are_refused(tmp_path):
    store = UnitStore(tmp_path, DIGEST_A)
    with pytest.raises(ValueError, match="non-empty"):
        store.save("", {"x": np.zeros(1)})
    with pytest.raises(TypeError):
        store.save(3, {"x": np.zeros(1)})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="reserved"):
        store.save("u", {"__unit__": np.zeros(1)})
    with pytest.raises(ValueError, match="dtype object"):
        store.save("u", {"x": np.array([{}, 1], dtype=object)})
    assert unit_files(tmp_path) == []
    with pytest.raises(ValueError, match="duplicate unit ids: \\['b'\\]"):
        run_units(["a", "b", "c", "b"], Counting(), store, quiet=True)


def test_second_run_computes_nothing_and_returns_equal_arrays(tmp_path):
    units = [f"K={k}/run {r}" for k in (2, 3) for r in range(3)]
    first = Counting()
    got1 = run_units(units, first, UnitStore(tmp_path, DIGEST_A), quiet=True)
    assert first.calls == units
    assert list(got1) == units
    second = Counting()
    got2 = run_units(units, second, UnitStore(tmp_path, DIGEST_A), quiet=True)
    assert second.calls == []
    assert list(got2) == units
    reference = Counting()
    for unit in units:
        want = reference(unit)
        for key in want:
            for got in (got1, got2):
                assert isinstance(got[unit][key], np.ndarray)
                assert got[unit][key].dtype == np.asarray(want[key]).dtype
                np.testing.assert_array_equal(got[unit][key], want[key])


def test_partial_cache_computes_only_the_missing_units_in_order(tmp_path):
    units = ["u0", "u1", "u2", "u3", "u4"]
    store = UnitStore(tmp_path, DIGEST_A)
    for unit in ("u1", "u3"):
        store.save(unit, Counting()(unit))
    seen = []
    compute = Counting()
    got = run_units(units, compute, store, quiet=True,
                    on_unit=lambda u, a: seen.append((u, sorted(a), store.has(u))))
    assert compute.calls == ["u0", "u2", "u4"]
    assert seen == [(u, ["n", "x"], True) for u in ("u0", "u2", "u4")]
    assert list(got) == units


def test_compute_results_become_numpy_with_their_dtype(tmp_path):
    got = run_units(["u"], lambda u: {"l": [1, 2], "f": 0.5, "b": True, "h": np.float16([1])},
                    UnitStore(tmp_path, DIGEST_A), quiet=True)["u"]
    assert {k: v.dtype for k, v in got.items()} == {
        "l": np.asarray([1, 2]).dtype, "f": np.float64, "b": np.bool_, "h": np.float16}
    assert all(type(v) is np.ndarray for v in got.values())
    assert UnitStore(tmp_path, DIGEST_A).load("u")["h"].dtype == np.float16


def test_other_digest_is_refused_unless_fresh(tmp_path):
    UnitStore(tmp_path, DIGEST_A).save("u0", {"x": np.zeros(2)})
    root = tmp_path / UNITS_DIR
    (root / "notes.txt").write_text("mine")
    (tmp_path / "result.json").write_text("{}")
    for writer in (True, False):
        with pytest.raises(StaleUnitsError) as err:
            UnitStore(tmp_path, DIGEST_B, writer=writer)
        msg = str(err.value)
        assert str(root) in msg
        assert "--fresh" in msg
        assert DIGEST_A[:12] in msg and DIGEST_B[:12] in msg
        assert "1 unit" in msg
        assert err.value.folder == root and err.value.count == 1
    assert unit_files(tmp_path) != []  # refusing deleted nothing

    store = UnitStore(tmp_path, DIGEST_B, fresh=True, meta={"K": [2, 3]})
    assert unit_files(tmp_path) == []
    assert (root / "notes.txt").read_text() == "mine"
    assert (tmp_path / "result.json").read_text() == "{}"
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest == {"format": FORMAT_VERSION, "digest": DIGEST_B, "meta": {"K": [2, 3]}}
    compute = Counting()
    run_units(["u0", "u1"], compute, store, quiet=True)
    assert compute.calls == ["u0", "u1"]
    with pytest.raises(StaleUnitsError):
        UnitStore(tmp_path, DIGEST_A)


def test_other_cache_format_is_refused(tmp_path):
    UnitStore(tmp_path, DIGEST_A)
    path = tmp_path / UNITS_DIR / "manifest.json"
    path.write_text(json.dumps({"format": FORMAT_VERSION + 1, "digest": DIGEST_A}))
    with pytest.raises(StaleUnitsError, match="cache format 2.*--fresh"):
        UnitStore(tmp_path, DIGEST_A)
    path.write_text("{not json")
    with pytest.raises(StaleUnitsError, match="unreadable"):
        UnitStore(tmp_path, DIGEST_A)
    UnitStore(tmp_path, DIGEST_A, fresh=True)
    assert json.loads(path.read_text())["format"] == FORMAT_VERSION


def test_fresh_with_the_same_digest_also_starts_over(tmp_path):
    run_units(["u0", "u1"], Counting(), UnitStore(tmp_path, DIGEST_A), quiet=True)
    compute = Counting()
    run_units(["u0", "u1"], compute, UnitStore(tmp_path, DIGEST_A, fresh=True), quiet=True)
    assert compute.calls == ["u0", "u1"]


def test_non_writer_writes_nothing(tmp_path):
    out = tmp_path / "out"
    compute = Counting()
    got = run_units(["u0", "u1"], compute, UnitStore(out, DIGEST_A, writer=False), quiet=True)
    assert compute.calls == ["u0", "u1"] and list(got) == ["u0", "u1"]
    assert not out.exists()

    run_units(["u0"], Counting(), UnitStore(out, DIGEST_A), quiet=True)
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (out / UNITS_DIR).iterdir()}
    compute = Counting()
    reader = UnitStore(out, DIGEST_A, writer=False)
    run_units(["u0", "u1", "u2"], compute, reader, quiet=True)
    assert compute.calls == ["u1", "u2"]  # it reads what the writer stored
    after = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (out / UNITS_DIR).iterdir()}
    assert after == before
    # a fresh non-writer ignores what was there (the writer is discarding it)
    fresh_reader = UnitStore(out, DIGEST_A, writer=False, fresh=True)
    assert not fresh_reader.has("u0") and fresh_reader.finished() == set()
    assert sorted(p.name for p in (out / UNITS_DIR).iterdir()) == sorted(before)


def test_corrupt_or_foreign_unit_files_are_recomputed(tmp_path):
    units = ["u0", "u1", "u2", "u3", "u4"]
    run_units(units, Counting(), UnitStore(tmp_path, DIGEST_A), quiet=True)
    store = UnitStore(tmp_path, DIGEST_A)
    paths = {u: store.path(u) for u in units}
    assert sorted(p.name for p in paths.values()) == unit_files(tmp_path)
    data = paths["u1"].read_bytes()
    paths["u1"].write_bytes(data[: len(data) // 2])            # truncated
    paths["u2"].write_bytes(b"PK\x03\x04 not really a zip")    # garbage
    np.save(paths["u3"].with_suffix(".tmp.npy"), np.zeros(3))  # a bare .npy under the name
    os.replace(paths["u3"].with_suffix(".tmp.npy"), paths["u3"])
    other = tmp_path / "other"
    UnitStore(other, DIGEST_B).save("u4", {"x": np.zeros(1)})  # right id, other digest
    os.replace(other / UNITS_DIR / paths["u4"].name, paths["u4"])

    store = UnitStore(tmp_path, DIGEST_A)
    assert [store.has(u) for u in units] == [True, False, False, False, False]
    assert store.finished() == {"u0"}
    compute = Counting()
    got = run_units(units, compute, store, quiet=True)
    assert compute.calls == ["u1", "u2", "u3", "u4"]
    np.testing.assert_array_equal(got["u4"]["x"], Counting()("u4")["x"])
    assert UnitStore(tmp_path, DIGEST_A).finished() == set(units)


def test_unit_files_are_deterministic(tmp_path, monkeypatch):
    UnitStore(tmp_path / "a", DIGEST_A).save("K=3/run 1", Counting()("K=3/run 1"))
    later = time.time() + 3 * 86400  # written days later: no time of writing in the file
    monkeypatch.setattr(time, "time", lambda: later)
    UnitStore(tmp_path / "b", DIGEST_A).save("K=3/run 1", Counting()("K=3/run 1"))
    (fa,), (fb,) = unit_files(tmp_path / "a"), unit_files(tmp_path / "b")
    assert fa == fb
    assert ((tmp_path / "a" / UNITS_DIR / fa).read_bytes()
            == (tmp_path / "b" / UNITS_DIR / fb).read_bytes())


# --------------------------------------------------------------------------- stopping


def test_agree_is_called_once_per_computed_unit(tmp_path):
    units = [f"u{i}" for i in range(6)]
    store = UnitStore(tmp_path, DIGEST_A)
    store.save("u0", Counting()("u0"))
    store.save("u3", Counting()("u3"))
    flags: list[bool] = []
    compute = Counting()
    run_units(units, compute, store, quiet=True,
              agree=lambda flag: flags.append(flag) or False)
    assert compute.calls == ["u1", "u2", "u4", "u5"]
    assert flags == [False] * 4


def test_agree_true_stops_without_a_signal(tmp_path):
    units = [f"u{i}" for i in range(6)]
    store = UnitStore(tmp_path, DIGEST_A)
    store.save("u1", Counting()("u1"))
    flags: list[bool] = []
    compute = Counting()
    with pytest.raises(Interrupted) as err:
        run_units(units, compute, store, quiet=True,
                  agree=lambda flag: flags.append(flag) or len(flags) == 2)
    assert compute.calls == ["u0", "u2"]
    assert flags == [False, False]
    e = err.value
    assert e.folder == tmp_path / UNITS_DIR
    assert e.kept == ["u0", "u1", "u2"]
    assert e.remaining == ["u3", "u4", "u5"]
    assert str(e) == (f"stopped after unit 'u2': 3 of 6 units kept in {tmp_path / UNITS_DIR}; "
                      f"rerun the same command to resume")
    assert UnitStore(tmp_path, DIGEST_A).finished() == {"u0", "u1", "u2"}


def test_stop_during_the_last_unit_returns_the_results(tmp_path):
    store = UnitStore(tmp_path, DIGEST_A)
    store.save("u0", Counting()("u0"))
    compute = Counting()
    got = run_units(["u0", "u1"], compute, store, quiet=True, agree=lambda flag: True)
    assert compute.calls == ["u1"]
    assert list(got) == ["u0", "u1"]


def test_signal_in_process_stops_after_the_current_unit(tmp_path, capsys):
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    compute = Counting()

    def sending(unit: str) -> dict:
        if unit == "u1":
            signal.raise_signal(signal.SIGTERM)
        return compute(unit)

    flags: list[bool] = []
    with pytest.raises(Interrupted, match="after unit 'u1': 2 of 4 units kept"):
        run_units(["u0", "u1", "u2", "u3"], sending, UnitStore(tmp_path, DIGEST_A),
                  quiet=True, agree=lambda flag: flags.append(flag) or flag)
    assert compute.calls == ["u0", "u1"]
    assert flags == [False, True]
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    assert capsys.readouterr().err.count("stopping after the current unit") == 1


def test_stop_requested_before_the_sweep_stops_before_the_first_unit(tmp_path):
    store = UnitStore(tmp_path, DIGEST_A)
    store.save("u1", Counting()("u1"))
    compute = Counting()
    with StopRequest() as outer:
        signal.raise_signal(signal.SIGINT)
        assert outer.requested
        with pytest.raises(Interrupted) as err:
            run_units(["u0", "u1", "u2"], compute, store, quiet=True)
    assert compute.calls == []
    assert str(err.value).startswith(f"stopped before the first unit: 1 of 3 units kept in "
                                     f"{store.root}")
    assert err.value.kept == ["u1"] and err.value.remaining == ["u0", "u2"]


def test_stop_during_a_nested_sweep_reaches_the_outer_request(tmp_path):
    with StopRequest() as outer:
        with pytest.raises(Interrupted):
            run_units(["u0", "u1"], lambda u: signal.raise_signal(signal.SIGINT) or {},
                      UnitStore(tmp_path, DIGEST_A), quiet=True)
        assert outer.requested


def test_stop_request_second_sigint_aborts_and_handlers_are_restored(capsys):
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    with pytest.raises(KeyboardInterrupt):
        with StopRequest() as stop:
            assert not stop.requested
            signal.raise_signal(signal.SIGTERM)
            assert stop.requested
            signal.raise_signal(signal.SIGTERM)  # a second SIGTERM changes nothing
            signal.raise_signal(signal.SIGINT)
            pytest.fail("the second signal should have raised KeyboardInterrupt")
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    err = capsys.readouterr().err
    assert err == "stopping after the current unit (Ctrl-C again to abort)\n"


def test_stop_request_outside_the_main_thread_installs_nothing():
    seen = []

    def body() -> None:
        before = signal.getsignal(signal.SIGINT)
        with StopRequest() as stop:
            seen.append((signal.getsignal(signal.SIGINT) is before, stop.requested))

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    assert seen == [(True, False)]


# --------------------------------------------------------------------------- progress


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("tty, quiet, shown", [(True, False, True), (True, True, False),
                                                (False, False, False)])
def test_progress_bar_only_on_a_tty_and_not_quiet(tmp_path, monkeypatch, tty, quiet, shown):
    store = UnitStore(tmp_path, DIGEST_A)
    store.save("u0", Counting()("u0"))
    stream = FakeTTY() if tty else io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    run_units(["u0", "u1", "u2"], Counting(), store, desc="K sweep", quiet=quiet)
    text = stream.getvalue()
    if shown:
        assert "K sweep" in text and "1/3" in text and "3/3" in text
    else:
        assert text == ""


# --------------------------------------------------------------------------- subprocesses

SCRIPT = r'''
import json, sys, time
from pathlib import Path
import numpy as np
from hrcjax.io.units import Interrupted, UnitStore, run_units
from hrcjax.io.atomic import atomic_write

out, log, release = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
hold, catch, delay = int(sys.argv[4]), sys.argv[5] == "1", float(sys.argv[6])
UNITS = [f"K={k}/run {r}" for k in (2, 3, 5, 8) for r in (0, 1)]


def compute(unit):
    i = UNITS.index(unit)
    with open(log, "a") as f:
        f.write(unit + "\n")
    if i == hold:
        while not release.exists():
            time.sleep(0.01)
    else:
        time.sleep(delay)
    return expected(i)


def expected(i):
    rng = np.random.default_rng(i)
    return {"curve": rng.standard_normal((3, 4)).astype(np.float32),
            "count": np.int32(7 * i), "even": np.array(i % 2 == 0), "mean": i / 3}


if __name__ == "__main__":
    store = UnitStore(out, "sweep-digest-1", meta={"units": len(UNITS)})
    try:
        results = run_units(UNITS, compute, store, desc="sweep")
    except Interrupted as e:
        if not catch:
            raise
        print(e, file=sys.stderr)
        sys.exit(130)
    final = {u: {k: [str(a.dtype), list(a.shape), a.tobytes().hex()] for k, a in r.items()}
             for u, r in results.items()}
    atomic_write(out / "final.json", json.dumps(final, indent=1, sort_keys=True) + "\n")
'''
UNITS = [f"K={k}/run {r}" for k in (2, 3, 5, 8) for r in (0, 1)]


def launch(script: Path, out: Path, log: Path, *, hold: int = -1, catch: bool = False,
           delay: float = 0.0) -> tuple[subprocess.Popen, Path]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH",
                                                                                   "")]))
    err = log.with_suffix(".err")
    release = log.with_suffix(".release")
    with open(err, "w") as stderr:
        proc = subprocess.Popen(
            [sys.executable, str(script), str(out), str(log), str(release), str(hold),
             "1" if catch else "0", str(delay)],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=stderr)
    return proc, err


def wait_for(predicate, what: str, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"the sweep exited ({proc.returncode}) before {what}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def logged(log: Path) -> list[str]:
    return log.read_text().splitlines() if log.exists() else []


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """The script, and the final file and cache of an uninterrupted run."""
    base = tmp_path_factory.mktemp("sweep")
    script = base / "sweep.py"
    script.write_text(SCRIPT)
    out = base / "reference"
    proc, err = launch(script, out, base / "reference.log")
    assert proc.wait(timeout=120) == 0, err.read_text()
    assert logged(base / "reference.log") == UNITS
    return script, out


def assert_same_as_reference(out: Path, reference: Path) -> None:
    assert (out / "final.json").read_bytes() == (reference / "final.json").read_bytes()
    assert unit_files(out) == unit_files(reference)
    for name in [*unit_files(out), "manifest.json"]:
        assert ((out / UNITS_DIR / name).read_bytes()
                == (reference / UNITS_DIR / name).read_bytes()), name


@pytest.mark.integration
def test_reference_run_holds_the_expected_values(sweep):
    _, reference = sweep
    final = json.loads((reference / "final.json").read_text())
    assert list(final) == sorted(UNITS)
    rng = np.random.default_rng(3)
    dtype, shape, data = final[UNITS[3]]["curve"]
    assert (dtype, shape) == ("float32", [3, 4])
    assert bytes.fromhex(data) == rng.standard_normal((3, 4)).astype(np.float32).tobytes()
    assert final[UNITS[3]]["count"][:2] == ["int32", []]
    assert final[UNITS[3]]["mean"] == ["float64", [], np.float64(1.0).tobytes().hex()]


@pytest.mark.integration
def test_sigkill_then_rerun_resumes_to_identical_results(sweep, tmp_path):
    script, reference = sweep
    out = tmp_path / "out"
    proc, err = launch(script, out, tmp_path / "killed.log", delay=0.3)
    wait_for(lambda: len(unit_files(out)) >= 3, "3 stored units", proc)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(timeout=30) == -signal.SIGKILL
    assert not (out / "final.json").exists()
    stored = len(unit_files(out))
    assert 3 <= stored < len(UNITS)

    proc, err = launch(script, out, tmp_path / "rerun.log")
    assert proc.wait(timeout=120) == 0, err.read_text()
    assert logged(tmp_path / "rerun.log") == UNITS[stored:]
    assert_same_as_reference(out, reference)


@pytest.mark.parametrize("sig, catch", [(signal.SIGTERM, False), (signal.SIGINT, True)],
                         ids=["SIGTERM-uncaught", "SIGINT-caught-exit-130"])
@pytest.mark.integration
def test_signal_stops_after_the_unit_in_progress(sweep, tmp_path, sig, catch):
    script, reference = sweep
    out = tmp_path / "out"
    log = tmp_path / "stopped.log"
    proc, err = launch(script, out, log, hold=2, catch=catch)
    wait_for(lambda: logged(log) == UNITS[:3], "the third unit to start", proc)
    assert len(unit_files(out)) == 2
    proc.send_signal(sig)
    wait_for(lambda: "stopping after the current unit" in err.read_text(), "the stop line", proc)
    log.with_suffix(".release").touch()  # let the unit in progress finish
    rc = proc.wait(timeout=60)
    text = err.read_text()
    folder = out / UNITS_DIR
    message = (f"stopped after unit {UNITS[2]!r}: 3 of 8 units kept in {folder}; "
               f"rerun the same command to resume")
    assert message in text
    if catch:
        assert rc == 130
    else:
        assert rc == 1 and "Interrupted" in text
    assert text.count("stopping after the current unit (Ctrl-C again to abort)") == 1
    assert logged(log) == UNITS[:3]
    assert not (out / "final.json").exists()
    # the unit in progress at the signal is stored, byte for byte as in the reference run
    assert UnitStore(out, "sweep-digest-1", writer=False).finished() == set(UNITS[:3])
    assert len(unit_files(out)) == 3 and set(unit_files(out)) < set(unit_files(reference))
    for name in unit_files(out):
        assert (folder / name).read_bytes() == (reference / UNITS_DIR / name).read_bytes()

    proc, err = launch(script, out, tmp_path / "rerun.log")
    assert proc.wait(timeout=120) == 0, err.read_text()
    assert logged(tmp_path / "rerun.log") == UNITS[3:]
    assert_same_as_reference(out, reference)

