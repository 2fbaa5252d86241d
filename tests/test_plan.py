"""The planning lab's maths against independent oracles: scipy's distance transform and csgraph, brute force,
closed forms, and the lab's own numbers."""

import math

import numpy as np
import pytest
import scipy.sparse
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from dezniro.errors import ScenarioError
from dezniro.paths import ASSETS_DIR
from dezniro.plan import potential, prm, rrt
from dezniro.plan.graph import dijkstra, path_to, shortest_tree
from dezniro.plan.grid import OccupancyMap, dilate, footprint_mask, load_map
from dezniro.plan.paths import densify, min_clearance_m, path_length, shortcut
from dezniro.plan.reference import reference_length_m, reference_path
from dezniro.scenes.arena import merge_rectangles

MAP = ASSETS_DIR / "maps" / "denir_map.png"
RES = 0.0625
START, GOAL = np.array([0.0, -6.0]), np.array([8.0, 8.0])
SET_1 = [[0.0, -3.37], [2.72, -3.37], [2.72, 8.0]]
SET_2 = [[1.2, -3.9], [7.4, -0.5]]


@pytest.fixture(scope="session")  # built once a worker: xdist interleaves modules
def lab_map():
    return load_map(MAP, RES, (-10.1, -10.1))


@pytest.fixture(scope="session")  # built once a worker: xdist interleaves modules
def cspace(lab_map):
    return dilate(lab_map, "disc", 1.0)


def empty_map(n=160, walls=()):
    occ = np.zeros((n, n), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for ix0, ix1, iy0, iy1 in walls:
        occ[iy0:iy1, ix0:ix1] = True
    return OccupancyMap(occ, 0.1, (0.0, 0.0))


def test_lab_map_scale_and_pixel_convention(lab_map):
    assert lab_map.shape == (324, 324)
    # 324 px x 0.0625 m = 20.25 m: the map spans -10.1 to +10.15 m (the lab's "20.2 m" rounds it).
    assert lab_map.extent_m == pytest.approx((-10.1, 10.15, -10.1, 10.15))
    # P_W = P_P * 0.0625 - 10.1 is a cell's lower-left corner; its centre is half a cell further.
    ix, iy = lab_map.to_cell(np.array([[0.0, 0.0], [-10.1, -10.1], [-10.05, 10.0]]))
    assert ix.tolist() == [161, 0, 0] and iy.tolist() == [161, 0, 321]
    np.testing.assert_allclose(lab_map.cell_centres(np.array([161]), np.array([161])), [[-0.00625, -0.00625]])
    # The image's top row is the north border (y = +10.1 m): occupied, like the rest of the border.
    assert lab_map.occupied[-1].all() and lab_map.occupied[0].all() and lab_map.occupied[:, 0].all()


def test_masks_are_the_labs():
    square = footprint_mask("square", 1.0, RES)
    disc = footprint_mask("disc", 1.0, RES)
    assert square.shape == (16, 16) and square.all()
    assert disc.shape == (17, 17) and disc[8, 0] and disc[8, 16] and not disc[0, 0]
    assert disc.sum() == sum(1 for x in range(-8, 9) for y in range(-8, 9) if x * x + y * y <= 64)


def test_disc_dilation_equals_scipys_dilation_with_the_mask(lab_map):
    """``dilate`` grows a disc by the distance transform; scipy's binary dilation with the lab's mask is the
    oracle, at every half-pixel radius from 0.5 to 20 px (where cells lie exactly on the disc's edge) and at
    random widths."""
    widths = [RES * k for k in range(1, 41)] + list(np.random.default_rng(3).uniform(0.01, 3.0, 10))
    for width in widths:
        expected = ndimage.binary_dilation(lab_map.occupied, structure=footprint_mask("disc", width, RES))
        assert np.array_equal(dilate(lab_map, "disc", width).occupied, expected), width
    assert np.array_equal(dilate(lab_map, "disc", 1.0).occupied,
                          ndimage.distance_transform_edt(~lab_map.occupied) <= 8.0)


def test_segments_free_equals_point_by_point(cspace):
    rng = np.random.default_rng(3)
    a = rng.uniform(-10, 10, (400, 2))
    b = a + rng.uniform(-4, 4, (400, 2))
    fast = cspace.segments_free(a, b, RES, chunk_points=1000)
    for p, q, ok in zip(a, b, fast):
        n = math.ceil(np.linalg.norm(q - p) / RES) + 1
        pts = p + (q - p) * (np.arange(n) / max(n - 1, 1))[:, None]
        assert ok == (not cspace.is_occupied(pts).any())
    assert 0 < fast.sum() < len(fast)


def test_lab_waypoints_lengths_and_validity(lab_map):
    for points, lab_length in ((SET_1, 22.0), (SET_2, 18.01)):
        path = np.vstack([START, points, GOAL])
        assert path_length(path) == pytest.approx(lab_length, abs=0.005)
        for kind in ("square", "disc"):
            assert dilate(lab_map, kind, 1.0).segments_free(path[:-1], path[1:], RES).all()


def test_straight_line_is_blocked(cspace):
    assert not cspace.segments_free(START[None], GOAL[None], RES)[0]


def test_unreadable_map_and_bad_scale(tmp_path):
    with pytest.raises(ScenarioError, match="no such file"):
        load_map(tmp_path / "missing.png", RES, (0.0, 0.0))
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(ScenarioError, match="cannot read"):
        load_map(bad, RES, (0.0, 0.0))
    with pytest.raises(ScenarioError, match="must be > 0"):
        load_map(MAP, 0.0, (0.0, 0.0))


def test_any_png_with_a_stated_scale_loads(tmp_path):
    import imageio.v3 as iio

    img = np.full((50, 80), 255, dtype=np.uint8)
    img[10:20, 30:40] = 0  # rows from the top
    iio.imwrite(tmp_path / "m.png", img)
    grid = load_map(tmp_path / "m.png", 0.1, (1.0, 2.0))
    assert grid.shape == (50, 80)
    assert grid.is_occupied(np.array([[1.0 + 3.55, 2.0 + (50 - 15) * 0.1]]))[0]
    assert not grid.is_occupied(np.array([[1.5, 2.5]]))[0]


def test_dijkstra_matches_csgraph_on_random_graphs():
    rng = np.random.default_rng(0)
    for _ in range(20):
        n = 60
        dense = np.where(rng.random((n, n)) < 0.08, rng.uniform(0.1, 5.0, (n, n)), 0.0)
        graph = scipy.sparse.csr_matrix(dense)
        ref = csgraph_dijkstra(graph, indices=0)
        for target in range(1, n):
            cost, path = dijkstra(graph.indptr, graph.indices, graph.data, 0, target)
            assert cost == pytest.approx(ref[target]) if np.isfinite(ref[target]) else cost == math.inf
            if path:
                assert path[0] == 0 and path[-1] == target
                assert sum(dense[a, b] for a, b in zip(path, path[1:])) == pytest.approx(cost)


def test_one_search_answers_every_target_as_csgraph_does():
    """The one-to-many Dijkstra: one search from the source, every node's cost and path, against scipy's."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        n = 60
        dense = np.where(rng.random((n, n)) < 0.08, rng.uniform(0.1, 5.0, (n, n)), 0.0)
        graph = scipy.sparse.csr_matrix(dense)
        ref = csgraph_dijkstra(graph, indices=0)
        cost, prev = shortest_tree(graph.indptr, graph.indices, graph.data, 0)
        np.testing.assert_allclose(cost, ref)
        for target in np.flatnonzero(np.isfinite(ref))[1:]:
            path = path_to(prev, 0, int(target))
            assert path[0] == 0 and path[-1] == target
            assert sum(dense[a, b] for a, b in zip(path, path[1:])) == pytest.approx(cost[target])


def test_prm_roadmap_edges_query_and_csgraph(cspace):
    samples = prm.sample_uniform(cspace, 800, np.random.default_rng(1))
    assert not cspace.is_occupied(samples.accepted).any() and cspace.is_occupied(samples.rejected).all()
    rm = prm.build_roadmap(cspace, samples.accepted, 1.0, 5.0, RES)
    assert np.all((rm.lengths >= 1.0) & (rm.lengths <= 5.0))
    assert cspace.segments_free(rm.nodes[rm.edges[:, 0]], rm.nodes[rm.edges[:, 1]], RES).all()
    q = prm.query(rm, cspace, START, GOAL)
    ref = csgraph_dijkstra(q.graph.scipy(), directed=False, indices=len(q.nodes) - 2)[len(q.nodes) - 1]
    assert q.cost_m == pytest.approx(ref)
    assert np.array_equal(q.path[0], START) and np.array_equal(q.path[-1], GOAL)
    assert cspace.segments_free(q.path[:-1], q.path[1:], RES).all()


def test_roadmap_answers_several_queries_unchanged(cspace):
    samples = prm.sample_uniform(cspace, 800, np.random.default_rng(1))
    rm = prm.build_roadmap(cspace, samples.accepted, 1.0, 5.0, RES)
    edges_before = rm.edges.copy()
    a = prm.query(rm, cspace, START, GOAL)
    b = prm.query(rm, cspace, np.array([-7.0, -8.0]), np.array([-6.0, 8.0]))  # through the narrow passage? no
    assert len(a.path) and len(b.path)
    assert np.array_equal(rm.edges, edges_before)


def test_prm_is_seeded(cspace):
    def once(seed):
        s = prm.sample_uniform(cspace, 500, np.random.default_rng(seed))
        rm = prm.build_roadmap(cspace, s.accepted, 1.0, 5.0, RES)
        return rm, prm.query(rm, cspace, START, GOAL)

    (r1, q1), (r2, q2), (r3, _) = once(5), once(5), once(6)
    assert np.array_equal(r1.nodes, r2.nodes) and np.array_equal(r1.edges, r2.edges)
    assert np.array_equal(q1.path, q2.path)
    assert not np.array_equal(r1.nodes, r3.nodes)


def test_gaussian_samples_hug_obstacles(cspace):
    sigma = 0.5
    g = prm.sample_gaussian(cspace, 3000, sigma, np.random.default_rng(2))
    u = prm.sample_uniform(cspace, 3000, np.random.default_rng(2))
    assert not cspace.is_occupied(g.accepted).any()
    dist = ndimage.distance_transform_edt(~cspace.occupied) * RES
    def depth(points):
        ix, iy = cspace.to_cell(points)
        return dist[iy, ix]
    assert np.median(depth(g.accepted)) < 0.5 * np.median(depth(u.accepted))
    assert depth(g.accepted).max() < 5 * sigma


def test_rrt_connect_path_is_valid_and_seeded(cspace):
    a = rrt.rrt_connect(cspace, START, GOAL, 1.0, 5000, RES, np.random.default_rng(4))
    b = rrt.rrt_connect(cspace, START, GOAL, 1.0, 5000, RES, np.random.default_rng(4))
    assert np.array_equal(a.path, b.path) and len(a.path)
    assert np.array_equal(a.path[0], START) and np.array_equal(a.path[-1], GOAL)
    assert cspace.segments_free(a.path[:-1], a.path[1:], RES).all()
    assert np.all(np.linalg.norm(np.diff(a.path, axis=0), axis=1) <= 1.0 + 1e-9)


def test_rrt_connect_reports_no_path_when_walled_off():
    grid = empty_map(walls=[(70, 80, 0, 160)])  # a wall across the whole map
    out = rrt.rrt_connect(grid, np.array([2.0, 8.0]), np.array([14.0, 8.0]), 1.0, 300, 0.1, np.random.default_rng(0))
    assert len(out.path) == 0 and out.iterations == 300


def test_shortcut_never_longer_and_stays_free(cspace):
    out = rrt.rrt_connect(cspace, START, GOAL, 1.0, 5000, RES, np.random.default_rng(0))
    smooth = shortcut(cspace, out.path, RES)
    assert path_length(smooth) <= path_length(out.path) + 1e-9
    assert cspace.segments_free(smooth[:-1], smooth[1:], RES).all()
    assert np.array_equal(smooth[0], START) and np.array_equal(smooth[-1], GOAL)


def test_reference_on_closed_forms():
    open_map = empty_map()
    a, b = np.array([2.0, 2.0]), np.array([13.0, 9.0])
    assert reference_length_m(open_map, open_map, a, b, 0.1) == pytest.approx(np.linalg.norm(b - a), rel=1e-9)
    # Over the end of a wall (x 7..8 m, up to y = 12 m): the shortest path runs over both corners.
    walled = empty_map(walls=[(70, 80, 0, 120)])
    s, g = np.array([3.0, 3.0]), np.array([13.0, 3.0])
    analytic = np.linalg.norm([7.0 - 3.0, 12.0 - 3.0]) + 1.0 + np.linalg.norm([13.0 - 8.0, 12.0 - 3.0])
    assert reference_length_m(walled, walled, s, g, 0.1) == pytest.approx(analytic, rel=0.01)
    # The exact check of a 0.4 m disc on the bare map: round the wall's end at 0.2 m, an arc about each corner.
    from dezniro.plan.clearance import DiscChecker
    bare = empty_map(walls=[(70, 80, 0, 120)])
    r = 0.2
    l1, l2 = np.hypot(4.0, 9.0), np.hypot(5.0, 9.0)  # start and goal to the wall's top corners
    # tangent, arc about the corner (turning from the tangent's heading to level), the top, arc, tangent
    around = (np.sqrt(l1**2 - r**2) + np.sqrt(l2**2 - r**2) + 1.0
              + r * (math.atan2(9.0, 4.0) + math.asin(r / l1) + math.atan2(9.0, 5.0) + math.asin(r / l2)))
    assert reference_length_m(bare, DiscChecker(bare, r), s, g, 0.1) == pytest.approx(around, rel=0.01)


def test_reference_is_no_longer_than_any_planner(cspace):
    ref = reference_length_m(cspace, cspace, START, GOAL, RES)
    path = reference_path(cspace, cspace, START, GOAL, RES)
    assert cspace.segments_free(path[:-1], path[1:], RES).all()
    for points in (SET_1, SET_2):
        assert ref < path_length(np.vstack([START, points, GOAL]))


def test_min_clearance_oracle():
    grid = empty_map()
    path = np.array([[3.0, 8.0], [12.0, 8.0]])  # 8 m from the south border's top edge at y = 0.1
    assert min_clearance_m(grid, path, 0.5) == pytest.approx(min(8.0 - 0.1, 3.0 - 0.1) - 0.5, abs=1e-9)


def test_potential_field_repulsion_is_the_labs_sum_over_the_pixels_a_kd_tree_finds(cspace):
    """The field looks up the obstacle pixels within influence_m in a window of cells; scipy's cKDTree over
    every pixel centre is the oracle for which pixels, and the lab's formula summed over them for the force."""
    from scipy.spatial import cKDTree

    iy, ix = np.nonzero(cspace.occupied)
    centres = cspace.cell_centres(ix, iy)
    tree = cKDTree(centres)
    goal = np.array([8.0, 8.0])
    rng = np.random.default_rng(5)
    for variant in ("linear", "quadratic"):
        params = potential.FieldParams(1.0, 3.0, variant, 0.05, 100, 2.0, 0.2, 40, 0.1)
        field = potential.PotentialField(cspace, goal, params)
        for x in rng.uniform(-10.5, 10.5, (300, 2)):
            near = np.array(tree.query_ball_point(x, 2.0), dtype=int)
            rel = field.neighbours(x)
            order = np.lexsort(rel.T[::-1])
            expected = centres[near] - x
            np.testing.assert_array_equal(rel[order], expected[np.lexsort(expected.T[::-1])])
            to_goal = goal - x
            force = to_goal / np.linalg.norm(to_goal)
            if len(near):
                d = np.linalg.norm(expected, axis=1)
                p = 1 if variant == "linear" else 2
                force = force - 3.0 * (expected / d[:, None] / d[:, None] ** p).sum(axis=0) / len(near)
            np.testing.assert_allclose(field.force(x), force, rtol=1e-12, atol=1e-12)


def test_potential_field_goes_straight_on_an_empty_map():
    grid = dilate(empty_map(), "disc", 1.0)
    params = potential.FieldParams(1.0, 3.0, "linear", 0.05, 2000, 2.0, 0.2, 40, 0.1)
    traj, outcome = potential.PotentialField(grid, np.array([12.0, 12.0]), params).descend(np.array([4.0, 4.0]))
    assert outcome == "goal"
    assert path_length(traj) == pytest.approx(np.hypot(8, 8), rel=0.02)


def test_potential_field_stalls_in_a_cup_and_says_where():
    # A cup open towards the start: the attraction pushes into it, the walls push back.
    grid = dilate(empty_map(walls=[(90, 95, 40, 120), (60, 95, 115, 120), (60, 95, 40, 45)]), "disc", 1.0)
    params = potential.FieldParams(1.0, 1.0, "linear", 0.05, 5000, 2.0, 0.2, 40, 0.1)
    traj, outcome = potential.PotentialField(grid, np.array([14.0, 8.0]), params).descend(np.array([3.0, 8.0]))
    assert outcome in ("stalled", "collision")
    assert 6.0 < traj[-1][0] < 9.5 and 4.0 < traj[-1][1] < 12.0, "it ends inside the cup"
    assert len(traj) < 5000


def test_potential_field_step_limit_never_hangs():
    grid = dilate(empty_map(), "disc", 1.0)
    params = potential.FieldParams(1.0, 0.0, "quadratic", 0.01, 50, 2.0, 0.2, 40, 0.001)
    traj, outcome = potential.PotentialField(grid, np.array([12.0, 12.0]), params).descend(np.array([4.0, 4.0]))
    assert outcome == "step_limit" and len(traj) == 51


def test_arena_rectangles_cover_the_map_exactly(lab_map):
    rects = merge_rectangles(lab_map.occupied)
    paint = np.zeros_like(lab_map.occupied, dtype=np.int32)
    for r in rects:
        paint[r.iy0 : r.iy1, r.ix0 : r.ix1] += 1
    assert np.array_equal(paint > 0, lab_map.occupied) and paint.max() == 1
    assert len(rects) < 40, "walls and blocks merge into few boxes"


# ---- the exact check: every planner's path keeps the robot's disc off the obstacles, on every seed ----

EXACT_PLANNERS = ["plan-prm", "plan-prm-lazy", "plan-prm-gaussian", "plan-rrt-connect", "plan-waypoints",
                  "plan-potential-quadratic", "drive-reference"]


@pytest.mark.parametrize("name", EXACT_PLANNERS)
def test_every_planner_keeps_the_disc_clear_on_20_seeds(name):
    """min_clearance_m is measured independently of the planner's check: exact point-to-square distances from
    the densified path to the original map's obstacle cells (plan.paths.clearance_along)."""
    from dezniro.tasks import load as load_task
    from dezniro.tasks.plan import make_plan

    sc = load_task(name)
    margin = getattr(getattr(sc.params, "drive", None), "safety_margin_m", 0.0)
    for seed in range(20):
        planned = make_plan(sc.params, sc.source, seed, margin)
        assert planned.metrics.path_found, (name, seed, planned.plan.failure)
        assert planned.metrics.min_clearance_m >= 0.0, (name, seed, planned.metrics.min_clearance_m)


def test_lazy_prm_finds_the_checked_roadmaps_path():
    """Lazy PRM checks a fraction of the edges and returns the shortest path the fully checked roadmap has."""
    from dezniro.tasks import load as load_task
    from dezniro.tasks.plan import make_plan

    checked, lazy = load_task("plan-prm"), load_task("plan-prm-lazy")
    for seed in range(5):
        a = make_plan(checked.params, checked.source, seed, 0.0).plan
        b = make_plan(lazy.params, lazy.source, seed, 0.0).plan
        assert np.allclose(a.path, b.path), seed
        assert b.metrics.lazy.edges_checked < 0.01 * a.metrics.roadmap_edges


def test_the_labs_pixel_check_lets_the_disc_overlap_an_obstacle():
    from dezniro.tasks import load as load_task
    from dezniro.tasks.plan import make_plan

    sc = load_task("plan-prm-lab-pixels")
    assert make_plan(sc.params, sc.source, 0, 0.0).metrics.min_clearance_m < 0.0


def test_distance_field_is_exact_on_its_lattice_and_a_lower_bound_between():
    """Against brute-force point-to-square distances (the obstacle cells and a frame outside the map)."""
    from dezniro.plan.clearance import DiscChecker, DistanceField

    rng = np.random.default_rng(0)
    grid = OccupancyMap(rng.random((30, 40)) < 0.05, 0.1, (-2.0, -1.0))
    field = DistanceField.of(grid)
    framed = np.ones((32, 42), dtype=bool)
    framed[1:-1, 1:-1] = grid.occupied
    iy, ix = np.nonzero(framed)
    cx, cy = -2.1 + (ix + 0.5) * 0.1, -1.1 + (iy + 0.5) * 0.1

    def true(p):
        gx = np.maximum(np.abs(cx[None] - p[:, 0, None]) - 0.05, 0.0)
        gy = np.maximum(np.abs(cy[None] - p[:, 1, None]) - 0.05, 0.0)
        return np.hypot(gx, gy).min(axis=1)

    jj, ii = np.mgrid[0 : field.distance.shape[0] : 3, 0 : field.distance.shape[1] : 3]
    lattice = np.column_stack([field.origin_m[0] + ii.ravel() * field.spacing_m,
                               field.origin_m[1] + jj.ravel() * field.spacing_m])
    assert np.allclose(field.at(lattice), true(lattice), atol=1e-12)
    x0, x1, y0, y1 = grid.extent_m
    pts = np.column_stack([rng.uniform(x0, x1, 5000), rng.uniform(y0, y1, 5000)])
    bound, exact = field.at(pts), true(pts)
    assert np.all(bound <= exact + 1e-12)
    assert np.max(exact - bound) <= np.sqrt(2) * field.spacing_m + 1e-12
    checker = DiscChecker(grid, 0.2)
    assert not np.any(~checker.is_occupied(pts) & (exact < 0.2))  # a point called free is free


def test_disc_checker_segments_against_dense_brute_force():
    """A segment the checker calls free has every point at least the radius from every obstacle square; a
    segment through an obstacle is blocked."""
    from dezniro.plan.clearance import DiscChecker

    rng = np.random.default_rng(1)
    grid = OccupancyMap(rng.random((30, 40)) < 0.03, 0.1, (0.0, 0.0))
    checker = DiscChecker(grid, 0.15)
    iy, ix = np.nonzero(grid.occupied)
    cx, cy = (ix + 0.5) * 0.1, (iy + 0.5) * 0.1
    a = np.column_stack([rng.uniform(0, 4, 3000), rng.uniform(0, 3, 3000)])
    b = a + rng.normal(0, 0.8, a.shape)
    free = checker.segments_free(a, b, 0.0)
    t = np.linspace(0, 1, 400)
    for i in np.flatnonzero(free):
        p = a[i] + (b[i] - a[i]) * t[:, None]
        gx = np.maximum(np.abs(cx[None] - p[:, 0, None]) - 0.05, 0.0)
        gy = np.maximum(np.abs(cy[None] - p[:, 1, None]) - 0.05, 0.0)
        assert np.hypot(gx, gy).min() >= 0.15 - 1e-9
        assert np.all((p >= 0.15 - 1e-9) & (p <= np.array([4.0, 3.0]) - 0.15 + 1e-9))  # the map's outside too
    centre = grid.cell_centres(ix[:1], iy[:1])[0]
    assert not checker.segments_free(centre[None] - 0.5, centre[None] + 0.5, 0.0)[0]
    assert free.sum() > 100  # the test checks something


def test_one_segment_and_the_farthest_free_target_answer_as_the_vectorised_check():
    """``segment_free`` (one segment on floats, the tree searches') and ``farthest_free`` (the shortcut's
    question, with its prefilter) agree with ``segments_free`` over every segment at once, on the exact
    disc check and on the lab's pixel check."""
    from dezniro.plan.clearance import DiscChecker

    rng = np.random.default_rng(2)
    grid = OccupancyMap(rng.random((60, 80)) < 0.02, 0.1, (0.0, 0.0))
    for checker in (DiscChecker(grid, 0.15), dilate(grid, "disc", 0.3)):
        a = np.column_stack([rng.uniform(0, 8, 400), rng.uniform(0, 6, 400)])
        b = a + rng.normal(0, 1.5, a.shape)
        vectorised = checker.segments_free(a, b, 0.05)
        one = [checker.segment_free(*ai, *bi, 0.05) for ai, bi in zip(a.tolist(), b.tolist())]
        assert one == vectorised.tolist()
        assert 50 < vectorised.sum() < 350, "both answers are exercised"
        found = 0
        for origin in a[:60]:
            targets = origin + rng.normal(0, 2.5, (int(rng.integers(0, 40)), 2))
            visible = np.flatnonzero(checker.segments_free(np.repeat(origin[None], len(targets), axis=0),
                                                           targets, 0.05)) if len(targets) else []
            expected = int(visible[-1]) if len(visible) else -1
            assert checker.farthest_free(origin, targets, 0.05) == expected
            found += expected >= 0
        assert 10 < found < 60


def test_densify_keeps_the_waypoints_and_spaces_each_segment_evenly():
    rng = np.random.default_rng(4)
    for _ in range(50):
        path = np.cumsum(rng.normal(0, 2, (int(rng.integers(2, 12)), 2)), axis=0)
        step = float(rng.uniform(0.05, 1.0))
        dense = densify(path, step)
        gaps = np.linalg.norm(np.diff(dense, axis=0), axis=1)
        assert gaps.max() <= step + 1e-12
        counts = np.maximum(1, np.ceil(np.linalg.norm(np.diff(path, axis=0), axis=1) / step)).astype(int)
        ends = np.concatenate([[0], np.cumsum(counts)])
        np.testing.assert_array_equal(dense[ends], path)  # every waypoint, exactly
        for k, (i, j) in enumerate(zip(ends[:-1], ends[1:])):
            np.testing.assert_allclose(gaps[i:j], np.linalg.norm(path[k + 1] - path[k]) / counts[k], rtol=1e-9)


def test_a_processes_maps_are_shared_read_only_and_reread_when_the_file_changes(tmp_path):
    """``cspace_of`` keeps each map and C-space per file, its time, scale and footprint: every planner of a
    process gets the same read-only arrays, and a rewritten file is read again."""
    import os

    import imageio.v3 as iio

    from dezniro.tasks import load as load_scenario
    from dezniro.tasks.plan import cspace_of

    image = np.full((40, 40), 255, dtype=np.uint8)
    image[20, 10:30] = 0
    path = tmp_path / "map.png"
    iio.imwrite(path, image)
    sc = load_scenario("plan-prm", (f"map.image='{path}'", "map.origin_m=[0.0, 0.0]", "map.resolution_m_per_px=0.1",
                                    "query.start_m=[1.0, 1.0]", "query.goal_m=[3.0, 3.0]"))
    first = cspace_of(sc.params, sc.source)
    assert cspace_of(sc.params, sc.source)[1] is first[1]
    with pytest.raises(ValueError):
        first[1].occupied[0, 0] = True
    image[5, 5] = 0
    iio.imwrite(path, image)
    os.utime(path, ns=(os.stat(path).st_atime_ns, os.stat(path).st_mtime_ns + 10**9))
    again = cspace_of(sc.params, sc.source)
    assert again[0] is not first[0] and again[0].occupied.sum() == first[0].occupied.sum() + 1


def test_nodes_within_reach_are_the_kdtrees_ball():
    """near.within (the query's join to a roadmap, without scipy) against cKDTree.query_ball_point."""
    from scipy.spatial import cKDTree

    from dezniro.plan.near import within

    rng = np.random.default_rng(3)
    pts = rng.uniform(-10.0, 10.0, (3000, 2))
    tree = cKDTree(pts)
    for q, r in [((0.0, -6.0), 5.0), ((8.0, 8.0), 0.3), ((-9.9, 9.9), 20.0), ((50.0, 0.0), 1.0)]:
        ours = within(pts, np.array(q), r)
        assert ours.tolist() == sorted(tree.query_ball_point(q, r)), (q, r)
    assert within(np.zeros((0, 2)), np.zeros(2), 1.0).size == 0


def test_a_graphs_rows_are_laid_out_as_scipys_csr():
    """graph.Csr.of: the same indptr, column order and weights as scipy.sparse.csr_matrix from the same edges."""
    from dezniro.plan.graph import Csr

    rng = np.random.default_rng(4)
    n = 60
    flat = rng.choice(n * n, 500, replace=False)
    rows, cols, w = flat // n, flat % n, rng.random(500)
    ours, theirs = Csr.of(n, rows, cols, w), scipy.sparse.csr_matrix((w, (rows, cols)), shape=(n, n))
    assert ours.indptr.tolist() == theirs.indptr.tolist() and ours.indices.tolist() == theirs.indices.tolist()
    assert ours.weights.tobytes() == theirs.data.tobytes()
    assert (ours.scipy() != theirs).nnz == 0


def test_clearance_along_is_the_minimum_over_every_obstacle_square(lab_map):
    """paths.clearance_along (edge squares only, pruned by chunk) against brute force over every occupied
    square of the lab's map: a driven-like track, a random cloud with points inside obstacles, and points
    outside the map."""
    from dezniro.plan.paths import clearance_along

    iy, ix = np.nonzero(lab_map.occupied)
    centres, half = lab_map.cell_centres(ix, iy), lab_map.resolution_m / 2
    x0, x1, y0, y1 = lab_map.extent_m

    def brute(pts):
        out = []
        for p in pts:
            square = np.linalg.norm(np.maximum(np.abs(centres - p) - half, 0.0), axis=1).min()
            border = min(p[0] - x0, x1 - p[0], p[1] - y0, y1 - p[1])
            out.append(min(square, border) - 0.5)
        return np.array(out)

    s = np.linspace(0.0, 1.0, 700)[:, None]
    track = START + s * (GOAL - START) + 0.4 * np.sin(25 * s)
    cloud = np.random.default_rng(5).uniform(-10.5, 10.5, (300, 2))
    inside = lab_map.cell_centres(ix[::500], iy[::500])
    for pts in (track, cloud, inside):
        assert clearance_along(lab_map, pts, 0.5).tobytes() == brute(pts).tobytes()
    assert lab_map.is_occupied(cloud).any() and (cloud.max() > x1)
