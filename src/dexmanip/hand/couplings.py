"""Joint couplings: the hand's joints as a linear map of its independent coordinates, q = q0 + B z.

(Skeleton: the shared record type; the map itself is being written.)
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JointCoupling:
    """One linear coupling between two 1-DoF joints: q[follower] = offset + multiplier * q[leader].

    Attributes
    ----------
    follower, leader
        Joint names (Pinocchio / model names).
    multiplier
        d q_follower / d q_leader [rad/rad, or m/m for prismatic joints].
    offset
        q_follower when q_leader = 0 [rad or m].
    source
        Where the coupling comes from, for messages: ``"URDF mimic"``, ``"MJCF equality 'name'"``,
        ``"MJCF fixed tendon 'name'"``.
    """

    follower: str
    leader: str
    multiplier: float
    offset: float = 0.0
    source: str = ""
