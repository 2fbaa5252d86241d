"""Atomic file writes: a temporary file in the same folder, then a rename, so nothing is half-written."""

from __future__ import annotations

import io
import json
import os
import tempfile
import zipfile
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np


def _atomic(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: Path, text: str) -> None:
    """Write UTF-8 text atomically."""
    data = text.encode("utf-8")

    def write(f: IO[bytes]) -> None:
        f.write(data)

    _atomic(path, write)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write bytes atomically."""

    def write(f: IO[bytes]) -> None:
        f.write(data)

    _atomic(path, write)


def write_json_atomic(path: Path, obj: Mapping[str, Any]) -> None:
    """Write JSON atomically (sorted keys, so identical runs give identical bytes)."""
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")


# An array is stored as it is, not deflated, when a sample of it deflates by less than this share: most of a
# state's velocities and solver warm starts are float64 noise that deflate to 0.9 of their size at ~40 ms a
# megabyte, while controls, contact counts and resting bodies deflate to a third or less.
STORE_ABOVE = 0.85
PROBE_BYTES = 1 << 16  # the sample: this many bytes from the middle of the array


def write_npz_atomic(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """Write an .npz atomically (``numpy.load`` reads it as any other): each array deflated, like
    ``numpy.savez_compressed``, unless a sample from its middle deflates by less than 15 %, when it is stored
    (``STORE_ABOVE``), and at level 1: a few per cent more bytes, in half the time or less."""
    def write(f: IO[bytes]) -> None:
        with zipfile.ZipFile(f, mode="w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as archive:
            for name, array in arrays.items():
                buf = io.BytesIO()
                np.lib.format.write_array(buf, np.asanyarray(array), allow_pickle=True)
                data = buf.getbuffer()
                mid = max(0, len(data) // 2 - PROBE_BYTES // 2)
                probe = bytes(data[mid : mid + PROBE_BYTES])
                info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                deflates = len(zlib.compress(probe, 1)) < STORE_ABOVE * len(probe)
                info.compress_type = zipfile.ZIP_DEFLATED if deflates else zipfile.ZIP_STORED
                archive.writestr(info, data, compresslevel=1)  # level 1: within 1 % of level 6 on float data, faster

    _atomic(path, write)
