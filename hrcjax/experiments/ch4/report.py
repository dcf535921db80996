"""Chapter 4's result files and plots, and ``hrcjax reproduce ch4`` (Figs 4.5-4.13).

:func:`rows` turns a sweep's arrays into result rows (one per curve and K), :func:`curves`
into plotted curves (mean and s.d. over runs per label count, the random baseline), and
:func:`write_evaluation` writes one configuration's JSON/CSV and plot; ``hrcjax sweep`` writes
its evaluations with the same functions. :func:`run_config` runs every figure of
:data:`hrcjax.experiments.ch4.config.EXPERIMENTS` resumably
(:func:`hrcjax.experiments.ch4.units.run_supportive_configs`) and draws the thesis's figures.

``hrcjax reproduce ch4 [--quick] [--runs N] [--seed S] [--out DIR]`` runs :func:`run_config`
with the :class:`~hrcjax.experiments.ch4.config.Ch4RunConfig` that
:mod:`hrcjax.experiments.runner` resolves (``--runs``: runs of every figure; ``--seeds`` does
not apply, every run has its own key).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from hrcjax import __version__
from hrcjax.experiments import runner
from hrcjax.experiments.ch4.config import FIGURES, Ch4Config, Ch4RunConfig
from hrcjax.experiments.ch4.stages import calibrated_reference
from hrcjax.experiments.ch4.units import run_supportive_configs
from hrcjax.experiments.report.values import Marker, markers
from hrcjax.experiments.results import (
    config_digest,
    log,
    new_figure,
    save_figure,
    summarise,
    write_json,
    write_results,
)
from hrcjax.io.units import UnitStore
from hrcjax.sharding import default_devices

__all__ = ["Curve", "best", "curves", "log_best", "plot_curves", "rows", "run", "run_config",
           "summary", "write_evaluation"]

#: One plotted curve: (legend label, states, mean per state, s.d. per state).
Curve = tuple[str, list[int], np.ndarray, np.ndarray]

_CALIBRATED = "calibrated predictor (exact probabilities)"


def rows(cfg: Ch4Config, res: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Result rows of one configuration's sweep ``res`` (``errors`` (S, R, C), optionally
    ``errors_lenient`` and ``baseline`` (S, R)): one row per curve and K, its runs' values."""
    out = []
    for i, k in enumerate(cfg.states):
        for j, n in enumerate(cfg.label_counts):
            out.append({"curve": f"{n} labelled", "states": k, "labels": n,
                        "values": res["errors"][i, :, j]})
            if "errors_lenient" in res:
                out.append({"curve": f"{n} labelled, lenient count", "states": k, "labels": n,
                            "values": res["errors_lenient"][i, :, j]})
        if "baseline" in res:
            out.append({"curve": "random baseline", "states": k, "labels": 0,
                        "values": res["baseline"][i]})
    return out


def curves(cfg: Ch4Config, res: Mapping[str, Any], legend: str | None = None) -> list[Curve]:
    """Errors vs K, mean and s.d. over runs: one curve per label count (all named ``legend``
    when given, else ``"<n> labelled"``), and the random baseline where it was scored."""
    out = []
    for j, n in enumerate(cfg.label_counts):
        e = res["errors"][:, :, j]
        out.append((legend or f"{n} labelled", list(cfg.states), e.mean(1), e.std(1)))
    if "baseline" in res:
        out.append(("random baseline", list(cfg.states), res["baseline"].mean(1),
                    res["baseline"].std(1)))
    return out


def _calibrated_curve(cfg: Ch4Config, ref: Mapping[str, float] | None) -> list[Curve]:
    if ref is None:
        return []
    flat = np.full(len(cfg.states), ref["mean"])
    return [(_CALIBRATED, list(cfg.states), flat, np.zeros_like(flat))]


def _ylabel(cfg: Ch4Config) -> str:
    return ("errors per trajectory (FP + FN)" if cfg.rule == "threshold"
            else "errors per trajectory")


def plot_curves(path: Path, title: str, drawn: list[Curve], ylabel: str,
                thesis: Sequence[Marker] = ()) -> None:
    """Errors vs number of hidden states (equidistant K, as in the thesis), with s.d. bars;
    the calibrated reference as a dashed level; the thesis's printed values ``thesis``
    (:func:`hrcjax.experiments.report.values.markers`) as black diamonds with their s.d., or as
    dotted levels."""
    fig, ax = new_figure((6.4, 4.2))
    all_states = sorted({k for _, ks, _, _ in drawn for k in ks})
    pos = {k: i for i, k in enumerate(all_states)}
    for label, ks, mean, sd in drawn:
        if label.startswith("calibrated"):  # a reference level, not a measured curve
            ax.plot([pos[k] for k in ks], mean, ls="--", color="0.4", label=label)
            continue
        ax.errorbar([pos[k] for k in ks], mean, yerr=sd, marker="o", capsize=3, label=label)
    for m in thesis:
        if m.x is None:
            ax.axhline(m.y, ls=":", color="k", lw=1, label=m.label)
        elif m.x in pos:
            ax.errorbar([pos[m.x]], [m.y], yerr=None if m.sd is None else [m.sd], fmt="D",
                        color="k", capsize=4, zorder=5, label=m.label)
    ax.set_xticks(range(len(all_states)), [str(k) for k in all_states])
    ax.set_xlabel("number of hidden states")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    save_figure(fig, path, dpi=120)


def _bar_plot(path: Path, bars: list[tuple[str, float, float]]) -> None:
    fig, ax = new_figure((6.4, 4.2))
    names = [b[0] for b in bars]
    ax.bar(range(len(bars)), [b[1] for b in bars], yerr=[b[2] for b in bars], capsize=4,
           color=["C0", "C1", "C2", "C7"][: len(bars)])
    at = {name.split(" (")[0]: i for i, name in enumerate(names)}
    for m in markers("fig4_13"):  # the thesis's printed values beside the bars
        if m.x in at:
            ax.errorbar([at[m.x] + 0.3], [m.y], yerr=None if m.sd is None else [m.sd],
                        fmt="D", color="k", capsize=4, zorder=5, label=m.label)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    ax.set_xticks(range(len(bars)), names, fontsize=8)
    ax.set_ylabel("errors per trajectory")
    ax.set_title("Fig 4.13: SB, SB', human (thesis) and random baseline")
    ax.grid(alpha=0.3, axis="y")
    save_figure(fig, path, dpi=120)


def best(cfg: Ch4Config, res: Mapping[str, Any]) -> dict[str, Any]:
    """The lowest mean error over (K, label count): ``{"mean", "states", "labels"}``."""
    mean = res["errors"].mean(axis=1)
    i, j = np.unravel_index(np.argmin(mean), mean.shape)
    return {"mean": float(mean[i, j]), "states": cfg.states[i], "labels": cfg.label_counts[j]}


def summary(cfg: Ch4Config, res: Mapping[str, Any],
            ref: Mapping[str, float] | None) -> dict[str, Any]:
    """One configuration's summary: its grid, the mean error per (K, label count) and the
    calibrated reference."""
    return {"states": list(cfg.states), "label_counts": list(cfg.label_counts),
            "mean": res["errors"].mean(axis=1).tolist(), "calibrated_reference": ref}


def log_best(who: str, cfg: Ch4Config, res: Mapping[str, Any], extra: str = "") -> None:
    """The progress line naming a configuration's :func:`best` point."""
    b = best(cfg, res)
    log(who, f"{cfg.name}: best mean {b['mean']:.2f} errors at K={b['states']}, "
        f"{b['labels']} labelled{extra}")


def write_evaluation(out_dir: Path, cfg: Ch4Config, res: Mapping[str, Any],
                     ref: Mapping[str, float] | None, seed: int,
                     meta: Mapping[str, Any] | None = None, plot: bool = True) -> list[Path]:
    """``out_dir/<cfg.name>.json/.csv`` (the :func:`rows`, the config, the calibrated
    reference ``ref`` and ``meta``) and, with ``plot``, ``<cfg.name>.png`` (the
    :func:`curves` and the calibrated level). The files hold no timestamps, so a resumed run
    writes them byte-identical."""
    written = list(write_results(out_dir, cfg.name, rows(cfg, res),
                                 {**dataclasses.asdict(cfg), "calibrated_reference": ref,
                                  **(meta or {})}, seed, created=False))
    if plot:
        plot_curves(out_dir / f"{cfg.name}.png", cfg.title or cfg.name,
                    curves(cfg, res) + _calibrated_curve(cfg, ref), _ylabel(cfg))
        written.append(out_dir / f"{cfg.name}.png")
    return written


def run(out_dir: Path, quick: bool = False, seed: int = 0, **options: Any) -> dict[str, Any]:
    """``hrcjax reproduce ch4``: every Chapter 4 figure, result files and plots in ``out_dir``.

    Args:
        out_dir: output folder. quick: small sizes (CI smoke run). seed: master seed.
        options: :class:`~hrcjax.experiments.ch4.config.Ch4RunConfig` fields (``runs``,
            ``devices``, ``profile``, ``fresh``), validated before any work
            (:func:`hrcjax.experiments.runner.resolve`).

    Returns:
        A summary ``{config name: {"states": [...], "mean": [[...]]}}``.
    """
    return runner.run("ch4", out_dir, quick, seed, **options)


def run_config(out_dir: Path, run_cfg: Ch4RunConfig, seed: int = 0) -> dict[str, Any]:
    """The work of :func:`run` for a resolved, validated ``run_cfg``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = run_cfg.figures()
    digest = config_digest({"ch4": [dataclasses.asdict(c) for c in figures.values()],
                            "seed": seed, "hrcjax": __version__})
    store = UnitStore(out_dir, digest, fresh=run_cfg.fresh,
                      meta={"reproduce": "ch4", "profile": run_cfg.profile, "seed": seed})
    t0 = time.perf_counter()
    devices = run_cfg.devices if run_cfg.devices is not None else default_devices()
    # The calibrated references (host-side enumeration, a few s) are computed beside the
    # sweeps, which mostly wait for XLA compilations.
    with ThreadPoolExecutor(max_workers=1) as pool:
        refs = pool.submit(lambda: {n: calibrated_reference(c) for n, c in figures.items()})
        swept = run_supportive_configs(list(figures.values()), seed, store, devices=devices)
        refs = refs.result()
    summaries: dict[str, Any] = {}
    for name, cfg in figures.items():
        res, ref = swept[name], refs[name]
        write_evaluation(out_dir, cfg, res, ref, seed, plot=False)
        summaries[name] = summary(cfg, res, ref)
        log_best("ch4", cfg, res)
    log("ch4", f"all figures in {time.perf_counter() - t0:.1f} s (units already in "
        f"{store.root} are not recomputed)")
    for fig, members in FIGURES.items():
        drawn: list[Curve] = []
        for name, legend in members:
            drawn += curves(figures[name], swept[name], legend)
        first = figures[members[0][0]]
        drawn += _calibrated_curve(first, refs[members[0][0]])
        plot_curves(out_dir / f"{fig}.png", first.title, drawn, _ylabel(first), markers(fig))
    _fig4_13(out_dir, figures, swept)
    return summaries


def _fig4_13(out_dir: Path, figures: Mapping[str, Ch4Config],
             swept: Mapping[str, Mapping[str, Any]]) -> None:
    """Fig 4.13: SB and SB' at the chosen model (K = 128, 5 labels), the thesis's human level,
    and the random baseline."""
    cfg12, res12 = figures["fig4_12"], swept["fig4_12"]
    cfg13, res13 = figures["fig4_13_sbprime"], swept["fig4_13_sbprime"]
    k_idx = cfg12.states.index(128) if 128 in cfg12.states else len(cfg12.states) - 1
    l_idx = cfg12.label_counts.index(5) if 5 in cfg12.label_counts else 0
    sb = summarise(res12["errors"][k_idx, :, l_idx])
    sbp = summarise(res13["errors"][-1, :, 0])
    rnd = summarise(res12["baseline"][k_idx])
    bars = [(f"SB (K={cfg12.states[k_idx]})", sb["mean"], sb["sd"]),
            (f"SB' (K={cfg13.states[-1]})", sbp["mean"], sbp["sd"]),
            ("human (thesis)", 0.97, 1.12), ("random baseline", rnd["mean"], rnd["sd"])]
    _bar_plot(out_dir / "fig4_13.png", bars)
    write_json(out_dir / "fig4_13.json",
               {"bars": [{"name": b[0], "mean": b[1], "sd": b[2]} for b in bars],
                "note": "human level is the thesis's measured value (user study), not simulated"})
