"""Every sentence of the thesis-values file (``hrcjax/experiments/thesis_values.yaml``) occurs
verbatim in the thesis text (whitespace normalised only), and its printed value is in it
(except a value the file marks ``derived``, read from the sentence's words).

The thesis text stays outside the repository (``../shared/seeds/`` beside the checkout);
without it the test is skipped.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from thesis_text import thesis_text

from hrcjax.experiments.report.values import load_values

ROOT = Path(__file__).resolve().parents[1]


def _norm(text: str) -> str:
    return re.sub(r"\s+", " ", text).strip()


@pytest.fixture(scope="module")
def thesis() -> str:
    return _norm(thesis_text())


def _all_values():
    return [(f.id, v) for f in load_values() for v in (*f.values, *f.not_compared)]


def test_every_quote_is_verbatim_and_holds_its_value(thesis):
    missing, unprinted = [], []
    for fid, v in _all_values():
        if v.quote not in thesis:
            missing.append(f"{fid}.{v.id}: {v.quote[:80]}")
        if v.printed not in v.quote and not v.derived:
            unprinted.append(f"{fid}.{v.id}: {v.printed!r}")
    assert missing == []
    assert unprinted == []


def test_printed_sd_is_in_the_quote(thesis):
    # an s.d. the file gives must be printed in the sentence it cites
    bad = [f"{fid}.{v.id}" for fid, v in _all_values() if v.sd is not None
           and (v.sd_printed not in v.quote or float(v.sd_printed) != v.sd)]
    assert bad == []


def test_a_changed_word_is_caught(thesis):
    # the check can fail: one altered word of a real sentence is not found
    _, v = _all_values()[0]
    assert v.quote in thesis
    assert v.quote.replace("label", "labels", 1) not in thesis
