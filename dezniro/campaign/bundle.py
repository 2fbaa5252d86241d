"""A run's inputs and outputs as data, for workers that share no disk with the driver (a Ray cluster).

The driver packs the scenario file and every file it names relative to its own folder (a controller's
``file.py``, a map, a compared scenario's ``.toml``, and what those name in turn) by content; the worker
unpacks them into a private folder with the same layout, runs there, and hands the run folder's files back
as data, which the driver writes into the sweep's folder. What the package ships (its assets and scenarios)
is on every worker already and does not travel; any other absolute path cannot (it would name a file of the
driver's disk), and is refused before the sweep starts.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dezniro.errors import InputError
from dezniro.io import write_bytes_atomic
from dezniro.paths import ASSETS_DIR, PACKAGE_DIR, SCENARIOS_DIR
from dezniro.scenario.files import parse_override

Files = tuple[tuple[str, bytes], ...]  # (path relative to a root, content), sorted by path


@dataclass(frozen=True)
class Bundle:
    """A scenario file (``base``, relative to the bundle's root) and the files it needs, by content."""

    base: str
    files: Files

    def unpack(self, root: Path) -> Path:
        """Write the files under ``root`` in their layout; the scenario file's path there."""
        for rel, content in self.files:
            path = root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(content)
        return root / self.base


def _strings(value: Any) -> Iterator[str]:
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for v in value.values():
            yield from _strings(v)
    elif isinstance(value, list):
        for v in value:
            yield from _strings(v)


def _shipped(path: Path) -> bool:
    return any(path.is_relative_to(d) for d in (PACKAGE_DIR, ASSETS_DIR.resolve(), SCENARIOS_DIR.resolve()))


def _named(text: str, folder: Path) -> Iterator[Path]:
    """The existing files a string of a scenario may name: itself, the file of ``file.py:Class``, or a
    scenario by name (``name`` for ``name.toml`` beside the file), relative to ``folder`` or absolute."""
    candidates = [text]
    if ".py:" in text:
        candidates.append(text.rsplit(":", 1)[0])
    if text and not text.endswith(".toml"):
        candidates.append(f"{text}.toml")
    for candidate in candidates:
        try:
            path = folder / candidate
            if path.is_file():
                yield path.resolve()
        except (OSError, ValueError):  # not a path at all (too long, a NUL)
            continue


def pack(base: Path, overrides: Sequence[str]) -> Bundle:
    """The scenario file ``base`` with every file it and ``overrides`` name, by content.

    Raises:
        InputError: a named file outside the scenario's folder (an absolute path, or ``..``) that the
            package does not ship: a worker on another machine could not read it.
    """
    root = base.resolve().parent
    extra = [v for o in overrides for v in _strings(parse_override(o)[1])]
    found: dict[str, bytes] = {}
    queue = [base.resolve()]
    while queue:
        path = queue.pop()
        rel = path.relative_to(root).as_posix()
        if rel in found:
            continue
        found[rel] = path.read_bytes()
        if path.suffix != ".toml":
            continue
        try:
            data = tomllib.loads(found[rel].decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError):
            continue  # the worker's load says what is wrong with it, as a run's error
        strings = list(_strings(data)) + (extra if path == base.resolve() else [])
        for text in strings:
            for named in _named(text, path.parent):
                if named.is_relative_to(root):
                    queue.append(named)
                elif not _shipped(named):
                    raise InputError(f"{path}: {text!r} names {named}, outside the scenario's folder {root}: a "
                                     "worker that shares no disk with this machine cannot read it; put it beside "
                                     "the scenario file and name it relative to it")
    return Bundle(base.resolve().relative_to(root).as_posix(), tuple(sorted(found.items())))


def outputs(folder: Path, skip: Sequence[str] = ()) -> Files:
    """Every file of a run folder, by content (the lock and ``skip`` left out)."""
    return tuple(sorted((p.relative_to(folder).as_posix(), p.read_bytes()) for p in folder.rglob("*")
                        if p.is_file() and p.name not in skip))


def write_outputs(folder: Path, files: Files) -> None:
    """A run's files, handed back by a worker, written into its folder (each atomically)."""
    for rel, content in files:
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(path, content)
