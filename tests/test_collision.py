"""Finger clearances (dexmanip.collision): link centre lines against the object, checked in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import H_CENTRE, R_OBJECT, S1_JOINTS, fk, segment_depths

from dexmanip.collision import PENETRATION_TOLERANCE, FingerClearance, chain_points, finger_clearances
from dexmanip.objects import GraspedObject


def test_clearances_equal_the_closed_form_segment_distance(three_finger, rng):
    """Sphere: the deepest point of a segment is its point closest to the centre (closed form)."""
    checked_inside = 0
    for _ in range(30):
        q = rng.uniform(three_finger.lower_limits, three_finger.upper_limits)
        conf = three_finger.configuration(q)
        tips = np.array(list(three_finger.fingertip_positions(q).values()))
        obj = GraspedObject.sphere(0.02, tips.mean(axis=0) + rng.normal(0, 0.01, 3))
        clear = finger_clearances(conf, obj, spacing=1e-5)
        for c in clear:
            exact = -segment_depths(three_finger, q, obj.position, obj.radius, fingers=(c.finger,))
            # sampling every 10 um: the sampled minimum is at most ~spacing^2 / (2 R) above the exact one
            assert c.clearance == pytest.approx(exact, abs=1e-8)
            assert float(obj.signed_distance(c.p_world_deepest)) == pytest.approx(c.clearance, abs=1e-15)
            assert c.depth == max(0.0, -c.clearance)
            checked_inside += c.clearance < 0
    assert checked_inside > 5  # some fingers did enter the sphere


def test_segments_and_their_names(three_finger):
    q = three_finger.q_from_fingers(S1_JOINTS)
    conf = three_finger.configuration(q)
    names, pts = chain_points(conf, three_finger.finger("f2"))
    assert names == ["f2_joint1", "f2_joint2", "f2_joint3", "f2_tip"]
    data = fk(three_finger.model, q)
    np.testing.assert_allclose(pts[1], data.oMi[three_finger.model.getJointId("f2_joint2")].translation, atol=0)
    np.testing.assert_allclose(pts[3], data.oMf[three_finger.model.getFrameId("f2_tip")].translation, atol=0)


def test_s1_touches_and_does_not_penetrate(three_finger):
    conf = three_finger.configuration(three_finger.q_from_fingers(S1_JOINTS))
    obj = GraspedObject.sphere(R_OBJECT, [0.0, 0.0, H_CENTRE])
    clear = finger_clearances(conf, obj)
    assert [c.finger for c in clear] == ["f1", "f2", "f3"]
    for c in clear:
        assert c.clearance == pytest.approx(0.0, abs=1e-9)  # the tip is on the surface
        assert not c.penetrates()
        assert c.segment[1] == f"{c.finger}_tip"
    only = finger_clearances(conf, obj, fingers=["f3"])
    assert [c.finger for c in only] == ["f3"] and only[0].clearance == clear[2].clearance


def test_a_sphere_through_a_finger_is_a_penetration(three_finger):
    q = three_finger.q_from_fingers(S1_JOINTS)
    conf = three_finger.configuration(q)
    mid = 0.5 * (conf.joint_position("f1_joint3") + conf.position("f1_tip"))
    obj = GraspedObject.sphere(0.004, mid)  # centred on link 3 of f1
    by = {c.finger: c for c in finger_clearances(conf, obj)}
    assert by["f1"].clearance == pytest.approx(-0.004, abs=1e-12)
    assert by["f1"].penetrates() and by["f1"].penetrates(0.0039) and not by["f1"].penetrates(0.0041)
    assert by["f1"].segment == ("f1_joint3", "f1_tip")
    assert by["f1"].describe() == "finger 'f1': segment f1_joint3 -> f1_tip is 4.000 mm inside the object"
    assert not by["f2"].penetrates() and by["f2"].depth == 0.0
    assert by["f2"].describe().startswith("finger 'f2': clearance ")


def test_object_resting_on_the_palm_is_not_a_finger_collision(three_finger):
    conf = three_finger.configuration(three_finger.q_from_fingers(S1_JOINTS))
    obj = GraspedObject.sphere(0.003, [0.0, 0.0, 0.002])  # in the palm, between the finger bases
    assert all(c.clearance > 0 for c in finger_clearances(conf, obj))


def test_tolerance_default():
    c = FingerClearance("f1", -1.5e-4, ("a", "b"), np.zeros(3))
    assert PENETRATION_TOLERANCE == 2e-4 and not c.penetrates() and c.penetrates(1e-4)
