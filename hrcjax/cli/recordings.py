"""Your own task and recordings (thesis Ch 4; file formats in ``docs/file_formats.md``):
``hrcjax simulate``, ``fit``, ``predict`` and ``score``.

The commands read and check every input before anything is written, then call the library
(:func:`hrcjax.tasks.datasets.make_dataset`, :func:`hrcjax.support.fitting.fit_from_recordings`,
:func:`hrcjax.support.model.model_predictions`, :func:`hrcjax.support.fitting.score_recordings`)
and print or write the result. JAX and the engine are imported inside the commands, so that
``hrcjax --help`` starts fast.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import re
import sys
from pathlib import Path
from typing import Any

__all__ = ["cmd_fit", "cmd_predict", "cmd_score", "cmd_simulate"]


def _label_preferences(name: str, task: Any, what: str = "--preferences") -> Any:
    """A label preference set (not a Ch 5 joint one) that fits ``task``'s leaves."""
    from hrcjax.tasks import get_preferences
    from hrcjax.tasks.preference_sets import PreferenceSet, compile_preferences

    prefs = get_preferences(name)
    if not isinstance(prefs, PreferenceSet):
        raise ValueError(f"{what}: {prefs.name!r} is a (robot, human) pair set of Ch 5; "
                         "supportive-behaviour labels need a preference set of kind 'labels'")
    compile_preferences(prefs, task)  # raises when it names leaves the task lacks
    return prefs


def _default_prefs(args: argparse.Namespace, task: Any) -> str | None:
    from hrcjax.tasks import DEFAULT_PREFERENCES

    return args.preferences or DEFAULT_PREFERENCES.get(task.name)


def _check_out_file(path: str, what: str) -> Path:
    out = Path(path)
    if out.is_dir():
        raise ValueError(f"{what}: {out} is a folder, expected a file name")
    if not out.parent.is_dir():
        raise ValueError(f"{what}: folder {out.parent} does not exist")
    return out


def cmd_simulate(args: argparse.Namespace) -> int:
    """``hrcjax simulate``: recordings (signature or object observations), labels and leaves of
    a task (:func:`hrcjax.tasks.datasets.make_dataset`), the recorded steps 1..T."""
    import jax
    import numpy as np

    from hrcjax.io.limits import check_size
    from hrcjax.io.recordings import write_labels, write_leaves, write_recordings
    from hrcjax.tasks import get_task
    from hrcjax.tasks.datasets import make_dataset
    from hrcjax.tasks.observations import object_feature_names, object_model

    task = get_task(args.task)
    pref_name = _default_prefs(args, task)
    if pref_name is None:
        raise ValueError(f"--preferences is needed: task {task.name!r} has no default set")
    prefs = _label_preferences(pref_name, task)
    if args.n < 1:
        raise ValueError(f"-n must be >= 1, got {args.n}")
    labelled = args.n if args.labelled is None else args.labelled
    if not 0 <= labelled <= args.n:
        raise ValueError(f"--labelled must lie in 0..{args.n}, got {labelled}")
    if args.features < 1:
        raise ValueError(f"--features must be >= 1, got {args.features}")
    if args.observation == "objects":
        names = object_feature_names(object_model(task))
    else:
        names = [f"feature_{j + 1}" for j in range(args.features)]
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} exists and is not a folder")
    steps = task.max_length + 1
    # obs, labels, leaves and mask of the dataset, and their host copies
    check_size(2 * 4 * args.n * steps * (len(names) + prefs.num_behaviours + 2),
               f"-n {args.n}: {args.n} recordings of up to {steps} steps x {len(names)} "
               f"features and {prefs.num_behaviours} behaviours")
    ds = make_dataset(jax.random.key(args.seed), task, args.observation, args.n, prefs,
                      signature_key=jax.random.key(args.signature_seed),
                      num_features=args.features)
    # The files hold the recorded steps 1..T: the dataset's row 0 ("before the task") is not
    # recorded by any sensor (the model adds it back, SupportModel.start_row).
    obs = np.asarray(ds.obs)[:, 1:]
    labels = np.asarray(ds.labels)[:, 1:]
    mask = np.asarray(ds.mask)[:, 1:]
    leaves = np.asarray(ds.leaves)
    ids = [str(i) for i in range(args.n)]
    files = {"obs": out / f"obs.{args.format}", "labels": out / "labels.csv",
             "leaves": out / "leaves.csv"}
    existed = {k: f.exists() for k, f in files.items()}
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        write_recordings(files["obs"], obs, mask, feature_names=names, ids=ids)
        if labelled:
            write_labels(files["labels"], labels, mask, prefs.behaviours, ids=ids,
                         labelled=np.arange(args.n) < labelled)
        write_leaves(files["leaves"], leaves, mask, task.leaf_names, ids=ids)
    except BaseException:
        for k, f in files.items():
            if not existed[k]:
                f.unlink(missing_ok=True)
        if made and not any(out.iterdir()):
            out.rmdir()
        raise
    print(f"wrote {files['obs']} ({args.n} recordings, up to {obs.shape[1]} steps, "
          f"{obs.shape[2]} features)")
    if labelled:
        print(f"wrote {files['labels']} ({labelled} labelled recordings, preference set "
              f"{prefs.name!r}, {prefs.num_behaviours} behaviours)")
    print(f"wrote {files['leaves']} (the leaf of every step, task {task.name!r})")
    return 0


def cmd_fit(args: argparse.Namespace) -> int:
    """``hrcjax fit``: fits the model (:func:`hrcjax.support.fitting.fit_from_recordings`),
    saves it, and prints the state selection (``--states auto``) and the fit."""
    import jax
    import numpy as np

    from hrcjax.hmm.checks import check_fit_memory
    from hrcjax.hmm.selection import DEFAULT_CANDIDATES
    from hrcjax.io.recordings import read_labels, read_recordings
    from hrcjax.support.fitting import fit_from_recordings
    from hrcjax.support.model_file import save_model
    from hrcjax.tasks import get_task

    task = get_task(args.task)
    out = _check_out_file(args.out, "--out")
    rec = read_recordings(args.obs)
    labels = prefs = None
    if args.labels is not None:
        pref_name = _default_prefs(args, task)
        if pref_name is None:
            raise ValueError("--labels needs --preferences (the behaviour names)")
        prefs = _label_preferences(pref_name, task)
        labels = read_labels(args.labels, rec, prefs.behaviours)
    elif args.preferences is not None:
        prefs = _label_preferences(args.preferences, task)
    candidates = None
    if args.states == "auto":
        num_states: int | str = "auto"
        if args.candidates is not None:
            candidates = _int_list(args.candidates, "--candidates")
    else:
        num_states = _positive_int(args.states, "--states")
    # Refused before anything is allocated: the largest K tried, with its memory and the limit.
    if num_states == "auto":
        largest, option = max(candidates or DEFAULT_CANDIDATES), "--candidates (largest)"
    else:
        largest, option = num_states, "--states"
    check_fit_memory(largest, rec.num_recordings, rec.obs.shape[1] + 1, rec.num_features,
                     args.restarts, what=option)
    fit = fit_from_recordings(
        jax.random.key(args.seed), rec, num_states, labels=labels,
        behaviour_names=None if prefs is None else prefs.behaviours, task_name=task.name,
        candidates=candidates, num_folds=args.folds, method=args.method,
        num_restarts=args.restarts, num_iters=args.iters, tol=args.tol, rule=args.rule,
        threshold=args.threshold, dt=args.dt,
    )
    sel, model = fit.selection, fit.model
    if sel is not None:
        print("held-out log-likelihood per step: " + ", ".join(
            f"K={int(k)}: {float(v):.4f}" for k, v in zip(sel.candidates,
                                                           sel.heldout_ll_per_step, strict=True)))
        print(f"chose K = {int(sel.choice)} (BIC would choose {int(sel.choice_bic)})")
    save_model(out, model)
    trace = [float(v) for v in np.asarray(model.log_likelihood_trace) if v == v]  # host copy
    what = (f"{int(labels.labelled.sum())} labelled recordings" if labels is not None
            else "no labels")
    print(f"fitted K = {model.num_states} states on {rec.num_recordings} recordings "
          f"({what}); final log-likelihood {trace[-1] if trace else float('nan'):.4f}")
    print(f"wrote {out}")
    return 0


def _positive_int(text: str, what: str) -> int:
    if not re.fullmatch(r"-?[0-9]+", text.strip()):  # ASCII digits: int() reads '٣' as 3
        raise ValueError(f"{what} must be a positive integer or 'auto', got {text!r}")
    try:
        v = int(text)
    except ValueError:
        raise ValueError(f"{what} must be a positive integer or 'auto', got {text!r}") from None
    if v < 1:
        raise ValueError(f"{what} must be >= 1, got {v}")
    return v


def _int_list(text: str, what: str) -> tuple[int, ...]:
    parts = [x.strip() for x in text.split(",")]
    if not all(re.fullmatch(r"[0-9]+", x) for x in parts):
        raise ValueError(f"{what} must be comma-separated integers >= 1, got {text!r}")
    vals = tuple(int(x) for x in parts)
    if min(vals) < 1:
        raise ValueError(f"{what} must be comma-separated integers >= 1, got {text!r}")
    return vals


def _model_and_recordings(args: argparse.Namespace) -> tuple[Any, Any]:
    from hrcjax.io.recordings import read_recordings
    from hrcjax.support.model_file import load_model

    model = load_model(args.model)
    rec = read_recordings(args.obs, feature_names=model.feature_names)
    return model, rec


def _dt(args: argparse.Namespace, model: Any, rec: Any) -> int:
    """``--dt``, else the model's: at most the longest recording's number of steps (a larger
    anticipation predicts nothing), naming the option or the model file it came from."""
    dt = model.dt if args.dt is None else args.dt
    what = f"--dt {dt}" if args.dt is not None else f"{args.model}: the model's dt {dt}"
    if dt < 0:
        raise ValueError(f"{what} must be >= 0")
    longest = int(rec.obs.shape[1])
    if dt > longest:
        raise ValueError(f"{what} is beyond the longest recording of {args.obs} ({longest} "
                         "steps): nothing would be predicted (give a smaller --dt)")
    return dt


def cmd_predict(args: argparse.Namespace) -> int:
    """``hrcjax predict``: the behaviours and probabilities the model predicts at every step
    of every recording (:func:`hrcjax.support.model.model_predictions`), as CSV or JSON."""
    import numpy as np

    from hrcjax.io.atomic import atomic_write
    from hrcjax.support import online
    from hrcjax.support.model import model_predictions, predicted_steps

    out = None if args.out is None else _check_out_file(args.out, "--out")
    model, rec = _model_and_recordings(args)
    if not model.labelled:
        raise ValueError(f"{args.model}: the model has no labelled recordings, so it predicts "
                         "no behaviours (fit it with --labels)")
    dt = _dt(args, model, rec)
    probs = np.asarray(model_predictions(model, rec.obs, rec.mask, dt))
    chosen = np.asarray(online.decide(model, probs))
    rows = np.asarray(predicted_steps(rec.mask, dt))
    names = model.behaviour_names
    nn, tt = np.nonzero(rows)
    if args.format == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["recording", "step", "predicted", *names])
        for i, t in zip(nn.tolist(), tt.tolist(), strict=True):
            picked = "; ".join(b for b, c in zip(names, chosen[i, t], strict=True) if c)
            w.writerow([rec.ids[i], t + 1, picked, *(f"{p:.6f}" for p in probs[i, t])])
        text = buf.getvalue()
    else:
        per: dict[int, list[dict[str, Any]]] = {}
        for i, t in zip(nn.tolist(), tt.tolist(), strict=True):
            per.setdefault(i, []).append({
                "step": t + 1,
                "predicted": [b for b, c in zip(names, chosen[i, t], strict=True) if c],
                "probabilities": {b: round(float(p), 6) for b, p in zip(names, probs[i, t],
                                                                       strict=True)},
            })
        doc = {"model": str(args.model), "obs": str(args.obs), "dt": dt, "rule": model.rule,
               "threshold": model.threshold, "behaviours": list(names),
               "recordings": [{"recording": rec.ids[i], "steps": per.get(i, [])}
                              for i in range(rec.num_recordings)]}
        text = json.dumps(doc, indent=1) + "\n"
    if out is None:
        sys.stdout.write(text)
    else:
        atomic_write(out, text)
        print(f"wrote {out}")
    return 0


def cmd_score(args: argparse.Namespace) -> int:
    """``hrcjax score``: reads the model, recordings, labels (and leaves), scores them
    (:func:`hrcjax.support.fitting.score_recordings`) and prints text or JSON."""
    from hrcjax.io.recordings import read_labels
    from hrcjax.support.fitting import score_recordings
    from hrcjax.tasks import get_task
    from hrcjax.tasks.recorded_leaves import read_leaves

    model, rec = _model_and_recordings(args)
    if not model.labelled:
        raise ValueError(f"{args.model}: the model has no labelled recordings, so there is "
                         "nothing to score (fit it with --labels)")
    labels = read_labels(args.labels, rec, model.behaviour_names)
    task = prefs = leaves = None
    if args.leaves is not None:
        try:
            task = get_task(args.task or model.task_name)
        except KeyError:
            raise ValueError(f"--leaves needs --task: the model's task {model.task_name!r} is "
                             "not built in") from None
        pref_name = _default_prefs(args, task)
        if pref_name is None:
            raise ValueError("--leaves needs --preferences (the labels of the other leaves "
                             "the task allows at a step)")
        prefs = _label_preferences(pref_name, task)
        if tuple(prefs.behaviours) != tuple(model.behaviour_names):
            raise ValueError(f"--preferences {prefs.name!r} has behaviours "
                             f"{list(prefs.behaviours)}, the model {list(model.behaviour_names)}")
        leaves = read_leaves(args.leaves, rec, task)
    dt = _dt(args, model, rec)
    score = score_recordings(model, rec, labels, dt=dt, leaves=leaves, task=task,
                             preferences=prefs)
    result: dict[str, Any] = {"model": str(args.model), "obs": str(args.obs),
                              "labels": str(args.labels), **score.as_dict()}
    if args.format == "json":
        print(json.dumps(result, indent=1))
        return 0
    print(f"model {args.model}: rule {model.rule}, dt {dt}; {score.labelled_recordings} "
          f"labelled of {rec.num_recordings} recordings")
    for mode in score.errors:
        r = result[mode]
        print(f"{mode:<9} errors: {r['errors']:g} over {r['scored_steps']} scored steps "
              f"({r['errors_per_recording']:.3f} per labelled recording)")
    if "strict_at_determined_steps" in result:
        r = result["strict_at_determined_steps"]
        print(f"strict errors at determined steps: {r['errors']:g} over {r['scored_steps']}")
    r = result["log_likelihood"]
    print(f"log-likelihood: {r['total']:.4f} ({r['per_step']:.4f} per step, {r['steps']} steps)")
    return 0
