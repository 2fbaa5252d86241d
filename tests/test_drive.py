"""The planning lab's drives: driving metrics against closed forms and scipy, every planner's path driven,
bad input (one line, exit 2), a path the base cannot follow (exit 1, and where), and the comparison."""

import json
import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dezniro import runner
from dezniro.control.pure_pursuit import PurePursuit, PursuitParams
from dezniro.metrics import driving
from dezniro.paths import SCENARIOS_DIR

from dezniro.plan.grid import OccupancyMap
from dezniro.plan.paths import clearance_along, min_clearance_m
from dezniro.runner import run_task
from dezniro.scenes import arena
from dezniro.sim import loop
from dezniro.tasks import load
from dezniro.tasks.base import RunContext
from dezniro.tasks.drive import DriveTask

REPO_ROOT = Path(__file__).resolve().parent.parent

EXE = [sys.executable, "-m", "dezniro.cli"]
HEADLESS_RUN = RunContext(out_dir=None, video=False, jobs=1)


def cli(*args, cwd=REPO_ROOT):
    return subprocess.run([*EXE, *args], capture_output=True, text=True, timeout=300, cwd=cwd)


def one_line(proc, *fragments):
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for f in fragments:
        assert f in lines[0], lines[0]
    return lines[0]


# --- driving metrics against independent oracles ------------------------------------------------------------


def test_yaw_from_quaternions_equals_scipy_unwrapped():
    rng = np.random.default_rng(0)
    yaw = np.cumsum(rng.uniform(-0.3, 0.3, 500))  # winds past ±π several times
    quat_xyzw = Rotation.from_euler("z", yaw[:, None]).as_quat()
    wxyz = quat_xyzw[:, [3, 0, 1, 2]] * rng.choice([-1.0, 1.0], (500, 1))  # q and -q are the same rotation
    np.testing.assert_allclose(driving.yaw_of(wxyz), yaw, atol=1e-12)


def test_turns_of_a_square_driven_corner_by_corner():
    """Straight 2 s, turn +90° on the spot at 1 rad/s, straight, -90°, straight, +90°: three sharp turns of the
    right signs and starts; a slow drift below the turning rate is no turn."""
    dt = 0.02
    rates = [0.0] * 100 + [1.0] * 79 + [0.0] * 100 + [-1.0] * 79 + [0.0] * 100 + [1.0] * 79 + [0.0] * 50
    rate = np.array(rates) * (math.pi / 2) / (79 * dt)  # each turn exactly 90°
    t = np.arange(len(rate) + 1) * dt
    yaw = np.concatenate([[0.0], np.cumsum(rate * dt)])
    turns = driving.turns(t, yaw)
    np.testing.assert_allclose(turns.change_rad, [math.pi / 2, -math.pi / 2, math.pi / 2], atol=1e-9)
    np.testing.assert_allclose(turns.start_s, [2.0, 5.58, 9.16], atol=1e-9)
    assert turns.sharper_than(math.radians(30)) == 3 and turns.sharper_than(math.radians(95)) == 0
    drift = np.arange(1000) * 0.02 * 0.05  # 0.05 rad/s for 20 s: 57° in all, never turning
    assert len(driving.turns(np.arange(1000) * 0.02, drift).change_rad) == 0
    wiggle = 0.1 * np.sin(np.arange(1000) * 0.02 * 2.0)  # ±6° at up to 0.2 rad/s
    wiggled = driving.turns(np.arange(1000) * 0.02, wiggle)
    assert len(wiggled.change_rad) > 5 and wiggled.sharper_than() == 0


def test_a_stall_is_where_the_base_stopped_and_never_at_the_goal():
    t = np.arange(1001) * 0.02  # 20 s
    x = np.minimum(t, 8.0) * 0.5  # drives 4 m in 8 s, then stands still
    xy = np.stack([x, np.zeros_like(x)], axis=1)
    stall = driving.first_stall(t, xy, np.zeros(len(t), dtype=bool))
    # It stopped at 8 s, 4 m; the stall's window opens where the last 5 cm of motion began (0.1 s before).
    assert stall is not None and 7.9 - 1e-9 <= stall.time_s <= 8.0 and 3.95 - 1e-9 <= stall.x_m <= 4.0
    at_goal = x >= 4.0 - 1e-9
    assert driving.first_stall(t, xy, at_goal) is None, "standing at the goal is no stall"
    assert driving.first_stall(t[:200], xy[:200], np.zeros(200, dtype=bool)) is None, "never 5 s without moving"


def test_the_stall_search_finds_what_a_scan_of_every_window_finds():
    """``first_stall`` checks only the windows whose ends are close; the oracle scans every window in full."""
    def scan(t, xy, at_goal, window_s, distance_m):
        reached = np.flatnonzero(at_goal)
        end = reached[0] if reached.size else len(t)
        j = 0
        for i in range(end):
            if t[i] - t[0] < window_s:
                continue
            while t[i] - t[j] > window_s:
                j += 1
            if np.max(np.linalg.norm(xy[j : i + 1] - xy[j], axis=1)) < distance_m:
                return (float(t[j]), float(xy[j, 0]), float(xy[j, 1]))
        return None

    rng = np.random.default_rng(7)
    stalls = 0
    for _ in range(300):
        n = int(rng.integers(0, 1200))
        t = np.arange(n) * rng.choice([0.02, 0.01, 0.033]) + rng.uniform(0, 3)
        speed = rng.choice([0.0, 0.005, 0.3], size=n, p=[0.6, 0.2, 0.2])
        xy = np.cumsum(rng.normal(0, 1, (n, 2)) * speed[:, None], axis=0)
        at_goal = np.zeros(n, dtype=bool)
        if n and rng.random() < 0.3:
            at_goal[int(rng.integers(0, n)):] = True
        window, distance = float(rng.choice([5.0, 1.0, 0.3])), float(rng.choice([0.05, 0.2]))
        stall = driving.first_stall(t, xy, at_goal, window, distance)
        expected = scan(t, xy, at_goal, window, distance)
        assert (stall and (stall.time_s, stall.x_m, stall.y_m)) == expected
        stalls += expected is not None
    assert 50 < stalls < 250, "both outcomes are exercised"


def test_clearance_along_equals_the_distance_to_one_square_or_the_maps_edge():
    occ = np.zeros((100, 100), dtype=bool)
    occ[50, 50] = True  # the square [5.0, 5.1] x [5.0, 5.1] m, at least 4.9 m from the map's edges
    grid = OccupancyMap(occ, 0.1, (0.0, 0.0))
    pts = np.array([[5.05, 3.0], [3.0, 5.05], [4.0, 4.0], [5.05, 5.05]])
    expected = np.array([2.0, 2.0, math.hypot(1.0, 1.0), 0.0]) - 0.25
    np.testing.assert_allclose(clearance_along(grid, pts, 0.25), expected, atol=1e-12)
    # Nearer the map's edge than any obstacle: the edge counts (the outside of the map is occupied).
    np.testing.assert_allclose(clearance_along(grid, np.array([[0.4, 5.05]]), 0.25), [0.4 - 0.25], atol=1e-12)
    empty = OccupancyMap(np.zeros((10, 10), dtype=bool), 0.1, (0.0, 0.0))
    assert min_clearance_m(empty, np.array([[0.5, 0.3], [0.5, 0.6]]), 0.1) == pytest.approx(0.3 - 0.1)


def test_pursuit_searches_a_window_first_and_finds_the_same_point():
    """The windowed lookahead search commands exactly what a search of the whole remaining path does."""
    rng = np.random.default_rng(1)
    path = np.cumsum(rng.uniform(-1.0, 1.5, (40, 2)), axis=0)
    params = PursuitParams(0.6, 0.6, 0.05, 0.1, 0.6)
    windowed, whole = PurePursuit(path, params), PurePursuit(path, params)
    whole._window = len(whole.path)

    class Data:
        qpos = np.zeros(7)

    for pursuit in (windowed, whole):
        pursuit._qadr, pursuit._qpos, pursuit._progress = 0, Data.qpos, 0
    for k in range(400):
        i = min(len(windowed.path) - 1, k * 3)
        Data.qpos[:2] = windowed.path[i] + rng.normal(0, 0.3, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        Data.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        assert windowed(Data) == whole(Data)
        assert windowed._progress == whole._progress


# --- the drives, end to end ----------------------------------------------------------------------------------


def test_the_base_rolls_on_its_wheels_and_ramps_its_commands():
    """Driven, the base moves at its wheels' rim speed (no slip, to 1 cm/s, as a 1 m/s² ramp on a μ = 1.2
    floor should) and each wheel command changes by at most the ramp per tick. With the implicitfast
    integrator the base outran its wheels by up to 0.19 m/s at each speed change (its implicit actuator
    damping is applied after the contact solve); the arena's discrete integrator solves them together."""
    sc = load("drive-prm")
    setup = DriveTask().build(sc)
    loop.run(setup.episode, setup.controller(), sc.seed)
    arrays = setup.logger.arrays()
    m = setup.episode.model
    q, v, u = arrays["qpos"], arrays["qvel"], arrays["ctrl"]
    wheels = [m.joint(f"base/{w}") for w in ("wheel_left", "wheel_right")]
    radius = float(m.geom_size[m.geom("base/wheel_left").id][0])
    yaw = 2 * np.arctan2(q[:, 6], q[:, 3])
    forward = v[:, 0] * np.cos(yaw) + v[:, 1] * np.sin(yaw)
    rim = radius * (v[:, wheels[0].dofadr[0]] + v[:, wheels[1].dofadr[0]]) / 2
    assert np.abs(forward - rim).max() < 0.01
    ramp = sc.params.drive.max_accel_m_s2 / radius * sc.params.control_dt_s
    assert np.abs(np.diff(u, axis=0)).max() <= ramp + 1e-9
    assert np.abs(u[0]).max() <= ramp + 1e-9, "from rest"
    cruise = sc.params.drive.speed_m_s / radius
    assert np.abs(u.mean(axis=1)).max() == pytest.approx(cruise, rel=1e-6), "it reaches cruise"


def test_the_drive_is_converged_in_the_timestep():
    """The arena's step (assets/scenes/arena.xml) against one five times finer: the same time to goal to
    the control tick, the same path to a centimetre."""
    coarse = run_task(DriveTask(), load("drive-prm"), HEADLESS_RUN).metrics
    step = float(re.search(r'timestep="([0-9.]+)"', arena.ARENA_FILE.read_text()).group(1))
    fine = run_task(DriveTask(), load("drive-prm", [f"physics.timestep_s={step / 5!r}"]), HEADLESS_RUN).metrics
    assert fine["reached_goal"] and coarse["reached_goal"]
    assert abs(fine["time_to_goal_s"] - coarse["time_to_goal_s"]) <= 0.02 + 1e-9
    assert abs(fine["driven_length_m"] - coarse["driven_length_m"]) <= 0.01


def drive_variant(tmp_path, sets=None, extra=(), name="bad.toml", base="drive-waypoints-1.toml"):
    text = (SCENARIOS_DIR / base).read_text()
    if sets is not None:
        text = text.replace("sets = [[[0.0, -3.37], [2.72, -3.37], [2.72, 8.0]]]", f"sets = {sets}")
    path = tmp_path / name
    path.write_text(text + "\n".join(extra))
    return str(path)


def test_a_waypoint_inside_an_obstacle_is_one_line_naming_it(tmp_path):
    path = drive_variant(tmp_path, "[[[0.0, -3.37], [-3.0, -3.37], [2.72, 8.0]]]")  # x = -3 is the long wall
    one_line(cli(path, "--no-video"), "bad.toml", "key 'waypoints.sets[0][1]'", "(-3, -3.37) m", "inside an obstacle")


def test_an_empty_waypoint_set_is_one_line(tmp_path):
    one_line(cli(drive_variant(tmp_path, "[[]]"), "--no-video"), "key 'waypoints.sets[0]'", "expected at least 1 items")


def test_a_path_file_must_run_from_the_start_to_the_goal(tmp_path):
    csv = tmp_path / "path.csv"
    csv.write_text("x_m,y_m\n0.5,-6.0\n8.0,8.0\n")
    args = ["drive-prm", "--no-video", "--set", "planner.kind='path'", "--set", f"path.file='{csv}'"]
    one_line(cli(*args), "drive-prm.toml", "key 'path.file'", "must start at query.start_m = (0, -6) m")
    csv.write_text("x_m,y_m\n0.0,-6.0\n")
    one_line(cli(*args), "key 'path.file'", "at least two finite points")
    csv.write_text("x,y\n0.0,-6.0\n8.0,8.0\n")
    one_line(cli(*args), "key 'path.file'", "header 'x_m,y_m'")
    one_line(cli(*args[:-1], f"path.file='{tmp_path / 'none.csv'}'"), "key 'path.file'", "cannot read")
    csv.write_text("x_m,y_m\n0.0,-6.0\n-3.0,0.0\n8.0,8.0\n")
    one_line(cli(*args), "key 'path.file'", "point 2 (-3, 0) m lies inside an obstacle")


def test_a_path_written_by_a_run_drives_as_the_run_did(tmp_path):
    """drive-prm's path.csv, driven again as a path file: the same path (to the CSV's 6 decimals, 2e-7 m), the
    same drive. Both the controller and the start are continuous: before the base started at its resting depth,
    the 1e-9 difference in its start heading decided whether a wheel touched the floor in the first step, and
    the two drives parted by centimetres."""
    (tmp_path / "a").mkdir()
    first = runner.execute(load("drive-prm"), tmp_path / "a", video=False).metrics
    proc = cli("drive-prm", "--no-video", "--out", str(tmp_path / "b"), "--set", "planner.kind='path'",
               "--set", f"path.file='{tmp_path / 'a' / 'path.csv'}'", "--set", "planner.smooth=false")
    assert proc.returncode == 0, proc.stderr
    again = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert again["file_path_valid"] is True and "roadmap_edges" in first and "roadmap_edges" not in again  # no PRM
    assert again["path_length_m"] == pytest.approx(first["path_length_m"], abs=1e-5)
    assert again["time_to_goal_s"] == first["time_to_goal_s"]
    a, b = np.load(tmp_path / "a" / "trajectory.npz"), np.load(tmp_path / "b" / "trajectory.npz")
    np.testing.assert_allclose(a["pos/base/center"], b["pos/base/center"], atol=1e-5)


def test_a_path_the_base_cannot_follow_fails_saying_where(tmp_path):
    """A 3 m lookahead cuts set 1's first corner into the wall: MuJoCo's contact ends the drive's success, and
    the reason says when and where it touched and where the base then stalled."""
    out = tmp_path / "o"
    proc = cli("drive-waypoints-1", "--no-video", "--out", str(out), "--set", "drive.lookahead_m=3.0")
    assert proc.returncode == 1, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["success"] is False and m["reached_goal"] is False and m["base_obstacle_contacts"] > 0
    assert m["first_contact_s"] > 0 and m["stalled"] is True and m["stall_s"] >= m["first_contact_s"] - 5.0
    assert m["driven_min_clearance_m"] < 0.0
    assert "touched an obstacle at t = " in m["reason"] and "the base stalled at (" in m["reason"]
    # The place named is where the base's log has it at that time.
    log = np.load(out / "trajectory.npz")
    i = int(np.argmin(np.abs(log["time"] - m["first_contact_s"])))
    assert log["contacts/base_obstacle"][i] > 0 and log["contacts/base_obstacle"][:i].max() == 0
    assert f"({log['pos/base/center'][i, 0]:.2f}, {log['pos/base/center'][i, 1]:.2f}) m" in m["reason"]


def test_set_1_turns_three_times_and_the_reference_drives_the_shortest(tmp_path):
    """The drive metrics as the lab would read them: the first hand set has three right-angle corners (three
    turns sharper than 30°, at the corners); the reference is the shortest planned path."""
    waypoints = runner.execute(load("drive-waypoints-1"), tmp_path, video=False).metrics
    assert waypoints["sharp_turns"] == 3 and waypoints["path_length_m"] == pytest.approx(22.0, abs=0.005)
    assert waypoints["driven_length_m"] < waypoints["path_length_m"], "pursuit cuts the corners"


# --- the comparison ------------------------------------------------------------------------------------------


def compare_file(tmp_path, drives, claims=(), name="cmp.toml"):
    lines = ['description = "a test"', 'task = "drive-compare"', f"drives = {json.dumps(list(drives))}"]
    for faster, slower in claims:
        lines += ["[[claims]]", f'faster = "{faster}"', f'slower = "{slower}"']
    lines += ["[[success]]", 'metric = "drives_reached_goal"', "min = 1"]
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def test_compare_ranks_by_time_and_judges_a_claim_either_way(tmp_path):
    """Two drives and the lab's claim stated both ways round: one agrees, the other disagrees, from the same
    measurements; the table and CSV rank by time to goal."""
    path = compare_file(tmp_path, ["drive-waypoints-1", "drive-waypoints-2"],
                        [("drive-waypoints-2", "drive-waypoints-1"), ("drive-waypoints-1", "drive-waypoints-2")])
    out = tmp_path / "o"
    assert cli(path, "--out", str(out)).returncode == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["drive_1_time_to_goal_s"] > m["drive_2_time_to_goal_s"]
    assert (m["drive_1_rank"], m["drive_2_rank"]) == (2, 1) and m["fastest"] == "drive-waypoints-2"
    assert m["claim_1_agrees"] is True and m["claim_2_agrees"] is False
    assert m["claim_1_margin_s"] == pytest.approx(m["drive_1_time_to_goal_s"] - m["drive_2_time_to_goal_s"])
    assert (m["claims_agreeing"], m["claims_disagreeing"]) == (1, 1)
    beyond = m["drive_1_time_beyond_cruise_s"] - m["drive_2_time_beyond_cruise_s"]
    assert m["claim_1_from_turning_s"] == pytest.approx(beyond)
    assert m["claim_2_from_turning_s"] == pytest.approx(-m["claim_1_from_turning_s"])
    table = (out / "drive_compare.md").read_text()
    assert table.index("`drive-waypoints-2`") < table.index("`drive-waypoints-1`") and "**disagrees**" in table
    rows = (out / "drive_compare.csv").read_text().strip().splitlines()
    assert len(rows) == 3 and rows[1].startswith("1,drive-waypoints-2,")
    labels = [g.get("data-label").split(":")[0] for g in ET.parse(out / "drive_compare.svg").iter(
        "{http://www.w3.org/2000/svg}g") if g.get("class") == "series"]
    assert labels == ["drive-waypoints-2", "drive-waypoints-1"], "every track drawn, fastest first"


def test_compare_refuses_what_it_cannot_compare(tmp_path):
    other_goal = drive_variant(tmp_path, extra=[], name="other.toml", base="drive-prm.toml")
    text = open(other_goal).read().replace("goal_m = [8.0, 8.0]", "goal_m = [7.0, 8.0]")
    open(other_goal, "w").write(text)
    one_line(cli(compare_file(tmp_path, ["drive-prm", other_goal])), "cmp.toml", "key 'drives[1]'",
             "another map or query")
    one_line(cli(compare_file(tmp_path, ["drive-prm", "plan-prm"])), "key 'drives[1]'", "key 'task'")
    one_line(cli(compare_file(tmp_path, ["drive-prm", str(tmp_path / "cmp.toml")])), "key 'drives[1]'", "key 'task'")
    one_line(cli(compare_file(tmp_path, ["drive-prm", "drive-reference"], [("drive-prm", "drive-rrt-connect")])),
             "key 'claims[0].slower'", "expected one of the drives")
