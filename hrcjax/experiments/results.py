"""Result files of the reproductions (thesis Ch 3-5, App A): JSON and CSV with provenance,
and the helpers every reproduction shares (progress lines, plots).

Every reproduction writes, per figure, ``NAME.json`` (configuration, seed, package versions,
and for every curve point the mean, standard deviation, 95% interval and every run's value) and
``NAME.csv`` (one row per curve point, the same summary columns), plus progress lines on stderr
(:func:`log`, :func:`progress`). Plots are drawn on a :func:`new_figure` (matplotlib's
object-oriented API, no global pyplot state) and written with :func:`save_figure`.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import platform
import sys
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from hrcjax import __version__
from hrcjax.io.atomic import atomic_open, atomic_write

__all__ = ["config_digest", "log", "new_figure", "package_versions", "progress", "save_figure",
           "summarise", "write_json", "write_results"]

T = TypeVar("T")

_PACKAGES = ("hrcjax", "jax", "jaxlib", "flax", "optax", "chex", "numpy", "distrax", "scipy",
             "matplotlib")


def package_versions() -> dict[str, str]:
    """Versions of Python and the packages results depend on (hrcjax's own from
    ``hrcjax.__version__`` when it is not installed as a distribution)."""
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            if name == "hrcjax":
                out[name] = __version__
            else:
                out[name] = "not installed"
    return out


def config_digest(doc: Any) -> str:
    """sha256 of a canonical JSON of ``doc`` (sorted keys; non-JSON values by ``str``): the
    identity of a run's configuration in its unit cache."""
    text = json.dumps(doc, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def log(experiment: str, msg: str) -> None:
    """A progress line ``[experiment] msg`` on stderr."""
    print(f"[{experiment}] {msg}", file=sys.stderr, flush=True)


def write_json(path: str | Path, doc: Any, indent: int = 2) -> Path:
    """Writes ``doc`` as JSON (numpy scalars and other non-JSON values via ``str``), atomically."""
    path = Path(path)
    atomic_write(path, json.dumps(doc, indent=indent, default=_json_default) + "\n")
    return path


def _json_default(v: Any) -> Any:
    if isinstance(v, (np.generic, np.ndarray)):
        return _plain(v)
    return str(v)


def new_figure(figsize: tuple[float, float] = (6.4, 4.2), rows: int = 1, cols: int = 1,
               **subplot_kw: Any) -> tuple[Any, Any]:
    """A matplotlib ``Figure`` (Agg canvas, no pyplot state) and its axes (one ``Axes`` for
    1 x 1, else the array of ``Figure.subplots``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, cols, **subplot_kw)


def save_figure(fig: Any, path: str | Path, dpi: int = 120) -> Path:
    """``tight_layout``, then writes ``fig`` to ``path`` atomically (format by its ending)."""
    fig.tight_layout()
    with atomic_open(path, "wb") as f:
        fig.savefig(f, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png")
    return Path(path)


def summarise(values: Sequence[float] | np.ndarray) -> dict[str, Any]:
    """Mean, s.d. (ddof=0, as the thesis's error bars), 95% t-interval and the values."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    n = v.size
    mean = float(v.mean()) if n else math.nan
    sd = float(v.std()) if n else math.nan
    if n > 1:
        from scipy import stats

        half = float(stats.t.ppf(0.975, n - 1) * v.std(ddof=1) / math.sqrt(n))
    else:
        half = math.nan
    return {"mean": mean, "sd": sd, "ci95_low": mean - half, "ci95_high": mean + half, "n": n,
            "values": [float(x) for x in v]}


def write_results(
    out_dir: str | Path,
    name: str,
    rows: Iterable[Mapping[str, Any]],
    config: Mapping[str, Any],
    seed: int,
    summary: Mapping[str, Any] | None = None,
    *,
    created: bool = True,
) -> tuple[Path, Path]:
    """Writes ``out_dir/name.json`` and ``out_dir/name.csv`` (each atomically).

    Args:
        rows: one mapping per curve point: its coordinates (e.g. ``{"labels": 5, "states":
            128}``) plus a ``"values"`` array of every run's value; the summary is added here.
        config: the experiment's configuration (sizes, hyperparameters).
        seed: the master seed.
        summary: an optional ``summary`` block for the JSON file (e.g. Fig 5.2's order).
        created: record the creation time (False: the files depend on the results only, so
            a resumed sweep writes byte-identical files).

    Returns:
        The two paths.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    points = []
    for row in rows:
        coords = {k: _plain(v) for k, v in row.items() if k != "values"}
        points.append({**coords, **summarise(row["values"])})
    doc = {
        "name": name,
        "seed": seed,
        "config": {k: _plain(v) for k, v in config.items()},
        "versions": package_versions(),
        **({"created": time.strftime("%Y-%m-%dT%H:%M:%S%z")} if created else {}),
        "points": points,
    }
    if summary is not None:
        doc["summary"] = _plain_tree(summary)
    json_path = out_dir / f"{name}.json"
    atomic_write(json_path, json.dumps(doc, indent=2) + "\n")
    csv_path = out_dir / f"{name}.csv"
    with atomic_open(csv_path, "w", newline="") as f:
        if points:
            w = csv.DictWriter(f, fieldnames=[k for k in points[0] if k != "values"],
                               extrasaction="ignore")
            w.writeheader()
            w.writerows(points)
    return json_path, csv_path


def _plain_tree(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {k: _plain_tree(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain_tree(x) for x in v]
    return _plain(v)


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple):
        return list(v)
    return v


def progress(items: Iterable[T], desc: str, total: int | None = None) -> Iterator[T]:
    """Yields ``items``, printing ``desc [i/n] elapsed`` lines on stderr (a plain progress bar
    that stays readable in CI logs)."""
    seq = list(items) if total is None else items
    n = len(seq) if total is None else total  # type: ignore[arg-type]
    start = time.perf_counter()
    for i, item in enumerate(seq, 1):
        yield item
        print(f"  {desc} [{i}/{n}] {time.perf_counter() - start:.1f} s", file=sys.stderr,
              flush=True)
