"""``run-scenario``: run a scenario file headless, write its metrics, trajectory, model, plots and video.

Exit codes: 0 the task succeeded, 1 it failed (or the simulation diverged), 2 bad input, 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from dezniro.errors import DezniroError


class Progress:
    """A one-line progress bar on a terminal; silent when stderr is not a TTY or the run is short."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled
        self.start = time.monotonic()
        self.last = 0.0
        self.shown = False

    def __call__(self, fraction: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.start < 1.0 or (now - self.last < 0.1 and fraction < 1.0):
            return
        self.last = now
        width = 30
        filled = int(width * fraction)
        sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f}%")
        sys.stderr.flush()
        self.shown = True

    def done(self) -> None:
        if self.shown:
            sys.stderr.write("\n")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="run-scenario", description="Run a dezniro scenario in MuJoCo and write its results."
    )
    parser.add_argument("scenario", nargs="?", help="a name from --list, or the path of a .toml scenario file")
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    parser.add_argument("--out", type=Path, help="output folder (default runs/<name>-<timestamp>/)")
    parser.add_argument("--force", action="store_true", help="write into an existing, non-empty output folder")
    parser.add_argument("--no-video", action="store_true", help="do not render a video")
    parser.add_argument("--seed", type=int, help="override the scenario's seed")
    parser.add_argument("--duration", type=float, help="override duration_s [s]")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario key, e.g. --set controller.kp=[400,400,400] (repeatable)")
    parser.add_argument("--width", type=int, help="video width [px]")
    parser.add_argument("--height", type=int, help="video height [px]")
    parser.add_argument("--fps", type=float, help="video frame rate [1/s]")
    parser.add_argument("--jobs", type=int, default=0, help="worker processes for sweeps (0: one per core)")
    parser.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    return parser


def overrides_from(args: argparse.Namespace) -> list[str]:
    """Every command-line change to the scenario, as ``--set`` overrides (validated like the file)."""
    out = list(args.set)
    for flag, key in (("seed", "seed"), ("duration", "duration_s"), ("width", "video.width"),
                      ("height", "video.height"), ("fps", "video.fps")):
        value = getattr(args, flag)
        if value is not None:
            out.append(f"{key}={value!r}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``run-scenario`` console script."""
    args = build_parser().parse_args(argv)
    try:  # after argparse, so --help stays instant; MuJoCo reads MUJOCO_GL when it is imported
        from dezniro import runner, tasks
        from dezniro import scenario as scenario_mod
    except Exception as err:  # a GL backend that cannot load fails in PyOpenGL or MuJoCo, in several ways
        from dezniro import gl

        backend = os.environ.get("MUJOCO_GL", "(unset)")
        missing = gl.missing_library()
        if missing is None and not isinstance(err, (ImportError, RuntimeError)):
            raise  # not the GL backend: a defect of ours, shown as one
        why = missing or f"{type(err).__name__}: {err}"
        print(f"run-scenario: error: cannot load MuJoCo with MUJOCO_GL={backend}: {why}", file=sys.stderr)
        return 2

    if args.list:
        try:
            for name, path in scenario_mod.scenario_files().items():
                print(f"{name:28s} {scenario_mod.describe(path)}")
            sys.stdout.flush()
        except BrokenPipeError:  # the reader (e.g. `| head`) stopped reading: not an error of ours
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    if not args.scenario:
        print("run-scenario: error: give a scenario name or path (see --list)", file=sys.stderr)
        return runner.EXIT_BAD_INPUT
    progress = Progress(args.scenario, enabled=sys.stderr.isatty() and not args.json)
    try:
        sc = tasks.load(args.scenario, overrides_from(args))
        out = runner.prepare_out_dir(args.out, args.force, sc.name)
        try:
            report = runner.execute(sc, out.path, video=not args.no_video, progress=progress, jobs=args.jobs)
        finally:
            out.release()
    except DezniroError as err:
        progress.done()
        print(f"run-scenario: error: {err}", file=sys.stderr)
        return runner.EXIT_BAD_INPUT
    except KeyboardInterrupt:
        progress.done()
        print("run-scenario: interrupted before the run started", file=sys.stderr)
        return runner.EXIT_INTERRUPTED
    progress.done()
    m = report.metrics
    if args.json:
        print(json.dumps(m, indent=2, sort_keys=True))
    else:
        verdict = "succeeded" if m["success"] else f"FAILED: {m.get('reason')}"
        expected = "" if m["success"] == sc.common.expect.success else " (the scenario file expected the opposite)"
        if not m["success"] and not sc.common.expect.success:
            expected = " (as the scenario file expects)"
        print(f"{sc.name}: {verdict}{expected}")
        if report.summary:
            print(f"  {report.summary}")
        print(f"  results in {report.out_dir}/ ({report.wall_s:.2f} s wall)")
    return report.exit_code


if __name__ == "__main__":
    sys.exit(main())
