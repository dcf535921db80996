"""Reading a sweep config file into a resolved, validated sweep (``hrcjax sweep CONFIG``)."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hrcjax.experiments.sweeps.learning import parse_learning
from hrcjax.experiments.sweeps.reader import Reader, read_document
from hrcjax.experiments.sweeps.schema import KINDS, MAX_SEED, Sweep
from hrcjax.experiments.sweeps.supportive import parse_supportive

__all__ = ["load_sweep", "parse_sweep"]


def load_sweep(path: str | os.PathLike[str]) -> Sweep:
    """Reads and validates the sweep config at ``path`` (``.json``, ``.yaml`` or ``.yml``).

    Files it names resolve against the config's folder. Raises :class:`SweepConfigError`
    (naming the file as given, and the line of a YAML / JSON syntax error) for any problem.
    """
    source = os.fspath(path)
    p = Path(source)
    doc = read_document(p, source)
    return parse_sweep(doc, source, Path(os.path.abspath(p)).parent)


def parse_sweep(doc: Mapping[str, Any], source: str, base_dir: Path | None = None) -> Sweep:
    """Validates a parsed config document (the format of :mod:`hrcjax.experiments.sweeps`).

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
    r = Reader(str(source), Path(base_dir) if base_dir is not None else Path.cwd())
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
    seed = r.integer(doc.get("seed", 0), "seed", 0, MAX_SEED)
    if kind == "supportive":
        return parse_supportive(r, doc, name, seed)
    return parse_learning(r, doc, name, seed)
