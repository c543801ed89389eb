"""Every frame Jacobian against finite differences of forward kinematics (perturbed with pin.integrate)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import fd_frame_jacobian

import dexmanip


@pytest.mark.parametrize("name", ["three_finger", "allegro_right"])
def test_every_frame_jacobian_matches_finite_differences(name, rng):
    hand = dexmanip.load_hand(name)
    for _ in range(3):
        q = rng.uniform(hand.lower_limits, hand.upper_limits)
        conf = hand.configuration(q)
        for frame in hand.frame_names:
            J = conf.jacobian(frame)
            J_fd = fd_frame_jacobian(hand.model, frame, q)
            np.testing.assert_allclose(J, J_fd, atol=1e-8, rtol=0, err_msg=f"{name}:{frame}")
