"""Collision checks with real geometry (dexmanip.geometry_collision) against closed forms.

Independent derivations used here: the distance between a ball and a segment-swept shape is
|c - segment| - r - R (capsule), the signed distance of the ball's centre to a finite cylinder minus R
(cylinder), the object's own signed distance at a ball's centre minus its radius (box, cylinder objects);
two capsules are |segment - segment| - 2 r apart (Ericson's closest points); two solid cylinders whose axes
cross far from their ends, at a common-perpendicular distance s < 2 r, overlap by 2 r - s (the set of
translations that keep them intersecting is a slab of half-width 2 r along the common normal).
"""

from __future__ import annotations

import itertools
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import (
    BASE_RADIUS,
    H_CENTRE,
    JOINT_BALL,
    L1,
    L2,
    L3,
    LINK_RADIUS,
    MODELS,
    PAD_LENGTH,
    R_OBJECT,
    S1_FILE,
    S1_JOINTS,
    S2_FILE,
    cylinder_sdf,
    fk,
    point_segment,
    segment_depths,
    segment_segment,
    shaft_axis,
    shape_shape_bounds,
    sphere_shape_distance,
    three_finger_shapes,
    wrapped_three_finger_urdf,
)

import dexmanip
from dexmanip.collision import finger_clearances
from dexmanip.errors import ConfigurationError, FingerNotFound
from dexmanip.geometry_collision import CollisionChecker, checker_for, collision_report
from dexmanip.geometry_shapes import GJK_TOLERANCE, finger_membership
from dexmanip.hand import Hand
from dexmanip.hand.pads import tip_geometry_ids
from dexmanip.hand.tips import origin_distance
from dexmanip.objects import GraspedObject

XML = MODELS / "three_finger_hand.xml"
ALLEGRO_MJCF = Path(__file__).resolve().parents[1] / "models" / "hands" / "wonik_allegro" / "right_hand.xml"


# ---------------------------------------------------------------------- helpers
def s1_hand_and_conf(hand: Hand | None = None):
    hand = hand or dexmanip.load_hand("three_finger")
    return hand, hand.configuration(hand.q_from_fingers(S1_JOINTS))


def s1_sphere() -> GraspedObject:
    return GraspedObject.sphere(R_OBJECT, [0.0, 0.0, H_CENTRE])


def tips(hand: Hand) -> list[str]:
    return [f.tip_frame for f in hand.fingers]


def by_name(report) -> dict[tuple[str, str], float]:
    return {(d.a, d.b): d.distance for d in (*report.finger_object, *report.finger_finger)}


# ---------------------------------------------------------------------- a toy hand with capsules
TOY_URDF = """<robot name="toy">
  <link name="palm"/>
  <link name="a_link"/><link name="a_tip"/><link name="b_link"/><link name="b_tip"/>
  <joint name="a_joint" type="revolute"><parent link="palm"/><child link="a_link"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="a_tip_joint" type="fixed"><parent link="a_link"/><child link="a_tip"/><origin xyz="0.04 0 0"/></joint>
  <joint name="b_joint" type="revolute"><parent link="palm"/><child link="b_link"/>
    <origin xyz="0 0.02 0.005"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="b_tip_joint" type="fixed"><parent link="b_link"/><child link="b_tip"/><origin xyz="0.04 0 0"/></joint>
</robot>"""
CAPSULE_R, CAPSULE_L = 0.004, 0.03


def toy_hand(extra=None) -> Hand:
    """Two one-joint fingers, each a capsule of radius 4 mm from its joint along x for 30 mm."""
    model = pin.buildModelFromXML(TOY_URDF)
    gm = pin.GeometryModel()
    along_x = pin.SE3(pin.utils.rotate("y", np.pi / 2), np.array([CAPSULE_L / 2, 0.0, 0.0]))
    for f in ("a", "b"):
        joint, frame = model.getJointId(f"{f}_joint"), model.getFrameId(f"{f}_link")
        gm.addGeometryObject(
            pin.GeometryObject(f"{f}_capsule", joint, frame, along_x, coal.Capsule(CAPSULE_R, CAPSULE_L))
        )
    for g in extra or ():
        gm.addGeometryObject(g(model))
    return Hand(model, None, source="toy", fingers={"a": "a_tip", "b": "b_tip"}, collision_model=gm, point_tips=True)


def capsule_segment(hand: Hand, q: np.ndarray, finger: str) -> tuple[np.ndarray, np.ndarray]:
    oMi = fk(hand.model, q).oMi[hand.model.getJointId(f"{finger}_joint")]
    return oMi.act(np.zeros(3)), oMi.act(np.array([CAPSULE_L, 0.0, 0.0]))


def test_sphere_against_capsule_is_the_closed_form(rng):
    hand = toy_hand()
    n_inside = 0
    for _ in range(30):
        q = rng.uniform(-2.5, 2.5, size=2)
        a0, a1 = capsule_segment(hand, q, "a")
        centre = a0 + rng.uniform(-0.01, 0.045) * (a1 - a0) / CAPSULE_L + rng.normal(0.0, 0.012, 3)
        radius = float(rng.uniform(0.002, 0.015))
        report = CollisionChecker(hand, GraspedObject.sphere(radius, centre)).report(hand.configuration(q))
        (pair,) = [d for d in report.finger_object if d.a == "a_capsule"]
        expected = point_segment(centre, a0, a1) - CAPSULE_R - radius
        assert pair.distance == pytest.approx(expected, abs=1e-12)
        assert point_segment(pair.p_world_a, a0, a1) == pytest.approx(CAPSULE_R, abs=1e-12)
        assert np.linalg.norm(pair.p_world_b - centre) == pytest.approx(radius, abs=1e-12)
        assert (pair.finger_a, pair.link_a, pair.b) == ("a", "a_link", "object")
        n_inside += expected < 0
    assert 3 <= n_inside <= 27  # both signs were exercised


def test_capsules_of_two_fingers_are_the_segment_distance_apart(rng):
    hand = toy_hand()
    obj = GraspedObject.sphere(0.01, [1.0, 1.0, 1.0])
    signs = set()
    for _ in range(30):
        q = rng.uniform(-2.5, 2.5, size=2)
        report = checker_for(hand, obj).report(hand.configuration(q))
        (pair,) = report.finger_finger
        expected = segment_segment(*capsule_segment(hand, q, "a"), *capsule_segment(hand, q, "b")) - 2 * CAPSULE_R
        assert pair.distance == pytest.approx(expected, abs=1e-12)
        assert {pair.finger_a, pair.finger_b} == {"a", "b"}
        assert report.overlaps(0.0) == (expected < 0)
        signs.add(expected < 0)
    assert signs == {True, False}


def test_no_geometry_is_excused_a_tip_ball_through_the_contact_is_measured():
    """A ball at finger a's tip is measured like any other shape: it touches, then it sinks in, by its true depth."""
    ball_r = 0.003

    def tip_ball(model):
        return pin.GeometryObject(
            "a_ball",
            model.getJointId("a_joint"),
            model.getFrameId("a_tip"),
            pin.SE3(np.eye(3), np.array([0.04 - ball_r, 0.0, 0.0])),
            coal.Sphere(ball_r),
        )

    hand = toy_hand([tip_ball])
    conf = hand.configuration(np.zeros(2))
    centre = np.array([0.04 - ball_r, 0.0, 0.0])
    for gap in (0.0, -0.0084, 0.002):  # touching, 8.4 mm inside (the shipped Allegro grasp's index tip), apart
        obj = GraspedObject.sphere(0.01, centre + np.array([ball_r + 0.01 + gap, 0.0, 0.0]))
        report = collision_report(conf, obj)
        assert by_name(report)[("a_ball", "object")] == pytest.approx(gap, abs=1e-12)
        assert report.penetrates() == (gap < -2e-4)
        if gap < 0:
            assert report.deepest().a == "a_ball" and report.depth == pytest.approx(-gap, abs=1e-12)


def test_a_triangle_mesh_collides_as_its_convex_hull():
    """A ball centred inside a cube mesh overlaps it by half the side plus its radius (the hull's depth)."""
    half = 0.01
    corners = np.array(list(itertools.product((-half, half), repeat=3)))
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1)]
    faces += [(2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(len(faces), len(corners))
    mesh.addVertices(corners)
    mesh.addTriangles(np.array(faces, dtype=np.int64))
    mesh.endModel()

    def cube(model):
        placement = pin.SE3(np.eye(3), np.array([0.0, -0.05, 0.0]))
        return pin.GeometryObject("a_cube", model.getJointId("a_joint"), model.getFrameId("a_link"), placement, mesh)

    hand = toy_hand([cube])
    obj = GraspedObject.sphere(0.002, [0.0, -0.05, 0.0])
    report = collision_report(hand.configuration(np.zeros(2)), obj)
    assert by_name(report)[("a_cube", "object")] == pytest.approx(-(half + 0.002), abs=1e-9)
    # the raw mesh would call it apart: the ball touches no triangle
    res = coal.DistanceResult()
    coal.distance(mesh, pin.SE3.Identity(), coal.Sphere(0.002), pin.SE3.Identity(), coal.DistanceRequest(), res)
    assert res.min_distance > 0


# ---------------------------------------------------------------------- the built-in hand's geometry
def test_builtin_collision_geometry_follows_the_visuals_and_leaves_the_model_alone():
    import xacro

    hand = dexmanip.load_hand("three_finger")
    gm = hand.collision_model
    shapes = {g.name: g.geometry for g in gm.geometryObjects}
    assert len(shapes) == 1 + 3 * 6
    for f in ("f1", "f2", "f3"):
        assert shapes[f"{f}_link1_0"].radius == LINK_RADIUS and 2 * shapes[f"{f}_link1_0"].halfLength == L1
        assert shapes[f"{f}_link2_0"].radius == LINK_RADIUS and 2 * shapes[f"{f}_link2_0"].halfLength == L2
        shaft = shapes[f"{f}_link3_0"]
        assert shaft.radius == LINK_RADIUS and 2 * shaft.halfLength == pytest.approx(L3 - PAD_LENGTH, abs=1e-15)
        for k in (2, 3):
            assert isinstance(shapes[f"{f}_link{k}_1"], coal.Sphere) and shapes[f"{f}_link{k}_1"].radius == JOINT_BALL
        assert f"{f}_tip_0" not in shapes  # the tip is the paper's point: no shape of its own
    # every collision radius near the palm is below half the distance between neighbouring posts
    assert JOINT_BALL < BASE_RADIUS * math.sin(math.pi / 3)
    # the kinematic model is the one built without any <collision> element
    root = ET.fromstring(xacro.process_file(str(MODELS / "three_finger_hand.urdf.xacro")).toxml())
    for link in root.iter("link"):
        for c in link.findall("collision"):
            link.remove(c)
    bare = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    assert [f.name for f in bare.frames] == hand.frame_names
    assert list(bare.names) == list(hand.model.names)
    for a, b in zip(bare.frames, hand.model.frames, strict=True):
        assert a.placement == b.placement and a.parentJoint == b.parentJoint
    for j in range(bare.njoints):
        assert bare.jointPlacements[j] == hand.model.jointPlacements[j]
        np.testing.assert_array_equal(
            bare.inertias[j].toDynamicParameters(), hand.model.inertias[j].toDynamicParameters()
        )
    assert [f.pad_source for f in hand.fingers] == ["tip frame origin"] * 3  # the built-in hand has point tips


def test_finger_membership_palm_and_wrist_belong_to_no_finger(tmp_path):
    hand = dexmanip.load_hand("three_finger")
    members = dict(
        zip(
            [g.name for g in hand.collision_model.geometryObjects],
            finger_membership(hand, hand.collision_model),
            strict=True,
        )
    )
    assert members.pop("palm_0") is None
    for f in ("f1", "f2", "f3"):
        assert members.pop(f"{f}_base_0") is None  # fixed to the palm
    assert all(name.startswith(finger) for name, finger in members.items())
    wrist = dexmanip.load_hand(wrapped_three_finger_urdf(tmp_path, wrist=True))
    assert all("root_joint" in f.joint_names for f in wrist.fingers)  # a joint every finger shares
    wmembers = dict(
        zip(
            [g.name for g in wrist.collision_model.geometryObjects],
            finger_membership(wrist, wrist.collision_model),
            strict=True,
        )
    )
    assert wmembers["palm_0"] is None and wmembers["f2_link3_0"] == "f2"
    # at the wrist's zero the wrapped hand measures what the built-in one does: to 1e-12 where a ball is in the
    # pair (closed forms), to GJK's tolerance for two cylinders (coal warm-starts GJK from the checker's previous
    # call, so the last digits depend on what the cached checker measured before)
    q = wrist.q_from_fingers({f"{f}_joint{k + 1}": v for f, js in S1_JOINTS.items() for k, v in enumerate(js)})
    a = collision_report(wrist.configuration(q), s1_sphere())
    _, conf = s1_hand_and_conf()
    b = collision_report(conf, s1_sphere())
    assert by_name(a).keys() == by_name(b).keys()
    shapes = {g.name: g.geometry for g in wrist.collision_model.geometryObjects}
    n_gjk = 0
    for (x, y), v in by_name(b).items():
        gjk = all(isinstance(shapes.get(n), coal.Cylinder) for n in (x, y))
        n_gjk += gjk
        assert by_name(a)[(x, y)] == pytest.approx(v, abs=2 * GJK_TOLERANCE if gjk else 1e-12)
    assert 0 < n_gjk < len(by_name(b))


def test_the_closed_forms_of_conftest_measure_what_coal_does(rng):
    """conftest.three_finger_shapes, the independent geometry of other test modules, against coal near S1."""
    hand, conf0 = s1_hand_and_conf()
    obj = s1_sphere()
    n_inside = 0
    for _ in range(30):
        q = np.clip(conf0.q + rng.normal(0.0, 0.4, conf0.q.shape), hand.lower_limits, hand.upper_limits)
        shapes = three_finger_shapes(hand, q)
        report = CollisionChecker(hand, obj).report(hand.configuration(q))
        palm = {"palm_0", "f1_base_0", "f2_base_0", "f3_base_0"}  # geometry of no finger, measured too
        assert {d.a for d in report.finger_object} == set(shapes) | palm
        for d in report.finger_object:
            if d.a in palm:
                continue
            expected = sphere_shape_distance(shapes[d.a], obj.position, R_OBJECT)
            assert d.distance == pytest.approx(expected, abs=2 * GJK_TOLERANCE), d.a
            n_inside += d.distance < 0
        for d in report.finger_finger:
            lower, upper = shape_shape_bounds(shapes[d.a], shapes[d.b])
            assert lower - 2 * GJK_TOLERANCE <= d.distance <= upper + 2 * GJK_TOLERANCE, (d.a, d.b)
    assert n_inside > 30


def test_a_deep_overlap_of_two_cylinders_has_a_finite_depth():
    """At this posture f2's post and f3's link 2 overlap by 2.07 to 2.25 mm (closed-form bounds).

    coal 3.0.3 answers -1.797e308 (-DBL_MAX) with the checker's epa_tolerance of 1e-9 (GJK_TOLERANCE), and
    -2.2468 mm with 1e-8 or looser: the report then says "overlap by inf mm" and a sweep's or a comparison's
    penetration is 1.8e308 m. About 1 in 20 overlapping cylinder pairs at random postures.
    """
    hand = dexmanip.load_hand("three_finger")
    q = np.array(
        [
            -0.69933593,
            -0.37550463,
            1.92950925,
            -0.67248653,
            -0.47484677,
            -0.71619012,
            -0.12085349,
            -1.27771052,
            0.22029197,
        ]
    )
    report = CollisionChecker(hand, GraspedObject.sphere(0.02, [0.0, 0.0, 0.04])).report(hand.configuration(q))
    (pair,) = [d for d in report.finger_finger if (d.a, d.b) == ("f2_link1_0", "f3_link2_0")]
    shapes = three_finger_shapes(hand, q)
    lower, upper = shape_shape_bounds(shapes["f2_link1_0"], shapes["f3_link2_0"])
    assert -2.25e-3 < lower < upper < -2.0e-3
    assert lower - 1e-9 <= pair.distance <= upper + 1e-9


# ---------------------------------------------------------------------- the paper's grasps
def test_s1_has_no_penetration_and_no_finger_overlap():
    placed = dexmanip.load_grasp(S1_FILE).place()
    conf, obj = placed.configuration, placed.obj
    report = collision_report(conf, obj)
    assert report.method == "geometry"
    assert not report.penetrates(0.0) and not report.overlaps(0.0) and not report.collides()
    data, model = fk(conf.hand.model, conf.q), conf.hand.model
    centre = obj.position
    for finger, closest in zip(("f1", "f2", "f3"), report.closest_per_finger(), strict=True):
        # link 3's cylinder, 4 mm short of the tip, is the closest: sdf of the sphere's centre minus R
        assert (closest.finger_a, closest.a) == (finger, f"{finger}_link3_0")
        expected = cylinder_sdf(centre, *shaft_axis(data, model, finger), LINK_RADIUS) - R_OBJECT
        assert closest.distance == pytest.approx(expected, abs=1e-12)
        assert closest.distance == pytest.approx(3.874e-4, abs=1e-7)
    # the closest fingers: neighbouring joint-2 balls, 2 rho sin60 - 2 (3.4 mm) = 0.1615 mm apart
    worst = report.min_finger_finger()
    assert worst is not None and {worst.a[3:], worst.b[3:]} == {"link2_1"}
    assert worst.distance == pytest.approx(2 * BASE_RADIUS * math.sin(math.pi / 3) - 2 * JOINT_BALL, abs=1e-15)
    assert worst.distance == pytest.approx(1.6152e-4, abs=1e-8)
    assert report.describe()[0] == "finger 'f1': link f1_link3 is 0.387 mm from the object (geometry f1_link3_0)"


def test_s2_link3_enters_the_sphere_by_its_centre_line_depth_plus_its_radius():
    placed = dexmanip.load_grasp(S2_FILE).place()
    conf, obj = placed.configuration, placed.obj
    report = collision_report(conf, obj)
    centre_line = segment_depths(conf.hand, conf.q, obj.position, R_OBJECT)  # closed form, > 0 inside
    assert centre_line == pytest.approx(5.34e-4, abs=1e-6)
    data, model = fk(conf.hand.model, conf.q), conf.hand.model
    sampled = {c.finger: c.clearance for c in finger_clearances(conf, obj)}
    for finger, closest in zip(("f1", "f2", "f3"), report.closest_per_finger(), strict=True):
        assert closest.a == f"{finger}_link3_0"
        # the deepest point of the centre line lies on the cylinder's side (12.4 mm from joint 3 < 16 mm)
        a, b = shaft_axis(data, model, finger)
        assert cylinder_sdf(obj.position, a, b, LINK_RADIUS) == pytest.approx(
            point_segment(obj.position, a, b) - LINK_RADIUS, abs=1e-15
        )
        assert closest.distance == pytest.approx(-(centre_line + LINK_RADIUS), abs=1e-12)
        assert closest.distance == pytest.approx(sampled[finger] - LINK_RADIUS, abs=1e-6)
        assert obj.signed_distance(closest.p_world_a) == pytest.approx(closest.distance, abs=1e-12)
    assert report.penetrates() and report.depth == pytest.approx(3.034e-3, abs=1e-6)
    assert report.describe()[0] == "finger 'f1': link f1_link3 is 3.034 mm inside the object (geometry f1_link3_0)"
    assert [d.a for d in report.penetrating()] == ["f1_link3_0", "f2_link3_0", "f3_link3_0"]


def test_alternative_bases_drive_link3_into_the_sphere():
    """Bases yawed (0, 60, 120) deg, placed so that the S1 joints still reach the S1 contacts (paper-notes)."""
    reach = L2 * math.cos(math.pi / 6) + L3 * math.cos(2 * math.pi / 3)
    args = {}
    for k, (azimuth, yaw) in enumerate(zip((180, 300, 60), (0, 60, 120), strict=True), 1):
        args[f"f{k}_x"] = (R_OBJECT + reach) * math.cos(math.radians(azimuth))
        args[f"f{k}_y"] = (R_OBJECT + reach) * math.sin(math.radians(azimuth))
        args[f"f{k}_yaw"] = math.radians(yaw)
    hand, conf = s1_hand_and_conf(dexmanip.load_hand("three_finger", **args))
    obj = s1_sphere()
    for f in hand.fingers:
        assert obj.signed_distance(conf.position(f.tip_frame)) == pytest.approx(0.0, abs=1e-15)
    report = collision_report(conf, obj)
    data, model = fk(hand.model, conf.q), hand.model
    for finger in ("f1", "f2", "f3"):
        # joint 3 and the tip are both on the sphere: link 3 is a chord, deepest at its middle
        j3 = data.oMi[model.getJointId(f"{finger}_joint3")].translation
        tip = data.oMf[model.getFrameId(f"{finger}_tip")].translation
        assert np.linalg.norm(j3 - obj.position) == pytest.approx(R_OBJECT, abs=1e-15)
        chord_depth = R_OBJECT - np.linalg.norm((j3 + tip) / 2 - obj.position)
        assert chord_depth == pytest.approx(R_OBJECT * (1 - math.cos(math.pi / 6)), abs=1e-15)  # 2.68 mm
        d = by_name(report)
        assert d[(f"{finger}_link3_0", "object")] == pytest.approx(-(chord_depth + LINK_RADIUS), abs=1e-12)
        assert d[(f"{finger}_link3_1", "object")] == pytest.approx(-JOINT_BALL, abs=1e-12)  # centred on the surface
    assert report.depth == pytest.approx(5.1795e-3, abs=1e-7)
    assert not report.overlaps()  # the fingers come from outside, far apart


def test_two_fingers_crossing_under_the_ball_overlap():
    """f1 and f2 aim at the same point under the ball, f1's link 2 steeper: the link-2 cylinders cross."""
    hand = dexmanip.load_hand("three_finger")
    base = {f: fk(hand.model, hand.neutral()).oMf[hand.model.getFrameId(f"{f}_base")] for f in ("f1", "f2")}
    target = 0.012 * np.array([math.cos(math.radians(240)), math.sin(math.radians(240)), 0.0])  # between them

    def theta1(f: str) -> float:
        d = base[f].rotation.T @ (target - base[f].translation)
        return math.atan2(d[1], d[0])

    q = hand.q_from_fingers({"f1": [theta1("f1"), 0.5, 1.0], "f2": [theta1("f2"), 0.45, 1.0], "f3": S1_JOINTS["f3"]})
    hand.check_q(q, enforce_limits=True)
    conf = hand.configuration(q)
    report = collision_report(conf, s1_sphere())
    data, model = fk(hand.model, q), hand.model
    a0, a1, b0, b1 = (data.oMi[model.getJointId(f"{f}_joint{k}")].translation for f in ("f1", "f2") for k in (2, 3))
    n = np.cross(a1 - a0, b1 - b0)
    n /= np.linalg.norm(n)
    s = abs(float((b0 - a0) @ n))
    # the axes' closest points are interior (10.6 mm along 30 mm links) and under the ball's bottom
    assert segment_segment(a0, a1, b0, b1) == pytest.approx(s, abs=1e-15)
    crossing = next(d for d in report.finger_finger if (d.a, d.b) == ("f1_link2_0", "f2_link2_0"))
    assert crossing.distance == pytest.approx(s - 2 * LINK_RADIUS, abs=2e-7)  # EPA_TOLERANCE 1e-7: penetration
    assert crossing.distance < -4e-3
    assert max(crossing.p_world_a[2], crossing.p_world_b[2]) < H_CENTRE - R_OBJECT
    assert report.overlaps() and report.min_finger_finger() == crossing
    assert report.overlap == pytest.approx(-crossing.distance)
    assert "fingers 'f1' and 'f2': links f1_link2 and f2_link2 overlap by 4.41" in "\n".join(report.describe())
    # restricted to other finger pairs, the crossing is not measured
    others = collision_report(conf, s1_sphere(), finger_pairs=[("f1", "f3"), ("f2", "f3")])
    assert not others.overlaps() and {(d.finger_a, d.finger_b) for d in others.finger_finger} == {
        ("f1", "f3"),
        ("f2", "f3"),
    }


def test_closest_only_reports_answer_like_full_ones():
    placed = [dexmanip.load_grasp(f).place() for f in (S1_FILE, S2_FILE)]
    for p in placed:
        full = collision_report(p.configuration, p.obj)
        fast = collision_report(p.configuration, p.obj, closest_only=True)
        assert len(fast.finger_object) == 4 and len(fast.finger_finger) == 3  # three fingers and the palm
        assert fast.describe() == full.describe()
        assert fast.min_finger_object() == full.min_finger_object()
        assert fast.min_finger_finger() == full.min_finger_finger()
        assert fast.penetrates() == full.penetrates()
    # a subset of fingers: only theirs
    p = placed[1]
    sub = collision_report(p.configuration, p.obj, fingers=["f2"], closest_only=True)
    assert sorted(map(str, (d.finger_a for d in sub.finger_object))) == ["None", "f2"] and sub.finger_finger == ()


# ---------------------------------------------------------------------- objects, the MJCF copy, other hands
@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_box_and_cylinder_objects_against_a_joint_ball(shape, rng):
    """Ball (a joint) against a rotated box or cylinder: the object's own signed distance at the centre minus r."""
    hand, conf = s1_hand_and_conf()
    centre = fk(hand.model, conf.q).oMi[hand.model.getJointId("f1_joint3")].translation
    for _ in range(10):
        rotation = pin.exp3(rng.normal(size=3))
        position = centre + rng.normal(0.0, 0.006, 3)
        if shape == "box":
            obj = GraspedObject("box", position, rotation, size=np.array([0.012, 0.02, 0.008]))
        else:
            obj = GraspedObject("cylinder", position, rotation, radius=0.006, length=0.02)
        report = CollisionChecker(hand, obj).report(conf)
        expected = float(obj.signed_distance(centre)) - JOINT_BALL
        assert by_name(report)[("f1_link3_1", "object")] == pytest.approx(expected, abs=1e-9)


def test_mjcf_copy_gives_the_same_distances(rng):
    xacro_hand, mjcf_hand = dexmanip.load_hand("three_finger"), dexmanip.load_hand(str(XML))
    assert sorted(g.name for g in mjcf_hand.collision_model.geometryObjects) == sorted(
        g.name for g in xacro_hand.collision_model.geometryObjects
    )
    for f in mjcf_hand.fingers:
        # not marked point tips, but the tip frame lies in free space 4 mm (PAD_LENGTH) beyond the end of
        # link 3's cylinder, on its axis: a bare frame off its link's shape touches with that point
        assert mjcf_hand.touch_shape(f.tip_frame) is None
        assert xacro_hand.touch_shape(f.tip_frame) is None  # the built-in hand keeps the paper's point tips
        ids = tip_geometry_ids(mjcf_hand.model, mjcf_hand.collision_model, f.tip_frame)
        gap, _ = origin_distance(mjcf_hand.model, mjcf_hand.collision_model, f.tip_frame, ids)
        assert gap == pytest.approx(PAD_LENGTH, abs=1e-9)
    postures = [xacro_hand.q_from_fingers(S1_JOINTS), dexmanip.load_grasp(S2_FILE).place().q]
    postures += [rng.uniform(xacro_hand.lower_limits, xacro_hand.upper_limits) for _ in range(10)]
    obj = s1_sphere()
    n_overlapping = 0
    for q in postures:
        a = collision_report(xacro_hand.configuration(q), obj)
        b = collision_report(mjcf_hand.configuration(q), obj)
        da = {frozenset(k): v for k, v in by_name(a).items()}
        db = {frozenset(k): v for k, v in by_name(b).items()}
        assert da.keys() == db.keys() and len(da) == 19 + 75  # every shape against the object, 5 x 5 per finger pair
        for k, v in da.items():
            assert db[k] == pytest.approx(v, abs=1e-9), k
        n_overlapping += a.collides()
    assert n_overlapping >= 3  # random postures do collide


@pytest.mark.skipif(not ALLEGRO_MJCF.is_file(), reason="models/hands is not in this checkout")
def test_menagerie_allegro_loads_with_geometry_and_a_sane_report():
    hand = dexmanip.load_hand(str(ALLEGRO_MJCF))
    gm = hand.collision_model
    members = dict(zip([g.name for g in gm.geometryObjects], finger_membership(hand, gm), strict=True))
    assert members.pop("palm_geom1") is None
    assert all(name.startswith(finger) for name, finger in members.items()) and len(members) == 20
    q = hand.neutral()
    conf = hand.configuration(q)
    # a ball 12 mm beyond the index fingertip capsule's end, on its axis
    data, gdata = hand.model.createData(), pin.GeometryData(gm)
    pin.updateGeometryPlacements(hand.model, data, gm, gdata, q)
    k = [g.name for g in gm.geometryObjects].index("ff_tip_geom1")
    capsule, oMg = gm.geometryObjects[k].geometry, gdata.oMg[k]
    ends = [oMg.act(np.array([0.0, 0.0, z * capsule.halfLength])) for z in (-1.0, 1.0)]
    centre = ends[1] + (ends[1] - ends[0]) / np.linalg.norm(ends[1] - ends[0]) * (capsule.radius + 0.012 + 0.01)
    obj = GraspedObject.sphere(0.01, centre)
    report = collision_report(conf, obj)
    d = by_name(report)
    assert d[("ff_tip_geom1", "object")] == pytest.approx(
        point_segment(centre, *ends) - capsule.radius - 0.01, abs=1e-12
    )
    assert d[("ff_tip_geom1", "object")] == pytest.approx(0.012, abs=1e-12)
    assert all(np.isfinite(list(d.values())))
    assert not report.collides() and report.min_finger_finger().distance > 0.01  # spread fingers at neutral


def test_without_collision_geometry_the_centre_lines_are_reported():
    built = dexmanip.load_hand("three_finger")
    hand = Hand(
        built.model,
        None,
        source="no geometry",
        fingers={f.name: f.tip_frame for f in built.fingers},
        collision_model=None,
        point_tips=True,
    )
    placed = dexmanip.load_grasp(S2_FILE).place()
    conf = hand.configuration(placed.q)
    report = collision_report(conf, placed.obj)
    assert report.method == "centre lines" and "no collision geometry" in report.note
    assert report.finger_finger == ()
    expected = finger_clearances(conf, placed.obj)
    assert [d.distance for d in report.finger_object] == [c.clearance for c in expected]
    assert report.finger_object[0].a == "f1_joint3 -> f1_tip"
    assert report.depth == pytest.approx(5.34e-4, abs=1e-6)
    assert report.penetrates()  # deeper than the centre-line tolerance, 0.2 mm
    assert report.tolerance == 2e-4
    assert report.describe()[0] == "finger 'f1': f1_joint3 -> f1_tip is 0.534 mm inside the object (link centre line)"
    for d in report.finger_object:  # the object's points are on its surface
        assert placed.obj.signed_distance(d.p_world_b) == pytest.approx(0.0, abs=1e-15)


def test_checkers_are_cached_and_inputs_checked():
    hand, conf = s1_hand_and_conf()
    obj = s1_sphere()
    checker = checker_for(hand, obj)
    assert checker_for(hand, GraspedObject.sphere(R_OBJECT, [0.0, 0.0, H_CENTRE])) is checker
    assert checker_for(hand, GraspedObject.sphere(R_OBJECT, [0.0, 0.0, H_CENTRE + 1e-3])) is not checker
    collision_report(conf, obj)
    assert checker_for(hand, obj) is checker  # built once
    other = dexmanip.load_hand(str(XML))
    with pytest.raises(ConfigurationError, match="configuration is of hand"):
        checker.report(other.configuration(other.neutral()))
    with pytest.raises(FingerNotFound, match="f4"):
        checker.report(conf, fingers=["f4"])
    assert "19 geometry objects, 75 finger-finger pairs" in repr(checker)


def test_signed_distances_are_the_reports_numbers(rng):
    """The arrays an optimiser reads (CollisionChecker.signed_distances) are the report's pairs, in order.

    Equal to coal's tolerance: GJK starts from its previous answer, so a repeated query moves by ~1e-9 m, and
    the witness points of two parallel faces are any pair of facing points.
    """
    hand = dexmanip.load_hand(str(MODELS / "hands" / "wonik_allegro" / "right_hand.xml"))
    obj = GraspedObject.sphere(0.03, [0.03, -0.02, 0.09])
    checker = CollisionChecker(hand, obj)
    lo, hi = hand.lower_limits, hand.upper_limits
    for _ in range(5):
        q = rng.uniform(lo, hi)
        report = checker.report(hand.configuration(q))
        d, p_a, p_b = checker.signed_distances(q)
        pairs = (*report.finger_object, *report.finger_finger)
        assert [(s[0], s[1], s[2], s[3]) for s in checker.pair_shapes] == [
            (x.a, x.b, x.link_a, x.link_b) for x in pairs
        ]
        assert checker.n_object_pairs == len(report.finger_object)
        np.testing.assert_allclose(d, [x.distance for x in pairs], rtol=0, atol=1e-8)
        # witness points (not unique between parallel faces): they realise the distance when the shapes are apart
        apart = d > 1e-9
        np.testing.assert_allclose(np.linalg.norm(p_a - p_b, axis=1)[apart], d[apart], rtol=0, atol=1e-8)
        d_obj, _, _ = checker.signed_distances(q, finger_pairs=False)
        np.testing.assert_allclose(d_obj, d[: checker.n_object_pairs], rtol=0, atol=1e-8)
