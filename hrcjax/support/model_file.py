"""One file for a fitted supportive-behaviour model (thesis Secs 4.1.3-4.1.4).

:func:`save_model` writes a :class:`~hrcjax.support.model.SupportModel` (HMM, Eq 4.1 sums,
names, task, decision rule, threshold, ``dt``, fit settings and objective trace, hrcjax
version) to one file, atomically (the whole file is built in memory, then written to a
temporary file beside the target and renamed, :func:`hrcjax.io.atomic.atomic_write`), and
:func:`load_model` reads it back exactly: the arrays bit for bit, every metadata field equal.

The format (``docs/model_file.md``, format version :data:`MODEL_FORMAT_VERSION`) is a ZIP
archive that ``numpy.load`` also opens (an NPZ): one ``metadata.json`` member (UTF-8 JSON)
and one ``.npy`` member per array, little-endian floats. A reader refuses, with a
:class:`ModelFileError` naming the file, a newer format version, a file that is not such an
archive or is truncated or corrupt (the ZIP's CRC-32 checks every member), a missing key or
array, and arrays whose shapes disagree with each other or with the names.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from hrcjax.hmm import checks
from hrcjax.hmm.bernoulli import BernoulliHMMParams
from hrcjax.io import npz
from hrcjax.io.atomic import atomic_write
from hrcjax.io.documents import DocumentError, parse_json
from hrcjax.support.model import RULES, SupportModel, check_model

__all__ = ["MODEL_FORMAT_VERSION", "FORMAT_NAME", "ModelFileError", "save_model", "load_model"]

#: The format version this hrcjax writes; it reads every version up to this one.
MODEL_FORMAT_VERSION = 1
#: The ``format`` entry of ``metadata.json``.
FORMAT_NAME = "hrcjax-support-model"

_META = "metadata.json"
#: array name -> member file, in the order they are written.
_ARRAYS = {
    "hmm_initial": "hmm_initial.npy",
    "hmm_transition": "hmm_transition.npy",
    "hmm_emission": "hmm_emission.npy",
    "preference_num": "preference_num.npy",
    "preference_den": "preference_den.npy",
    "log_likelihood_trace": "log_likelihood_trace.npy",
}
#: The dtypes of the array members (docs/model_file.md): little-endian float32 or float64.
DTYPES = ("<f4", "<f8")
_META_BYTES = 16 * 2**20  # metadata.json: names and settings, far below this
_META_DEPTH = 16  # metadata.json's nesting: fit_settings values are (nested) lists
_KEYS = ("format", "format_version", "hrcjax_version", "task_name", "feature_names",
         "behaviour_names", "rule", "threshold", "dt", "start_row", "fit_settings", "arrays")


class ModelFileError(ValueError):
    """A model file that cannot be read (the message names the file and the problem)."""


def _to_json(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_to_json(v) for v in value]
    return value


def _from_json(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_from_json(v) for v in value)
    return value


def _model_arrays(model: SupportModel) -> dict[str, np.ndarray]:
    h = model.hmm
    raw = {
        "hmm_initial": h.initial, "hmm_transition": h.transition, "hmm_emission": h.emission,
        "preference_num": model.preference_num, "preference_den": model.preference_den,
        "log_likelihood_trace": model.log_likelihood_trace,
    }
    out = {}
    for name, x in raw.items():
        a = np.asarray(x)
        if a.dtype not in (np.float32, np.float64):
            raise ValueError(f"model array {name} must be float32 or float64, got {a.dtype}")
        out[name] = a.astype(a.dtype.newbyteorder("<"), copy=False)
    return out


def save_model(path: str | os.PathLike[str], model: SupportModel) -> None:
    """Writes ``model`` to ``path`` (format :data:`MODEL_FORMAT_VERSION`), atomically.

    Args:
        path: the file (conventionally ``*.npz``); its folder must exist. An existing file is
            replaced only once the new one is complete.
        model: a concrete :class:`~hrcjax.support.model.SupportModel`.

    Raises:
        ValueError: an inconsistent model or settings that JSON cannot hold; nothing is
            written then.
    """
    check_model(model)
    arrays = _model_arrays(model)
    meta = {
        "format": FORMAT_NAME,
        "format_version": MODEL_FORMAT_VERSION,
        "hrcjax_version": model.version,
        "task_name": model.task_name,
        "feature_names": list(model.feature_names),
        "behaviour_names": list(model.behaviour_names),
        "rule": model.rule,
        "threshold": model.threshold,
        "dt": model.dt,
        "start_row": model.start_row,
        "fit_settings": [[k, _to_json(v)] for k, v in model.fit_settings],
        "arrays": {n: {"file": _ARRAYS[n], "shape": list(a.shape), "dtype": a.dtype.str}
                   for n, a in arrays.items()},
    }
    try:
        text = json.dumps(meta, indent=1, ensure_ascii=False)
    except (TypeError, ValueError) as e:
        raise ValueError(f"model metadata cannot be written as JSON: {e}") from None
    back = tuple((k, _from_json(v)) for k, v in json.loads(text)["fit_settings"])
    if back != tuple(model.fit_settings):
        raise ValueError("model.fit_settings do not round-trip through JSON (use None, bool, "
                         "int, float, str or tuples of them)")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        z.writestr(_META, text.encode("utf-8"))
        for name, a in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, a, allow_pickle=False)
            z.writestr(_ARRAYS[name], member.getvalue())
    atomic_write(path, buf.getvalue())


def _fail(path: Path, msg: str) -> ModelFileError:
    return ModelFileError(f"{path}: {msg}")


def _read_meta(path: Path, z: zipfile.ZipFile) -> dict[str, Any]:
    try:
        info = z.getinfo(_META)
    except KeyError:
        raise _fail(path, f"not an hrcjax model file: no {_META} member") from None
    if info.file_size > _META_BYTES:
        raise _fail(path, f"{_META} declares {info.file_size} bytes, more than the "
                          f"{_META_BYTES} a model's metadata may have")
    try:
        raw = z.read(info)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, zlib.error,
            NotImplementedError) as e:
        raise _fail(path, f"{_META} is corrupt ({e})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise _fail(path, f"{_META} is not UTF-8 text (corrupt file)") from None
    try:
        meta = parse_json(text, f"{path}: {_META}", max_depth=_META_DEPTH)
    except DocumentError as e:
        raise ModelFileError(str(e)) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise _fail(path, f"not an hrcjax model file ({_META} has no format "
                          f"{FORMAT_NAME!r})")
    version = meta.get("format_version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise _fail(path, f"format_version must be an integer >= 1, got {version!r}")
    if version > MODEL_FORMAT_VERSION:
        raise _fail(path, f"model file format version {version} is newer than this hrcjax "
                          f"reads (up to {MODEL_FORMAT_VERSION}); it was written by hrcjax "
                          f"{meta.get('hrcjax_version')!r}: upgrade hrcjax to load it")
    missing = [k for k in _KEYS if k not in meta]
    if missing:
        raise _fail(path, f"{_META} is missing key(s) {', '.join(map(repr, missing))}")
    return meta


def _check_meta_types(path: Path, meta: dict[str, Any]) -> None:
    for key in ("feature_names", "behaviour_names"):
        v = meta[key]
        if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
            raise _fail(path, f"{key} must be a list of strings")
        if len(set(v)) != len(v):
            raise _fail(path, f"{key} must be unique")
    for key in ("task_name", "hrcjax_version"):
        if not isinstance(meta[key], str):
            raise _fail(path, f"{key} must be a string, got {meta[key]!r}")
    if meta["rule"] not in RULES:
        raise _fail(path, f"rule must be 'single' or 'threshold', got {meta['rule']!r}")
    thr = meta["threshold"]
    if isinstance(thr, bool) or not isinstance(thr, int | float) or not 0 <= thr <= 1:
        raise _fail(path, f"threshold must be a number in [0, 1], got {thr!r}")
    dt = meta["dt"]
    if isinstance(dt, bool) or not isinstance(dt, int) or dt < 0:
        raise _fail(path, f"dt must be an integer >= 0, got {dt!r}")
    if not isinstance(meta["start_row"], bool):
        raise _fail(path, f"start_row must be true or false, got {meta['start_row']!r}")
    fs = meta["fit_settings"]
    if not isinstance(fs, list) or not all(
            isinstance(p, list) and len(p) == 2 and isinstance(p[0], str) for p in fs):
        raise _fail(path, "fit_settings must be a list of [name, value] pairs")
    if not isinstance(meta["arrays"], dict):
        raise _fail(path, "arrays must be an object")


def _read_arrays(path: Path, z: zipfile.ZipFile, meta: dict[str, Any]) -> dict[str, np.ndarray]:
    names = set(z.namelist())
    out = {}

    def fail(msg: str) -> ModelFileError:
        return _fail(path, msg)

    for name, member in _ARRAYS.items():
        if member not in names:
            raise _fail(path, f"missing array {name!r} (member {member})")
        declared = meta["arrays"].get(name)
        shape = declared.get("shape") if isinstance(declared, dict) else None
        label = f"array {name!r}"
        # The header first: dtype and shape are checked before the member is inflated.
        head, dtype, _ = npz.member_header(z, z.getinfo(member), label, fail, DTYPES)
        if list(head) != shape:
            raise _fail(path, f"array {name!r} has shape {head} but {_META} declares {shape}")
        kind = declared.get("dtype") if isinstance(declared, dict) else None
        if kind != dtype.str:
            raise _fail(path, f"array {name!r} has dtype {dtype.str} but {_META} declares "
                              f"{kind!r}")
        a = npz.read_member_array(z, member, label, fail, DTYPES)
        out[name] = a.astype(a.dtype.newbyteorder("="), copy=False)
    return out


def _check_shapes(path: Path, a: dict[str, np.ndarray], d: int, b: int) -> None:
    init, trans, em = a["hmm_initial"], a["hmm_transition"], a["hmm_emission"]
    if init.ndim != 1 or init.shape[0] < 1:
        raise _fail(path, f"hmm_initial must have shape (K,), got {init.shape}")
    k = init.shape[0]
    want = {"hmm_transition": (k, k), "hmm_emission": (k, d), "preference_num": (k, b),
            "preference_den": (k,)}
    why = {"hmm_emission": f"K = {k} states, D = {d} feature_names",
           "preference_num": f"K = {k} states, B = {b} behaviour_names"}
    for name, shape in want.items():
        if a[name].shape != shape:
            raise _fail(path, f"array {name!r} has shape {a[name].shape}, expected {shape} ("
                              f"{why.get(name, f'K = {k} states from hmm_initial')})")
    if a["log_likelihood_trace"].ndim != 1:
        raise _fail(path, "log_likelihood_trace must be one-dimensional")
    try:
        checks.check_markov(init, trans)
        checks.check_matrix(em, "hmm_emission", k, d, probabilities=True)
    except ValueError as e:
        raise _fail(path, f"invalid HMM parameters: {e}") from None
    for name in ("preference_num", "preference_den"):
        x = a[name]
        if not np.all(np.isfinite(x)) or np.any(x < 0):
            raise _fail(path, f"array {name!r} must hold finite sums >= 0")
    num, den = a["preference_num"], a["preference_den"]
    # Eq 4.1: num[k, j] sums P(H = k) over the labelled steps where behaviour j is on, den[k]
    # over all labelled steps, so num <= den (up to float rounding).
    over = num > den[:, None] * (1 + 1e-5) + 1e-6
    if over.any():
        k, j = (int(i) for i in np.argwhere(over)[0])
        raise _fail(path, f"array 'preference_num' index [{k}, {j}] is {float(num[k, j]):.6g}, "
                          f"more than preference_den[{k}] = {float(den[k]):.6g}; the Eq 4.1 "
                          "sums need num <= den (a probability above 1 otherwise)")


def load_model(path: str | os.PathLike[str]) -> SupportModel:
    """Reads a model written by :func:`save_model` (any format version up to the current one).

    Args:
        path: the file.

    Returns:
        The :class:`~hrcjax.support.model.SupportModel`, arrays bit-identical to the saved ones
        (float64 arrays need ``jax.enable_x64`` to stay float64), metadata equal.

    Raises:
        FileNotFoundError: no such file.
        ModelFileError: (a ``ValueError``) naming the file and the problem: not a model file,
            truncated or corrupt, a newer format version, a missing key or array, bad values,
            or shapes that disagree.
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such model file")
    try:
        with zipfile.ZipFile(p) as z:
            meta = _read_meta(p, z)
            _check_meta_types(p, meta)
            arrays = _read_arrays(p, z, meta)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, zlib.error) as e:
        raise _fail(p, f"not an hrcjax model file, or truncated / corrupt ({e})") from None
    except IsADirectoryError:
        raise _fail(p, "is a folder, expected a model file") from None
    features, behaviours = tuple(meta["feature_names"]), tuple(meta["behaviour_names"])
    _check_shapes(p, arrays, len(features), len(behaviours))
    j = {k: jnp.asarray(v) for k, v in arrays.items()}
    return SupportModel(
        hmm=BernoulliHMMParams(j["hmm_initial"], j["hmm_transition"], j["hmm_emission"]),
        preference_num=j["preference_num"],
        preference_den=j["preference_den"],
        log_likelihood_trace=j["log_likelihood_trace"],
        feature_names=features,
        behaviour_names=behaviours,
        task_name=meta["task_name"],
        rule=meta["rule"],
        threshold=float(meta["threshold"]),
        dt=meta["dt"],
        start_row=meta["start_row"],
        fit_settings=tuple((k, _from_json(v)) for k, v in meta["fit_settings"]),
        version=meta["hrcjax_version"],
    )
