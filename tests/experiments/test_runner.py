"""The experiments runner: every ``hrcjax reproduce`` option x experiment is
either applied (the resolved config carries the value) or refused before any work starts.

Each experiment's ``run_config`` (its work) is replaced: for an applied option it records the
config it is given, for a refused one it raises, so a refusal is proven to come first. The
expected mapping is written out here, independently of ``runner.EXPERIMENTS``.
"""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path

import pytest

from hrcjax import cli
from hrcjax.cli import common as cli_common
from hrcjax.experiments import runner

MODULES = {"appA": "hrcjax.experiments.appa", "ch3": "hrcjax.experiments.ch3",
           "ch4": "hrcjax.experiments.ch4", "ch5": "hrcjax.experiments.ch5"}
RUNS, SEEDS, SEED = 5, 6, 7  # none is any experiment's default


def _runs(name, cfg):
    if name == "appA":
        return cfg.num_runs
    if name == "ch4":
        (runs,) = {c.runs for c in cfg.figures().values()}
        return runs
    return cfg.runs


#: option -> experiments it applies to, and how to read the value back from the config.
APPLIES = {
    "runs": ({"appA", "ch4", "ch5"}, _runs),
    "seeds": ({"ch5"}, lambda name, cfg: cfg.num_seeds),
    "primitives": ({"ch3"}, lambda name, cfg: cfg.primitives),
    # ch3 and ch4 read one profile, ch5 a tuple of profiles to run: --profile runs that one only
    "profile": ({"ch3", "ch4", "ch5"},
                lambda name, cfg: "|".join(cfg.profiles) if name == "ch5" else cfg.profile),
}
ARGV = {"runs": ["--runs", str(RUNS)], "seeds": ["--seeds", str(SEEDS)],
        "primitives": ["--primitives", "bphmm"], "profile": ["--profile", "previous"]}
VALUE = {"runs": RUNS, "seeds": SEEDS, "primitives": "bphmm", "profile": "previous"}


class Worked(Exception):
    pass


@pytest.fixture
def calls(monkeypatch):
    """Replaces every experiment's work; returns the list of (name, cfg, out, seed) run."""
    done = []
    for name, module in MODULES.items():
        def fake(out_dir, cfg, seed=0, name=name):
            done.append((name, cfg, Path(out_dir), seed))
            return {}

        mod = importlib.import_module(module)
        monkeypatch.setattr(mod, "run_config", fake)
        if hasattr(mod, "warm_up"):  # no background compilation for work that never runs
            monkeypatch.setattr(mod, "warm_up", lambda cfg: None)
    monkeypatch.setattr(cli_common, "enable_compilation_cache", lambda: None)
    return done


@pytest.fixture
def no_work(monkeypatch):
    for module in MODULES.values():
        def fail(*_, **__):
            raise Worked("work started before the options were refused")

        monkeypatch.setattr(importlib.import_module(module), "run_config", fail)
    monkeypatch.setattr(cli_common, "enable_compilation_cache", lambda: None)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_generic_options_apply_to_every_experiment(name, calls, tmp_path):
    assert cli.main(["reproduce", name, "--quick", "--seed", str(SEED),
                     "--out", str(tmp_path)]) == 0
    ((got, cfg, out, seed),) = calls
    assert got == name and seed == SEED and out == tmp_path / name
    assert cfg.quick and cfg == importlib.import_module(MODULES[name]).default_config(True)
    assert cfg != importlib.import_module(MODULES[name]).default_config(False)


@pytest.mark.parametrize("option", sorted(APPLIES))
@pytest.mark.parametrize("name", sorted(MODULES))
def test_option_is_applied_or_refused_before_work(name, option, tmp_path, capsys, monkeypatch):
    where, read = APPLIES[option]
    argv = ["reproduce", name, *ARGV[option], "--out", str(tmp_path)]
    if name in where:
        done = []
        monkeypatch.setattr(importlib.import_module(MODULES[name]), "run_config",
                            lambda out, cfg, seed=0: done.append(cfg) or {})
        monkeypatch.setattr(cli_common, "enable_compilation_cache", lambda: None)
        assert cli.main(argv) == 0
        assert read(name, done[0]) == VALUE[option]
    else:
        def fail(*_, **__):
            raise Worked

        monkeypatch.setattr(importlib.import_module(MODULES[name]), "run_config", fail)
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert f"reproduce {name}: option --{option}: does not apply" in err


def test_all_applies_where_it_applies_and_notes_the_rest(calls, tmp_path, capsys):
    # --jobs 1: one process, in order (the monkeypatched run_config does not reach the
    # worker processes of the default; those are tested in tests/test_cli_parallel.py)
    argv = ["reproduce", "all", "--quick", "--runs", str(RUNS), "--seeds", str(SEEDS),
            "--primitives", "bphmm", "--jobs", "1", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert [c[0] for c in calls] == sorted(MODULES)
    for name, cfg, _, _ in calls:
        for option, (where, read) in APPLIES.items():
            if name in where and option in ("runs", "seeds", "primitives"):
                assert read(name, cfg) == VALUE[option], (name, option)
    notes = [line for line in out.splitlines() if line.startswith("== note")]
    assert len(notes) == 3
    assert f"--runs {RUNS} is ignored by ch3 " in notes[0]
    assert f"--seeds {SEEDS} is ignored by appA, ch3, ch4 " in notes[1]
    assert "--primitives bphmm is ignored by appA, ch4, ch5 " in notes[2]
    assert out.index("== note") < out.index("== reproduce appA")  # printed once, first
    assert calls[2][1].figures()["fig4_5"].runs == RUNS and calls[1][1].quick  # ch4, ch3


def test_all_validates_every_experiment_before_the_first_runs(no_work, capsys):
    # appA runs first; the impossible value must stop everything before it starts.
    assert cli.main(["reproduce", "all", "--quick", "--runs", "0"]) == 2
    assert "reproduce appA: option --runs (n_runs): must be >= 1" in capsys.readouterr().err
    # ch5 comes last: with --quick its thesis protocol reads the first --runs seeds.
    assert cli.main(["reproduce", "all", "--quick", "--runs", "9", "--seeds", "4"]) == 2
    assert "reproduce ch5: option --seeds (seeds): must be >= runs (9)" in (
        capsys.readouterr().err)


def test_ch5_quick_seeds_default_follows_runs():
    cfg = runner.resolve("ch5", True, cli={"runs": 10})
    assert cfg.num_seeds == 10 and runner.resolve("ch5", True).num_seeds == 8
    assert runner.resolve("ch5", False).num_seeds == 100


# ------------------------------------------------------------ Python API: one error format

BAD = [
    ("appA", {"seeds": 3}, "seeds", "unknown option"),
    ("appA", {"n_runs": "2"}, "n_runs", "expected an integer or null, got a string ('2')"),
    ("appA", {"noise_sd": -1.0}, "noise_sd", "standard deviations must be >= 0"),
    ("appA", {"traces": "/no/such.csv"}, "traces", "no such file"),
    ("ch3", {"runs": 2}, "runs", "unknown option"),
    ("ch3", {"em_iters": 2.5}, "em_iters", "expected an integer"),
    ("ch3", {"znorm": "trial"}, "znorm", "must be 'global' or 'window'"),
    ("ch4", {"em_iters": 3}, "em_iters", "unknown option"),
    ("ch4", {"runs": True}, "runs", "expected an integer or null"),
    ("ch4", {"runs": 0}, "runs", "must be >= 1"),
    ("ch5", {"table_budget": 50}, "table_budget", "unknown option"),
    ("ch5", {"budgets": (5, 1)}, "budgets", "strictly increasing"),
    ("ch5", {"algorithms": ("single", "dqn")}, "algorithms", "expected some of"),
    ("ch5", {"hp_alpha": 2.0}, "hp_alpha", "alpha must be in [0, 1]"),
    ("ch5", {"hp_nope": 1}, "hp_nope", "unknown hyperparameters ['nope']"),
]


@pytest.mark.parametrize(("name", "options", "option", "problem"), BAD)
def test_python_options_are_refused_before_work(name, options, option, problem, no_work,
                                                tmp_path):
    run = importlib.import_module(MODULES[name]).run
    with pytest.raises(runner.OptionError) as e:
        run(tmp_path, quick=True, **options)
    assert str(e.value).startswith(f"reproduce {name}: option {option}: ")
    assert problem in e.value.problem


def test_quick_is_not_an_option():
    with pytest.raises(runner.OptionError, match="reproduce ch3: option quick: is set by"):
        runner.resolve("ch3", True, {"quick": False})


def test_python_options_are_applied(calls, tmp_path):
    from hrcjax.experiments import appa, ch3, ch4, ch5

    appa.run(tmp_path, quick=True, n_runs=3, noise_sd=0.05, n_agents=4)
    ch3.run(tmp_path, em_iters=7, time_scale=1)
    ch4.run(tmp_path, quick=True, runs=2)
    ch5.run(tmp_path, budgets=[1, 3], hp_alpha=0.5, algorithms=["single"])
    a, c3, c4, c5 = (c[1] for c in calls)
    assert a.num_runs == 3 and a.sim.noise_sd == 0.05 and a.sim.n_agents == 4
    assert c3.em_iters == 7 and c3.time_scale == 1.0 and isinstance(c3.time_scale, float)
    assert not c3.quick and c3.num_participants == 28
    assert {c.runs for c in c4.figures().values()} == {2}
    assert c4.figures()["fig4_5"].num_train == 60  # quick sizes kept
    assert c5.budgets == (1, 3) and c5.hp == {"alpha": 0.5} and c5.algorithms == ("single",)


def test_registry_matches_the_configs():
    for name, exp in runner.EXPERIMENTS.items():
        module = importlib.import_module(MODULES[name])
        fields = {f.name for f in dataclasses.fields(getattr(module, exp.config))}
        assert {entry[0] for entry in exp.cli.values()} <= fields - set(exp.fixed)
        assert set(exp.cli) | set(exp.refuses) == set(runner.CLI_OPTIONS)
        assert not set(exp.cli) & set(exp.refuses)
