"""Every frame Jacobian against finite differences of forward kinematics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import dexmanip


def fd_jacobian(hand: dexmanip.Hand, frame: str, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central differences of the frame placement, perturbing q with pin.integrate.

    Linear rows: d(p)/dq; angular rows: log3(R(q - e)^T R(q + e)) / (2 eps) expressed in world axes.
    """
    J = np.zeros((6, hand.nv))
    for k in range(hand.nv):
        dv = np.zeros(hand.nv)
        dv[k] = eps
        plus = hand.frame_placement(frame, pin.integrate(hand.model, q, dv))
        minus = hand.frame_placement(frame, pin.integrate(hand.model, q, -dv))
        J[:3, k] = (plus.translation - minus.translation) / (2 * eps)
        J[3:, k] = minus.rotation @ pin.log3(minus.rotation.T @ plus.rotation) / (2 * eps)
    return J


@pytest.mark.parametrize("name", ["three_finger", "allegro_right"])
def test_every_frame_jacobian_matches_finite_differences(name, rng):
    hand = dexmanip.load_hand(name)
    for _ in range(3):
        q = rng.uniform(hand.lower_limits, hand.upper_limits)
        for frame in hand.frame_names:
            J = hand.frame_jacobian(frame, q)
            J_fd = fd_jacobian(hand, frame, q)
            np.testing.assert_allclose(J, J_fd, atol=1e-8, rtol=0, err_msg=f"{name}:{frame}")
