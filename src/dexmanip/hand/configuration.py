"""Kinematics of a hand at one configuration q: computed once, then read.

A :class:`Configuration` is to a :class:`~dexmanip.hand.model.Hand` what pink's ``Configuration`` is to a
Pinocchio model: forward kinematics and the joint Jacobians at q are computed when it is built, in its
own Pinocchio data, and every query afterwards is a read. The hand is never modified.

Every Jacobian returned is a 6 x n_v frame (or point) Jacobian in ``LOCAL_WORLD_ALIGNED``: rows [v; w],
v the linear velocity of the point [m/s per rad/s], w the angular velocity of its link [rad/s per rad/s],
both in world axes, so that [v; w] = J q_dot.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .model import Hand

LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Configuration:
    """Forward kinematics and joint Jacobians of ``hand`` at ``q`` (read-only after construction).

    Parameters
    ----------
    hand
        The hand.
    q
        Joint configuration (n_q,), checked by :meth:`Hand.check_q`.
    """

    __slots__ = ("_data", "hand", "q")

    def __init__(self, hand: Hand, q: np.ndarray) -> None:
        self.hand = hand
        self.q = hand.check_q(q).copy()
        self.q.flags.writeable = False
        self._data = hand.model.createData()
        pin.computeJointJacobians(hand.model, self._data, self.q)
        pin.updateFramePlacements(hand.model, self._data)

    # ------------------------------------------------------------------ placements
    def placement(self, frame: str) -> pin.SE3:
        """Placement ``oMf`` of ``frame`` in the world frame (a copy)."""
        return pin.SE3(self._data.oMf[self.hand.frame_id(frame)])

    def position(self, frame: str) -> np.ndarray:
        """World position [m] of ``frame``'s origin, shape (3,)."""
        return np.array(self._data.oMf[self.hand.frame_id(frame)].translation)

    def point_position(self, frame: str, p_frame_point: np.ndarray) -> np.ndarray:
        """World position [m] of a point given in ``frame``'s coordinates [m], shape (3,)."""
        return np.array(self._data.oMf[self.hand.frame_id(frame)].act(np.asarray(p_frame_point, dtype=float)))

    def point_in_frame(self, frame: str, p_world_point: np.ndarray) -> np.ndarray:
        """Coordinates in ``frame`` [m] of a world point [m]: the inverse of :meth:`point_position`."""
        return np.array(self._data.oMf[self.hand.frame_id(frame)].actInv(np.asarray(p_world_point, dtype=float)))

    def joint_position(self, joint: str) -> np.ndarray:
        """World position [m] of a joint's origin, shape (3,)."""
        return np.array(self._data.oMi[self.hand.model.getJointId(joint)].translation)

    # ------------------------------------------------------------------ Jacobians
    def jacobian(self, frame: str) -> np.ndarray:
        """Frame Jacobian (6, n_v) in ``LOCAL_WORLD_ALIGNED`` at ``frame``'s origin."""
        J = pin.getFrameJacobian(self.hand.model, self._data, self.hand.frame_id(frame), LOCAL_WORLD_ALIGNED)
        return np.array(J).reshape(6, self.hand.nv)  # eigenpy returns a (6,) vector when n_v = 1

    def point_jacobian(self, frame: str, p_frame_point: np.ndarray) -> np.ndarray:
        """Jacobian (6, n_v), ``LOCAL_WORLD_ALIGNED``, of a point rigidly attached to ``frame``'s link.

        With r the vector from the frame's origin to the point (world axes): J_point = [J_v - [r x] J_w; J_w],
        since the point moves with v + w x r.
        """
        fid = self.hand.frame_id(frame)
        oMf = self._data.oMf[fid]
        J = np.array(pin.getFrameJacobian(self.hand.model, self._data, fid, LOCAL_WORLD_ALIGNED)).reshape(
            6, self.hand.nv
        )
        r = oMf.rotation @ np.asarray(p_frame_point, dtype=float)
        J[:3] += np.cross(J[3:].T, r).T  # -[r x] J_w = J_w x r, column by column
        return J

    def __repr__(self) -> str:
        return f"Configuration({self.hand.source!r}, q={np.round(self.q, 6).tolist()})"
