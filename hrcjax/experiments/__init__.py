"""Named reproductions of the thesis's experiments, run by ``hrcjax reproduce NAME``.

Each entry of :data:`REPRODUCTIONS` maps a name to ``"module:function"``; the function has the
signature ``run(out_dir: pathlib.Path, quick: bool, seed: int, **options) -> dict`` and writes its
result files (JSON/CSV) and plots into ``out_dir``. Modules are imported lazily so that
``hrcjax tasks`` does not pay for every experiment's imports.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

REPRODUCTIONS: dict[str, str] = {
    "appA": "hrcjax.experiments.appa:run",
    "ch3": "hrcjax.experiments.ch3:run",
    "ch4": "hrcjax.experiments.ch4:run",
    "ch5": "hrcjax.experiments.ch5:run",
}


def get_reproduction(name: str) -> Callable[..., dict]:
    """Return the ``run`` function of the reproduction called ``name``."""
    if name not in REPRODUCTIONS:
        known = ", ".join(sorted(REPRODUCTIONS)) or "(none yet)"
        raise KeyError(f"unknown reproduction {name!r}; known: {known}")
    module_name, func_name = REPRODUCTIONS[name].split(":")
    return getattr(importlib.import_module(module_name), func_name)
