"""Benchmarks for `make bench`: ratios measured within one run, so a noisy shared machine cancels out.

1. Step loop overhead: our loop (controller + trajectory logger) against raw ``mj_step`` on the same model
   and the same state, interleaved A/B/A/B, medians reported.
2. Sim time over wall time of every scenario, headless (simulation and metrics; no plots, no files).
3. Video cost per frame: our recorder (render + hand-off to the x264 process) against bare
   ``mujoco.Renderer`` update_scene + render at the same settings.

Writes a JSON file and prints a Markdown table for the README.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import dezniro  # noqa: F401  (chooses the GL backend before mujoco loads)
import mujoco
import numpy as np

from dezniro.io import write_json_atomic
from dezniro.runner import execute
from dezniro.sim.episode import simulate
from dezniro.scenario import load, scenario_files
from dezniro.sim import loop
from dezniro.sim.observers import TrajectoryLogger
from dezniro.sim.video import VideoRecorder, make_renderer
from dezniro.tasks.arm import ArmTargetsTask
from dezniro.tasks.gain_sweep import row_scenario, simulate_rows
from dezniro.tasks.manipulate import ManipulateTask
from dezniro.tasks.plan import DriveTask, PlanTask

REPEATS = 7


def _episode(sc):  # type: ignore[no-untyped-def]
    if sc.common.task == "manipulate":
        return ManipulateTask().episode(sc)[0]
    return ArmTargetsTask().episode(sc)[0]


def bench_step_loop(name: str) -> dict[str, float]:
    """Per-tick cost of our loop against a bare Python loop of mj_step replaying the same controls.

    The raw loop replays the controls our run logged, from the same start state, so both integrate the
    very same trajectory (the same contacts, the same solver work); the final states are checked equal.
    """
    sc = load(name)
    n_ticks = round(sc.common.duration_s / sc.common.control_dt_s)
    ours, raw = [], []
    for _ in range(REPEATS if sc.common.task != "manipulate" else 3):
        episode = _episode(sc)
        logger = TrajectoryLogger(sites=episode.log_sites)
        t0 = time.perf_counter()
        loop.run(episode.model, episode.data, episode.controller, [logger], sc.common.duration_s,
                 sc.common.control_dt_s)
        ours.append((time.perf_counter() - t0) / n_ticks)
        final = episode.data.qpos.copy()
        controls = list(logger.field("ctrl")[:n_ticks].copy())

        episode = _episode(sc)
        m, d = episode.model, episode.data
        n_sub = loop.substeps(m, sc.common.control_dt_s)
        step, ctrl = mujoco.mj_step, d.ctrl
        t0 = time.perf_counter()
        for u in controls:
            ctrl[:] = u
            step(m, d, n_sub)
        raw.append((time.perf_counter() - t0) / n_ticks)
        assert np.array_equal(d.qpos, final), "the raw replay must integrate the same trajectory"
    o, r = statistics.median(ours), statistics.median(raw)
    ratios = [a / b for a, b in zip(ours, raw)]
    return {"ours_us_per_tick": o * 1e6, "raw_mj_step_us_per_tick": r * 1e6,
            "ratio_vs_mj_step": statistics.median(ratios)}


def bench_realtime() -> dict[str, dict[str, float]]:
    """Sim seconds per wall second of every scenario that simulates, headless (planning included for drive)."""
    out: dict[str, dict[str, float]] = {}
    jobs = os.cpu_count() or 1
    for name in scenario_files():
        sc = load(name)
        if sc.common.task == "plan":
            continue  # no physics
        walls = []
        for _ in range(5 if sc.common.task not in ("drive", "manipulate") else 3):
            t0 = time.perf_counter()
            if sc.common.task == "arm-targets":
                ArmTargetsTask().measure(sc, None)
                sim = sc.common.duration_s
            elif sc.common.task == "drive":
                DriveTask().measure(sc, None)
                sim = sc.common.duration_s
            elif sc.common.task == "manipulate":
                episode = ManipulateTask().episode(sc)[0]
                simulate(episode, sc.common.duration_s, sc.common.control_dt_s)
                sim = sc.common.duration_s
            else:
                rows = [row_scenario(sc, row) for row in sc.params.sweep.rows]
                simulate_rows(rows, jobs)
                sim = sc.common.duration_s * len(rows)
            walls.append(time.perf_counter() - t0)
        wall = min(walls)  # best of 5: the run's own cost, least disturbed by the shared machine
        out[name] = {"sim_s": sim, "wall_s": wall, "realtime_factor": sim / wall}
    return out


def bench_planning() -> dict[str, dict[str, float]]:
    """Planning wall time on the lab's map: our PRM (2000 samples, max_dist 5 m) built and queried, our
    RRT-Connect, and OMPL's PRM and RRTConnect on the same map, start and goal if OMPL is installed."""
    out: dict[str, dict[str, float]] = {}
    for name in ("plan-prm", "plan-prm-gaussian", "plan-rrt-connect"):
        sc = load(name)
        task = PlanTask()
        times, lengths = [], []
        for seed in range(5):
            sc_seed = dataclasses.replace(sc, common=dataclasses.replace(sc.common, seed=seed))
            plan, _, _ = task.plan(sc_seed)
            times.append(float(plan.metrics["planning_wall_s"]))  # type: ignore[arg-type]
            lengths.append(float(plan.metrics["path_length_m"] or float("nan")))  # type: ignore[arg-type]
        out[name] = {"solve_s": statistics.median(times), "length_m": statistics.median(lengths)}
    script = Path(__file__).with_name("ompl_bench.py")
    try:
        proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, check=False)
        ompl = json.loads(proc.stdout.strip().splitlines()[-1]) if proc.returncode == 0 else None
    except (subprocess.TimeoutExpired, json.JSONDecodeError, IndexError):
        ompl = None
    for name, result in (ompl or {}).items():
        out[f"ompl-{name}"] = result
    if ompl is None:
        out["ompl"] = {"note": "OMPL not installed (pip install ompl): its rows are skipped"}  # type: ignore[dict-item]
    return out


def bench_robustness(name: str = "brick-pass", seeds: int = 20) -> dict[str, Any]:
    """Success rate over seeds 1..N, each perturbing the brick's start pose (±1 cm, ±5° yaw)."""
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
    sc = load(name)
    episode = _episode(sc)
    m, d = episode.model, episode.data
    rng = np.random.default_rng(0)
    states = np.tile(d.qpos, (frames, 1)) + rng.uniform(-0.3, 0.3, (frames, m.nq))
    renderer = make_renderer(m, sc.common.video)
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, sc.common.video.camera)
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

            rec = VideoRecorder(Path(tmp) / f"v{rep}.mp4", sc.common.video)
            d.time = 0.0
            rec.reset(m, d, frames)
            t0 = time.perf_counter()
            for i, q in enumerate(states):
                d.qpos[:] = q
                d.time = i / sc.common.video.fps
                mujoco.mj_kinematics(m, d)
                rec(d)
            ours.append((time.perf_counter() - t0) / frames)
            assert rec.frames == frames, "the recorder skipped frames: the comparison would be unfair"
            rec.finish()  # the encoder's flush is not a per-frame cost
    renderer.close()
    b, o = statistics.median(bare), statistics.median(ours)
    v = sc.common.video
    return {"bare_ms_per_frame": b * 1e3, "recorder_ms_per_frame": o * 1e3, "ratio": o / b,
            "settings": f"{v.width}x{v.height}, shadows {v.shadows}, reflections {v.reflections}"}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("bench/results.json"))
    args = parser.parse_args()
    results = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
                   f"MuJoCo {mujoco.__version__}, MUJOCO_GL={os.environ.get('MUJOCO_GL')}",
        "step_loop_arm_pid": bench_step_loop("arm-pid"),
        "step_loop_brick_pass": bench_step_loop("brick-pass"),
        "realtime": bench_realtime(),
        "robustness_brick_pass": bench_robustness(),
        "planning": bench_planning(),
        "video_arm_pid": bench_video(),
        "video_brick_pass": bench_video("brick-pass"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out, results)
    s, v = results["step_loop_arm_pid"], results["video_arm_pid"]
    s2, v2, rb = results["step_loop_brick_pass"], results["video_brick_pass"], results["robustness_brick_pass"]
    print(f"machine: {results['machine']}\n")
    print("| measure | ours | reference | ratio | target |")
    print("|---|---|---|---|---|")
    print(f"| step loop, arm-pid headless (µs/tick) | {s['ours_us_per_tick']:.2f} | raw mj_step "
          f"{s['raw_mj_step_us_per_tick']:.2f} | {s['ratio_vs_mj_step']:.2f}x | ≤ 1.5x |")
    print(f"| step loop, brick-pass headless (µs/tick) | {s2['ours_us_per_tick']:.2f} | raw mj_step "
          f"{s2['raw_mj_step_us_per_tick']:.2f} | {s2['ratio_vs_mj_step']:.2f}x | ≤ 3x |")
    print(f"| video, arm-pid, {v['settings']} (ms/frame) | {v['recorder_ms_per_frame']:.1f} | bare render "
          f"{v['bare_ms_per_frame']:.1f} | {v['ratio']:.2f}x | ≤ 1.15x |")
    print(f"| video, brick-pass, {v2['settings']} (ms/frame) | {v2['recorder_ms_per_frame']:.1f} | bare render "
          f"{v2['bare_ms_per_frame']:.1f} | {v2['ratio']:.2f}x | |")
    print(f"| brick-pass robustness (perturbed start) | {rb['succeeded']} / {rb['seeds']} seeds | | | ≥ 19 / 20 |")
    for name, r in results["realtime"].items():
        target = {"drive-prm": "none set", "brick-pass": "≥ 20x", "pick-place": "≥ 20x"}.get(name, "≥ 200x")
        print(f"| {name} headless: sim time / wall time | {r['sim_s']:.0f} s in {r['wall_s']:.3f} s | | "
              f"{r['realtime_factor']:.0f}x | {target} |")
    print("\n| planner (lab map, start to goal) | solve time [s] | path length [m] |")
    print("|---|---|---|")
    for name, r in results["planning"].items():
        if "solve_s" in r:
            print(f"| {name} | {r['solve_s']:.4f} | {r['length_m']:.2f} |")
        else:
            print(f"| {name} | {r.get('note')} | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
