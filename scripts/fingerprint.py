"""Fingerprint every shipped scenario's results, to check that a refactor changed no result.

Runs each scenario headless (no video) into a temporary folder and prints one JSON object: for every
``metrics.json`` under the run (a sweep's rows included) its SHA-256 without the wall-clock keys
(``*_wall_s``, ``*_wall_ms``), and for every ``trajectory.npz`` the SHA-256 of each array's dtype, shape and
bytes (the archive's own bytes carry the zip entries' timestamps). Compare two such files with ``diff``::

    python scripts/fingerprint.py > before.json   # on the old code
    python scripts/fingerprint.py > after.json    # on the new
    diff before.json after.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

import dezniro  # noqa: F401  (chooses the GL backend before mujoco loads)
from dezniro.runner import execute
from dezniro.scenario import scenario_files
from dezniro.tasks import load

WALL_CLOCK_SUFFIXES = ("_wall_s", "_wall_ms")


def strip_wall_clock(obj: object) -> object:
    """The JSON value without the keys that measure wall-clock time, at any depth."""
    if isinstance(obj, dict):
        return {k: strip_wall_clock(v) for k, v in obj.items() if not k.endswith(WALL_CLOCK_SUFFIXES)}
    if isinstance(obj, list):
        return [strip_wall_clock(v) for v in obj]
    return obj


def fingerprint_run(out: Path) -> dict[str, str]:
    """Hashes of every metrics.json and trajectory array under ``out``, by relative path."""
    found: dict[str, str] = {}
    for path in sorted(out.rglob("metrics.json")):
        data = strip_wall_clock(json.loads(path.read_text()))
        found[str(path.relative_to(out))] = hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()
    for path in sorted(out.rglob("trajectory.npz")):
        with np.load(path) as npz:
            for key in sorted(npz.files):
                a = npz[key]
                h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode() + np.ascontiguousarray(a).tobytes())
                found[f"{path.relative_to(out)}:{key}"] = h.hexdigest()
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="scenarios to run (default: every shipped one)")
    args = parser.parse_args(argv)
    names = args.names or list(scenario_files())
    result: dict[str, dict[str, str]] = {}
    for name in names:
        print(f"fingerprint: {name}", file=sys.stderr, flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / name
            out.mkdir()
            execute(load(name), out, video=False, jobs=1, index=False)
            result[name] = fingerprint_run(out)
    print(json.dumps(result, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
