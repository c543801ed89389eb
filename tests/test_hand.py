"""The built-in hand against the paper's analytic finger kinematics, and hand loading."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest
from conftest import (
    BASE_YAW,
    H_CENTRE,
    L1,
    L2,
    L3,
    R_OBJECT,
    S1_CONTACTS_OBJECT,
    S1_JOINTS,
    rot_z,
)

import dexmanip


def analytic_linear_jacobian(theta: np.ndarray, l1=L1, l2=L2, l3=L3) -> np.ndarray:
    """The paper's finger Jacobian in the finger base frame, with entry (1,2) corrected (erratum E1)."""
    t1, t2, t3 = theta
    c1, s1 = np.cos(t1), np.sin(t1)
    c2, s2 = np.cos(t2), np.sin(t2)
    c23, s23 = np.cos(t2 + t3), np.sin(t2 + t3)
    rho = l3 * c23 + l2 * c2
    return np.array(
        [
            [-rho * s1, -(l3 * s23 + l2 * s2) * c1, -l3 * c1 * s23],
            [rho * c1, -(l3 * s23 + l2 * s2) * s1, -l3 * s1 * s23],
            [0.0, l3 * c23 + l2 * c2, l3 * c23],
        ]
    )


def analytic_tip_base(theta, l1=L1, l2=L2, l3=L3) -> np.ndarray:
    t1, t2, t3 = theta
    rho = l2 * np.cos(t2) + l3 * np.cos(t2 + t3)
    return np.array([rho * np.cos(t1), rho * np.sin(t1), l1 + l2 * np.sin(t2) + l3 * np.sin(t2 + t3)])


def test_jacobian_matches_paper_analytic_at_s1_and_random(three_finger, rng):
    hand = three_finger
    postures = [hand.q_from_fingers(S1_JOINTS)]
    lo, hi = hand.lower_limits, hand.upper_limits
    postures += [rng.uniform(lo, hi) for _ in range(50)]
    for q in postures:
        hand.forward_kinematics(q)
        for i, finger in enumerate(hand.fingers):
            theta = q[list(finger.idx_q)]
            J = hand.frame_jacobian(finger.tip_frame)
            R = rot_z(BASE_YAW[i])
            J_lin = np.zeros((3, hand.nv))
            J_lin[:, list(finger.idx_v)] = R @ analytic_linear_jacobian(theta)
            np.testing.assert_allclose(J[:3], J_lin, atol=1e-12, rtol=0)
            # angular part: [z, a, a] with a the (common) axis of joints 2 and 3
            a = R @ rot_z(theta[0]) @ np.array([0.0, -1.0, 0.0])
            J_ang = np.zeros((3, hand.nv))
            J_ang[:, list(finger.idx_v)] = np.column_stack([[0, 0, 1.0], a, a])
            np.testing.assert_allclose(J[3:], J_ang, atol=1e-12, rtol=0)


def test_printed_jacobian_entry_is_a_typo(three_finger):
    """Erratum E1: the printed (1,2) entry disagrees with Pinocchio by up to 27 mm per rad."""
    theta = np.array([0.0, np.pi / 6, np.pi / 2])
    hand = three_finger
    q = hand.q_from_fingers({"f1": theta})
    J = hand.frame_jacobian("f1_tip", q)
    t2, t3 = theta[1], theta[2]
    printed_12 = -(L3 * np.cos(t2 + t3) + L2 * np.sin(t2)) * np.cos(theta[0])
    pin_12 = (rot_z(BASE_YAW[0]).T @ J[:3, :3])[0, 1]
    assert abs(printed_12 - pin_12) > 0.02


def test_s1_fingertips_on_contacts_and_no_link_inside_sphere(three_finger):
    hand = three_finger
    q = hand.q_from_fingers(S1_JOINTS)
    centre = np.array([0.0, 0.0, H_CENTRE])
    tips = hand.fingertip_positions(q)
    for i, name in enumerate(["f1", "f2", "f3"]):
        np.testing.assert_allclose(tips[name], centre + S1_CONTACTS_OBJECT[i], atol=1e-9, rtol=0)
    for finger in ["f1", "f2", "f3"]:
        pts = [hand.frame_position(f"{finger}_{s}") for s in ("link1", "link2", "link3", "tip")]
        for a, b in itertools.pairwise(pts):
            t = np.clip(np.dot(centre - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
            dist = np.linalg.norm(a + t * (b - a) - centre)
            assert dist >= R_OBJECT - 1e-9, f"{finger}: a link enters the sphere ({dist})"
    assert np.isclose(H_CENTRE, 0.0523205080757, atol=1e-12)


def test_xacro_arg_changes_model():
    base = dexmanip.load_hand("three_finger")
    longer = dexmanip.load_hand("three_finger", l2=0.040)
    theta = np.array([0.3, 0.4, 0.5])
    q = base.q_from_fingers({"f2": theta})
    d = longer.frame_position("f2_tip", q) - base.frame_position("f2_tip", q)
    # the finger base moves too (its radius depends on l2): compare tips relative to the base frame
    d_base = longer.frame_position("f2_base", q) - base.frame_position("f2_base", q)
    expected = rot_z(BASE_YAW[1]) @ (analytic_tip_base(theta, l2=0.040) - analytic_tip_base(theta))
    np.testing.assert_allclose(d - d_base, expected, atol=1e-12)
    assert np.linalg.norm(expected) > 0.005


def test_fingers_found_automatically(three_finger, allegro):
    assert [f.name for f in three_finger.fingers] == ["f1", "f2", "f3"]
    assert all(len(f.joint_names) == 3 for f in three_finger.fingers)
    auto = dexmanip.load_hand("allegro_right", fingers=None)
    assert len(allegro.fingers) == 4
    assert {f.tip_frame for f in allegro.fingers} == {
        "link_3.0_tip",
        "link_7.0_tip",
        "link_11.0_tip",
        "link_15.0_tip",
    }
    assert all(len(f.idx_v) == 4 for f in allegro.fingers)
    assert {f.tip_frame for f in auto.fingers} == {f.tip_frame for f in allegro.fingers}
    assert allegro.visual_model is not None and allegro.visual_model.ngeoms > 0


def test_left_allegro_and_explicit_fingers():
    hand = dexmanip.load_hand("allegro_left", fingers={"thumb": "link_15.0_tip"})
    assert [f.name for f in hand.fingers] == ["thumb"]
    assert hand.finger("thumb").joint_names == ("joint_12.0", "joint_13.0", "joint_14.0", "joint_15.0")


def test_add_frame_at_point_moves_with_link(three_finger, rng):
    hand = three_finger.copy()
    q = hand.q_from_fingers(S1_JOINTS)
    hand.forward_kinematics(q)
    p = hand.frame_position("f1_link3") + np.array([0.003, -0.002, 0.001])
    hand.add_frame("c_test", "f1_link3", p_world_point=p)
    np.testing.assert_allclose(hand.frame_position("c_test"), p, atol=1e-15)
    assert hand.model.frames[hand.frame_id("c_test")].type == pin.FrameType.OP_FRAME
    # v_point = v_link + w x (p - p_link) for a rigidly attached point
    for _ in range(5):
        q2 = rng.uniform(hand.lower_limits, hand.upper_limits)
        J_link = hand.frame_jacobian("f1_link3", q2)
        r = hand.frame_position("c_test") - hand.frame_position("f1_link3")
        expected = J_link[:3] - pin.skew(r) @ J_link[3:]
        np.testing.assert_allclose(hand.frame_jacobian("c_test")[:3], expected, atol=1e-14)
    assert not three_finger.model.existFrame("c_test")


def test_repr_and_describe(three_finger):
    text = repr(three_finger)
    assert "n_q=9" in text and "f1(3 joints -> f1_tip)" in text
    desc = three_finger.describe()
    assert "f2_joint3" in desc and "[-2.3562,  2.3562]" in desc


@pytest.mark.parametrize("name", ["three_finger", "allegro_right"])
def test_neutral_within_limits(name):
    hand = dexmanip.load_hand(name)
    q = hand.neutral()
    assert np.all(q >= hand.lower_limits) and np.all(q <= hand.upper_limits)
