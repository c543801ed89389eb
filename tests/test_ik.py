"""Position inverse kinematics."""

from __future__ import annotations

import numpy as np
import pytest

import dexmanip
from dexmanip import UnreachableContact, solve_position_ik


@pytest.mark.parametrize("name", ["three_finger", "allegro_right"])
def test_ik_reaches_seeded_reachable_targets(name, rng):
    hand = dexmanip.load_hand(name)
    lo, hi = hand.lower_limits, hand.upper_limits
    for _ in range(50):
        q_true = rng.uniform(lo, hi)
        targets = {f.tip_frame: hand.frame_position(f.tip_frame, q_true) for f in hand.fingers}
        q0 = np.clip(q_true + rng.normal(0.0, 0.3, hand.nq), lo, hi)
        res = solve_position_ik(hand, targets, q0, tolerance=1e-9)
        assert res.max_residual <= 1e-9
        assert np.all(res.q >= lo - 1e-12) and np.all(res.q <= hi + 1e-12)
        for frame, target in targets.items():
            assert np.linalg.norm(hand.frame_position(frame, res.q) - target) <= 1e-9


def test_ik_reports_unreachable_target(three_finger):
    hand = three_finger.copy()
    base = hand.frame_position("f1_base")
    far = base + np.array([0.0, 0.0, 0.2])  # the finger is 70 mm long
    with pytest.raises(UnreachableContact) as info:
        solve_position_ik(hand, {"f1_tip": far}, restarts=2)
    err = info.value
    assert err.contact == "f1_tip"
    np.testing.assert_allclose(err.target, far)
    # the closest a 70 mm finger gets to a point 200 mm above its base is 130 mm
    assert err.distance == pytest.approx(0.130, abs=1e-6)
    assert "f1_tip" in str(err) and "1.300e-01" in str(err)


def test_ik_without_raise_returns_best(three_finger):
    hand = three_finger.copy()
    far = hand.frame_position("f2_base") + np.array([0.1, 0.0, 0.0])
    res = solve_position_ik(hand, {"f2_tip": far}, raise_on_failure=False, restarts=1)
    assert not res.is_feasible()
    # joint 2 sits l1 = 20 mm above the base: the target is hypot(100, 20) mm from it, the chain 50 mm
    assert res.residuals["f2_tip"] == pytest.approx(np.hypot(0.1, 0.02) - 0.05, abs=1e-6)
