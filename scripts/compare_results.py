"""Compare two result trees value by value: every numeric value of every result JSON.

Usage: ``python scripts/compare_results.py OLD_DIR NEW_DIR``. Walks both trees for ``*.json``
files (the unit cache ``.units`` aside), pairs them by relative path, and compares every
number they hold (keys that hold timings -- ``seconds``, ``wall_seconds``, ... -- and package
versions aside) exactly. Prints the count of values compared and every difference; exits 1 on
any difference or a file present in one tree only.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

_TIMING_WORDS = ("seconds", "wall", "elapsed", "time", "timing", "duration", "created",
                 "versions")


def _is_timing(key: str) -> bool:
    return any(w in key.lower() for w in _TIMING_WORDS)


def numbers(doc: Any, path: str = "") -> Iterator[tuple[str, float]]:
    """``(path, value)`` of every number in a JSON document, timing keys skipped."""
    if isinstance(doc, bool):
        return
    if isinstance(doc, int | float):
        yield path, doc
    elif isinstance(doc, dict):
        for k, v in doc.items():
            if not _is_timing(str(k)):
                yield from numbers(v, f"{path}.{k}")
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from numbers(v, f"{path}[{i}]")


def _files(root: Path) -> dict[str, Path]:
    return {str(p.relative_to(root)): p for p in root.rglob("*.json")
            if ".units" not in p.relative_to(root).parts}


def compare(old: Path, new: Path) -> tuple[int, list[str]]:
    """(values compared, problems) of two result trees."""
    a, b = _files(old), _files(new)
    problems = [f"only in {old}: {n}" for n in sorted(set(a) - set(b))]
    problems += [f"only in {new}: {n}" for n in sorted(set(b) - set(a))]
    count = 0
    for name in sorted(set(a) & set(b)):
        va = dict(numbers(json.loads(a[name].read_text())))
        vb = dict(numbers(json.loads(b[name].read_text())))
        for key in sorted(set(va) | set(vb)):
            count += 1
            x, y = va.get(key), vb.get(key)
            if x != y and not (x != x and y != y):  # NaN equals NaN here
                problems.append(f"{name}{key}: {x!r} != {y!r}")
    return count, problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    args = parser.parse_args(argv)
    count, problems = compare(args.old, args.new)
    for p in problems[:50]:
        print(p)
    print(f"{count} values compared in {len(_files(args.old))} files; "
          f"{len(problems)} differences")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
