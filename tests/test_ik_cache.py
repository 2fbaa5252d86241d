"""Answers kept on disk (dezniro.cache): the IK's and the step sequences' (a run again reads the very bytes
mink gave, without importing mink), a map's grids, a roadmap's edges and the reference path (a plan or drive
run again imports no SciPy); a pose out of reach is remembered with its message; an unreadable entry or an
unwritable folder only means solving again."""

import json
import os

import numpy as np
import pytest
from conftest import imported_by

from dezniro.errors import UnreachablePose
from dezniro.kinematics.ik import ArmIk
from dezniro.robots.denir import arm_qpos
from dezniro.tasks import load
from dezniro.tasks.velocity import build_world

POSE = ((0.75, 0.3, 1.15), (0.0, 3.14159265, 0.0))
FAR = ((0.75, 0.5, 1.18), (-1.5707963, 0.0, 3.14159265))  # the lab's infeasible hand-over


@pytest.fixture
def model():
    return build_world(load("velocity-pick").params).spec.compile()


def solve(model, pose):
    ik = ArmIk(model)
    return ik, ik.solve(arm_qpos(model, model.qpos0), "left", *pose)


def test_a_cached_answer_is_the_solvers_to_the_bit(model, tmp_path, monkeypatch):
    monkeypatch.setenv("DEZNIRO_CACHE_DIR", "off")
    _, fresh = solve(model, POSE)
    monkeypatch.setenv("DEZNIRO_CACHE_DIR", str(tmp_path))
    first_ik, first = solve(model, POSE)
    again_ik, again = solve(model, POSE)
    assert first.tobytes() == fresh.tobytes() == again.tobytes()
    assert first_ik._solver is not None and again_ik._solver is None, "the second answer came from the disk"
    assert len(list((tmp_path / "ik").glob("*.npz"))) == 1


def test_a_pose_out_of_reach_is_remembered_with_its_message(model, tmp_path, monkeypatch):
    monkeypatch.setenv("DEZNIRO_CACHE_DIR", str(tmp_path))
    with pytest.raises(UnreachablePose) as first:
        solve(model, FAR)
    ik = ArmIk(model)
    with pytest.raises(UnreachablePose) as again:
        ik.solve(arm_qpos(model, model.qpos0), "left", *FAR)
    assert str(first.value) == str(again.value) and "residual" in str(again.value) and ik._solver is None


def test_a_broken_entry_or_an_unwritable_folder_means_solving_again(model, tmp_path, monkeypatch):
    monkeypatch.setenv("DEZNIRO_CACHE_DIR", str(tmp_path))
    _, good = solve(model, POSE)
    (entry,) = (tmp_path / "ik").glob("*.npz")
    entry.write_bytes(b"not an array")
    ik, answer = solve(model, POSE)
    assert answer.tobytes() == good.tobytes() and ik._solver is not None
    blocked = tmp_path / "file"
    blocked.write_text("a file where the folder would be")
    monkeypatch.setenv("DEZNIRO_CACHE_DIR", str(blocked))
    _, answer = solve(model, POSE)
    assert answer.tobytes() == good.tobytes()


def test_another_start_or_pose_is_another_entry(model, tmp_path, monkeypatch):
    monkeypatch.setenv("DEZNIRO_CACHE_DIR", str(tmp_path))
    ik = ArmIk(model)
    q0 = arm_qpos(model, model.qpos0)
    a = ik.solve(q0, "left", *POSE)
    b = ik.solve(q0, "left", (0.75, 0.25, 1.15), POSE[1])
    moved = q0.copy()
    moved[0] += 1e-9  # a start one nanoradian away: not the same question
    ik.solve(moved, "left", *POSE)
    assert len(list((tmp_path / "ik").glob("*.npz"))) == 3 and not np.array_equal(a, b)


def test_a_scenario_run_again_needs_no_mink_and_gives_the_same_run(tmp_path):
    """pick-place twice with one cache: the second run never imports mink, and its metrics are the first's
    to the byte (the trajectory too)."""
    env = {**os.environ, "DEZNIRO_CACHE_DIR": str(tmp_path / "cache")}
    loaded = [imported_by("pick-place", "--no-video", "--out", str(tmp_path / name), env=env)[0]
              for name in ("first", "again")]
    assert "mink" in loaded[0] and "mink" not in loaded[1]
    strip = lambda p: {k: v for k, v in json.loads(p.read_text()).items() if not k.endswith("_wall_s")}
    assert strip(tmp_path / "first" / "metrics.json") == strip(tmp_path / "again" / "metrics.json")
    a, b = np.load(tmp_path / "first" / "trajectory.npz"), np.load(tmp_path / "again" / "trajectory.npz")
    assert all(a[k].tobytes() == b[k].tobytes() for k in a.files)


def test_a_plan_run_again_reads_its_grids_roadmap_and_reference_and_imports_no_scipy(tmp_path):
    """A plan run twice with one cache: the second run imports no SciPy at all (the C-space's dilation, the
    distance field, the checked roadmap's edges and the reference path are read back), and plans and
    measures exactly what the first did."""
    env = {**os.environ, "DEZNIRO_CACHE_DIR": str(tmp_path / "cache")}
    loaded = [imported_by("plan-prm", "--out", str(tmp_path / name), env=env)[0] for name in ("first", "again")]
    assert {"scipy.ndimage", "scipy.spatial", "scipy.sparse"} <= loaded[0]
    assert not any(m.startswith("scipy") for m in loaded[1]), loaded[1]  # the roadmap and reference too
    strip = lambda p: {k: v for k, v in json.loads(p.read_text()).items() if not k.endswith("_wall_s")}
    assert strip(tmp_path / "first" / "metrics.json") == strip(tmp_path / "again" / "metrics.json")
    assert (tmp_path / "first" / "path.csv").read_bytes() == (tmp_path / "again" / "path.csv").read_bytes()


def test_a_kept_cspace_and_distance_field_equal_the_fresh_ones(tmp_path, monkeypatch):
    from dezniro.paths import ASSETS_DIR
    from dezniro.plan.clearance import DistanceField
    from dezniro.plan.grid import dilate, load_map

    grid = load_map(ASSETS_DIR / "maps" / "denir_map.png", 0.0625, (-10.1, -10.1))
    monkeypatch.setenv("DEZNIRO_CACHE_DIR", "off")
    fresh_c, fresh_f = dilate(grid, "disc", 1.0), DistanceField.of(grid)
    monkeypatch.setenv("DEZNIRO_CACHE_DIR", str(tmp_path))
    dilate(grid, "disc", 1.0), DistanceField.of(grid)  # computed and kept
    kept_c, kept_f = dilate(grid, "disc", 1.0), DistanceField.of(grid)  # read back
    assert len(list((tmp_path / "grids").glob("*.npz"))) == 2
    assert kept_c.occupied.tobytes() == fresh_c.occupied.tobytes() and kept_c.occupied.dtype == bool
    assert kept_f.distance.tobytes() == fresh_f.distance.tobytes()
    assert (kept_f.spacing_m, kept_f.origin_m) == (fresh_f.spacing_m, fresh_f.origin_m)
    square = dilate(grid, "square", 1.0)  # another footprint: another entry, another C-space
    assert square.occupied.tobytes() != fresh_c.occupied.tobytes()
    assert len(list((tmp_path / "grids").glob("*.npz"))) == 3


def test_a_drive_run_again_imports_no_scipy_and_drives_the_same(tmp_path):
    """drive-prm (lazy PRM: scipy's KD-tree and Dijkstra on a first run) twice with one cache: the second run
    imports no SciPy, and its metrics and trajectory are the first's to the byte."""
    env = {**os.environ, "DEZNIRO_CACHE_DIR": str(tmp_path / "cache")}
    loaded = [imported_by("drive-prm", "--no-video", "--out", str(tmp_path / name), env=env)[0]
              for name in ("first", "again")]
    assert {"scipy.spatial", "scipy.sparse"} <= loaded[0]
    assert not any(m.startswith("scipy") for m in loaded[1]), loaded[1]
    strip = lambda p: {k: v for k, v in json.loads(p.read_text()).items() if not k.endswith("_wall_s")}
    assert strip(tmp_path / "first" / "metrics.json") == strip(tmp_path / "again" / "metrics.json")
    a, b = np.load(tmp_path / "first" / "trajectory.npz"), np.load(tmp_path / "again" / "trajectory.npz")
    assert all(a[k].tobytes() == b[k].tobytes() for k in a.files)


def test_kept_roadmaps_and_reference_paths_equal_the_computed_ones(tmp_path, monkeypatch):
    """build_roadmap, lazy_query and reference_path read back from disk give the computed answers to the
    bit; another checker (another robot) or another query is another entry."""
    from dezniro.paths import ASSETS_DIR
    from dezniro.plan import prm
    from dezniro.plan.clearance import DiscChecker
    from dezniro.plan.grid import dilate, load_map
    from dezniro.plan.reference import reference_path

    grid = load_map(ASSETS_DIR / "maps" / "denir_map.png", 0.0625, (-10.1, -10.1))
    cspace, disc = dilate(grid, "disc", 1.0), DiscChecker(grid, 0.55)
    nodes = prm.sample_uniform(cspace, 300, np.random.default_rng(2)).accepted
    start, goal = np.array([0.0, -6.0]), np.array([8.0, 8.0])

    def answers():
        rm = prm.build_roadmap(disc, nodes, 1.0, 5.0, 0.0625)
        lazy = prm.lazy_query(disc, nodes, start, goal, 1.0, 5.0, 0.0625)
        ref = reference_path(cspace, disc, start, goal, 0.0625)
        return (rm.edges, rm.lengths, lazy.path, lazy.edges, lazy.status, np.array([lazy.cost_m, lazy.searches]),
                ref)

    monkeypatch.setenv("DEZNIRO_CACHE_DIR", "off")
    fresh = answers()
    monkeypatch.setenv("DEZNIRO_CACHE_DIR", str(tmp_path))
    answers()  # computed and kept
    assert len(list((tmp_path / "roadmap").glob("*.npz"))) == 2 and len(list((tmp_path / "reference").glob("*.npz"))) == 1
    kept = answers()  # read back
    for a, b in zip(fresh, kept):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    assert len(fresh[0]) and len(fresh[2]) and len(fresh[6])
    prm.build_roadmap(DiscChecker(grid, 0.6), nodes, 1.0, 5.0, 0.0625)  # another robot
    reference_path(cspace, disc, start, np.array([-6.0, 8.0]), 0.0625)  # another goal
    assert len(list((tmp_path / "roadmap").glob("*.npz"))) == 3 and len(list((tmp_path / "reference").glob("*.npz"))) == 2


def test_the_velocity_law_solves_with_scipys_own_lapack_without_importing_scipy(tmp_path):
    """The damped pseudoinverse's dposv is scipy.linalg.lapack.dposv itself (the same function object, so the
    same bits), loaded without SciPy's package: a velocity run again (its IK read back) imports no ``scipy``."""
    env = {**os.environ, "DEZNIRO_CACHE_DIR": str(tmp_path / "cache")}
    for name in ("first", "again"):
        loaded, proc = imported_by("velocity-circle", "--no-video", "--out", str(tmp_path / name), env=env)
        assert proc.returncode == 0, proc.stderr
    assert not any(m.startswith("scipy") for m in loaded), loaded
    check = ("import sys; from dezniro.kinematics import twist; import numpy as np; "
             "twist.dpinv(np.eye(6, 7), 1e-3); loaded = 'scipy' in sys.modules; "
             "from scipy.linalg.lapack import dposv; print(loaded, twist._dposv() is dposv)")
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["False", "True"], out


def test_the_cache_keeps_under_its_limit_removing_the_least_recently_used_first(tmp_path, monkeypatch):
    """DEZNIRO_CACHE_MB = 1 and entries of 0.35 MB in two kinds: a third and a fourth entry each remove the
    least recently used one (down to 0.8 MB), an entry read just before survives, and the kept ones read back."""
    import time

    from dezniro.cache import DiskCache

    monkeypatch.setenv("DEZNIRO_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("DEZNIRO_CACHE_MB", "1")
    a, b = DiskCache("one", b"code"), DiskCache("two", b"code")
    blob = {"x": np.arange(43_750, dtype=np.float64)}  # 0.35 MB
    keys = {name: (cache, cache.key(name.encode())) for name, cache in
            (("first", a), ("second", b), ("third", a), ("fourth", b))}
    for name in ("first", "second", "third"):
        cache, key = keys[name]
        cache.put(key, blob)
        time.sleep(0.02)
    assert len(list(tmp_path.rglob("*.npz"))) == 2  # the third put found 1.05 MB: the oldest, "first", went (0.7 MB left)
    assert a.get(keys["first"][1]) is None
    time.sleep(0.02)
    assert isinstance(a.get(keys["third"][1]), dict)  # read now: the most recently used
    time.sleep(0.02)
    cache, key = keys["fourth"]
    cache.put(key, blob)  # 1.05 MB again: "second" (unused since it was kept) goes, "third" stays
    assert b.get(keys["second"][1]) is None
    assert a.get(keys["third"][1])["x"].tobytes() == blob["x"].tobytes() and isinstance(b.get(key), dict)
    monkeypatch.setenv("DEZNIRO_CACHE_MB", "not a number")  # the default limit, 512 MB: nothing removed
    a.put(a.key(b"fifth"), blob)
    assert len(list(tmp_path.rglob("*.npz"))) == 3
