"""Benchmarks for `make bench`: ratios measured within one run, so a noisy shared machine cancels out.

1. Step loop overhead: our run loop over the episode (controller + trajectory logger) against raw ``mj_step``
   replaying the same controls on the same model from the same state, interleaved, medians reported. The
   benchmark writes no control tick of its own: it calls the episode's (``Episode.apply``/``integrate``).
2. Sim time over wall time of every scenario that simulates, headless, through the same task interface.
3. The dm_env environment's cost per step against the plain episode on the same scenario, scripted
   controller, same work (the episode's measurement at its end included in both).
4. Video cost per frame: our recorder (render + hand-off to the x264 process) against bare
   ``mujoco.Renderer`` update_scene + render at the same settings.

Writes a JSON file and prints a Markdown table for the README.
"""

from __future__ import annotations

import argparse
import compileall
import contextlib
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

import dezniro  # first: it chooses the GL backend before mujoco loads
from dezniro import envs
from dezniro.campaign.plan import make_plan as make_sweep_plan
from dezniro.campaign.sweep import run_sweep
from dezniro.io import write_json_atomic
from dezniro.plan.grid import load_map as load_occupancy
from dezniro.runner import execute, run_task
from dezniro.scenario import scenario_files
from dezniro.sim import loop
from dezniro.sim.video import VideoRecorder, make_renderer
from dezniro.tasks import load, simulated, task_of
from dezniro.tasks.base import HEADLESS, Built, RunContext, simulate
from dezniro.tasks.plan import make_plan, map_path
from dezniro.workers.backends import LocalBackend, RayBackend

REPEATS = 7
ALL_CORES = RunContext(out_dir=None, video=False, jobs=0)  # headless, a sweep's rows on every core (the CLI's default)


def _fresh(name: str) -> tuple[Any, Built[Any]]:
    sc = load(name)
    task = simulated(sc)
    assert task is not None
    built = task.build(sc)
    assert isinstance(built, Built)
    return sc, built


def bench_step_loop(name: str) -> dict[str, float]:
    """Per-tick cost of our loop against bare mj_step replaying the same controls.

    The raw loop replays the controls our run logged, from the same start state, so both integrate the very
    same trajectory (the same contacts, the same solver work); the final states are checked equal.
    """
    sc, setup = _fresh(name)
    n_ticks = setup.episode.n_ticks
    ours, raw = [], []
    for _ in range(REPEATS if n_ticks > 5000 else 3):
        sc, setup = _fresh(name)
        t0 = time.perf_counter()
        loop.run(setup.episode, setup.controller(), sc.seed)
        ours.append((time.perf_counter() - t0) / n_ticks)
        final = setup.episode.data.qpos.copy()
        controls = list(setup.logger.field("ctrl")[:n_ticks].copy())

        sc, setup = _fresh(name)
        ep = setup.episode
        ep.reset(sc.seed)
        m, d, n_sub = ep.model, ep.data, ep.substeps
        step, ctrl = mujoco.mj_step, d.ctrl
        t0 = time.perf_counter()
        for u in controls:
            ctrl[:] = u
            step(m, d, n_sub)
        raw.append((time.perf_counter() - t0) / n_ticks)
        assert np.array_equal(d.qpos, final), "the raw replay must integrate the same trajectory"
    o, r = statistics.median(ours), statistics.median(raw)
    return {"ours_us_per_tick": o * 1e6, "raw_mj_step_us_per_tick": r * 1e6,
            "ratio_vs_mj_step": statistics.median([a / b for a, b in zip(ours, raw)])}


def bench_env(name: str) -> dict[str, float]:
    """The dm_env environment's cost per step against the plain episode, on the same scripted controller."""
    plain, env_t = [], []
    for _ in range(3):
        sc, setup = _fresh(name)
        task = simulated(sc)
        assert task is not None
        t0 = time.perf_counter()
        log = simulate(setup, sc, HEADLESS)
        task.measure(sc.params, setup.state, log)
        plain.append((time.perf_counter() - t0) / setup.episode.n_ticks)

        env = envs.load(name)
        t0 = time.perf_counter()
        _, n = envs.play_scripted(env)
        env_t.append((time.perf_counter() - t0) / n)
    p, e = statistics.median(plain), statistics.median(env_t)
    return {"plain_us_per_step": p * 1e6, "env_us_per_step": e * 1e6, "ratio": e / p,
            "fixed_cost_us_per_step": (e - p) * 1e6}


def controller_and_step_s(sc: Any, setup: Built[Any], group: str) -> tuple[float, float, int]:
    """One group's controller call per control tick and one physics step of the same model from that tick's
    state (timed alone, on a copy), each the median over the states of one run [s]; and the tick's substeps."""
    ep, controller = setup.episode, setup.controller()
    ep.reset(sc.seed)
    controller.reset(ep.model, ep.data)
    arm = controller.controllers[group]  # type: ignore[attr-defined]
    calls, steps = [], []
    m, d = ep.model, ep.data
    scratch = mujoco.MjData(m)
    for _ in range(ep.n_ticks):
        t0 = time.perf_counter()
        arm(d)
        calls.append(time.perf_counter() - t0)
        ep.apply(controller(d))
        mujoco.mj_copyData(scratch, m, d)
        t0 = time.perf_counter()
        mujoco.mj_step(m, scratch)  # one physics step from the tick's state, timed alone on a copy
        steps.append(time.perf_counter() - t0)
        ep.integrate()
    return statistics.median(calls), statistics.median(steps), ep.substeps


def bench_controller_cost(name: str) -> dict[str, float]:
    """The velocity controller's cost per tick (twist, Jacobian, pseudoinverse, projection; or mink's QP) against
    one physics step of the same model, timed on the states of one run."""
    sc, setup = _fresh(name)
    c, p, _ = controller_and_step_s(sc, setup, f"{sc.params.arm}_arm")
    return {"controller_us_per_tick": c * 1e6, "physics_step_us": p * 1e6, "ratio": c / p}


RUN_SCENARIO = [sys.executable, "-c", "import sys; from dezniro.commands import run_scenario; sys.exit(run_scenario())"]


def _timed(args: Sequence[str], repeats: int = 2, env: dict[str, str] | None = None) -> float:
    """The best wall time [s] of a command, start to exit (a fresh interpreter each time)."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(list(args), check=False, capture_output=True, env=env)
        best = min(best, time.perf_counter() - t0)
    return best


def physics_floor_s(folder: Path, repeats: int = 3) -> float:
    """The physics floor of a run [s]: bare ``mj_step`` on its saved ``scene.mjb``, from its first logged
    state, with its logged controls (``ctrl`` per control tick, held for the tick's substeps), best of
    ``repeats``; nothing else (no controller, no logger, no writing)."""
    model = mujoco.MjModel.from_binary_path(str(folder / "scene.mjb"))
    with np.load(folder / "trajectory.npz") as npz:
        qpos, qvel, ctrl, t = npz["qpos"], npz["qvel"], npz["ctrl"], npz["time"]
    substeps = max(1, round(float(t[1] - t[0]) / model.opt.timestep)) if len(t) > 1 else 1
    rows = list(ctrl[: len(t) - 1])
    data = mujoco.MjData(model)
    best = math.inf
    for _ in range(repeats):
        mujoco.mj_resetData(model, data)
        data.qpos[:], data.qvel[:] = qpos[0], qvel[0]
        step = mujoco.mj_step
        t0 = time.perf_counter()
        for row in rows:
            data.ctrl[:] = row
            step(model, data, substeps)
        best = min(best, time.perf_counter() - t0)
    return best


def bench_floors(prefix: str = "") -> dict[str, Any]:
    """Every simulating scenario's whole headless run (``run-scenario NAME --no-video`` in a fresh process,
    start to exit, plots and report included) against its physics floor (``physics_floor_s`` on the run's own
    saved model and controls); the per-process fixed cost (``--help``, ``--list``, importing the runner); and the
    torque law's Python cost per physics step."""
    out: dict[str, Any] = {"fixed": {
        "help_s": _timed([*RUN_SCENARIO, "--help"], 3), "list_s": _timed([*RUN_SCENARIO, "--list"], 3),
        "import_runner_s": _timed([sys.executable, "-c", "import dezniro.runner, dezniro.tasks"], 3)}}
    root = Path(tempfile.mkdtemp(prefix="dezniro-bench-floor-"))
    try:
        runs: dict[str, dict[str, float]] = {}
        for name, path in scenario_files().items():
            if not name.startswith(prefix):
                continue
            sc = load(name)
            task = task_of(sc)
            if simulated(sc) is None or task.name.endswith(("sweep", "compare")):
                continue  # no physics, or many runs in one (their rows are the scenarios measured here)
            folder = root / name
            # first with an empty plan cache (a scenario never run here), then again (its plans kept)
            env = {**os.environ, "DEZNIRO_CACHE_DIR": str(root / f"cache-{name}")}
            command = [*RUN_SCENARIO, name, "--no-video", "--out", str(folder), "--force"]
            first = _timed(command, repeats=1, env=env)
            whole = _timed(command, repeats=3, env=env)  # best of 3: the machine is shared
            if not (folder / "scene.mjb").is_file():
                runs[name] = {"whole_s": whole, "skipped": 1.0}
                continue
            floor = physics_floor_s(folder)
            runs[name] = {"sim_s": sc.params.duration_s, "first_s": first, "whole_s": whole, "floor_s": floor,
                          "ratio": whole / floor, "budget_s": (1.5 if task.name == "torque" else 2.0) * floor + 1.0}
        out["runs"] = runs
        out["costs"] = {name: bench_run_costs(name) for name in COSTED if name in runs}
        out["torque_law"] = {name: bench_torque_cost(name) for name in ("wall-demolish", "table-wipe")
                             if name.startswith(prefix) or not prefix}
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return out


COSTED = ("fetch-brick",)  # the scenarios whose run is split into physics and control (issue 26 asks for it)


def bench_run_costs(name: str) -> dict[str, float]:
    """Where one run's simulated loop spends its time, in this process: every group's controller per tick
    (the fetch's IK at docking among them) against the rest of the tick (the episode's apply and integrate:
    MuJoCo's steps and the trajectory logger), summed over the run [s]."""
    sc, setup = _fresh(name)
    ep, controller = setup.episode, setup.controller()
    ep.reset(sc.seed)
    controller.reset(ep.model, ep.data)
    control = physics = 0.0
    for _ in range(ep.n_ticks):
        t0 = time.perf_counter()
        command = controller(ep.data)
        t1 = time.perf_counter()
        ep.apply(command)
        ep.integrate()
        t2 = time.perf_counter()
        control, physics = control + t1 - t0, physics + t2 - t1
    return {"control_s": control, "physics_s": physics, "ticks": float(ep.n_ticks)}


def bench_torque_cost(name: str) -> dict[str, float]:
    """The torque arm controller's Python cost per physics step: its call per control tick, divided by the
    tick's physics steps, against one physics step of the same model, timed on the states of one run."""
    sc, setup = _fresh(name)
    call, step, substeps = controller_and_step_s(sc, setup, f"{sc.params.force.arm}_arm")
    per_step = call / substeps
    return {"law": sc.params.force.law, "control_dt_s": sc.params.control_dt_s, "substeps": substeps,
            "controller_us_per_physics_step": per_step * 1e6, "physics_step_us": step * 1e6,
            "ratio": per_step / step}


def print_floors(r: dict[str, Any]) -> None:
    f = r["fixed"]
    print(f"\nfixed cost of a process: run-scenario --help {f['help_s']:.2f} s, --list {f['list_s']:.2f} s, "
          f"importing the runner and the task registry {f['import_runner_s']:.2f} s")
    print("\n| scenario (simulated s) | first run [s] | run again [s] | real time | physics floor [s] | ratio "
          "| budget [s] | |")
    print("|---|---|---|---|---|---|---|---|")
    for name, x in r["runs"].items():
        if "floor_s" not in x:
            continue
        ok = "within" if x["whole_s"] <= x["budget_s"] else "OVER"
        ok += "" if x.get("first_s", 0.0) <= x["budget_s"] else " (first run over)"
        print(f"| {name} ({x['sim_s']:.0f}) | {x.get('first_s', math.nan):.2f} | {x['whole_s']:.2f} | "
              f"{x['sim_s'] / x['whole_s']:.1f}x | {x['floor_s']:.2f} | {x['ratio']:.1f}x | {x['budget_s']:.2f} | {ok} |")
    for name, c in r.get("costs", {}).items():
        x = r["runs"][name]
        rest = x["whole_s"] - c["control_s"] - c["physics_s"]
        print(f"\n{name}: {x['sim_s']:.0f} s simulated in {x['whole_s']:.2f} s, {x['sim_s'] / x['whole_s']:.1f}x real "
              f"time (issue 26's target: ≥ 10x); its {c['ticks']:.0f} ticks in one process: physics and logging "
              f"{c['physics_s']:.2f} s, the controllers {c['control_s']:.2f} s (the pass's IK at docking among "
              f"them); the rest of the whole run (start, imports, planning, logging, files) {rest:.2f} s")
    for name, c in r.get("torque_law", {}).items():
        print(f"\ntorque law of {name} ({c['law']}, deciding every {c['control_dt_s'] * 1e3:.0f} ms): "
              f"{c['controller_us_per_physics_step']:.1f} µs of Python per physics step against a "
              f"{c['physics_step_us']:.1f} µs step: {c['ratio']:.2f}x (target ≤ 0.2x)")


def bench_realtime(prefix: str = "") -> dict[str, dict[str, float]]:
    """Sim seconds per wall second of every scenario that simulates (whose name starts with ``prefix``),
    headless, in this process, its IK and planning computed (the plan cache off; a process's own in-memory
    caches of a map's grids stay, as they always have)."""
    out: dict[str, dict[str, float]] = {}
    for name in scenario_files():
        if not name.startswith(prefix):
            continue
        sc = load(name)
        if simulated(sc) is None:
            continue  # no physics
        walls, sim = [], 0.0
        for _ in range(3 if name.startswith(("drive", "brick", "pick")) else 5):
            with plans_computed():  # the IK and the planning computed in every run, as the table says
                t0 = time.perf_counter()
                sim = run_task(task_of(sc), sc, ALL_CORES).sim_time_s
                walls.append(time.perf_counter() - t0)
        wall = min(walls)  # best of N: the run's own cost, least disturbed by the shared machine
        out[name] = {"sim_s": sim, "wall_s": wall, "realtime_factor": sim / wall}
    return out


def bench_wall_sizes(rows: Sequence[int] = (2, 4, 8, 16)) -> dict[str, dict[str, float]]:
    """wall-demolish with walls of 11, 22, 44 and 88 bricks (2 to 16 courses of 5): our run's wall time per
    simulated second (headless, replay and metrics included) beside raw mj_step replaying the same controls on
    the same model from the same state, and the same raw replay with MuJoCo's sleeping switched off."""
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        sc = load("wall-demolish", [f"walls.0.rows={r}"])
        task = simulated(sc)
        assert task is not None
        t0 = time.perf_counter()
        result = run_task(task, sc, ALL_CORES)
        ours = time.perf_counter() - t0
        raw = {}
        for sleep in (True, False):
            setup = task.build(sc)
            assert isinstance(setup, Built)
            ep = setup.episode
            m, d = ep.model, ep.data
            if not sleep:
                m.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
            ep.reset(sc.seed)
            controls = result.arrays["ctrl"]
            t0 = time.perf_counter()
            for u in controls:
                d.ctrl[:] = u
                mujoco.mj_step(m, d, ep.substeps)
            raw[sleep] = time.perf_counter() - t0
        n = len([name for name in result.arrays if name.startswith("pos/wall/")])
        sim = result.sim_time_s
        out[f"{n}_bricks"] = {"bricks": n, "ours_s_per_sim_s": ours / sim, "raw_mj_step_s_per_sim_s": raw[True] / sim,
                              "raw_no_sleep_s_per_sim_s": raw[False] / sim, "realtime_factor": sim / ours,
                              "knocked_fraction": float(result.metrics["knocked_fraction"])}  # type: ignore[arg-type]
    return out


def load_map_of(name: str) -> Any:
    """The original map of a plan scenario."""
    p = load(name).params
    return load_occupancy(map_path(p.map), p.map.resolution_m_per_px, p.map.origin_m)


def _plans(name: str, seeds: int, overrides: tuple[str, ...] = ()) -> tuple[list[float], list[float], float]:
    """Planning wall times and path lengths of a plan scenario over seeds 0..N-1, and the optimum (the
    reference on the same C-space and check)."""
    sc = load(name, list(overrides))
    times, lengths, optimum = [], [], float("nan")
    with plans_computed():
        for seed in range(seeds):
            m = make_plan(sc.params, sc.source, seed, 0.0).metrics
            times.append(m.planning_wall_s)
            lengths.append(m.path_length_m if m.path_length_m is not None else float("nan"))
            optimum = m.optimal_length_m if m.optimal_length_m is not None else float("nan")
    return times, lengths, optimum


@contextlib.contextmanager
def plans_computed() -> Iterator[None]:
    """The plan cache off (``DEZNIRO_CACHE_DIR=off``) inside: a planner's benchmark times its planning, not
    a read of the answer it kept on disk the last time the bench ran."""
    before = os.environ.get("DEZNIRO_CACHE_DIR")
    os.environ["DEZNIRO_CACHE_DIR"] = "off"
    try:
        yield
    finally:
        if before is None:
            del os.environ["DEZNIRO_CACHE_DIR"]
        else:
            os.environ["DEZNIRO_CACHE_DIR"] = before


def bench_many_queries(repeats: int = 3) -> dict[str, float]:
    """The lab's one roadmap for many queries (``plan-prm-many-queries``), best of ``repeats``: a query on the
    built roadmap (join start and goal, Dijkstra to the goal), the one search from the start that serves the
    further goals, and each further goal on average [s]."""
    sc = load("plan-prm-many-queries")
    best: dict[str, float] = {}
    with plans_computed():
        for _ in range(repeats):
            m = make_plan(sc.params, sc.source, sc.seed, 0.0).metrics.planner
            for key in ("first_query_wall_s", "start_tree_wall_s", "per_goal_wall_s"):
                best[key] = min(best.get(key, math.inf), float(getattr(m.many, key)))
    return {**best, "query_over_goal": best["first_query_wall_s"] / best["per_goal_wall_s"]}


def bench_planning() -> dict[str, dict[str, float]]:
    """Planning wall time on the lab's map, ours (the exact disc check; the lab's pixel check for one row)
    and OMPL's (the pixel check) on the same start and goal, in this one process run: the lab's PRM (2000
    samples, 1-5 m edges) checked and lazy, Gaussian PRM, RRT-Connect + shortcut; then the time to a path
    within 2 % of the optimum: our lazy PRM + shortcut at the fewest samples (of 250..2000) whose median path
    is within 2 %, our RRT-Connect + shortcut (restarted until one is: median time / fraction of seeds within
    2 %), and OMPL's PRM, PRM* and BIT* told to stop at 1.02 x the optimum."""
    out: dict[str, dict[str, float]] = {}
    x0, x1, y0, y1 = load_map_of("plan-rrt-connect").extent_m
    ompl_range = 0.2 * math.hypot(x1 - x0, y1 - y0)  # OMPL's default range: a fifth of the space's extent
    for label, name, overrides in (
            ("plan-prm", "plan-prm", ()), ("plan-prm-lazy", "plan-prm-lazy", ()),
            ("plan-prm-lab-pixels", "plan-prm-lab-pixels", ()), ("plan-prm-gaussian", "plan-prm-gaussian", ()),
            ("plan-rrt-connect", "plan-rrt-connect", ()),
            ("plan-rrt-connect, OMPL's range", "plan-rrt-connect", (f"rrt.step_m={ompl_range:.4f}",))):
        times, lengths, optimum = _plans(name, 20 if name == "plan-rrt-connect" else 5, overrides)
        out[label] = {"solve_s": statistics.median(times), "length_m": statistics.median(lengths),
                      "optimal_m": optimum}
    out["plan-rrt-connect, OMPL's range"]["step_m"] = ompl_range
    optimum = out["plan-prm"]["optimal_m"]
    for samples in (250, 500, 1000, 2000):
        times, lengths, _ = _plans("plan-prm-lazy", 5, (f"prm.samples={samples}", "planner.smooth=true"))
        if statistics.median(lengths) <= 1.02 * optimum:
            out["plan-prm-lazy+shortcut to 2 %"] = {"solve_s": statistics.median(times), "samples": samples,
                                                    "length_m": statistics.median(lengths), "optimal_m": optimum}
            break
    times, lengths, _ = _plans("plan-rrt-connect", 20)
    within = sum(length <= 1.02 * optimum for length in lengths) / len(lengths)
    out["plan-rrt-connect to 2 %"] = {
        "solve_s": statistics.median(times) / within if within else float("inf"), "within_2pct": within,
        "length_m": statistics.median(lengths), "optimal_m": optimum}
    out["plan-prm-many-queries"] = bench_many_queries()
    pixel_optimum = out["plan-prm-lab-pixels"]["optimal_m"]
    script = Path(__file__).with_name("ompl_bench.py")
    try:
        proc = subprocess.run([sys.executable, str(script), str(pixel_optimum)], capture_output=True, text=True,
                              timeout=600, check=False)
        ompl = json.loads(proc.stdout.strip().splitlines()[-1]) if proc.returncode == 0 else None
    except (subprocess.TimeoutExpired, json.JSONDecodeError, IndexError):
        ompl = None
    for name, result in (ompl or {}).items():
        out[f"ompl-{name}"] = {**result, "optimal_m": pixel_optimum}
    if ompl is None:
        out["ompl"] = {"note": "OMPL not installed (pip install ompl): its rows are skipped"}  # type: ignore[dict-item]
    return out


def print_planning(section: dict[str, dict[str, float]]) -> None:
    print("\n| planner (lab map, start to goal) | solve time [s] | path length [m] | optimum [m] |")
    print("|---|---|---|---|")
    for name, r in section.items():
        if name == "plan-prm-many-queries":
            continue  # printed below
        if "solve_s" in r:
            extra = f" ({r['samples']:.0f} samples)" if "samples" in r else ""
            extra += f" ({100 * r['within_2pct']:.0f} % of runs within 2 %)" if "within_2pct" in r else ""
            extra += f" (step {r['step_m']:.2f} m)" if "step_m" in r else ""
            extra += f" (range {r['range_m']:.2f} m)" if "range_m" in r else ""
            print(f"| {name}{extra} | {r['solve_s']:.4f} | {r['length_m']:.2f} | {r['optimal_m']:.2f} |")
        else:
            print(f"| {name} | {r.get('note')} | | |")
    many = section.get("plan-prm-many-queries")
    if many:
        print(f"\none roadmap, many queries: a query {1e3 * many['first_query_wall_s']:.1f} ms, the search from the "
              f"start {1e3 * many['start_tree_wall_s']:.1f} ms, a further goal {1e3 * many['per_goal_wall_s']:.2f} ms "
              f"({many['query_over_goal']:.0f}x less than a query)")


def bench_robustness(name: str = "brick-pass", seeds: int = 20) -> dict[str, Any]:
    """Success rate over seeds 1..N, each perturbing the brick's start pose within the file's bounds
    (brick-pass: ±1 cm, ±5° yaw; wall-demolish: ±5 mm, ±3°)."""
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(1, seeds + 1):
            out = Path(tmp) / str(seed)
            out.mkdir()
            report = execute(load(name, [f"seed={seed}"]), out, video=False)
            if not report.metrics["success"]:
                failures.append({"seed": seed, "reason": report.metrics.get("reason")})
    return {"scenario": name, "seeds": seeds, "succeeded": seeds - len(failures), "failures": failures}


def bench_video(name: str = "arm-pid", frames: int = 90) -> dict[str, Any]:
    """Recorder cost per frame against bare update_scene + render at the same settings and states."""
    sc, setup = _fresh(name)
    setup.episode.reset(sc.seed)
    m, d = setup.episode.model, setup.episode.data
    rng = np.random.default_rng(0)
    states = np.tile(d.qpos, (frames, 1)) + rng.uniform(-0.3, 0.3, (frames, m.nq))
    renderer = make_renderer(m, sc.params.video)
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, sc.params.video.camera)
    bare, ours = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(3):
            t0 = time.perf_counter()
            for q in states:
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
                renderer.update_scene(d, camera=cam)
                renderer.render()
            bare.append((time.perf_counter() - t0) / frames)

            rec = VideoRecorder(Path(tmp) / f"v{rep}.mp4", sc.params.video)
            d.time = 0.0
            rec.reset(m, d, frames)
            t0 = time.perf_counter()
            for i, q in enumerate(states):
                d.qpos[:] = q
                d.time = i / sc.params.video.fps
                mujoco.mj_kinematics(m, d)
                rec(d)
            ours.append((time.perf_counter() - t0) / frames)
            assert rec.frames == frames, "the recorder skipped frames: the comparison would be unfair"
            rec.finish()  # the encoder's flush is not a per-frame cost
    renderer.close()
    b, o = statistics.median(bare), statistics.median(ours)
    v = sc.params.video
    return {"bare_ms_per_frame": b * 1e3, "recorder_ms_per_frame": o * 1e3, "ratio": o / b,
            "settings": f"{v.width}x{v.height}, shadows {v.shadows}, reflections {v.reflections}"}


def bench_sweeps(runs: int = 200, name: str = "arm-pid") -> dict[str, Any]:
    """``runs`` headless runs of ``name`` through run-sweep's machinery (each its own folder, as a user's sweep):
    runs per minute on 1 and 2 local workers, the same through Ray on this machine, and the fixed cost of a run
    (worker process start, model build, writing the folder) beside the simulated work."""
    plan = make_sweep_plan(name, seeds=f"0..{runs - 1}")
    out: dict[str, Any] = {"runs": runs, "scenario": name}
    root = Path(tempfile.mkdtemp(prefix="dezniro-bench-sweep-"))
    try:
        for label, make in (("local_1", lambda: LocalBackend(1)), ("local_2", lambda: LocalBackend(2)),
                            ("ray_2", lambda: RayBackend(jobs=2))):
            try:
                t0 = time.perf_counter()
                backend = make()
                started = time.perf_counter()
            except Exception as err:  # noqa: BLE001 - Ray missing: its row is skipped
                out[label] = {"skipped": str(err)}
                continue
            folder = root / label
            folder.mkdir()
            try:
                result = run_sweep(plan, backend, folder)
            finally:
                backend.close()
            wall = result.wall_s
            out[label] = {"wall_s": wall, "runs_per_min": 60.0 * runs / wall, "start_s": started - t0,
                          "succeeded": result.count("succeeded")}
        out["speedup_2_vs_1"] = out["local_1"]["wall_s"] / out["local_2"]["wall_s"]
        if "wall_s" in out["ray_2"]:
            out["ray_overhead"] = out["ray_2"]["wall_s"] / out["local_2"]["wall_s"] - 1.0
        # the fixed cost of one run, in this process
        sc = load(name)
        task = task_of(sc)
        simulating = simulated(sc)
        assert simulating is not None
        n = 10
        t0 = time.perf_counter()
        for _ in range(n):
            simulating.build(sc)
        build = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        for _ in range(n):
            run_task(task, sc, HEADLESS)
        run = (time.perf_counter() - t0) / n
        executed = {}
        for outputs in ("lean", "full"):
            t0 = time.perf_counter()
            for k in range(n):
                d = root / f"one-{outputs}-{k}"
                d.mkdir()
                execute(sc, d, video=False, index=False, outputs=outputs)  # type: ignore[arg-type]
            executed[outputs] = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        for _ in range(3):
            subprocess.run([sys.executable, "-c", "import dezniro.campaign.sweep, dezniro.tasks"], check=True)
        start = (time.perf_counter() - t0) / 3
        out["per_run"] = {"process_start_s": start, "model_build_s": build, "simulate_and_measure_s": run - build,
                          "write_folder_s": executed["lean"] - run, "write_full_folder_s": executed["full"] - run,
                          "total_s": executed["lean"]}
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return out


def bench_campaign(runs: int = 1000, name: str = "arm-pid", workers: int = 2) -> dict[str, Any]:
    """A long campaign holds: ``runs`` runs of ``name`` through run-sweep's machinery on ``workers`` local
    workers, every run's folder complete, and each worker's resident memory from its run at the tenth of the
    campaign to its last (growth: a leak per run would show as MB per 1,000 runs)."""
    plan = make_sweep_plan(name, seeds=f"0..{runs - 1}")
    root = Path(tempfile.mkdtemp(prefix="dezniro-bench-campaign-"))
    try:
        backend = LocalBackend(workers)
        try:
            result = run_sweep(plan, backend, root)
        finally:
            backend.close()
        by_run = {r["run"]: r for r in result.rows}
        complete = sum((root / r["folder"] / "metrics.json").is_file() and (root / r["folder"] / "run.json").is_file()
                       for r in result.rows)
        memory: dict[int, list[float]] = {}
        tenth = runs // 10
        for order, index in enumerate(result.finished):
            w = by_run[index].get("worker") or {}
            if order >= tenth and w.get("rss_mb") is not None:
                memory.setdefault(int(w["pid"]), []).append(float(w["rss_mb"]))
        growth = {str(pid): rss[-1] - rss[0] for pid, rss in memory.items()}
        return {"runs": runs, "scenario": name, "workers": workers, "wall_s": result.wall_s,
                "runs_per_min": 60.0 * runs / result.wall_s, "succeeded": result.count("succeeded"),
                "folders_complete": int(complete),
                "rss_mb_at_tenth": {str(pid): rss[0] for pid, rss in memory.items()},
                "rss_mb_at_end": {str(pid): rss[-1] for pid, rss in memory.items()},
                "rss_growth_mb": growth, "max_rss_growth_mb": max(growth.values()) if growth else None}
    finally:
        shutil.rmtree(root, ignore_errors=True)


def print_campaign(r: dict[str, Any]) -> None:
    print(f"\n| campaign: {r['runs']} {r['scenario']} runs on {r['workers']} local workers | value | target |")
    print("|---|---|---|")
    print(f"| runs per minute | {r['runs_per_min']:.0f} ({r['wall_s']:.0f} s) | |")
    print(f"| runs succeeded / folders complete | {r['succeeded']} / {r['folders_complete']} | {r['runs']} / "
          f"{r['runs']} |")
    for pid, growth in r["rss_growth_mb"].items():
        print(f"| worker {pid}: resident memory at run {r['runs'] // 10} → the end | "
              f"{r['rss_mb_at_tenth'][pid]:.0f} → {r['rss_mb_at_end'][pid]:.0f} MB ({growth:+.1f} MB) | < 50 MB |")


def print_sweeps(r: dict[str, Any]) -> None:
    print(f"\n| sweep of {r['runs']} {r['scenario']} runs, headless | wall [s] | runs per minute | ratio | target |")
    print("|---|---|---|---|---|")
    print(f"| local pool, 1 worker | {r['local_1']['wall_s']:.1f} | {r['local_1']['runs_per_min']:.0f} | | |")
    print(f"| local pool, 2 workers | {r['local_2']['wall_s']:.1f} | {r['local_2']['runs_per_min']:.0f} | "
          f"{r['speedup_2_vs_1']:.2f}x of 1 worker | ≥ 1.8x |")
    if "ray_overhead" in r:
        print(f"| Ray on this machine, 2 CPUs (start {r['ray_2']['start_s']:.1f} s not counted) | "
              f"{r['ray_2']['wall_s']:.1f} | {r['ray_2']['runs_per_min']:.0f} | overhead "
              f"{100 * r['ray_overhead']:+.0f} % vs the local pool | ≤ 15 % |")
    p = r["per_run"]
    print(f"\nper run: worker process start {p['process_start_s']:.2f} s (once per worker, not per run), model "
          f"build {p['model_build_s']:.3f} s, simulate and measure {p['simulate_and_measure_s']:.3f} s, write the "
          f"lean folder {p['write_folder_s']:.3f} s (a full one: {p.get('write_full_folder_s', math.nan):.3f} s): "
          f"{p['total_s']:.3f} s a run in all")


def print_drives(loop_section: dict[str, float], realtime: dict[str, dict[str, float]]) -> None:
    """The drives' real-time factors beside the ceiling raw mj_step sets on the same model."""
    sc = load("drive-prm")
    ceiling = sc.params.control_dt_s / (loop_section["raw_mj_step_us_per_tick"] * 1e-6)
    print(f"drive-prm: our loop {loop_section['ours_us_per_tick']:.0f} µs a tick, raw mj_step "
          f"{loop_section['raw_mj_step_us_per_tick']:.0f} µs ({loop_section['ratio_vs_mj_step']:.2f}x); physics alone "
          f"caps a drive at {ceiling:.0f}x real time\n")
    print("| drive | sim time / wall time | target |")
    print("|---|---|---|")
    for name, r in realtime.items():
        print(f"| {name} | {r['realtime_factor']:.0f}x ({r['sim_s']:.0f} s in {r['wall_s']:.3f} s) | ≥ 80x |")


def print_interact(sections: dict[str, Any], realtime: dict[str, dict[str, float]]) -> None:
    for label, what in (("pinv", "twist + J+ + null space, velocity-elbow-avoid"),
                        ("pinv_circle", "twist + J+, velocity-circle"), ("mink", "mink QP, velocity-circle-mink")):
        c = sections[f"controller_{label}"]
        print(f"| velocity controller per tick, {what} (µs) | {c['controller_us_per_tick']:.1f} | one physics step "
              f"{c['physics_step_us']:.1f} | {c['ratio']:.2f}x | ≤ 3x |")
    rw = sections["robustness_wall_demolish"]
    print(f"| wall-demolish robustness (perturbed start) | {rw['succeeded']} / {rw['seeds']} seeds | | | |")
    for name, r in realtime.items():
        print(f"| {name} | {r['sim_s']:.0f} s in {r['wall_s']:.3f} s | {r['realtime_factor']:.1f}x |")
    for r in sections["wall_sizes"].values():
        print(f"| {r['bricks']} bricks | {r['ours_s_per_sim_s']:.3f} | {r['raw_mj_step_s_per_sim_s']:.3f} | "
              f"{r['raw_no_sleep_s_per_sim_s']:.3f} | {r['realtime_factor']:.1f}x | "
              f"{r['knocked_fraction'] * 100:.0f} % |")


def update_sections(out: Path, **sections: Any) -> None:
    """Replace these sections of the results file, keeping the others (a run of one section alone)."""
    previous = json.loads(out.read_text()) if out.is_file() else {}
    write_json_atomic(out, {**previous, **sections})


def write_bytecode() -> None:
    """Write the package's bytecode before anything is timed, as a person's first run does: Python writes it
    at the first import, unless ``PYTHONDONTWRITEBYTECODE`` is set (as in some shells and CI images, this
    project's among them), when every fresh process would compile each of the package's modules again
    (0.06-0.15 s a run). Timed runs then load it, as a person's runs do."""
    compileall.compile_dir(str(Path(dezniro.__file__).parent), quiet=1)


def main() -> int:
    write_bytecode()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("bench/results.json"))
    parser.add_argument("--only", choices=("sweeps", "campaign", "drives", "planning", "interact", "floors"),
                        help="run one section alone, print it and update that section of --out")
    args = parser.parse_args()
    if args.only == "floors":
        section = bench_floors()
        update_sections(args.out, floors=section)
        print_floors(section)
        return 0
    if args.only == "sweeps":
        section = bench_sweeps()
        update_sections(args.out, sweeps=section)
        print_sweeps(section)
        return 0
    if args.only == "campaign":
        section = bench_campaign()
        update_sections(args.out, campaign=section)
        print_campaign(section)
        return 0
    if args.only == "planning":
        section = bench_planning()
        update_sections(args.out, planning=section)
        print_planning(section)
        return 0
    if args.only == "interact":  # the velocity and torque scenarios, their controllers, the wall's sizes
        previous = json.loads(args.out.read_text()) if args.out.is_file() else {}
        sections: dict[str, Any] = {"controller_pinv": bench_controller_cost("velocity-elbow-avoid"),
                    "controller_pinv_circle": bench_controller_cost("velocity-circle"),
                    "controller_mink": bench_controller_cost("velocity-circle-mink")}
        realtime = {**bench_realtime("velocity-"), **bench_realtime("table-wipe"), **bench_realtime("wall-")}
        sections["wall_sizes"] = bench_wall_sizes()
        sections["robustness_wall_demolish"] = bench_robustness("wall-demolish", 10)
        update_sections(args.out, realtime={**previous.get("realtime", {}), **realtime}, **sections)
        print_interact(sections, realtime)
        return 0
    if args.only == "drives":
        previous = json.loads(args.out.read_text()) if args.out.is_file() else {}
        loop_section, realtime = bench_step_loop("drive-prm"), bench_realtime("drive-")
        update_sections(args.out, step_loop_drive_prm=loop_section,
                        realtime={**previous.get("realtime", {}), **realtime})
        print_drives(loop_section, realtime)
        return 0
    results: dict[str, Any] = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
                   f"MuJoCo {mujoco.__version__}, MUJOCO_GL={os.environ.get('MUJOCO_GL')}",
        "step_loop_arm_pid": bench_step_loop("arm-pid"),
        "step_loop_brick_pass": bench_step_loop("brick-pass"),
        "step_loop_drive_prm": bench_step_loop("drive-prm"),
        "env_arm_pid": bench_env("arm-pid"),
        "env_brick_pass": bench_env("brick-pass"),
        "controller_pinv": bench_controller_cost("velocity-elbow-avoid"),
        "controller_pinv_circle": bench_controller_cost("velocity-circle"),
        "controller_mink": bench_controller_cost("velocity-circle-mink"),
        "realtime": bench_realtime(),
        "wall_sizes": bench_wall_sizes(),
        "robustness_brick_pass": bench_robustness(),
        "robustness_wall_demolish": bench_robustness("wall-demolish", 10),
        "planning": bench_planning(),
        "video_arm_pid": bench_video(),
        "video_brick_pass": bench_video("brick-pass"),
        "sweeps": bench_sweeps(),
        "campaign": bench_campaign(),
        "floors": bench_floors(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out, results)
    s, v = results["step_loop_arm_pid"], results["video_arm_pid"]
    s2, v2, rb = results["step_loop_brick_pass"], results["video_brick_pass"], results["robustness_brick_pass"]
    print(f"machine: {results['machine']}\n")
    print("| measure | ours | reference | ratio | target |")
    print("|---|---|---|---|---|")
    for label, r in (("arm-pid", s), ("brick-pass", s2)):
        print(f"| step loop, {label} headless (µs/tick) | {r['ours_us_per_tick']:.2f} | raw mj_step "
              f"{r['raw_mj_step_us_per_tick']:.2f} | {r['ratio_vs_mj_step']:.2f}x | |")
    rows = (("pinv", "twist + J+ + null space, velocity-elbow-avoid"), ("pinv_circle", "twist + J+, velocity-circle"),
            ("mink", "mink QP, velocity-circle-mink"))
    for label, what in rows:
        c = results[f"controller_{label}"]
        print(f"| velocity controller per tick, {what} (µs) | {c['controller_us_per_tick']:.1f} | one physics step "
              f"{c['physics_step_us']:.1f} | {c['ratio']:.2f}x | ≤ 3x |")
    for label in ("arm_pid", "brick_pass"):
        e = results[f"env_{label}"]
        print(f"| dm_env step, {label.replace('_', '-')} (µs/step) | {e['env_us_per_step']:.1f} | plain episode "
              f"{e['plain_us_per_step']:.1f} | {e['ratio']:.2f}x | ≤ 1.3x |")
    print(f"| video, arm-pid, {v['settings']} (ms/frame) | {v['recorder_ms_per_frame']:.1f} | bare render "
          f"{v['bare_ms_per_frame']:.1f} | {v['ratio']:.2f}x | ≤ 1.15x |")
    print(f"| video, brick-pass, {v2['settings']} (ms/frame) | {v2['recorder_ms_per_frame']:.1f} | bare render "
          f"{v2['bare_ms_per_frame']:.1f} | {v2['ratio']:.2f}x | |")
    print(f"| brick-pass robustness (perturbed start) | {rb['succeeded']} / {rb['seeds']} seeds | | | ≥ 19 / 20 |")
    rw = results["robustness_wall_demolish"]
    print(f"| wall-demolish robustness (perturbed start) | {rw['succeeded']} / {rw['seeds']} seeds | | | |")
    for name, r in results["realtime"].items():
        target = {"brick-pass": "≥ 20x", "pick-place": "≥ 20x", "wall-demolish": "≥ 10x"}.get(
            name, "≥ 30x" if name.startswith("velocity") else "≥ 20x" if name.startswith("table-wipe")
            else "≥ 80x" if name.startswith("drive") else "≥ 200x")
        print(f"| {name} headless: sim time / wall time | {r['sim_s']:.0f} s in {r['wall_s']:.3f} s | | "
              f"{r['realtime_factor']:.0f}x | {target} |")
    print("\n| wall-demolish, wall of | ours [s per sim s] | raw mj_step, sleeping [s per sim s] | raw, no sleeping "
          "| real-time factor | knocked |")
    print("|---|---|---|---|---|---|")
    for r in results["wall_sizes"].values():
        print(f"| {r['bricks']} bricks | {r['ours_s_per_sim_s']:.3f} | {r['raw_mj_step_s_per_sim_s']:.3f} | "
              f"{r['raw_no_sleep_s_per_sim_s']:.3f} | {r['realtime_factor']:.1f}x | "
              f"{r['knocked_fraction'] * 100:.0f} % |")
    print_planning(results["planning"])
    print_sweeps(results["sweeps"])
    print_campaign(results["campaign"])
    print_floors(results["floors"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
