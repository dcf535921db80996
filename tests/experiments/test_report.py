"""The reproduction report (``hrcjax.experiments.report``, ``hrcjax report DIR``): the one
verdict rule on hand-made rows, the t-intervals against printed t-table values, a report built
from small result files written by the chapters' own writer, and the CLI. No JAX compilation
except in the integration check of ``hrcjax reproduce ch4 --quick``."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hrcjax import cli
from hrcjax.cli import common as cli_common
from hrcjax.experiments import runner
from hrcjax.experiments.report import build, markers
from hrcjax.experiments.report.build import FIRST_LINE, build_report, chapter_dirs
from hrcjax.experiments.report.values import VALUES_FILE, digits, load_values
from hrcjax.experiments.report.verdict import (
    NOT_REPRODUCED,
    NOT_RUN,
    REPRODUCED,
    VERDICTS,
    WITHIN_SD,
    t_interval,
    verdict,
    welch_interval,
)
from hrcjax.experiments.results import write_json, write_results

ROOT = Path(__file__).resolve().parents[2]


# --- the rule ---------------------------------------------------------------------------

def test_inside_the_interval_is_reproduced():
    assert verdict(0.20, 0.25, 0.10, 0.40, sd=0.60) == REPRODUCED
    assert verdict(1.0, 1.3, 1.0, 1.6) == REPRODUCED  # the bound itself is inside


def test_outside_the_interval_within_the_sd():
    # the random baseline of Fig 4.12: 25.52 [24.84, 26.20] against 24.68 (s.d. 2.84)
    assert verdict(24.68, 25.52, 24.84, 26.20, sd=2.84) == WITHIN_SD


def test_outside_both_is_not_reproduced():
    assert verdict(0.20, 2.12, 1.74, 2.50, sd=0.60) == NOT_REPRODUCED
    # no s.d. printed: only the interval counts, however close
    assert verdict(1.0, 1.29, 1.16, 1.42) == NOT_REPRODUCED


def test_missing_and_unreached():
    assert verdict(0.2, None) == NOT_RUN
    assert verdict(40.0, math.nan, sd=5.0) == NOT_REPRODUCED


def test_no_interval_compares_at_the_printed_precision():
    assert verdict(0.82, 0.8249, digits=2) == REPRODUCED
    assert verdict(0.82, 0.8251, digits=2) == NOT_REPRODUCED
    assert verdict(100.0, 100.0, digits=0) == REPRODUCED
    assert verdict(55.0, 20.0, digits=0) == NOT_REPRODUCED
    assert digits("0.20") == 2 and digits("75%") == 2 and digits("4") == 0
    assert digits(".368") == 3


def test_t_interval_matches_the_t_table():
    # t(0.975, 3) = 3.182 (printed t tables); sd(1, 2, 3, 4) = 1.2910
    mean, low, high, n = t_interval([1, 2, 3, 4])
    assert (mean, n) == (2.5, 4)
    assert high - mean == pytest.approx(3.182 * 1.2910 / 2, abs=2e-3)
    assert low == pytest.approx(2 * mean - high)
    assert math.isnan(t_interval([3.0])[1])


def test_welch_interval_matches_the_t_table():
    # equal sizes and variances: df = 2n - 2 = 4, t(0.975, 4) = 2.776, se = sqrt(2/3)
    d, low, high, n = welch_interval([1, 2, 3], [4, 5, 6])
    assert (d, n) == (-3.0, 3)
    assert high - d == pytest.approx(2.776 * math.sqrt(2 / 3), abs=2e-3)


# --- the values file ---------------------------------------------------------------------

def test_values_file_is_package_data_and_well_formed():
    assert "experiments/thesis_values.yaml" in (ROOT / "pyproject.toml").read_text()
    figures = load_values()
    assert VALUES_FILE.is_file()
    ops = {"point", "min", "pooled", "diff", "first_at_or_below", "json", "json_diff",
           "json_product", "appa"}
    assert {f.chapter for f in figures} == set(build.CHAPTERS) - set(build.ALSO)
    for f in figures:
        assert f.values, f.id
        for v in f.values:
            assert v.measure["op"] in ops, (f.id, v.id)
            assert v.measure["file"].endswith(".json"), (f.id, v.id)


def test_values_hold_the_thesis_numbers():
    # a few of the printed numbers, typed here from the thesis
    by = {(f.id, v.id): v for f in load_values() for v in f.values}
    assert (by["fig4_12", "k128_l5"].value, by["fig4_12", "k128_l5"].sd) == (0.20, 0.60)
    assert (by["fig4_12", "random_baseline"].value, by["fig4_12", "random_baseline"].sd) == \
        (24.68, 2.84)
    assert by["fig5_2", "hmab.human_level_at"].value == 100
    assert by["fig5_4", "hmab.human_level_at_fig5_4"].value == 50  # the thesis gives both
    assert by["sec3_5_3", "participants.correct"].value == 21
    assert by["figA_3a", "cross_task.single_task"].value == 0.368


def _slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def test_every_reading_link_is_a_heading_of_the_reproduction_page():
    page = (ROOT / "docs" / "reproduction.md").read_text(encoding="utf-8")
    anchors = {_slug(line.lstrip("#")) for line in page.splitlines() if line.startswith("#")}
    assert _slug("Fig 4.12 at the thesis's operating point (100 runs)") == \
        "fig-412-at-the-thesiss-operating-point-100-runs"
    missing = sorted({f.reading for f in load_values()} - anchors)
    assert missing == []


def test_markers_place_the_thesis_values():
    (m,) = [m for m in markers("fig4_12") if m.x == 128]
    assert (m.y, m.sd, m.series) == (0.20, 0.60, "5 labelled")
    sv = {(m.x, m.y) for m in markers("fig5_4_states_visited")}
    assert sv == {(974.33, 0.53), (776.0, 1.07)}
    assert all(m.x != 974.33 for m in markers("fig5_4"))
    assert markers("no_such_figure") == []


# --- a report from hand-written result files ---------------------------------------------

def _ch4_files(out: Path) -> None:
    """A Fig 4.12 and Fig 4.5 in the chapters' format (written by their own writer): K = 128
    with 5 labels is 0.20 exactly (the thesis's value, inside any interval), the baseline
    near 25.5 (outside its interval, within 2.84), Fig 4.5's lowest point 3."""
    base = [25.0, 26.0, 25.5, 25.5, 25.0, 26.0, 25.5, 25.5, 25.0, 26.0]
    write_results(out, "fig4_12", [
        {"curve": "5 labelled", "states": 128, "labels": 5,
         "values": [0, 0, 0, 0, 2, 0, 0, 0, 0, 0]},
        {"curve": "random baseline", "states": 128, "labels": 0, "values": base},
    ], {"profile": "thesis", "quick": False}, seed=0)
    write_results(out, "fig4_5", [
        {"curve": f"{n} labelled", "states": k, "labels": n,
         "values": [k / 4 + 3 + d for d in (-0.1, 0.0, 0.1)]}
        for n in (3, 5) for k in (4, 16)], {}, seed=0)


def _table(text: str) -> list[list[str]]:
    """The comparison rows (the curve tables after them aside)."""
    text = text.split(build.CURVES_HEADING)[0]
    return [[c.strip() for c in line.strip("|").split(" | ")] for line in text.splitlines()
            if line.startswith("| ") and not line.startswith("| value")]


@pytest.fixture(scope="module")
def ch4_out(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("out")
    _ch4_files(root / "ch4")
    (root / "ch3").mkdir()
    write_json(root / "ch3" / "summary.json", {"num_primitives": {"RH": 55, "LH": 40, "Obj": 9}})
    return root


def test_report_has_a_verdict_on_every_row(ch4_out):
    text = build_report(ch4_out)
    assert text.splitlines()[0] == FIRST_LINE
    rows = _table(text)
    assert rows and all(r[3] in VERDICTS for r in rows), rows
    got = {r[0]: r[3] for r in rows}
    assert got["K = 128, 5 labelled trajectories"] == REPRODUCED
    assert got["random baseline (hrcjax: at K = 128, the same runs)"] == WITHIN_SD
    assert got["lowest mean over K and label counts"] == NOT_REPRODUCED
    assert got["trained on task 0, tested on task 1: lowest mean over K"] == NOT_RUN
    assert got["right-hand primitives"] == REPRODUCED  # 55, no interval: equal
    assert got["left-hand primitives"] == NOT_REPRODUCED
    assert got["recorded trials (time sequences)"] == NOT_RUN  # no table3_2.json
    assert "not run: no result files of `ch5`" in text
    assert "not run: no result files of `appA`" in text
    # the lowest point of Fig 4.5 is 4 (+-0.1) at K = 4, with a link to its reading
    line = next(r for r in rows if r[0] == "lowest mean over K and label counts")
    assert line[2].startswith("4.00 [") and "K = 4" in line[2]
    assert line[4].startswith("[reading](docs/reproduction.md#")
    # the curves: Fig 4.5's table has its K = 16 point (mean 7)
    curves = text.split(build.CURVES_HEADING)[1]
    assert "| 3 labelled | 4.00 [" in curves and "| 7.00 [" in curves


def test_chapter_folders_are_found_beside_other_names(tmp_path):
    _ch4_files(tmp_path / "ch4_hmmlearn")
    (tmp_path / "other").mkdir()
    dirs = chapter_dirs(tmp_path)
    assert dirs["ch4"] == tmp_path / "ch4_hmmlearn"
    assert dirs["ch5"] is None and dirs["ch3"] is None and dirs["ch3_bphmm"] is None
    assert "with the BP-HMM" not in build_report(tmp_path)  # an optional section
    # a second Chapter 3 run is read from its own folder only, and not as the first's
    (tmp_path / "ch3_bphmm").mkdir()
    (tmp_path / "ch3_bphmm" / "table3_2.json").write_text("{}", encoding="utf-8")
    dirs = chapter_dirs(tmp_path)
    assert dirs["ch3_bphmm"] == tmp_path / "ch3_bphmm" and dirs["ch3"] is None
    text = build_report(tmp_path)
    part = text.split("## " + build.CHAPTERS["ch3_bphmm"])[1].split("\n## ")[0]
    assert "### Table 3.2" in part and "Sec 3.5.1" in part


def test_cli_report_rebuilds_the_file(ch4_out, capsys):
    target = ch4_out / "REPORT.md"
    target.unlink(missing_ok=True)
    assert cli.main(["report", str(ch4_out)]) == 0
    assert target.read_text(encoding="utf-8") == build_report(ch4_out)
    assert "reproduced" in capsys.readouterr().out
    other = ch4_out / "elsewhere.md"
    assert cli.main(["report", str(ch4_out), "--out", str(other), "--docs", "x.md"]) == 0
    assert "(x.md#" in other.read_text(encoding="utf-8")


def test_cli_report_refuses_a_missing_folder(tmp_path, capsys):
    assert cli.main(["report", str(tmp_path / "nope")]) == 2
    assert "report: DIR: no such folder" in capsys.readouterr().err


def test_reproduce_writes_the_report_at_its_end(tmp_path, monkeypatch):
    # the chapter's work replaced by writing its result files: no JAX compilation
    def fake(name, cfg, out, seed=0, wait=False):
        _ch4_files(Path(out))
        return {}

    monkeypatch.setattr(runner, "run_resolved", fake)
    monkeypatch.setattr(cli_common, "enable_compilation_cache", lambda: None)
    assert cli.main(["reproduce", "ch4", "--quick", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "REPORT.md").read_text(encoding="utf-8")
    assert text.splitlines()[0] == FIRST_LINE
    assert text == build_report(tmp_path)


@pytest.mark.integration
def test_reproduce_ch4_quick_writes_a_verdict_on_every_row(tmp_path):
    subprocess.run([sys.executable, "-m", "hrcjax.cli", "reproduce", "ch4", "--quick", "--out",
                    str(tmp_path)], check=True, capture_output=True, timeout=900)
    text = (tmp_path / "REPORT.md").read_text(encoding="utf-8")
    assert text.splitlines()[0] == FIRST_LINE
    rows = _table(text)
    ch4 = text.split("## Chapter 4")[1].split("\n## ")[0]
    assert _table(ch4) and all(r[3] in VERDICTS for r in rows)
    # the quick grid has K = 16 for transfer: its row has a number and a verdict
    assert any(r[0].startswith("transfer minus training on task 1 itself")
               and r[3] != NOT_RUN for r in _table(ch4))
