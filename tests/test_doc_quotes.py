"""Every passage the docs quote from the thesis occurs verbatim in the thesis text.

The convention of README.md and docs/*.md: a thesis quote is set in curly double quotes,
“like this”, or as a Markdown blockquote (lines starting with ``> ``; consecutive lines form
one passage, a ``>`` line alone separates passages). Straight quotes "..." are for anything
else (option values, file contents, names). A quote may leave words out with ``...`` (or
``…``, ``[...]``): each part must occur in the thesis, in order. Only whitespace, Markdown
emphasis (``*``), escaped table pipes (``\\|``) and curly apostrophes are normalised.

The thesis text stays outside the repository (``../shared/seeds/`` beside the checkout); without
it the test is skipped. docs/REPORT.md (generated) and docs/api/ are not hand-written and are
not read here.
"""

from __future__ import annotations

import re
from pathlib import Path

from thesis_text import thesis_text

ROOT = Path(__file__).resolve().parents[1]
ELISION = re.compile(r"\s*(?:\[\.\.\.\]|\.\.\.|…)\s*")


def normalise(text: str) -> str:
    """Whitespace collapsed, emphasis and escapes dropped, apostrophes made straight."""
    text = text.replace("\\|", "|").replace("*", "").replace("’", "'").replace("‘", "'")
    return re.sub(r"\s+", " ", text).strip()


def doc_files() -> list[Path]:
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    return [f for f in files if f.name != "REPORT.md"]


def quotes(text: str) -> list[str]:
    """The passages of ``text`` set as thesis quotes (curly double quotes, blockquotes)."""
    found = [m.group(1) for m in re.finditer(r"“(.*?)”", text, flags=re.S)]
    block: list[str] = []
    for line in [*text.splitlines(), ""]:
        if line.startswith("> "):
            block.append(line[2:])
            continue
        if block:
            found.append(" ".join(block))
            block = []
    return found


def occurs(quote: str, thesis: str) -> bool:
    """Whether every part of ``quote`` between elisions occurs in ``thesis``, in order."""
    at = 0
    for part in ELISION.split(normalise(quote)):
        part = part.strip()
        if not part:
            continue
        found = thesis.find(part, at)
        if found < 0:
            return False
        at = found + len(part)
    return True


def test_the_checker_finds_quotes_and_refuses_a_paraphrase():
    text = "a “quoted one”, a \"straight\" one\n> block line one\n> line two\n>\n> second\n"
    assert quotes(text) == ["quoted one", "block line one line two", "second"]
    thesis = normalise("we notice a slightly higher error average, with more variability. In")
    assert occurs("a *slightly higher* error   average", thesis)
    assert occurs("we notice ... with more variability", thesis)
    assert not occurs("slightly higher, more variable", thesis)  # a paraphrase
    assert not occurs("with more variability ... we notice", thesis)  # parts out of order


def test_every_thesis_quote_in_the_docs_is_verbatim():
    thesis = normalise(thesis_text())
    bad, count = [], 0
    for path in doc_files():
        for q in quotes(path.read_text(encoding="utf-8")):
            count += 1
            if not occurs(q, thesis):
                bad.append(f"{path.relative_to(ROOT)}: {q[:120]!r}")
    assert count >= 20, f"only {count} thesis quotes found in the docs"
    assert not bad, "not in the thesis text:\n" + "\n".join(bad)
