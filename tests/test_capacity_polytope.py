"""Capacity polytopes (dexmanip.capacity.polytope, dexmanip.viz.polytope) against independent LPs, and in the view.

The polytope's radial points come from the library's LPs; here they are checked against the LPs written in
tests/test_capacity.py (contact forces as variables, pyramids by their facets), against
``dexmanip.capacity`` along the poles, and, for one finger, against the exact image of the joint-speed box.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import S1_FILE
from scipy.spatial import ConvexHull
from test_capacity import SPEED, random_units, speed_lp, static_lp
from test_viz_meshcat import hidden_paths, scene_commands

import dexmanip as dm
from dexmanip import viz
from dexmanip.capacity import build_capacity, capacity_polytope, joint_limits
from dexmanip.cli import cli
from dexmanip.directions import fibonacci_directions
from dexmanip.errors import ConfigurationError, InvalidDirection


@pytest.fixture(scope="module")
def s1():
    return dm.place(dm.load_grasp(S1_FILE))


@pytest.fixture(scope="module")
def problem(s1):
    return build_capacity(s1)


def test_fibonacci_directions_are_unit_spread_and_hold_both_poles():
    d = fibonacci_directions(200)
    assert d.shape == (200, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-15)
    assert d[0].tolist() == [0.0, 0.0, 1.0] and d[-1].tolist() == [0.0, 0.0, -1.0]
    gaps = np.arccos(np.clip(d @ d.T - 2 * np.eye(200), -1, 1)).min(axis=1)  # nearest neighbour [rad]
    assert gaps.min() > 0.1 and gaps.max() < 0.3  # 4 pi / 200 sr per direction: about 0.25 rad apart
    with pytest.raises(InvalidDirection):
        fibonacci_directions(1)


def test_the_poles_are_the_capacities_up_and_down_of_s1(s1, problem):
    poly = capacity_polytope(problem, "force")
    up, down = dm.capacity(s1, [0, 0, 1]).force.value, dm.capacity(s1, [0, 0, -1]).force.value
    assert poly.points[0] == pytest.approx([0.0, 0.0, up], rel=1e-9, abs=1e-12)
    assert poly.points[-1] == pytest.approx([0.0, 0.0, -down], rel=1e-9, abs=1e-12)
    assert poly.up == pytest.approx(up, rel=1e-9) and poly.down == pytest.approx(down, rel=1e-9)
    assert poly.down > 1.5 * poly.up  # the asymmetry the ellipsoid cannot show
    # both poles are vertices, and the hull's radial function along them is the capacity
    for p in (poly.points[0], poly.points[-1]):
        assert np.min(np.linalg.norm(poly.vertices - p, axis=1)) == 0.0
    assert poly.radial([[0, 0, 1], [0, 0, -1]]) == pytest.approx([up, down], rel=1e-9)
    assert poly.is_bounded and poly.units == "N"
    assert len(poly.vertices) > 100 and 2 * len(poly.vertices) - 4 == len(poly.triangles)  # Euler: a closed hull


@pytest.mark.parametrize("kind", ["force", "velocity"])
def test_radial_distance_is_within_the_stated_gap_of_independent_lps(s1, problem, kind):
    poly = capacity_polytope(problem, kind, test_directions=24, seed=5)

    def exact(d):
        if kind == "force":
            return static_lp(s1, d, moment=False, tangents=None)
        return speed_lp(s1, d, angular=False)

    # the lattice points are on the true polytope's boundary
    for i in (3, 57, 111, 170):
        assert poly.radii[i] == pytest.approx(exact(poly.directions[i]), rel=1e-7)
    # along the gap's own random directions: rho_n = (1 - g_j) F, with max g_j the stated gap
    truth = np.array([exact(e) for e in poly.test_directions])
    np.testing.assert_allclose(poly.test_radii, truth, rtol=1e-7)
    rho = poly.radial(poly.test_directions)
    assert np.max(1.0 - rho / truth) == pytest.approx(poly.gap, abs=1e-7)
    assert 0.0 < poly.gap < 0.15
    # along fresh random directions: inside (an inner approximation), and not far inside
    fresh = random_units(np.random.default_rng(11), 12)
    truth = np.array([exact(d) for d in fresh])
    rho = poly.radial(fresh)
    assert np.all(rho <= truth * (1 + 1e-7))
    assert np.all(rho >= truth * (1 - 2 * poly.gap))
    # the triangles face outwards: the origin is behind every one of them
    a, b, c = (poly.vertices[poly.triangles[:, i]] for i in range(3))
    assert np.all(np.einsum("ij,ij->i", np.cross(b - a, c - a), a) > 0)


def test_one_finger_velocity_polytope_is_the_image_of_the_joint_speed_box(s1):
    grasp = s1.grasp
    one = dm.place(dm.Grasp(hand=grasp.hand, obj=grasp.obj, contacts=grasp.contacts[:1], q=s1.q, name="one"))
    Jv = one.contact_jacobians()[0, :3, :]
    columns = np.flatnonzero(np.any(Jv != 0, axis=0))
    corners = np.array(np.meshgrid(*[[-SPEED, SPEED]] * 3)).reshape(3, -1).T @ Jv[:, columns].T  # (8, 3)
    box = ConvexHull(corners)
    problem = build_capacity(one)
    # the lattice alone: inside the parallelepiped, on its boundary, its corners cut off by the stated gap
    lattice = capacity_polytope(problem, "velocity")
    slack = lattice.vertices @ box.equations[:, :3].T + box.equations[:, 3]
    scale = np.max(np.abs(box.equations[:, 3]))
    assert np.all(np.max(slack, axis=1) == pytest.approx(0.0, abs=1e-9 * scale))
    assert ConvexHull(lattice.vertices).volume < box.volume
    assert lattice.gap > 0
    # with the corners' directions added, the polytope is the box's image: its 8 corners and its volume
    exact = capacity_polytope(problem, "velocity", directions=np.vstack([fibonacci_directions(50), corners]))
    for corner in corners:
        assert np.min(np.linalg.norm(exact.vertices - corner, axis=1)) <= 1e-9 * np.linalg.norm(corner)
    assert ConvexHull(exact.vertices).volume == pytest.approx(box.volume, rel=1e-9)
    assert exact.gap == pytest.approx(0.0, abs=1e-9)


def test_an_unbounded_capacity_gives_no_polytope_and_says_so(s1):
    free = dataclasses.replace(joint_limits(s1.hand), velocity=np.full(9, np.inf))
    poly = capacity_polytope(build_capacity(s1, limits=free), "velocity", directions=20)
    assert poly.status == "unbounded" and not poly.is_bounded
    assert len(poly.vertices) == 0 and np.isnan(poly.gap) and np.isinf(poly.radii).any()
    assert "unbounded, not drawn" in poly.describe()
    with pytest.raises(ConfigurationError, match="at least 4 directions"):
        capacity_polytope(build_capacity(s1), "force", directions=3)


# ------------------------------------------------------------------ the polytope in the view
G = "/meshcat/dexmanip/paper_s1"


@pytest.fixture(scope="module")
def s1_analysis():
    return dm.analyze(dm.load_grasp(S1_FILE))


def drawn_mesh(page: str, path: str) -> tuple[np.ndarray, np.ndarray, dict, np.ndarray]:
    """Vertices (n, 3), faces (t, 3), material and node transform (4, 4) of the mesh drawn at ``path``."""
    commands = scene_commands(page)
    (obj,) = [c["object"] for c in commands if c["type"] == "set_object" and c["path"] == path]
    data = obj["geometries"][0]["data"]
    v = np.frombuffer(data["attributes"]["position"]["array"].data, dtype=np.float32).reshape(-1, 3)
    f = np.frombuffer(data["index"]["array"].data, dtype=np.uint32).reshape(-1, 3)
    (T,) = [c["matrix"] for c in commands if c["type"] == "set_transform" and c["path"] == path]
    return v.astype(float), f, obj["materials"][0], np.array(T).reshape(4, 4).T


def test_the_force_polytope_is_drawn_scaled_about_the_reference_point_and_hidden_at_first(s1_analysis):
    poly = capacity_polytope(build_capacity(s1_analysis.grasp), "force")
    page, info = viz.scene_html(s1_analysis, polytopes=poly)
    layer = info.layers[0]
    shown = layer.polytopes["force"]
    size = 0.020  # the ball's radius: the farthest vertex is drawn 1.5 x it
    assert shown.scale == pytest.approx(1.5 * size / np.max(np.linalg.norm(poly.vertices, axis=1)), rel=1e-12)
    v, f, mat, T = drawn_mesh(page, f"{G}/capacity/force")
    # each triangle its own three vertices: they are the polytope's triangles, scaled by the stated scale
    np.testing.assert_allclose(v[f].reshape(-1, 3, 3), shown.scale * poly.vertices[poly.triangles], atol=1e-8)
    assert len(np.unique(v.round(7), axis=0)) == len(poly.vertices)
    np.testing.assert_allclose(T[:3, 3], s1_analysis.p_world_reference, atol=1e-12)  # centred at A
    np.testing.assert_allclose(T[:3, :3], np.eye(3))
    assert mat["type"] == "MeshLambertMaterial" and mat["opacity"] == 0.3 and mat["transparent"] is True
    # hidden at first, as the angular layer: the node's last `visible` is False and it is in no outline
    assert f"{G}/capacity/force" in hidden_paths(page) and not shown.visible
    assert len(layer.outline) == len(viz.scene_html(s1_analysis)[1].layers[0].outline)
    legend = "\n".join(info.legend_lines())
    assert "force capacity polytope (hard_finger, mu 0.5, 8-edge pyramids) (hidden at first)" in legend
    assert f"1 N drawn {1e3 * shown.scale:.4g} mm" in legend and "up 35.15 N, down 56.9 N" in legend
    assert "force capacity polytope" in info.overlay_html()
    # asked for: shown, and framed by the camera
    page, info = viz.scene_html(s1_analysis, polytopes=[[poly]], show_polytopes=True)
    assert f"{G}/capacity/force" not in hidden_paths(page) and info.layers[0].polytopes["force"].visible
    assert len(info.layers[0].outline) == len(layer.outline) + len(poly.vertices)
    with pytest.raises(ConfigurationError, match="each of the 1 grasps"):
        viz.scene_html(s1_analysis, polytopes=[poly, poly])
    with pytest.raises(ConfigurationError, match="two force capacity polytopes"):
        viz.scene_html(s1_analysis, polytopes=[[poly, poly]])


def test_view_command_draws_the_polytope_asked_for(tmp_path):
    out = tmp_path / "s1.html"
    res = CliRunner().invoke(cli, ["view", str(S1_FILE), "--capacity", "force", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "paper_s1: force capacity polytope from 200 + 64 LPs (hard_finger, mu 0.5, 8 edges)" in res.output
    assert "up 35.15 N, down 56.9 N" in res.output
    page = out.read_text()
    _, f, _, _ = drawn_mesh(page, f"{G}/capacity/force")
    assert len(f) > 300 and f"{G}/capacity/force" not in hidden_paths(page)  # asked for: shown at first
    res = CliRunner().invoke(
        cli, ["view", str(S1_FILE), "--capacity", "velocity", "--friction", "0.3", "-o", str(tmp_path / "v.html")]
    )
    assert res.exit_code == 0, res.output
    assert "velocity capacity polytope (hard_finger contacts held): 1 m/s drawn" in res.output
    assert "up 0.09282 m/s, down 0.09282 m/s" in res.output
    bad = CliRunner().invoke(cli, ["view", str(S1_FILE), "--capacity", "torque", "-o", str(tmp_path / "t.html")])
    assert bad.exit_code == 2 and "'torque' is not one of 'force', 'velocity'" in bad.output


def test_the_shared_friction_options_default_to_the_librarys():
    from dexmanip.capacity.generators import DEFAULT_CONE_EDGES, DEFAULT_FRICTION, DEFAULT_TORSIONAL_FRICTION

    for name in ("view", "capacity"):
        params = {p.name: p.default for p in cli.commands[name].params}
        assert params["friction"] == DEFAULT_FRICTION and params["cone_edges"] == DEFAULT_CONE_EDGES
        assert params["torsional_friction"] == DEFAULT_TORSIONAL_FRICTION


def test_one_finger_velocity_polytope_matches_pycapacity(s1):
    """pycapacity's velocity polytope (hyper-plane shifting, another program) of the finger's J_v and its
    joint-speed limits: the same vertices as dexmanip's exact polytope, and the same volume to 1e-9."""
    pycapacity_robot = pytest.importorskip("pycapacity.robot")
    grasp = s1.grasp
    one = dm.place(dm.Grasp(hand=grasp.hand, obj=grasp.obj, contacts=grasp.contacts[:1], q=s1.q, name="one"))
    Jv = one.contact_jacobians()[0, :3, :]
    columns = np.flatnonzero(np.any(Jv != 0, axis=0))
    theirs = pycapacity_robot.velocity_polytope(Jv[:, columns], np.full(3, SPEED), np.full(3, -SPEED))
    vertices = np.asarray(theirs.vertices, dtype=float).T  # (k, 3)
    hull = ConvexHull(vertices)
    ours = capacity_polytope(
        build_capacity(one), "velocity", directions=np.vstack([fibonacci_directions(50), vertices])
    )
    assert len(hull.vertices) == 8  # a parallelepiped: the image of the 3-D joint-speed box
    for v in vertices[hull.vertices]:
        assert np.min(np.linalg.norm(ours.vertices - v, axis=1)) <= 1e-9 * np.linalg.norm(v)
    assert ConvexHull(ours.vertices).volume == pytest.approx(hull.volume, rel=1e-9)
