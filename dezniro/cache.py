"""Plans kept on disk: answers that are pure functions of their inputs (an IK solve, a step sequence's joint
waypoints), stored under the SHA-256 of exactly those inputs and of the code and libraries that computed
them, so a scenario run again reads the very bytes it computed before instead of computing them (and
importing mink and SciPy's rotations to do it).

``DEZNIRO_CACHE_DIR`` names the folder (default ``$XDG_CACHE_HOME/dezniro``, else ``~/.cache/dezniro``;
``off``: nothing is kept). An entry is an ``.npz`` of arrays, or a ``.txt`` with the message of an answer that
was an error (a pose out of reach). Writes are atomic; a folder that cannot be written, or an entry that
cannot be read, only means computing again.

The folder is kept under ``DEZNIRO_CACHE_MB`` megabytes (default 512): after an answer is kept, if the whole
folder holds more, the least recently used entries (an entry read is marked used) are removed until it holds
at most 80 % of it. Entries of code that has changed since are never read again: they go first.
"""

from __future__ import annotations

import hashlib
import io
import os
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from dezniro.io import write_bytes_atomic

Arrays = dict[str, NDArray[Any]]


def root() -> Path | None:
    """The cache's folder, or None when it is switched off."""
    where = os.environ.get("DEZNIRO_CACHE_DIR")
    if where is not None:
        return None if where.strip().lower() in ("", "off") else Path(where)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dezniro"


DEFAULT_MB = 512.0


def limit_bytes() -> int:
    """The most the cache's folder holds [bytes] (``DEZNIRO_CACHE_MB``; a value that is not a number >= 0:
    the default)."""
    try:
        mb = float(os.environ.get("DEZNIRO_CACHE_MB", DEFAULT_MB))
    except ValueError:
        mb = DEFAULT_MB
    return int((mb if mb >= 0 else DEFAULT_MB) * 1e6)


def prune(base: Path, limit: int) -> None:
    """Remove the least recently used entries of every kind under ``base`` while it holds more than ``limit``
    bytes, down to 80 % of it (an entry another run is reading at that moment is read to its end, or missed
    and computed again)."""
    entries = []
    for kind in base.iterdir():
        if not kind.is_dir():
            continue
        for entry in kind.iterdir():
            if entry.suffix in (".npz", ".txt"):
                try:
                    st = entry.stat()
                except OSError:
                    continue
                entries.append((st.st_mtime_ns, st.st_size, entry))
    total = sum(size for _, size, _ in entries)
    if total <= limit:
        return
    for _, size, entry in sorted(entries, key=lambda e: e[0]):
        entry.unlink(missing_ok=True)
        total -= size
        if total <= 0.8 * limit:
            return


def salt(sources: Sequence[Path], libraries: Sequence[str] = ("mink", "mujoco", "numpy")) -> bytes:
    """What an answer depends on besides its inputs: the computing code's source files and libraries."""
    h = hashlib.sha256()
    for path in sources:
        h.update(path.read_bytes())
    h.update("|".join(f"{name}={metadata.version(name)}" for name in libraries).encode())
    return h.digest()


def model_digest(model: mujoco.MjModel) -> bytes:
    """The SHA-256 of a compiled model's binary (MuJoCo's MJB: every number that shapes a solve)."""
    buffer = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return hashlib.sha256(buffer.tobytes()).digest()


class DiskCache:
    """One kind of answer (``kind`` names its folder) computed by code whose ``salt`` is given."""

    def __init__(self, kind: str, code: bytes, enabled: bool = True) -> None:
        self.kind, self._code, self.enabled = kind, code, enabled

    @property
    def folder(self) -> Path | None:
        """Where the entries are, read from the environment at each use (None: nothing kept)."""
        base = root() if self.enabled else None
        return None if base is None else base / self.kind

    def key(self, *parts: bytes) -> str | None:
        """The entry name of these inputs (None: no cache)."""
        if self.folder is None:
            return None
        h = hashlib.sha256(self._code)
        for part in parts:
            h.update(len(part).to_bytes(8, "little"))
            h.update(part)
        return h.hexdigest()

    def get(self, key: str | None) -> Arrays | str | None:
        """The arrays kept, an error's message, or None (no cache, no entry, or one that cannot be read)."""
        folder = self.folder
        if key is None or folder is None:
            return None
        try:
            arrays = folder / f"{key}.npz"
            if arrays.is_file():
                with np.load(io.BytesIO(arrays.read_bytes()), allow_pickle=False) as z:
                    answer: Arrays | str = {name: z[name] for name in z.files}
                _used(arrays)
                return answer
            failed = folder / f"{key}.txt"
            if failed.is_file():
                message = failed.read_text(encoding="utf-8")
                _used(failed)
                return message
        except (OSError, ValueError, KeyError):
            return None
        return None

    def arrays(self, key: str | None, *names: str) -> Arrays | None:
        """The arrays kept under ``key`` if they are an answer of arrays holding every one of ``names``, else
        None (no cache, no entry, an error's message, or an entry of another layout: computed again)."""
        kept = self.get(key)
        return kept if isinstance(kept, dict) and set(names) <= set(kept) else None

    def put(self, key: str | None, answer: Mapping[str, NDArray[Any]] | str) -> None:
        """Keep an answer; a write that fails keeps nothing."""
        folder = self.folder
        if key is None or folder is None:
            return
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if isinstance(answer, str):
                write_bytes_atomic(folder / f"{key}.txt", answer.encode("utf-8"))
            else:
                buf = io.BytesIO()
                np.savez(buf, **dict(answer))  # type: ignore[arg-type]  # numpy's stub types allow_pickle among the arrays
                write_bytes_atomic(folder / f"{key}.npz", buf.getvalue())
            prune(folder.parent, limit_bytes())
        except OSError:
            pass


def _used(entry: Path) -> None:
    """Mark an entry used now (its modification time: what ``prune`` orders by)."""
    try:
        os.utime(entry)
    except OSError:
        pass
