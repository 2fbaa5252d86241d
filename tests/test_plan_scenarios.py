"""Planning scenarios end to end: outputs, bad input (exit 2), no path (exit 1 with what to change)."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import deterministic_metrics

from dezniro import runner
from dezniro.errors import ScenarioError
from dezniro.paths import SCENARIOS_DIR
from dezniro.tasks import load

EXE = [sys.executable, "-m", "dezniro.cli"]
PRM = (SCENARIOS_DIR / "plan-prm.toml").read_text()


def variant(tmp_path, pattern, new, name="bad.toml"):
    text, n = re.subn(pattern, new, PRM, count=1, flags=re.MULTILINE)
    assert n == 1
    path = tmp_path / name
    path.write_text(text.replace('image = "maps/', f'image = "{SCENARIOS_DIR.parent}/assets/maps/'))
    return str(path)


def one_line(proc, *fragments):
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    for f in fragments:
        assert f in lines[0], lines[0]


def cli(*args):
    return subprocess.run([*EXE, *args], capture_output=True, text=True, timeout=300)


def test_path_csv_and_plots(tmp_path):
    report = runner.execute(load("plan-prm"), tmp_path, video=False)
    assert report.exit_code == 0
    rows = (tmp_path / "path.csv").read_text().strip().splitlines()
    assert rows[0] == "x_m,y_m"
    path = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    np.testing.assert_allclose(path[0], [0.0, -6.0])
    np.testing.assert_allclose(path[-1], [8.0, 8.0])
    m = report.metrics
    assert m["path_length_m"] == pytest.approx(np.linalg.norm(np.diff(path, axis=0), axis=1).sum(), abs=1e-5)
    assert 1.0 <= m["length_ratio"] < 1.15 and m["roadmap_edges"] > 0 and m["samples_drawn"] == 2000
    for figure in ("cspace.svg", "plan.svg"):
        assert (tmp_path / figure).stat().st_size > 0


def test_same_seed_same_plan(run_twice):
    a, b = run_twice("plan-prm")
    assert deterministic_metrics(a) == deterministic_metrics(b)
    assert (a / "path.csv").read_bytes() == (b / "path.csv").read_bytes()


def test_start_inside_an_obstacle(tmp_path):
    one_line(cli(variant(tmp_path, r"^start_m = .*$", "start_m = [6.2, 3.0]")), "bad.toml", "query.start_m",
             "(6.2, 3) m", "inside an obstacle")


def test_goal_inside_the_dilation_only(tmp_path):
    # 0.3 m from a wall: free on the map, occupied once the map is dilated by the robot's 0.5 m radius.
    one_line(cli(variant(tmp_path, r"^goal_m = .*$", "goal_m = [8.4, 0.0]")), "query.goal_m", "C-space")


def test_missing_map(tmp_path):
    one_line(cli(variant(tmp_path, r"^image = .*$", 'image = "maps/nowhere.png"')), "map.image", "no such file")


def test_non_positive_scale(tmp_path):
    one_line(cli(variant(tmp_path, r"^resolution_m_per_px = .*$", "resolution_m_per_px = 0.0")),
             "map.resolution_m_per_px", "> 0")


def test_min_dist_above_max_dist(tmp_path):
    one_line(cli(variant(tmp_path, r"^min_dist_m = .*$", "min_dist_m = 6.0")), "prm.min_dist_m", "at most")


def test_selected_planner_needs_its_section(tmp_path):
    with pytest.raises(ScenarioError, match="key 'rrt': missing"):
        load(variant(tmp_path, r'^kind = "prm"$', 'kind = "rrt-connect"'))


def test_no_path_is_a_failed_run_with_advice(tmp_path):
    out = tmp_path / "o"
    proc = cli("plan-prm", "--out", str(out), "--set", "prm.samples=5", "--set", "prm.max_dist_m=1.5")
    assert proc.returncode == 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["success"] is False and m["path_found"] is False
    assert "more samples" in m["reason"] and "max_dist_m" in m["reason"]
