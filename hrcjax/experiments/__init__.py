"""Named reproductions of the thesis's experiments (Ch 3, Ch 4, Ch 5, App A), run by
``hrcjax reproduce NAME``.

:mod:`hrcjax.experiments.runner` describes them (:data:`~hrcjax.experiments.runner.EXPERIMENTS`),
validates their options against each one's config dataclass and runs them; each entry of
:data:`REPRODUCTIONS` maps a name to its ``"module:function"``, a function
``run(out_dir: pathlib.Path, quick: bool, seed: int, **options) -> dict`` that writes its result
files (JSON/CSV, :mod:`hrcjax.experiments.results`) and plots into ``out_dir``. Modules are
imported lazily so that ``hrcjax tasks`` does not pay for every experiment's imports.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from hrcjax.experiments.runner import EXPERIMENTS

__all__ = ["REPRODUCTIONS", "get_reproduction"]

REPRODUCTIONS: dict[str, str] = {name: f"{exp.module}:run" for name, exp in EXPERIMENTS.items()}


def get_reproduction(name: str) -> Callable[..., dict]:
    """Return the ``run`` function of the reproduction called ``name``."""
    if name not in REPRODUCTIONS:
        known = ", ".join(sorted(REPRODUCTIONS)) or "(none yet)"
        raise KeyError(f"unknown reproduction {name!r}; known: {known}")
    module_name, func_name = REPRODUCTIONS[name].split(":")
    return getattr(importlib.import_module(module_name), func_name)
