"""Grasps (dexmanip.grasp): a frozen description; place() solves IK and the kinematics once."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml
from conftest import (
    BASE_RADIUS,
    H_CENTRE,
    JOINT_BALL,
    LINK_RADIUS,
    R_OBJECT,
    S1_CONTACTS_OBJECT,
    S1_FILE,
    S1_JOINTS,
    S2_FILE,
    fd_frame_jacobian,
    fk,
    point_segment,
    s1_grasp,
    segment_depths,
    shaft_axis,
    shape_shape_bounds,
    skew,
    sphere_shape_distance,
    three_finger_shapes,
)

import dexmanip
from dexmanip import ConfigurationError, UnreachableContact, load_grasp, place
from dexmanip.contacts import Contact
from dexmanip.grasp import Grasp, PlacedGrasp
from dexmanip.objects import GraspedObject

BASE = yaml.safe_load(S1_FILE.read_text())
S1_Q = np.concatenate(list(S1_JOINTS.values()))


def s1_without_joints(tmp_path, **changes):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data.pop("joints")
    data.update(changes)
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_grasp(path)


# ---------------------------------------------------------------------- the description
def test_a_grasp_is_a_frozen_description_that_solves_nothing(tmp_path):
    far = s1_without_joints(tmp_path, object={**BASE["object"], "position": [0.0, 0.0, 0.2]})
    assert far.q is None  # built: nothing was solved, so nothing failed yet
    with pytest.raises(dataclasses.FrozenInstanceError):
        far.name = "other"  # type: ignore[misc]
    with pytest.raises(UnreachableContact, match=r"contact 'c\d \(link f\d_tip\)' cannot reach target"):
        place(far)
    assert "joints=by IK" in repr(far) and "c1@f1_tip" in repr(far)


def test_grasp_validation(three_finger):
    obj = GraspedObject.sphere(0.02, [0, 0, 0.05])
    c = Contact("c1", "f1_tip", np.zeros(3))
    with pytest.raises(ConfigurationError, match="at least one contact"):
        Grasp(three_finger, obj, [])
    with pytest.raises(ConfigurationError, match="contact names must be unique"):
        Grasp(three_finger, obj, [c, Contact("c1", "f2_tip", np.zeros(3))])
    with pytest.raises(dexmanip.FrameNotFound, match="f9_tip"):
        Grasp(three_finger, obj, [Contact("c1", "f9_tip", np.zeros(3))])
    with pytest.raises(ConfigurationError, match=r"contact 'c1' is on 'palm', which no joint moves"):
        Grasp(three_finger, obj, [Contact("c1", "palm", np.zeros(3))], q=three_finger.neutral())
    with pytest.raises(ConfigurationError, match="point of contact 'c1' must have 3 entries"):
        Grasp(three_finger, obj, [Contact("c1", "f1_tip", np.zeros(2))])
    q = three_finger.neutral()
    q[1] = 2.0
    with pytest.raises(ConfigurationError, match=r"f1_joint2 = 2 not in"):
        Grasp(three_finger, obj, [c], q=q)
    with pytest.raises(ConfigurationError, match="contact model 'velcro' unknown"):
        Grasp(three_finger, obj, [c], model="velcro")
    g = Grasp(three_finger, obj, [c], model="soft_finger")
    assert g.model is dexmanip.ContactModel.SOFT_FINGER and isinstance(g.contacts, tuple)


# ---------------------------------------------------------------------- placing with joints given
def test_place_s1_contact_states_against_their_definitions():
    placed = place(s1_grasp())
    assert isinstance(placed, PlacedGrasp) and placed.ik is None
    np.testing.assert_array_equal(placed.q, S1_Q)
    assert placed.configuration.hand is placed.hand
    centre = np.array([0.0, 0.0, H_CENTRE])
    data = fk(placed.hand.model, S1_Q)
    for i, s in enumerate(placed.contact_states):
        p = centre + S1_CONTACTS_OBJECT[i]
        np.testing.assert_allclose(s.p_world, p, atol=1e-15)
        np.testing.assert_allclose(s.normal_world, S1_CONTACTS_OBJECT[i] / R_OBJECT, atol=1e-15)
        assert s.surface_distance == pytest.approx(0.0, abs=1e-15)
        assert s.ik_residual is None
        oMf = data.oMf[placed.hand.model.getFrameId(s.contact.link)]
        np.testing.assert_allclose(s.p_link, oMf.actInv(p), atol=1e-15)
        assert s.link_offset == pytest.approx(np.linalg.norm(oMf.translation - p), abs=1e-15)
        assert s.link_offset < 1e-12  # S1's joints put each tip on its contact
        # the contact Jacobian is the tip's, by finite differences (the point is the tip's origin)
        np.testing.assert_allclose(s.jacobian, fd_frame_jacobian(placed.hand.model, s.contact.link, S1_Q), atol=1e-8)
    J = placed.contact_jacobians()
    assert J.shape == (3, 6, 9)
    np.testing.assert_array_equal(J[2], placed.contact_states[2].jacobian)
    assert placed.joints_by_finger() == {k: pytest.approx(v, abs=0) for k, v in S1_JOINTS.items()}
    assert placed.warnings == ()
    # collisions: every finger shape against the sphere and the other fingers, nothing excused
    report = placed.collisions
    assert report.method == "geometry"
    shapes = three_finger_shapes(placed.hand, S1_Q)
    fingers = [d for d in report.finger_object if d.finger_a is not None]
    assert sorted(d.a for d in fingers) == sorted(shapes)
    # the palm (top face at z = 0) and the finger bases (cylinders 2 mm high, radius 4 mm, centred rho from
    # the palm's centre) are measured as the hand's: the base's nearest rim point is rho - 4 mm off the axis
    palm = {d.a: d.distance for d in report.finger_object if d.finger_a is None}
    base = np.hypot(centre[2] - 0.002, BASE_RADIUS - 0.004) - R_OBJECT
    assert palm == {"palm_0": pytest.approx(centre[2] - R_OBJECT, abs=1e-12)} | {
        f"{f}_base_0": pytest.approx(base, abs=1e-12) for f in ("f1", "f2", "f3")
    }
    for d in fingers:
        assert d.distance == pytest.approx(sphere_shape_distance(shapes[d.a], centre, R_OBJECT), abs=2e-9)
    for d in report.finger_finger:
        lower, upper = shape_shape_bounds(shapes[d.a], shapes[d.b])
        assert lower - 2e-9 <= d.distance <= upper + 2e-9
    # the closest: link 3's cylinder 0.387 mm from the sphere; neighbouring joint-2 balls 0.162 mm apart
    assert [(d.finger_a, d.a) for d in report.closest_per_finger()] == [(f, f"{f}_link3_0") for f in ("f1", "f2", "f3")]
    assert report.min_finger_object().distance == pytest.approx(3.874e-4, abs=1e-7)
    gap = 2 * BASE_RADIUS * np.sin(np.pi / 3) - 2 * JOINT_BALL
    assert report.min_finger_finger().distance == pytest.approx(gap, abs=1e-15) and gap > 0
    assert not report.collides(0.0)


def test_grasp_place_is_place(three_finger):
    g = s1_grasp()
    a, b = g.place(), place(g)
    assert a.grasp is g and b.grasp is g
    np.testing.assert_array_equal(a.contact_jacobians(), b.contact_jacobians())
    assert "PlacedGrasp(Grasp(name='paper_s1'" in repr(a)


def test_a_contact_off_its_link_origin_is_welded_where_it_is(three_finger, rng):
    """With joints given, a contact away from its link's origin moves as a point rigidly attached to the link."""
    q = three_finger.q_from_fingers(S1_JOINTS)
    obj = GraspedObject.sphere(R_OBJECT, [0.0, 0.0, H_CENTRE])
    p = S1_CONTACTS_OBJECT[0] + np.array([0.0, 0.0, 0.003])  # 3 mm above the f1 tip, off the sphere
    placed = place(Grasp(three_finger, obj, [Contact("c1", "f1_tip", p)], q=q))
    s = placed.contact_states[0]
    assert s.link_offset == pytest.approx(0.003, abs=1e-12)
    assert s.surface_distance == pytest.approx(np.hypot(R_OBJECT, 0.003) - R_OBJECT, abs=1e-15)
    assert any("0.224 mm outside the object's surface" in w for w in placed.warnings)
    assert any("3.000 mm from the origin of link frame 'f1_tip'" in w for w in placed.warnings)
    J_tip = three_finger.frame_jacobian("f1_tip", q)
    r = s.p_world - three_finger.frame_position("f1_tip", q)
    np.testing.assert_allclose(s.jacobian[:3], J_tip[:3] - skew(r) @ J_tip[3:], atol=1e-15)


def test_reference_point_in_the_object_frame():
    placed = place(s1_grasp(reference_point=[0.0, 0.0, 0.01]))
    np.testing.assert_allclose(placed.p_world_reference(), [0.0, 0.0, H_CENTRE + 0.01], atol=1e-15)
    np.testing.assert_allclose(placed.p_world_reference("com"), [0.0, 0.0, H_CENTRE], atol=1e-15)
    with pytest.raises(ConfigurationError, match="reference point must be 'com'"):
        placed.p_world_reference("centre")


# ---------------------------------------------------------------------- placing by IK
def test_ik_when_joints_omitted_reproduces_s1(tmp_path):
    start = {k: [float(x) + 0.1 for x in v] for k, v in BASE["joints"].items()}
    g = s1_without_joints(tmp_path, ik_start=start)
    placed = place(g)
    assert placed.ik is not None and placed.ik.is_feasible()
    for s in placed.contact_states:
        assert s.ik_residual is not None and s.ik_residual < 1e-9
        assert s.ik_residual == placed.ik.residuals[s.contact.link]
    np.testing.assert_allclose(placed.q, S1_Q, atol=1e-7)
    assert g.q is None  # the description is unchanged


def test_s2_by_ik_puts_each_tip_on_its_contact_and_warns_of_the_dip():
    placed = place(load_grasp(S2_FILE))
    hand = placed.hand
    q = placed.q
    assert np.all(q >= hand.lower_limits) and np.all(q <= hand.upper_limits)
    tips = hand.fingertip_positions(q)
    for s in placed.contact_states:
        assert np.linalg.norm(tips[s.contact.link.removesuffix("_tip")] - s.p_world) < 1e-9
    # link 3 reaches each contact from inside the sphere (paper-notes S2): its centre line 0.534 mm deep, by the
    # closed form, and its cylinder deeper by its radius where the deepest point is on the side (not the ends)
    depth = segment_depths(hand, q, placed.obj.position, placed.obj.radius)
    assert depth == pytest.approx(5.34e-4, abs=2e-6)
    data = fk(hand.model, q)
    expected = []
    for f in ("f1", "f2", "f3"):
        a, b = shaft_axis(data, hand.model, f)
        t = (placed.obj.position - a) @ (b - a) / ((b - a) @ (b - a))
        assert 0.0 < t < 1.0
        inside = placed.obj.radius - (point_segment(placed.obj.position, a, b) - LINK_RADIUS)
        assert inside == pytest.approx(depth + LINK_RADIUS, abs=1e-12)
        expected.append(
            f"finger {f!r}: link {f}_link3 is {inside * 1e3:.3f} mm inside the object (geometry {f}_link3_0)"
        )
    assert placed.collisions.depth == pytest.approx(depth + LINK_RADIUS, abs=1e-12)
    assert list(placed.warnings) == expected
    assert expected[0] == "finger 'f1': link f1_link3 is 3.034 mm inside the object (geometry f1_link3_0)"


def test_contact_off_surface_warns_with_distance(tmp_path):
    data = yaml.safe_load(yaml.safe_dump(BASE))
    data["contacts"][0]["point"] = [-0.0225, 0.0, 0.0]
    g = s1_without_joints(tmp_path, contacts=data["contacts"], ik_start=BASE["joints"])
    placed = place(g)
    assert any("contact 'c1' is 2.500 mm outside the object's surface" in w for w in placed.warnings)
    assert placed.contact_states[0].surface_distance == pytest.approx(0.0025, abs=1e-12)


def test_an_offset_point_of_the_link_is_brought_to_the_contact(three_finger):
    offset = np.array([0.0, 0.0, 0.002])
    obj = GraspedObject.sphere(R_OBJECT, [0.0, 0.0, H_CENTRE])
    contacts = [Contact(f"c{i + 1}", f"f{i + 1}_tip", S1_CONTACTS_OBJECT[i], offset=offset) for i in range(3)]
    placed = place(Grasp(three_finger, obj, contacts, ik_start=three_finger.q_from_fingers(S1_JOINTS)))
    conf = placed.configuration
    for s in placed.contact_states:
        assert np.linalg.norm(conf.point_position(s.contact.link, offset) - s.p_world) < 1e-6
        assert s.link_offset < 1e-6  # the touching point is on the contact ...
        assert np.linalg.norm(conf.position(s.contact.link) - s.p_world) == pytest.approx(
            0.002, abs=1e-6
        )  # ... not the origin
        np.testing.assert_allclose(s.p_link, offset, atol=1e-6)


def test_two_contacts_on_one_link_need_joints(three_finger):
    obj = GraspedObject.sphere(R_OBJECT, [0.0, 0.0, H_CENTRE])
    contacts = [Contact("a", "f1_tip", S1_CONTACTS_OBJECT[0]), Contact("b", "f1_tip", S1_CONTACTS_OBJECT[1])]
    with pytest.raises(ConfigurationError, match="two contacts on link 'f1_tip'"):
        place(Grasp(three_finger, obj, contacts))
    placed = place(Grasp(three_finger, obj, contacts, q=three_finger.q_from_fingers(S1_JOINTS)))
    assert len(placed.contact_states) == 2
