"""One runner for the reproductions (``hrcjax reproduce``): options, validation, shared helpers.

Every reproduction (thesis Ch 3, Ch 4, Ch 5 and Appendix A) is described by an
:class:`Experiment` in :data:`EXPERIMENTS` and has, in its module,

- a frozen config dataclass (``Ch3Config``, ``Ch4RunConfig``, ``Ch5Config``, ``AppAConfig``):
  every option the reproduction takes is one of its fields, with a docstring, a type and a
  ``validate()`` method that refuses impossible values (through :func:`check`);
- ``default_config(quick: bool)``: the thesis-size or ``--quick`` configuration;
- ``run_config(out_dir, cfg, seed) -> dict``: the work itself (no option handling);
- ``run(out_dir, quick=False, seed=0, **options)``: :func:`run` for that experiment.

Options are checked against the config dataclass before any work: an unknown name, a value of
the wrong type or an impossible value raises :class:`OptionError`, whose message always reads
``reproduce <experiment>: option <option>: <problem>``. The command-line options ``--runs`` /
``--seeds`` (:data:`CLI_OPTIONS`) map, per experiment, to a documented config field
(:attr:`Experiment.cli`) or are stated not to apply (:attr:`Experiment.refuses`, shown by
``hrcjax reproduce --help``). :func:`plan` validates every experiment of a command
(``reproduce all`` included) before the first one runs; for ``all``, an option that does not
apply to some experiments is ignored there, with a note printed once at the start. ``--quick``,
``--seed`` and ``--out`` apply to every experiment (the config's ``quick`` field, the master
seed, the output folder).

This module imports only the standard library (and :mod:`hrcjax.io.lock` and
:mod:`hrcjax.io.limits`, themselves standard library only), so that ``hrcjax reproduce
--help`` and option errors cost no JAX import; experiment modules are imported when their
options are resolved.
"""

from __future__ import annotations

import dataclasses
import importlib
import types
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from hrcjax.experiments.configuration import (
    CoerceError,
    ConfigError,
    InvalidField,
    check,
    coerce,
)
from hrcjax.io.limits import MAX_SEED, check_seed
from hrcjax.io.lock import lock_folder

__all__ = ["CLI_CHOICES", "CLI_OPTIONS", "CLI_TYPES", "EXPERIMENTS", "MAX_SEED", "Experiment",
           "InvalidField", "OptionError", "Plan", "check", "check_seed", "describe_options",
           "names", "plan", "resolve", "run", "run_resolved"]

#: The per-experiment options of ``hrcjax reproduce`` (besides ``--quick``, ``--seed`` and
#: ``--out``, which apply to every experiment): option -> help text.
CLI_OPTIONS: dict[str, str] = {
    "runs": "independent runs per configuration",
    "seeds": "seeds of the checkpointed (one long run per seed) protocol",
    "primitives": "primitive learner: gaussian (finite Gaussian HMM) or bphmm (beta-process HMM)",
    "profile": "the readings of the thesis: thesis (argued from the text, default), data-start "
               "(ch4: hrcjax's own EM starts), truncated (ch3: the BP-HMM truncated) or "
               "previous (the earlier readings)",
    "fresh": "discard the unit cache (--out/.units) of a run with other options instead of "
             "refusing it",
}

#: The value type of each of :data:`CLI_OPTIONS` (and, for strings, the allowed values).
CLI_TYPES: dict[str, type] = {"runs": int, "seeds": int, "primitives": str, "profile": str,
                              "fresh": bool}
CLI_CHOICES: dict[str, tuple[str, ...]] = {"primitives": ("gaussian", "bphmm"),
                                           "profile": ("thesis", "data-start", "truncated",
                                                       "previous")}


class OptionError(ConfigError):
    """An option refused before any work starts.

    The message is always ``reproduce <experiment>: option <option>: <problem>``.
    """

    def __init__(self, experiment: str, option: str, problem: str) -> None:
        self.experiment, self.option = experiment, option
        super().__init__(f"reproduce {experiment}", f"option {option}", problem)


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One reproduction and how the command line's options map onto its config.

    Attributes:
        name: the name of ``hrcjax reproduce NAME``.
        title: what it reproduces (thesis section).
        module: the module holding ``default_config``, ``run_config``, ``run`` and the config.
        config: the name of the config dataclass in ``module``.
        cli: CLI option (a key of :data:`CLI_OPTIONS`) -> (config field, what it means here),
            optionally with a third element converting the option's value to the field's.
        refuses: CLI option -> why it does not apply to this experiment.
        sections: config fields holding a dataclass whose fields are also accepted as options
            (e.g. appA's ``sim``: ``noise_sd=0.05`` sets ``sim.noise_sd``).
        prefixes: option-name prefix -> dict field (ch5: ``hp_alpha=...`` -> ``hp["alpha"]``).
        fixed: config fields set by the runner's own arguments, not by options.
        weight: its share of a cold ``reproduce all --quick`` (measured wall seconds on 2
            cores, docs/benchmarks.md); ``all`` in parallel processes starts the
            heaviest first.
    """

    name: str
    title: str
    module: str
    config: str
    cli: Mapping[str, tuple[str, str] | tuple[str, str, Callable[[Any], Any]]]
    refuses: Mapping[str, str]
    sections: tuple[str, ...] = ()
    prefixes: Mapping[str, str] = dataclasses.field(default_factory=dict)
    fixed: tuple[str, ...] = ("quick",)
    weight: float = 1.0

    def load(self) -> types.ModuleType:
        """The experiment's module (imported on first use)."""
        return importlib.import_module(self.module)


EXPERIMENTS: dict[str, Experiment] = {
    "appA": Experiment(
        "appA", "Appendix A: skill-duration prediction (Fig A.3)", "hrcjax.experiments.appa",
        "AppAConfig",
        cli={"runs": ("n_runs", "independent simulated agent pools (10; quick 2)")},
        refuses={"seeds": "its independent simulated agent pools are --runs",
                 "primitives": "no motion primitives here (Ch 3 only)",
                 "profile": "Appendix A has no alternative readings profile",
                 "fresh": "it keeps no unit cache (resumable units: ch3 with bphmm, ch4)"},
        sections=("sim",), weight=10.0),
    "ch3": Experiment(
        "ch3", "Chapter 3: primitives, Table 3.2, granularity search, participants",
        "hrcjax.experiments.ch3", "Ch3Config",
        cli={"primitives": ("primitives", "gaussian: K-state Gaussian HMMs by EM (default); "
                                          "bphmm: the thesis's beta-process HMM (Sec 3.4.2)"),
             "profile": ("profile", "the BP-HMM as NPBayesHMM, the implementation the thesis "
                                    "used, runs it by default (thesis: its moves, full "
                                    "covariances, 50 sweeps), its prior on the truncated "
                                    "model (truncated), or the previous prior"),
             "fresh": ("fresh", "discard BP-HMM group fits cached by a run with other "
                                "options")},
        refuses={"runs": "one simulated data set and one evaluation, no repeated runs",
                 "seeds": "one simulated data set and one evaluation, no repeated runs"},
        weight=13.0),
    "ch4": Experiment(
        "ch4", "Chapter 4: error vs hidden states, transfer, random baseline (Figs 4.5-4.13)",
        "hrcjax.experiments.ch4", "Ch4RunConfig",
        cli={"runs": ("runs", "runs per (K, label count) of every figure (10; quick 3)"),
             "profile": ("profile", "hmmlearn's EM at its defaults, scored from leaf 2, Sec 4.2 "
                                    "covering labelled set (thesis, default), the same with 50 "
                                    "EM updates from hrcjax's starts (data-start) or the "
                                    "previous readings"),
             "fresh": ("fresh", "discard units cached by a run with other options")},
        refuses={"seeds": "every run has its own seed; the number of runs is --runs",
                 "primitives": "no motion primitives here (Ch 3 only)"},
        weight=32.0),
    "ch5": Experiment(
        "ch5", "Chapter 5: model-free learning (Figs 5.1-5.4, Table 5.3)",
        "hrcjax.experiments.ch5", "Ch5Config",
        cli={"runs": ("runs", "independent runs per budget of the thesis protocol (3)"),
             "seeds": ("seeds", "seeds of the checkpointed protocol (100; quick 8, "
                                "at least --runs)"),
             "profile": ("profiles", "run only this learner profile (default: both, thesis "
                                     "first; quick: thesis)", lambda v: (v,))},
        refuses={"primitives": "no motion primitives here (Ch 3 only)",
                 "fresh": "it keeps no unit cache (resumable units: ch3 with bphmm, ch4)"},
        prefixes={"hp_": "hp"}, weight=27.0),
}
"""The reproductions, by name."""


def names(name: str) -> list[str]:
    """The experiments of ``hrcjax reproduce name`` (``"all"``: every one, sorted)."""
    if name == "all":
        return sorted(EXPERIMENTS)
    if name not in EXPERIMENTS:
        raise KeyError(f"unknown reproduction {name!r}; known: {', '.join(sorted(EXPERIMENTS))}"
                       " or all")
    return [name]


def describe_options() -> str:
    """Per experiment, which of :data:`CLI_OPTIONS` apply and what they set (for ``--help``)."""
    lines = ["options per experiment (--quick, --seed and --out apply to all):"]
    for exp in EXPERIMENTS.values():
        lines.append(f"  {exp.name}: {exp.title}")
        for opt in CLI_OPTIONS:
            if opt in exp.cli:
                field, what = exp.cli[opt][:2]
                lines.append(f"    --{opt}: {what} [{exp.config}.{field}]")
            else:
                lines.append(f"    --{opt}: does not apply ({exp.refuses[opt]})")
    lines.append("  all: an option is applied where it applies and ignored (with a note)")
    lines.append("    elsewhere; every experiment's options are checked before the first runs.")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Resolution


def _set(exp: Experiment, cfg: Any, key: str, value: Any, shown: str) -> Any:
    """``cfg`` with option ``key`` set to ``value`` (type-checked), or OptionError."""
    fields = {f.name for f in dataclasses.fields(cfg)}
    hints = typing.get_type_hints(type(cfg))
    if key in fields and key not in exp.fixed:
        try:
            value = coerce(value, hints[key])
        except CoerceError as e:
            raise OptionError(exp.name, shown, e.problem(value)) from None
        return dataclasses.replace(cfg, **{key: value})
    if key in exp.fixed:
        raise OptionError(exp.name, shown, "is set by the runner's own argument (--quick), "
                          "not an option")
    for section in exp.sections:
        sub = getattr(cfg, section)
        if key in {f.name for f in dataclasses.fields(sub)}:
            sub_hint = typing.get_type_hints(type(sub))[key]
            try:
                value = coerce(value, sub_hint)
            except CoerceError as e:
                raise OptionError(exp.name, shown, e.problem(value)) from None
            try:
                sub = dataclasses.replace(sub, **{key: value})
            except ValueError as e:  # the section's own __post_init__ checks
                raise OptionError(exp.name, shown, str(e)) from None
            return dataclasses.replace(cfg, **{section: sub})
    for prefix, field in exp.prefixes.items():
        if key.startswith(prefix) and len(key) > len(prefix):
            return dataclasses.replace(cfg, **{field: {**getattr(cfg, field),
                                                        key[len(prefix):]: value}})
    known = sorted(fields - set(exp.fixed))
    for section in exp.sections:
        known.append(f"<{section} field>")
    known += [f"{p}<name>" for p in exp.prefixes]
    raise OptionError(exp.name, shown, f"unknown option; known: {', '.join(known)}")


def resolve(name: str, quick: bool = False, options: Mapping[str, Any] | None = None, *,
            cli: Mapping[str, Any] | None = None) -> Any:
    """The validated config of experiment ``name``: its ``default_config(quick)`` with
    ``options`` (config-field names) and ``cli`` (:data:`CLI_OPTIONS` names, mapped through
    :attr:`Experiment.cli`) applied. Does no work beyond importing the experiment's module.

    Raises:
        KeyError: unknown experiment.
        OptionError: an unknown, mistyped, non-applying or impossible option.
    """
    exp = EXPERIMENTS[names(name)[0]]
    module = exp.load()
    cfg = module.default_config(bool(quick))
    origin: dict[str, str] = {}  # config field -> option as the user gave it
    for opt, value in (cli or {}).items():
        if opt not in CLI_OPTIONS:
            raise OptionError(exp.name, f"--{opt}", f"unknown; known: "
                              f"{', '.join('--' + o for o in CLI_OPTIONS)}")
        if opt not in exp.cli:
            raise OptionError(exp.name, f"--{opt}", f"does not apply ({exp.refuses[opt]})")
        field = exp.cli[opt][0]
        if len(exp.cli[opt]) > 2:
            value = exp.cli[opt][2](value)
        origin[field] = f"--{opt} ({field})"
        cfg = _set(exp, cfg, field, value, origin[field])
    for key, value in (options or {}).items():
        if key in origin:
            raise OptionError(exp.name, key, f"given twice (also as {origin[key]})")
        origin[key] = key
        cfg = _set(exp, cfg, key, value, key)
    for prefix, field in exp.prefixes.items():  # e.g. an impossible hp_alpha names hp_alpha
        given = [k for k in (options or {}) if k.startswith(prefix)]
        if given and field not in (options or {}):
            origin[field] = ", ".join(given)
    try:
        cfg.validate()
    except InvalidField as e:
        raise OptionError(exp.name, origin.get(e.field, e.field), e.problem) from None
    return cfg


@dataclasses.dataclass(frozen=True)
class Plan:
    """The validated configs of one ``hrcjax reproduce`` command, in run order, and the notes
    on options ignored by some experiments of ``all``."""

    configs: dict[str, Any]
    notes: tuple[str, ...]


def plan(name: str, quick: bool = False, cli: Mapping[str, Any] | None = None) -> Plan:
    """Validates every experiment of ``hrcjax reproduce name`` before any runs.

    For a single experiment an option that does not apply is refused (:class:`OptionError`);
    for ``all`` it is applied where it applies and ignored elsewhere, with a note.
    """
    todo = names(name)
    cli = {k: v for k, v in (cli or {}).items() if v is not None}
    notes = []
    if name == "all":
        for opt, value in cli.items():
            skip = [n for n in todo if opt in EXPERIMENTS[n].refuses]
            if skip:
                why = "; ".join(f"{n}: {EXPERIMENTS[n].refuses[opt]}" for n in skip)
                notes.append(f"--{opt} {value} is ignored by {', '.join(skip)} ({why})")
    configs = {}
    for n in todo:
        mine = {k: v for k, v in cli.items() if name != "all" or k not in EXPERIMENTS[n].refuses}
        configs[n] = resolve(n, quick, cli=mine)
    return Plan(configs, tuple(notes))


def run_resolved(name: str, cfg: Any, out_dir: str | Path, seed: int = 0,
                 wait: bool = False) -> dict:
    """Runs experiment ``name`` with an already resolved config (:func:`resolve`), holding
    the lock of ``out_dir`` (:func:`hrcjax.io.lock.lock_folder`: a second writer on the same
    folder is refused, naming the process that holds it).

    Raises:
        ValueError: a seed outside ``0 .. MAX_SEED`` (:func:`check_seed`).
        FolderLockedError: another process writes into ``out_dir`` (``wait``: wait for it
            instead).
    """
    seed = check_seed(seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with lock_folder(out, f"hrcjax reproduce {name}", wait=wait):
        return EXPERIMENTS[name].load().run_config(out, cfg, seed)


def run(name: str, out_dir: str | Path, quick: bool = False, seed: int = 0,
        **options: Any) -> dict:
    """Resolves ``options`` (config-field names) for experiment ``name``, then runs it (the
    seed is checked first, :func:`check_seed`)."""
    seed = check_seed(seed)
    return run_resolved(name, resolve(name, quick, options), out_dir, seed)
