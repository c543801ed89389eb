"""Position inverse kinematics (dexmanip.ik): reached targets, limits, failures, the hand untouched."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import FINGER_LENGTH, L1, L2, L3

import dexmanip
from dexmanip import UnreachableContact, solve_position_ik
from dexmanip.ik import IKRun


@pytest.mark.parametrize("name", ["three_finger", "allegro_right"])
def test_ik_reaches_seeded_reachable_targets(name, rng):
    hand = dexmanip.load_hand(name)
    lo, hi = hand.lower_limits, hand.upper_limits
    for _ in range(50):
        q_true = rng.uniform(lo, hi)
        targets = {f.tip_frame: hand.frame_position(f.tip_frame, q_true) for f in hand.fingers}
        q0 = np.clip(q_true + rng.normal(0.0, 0.3, hand.nq), lo, hi)
        res = solve_position_ik(hand, targets, q0, tolerance=1e-9)
        assert res.max_residual <= 1e-9 and res.is_feasible()
        assert np.all(res.q >= lo - 1e-12) and np.all(res.q <= hi + 1e-12)
        for frame, target in targets.items():
            assert np.linalg.norm(hand.frame_position(frame, res.q) - target) <= 1e-9


def test_ik_of_a_point_off_the_link_origin(three_finger, rng):
    """``points`` brings a point fixed in the link (a pad) to the target, not the link's origin."""
    hand = three_finger
    q_true = rng.uniform(hand.lower_limits, hand.upper_limits)
    pad = np.array([0.0, 0.0, 0.004])
    conf = hand.configuration(q_true)
    targets = {"f2_tip": conf.point_position("f2_tip", pad)}
    res = solve_position_ik(hand, targets, hand.neutral(), points={"f2_tip": pad}, tolerance=1e-10)
    reached = hand.configuration(res.q).point_position("f2_tip", pad)
    assert np.linalg.norm(reached - targets["f2_tip"]) <= 1e-10
    assert np.linalg.norm(hand.frame_position("f2_tip", res.q) - targets["f2_tip"]) == pytest.approx(0.004, abs=1e-9)


def test_ik_leaves_the_hand_unchanged_and_keeps_a_raw_record(three_finger):
    hand = three_finger
    nframes = hand.model.nframes
    q0 = hand.neutral()
    before = hand.fingertip_positions(q0)
    target = hand.frame_position("f1_tip", hand.q_from_fingers({"f1": [0.2, 0.3, 0.4]}))
    res = solve_position_ik(hand, {"f1_tip": target}, q0)
    assert hand.model.nframes == nframes
    for name, p in hand.fingertip_positions(q0).items():
        np.testing.assert_array_equal(p, before[name])
    raw = res.raw
    assert isinstance(raw, IKRun)
    np.testing.assert_array_equal(raw.x, res.q)
    assert raw.fun.shape == (3,) and raw.cost == pytest.approx(0.5 * float(raw.fun @ raw.fun))
    assert np.linalg.norm(raw.fun) == pytest.approx(res.residuals["f1_tip"], abs=1e-15)
    assert raw.nit >= 1 and isinstance(raw.message, str) and raw.message


def test_ik_reports_unreachable_target(three_finger):
    hand = three_finger
    base = hand.frame_position("f1_base", hand.neutral())
    far = base + np.array([0.0, 0.0, 0.2])
    with pytest.raises(UnreachableContact) as info:
        solve_position_ik(hand, {"f1_tip": far}, restarts=2)
    err = info.value
    assert err.contact == "f1_tip"
    np.testing.assert_allclose(err.target, far)
    # the closest a 70 mm finger (straight up) gets to a point 200 mm above its base is 130 mm
    assert err.distance == pytest.approx(0.2 - FINGER_LENGTH, abs=1e-6)
    assert "f1_tip" in str(err) and "1.300e-01" in str(err)


def test_ik_without_raise_returns_best(three_finger):
    hand = three_finger
    far = hand.frame_position("f2_base", hand.neutral()) + np.array([0.1, 0.0, 0.0])
    res = solve_position_ik(hand, {"f2_tip": far}, raise_on_failure=False, restarts=1)
    assert not res.is_feasible()
    assert res.is_feasible(tol=1.0)
    # joint 2 sits l1 = 20 mm above the base: the target is hypot(100, 20) mm from it, the chain 50 mm
    assert res.residuals["f2_tip"] == pytest.approx(np.hypot(0.1, L1) - (L2 + L3), abs=1e-6)


def test_ik_input_errors(three_finger):
    with pytest.raises(dexmanip.ConfigurationError, match="at least one target"):
        solve_position_ik(three_finger, {})
    with pytest.raises(dexmanip.ConfigurationError, match="3-vectors"):
        solve_position_ik(three_finger, {"f1_tip": [0.0, 0.0]})
    with pytest.raises(dexmanip.FrameNotFound, match="f9_tip"):
        solve_position_ik(three_finger, {"f9_tip": [0.0, 0.0, 0.05]})
