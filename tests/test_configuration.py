"""Kinematics at one configuration (dexmanip.hand.configuration): read-only, against finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import S1_JOINTS, fk, skew

import dexmanip


def fd_point_jacobian(model: pin.Model, frame: str, p_frame_point: np.ndarray, q: np.ndarray, eps: float = 1e-6):
    """Linear rows of a point fixed in ``frame``, by central differences through pin.integrate."""
    fid = model.getFrameId(frame)
    J = np.zeros((3, model.nv))
    for k in range(model.nv):
        dv = np.zeros(model.nv)
        dv[k] = eps
        plus = fk(model, pin.integrate(model, q, dv)).oMf[fid].act(p_frame_point)
        minus = fk(model, pin.integrate(model, q, -dv)).oMf[fid].act(p_frame_point)
        J[:, k] = (plus - minus) / (2 * eps)
    return J


@pytest.mark.parametrize("name", ["three_finger", "allegro_right"])
def test_point_jacobian_matches_finite_differences(name, rng):
    hand = dexmanip.load_hand(name)
    frames = [f.tip_frame for f in hand.fingers] + [hand.model.frames[hand.model.nframes - 2].name]
    for _ in range(5):
        q = rng.uniform(hand.lower_limits, hand.upper_limits)
        conf = hand.configuration(q)
        for frame in frames:
            p = rng.normal(0.0, 0.01, 3)  # a point 1 cm or so from the frame's origin, in its coordinates
            J = conf.point_jacobian(frame, p)
            assert J.shape == (6, hand.nv)
            np.testing.assert_allclose(J[:3], fd_point_jacobian(hand.model, frame, p, q), atol=1e-8, rtol=0)
            # the angular rows are the link's: a point has no angular velocity of its own
            np.testing.assert_array_equal(J[3:], conf.jacobian(frame)[3:])
            # v_point = v_frame + w x r, r from the frame's origin to the point (world axes)
            r = conf.placement(frame).rotation @ p
            J_frame = conf.jacobian(frame)
            np.testing.assert_allclose(J[:3], J_frame[:3] - skew(r) @ J_frame[3:], atol=1e-15)


def test_point_of_the_origin_is_the_frame_jacobian(three_finger, rng):
    conf = three_finger.configuration(rng.uniform(three_finger.lower_limits, three_finger.upper_limits))
    np.testing.assert_array_equal(conf.point_jacobian("f2_tip", np.zeros(3)), conf.jacobian("f2_tip"))


def test_points_in_and_out_of_a_frame(three_finger, rng):
    q = rng.uniform(three_finger.lower_limits, three_finger.upper_limits)
    conf = three_finger.configuration(q)
    data = fk(three_finger.model, q)
    oMf = data.oMf[three_finger.model.getFrameId("f3_link3")]
    p_local = np.array([0.004, -0.002, 0.011])
    p_world = conf.point_position("f3_link3", p_local)
    np.testing.assert_allclose(p_world, oMf.rotation @ p_local + oMf.translation, atol=1e-15)
    np.testing.assert_allclose(conf.point_in_frame("f3_link3", p_world), p_local, atol=1e-15)
    np.testing.assert_allclose(conf.position("f3_link3"), oMf.translation, atol=0)
    jid = three_finger.model.getJointId("f3_joint2")
    np.testing.assert_allclose(conf.joint_position("f3_joint2"), data.oMi[jid].translation, atol=0)


def test_queries_leave_the_hand_and_the_configuration_unchanged(three_finger):
    hand = three_finger
    nframes = hand.model.nframes
    q = hand.q_from_fingers(S1_JOINTS)
    conf = hand.configuration(q)
    before = conf.position("f1_tip")
    # a second configuration elsewhere does not disturb the first (each has its own data)
    other = hand.configuration(hand.neutral())
    assert not np.allclose(other.position("f1_tip"), before)
    np.testing.assert_array_equal(conf.position("f1_tip"), before)
    # placements and arrays handed out are copies
    M = conf.placement("f1_tip")
    M.translation = np.zeros(3)
    conf.position("f1_tip")[:] = 0.0
    conf.jacobian("f1_tip")[:] = 0.0
    np.testing.assert_array_equal(conf.position("f1_tip"), before)
    assert np.abs(conf.jacobian("f1_tip")).max() > 0.01
    with pytest.raises(ValueError):
        conf.q[0] = 1.0  # read-only
    q[0] = 1.0  # the caller's array is not the configuration's
    assert conf.q[0] == 0.0
    for p in (conf.point_jacobian("f1_link2", np.ones(3) * 1e-3), hand.frame_jacobian("f2_tip", q)):
        assert p.shape == (6, 9)
    assert hand.model.nframes == nframes  # no frame added by any query
    assert not any(name.startswith("c") and name[1:].isdigit() for name in hand.frame_names)


def test_configuration_checks_q(three_finger):
    with pytest.raises(dexmanip.ConfigurationError, match=r"q has length 4, the hand has n_q = 9"):
        three_finger.configuration(np.zeros(4))
    with pytest.raises(dexmanip.FrameNotFound, match=r"unknown frame 'f9_tip'"):
        three_finger.configuration(three_finger.neutral()).position("f9_tip")
    assert "Configuration('three_finger', q=[" in repr(three_finger.configuration(three_finger.neutral()))
