"""``run-scenario``: run a scenario file headless, write its metrics, trajectory, model, plots and video.

Exit codes: 0 the task succeeded, 1 it failed (or the simulation diverged), 2 bad input, 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dezniro import interrupts
from dezniro.interrupts import guarded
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


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, as ``git`` and ``cargo`` write them: the error and where
    to look (argparse's own prints the usage block first)."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def jobs_count(text: str) -> int:
    """``--jobs``: 0 (one per core) or more workers, at most 1024."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of workers, got {text!r}") from None
    if not 0 <= value <= 1024:
        raise argparse.ArgumentTypeError(f"expected 0 (one per core) to 1024 workers, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="run-scenario", description="Run a dezniro scenario in MuJoCo and write its results."
    )
    parser.add_argument("scenario", nargs="?", help="a name from --list, or the path of a .toml scenario file")
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    parser.add_argument("--out", type=Path, help="output folder (default runs/<name>-<timestamp>/)")
    parser.add_argument("--force", action="store_true",
                        help="replace the previous run in an existing output folder (its files are removed first)")
    parser.add_argument("--no-video", action="store_true", help="do not render a video")
    parser.add_argument("--outputs", choices=("full", "lean"), default="full",
                        help="what the run writes: full (default) everything; lean only metrics.json and run.json "
                             "(no video, trajectory, model, plots or report: for scripts that read the verdict)")
    parser.add_argument("--seed", type=int, help="override the scenario's seed")
    parser.add_argument("--duration", type=float, help="override duration_s [s]")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario key, e.g. --set controller.kp=[400,400,400] (repeatable)")
    parser.add_argument("--controller", action="append", default=[], metavar="GROUP=FILE.py:CLASS",
                        help="your controller for an actuator group (arm, left_arm, right_arm, left_gripper, "
                             "right_gripper, base) in place of the task's, or GROUP=hold; overrides the file's "
                             "[controllers] (repeatable; see dezniro.control.plugin)")
    parser.add_argument("--width", type=int, help="video width [px]")
    parser.add_argument("--height", type=int, help="video height [px]")
    parser.add_argument("--fps", type=float, help="video frame rate [1/s]")
    parser.add_argument("--jobs", type=jobs_count, default=0, help="worker processes for sweeps (0: one per core)")
    parser.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    add_viewer_arguments(parser, live=True)
    return parser


def add_viewer_arguments(parser: argparse.ArgumentParser, live: bool) -> None:
    """The viewer's options, shared by ``run-scenario`` (--view, --replay) and ``replay``."""
    group = parser.add_argument_group("viewer")
    if live:
        group.add_argument("--view", action="store_true",
                           help="watch the run live in MuJoCo's viewer (a window where a display exists, else "
                                "MuJoCo Studio's web viewer on this machine's loopback address)")
        group.add_argument("--replay", type=Path, metavar="RUN_FOLDER",
                           help="play a run folder's logged states back in the viewer (never re-simulates)")
    group.add_argument("--viewer", default="auto", metavar="auto|native|web",
                       help="which viewer: MuJoCo's window (native), Studio's web viewer (web), or auto")
    group.add_argument("--host", metavar="ADDRESS",
                       help=f"web viewer address (default {LOOPBACK}: this machine only; another address of this "
                            "machine makes the viewer reachable from the network, without authentication)")
    group.add_argument("--port", type=int, default=0, help="web viewer port (default 0: the first free from 8080)")
    group.add_argument("--rate", type=float, default=1.0,
                       help=f"speed, x real time (default 1; from {MIN_RATE:g} to {MAX_RATE:g})")
    group.add_argument("--loop", action="store_true", help="replay: start over at the end instead of pausing")


LOOPBACK = "127.0.0.1"
MIN_RATE, MAX_RATE = 0.01, 100.0


def viewer_problem(args: argparse.Namespace, live: bool) -> str | None:
    """What is wrong with the viewer options, checked before anything starts; None if nothing."""
    watching = not live or args.view or args.replay is not None
    if live and args.view and args.replay is not None:
        return "--view runs a scenario and --replay plays a finished one: give one of them"
    if not watching:
        for flag, default in (("host", None), ("port", 0), ("rate", 1.0), ("loop", False), ("viewer", "auto")):
            if getattr(args, flag) != default:
                return f"--{flag} is an option of the viewer: use it with --view or --replay"
        return None
    if args.viewer not in ("auto", "native", "web"):
        return f"--viewer {args.viewer!r}: expected auto, native or web"
    if not MIN_RATE <= args.rate <= MAX_RATE:
        return f"--rate {args.rate:g}: expected {MIN_RATE:g} to {MAX_RATE:g} (x real time)"
    if live and args.view and args.jobs:
        return "--view watches one run as it happens; --jobs runs many at once: give one of them"
    if live and args.view and args.loop:
        return "--loop is for --replay: a live run ends when its scenario does"
    if live and args.replay is not None and (args.scenario or args.set or args.out):
        return "--replay plays a finished run folder: it takes no scenario, --set or --out"
    if args.host is not None or args.port:
        from dezniro.viewer.screen import ViewerError, check_address

        try:
            check_address(args.host or LOOPBACK, args.port)
        except ViewerError as err:
            return str(err)
    return None


def controller_overrides(flags: Sequence[str]) -> list[str]:
    """``--controller GROUP=FILE.py:CLASS`` (the file relative to the current folder) or ``GROUP=hold`` as
    overrides of the scenario's ``controllers.GROUP`` (a missing file or class is one line naming the flag)."""
    from dezniro.control.plugin import as_override

    return [as_override(text.partition("=")[0], text.partition("=")[2], Path.cwd(), f"--controller {text}")
            for text in flags]


def overrides_from(args: argparse.Namespace) -> list[str]:
    """Every command-line change to the scenario, as ``--set`` overrides (validated like the file)."""
    out = list(args.set) + controller_overrides(args.controller)
    for flag, key in (("seed", "seed"), ("duration", "duration_s"), ("width", "video.width"),
                      ("height", "video.height"), ("fps", "video.fps")):
        value = getattr(args, flag)
        if value is not None:
            out.append(f"{key}={value!r}")
    return out


def load_simulation(prog: str) -> bool:
    """Import MuJoCo and the runner (MuJoCo reads ``MUJOCO_GL`` as it loads). A Ctrl-C meanwhile would land
    inside ctypes calls of MuJoCo's and OpenGL's, which turn it into other errors or swallow it: it is noted
    instead, and raised once they have loaded. False (with one line said) if the GL backend cannot load."""
    with interrupts.held() as came:
        try:
            from dezniro import runner, tasks  # noqa: F401
        except Exception as err:  # a GL backend that cannot load fails in PyOpenGL or MuJoCo, in several ways
            from dezniro import gl

            backend = os.environ.get("MUJOCO_GL", "(unset)")
            missing = gl.missing_library()
            if missing is None and not isinstance(err, (ImportError, RuntimeError)):
                raise  # not the GL backend: a defect of ours, shown as one
            why = missing or f"{type(err).__name__}: {err}"
            print(f"{prog}: error: cannot load MuJoCo with MUJOCO_GL={backend}: {why}", file=sys.stderr)
            return False
    if came():
        raise KeyboardInterrupt
    return True


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``run-scenario`` console script."""
    return guarded("run-scenario", lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.list:  # the files alone: no MuJoCo (a tenth of a second, not the seconds a run's imports take)
        from dezniro import scenario as scenario_mod

        try:
            for name, path in scenario_mod.scenario_files().items():
                print(f"{name:28s} {scenario_mod.describe(path)}")
            sys.stdout.flush()
        except BrokenPipeError:  # the reader (e.g. `| head`) stopped reading: not an error of ours
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    if not load_simulation("run-scenario"):  # after argparse, so --help stays instant
        return 2
    from dezniro import runner, tasks
    problem = viewer_problem(args, live=True)
    if problem is not None:
        print(f"run-scenario: error: {problem}", file=sys.stderr)
        return runner.EXIT_BAD_INPUT
    if args.replay is not None:
        return replay_folder("run-scenario", args)
    if not args.scenario:
        print("run-scenario: error: give a scenario name or path (see --list)", file=sys.stderr)
        return runner.EXIT_BAD_INPUT
    progress = Progress(args.scenario, enabled=sys.stderr.isatty() and not args.json and not args.view)
    live = None
    try:
        sc = tasks.load(args.scenario, overrides_from(args))
        video = not args.no_video and args.outputs == "full"
        prepared = runner.preflight(sc, video=video)  # built once: checked, then run
        if args.view:
            live = live_view(sc, args)
        out = runner.prepare_out_dir(args.out, args.force, sc.name, clear=args.force)
        try:
            report = runner.execute(sc, out.path, video=video, progress=progress, jobs=args.jobs,
                                    live=live, prepared=prepared, outputs=args.outputs)
        except KeyboardInterrupt:  # outside the task's run (which execute records itself): say so in the folder
            runner.record_interrupted(sc, out.path)
            progress.done()
            print(f"run-scenario: interrupted; {out.path}/metrics.json says so", file=sys.stderr)
            return runner.EXIT_INTERRUPTED
        finally:
            out.release()
            if live is not None:
                live.close()
    except DezniroError as err:  # bad input (2) or a run that failed before it had results (1): one line
        progress.done()
        print(f"run-scenario: error: {err}", file=sys.stderr)
        return err.exit_code
    progress.done()
    m = report.metrics
    if report.traceback:  # a controller of the user's raised: its frames, then the verdict
        print(report.traceback, file=sys.stderr, end="")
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


def live_view(sc: Any, args: argparse.Namespace) -> Any:
    """The observer that shows the run in the viewer; refuses a scenario with no single episode to watch."""
    from dezniro import tasks
    from dezniro.errors import ScenarioError
    from dezniro.viewer.live import LiveView
    from dezniro.viewer.screen import open_screen

    if tasks.is_sweep(sc) or tasks.simulated(sc) is None:
        kind = "a sweep of many headless runs" if tasks.is_sweep(sc) else "a task with no physics to watch"
        raise ScenarioError(f"{sc.source}: task '{sc.common.task}' is {kind}; --view watches one simulated run "
                            "(view one of its scenarios instead)")
    return LiveView(lambda model: open_screen(model, f"dezniro: {sc.name}", args.viewer, args.host, args.port,
                                              args.rate))


def replay_folder(prog: str, args: argparse.Namespace) -> int:
    """Play a run folder back until the viewer closes or Ctrl-C; 0 when stopped either way."""
    from dezniro.viewer.replay import load_log, play
    from dezniro.viewer.screen import open_screen

    folder = args.replay
    try:
        log = load_log(folder)
        screen = open_screen(log.model, f"dezniro replay: {folder.name}", args.viewer, args.host, args.port,
                             args.rate)
    except DezniroError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return err.exit_code
    print(f"replay: {log.n} logged states, {log.time[-1] - log.time[0]:.2f} s at {args.rate:g}x real time; "
          "pause and scrub in the viewer", flush=True)
    try:
        play(log, screen, rate=1.0, loop=args.loop)  # the rate is the screen's speed, which the viewer can change
    except KeyboardInterrupt:
        print(f"{prog}: stopped", file=sys.stderr)
    finally:
        screen.close()
    return 0


def replay_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``replay`` console script: ``replay RUN_FOLDER``."""
    parser = OneLineParser(prog="replay", description="Play a dezniro run folder's logged states back "
                                     "in MuJoCo's viewer, with pause and scrubbing; it never re-simulates.")
    parser.add_argument("replay", type=Path, metavar="RUN_FOLDER", help="a folder written by run-scenario")
    add_viewer_arguments(parser, live=False)
    args = parser.parse_args(argv)
    problem = viewer_problem(args, live=False)
    if problem is not None:
        print(f"replay: error: {problem}", file=sys.stderr)
        return 2
    return replay_folder("replay", args)


if __name__ == "__main__":
    sys.exit(interrupts.finished(main()))
