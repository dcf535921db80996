"""Reading NPZ archives (ZIP files of ``.npy`` members) without trusting their headers: the
recordings files (:mod:`hrcjax.io.observation_readers`) and the model file
(:mod:`hrcjax.support.model_file`). Infrastructure; it implements no thesis section.

Each member's declared size (the ZIP directory) and ``.npy`` header (dtype, shape) are checked
before anything is inflated or allocated: the dtype must be one the caller allows (never an
object array: no pickles), the declared shape must fit the bytes the member holds and
:func:`hrcjax.io.limits.check_size`'s limit, and the member must pass its CRC-32 check.
Problems raise the caller's error type, through the ``fail`` function it passes.
"""

from __future__ import annotations

import io
import math
import zipfile
import zlib
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from hrcjax.io.limits import SizeLimitError, check_size, format_bytes

__all__ = ["open_archive", "read_member_array", "member_header"]

Fail = Callable[[str], Exception]


def open_archive(path: Path, fail: Fail, what: str = "an NPZ file") -> zipfile.ZipFile:
    """The ZIP archive at ``path``, or ``fail("not <what> (...)")`` for anything else (a
    ``.npy`` file renamed ``.npz``, a truncated or corrupt file)."""
    try:
        return zipfile.ZipFile(path)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError) as e:
        raise fail(f"not {what} ({e})") from None
    except IsADirectoryError:
        raise fail("is a folder, expected a file") from None


def _limit(nbytes: float, what: str, fail: Fail) -> None:
    try:
        check_size(nbytes, what)
    except SizeLimitError as e:
        raise fail(str(e)) from None


def member_header(z: zipfile.ZipFile, info: zipfile.ZipInfo, label: str, fail: Fail,
                  dtypes: Iterable[str] | Callable[[np.dtype], bool]
                  ) -> tuple[tuple[int, ...], np.dtype, int]:
    """``(shape, dtype, header bytes)`` of a ``.npy`` member, read from its first bytes only.

    Args:
        label: how messages name the member (``"array 'obs'"``).
        dtypes: the allowed dtype strings (``"<f4"``, ...), or a predicate on the dtype.

    Raises:
        Exception: the one ``fail(...)`` returns, when the header is not a ``.npy`` header,
            the dtype is not allowed, or the shape needs more bytes than the member holds or
            than the memory limit allows.
    """
    if info.flag_bits & 0x1:
        raise fail(f"{label} is encrypted")
    try:
        with z.open(info) as f:
            major, _ = np.lib.format.read_magic(f)
            if major == 1:
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
            elif major in (2, 3):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                raise ValueError(f"unknown .npy format version {major}")
            offset = f.tell()
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, SyntaxError, zlib.error,
            NotImplementedError) as e:
        raise fail(f"{label} is not a .npy array ({' '.join(str(e).split())})") from None
    if dtype.hasobject:
        raise fail(f"{label} cannot be read: it holds Python objects (dtype {dtype.str}); "
                   "hrcjax reads no pickles")
    allowed = dtypes(dtype) if callable(dtypes) else dtype.str in set(dtypes)
    if not allowed:
        want = "" if callable(dtypes) else f"; allowed: {', '.join(dtypes)}"
        raise fail(f"{label} has dtype {dtype.str} ({dtype.name}){want}")
    nbytes = math.prod(shape) * dtype.itemsize
    shown = tuple(int(s) for s in shape)
    _limit(nbytes, f"{label} of shape {shown} ({dtype.name})", fail)
    if offset + nbytes != info.file_size:
        raise fail(f"{label} declares shape {shown} ({dtype.name}, {format_bytes(nbytes)}) "
                   f"but the member holds {format_bytes(max(info.file_size - offset, 0))} of "
                   "data (corrupt file)")
    return shown, dtype, offset


def read_member_array(z: zipfile.ZipFile, name: str, label: str, fail: Fail,
                      dtypes: Iterable[str] | Callable[[np.dtype], bool]) -> np.ndarray:
    """The array of ``.npy`` member ``name``, its header checked first (:func:`member_header`)
    and its bytes checked against the member's CRC-32.

    Raises:
        Exception: the one ``fail(...)`` returns, as in :func:`member_header`, or for a
            corrupt member.
    """
    info = z.getinfo(name)
    _limit(info.file_size, f"{label} (member {name})", fail)
    shape, dtype, offset = member_header(z, info, label, fail, dtypes)
    try:
        with z.open(info) as f:
            data = f.read()  # bounded by the declared size checked above; checks the CRC-32
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, zlib.error,
            NotImplementedError) as e:
        raise fail(f"{label} is corrupt ({' '.join(str(e).split())})") from None
    try:
        return np.lib.format.read_array(io.BytesIO(data), allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise fail(f"{label} is corrupt ({' '.join(str(e).split())})") from None
