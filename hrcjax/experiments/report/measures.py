"""hrcjax's number for a thesis value, read from a chapter's result files.

A value's ``measure`` (``hrcjax/experiments/thesis_values.yaml``) names a result file of its
chapter's output folder and an operation:

- ``point``: the one point of ``file`` whose coordinates match ``where`` (a list matches any
  of its values): its mean, 95% interval and n, as :func:`hrcjax.experiments.results.summarise`
  wrote them;
- ``min``: the matching point with the lowest mean (e.g. "a minimum of 1"), with its interval;
- ``pooled``: every run value of the matching points together (e.g. "an average of 2");
- ``diff``: a point (or, with ``reduce: min``, the lowest point) of ``file`` minus one of
  ``minus_file``, with the Welch interval of the difference;
- ``first_at_or_below``: the first ``x`` (e.g. training episodes) at which the matching points'
  mean is at or below ``level`` (Sec 5.6's "human level at ... episodes"); no interval;
- ``json`` / ``json_diff`` / ``json_product``: a number (the difference of two; a number
  times the length of a list) at a key path of a JSON file (a single run's count, e.g. Sec
  3.5.1's primitives, or a size); no interval;
- ``appa``: Appendix A's ``appa_results.json``: the run means (over agents) of a condition or
  method at the last training amount, with their t-interval over runs.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from hrcjax.experiments.report.verdict import t_interval, welch_interval

__all__ = ["MeasureError", "Measured", "measure"]


class MeasureError(ValueError):
    """A result file lacks what a measure needs (the message names the file and the point)."""


class Measured(NamedTuple):
    """hrcjax's number: ``mean``, 95% interval ``low``-``high`` (NaN: none), ``n`` runs and a
    ``note`` (e.g. where a minimum lies)."""

    mean: float
    low: float
    high: float
    n: int
    note: str = ""


def _load(folder: Path, name: str, cache: dict[Path, Any]) -> Any:
    path = folder / name
    if path not in cache:
        if not path.is_file():
            raise FileNotFoundError(path)
        with open(path, encoding="utf-8") as f:
            cache[path] = json.load(f)
    return cache[path]


def _matches(point: Mapping[str, Any], where: Mapping[str, Any]) -> bool:
    for key, want in where.items():
        have = point.get(key)
        if isinstance(want, list):
            if have not in want:
                return False
        elif have != want:
            return False
    return True


def _points(doc: Any, name: str, where: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    pts = [p for p in doc.get("points", []) if _matches(p, where)]
    if not pts:
        raise MeasureError(f"{name}: no point with {_show(where)}")
    return pts


def _show(where: Mapping[str, Any]) -> str:
    return ", ".join(f"{k} = {v}" for k, v in where.items())


def _interval(p: Mapping[str, Any]) -> Measured:
    if p.get("values"):
        mean, low, high, n = t_interval(p["values"])
    else:
        mean, low, high, n = (float(p["mean"]), float(p.get("ci95_low", math.nan)),
                              float(p.get("ci95_high", math.nan)), int(p.get("n", 1)))
    return Measured(mean, low, high, n)


def _where_note(p: Mapping[str, Any], where: Mapping[str, Any]) -> str:
    keys = [k for k in ("states", "labels", "episodes") if k in p and k not in where]
    if "curve" in p and isinstance(where.get("curve"), list):
        keys = ["curve"] + [k for k in keys if k != "labels"]
    shown = {"states": "K = {}", "labels": "{} labelled", "episodes": "{} episodes",
             "curve": "{}"}
    return ", ".join(shown[k].format(p[k]) for k in keys)


def _lowest(doc: Any, name: str, where: Mapping[str, Any]) -> Mapping[str, Any]:
    return min(_points(doc, name, where), key=lambda p: p["mean"])


def _one(doc: Any, name: str, where: Mapping[str, Any]) -> Mapping[str, Any]:
    pts = _points(doc, name, where)
    if len(pts) != 1:
        raise MeasureError(f"{name}: {len(pts)} points with {_show(where)}, expected one")
    return pts[0]


def _at(doc: Any, path: list[Any], name: str) -> float:
    node = doc
    for key in path:
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            raise MeasureError(f"{name}: no key {'.'.join(map(str, path))}") from None
    return float(node)


def measure(recipe: Mapping[str, Any], folder: Path,
            cache: dict[Path, Any] | None = None) -> Measured:
    """hrcjax's number for one thesis value from the result files in ``folder``.

    Args:
        recipe: the value's ``measure`` (module docstring). folder: the chapter's output folder.
        cache: parsed result files, shared between calls.

    Raises:
        FileNotFoundError: the result file is missing (the row is *not run*).
        MeasureError: the file lacks the point or key (e.g. a quick run's smaller grid).
    """
    cache = {} if cache is None else cache
    op, name = recipe["op"], recipe["file"]
    doc = _load(folder, name, cache)
    where = recipe.get("where", {})
    if op == "point":
        return _interval(_one(doc, name, where))
    if op == "min":
        p = _lowest(doc, name, where)
        return _interval(p)._replace(note=f"at {_where_note(p, where)}")
    if op == "pooled":
        vals = [x for p in _points(doc, name, where) for x in p["values"]]
        return Measured(*t_interval(vals))
    if op == "diff":
        other = _load(folder, recipe["minus_file"], cache)
        pick = _lowest if recipe.get("reduce") == "min" else _one
        a = pick(doc, name, where)
        b = pick(other, recipe["minus_file"], recipe.get("minus_where", {}))
        note = (f"{a['mean']:.2f} - {b['mean']:.2f}"
                + (f" (at K = {a.get('states')} and K = {b.get('states')})"
                   if recipe.get("reduce") == "min" else ""))
        return Measured(*welch_interval(a["values"], b["values"]), note=note)
    if op == "first_at_or_below":
        xkey, level = recipe.get("x", "episodes"), float(recipe["level"])
        pts = sorted(_points(doc, name, where), key=lambda p: p[xkey])
        n = min(int(p.get("n", len(p.get("values", ())))) for p in pts)
        hit = [p for p in pts if p["mean"] <= level]
        if not hit:
            return Measured(math.nan, math.nan, math.nan, n,
                            note=f"never at or below {level:g} up to {pts[-1][xkey]}")
        p = hit[0]
        return Measured(float(p[xkey]), math.nan, math.nan, n,
                        note=f"mean {p['mean']:.2f} at {p[xkey]}")
    if op == "json":
        return Measured(_at(doc, recipe["path"], name), math.nan, math.nan, 1)
    if op == "json_diff":
        d = _at(doc, recipe["path"], name) - _at(doc, recipe["minus"], name)
        return Measured(d, math.nan, math.nan, 1)
    if op == "json_product":  # a number times the length of a list (e.g. demos x tasks)
        node = doc
        for key in recipe["times_len"]:
            node = node.get(key, []) if isinstance(node, Mapping) else []
        return Measured(_at(doc, recipe["path"], name) * len(node), math.nan, math.nan, 1)
    if op == "appa":
        try:
            block = doc[recipe["block"]][recipe["group"]][recipe["name"]]
        except KeyError:
            raise MeasureError(f"{name}: no {recipe['block']}.{recipe['group']}."
                               f"{recipe['name']}") from None
        vals = np.asarray(block["values"], dtype=np.float64)  # (runs, amounts, agents)
        runs = vals[:, -1, :].mean(-1)
        k = doc[recipe["block"]].get("train_demos", [None])[-1]
        return Measured(*t_interval(runs), note=f"{k} demonstrations" if k else "")
    raise MeasureError(f"{name}: unknown measure op {op!r}")
