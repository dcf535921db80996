"""The thesis's printed values, as data: ``hrcjax/experiments/thesis_values.yaml``.

Every number a reproduction compares to (Tables 3.2, Secs 3.4.1-3.5.3, Figs 4.5-4.13, 5.1-5.4,
A.3), grouped by figure or table, each with the thesis section, what it is, the value as
printed, its s.d. where printed, the sentence (or table row) it comes from, verbatim, and how
hrcjax's number is read from the chapter's result files (its ``measure``,
:mod:`hrcjax.experiments.report.measures`). Values the thesis prints that hrcjax has no
counterpart for (user-study measurements) are listed per figure as ``not_compared``, with why.

:func:`markers` gives the plots the thesis's values to draw beside hrcjax's curves.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

from hrcjax.io.documents import load_document

__all__ = ["VALUES_FILE", "Figure", "Marker", "ThesisValue", "digits", "load_values", "markers"]

VALUES_FILE = Path(__file__).resolve().parent.parent / "thesis_values.yaml"
"""The package file of the thesis's printed values."""


class ThesisValue(NamedTuple):
    """One printed number of the thesis.

    Attributes:
        id: unique within its figure. what: what the number is (row, curve, K, episodes...).
        value: the number (a percentage as a fraction). printed: as the thesis prints it.
        sd: its s.d. where the thesis prints one, else None. sd_printed: the s.d. as printed.
        quote: the sentence or table row it comes from, verbatim (whitespace normalised).
        measure: how hrcjax's number is read (None: not compared, see ``why``).
        plot: where the plots draw it (``x``, ``y``, ``series``, ``level``, ``last``), or {}.
        why: for a value not compared, the reason.
        derived: the number is read from the sentence rather than printed in it (e.g. "as
            well as" is a difference of 0, Sec 3.5.1's "slightly higher" is 55 - 51).
    """

    id: str
    what: str
    value: float
    printed: str
    sd: float | None
    quote: str
    measure: Mapping[str, Any] | None
    plot: Mapping[str, Any]
    why: str = ""
    derived: bool = False
    sd_printed: str = ""


class Figure(NamedTuple):
    """A figure or table of the thesis and its printed values.

    Attributes:
        id: e.g. ``"fig4_12"``. chapter: the reproduction writing its result files (``ch3``,
        ``ch4``, ``ch5``, ``appA``). title, section: for the report. reading: the anchor of the
        reading in ``docs/reproduction.md`` that explains a difference. values: compared
        values. not_compared: printed values with no hrcjax counterpart.
    """

    id: str
    chapter: str
    title: str
    section: str
    reading: str
    values: tuple[ThesisValue, ...]
    not_compared: tuple[ThesisValue, ...]


class Marker(NamedTuple):
    """A thesis value drawn in a plot: ``x`` (None: a horizontal level; ``"last"``: at the
    curve's last x), ``y``, its s.d. (None: not printed), the hrcjax series it belongs to
    (None: the whole plot), a label."""

    x: float | str | None
    y: float
    sd: float | None
    series: str | None
    label: str


def digits(printed: str) -> int:
    """Decimals of a printed number (``"0.20"`` -> 2, ``"75%"`` -> 2, ``"4"`` -> 0)."""
    text = printed.strip()
    extra = 2 if text.endswith("%") else 0
    text = text.rstrip("%")
    return (len(text.split(".", 1)[1]) if "." in text else 0) + extra


def _value(doc: Mapping[str, Any], where: str) -> ThesisValue:
    for key in ("id", "what", "value", "printed", "quote"):
        if key not in doc:
            raise ValueError(f"{VALUES_FILE.name}: {where}: missing key {key!r}")
    sd = doc.get("sd")
    return ThesisValue(str(doc["id"]), str(doc["what"]), float(doc["value"]),
                       str(doc["printed"]), None if sd is None else float(sd),
                       " ".join(str(doc["quote"]).split()), doc.get("measure"),
                       dict(doc.get("plot") or {}), str(doc.get("why", "")),
                       bool(doc.get("derived", False)),
                       str(doc.get("sd_printed", "" if sd is None else f"{float(sd):g}")))


@functools.lru_cache(maxsize=4)
def load_values(path: str | Path | None = None) -> tuple[Figure, ...]:
    """The figures and tables of the values file (default :data:`VALUES_FILE`), in order.

    Raises:
        ValueError: a missing key or a repeated id, naming the file and the entry.
    """
    path = Path(path) if path is not None else VALUES_FILE
    doc = load_document(path)
    figures, seen = [], set()
    for i, fig in enumerate(doc["figures"]):
        fid = str(fig.get("id", f"figures[{i}]"))
        if fid in seen:
            raise ValueError(f"{path.name}: figures[{i}]: repeated id {fid!r}")
        seen.add(fid)
        vals = tuple(_value(v, f"{fid}.values[{j}]") for j, v in enumerate(fig.get("values", ())))
        ids = [v.id for v in vals]
        if len(set(ids)) != len(ids):
            raise ValueError(f"{path.name}: {fid}: repeated value ids")
        skipped = tuple(_value(v, f"{fid}.not_compared[{j}]")
                        for j, v in enumerate(fig.get("not_compared", ())))
        figures.append(Figure(fid, str(fig["chapter"]), str(fig["title"]), str(fig["section"]),
                              str(fig.get("reading", "")), vals, skipped))
    return tuple(figures)


def markers(figure: str, path: str | Path | None = None) -> list[Marker]:
    """The thesis's values to draw in the plot of ``figure`` (e.g. ``"fig4_12"``, ``"fig5_2"``,
    ``"fig5_4_states_visited"``, ``"figA_3a"``), from the values that name a plot position.
    Fig 5.4's states-visited values go to ``"fig5_4_states_visited"`` only."""
    base, states_plot = figure, False
    if figure.endswith("_states_visited"):
        base, states_plot = figure[: -len("_states_visited")], True
    out = []
    for fig in load_values(path):
        if fig.id != base:
            continue
        for v in fig.values:
            p = v.plot
            if not p or bool(p.get("states_visited")) != states_plot:
                continue
            label = f"thesis {v.printed}: {v.what}"
            x = None if p.get("level") or p.get("last") else p.get("x")
            y = float(p.get("y", v.value))
            series = p.get("series")
            if p.get("last"):
                x = "last"
            out.append(Marker(x, y, v.sd, series, label))
    return out
