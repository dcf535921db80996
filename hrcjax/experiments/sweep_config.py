"""Sweep configuration files for ``hrcjax sweep CONFIG`` (issue 15): the thesis's Chapter 4 and
Chapter 5 experiments, and variations of them, as YAML or JSON files.

This module is the config layer only: it reads a config file, checks every key, type, file and
value before any JAX work, and returns a frozen, resolved description of the sweep
(:class:`SupportiveSweep` or :class:`LearningSweep`). The runner, the command line, the unit
cache and the distributed execution build on it. Every problem raises
:class:`SweepConfigError`, whose message reads ``<file>: <key>: <problem>`` with the key as a
dotted path (``evaluations[1].label_counts``, ``algorithms[0].alpha``, ``em.iters``).

Two kinds of sweep (top-level ``kind``, required), both with ``name`` (default: the file's
stem; a file-safe name, ``[A-Za-z0-9_.'-]+``) and ``seed`` (master seed, default 0):

**supportive** (Chapter 4: learning supportive behaviours from a task HMM). One task model is
trained per number of hidden states ``K`` and run; every *evaluation* (a preference set and a
test task) is scored on it::

    kind: supportive
    task: chair_simple          # training task: a built-in name or a task file (.json/.yaml)
    observation: signature      # signature | objects (objects: every task needs an object model)
    objects: cumulative         # object-presence reading: cumulative | block
    num_features: 5             # signature features
    num_train: 500              # unlabelled training trajectories
    states: [2, 4, 8, 16]       # the K grid
    runs: 10                    # runs per K
    runs_per_unit: null         # runs of one K per work unit (null: all)
    em: {iters: 50, tol: null, restarts: 1, init: random,   # init: random | data
         pseudocounts: {initial: 0, transition: 0, emission: 0}}
    label_counts: [3, 5, 10]    # default of every evaluation (below), like the keys after it
    rule: single                # single | threshold
    mode: strict                # strict | tolerant
    evaluations:
      - {name: fig_a, preferences: user1, title: "..."}
      - {name: fig_b, preferences: prefs/me.yaml, test_task: chair_simple_reversed,
         label_counts: [5], states: [16]}

The per-evaluation keys are ``name``, ``title``, ``preferences`` (required), ``test_task``
(default: the training task), ``states`` (a subset of the grid; default all), and the keys
``label_counts`` (required, here or at top level), ``rule``, ``mode``, ``baseline`` (false),
``dt`` (1), ``first_row`` (1: scored from leaf 2), ``pseudocount`` (0), ``labelled``
(random | cover), ``cover_upto`` (5), ``cover_history`` (1) and ``num_test`` (1), each of which
may also be given at top level as the default of every evaluation. Instead of ``evaluations``
the shorthand ``preferences: NAME | [NAMES]`` and ``test_task: NAME | [NAMES]`` gives one
evaluation per (preference set, test task) pair, named ``<name>`` for a single pair and
``<name>_<preferences>_<test task>`` otherwise (file stems for files). The fields map one to
one onto :class:`hrcjax.experiments.ch4.Ch4Config` (:meth:`SupportiveSweep.ch4_configs`).

**learning** (Chapter 5: model-free learners)::

    kind: learning
    task: chair                 # a built-in name or a task file
    preferences: null           # null: each algorithm's own (joint, or SB for the single agent)
    observation: null           # null: the task's default; else objects+last | objects | state
    profile: thesis             # default readings profile of every algorithm (thesis | previous)
    algorithms:                 # names of hrcjax.rl.ALGORITHMS, or mappings with overrides
      - human_watch
      - {name: hmab, label: hmab_fast, profile: previous, alpha: 0.5}
    budgets: [1, 10, 100]       # training episodes, strictly increasing
    seeds: 100
    n_test: 5                   # test trajectories per seed
    protocol: checkpoint        # checkpoint (one run per seed) | independent (one per budget)
    seeds_per_unit: null        # seeds of one (algorithm, protocol) per work unit (null: all)

In a mapping, every key besides ``name``, ``label`` and ``profile`` is a field of
:class:`hrcjax.rl.AlgoConfig` with a value of that field's type.

Task and preference files are given by path, relative to the config file's folder; they are
resolved to absolute paths and loaded (and checked against each other) while validating.
:func:`sweep_digest` identifies a sweep by its resolved values and the bytes of the files it
reads, not by where the config file lies. :data:`SHIPPED` are the thesis reproductions as
config files (:data:`CH4_CONFIGS` reproduce :data:`hrcjax.experiments.ch4.EXPERIMENTS` under
the ``"thesis"`` profile, ``ch5_learning`` the Chapter 5 learners); :func:`example` prints a
commented starting config (``hrcjax sweep --example supportive|learning``).

This module imports only the standard library and PyYAML; the task, Chapter 4 and learner
modules (and so JAX) are imported when a config is validated.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import os
import re
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import yaml

if TYPE_CHECKING:
    from hrcjax.experiments.ch4 import Ch4Config
    from hrcjax.rl.configs import AlgoConfig

__all__ = ["CH4_CONFIGS", "SHIPPED", "Algorithm", "Evaluation", "LearningSweep",
           "SupportiveSweep", "SweepConfigError", "example", "load_sweep", "parse_sweep",
           "shipped", "sweep_digest", "to_document"]

KINDS = ("supportive", "learning")
PROTOCOLS = ("checkpoint", "independent")
_SUFFIXES = (".json", ".yaml", ".yml")
_NAME_RE = re.compile(r"[A-Za-z0-9_.'-]+")
_DIGEST_FORMAT = "hrcjax-sweep/1"
_MAX_SEED = 2**32 - 1  # jax.random.key wraps larger seeds around

_CONFIG_DIR = Path(__file__).resolve().parent / "configs"

CH4_CONFIGS: tuple[str, ...] = ("ch4_sec41", "ch4_fig4_8_self", "ch4_fig4_9_self", "ch4_sec42")
"""The shipped configs that together reproduce every entry of
:data:`hrcjax.experiments.ch4.EXPERIMENTS` (thesis profile)."""

SHIPPED: dict[str, Path] = {p.stem: p for p in sorted(_CONFIG_DIR.glob("*.yaml"))}
"""Name -> path of every shipped config in ``hrcjax/experiments/configs/``."""


class SweepConfigError(ValueError):
    """A sweep config refused before any work: ``f"{file}: {key}: {problem}"``.

    Attributes:
        file: the config file as given (``"<example>"`` for :func:`example`'s configs).
        key: the offending key as a dotted path (``evaluations[1].label_counts``); ``line N``
            for text that does not parse, ``<document>`` for the file as a whole.
        problem: what is wrong, and what is allowed.
    """

    def __init__(self, file: str, key: str, problem: str) -> None:
        self.file, self.key, self.problem = file, key, problem
        super().__init__(f"{file}: {key}: {problem}")


# --------------------------------------------------------------------------------------------
# The resolved sweeps


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """One preference set and test task scored on the sweep's shared task model.

    Attributes:
        name: result-file name, unique within the sweep (``[A-Za-z0-9_.'-]+``).
        preferences: a built-in preference set's name, or the absolute path of a preference file.
        test_task: a built-in task's name, or the absolute path of a task file.
        label_counts: numbers of labelled trajectories (each in ``1..num_train``).
        states: the subset of the sweep's K grid it is scored at (None: all).
        rule, mode: decision rule (``single`` / ``threshold``) and error mode (``strict`` /
            ``tolerant``), :mod:`hrcjax.support.decisions`.
        baseline: also score the random baseline (Sec 4.2).
        dt: anticipation (Eqs 4.2-4.4).
        first_row: earliest observation row predicted from (1: from leaf 2, the thesis reading).
        pseudocount: preference-model pseudo-count.
        labelled, cover_upto, cover_history: how the labelled trajectories are chosen
            (:class:`hrcjax.experiments.ch4.Ch4Config`).
        num_test: test trajectories per run.
        title: plot title ("": a default from the other fields).
    """

    name: str
    preferences: str
    test_task: str
    label_counts: tuple[int, ...]
    states: tuple[int, ...] | None = None
    rule: str = "single"
    mode: str = "strict"
    baseline: bool = False
    dt: int = 1
    first_row: int = 1
    pseudocount: float = 0.0
    labelled: str = "random"
    cover_upto: int = 5
    cover_history: int = 1
    num_test: int = 1
    title: str = ""


@dataclasses.dataclass(frozen=True)
class SupportiveSweep:
    """A Chapter 4 sweep: one task model per (K, run), scored by every evaluation.

    Attributes:
        source: the config file's path as given (``"<example>"`` for the built-in examples).
        name: the sweep's name. seed: master seed.
        task: training task (built-in name or absolute path).
        observation: ``"signature"`` or ``"objects"``. objects: ``"cumulative"`` or ``"block"``.
        num_features: signature features. num_train: unlabelled training trajectories.
        states: the K grid. runs: runs per K.
        runs_per_unit: runs of one K per work unit (None: all runs of one K form one unit).
        em_iters, em_tol, em_restarts, em_init, em_pseudocounts: EM's budget, early-stop
            tolerance (None: none), restarts, start (``"random"`` / ``"data"``) and
            pseudo-counts ``(initial, transition, emission)``.
        evaluations: the preference sets / test tasks scored.
        kind: ``"supportive"``.
    """

    source: str
    name: str
    seed: int
    task: str
    observation: str
    objects: str
    num_features: int
    num_train: int
    states: tuple[int, ...]
    runs: int
    runs_per_unit: int | None
    em_iters: int
    em_tol: float | None
    em_restarts: int
    em_init: str
    em_pseudocounts: tuple[float, float, float]
    evaluations: tuple[Evaluation, ...]
    kind: str = "supportive"

    def ch4_configs(self) -> tuple[Ch4Config, ...]:
        """One :class:`hrcjax.experiments.ch4.Ch4Config` per evaluation, in order."""
        from hrcjax.experiments.ch4 import Ch4Config

        return tuple(
            Ch4Config(
                name=e.name, title=e.title or _default_title(self, e), train_task=self.task,
                test_task=e.test_task, observation=self.observation, preferences=e.preferences,
                num_train=self.num_train, label_counts=e.label_counts,
                states=e.states or self.states, runs=self.runs, num_test=e.num_test,
                rule=e.rule, mode=e.mode, em_iters=self.em_iters, restarts=self.em_restarts,
                dt=e.dt, num_features=self.num_features, pseudocount=e.pseudocount,
                baseline=e.baseline, init=self.em_init, labelled=e.labelled,
                cover_upto=e.cover_upto, cover_history=e.cover_history, first_row=e.first_row,
                objects=self.objects, em_tol=self.em_tol, em_pseudocounts=self.em_pseudocounts,
            )
            for e in self.evaluations
        )


def _label_of(ref: str) -> str:
    """A reference's short name: a built-in name, or a file's stem."""
    return Path(ref).stem if os.path.isabs(ref) else ref


def _default_title(sweep: SupportiveSweep, e: Evaluation) -> str:
    features = "noisy signatures" if sweep.observation == "signature" else "object features"
    title = f"{e.name}: {_label_of(e.preferences)}, {features}"
    if e.test_task != sweep.task:
        title += f", trained on {_label_of(sweep.task)}, tested on {_label_of(e.test_task)}"
    return title


@dataclasses.dataclass(frozen=True)
class Algorithm:
    """One learner of a learning sweep.

    Attributes:
        label: its name in the results, unique within the sweep (default: the algorithm name).
        name: a key of :data:`hrcjax.rl.configs.ALGORITHMS`.
        profile: a key of :data:`hrcjax.rl.configs.PROFILES`.
        overrides: sorted ``(AlgoConfig field, value)`` pairs applied last (a ``preferences``
            file is an absolute path).
    """

    label: str
    name: str
    profile: str
    overrides: tuple[tuple[str, Any], ...]

    def algo_config(self) -> AlgoConfig:
        """``hrcjax.rl.algorithm_config(name, profile=profile, **overrides)``."""
        from hrcjax.rl.configs import algorithm_config

        return algorithm_config(self.name, profile=self.profile, **dict(self.overrides))


@dataclasses.dataclass(frozen=True)
class LearningSweep:
    """A Chapter 5 sweep: every algorithm trained for every seed and evaluated at every budget.

    Attributes:
        source: the config file's path as given. name: the sweep's name. seed: master seed.
        task: built-in task name or absolute path of a task file.
        preferences: None (each algorithm's own ``AlgoConfig.preferences``), or a built-in
            name or absolute path used by every algorithm.
        observation: None (:func:`hrcjax.rl.make_env`'s default for the task) or one of
            :data:`hrcjax.rl.env.OBSERVATIONS`.
        algorithms: the learners. budgets: training episodes, strictly increasing, >= 1.
        seeds: seeds per algorithm. n_test: test trajectories per seed (and budget).
        protocol: ``"checkpoint"`` (one long run per seed, evaluated at every budget) or
            ``"independent"`` (one run per seed and budget).
        seeds_per_unit: seeds per work unit (None: all seeds of one (algorithm, protocol)).
        kind: ``"learning"``.
    """

    source: str
    name: str
    seed: int
    task: str
    preferences: str | None
    observation: str | None
    algorithms: tuple[Algorithm, ...]
    budgets: tuple[int, ...]
    seeds: int
    n_test: int
    protocol: str
    seeds_per_unit: int | None
    kind: str = "learning"


Sweep = SupportiveSweep | LearningSweep


# --------------------------------------------------------------------------------------------
# Reading files


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing duplicate keys and reading ``1e-3`` as a number (YAML 1.2;
    YAML 1.1 reads an exponent without a dot as a string)."""

    def construct_mapping(self, node: yaml.Node, deep: bool = False) -> dict:
        if isinstance(node, yaml.MappingNode):
            seen: set[Any] = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    dup = key in seen
                except TypeError:  # unhashable: the base class reports it
                    continue
                if dup:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark,
                        f"found duplicate key {key!r}", key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


class _DuplicateKey(ValueError):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _json_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def _read_document(path: Path, source: str) -> Any:
    """The parsed document of a .json/.yaml/.yml config file, or SweepConfigError."""
    suffix = path.suffix.lower()
    if suffix not in _SUFFIXES:
        raise SweepConfigError(source, "<document>", f"a sweep config must be a .json, .yaml or "
                               f".yml file, got suffix {path.suffix!r}")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SweepConfigError(source, "<document>", "no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SweepConfigError(source, "<document>", f"cannot be read ({e})") from None
    if suffix == ".json":
        try:
            return json.loads(text, object_pairs_hook=_json_pairs)
        except json.JSONDecodeError as e:
            raise SweepConfigError(source, f"line {e.lineno}",
                                   f"not valid JSON: {e.msg} (column {e.colno})") from None
        except _DuplicateKey as e:
            raise SweepConfigError(source, e.key, "given twice") from None
        except RecursionError:
            raise SweepConfigError(source, "<document>", "nested too deeply to parse") from None
    try:
        return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass: no arbitrary objects
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        problem = e.problem or e.context or str(e)
        if mark is None:
            raise SweepConfigError(source, "<document>", f"not valid YAML: {problem}") from None
        raise SweepConfigError(source, f"line {mark.line + 1}",
                               f"not valid YAML: {problem} (column {mark.column + 1})") from None
    except yaml.YAMLError as e:
        raise SweepConfigError(source, "<document>", f"not valid YAML: {e}") from None
    except RecursionError:
        raise SweepConfigError(source, "<document>", "nested too deeply to parse") from None


def load_sweep(path: str | os.PathLike[str]) -> Sweep:
    """Reads and validates the sweep config at ``path`` (``.json``, ``.yaml`` or ``.yml``).

    Files it names resolve against the config's folder. Raises :class:`SweepConfigError`
    (naming the file as given, and the line of a YAML / JSON syntax error) for any problem.
    """
    source = os.fspath(path)
    p = Path(source)
    doc = _read_document(p, source)
    return parse_sweep(doc, source, Path(os.path.abspath(p)).parent)


# --------------------------------------------------------------------------------------------
# Checking values


class _Reader:
    """Type and value checks that raise :class:`SweepConfigError` for one config."""

    def __init__(self, source: str, base_dir: Path) -> None:
        self.source = source
        self.base_dir = base_dir
        self._tasks: dict[str, Any] = {}
        self._prefs: dict[str, Any] = {}

    def fail(self, key: str, problem: str) -> NoReturn:
        raise SweepConfigError(self.source, key, problem)

    # ---- structure

    def mapping(self, value: Any, key: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            self.fail(key, f"expected a mapping, got {_show(value)}")
        return value

    def keys(self, m: Mapping[Any, Any], allowed: Sequence[str], where: str) -> None:
        for k in m:
            if not isinstance(k, str) or k not in allowed:
                hint = difflib.get_close_matches(str(k), allowed, n=1)
                near = f" (did you mean {hint[0]!r}?)" if hint else ""
                self.fail(_join(where, str(k)),
                          f"unknown key{near}; allowed keys: {', '.join(sorted(allowed))}")

    def require(self, m: Mapping[str, Any], k: str, where: str, what: str = "") -> Any:
        if k not in m:
            self.fail(_join(where, k), f"missing required key{what}")
        return m[k]

    # ---- scalars

    def integer(self, value: Any, key: str, lo: int | None = None,
                hi: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"expected an integer, got {_show(value)}")
        if lo is not None and value < lo:
            self.fail(key, f"must be >= {lo}" + (f" and <= {hi}" if hi is not None else "")
                      + f", got {value}")
        if hi is not None and value > hi:
            self.fail(key, f"must be <= {hi}, got {value}")
        return int(value)

    def optional_integer(self, value: Any, key: str, lo: int, hi: int | None = None
                         ) -> int | None:
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"expected an integer or null, got {_show(value)}")
        return self.integer(value, key, lo, hi)

    def number(self, value: Any, key: str, lo: float | None = None,
               positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, f"expected a number, got {_show(value)}")
        x = float(value)
        if not math.isfinite(x):
            self.fail(key, f"must be finite, got {value!r}")
        if positive and not x > 0:
            self.fail(key, f"must be > 0, got {value!r}")
        if lo is not None and x < lo:
            self.fail(key, f"must be >= {lo:g}, got {value!r}")
        return x

    def boolean(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            self.fail(key, f"expected true or false, got {_show(value)}")
        return value

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            self.fail(key, f"expected a string, got {_show(value)}")
        return value

    def choice(self, value: Any, key: str, allowed: Sequence[Any]) -> Any:
        if value not in allowed or isinstance(value, bool) != isinstance(allowed[0], bool):
            self.fail(key, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")
        return value

    def name(self, value: Any, key: str) -> str:
        s = self.string(value, key)
        if not _NAME_RE.fullmatch(s) or set(s) == {"."}:
            self.fail(key, f"must be a file-safe name of letters, digits and _ . ' - "
                      f"(not only dots), got {s!r}")
        return s

    def int_list(self, value: Any, key: str, lo: int = 1, unique: bool = True
                 ) -> tuple[int, ...]:
        """A non-empty list of integers >= lo, distinct if ``unique`` (an integer: one item)."""
        if isinstance(value, int) and not isinstance(value, bool):
            value = [value]
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            self.fail(key, f"expected a list of integers, got {_show(value)}")
        if not value:
            self.fail(key, "must not be empty")
        out = tuple(self.integer(v, f"{key}[{i}]", lo) for i, v in enumerate(value))
        dups = sorted({v for v in out if out.count(v) > 1})
        if unique and dups:
            self.fail(key, f"must not repeat values, got {dups} more than once")
        return out

    def str_list(self, value: Any, key: str) -> list[tuple[str, str]]:
        """``(value, key)`` of a string or of each string in a non-empty list."""
        if isinstance(value, str):
            return [(value, key)]
        if not isinstance(value, Sequence) or not value:
            self.fail(key, f"expected a name or a non-empty list of names, got {_show(value)}")
        return [(self.string(v, f"{key}[{i}]"), f"{key}[{i}]") for i, v in enumerate(value)]

    # ---- tasks and preference sets

    def _reference(self, value: Any, key: str, what: str) -> str | None:
        """An absolute path if ``value`` names a file (None: a built-in name)."""
        s = self.string(value, key)
        if Path(s).suffix.lower() not in _SUFFIXES:
            return None
        p = Path(os.path.expanduser(s))
        full = os.path.abspath(p if p.is_absolute() else self.base_dir / p)
        if not os.path.exists(full):
            self.fail(key, f"no such {what} file: {full}")
        if not os.path.isfile(full):
            self.fail(key, f"not a file: {full}")
        return full

    def _load(self, value: Any, key: str, what: str, kind: str, names: Sequence[str],
              get: Callable[[str], Any], cache: dict[str, Any]) -> tuple[str, Any]:
        """(built-in name or absolute path, the loaded object) of a task / preference set."""
        full = self._reference(value, key, what)
        if full is None:
            try:
                obj = get(value)
            except KeyError:
                self.fail(key, f"unknown {kind} {value!r}; built-in: {', '.join(names)}, or a "
                          ".json/.yaml/.yml file")
            return obj.name, obj  # the canonical name of an alias (task0 -> chair_simple)
        if full not in cache:
            try:
                cache[full] = get(full)
            except Exception as e:  # any loader failure is the file's problem
                self.fail(key, f"not a valid {what} file: {e}")
        return full, cache[full]

    def task(self, value: Any, key: str) -> tuple[str, Any]:
        """(built-in name or absolute path, the loaded task)."""
        from hrcjax.tasks import TASK_NAMES, get_task

        return self._load(value, key, "task", "task", TASK_NAMES, get_task, self._tasks)

    def preferences(self, value: Any, key: str) -> tuple[str, Any]:
        """(built-in name or absolute path, the loaded preference set)."""
        from hrcjax.tasks import PREFERENCE_NAMES, get_preferences

        return self._load(value, key, "preference", "preference set", PREFERENCE_NAMES,
                          get_preferences, self._prefs)


def _join(where: str, k: str) -> str:
    return f"{where}.{k}" if where else k


def _show(value: Any) -> str:
    kind = {bool: "a boolean", str: "a string", int: "an integer", float: "a number",
            type(None): "null", list: "a list", dict: "a mapping"}.get(type(value))
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return f"{kind or type(value).__name__} ({shown})" if kind != "null" else "null"


def _prefs_leaves(prefs: Any) -> set[str]:
    """The task leaves a (joint) preference set names."""
    from hrcjax.tasks.preference_sets import PreferenceSet

    if isinstance(prefs, PreferenceSet):
        return set(prefs.leaves_named())
    return set(prefs.pairs)


def _check_prefs_on_task(r: _Reader, key: str, prefs: Any, task: Any, what: str = "") -> None:
    missing = sorted(_prefs_leaves(prefs) - set(task.leaf_names))
    if missing:
        r.fail(key, f"preference set {prefs.name!r}{what} names leaves that task {task.name!r} "
               f"does not have: {missing}")


def _check_objects(r: _Reader, key: str, task: Any, reading: str) -> int:
    """Checks that ``task`` has an object model usable with ``reading``; its feature count."""
    from hrcjax.tasks.observations import object_feature_names, object_model

    try:
        model = object_model(task)
    except ValueError as e:
        r.fail(key, f"observation 'objects' needs an object model: {e}")
    named = set(model.needs) | set(model.hold) | set(model.leaves_workspace)
    unknown = sorted(named - set(task.leaf_names))
    if unknown:
        r.fail(key, f"the object model of task {task.name!r} names leaves it lacks: {unknown}")
    if reading == "block" and not model.leaves_workspace:
        r.fail(key, f"objects 'block' needs task {task.name!r}'s object model to have "
               "leaves_workspace")
    return len(object_feature_names(model))


# --------------------------------------------------------------------------------------------
# Parsing


def parse_sweep(doc: Mapping[str, Any], source: str, base_dir: Path | None = None) -> Sweep:
    """Validates a parsed config document (the YAML format of the module docstring).

    Args:
        doc: the document (a mapping).
        source: the config file's name as the user gave it (named in every error).
        base_dir: the folder relative task / preference file paths resolve against (the
            config's folder; None: the current directory).

    Returns:
        The resolved, validated :class:`SupportiveSweep` or :class:`LearningSweep`.

    Raises:
        SweepConfigError: an unknown key, a wrong type, a missing key or file, a bad task or
            preference file, or an impossible value.
    """
    r = _Reader(str(source), Path(base_dir) if base_dir is not None else Path.cwd())
    if doc is None:
        r.fail("<document>", "the config is empty; expected a mapping with 'kind: supportive' "
               "or 'kind: learning'")
    r.mapping(doc, "<document>")
    kind = r.require(doc, "kind", "", f" (one of {', '.join(KINDS)})")
    r.choice(kind, "kind", KINDS)
    if "name" in doc:
        name = r.name(doc["name"], "name")
    elif r.source.startswith("<"):
        name = "sweep"
    else:
        name = re.sub(r"[^A-Za-z0-9_.'-]", "_", Path(r.source).stem)
        if not name or set(name) == {"."}:
            name = "sweep"
    seed = r.integer(doc.get("seed", 0), "seed", 0, _MAX_SEED)
    if kind == "supportive":
        return _parse_supportive(r, doc, name, seed)
    return _parse_learning(r, doc, name, seed)


# ---- supportive

_EVAL_DEFAULTS = ("label_counts", "rule", "mode", "baseline", "dt", "first_row", "pseudocount",
                  "labelled", "cover_upto", "cover_history", "num_test")
_EVAL_KEYS = ("name", "title", "preferences", "test_task", "states", *_EVAL_DEFAULTS)
_SUPPORTIVE_KEYS = ("kind", "name", "seed", "task", "observation", "objects", "num_features",
                    "num_train", "states", "runs", "runs_per_unit", "em", "evaluations",
                    "preferences", "test_task", *_EVAL_DEFAULTS)
_EM_KEYS = ("iters", "tol", "restarts", "init", "pseudocounts")
_PSEUDOCOUNT_KEYS = ("initial", "transition", "emission")


def _eval_field(r: _Reader, k: str, v: Any, key: str) -> Any:
    """One per-evaluation value (the checks that need no other value)."""
    if k == "label_counts":
        return r.int_list(v, key, 1)
    if k == "rule":
        return r.choice(v, key, ("single", "threshold"))
    if k == "mode":
        return r.choice(v, key, ("strict", "tolerant"))
    if k == "labelled":
        return r.choice(v, key, ("random", "cover"))
    if k == "baseline":
        return r.boolean(v, key)
    if k == "first_row":
        r.integer(v, key)
        return r.choice(v, key, (0, 1))
    if k == "pseudocount":
        return r.number(v, key, lo=0.0)
    if k in ("dt", "cover_upto", "cover_history", "num_test"):
        return r.integer(v, key, 1)
    raise AssertionError(k)  # pragma: no cover


def _parse_supportive(r: _Reader, doc: Mapping[str, Any], name: str, seed: int
                      ) -> SupportiveSweep:
    r.keys(doc, _SUPPORTIVE_KEYS, "")
    task, task_obj = r.task(r.require(doc, "task", ""), "task")
    observation = r.choice(r.require(doc, "observation", ""), "observation",
                           ("signature", "objects"))
    objects = r.choice(doc.get("objects", "cumulative"), "objects", ("cumulative", "block"))
    num_features = r.integer(doc.get("num_features", 5), "num_features", 1)
    num_train = r.integer(r.require(doc, "num_train", ""), "num_train", 1)
    states = r.int_list(r.require(doc, "states", ""), "states", 1)
    runs = r.integer(doc.get("runs", 10), "runs", 1)
    runs_per_unit = r.optional_integer(doc.get("runs_per_unit"), "runs_per_unit", 1, runs)
    em = r.mapping(doc.get("em", {}), "em")
    r.keys(em, _EM_KEYS, "em")
    em_iters = r.integer(em.get("iters", 50), "em.iters", 1)
    tol = em.get("tol")
    em_tol = None if tol is None else r.number(tol, "em.tol", positive=True)
    em_restarts = r.integer(em.get("restarts", 1), "em.restarts", 1)
    em_init = r.choice(em.get("init", "random"), "em.init", ("random", "data"))
    pc = r.mapping(em.get("pseudocounts", {}), "em.pseudocounts")
    r.keys(pc, _PSEUDOCOUNT_KEYS, "em.pseudocounts")
    pseudocounts = tuple(r.number(pc.get(k, 0.0), f"em.pseudocounts.{k}", lo=0.0)
                         for k in _PSEUDOCOUNT_KEYS)
    task_features = (_check_objects(r, "task", task_obj, objects)
                     if observation == "objects" else None)

    # Per-evaluation defaults at top level: value and the key it came from.
    defaults = {k: (_eval_field(r, k, doc[k], k), k) for k in _EVAL_DEFAULTS if k in doc}
    entries = _evaluation_entries(r, doc, name)
    evaluations = []
    for entry, where, auto_name in entries:
        fields = dict(defaults)
        for k in _EVAL_DEFAULTS:
            if k in entry:
                fields[k] = (_eval_field(r, k, entry[k], _join(where, k)), _join(where, k))
        if "label_counts" not in fields:
            r.fail(_join(where, "label_counts"), "missing required key (give it in the "
                   "evaluation or at top level as the default of every evaluation)")
        counts, counts_key = fields["label_counts"]
        if max(counts) > num_train:
            r.fail(counts_key, f"each label count must lie in 1..num_train ({num_train}), "
                   f"got {list(counts)}")
        pref_key = entry.get("_prefs_key", _join(where, "preferences"))
        prefs, prefs_obj = r.preferences(entry["preferences"], pref_key)
        test_key = entry.get("_test_key", _join(where, "test_task"))
        if "test_task" in entry:
            test, test_obj = r.task(entry["test_task"], test_key)
        else:
            test, test_obj = task, task_obj
        _check_supportive_prefs(r, pref_key, prefs_obj, task_obj, test_obj)
        if observation == "objects" and test != task:
            n = _check_objects(r, test_key, test_obj, objects)
            if n != task_features:
                r.fail(test_key, f"task {test_obj.name!r} has {n} object features, the "
                       f"training task {task_obj.name!r} {task_features}: a model trained on "
                       "one cannot read the other")
        sub = None
        if entry.get("states") is not None:
            sub = r.int_list(entry["states"], _join(where, "states"), 1)
            extra = [k for k in sub if k not in states]
            if extra:
                r.fail(_join(where, "states"), f"must be a subset of the sweep's states "
                       f"{list(states)}; not in it: {extra}")
        ename = (r.name(entry["name"], _join(where, "name")) if "name" in entry
                 else auto_name(prefs, test))
        title = r.string(entry.get("title", ""), _join(where, "title"))
        values = {k: v for k, (v, _) in fields.items()}
        evaluations.append(Evaluation(name=ename, preferences=prefs, test_task=test,
                                      states=sub, title=title, **values))
    seen: dict[str, int] = {}
    for i, e in enumerate(evaluations):
        if e.name in seen:
            where = entries[i][1]
            r.fail(_join(where, "name") if where.startswith("evaluations") else "preferences",
                   f"evaluation name {e.name!r} is used twice (also by evaluation "
                   f"{seen[e.name]}); names must be unique")
        seen[e.name] = i
    sweep = SupportiveSweep(
        source=r.source, name=name, seed=seed, task=task, observation=observation,
        objects=objects, num_features=num_features, num_train=num_train, states=states,
        runs=runs, runs_per_unit=runs_per_unit, em_iters=em_iters, em_tol=em_tol,
        em_restarts=em_restarts, em_init=em_init,
        em_pseudocounts=typing.cast(tuple[float, float, float], pseudocounts),
        evaluations=tuple(evaluations))
    for i, cfg in enumerate(sweep.ch4_configs()):
        try:
            cfg.validate()
        except ValueError as e:
            r.fail(f"evaluations[{i}]", str(e))
    return sweep


def _check_supportive_prefs(r: _Reader, key: str, prefs: Any, task: Any, test: Any) -> None:
    from hrcjax.tasks.preference_sets import PreferenceSet

    if not isinstance(prefs, PreferenceSet):
        r.fail(key, f"preference set {prefs.name!r} is a joint (robot, human) set of Chapter 5; "
               "a supportive sweep needs a label preference set (e.g. user1, SB)")
    _check_prefs_on_task(r, key, prefs, task)
    if test is not task:
        _check_prefs_on_task(r, key, prefs, test)


def _evaluation_entries(r: _Reader, doc: Mapping[str, Any], name: str) -> list[tuple[
        dict[str, Any], str, Any]]:
    """(entry, its key path, name maker) of every evaluation, explicit or from the shorthand."""
    has_list = "evaluations" in doc
    shorthand = [k for k in ("preferences", "test_task") if k in doc]
    if has_list and shorthand:
        r.fail(shorthand[0], "give either 'evaluations' or the shorthand 'preferences' / "
               "'test_task', not both")
    if not has_list and "preferences" not in doc:
        r.fail("evaluations", "missing required key (or the shorthand 'preferences: NAME | "
               "[NAMES]')")

    def namer(count: int) -> Any:
        def make(prefs: str, test: str) -> str:
            if count == 1:
                return name
            raw = f"{name}_{_label_of(prefs)}_{_label_of(test)}"
            return re.sub(r"[^A-Za-z0-9_.'-]", "_", raw)
        return make

    if has_list:
        items = doc["evaluations"]
        if isinstance(items, str | bytes) or not isinstance(items, Sequence) or not items:
            r.fail("evaluations", f"expected a non-empty list of mappings, got {_show(items)}")
        out = []
        make = namer(len(items))
        for i, item in enumerate(items):
            where = f"evaluations[{i}]"
            entry = r.mapping(item, where)
            r.keys(entry, _EVAL_KEYS, where)
            r.require(entry, "preferences", where)
            out.append((dict(entry), where, make))
        return out
    prefs = r.str_list(doc["preferences"], "preferences")
    tests = r.str_list(doc["test_task"], "test_task") if "test_task" in doc else [(None, "")]
    make = namer(len(prefs) * len(tests))
    out = []
    for p, pkey in prefs:
        for t, tkey in tests:
            entry: dict[str, Any] = {"preferences": p, "_prefs_key": pkey}
            if t is not None:
                entry.update(test_task=t, _test_key=tkey)
            out.append((entry, "", make))
    return out


# ---- learning

_LEARNING_KEYS = ("kind", "name", "seed", "task", "preferences", "observation", "profile",
                  "algorithms", "budgets", "seeds", "n_test", "protocol", "seeds_per_unit")
_ALGO_RESERVED = ("name", "label", "profile")


def _typed(r: _Reader, value: Any, key: str, tp: Any) -> Any:
    """``value`` checked against the annotation ``tp`` (int accepted for float)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        alts = typing.get_args(tp)
        if value is None and type(None) in alts:
            return None
        real = [a for a in alts if a is not type(None)]
        if len(real) == 1:
            try:
                return _typed(r, value, key, real[0])
            except SweepConfigError:
                pass
        names = " or ".join("null" if a is type(None) else _type_word(a) for a in alts)
        r.fail(key, f"expected {names}, got {_show(value)}")
    if tp is bool:
        return r.boolean(value, key)
    if tp is int:
        return r.integer(value, key)
    if tp is float:
        return r.number(value, key)
    if tp is str:
        return r.string(value, key)
    r.fail(key, f"cannot be set from a config file (type {tp!r})")  # pragma: no cover


def _type_word(tp: Any) -> str:
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp)))


def _parse_learning(r: _Reader, doc: Mapping[str, Any], name: str, seed: int) -> LearningSweep:
    from hrcjax.rl.configs import ALGORITHMS, PROFILES, AlgoConfig, algorithm_config
    from hrcjax.rl.env import OBSERVATIONS, SCHEMES

    r.keys(doc, _LEARNING_KEYS, "")
    task, task_obj = r.task(doc.get("task", "chair"), "task")
    prefs = prefs_obj = None
    if doc.get("preferences") is not None:
        prefs, prefs_obj = r.preferences(doc["preferences"], "preferences")
        _check_learning_prefs(r, "preferences", prefs_obj, task_obj)
    observation = doc.get("observation")
    if observation is not None:
        r.choice(observation, "observation", OBSERVATIONS)
        if observation != "state":
            _check_objects(r, "observation", task_obj, "cumulative")
    profile = r.choice(doc.get("profile", "thesis"), "profile", tuple(PROFILES))
    items = r.require(doc, "algorithms", "")
    if isinstance(items, str | bytes) or not isinstance(items, Sequence) or not items:
        r.fail("algorithms", f"expected a non-empty list of algorithm names or mappings, got "
               f"{_show(items)}")
    hints = typing.get_type_hints(AlgoConfig)
    fields = [f.name for f in dataclasses.fields(AlgoConfig) if f.name not in _ALGO_RESERVED]
    algorithms: list[Algorithm] = []
    labels: dict[str, int] = {}
    for i, item in enumerate(items):
        where = f"algorithms[{i}]"
        entry = {"name": item} if isinstance(item, str) else r.mapping(item, where)
        r.keys(entry, (*_ALGO_RESERVED, *fields), where)
        algo = r.choice(r.require(entry, "name", where), _join(where, "name"),
                        tuple(ALGORITHMS))
        label = r.name(entry.get("label", algo), _join(where, "label"))
        aprof = r.choice(entry.get("profile", profile), _join(where, "profile"),
                         tuple(PROFILES))
        overrides: dict[str, Any] = {}
        for k in sorted(set(entry) - set(_ALGO_RESERVED)):
            value = _typed(r, entry[k], _join(where, k), hints[k])
            if k == "preferences":
                value, _ = r.preferences(value, _join(where, k))
            overrides[k] = value
        try:
            cfg = algorithm_config(algo, profile=aprof, **overrides)
        except ValueError as e:
            msg = str(e)
            hit = [k for k in overrides if msg.startswith(k + " ")] or [
                k for k in overrides if re.search(rf"\b{re.escape(k)}\b", msg)]
            r.fail(_join(where, hit[0]) if hit else where, msg)
        if cfg.scheme not in SCHEMES:
            r.fail(_join(where, "scheme"), f"must be one of {', '.join(SCHEMES)}, got "
                   f"{cfg.scheme!r}")
        if cfg.scheme != "communicative" and cfg.num_comm:
            r.fail(_join(where, "num_comm"), f"communicative actions need scheme "
                   f"'communicative' (algorithm {algo!r} has {cfg.scheme!r})")
        if prefs_obj is None:
            key = _join(where, "preferences") if "preferences" in overrides else "task"
            _, own = r.preferences(cfg.preferences, key)
            _check_learning_prefs(r, key, own, task_obj, f" (of algorithm {label!r}; set "
                                  "'preferences' for this task)")
        if label in labels:
            r.fail(_join(where, "label"), f"label {label!r} is used twice (also by "
                   f"algorithms[{labels[label]}]); give each entry a distinct 'label'")
        labels[label] = i
        algorithms.append(Algorithm(label=label, name=algo, profile=aprof,
                                    overrides=tuple(sorted(overrides.items()))))
    budgets = r.int_list(r.require(doc, "budgets", ""), "budgets", 1, unique=False)
    if any(a >= b for a, b in zip(budgets[:-1], budgets[1:], strict=True)):
        r.fail("budgets", f"must be strictly increasing, got {list(budgets)}")
    seeds = r.integer(doc.get("seeds", 100), "seeds", 1)
    n_test = r.integer(doc.get("n_test", 5), "n_test", 1)
    protocol = r.choice(doc.get("protocol", "checkpoint"), "protocol", PROTOCOLS)
    seeds_per_unit = r.optional_integer(doc.get("seeds_per_unit"), "seeds_per_unit", 1, seeds)
    return LearningSweep(source=r.source, name=name, seed=seed, task=task, preferences=prefs,
                         observation=observation, algorithms=tuple(algorithms),
                         budgets=budgets, seeds=seeds, n_test=n_test, protocol=protocol,
                         seeds_per_unit=seeds_per_unit)


def _check_learning_prefs(r: _Reader, key: str, prefs: Any, task: Any, what: str = "") -> None:
    from hrcjax.tasks.preference_sets import PreferenceSet

    _check_prefs_on_task(r, key, prefs, task, what)
    if isinstance(prefs, PreferenceSet) and any(rule.ref is not None for rule in prefs.rules):
        r.fail(key, f"preference set {prefs.name!r}{what} has position rules with a reference "
               "leaf, which the learning environment cannot use (they depend on the order of "
               "past leaves)")


# --------------------------------------------------------------------------------------------
# Documents and digests


def to_document(sweep: Sweep) -> dict[str, Any]:
    """The resolved config as a JSON-able document in the config file format (every default
    filled in, files as absolute paths; ``source`` is not part of it):
    ``parse_sweep(to_document(s), s.source) == s``."""
    if isinstance(sweep, SupportiveSweep):
        return {
            "kind": "supportive", "name": sweep.name, "seed": sweep.seed, "task": sweep.task,
            "observation": sweep.observation, "objects": sweep.objects,
            "num_features": sweep.num_features, "num_train": sweep.num_train,
            "states": list(sweep.states), "runs": sweep.runs,
            "runs_per_unit": sweep.runs_per_unit,
            "em": {"iters": sweep.em_iters, "tol": sweep.em_tol,
                   "restarts": sweep.em_restarts, "init": sweep.em_init,
                   "pseudocounts": dict(zip(_PSEUDOCOUNT_KEYS, sweep.em_pseudocounts,
                                            strict=True))},
            "evaluations": [
                {**{f.name: getattr(e, f.name) for f in dataclasses.fields(e)},
                 "label_counts": list(e.label_counts),
                 "states": None if e.states is None else list(e.states)}
                for e in sweep.evaluations],
        }
    if isinstance(sweep, LearningSweep):
        return {
            "kind": "learning", "name": sweep.name, "seed": sweep.seed, "task": sweep.task,
            "preferences": sweep.preferences, "observation": sweep.observation,
            "algorithms": [{"name": a.name, "label": a.label, "profile": a.profile,
                            **dict(a.overrides)} for a in sweep.algorithms],
            "budgets": list(sweep.budgets), "seeds": sweep.seeds, "n_test": sweep.n_test,
            "protocol": sweep.protocol, "seeds_per_unit": sweep.seeds_per_unit,
        }
    raise TypeError(f"expected a SupportiveSweep or LearningSweep, got {type(sweep).__name__}")


def _file_digest(sweep: Sweep, path: str, key: str) -> str:
    try:
        return "sha256:" + hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as e:
        raise SweepConfigError(sweep.source, key, f"cannot read {path} ({e})") from None


def sweep_digest(sweep: Sweep) -> str:
    """The sha256 (hex) identifying what ``sweep`` computes.

    It covers the canonical JSON of :func:`to_document` (``source`` excluded) with every task
    and preference file replaced by the sha256 of its bytes: moving the config file (or the
    config with its files) keeps the digest, any changed value or changed file byte changes it.
    """
    doc = to_document(sweep)

    def ref(value: Any, key: str) -> Any:
        if isinstance(value, str) and os.path.isabs(value):
            return _file_digest(sweep, value, key)
        return value

    doc["task"] = ref(doc["task"], "task")
    if doc["kind"] == "supportive":
        for i, e in enumerate(doc["evaluations"]):
            e["preferences"] = ref(e["preferences"], f"evaluations[{i}].preferences")
            e["test_task"] = ref(e["test_task"], f"evaluations[{i}].test_task")
    else:
        doc["preferences"] = ref(doc["preferences"], "preferences")
        for i, a in enumerate(doc["algorithms"]):
            if "preferences" in a:
                a["preferences"] = ref(a["preferences"], f"algorithms[{i}].preferences")
    text = json.dumps({"format": _DIGEST_FORMAT, "config": doc}, sort_keys=True,
                      separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


# --------------------------------------------------------------------------------------------
# Shipped configs and examples


def shipped(name: str) -> Path:
    """The path of the shipped config ``name`` (a key of :data:`SHIPPED`; ``.yaml`` optional).

    Raises:
        KeyError: an unknown name (the message lists the shipped ones).
    """
    key = name[:-5] if name.endswith(".yaml") else name
    if key not in SHIPPED:
        raise KeyError(f"unknown shipped sweep config {name!r}; shipped: "
                       f"{', '.join(SHIPPED) or '(none)'}")
    return SHIPPED[key]


_EXAMPLES = {
    "supportive": """\
# A supportive-behaviour sweep (thesis Chapter 4): one task HMM per number of hidden states K
# and run, trained on unlabelled trajectories of `task`; every evaluation below fits a
# preference model on its labelled trajectories and is scored on its test task.
# Run with: hrcjax sweep THIS_FILE.yaml --out results/
kind: supportive
name: my_supportive          # result folder / file prefix (default: the file's stem)
seed: 0                      # master seed

# --- the shared task model -------------------------------------------------------------
task: chair_simple           # built-in (chair_simple, chair_simple_reversed,
                             # chair_simple_parallel, chair) or a task file, e.g. tasks/my.yaml
                             # (relative to this file)
observation: signature       # signature (noisy leaf signatures, Sec 4.1) or objects (object
                             # presence, Sec 4.2: every task needs an object model, e.g. chair)
objects: cumulative          # object-presence reading: cumulative or block
num_features: 5              # signature features per leaf type
num_train: 200               # unlabelled training trajectories per run
states: [2, 4, 8, 16, 32]    # the K grid (numbers of hidden states)
runs: 10                     # independent runs per K
runs_per_unit: null          # runs of one K per work unit (null: all of them)
em:
  iters: 50                  # EM iterations
  tol: null                  # early stop on a log-likelihood gain below this (null: never)
  restarts: 1                # random restarts (the best likelihood is kept)
  init: random               # random, or data (data-driven start; for object features)
  pseudocounts: {initial: 0, transition: 0, emission: 0}

# --- defaults of every evaluation (each may be overridden inside an evaluation) ---------
label_counts: [3, 5, 10]     # labelled trajectories (each <= num_train)
rule: single                 # single (one behaviour per step) or threshold
mode: strict                 # strict or tolerant error counting
baseline: false              # also score the random baseline
dt: 1                        # anticipation (steps ahead)
first_row: 1                 # 1: score from leaf 2 (thesis); 0: also predict leaf 1
pseudocount: 0               # preference-model pseudo-count
labelled: random             # random, or cover (the first cover_upto cover the task)
cover_upto: 5
cover_history: 1
num_test: 1                  # test trajectories per run

# --- what is scored on the task model ---------------------------------------------------
# Shorthand instead of this list: `preferences: [user1, user2]` (and optionally
# `test_task: [...]`) gives one evaluation per (preference set, test task) pair.
evaluations:
  - name: my_user1           # result file name (unique)
    title: "User 1 on the simple chair"
    preferences: user1       # built-in (user1, user2, SB, SB') or a preference file
  - name: my_user2_transfer
    preferences: user2
    test_task: chair_simple_reversed   # default: the training task
    label_counts: [5]
    states: [8, 16]          # a subset of the K grid (default: all of it)
""",
    "learning": """\
# A model-free learning sweep (thesis Chapter 5): every algorithm is trained for `seeds`
# seeds and evaluated (Sec 5.6) after each training budget.
# Run with: hrcjax sweep THIS_FILE.yaml --out results/
kind: learning
name: my_learning            # result folder / file prefix (default: the file's stem)
seed: 0                      # master seed

task: chair                  # built-in task or a task file (relative to this file)
preferences: null            # null: each algorithm's own (joint; SB for the single agent),
                             # else a built-in preference set or a file, for every algorithm
observation: null            # null: objects+last for a task with an object model, else state;
                             # or one of objects+last, objects, state
profile: thesis              # readings of every algorithm: thesis or previous

# Algorithm names: single, single_pref, human_watch, robot_watch, communicative, hmab.
# A mapping overrides hrcjax.rl.AlgoConfig fields (alpha, gamma, greedy, r_final, ...) for
# that entry; `label` names it in the results (default: the algorithm name).
algorithms:
  - human_watch
  - robot_watch
  - name: hmab
    label: hmab_alpha05
    alpha: 0.5
  - {name: communicative, profile: previous}

budgets: [1, 5, 10, 20, 50, 100]   # training episodes, strictly increasing
seeds: 20                    # independent learners per algorithm
n_test: 5                    # random test trajectories per evaluation
protocol: checkpoint         # checkpoint: one run per seed evaluated at every budget;
                             # independent: a fresh run per seed and budget
seeds_per_unit: null         # seeds per work unit (null: all of them)
""",
}


def example(kind: str) -> str:
    """A commented YAML starting config of ``kind`` (``"supportive"`` or ``"learning"``), using
    built-in tasks only (``hrcjax sweep --example KIND``)."""
    if kind not in _EXAMPLES:
        raise ValueError(f"unknown sweep kind {kind!r}; expected one of {', '.join(KINDS)}")
    return _EXAMPLES[kind]
