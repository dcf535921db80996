"""Sweeps as documents: the resolved config as JSON, its digest, the shipped configs and the
commented examples (``hrcjax sweep --example KIND``)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from hrcjax.experiments.ch4.config import Ch4Config
from hrcjax.experiments.sweeps.reader import SweepConfigError
from hrcjax.experiments.sweeps.schema import KINDS, LearningSweep, SupportiveSweep, Sweep
from hrcjax.experiments.sweeps.supportive import EVAL_DEFAULTS, PSEUDOCOUNT_KEYS

__all__ = ["CH4_CONFIGS", "CONFIG_DIR", "EXAMPLES_DIR", "SHIPPED", "example", "shipped",
           "sweep_digest", "to_document"]

DIGEST_FORMAT = "hrcjax-sweep/1"
CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
EXAMPLES_DIR = CONFIG_DIR / "examples"

CH4_CONFIGS: tuple[str, ...] = ("ch4_sec41", "ch4_fig4_8_self", "ch4_fig4_9_self", "ch4_sec42")
"""The shipped configs that together describe every entry of
:data:`hrcjax.experiments.ch4.config.EXPERIMENTS` (thesis profile)."""

SHIPPED: dict[str, Path] = {p.stem: p for p in sorted(CONFIG_DIR.glob("*.yaml"))}
"""Name -> path of every shipped config in ``hrcjax/experiments/configs/``."""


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
            "em": {"iters": sweep.em_iters, "tol": sweep.em_tol, "tol_scale": sweep.em_tol_scale,
                   "restarts": sweep.em_restarts, "init": sweep.em_init,
                   "pseudocounts": dict(zip(PSEUDOCOUNT_KEYS, sweep.em_pseudocounts,
                                            strict=True))},
            "evaluations": [_evaluation_document(sweep, e) for e in sweep.evaluations],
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


def _evaluation_document(sweep: SupportiveSweep, e: Ch4Config) -> dict[str, Any]:
    """An evaluation's entry: its own keys (``states`` null when it is the whole grid)."""
    return {"name": e.name, "title": e.title, "preferences": e.preferences,
            "test_task": e.test_task,
            "states": None if e.states == sweep.states else list(e.states),
            **{k: getattr(e, k) for k in EVAL_DEFAULTS}, "label_counts": list(e.label_counts)}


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
    text = json.dumps({"format": DIGEST_FORMAT, "config": doc}, sort_keys=True,
                      separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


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



def example(kind: str) -> str:
    """A commented YAML starting config of ``kind`` (``"supportive"`` or ``"learning"``), using
    built-in tasks only (``hrcjax sweep --example KIND``; the files of
    ``hrcjax/experiments/configs/examples/``)."""
    if kind not in KINDS:
        raise ValueError(f"unknown sweep kind {kind!r}; expected one of {', '.join(KINDS)}")
    return (EXAMPLES_DIR / f"{kind}.yaml").read_text(encoding="utf-8")
