"""What a task is: the parameters it reads from a scenario file, how it is built, run and measured.

Every task returns one ``TaskResult``. A task that simulates also builds a ``Setup`` (the episode, its
controller and logger) and measures the logged arrays, so the runner, the benchmark and the dm_env
environment run any of them the same way, without knowing which task it is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Generic, Protocol, TypeVar

import mujoco
from numpy.typing import NDArray

from dezniro.errors import ModelError, ScenarioError, UnreachablePose
from dezniro.names import compile_spec
from dezniro.scenario import Scenario
from dezniro.sim.episode import Episode, Observer, substeps
from dezniro.sim.loop import Controller, run
from dezniro.sim.physics import PhysicsConfig
from dezniro.sim.observers import TrajectoryLogger
from dezniro.sim.video import MarkerFn, VideoConfig, VideoRecorder

Metrics = dict[str, float | int | bool | str | None]
Arrays = dict[str, NDArray[Any]]
P = TypeVar("P")


@dataclass(frozen=True, kw_only=True)
class SimulationParams:
    """The keys of every task that simulates: how long, how often the controller decides, MuJoCo's options
    (``[physics]``: each left out keeps the scene's own), the video."""

    duration_s: float = field(metadata={"gt": 0.0, "max": 3600.0, "unit": "s"})
    control_dt_s: float = field(metadata={"gt": 0.0, "max": 1.0, "unit": "s"})
    physics: PhysicsConfig = PhysicsConfig()
    video: VideoConfig = VideoConfig()


@dataclass(frozen=True)
class RunContext:
    """Where and how a run writes: the output folder (None: nothing is written), video, progress, workers, and
    who watches it live."""

    out_dir: Path | None
    video: bool = True
    progress: Callable[[float], None] | None = None
    jobs: int = 1
    live: Observer | None = None  # watches the run's episode as it happens (a viewer); never writes data


HEADLESS = RunContext(out_dir=None, video=False)


@dataclass
class TaskResult:
    """What any run produced: metrics (units in the key names), trajectory arrays, the model that ran, the
    files written, and the simulated time [s] (0 for a task without physics)."""

    metrics: Metrics
    arrays: Arrays = field(default_factory=dict)
    spec: mujoco.MjSpec | None = None
    files: list[str] = field(default_factory=list)
    hint: str | None = None  # what went wrong and what to change, appended to the reason of a failed run
    summary: str | None = None  # one line the CLI prints: the result a person looks for first
    sim_time_s: float = 0.0


@dataclass
class Setup:
    """One simulated run, built and not yet run: the model's spec, the episode, its controller and logger."""

    spec: mujoco.MjSpec
    episode: Episode
    controller: Controller
    logger: TrajectoryLogger
    markers: MarkerFn | None = None
    extra: dict[str, Any] = field(default_factory=dict)  # what the task's measure needs (references, times)


class Task(Protocol, Generic[P]):
    """A kind of scenario (``task = "..."`` in the file)."""

    name: ClassVar[str]
    Params: ClassVar[type[Any]]

    def validate(self, scenario: Scenario[P]) -> None:
        """Check what the dataclasses cannot (targets reachable, names exist); raise a DezniroError."""

    def metric_names(self, scenario: Scenario[P]) -> set[str]:
        """Every metric the task reports, so success criteria can be checked before running."""
        ...

    def run(self, scenario: Scenario[P], ctx: RunContext) -> TaskResult:
        """Run the scenario and measure it."""
        ...


class SimulatedTask(Task[P], Protocol):
    """A task whose runs are episodes: buildable, steppable from outside (dm_env), measurable from the log."""

    def setup(self, scenario: Scenario[P]) -> Setup:
        """Build the model, episode, controller and logger of one run."""
        ...

    def measure(self, scenario: Scenario[P], setup: Setup, arrays: Arrays) -> Metrics:
        """The task's metrics from the logged arrays."""
        ...


def unreachable(err: Exception) -> TaskResult:
    """The result of a run stopped before anything moved: a pose the arm cannot take is reported with its
    residuals, never driven towards."""
    return TaskResult(metrics={"unreachable": True}, hint=str(err), summary=f"unreachable pose: {err}")


@dataclass
class Measured:
    """A simulated run and its metrics, from which a task's ``run`` makes its ``TaskResult``."""

    setup: Setup
    arrays: Arrays
    metrics: Metrics


def simulate_and_measure(task: SimulatedTask[P], scenario: Scenario[P], ctx: RunContext) -> Measured | TaskResult:
    """Set up, run and measure one scenario. A step the arm cannot reach stops it before anything moves: the
    ``unreachable`` result (with the residuals) comes back instead."""
    try:
        setup = task.setup(scenario)
    except UnreachablePose as err:
        return unreachable(err)
    arrays = simulate(setup, scenario, ctx)
    return Measured(setup, arrays, task.measure(scenario, setup, arrays))


def compile_checked(spec: mujoco.MjSpec, scenario: Scenario[Any], control_dt_s: float) -> mujoco.MjModel:
    """Apply the scenario's ``[physics]`` to its model's spec, compile it and check its control period against
    the timestep; errors name the file. Every simulating task compiles its world here."""
    physics: PhysicsConfig = scenario.params.physics
    physics.apply(spec)
    try:
        model = compile_spec(spec)
    except ModelError as err:
        raise ModelError(f"{scenario.source}: {err}") from err
    try:
        substeps(model, control_dt_s)
    except ScenarioError as err:
        raise ScenarioError(f"{scenario.source}: key 'control_dt_s': {err}") from err
    return model


def simulate(setup: Setup, scenario: Scenario[Any], ctx: RunContext) -> Arrays:
    """Run the setup's episode through the run loop (recording video when asked) and return the log's arrays,
    derived in one replay."""
    episode = setup.episode
    recorder = None
    added: list[Observer] = []
    if ctx.video and ctx.out_dir is not None:
        recorder = VideoRecorder(ctx.out_dir / "video.mp4", scenario.params.video, setup.markers)
        added.append(recorder)
    if ctx.live is not None:
        added.append(ctx.live)
    episode.observers.extend(added)
    try:
        run(episode, setup.controller, scenario.seed, ctx.progress)
    except BaseException:
        if recorder is not None:
            recorder.abort()
        raise
    finally:
        for obs in added:
            episode.observers.remove(obs)
    if recorder is not None:
        recorder.finish()
    return setup.logger.arrays()


def table_cell(v: Any, unit: float = 1.0, digits: int = 2) -> str:
    """A metric as a cell of a Markdown table: n/a for None, yes/no for a flag, a float times ``unit`` to
    ``digits`` decimals, anything else as it is."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v * unit:.{digits}f}"
    return str(v)
