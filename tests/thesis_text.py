"""Where the tests find the thesis text: ``../shared/seeds/`` beside the checkout (it stays
outside the repository). :func:`thesis_text` skips the calling test when it is absent."""

from __future__ import annotations

from pathlib import Path

import pytest

__all__ = ["THESIS", "thesis_text"]

THESIS = Path(__file__).resolve().parents[2] / "shared" / "seeds" / "000_11e3bafdfcff5b8b.txt"


def thesis_text() -> str:
    """The thesis as text, or a skip of the calling test."""
    if not THESIS.is_file():
        pytest.skip(f"the thesis text is not beside the checkout ({THESIS})")
    return THESIS.read_text(encoding="utf-8")
