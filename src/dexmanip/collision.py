"""Penetration of a hand's fingers into the grasped object: link centre lines against the signed distance.

Each finger's links are approximated by the straight segments between consecutive origins along its
chain, in the world frame [m]: the origin of each joint of the finger and the origin of the tip frame
(the palm, which the first joint hangs from, is not part of the finger). Every segment
is sampled every ``spacing`` metres and the object's signed distance
(:meth:`~dexmanip.objects.GraspedObject.signed_distance`, > 0 outside) is evaluated at the samples. The
*clearance* of a finger is the smallest signed distance over its segments; a finger *penetrates* the
object when its clearance is below ``-tolerance``. The tolerance is needed because a fingertip touches
the surface (its clearance is 0 up to the IK residual) and a link that leaves the contact along the
surface grazes it.

Links are lines here: their thickness is ignored. To account for a link radius or a fingertip pad of
radius rho, grow the object by rho (a sphere of radius R + rho is the locus of the pad centres on a ball of
radius R), or raise ``tolerance`` only to accept a known overlap.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .hand import Finger
from .hand.configuration import Configuration
from .objects import GraspedObject

#: Default penetration tolerance [m]: a finger whose centre line goes deeper than this is colliding.
PENETRATION_TOLERANCE = 2e-4
#: A finger whose centre line is deeper than this [m] inside the object gets a warning.
PENETRATION_WARNING = 1e-5
#: Default sampling step along each link segment [m].
SEGMENT_SPACING = 2.5e-4
#: Most samples along one segment (the step grows beyond SEGMENT_SPACING for segments over 5 m).
MAX_SAMPLES = 20_000


@dataclass(frozen=True)
class FingerClearance:
    """The deepest point of one finger's link centre lines relative to the object's surface.

    Attributes
    ----------
    finger
        Finger name.
    clearance
        Smallest signed distance [m] of the finger's segments to the surface (< 0: inside the object).
    segment
        Names of the two origins bounding the segment where it occurs (joint names or the tip frame).
    p_world_deepest
        The sample point with the smallest signed distance, world frame [m], shape (3,).
    """

    finger: str
    clearance: float
    segment: tuple[str, str]
    p_world_deepest: np.ndarray

    @property
    def depth(self) -> float:
        """Penetration depth [m]: max(0, -clearance)."""
        return max(0.0, -self.clearance)

    def penetrates(self, tolerance: float = PENETRATION_TOLERANCE) -> bool:
        """True when the finger's centre line is more than ``tolerance`` [m] inside the object."""
        return self.clearance < -tolerance

    def describe(self) -> str:
        """One line, e.g. ``finger 'f1': segment f1_joint3 -> f1_tip is 2.680 mm inside the object``."""
        a, b = self.segment
        if self.clearance < 0:
            return f"finger {self.finger!r}: segment {a} -> {b} is {self.depth * 1e3:.3f} mm inside the object"
        return f"finger {self.finger!r}: clearance {self.clearance * 1e3:.3f} mm (segment {a} -> {b})"


def chain_points(conf: Configuration, finger: Finger) -> tuple[list[str], np.ndarray]:
    """Names and world positions [m] of the origins along a finger's chain at a configuration.

    Returns the origin of each joint of the finger, then of the tip frame: shape (n_joints + 1, 3). The
    palm (what the first joint hangs from) is not part of the finger, so an object resting on the palm
    does not count as a finger penetrating it.
    """
    names = [*finger.joint_names, finger.tip_frame]
    points = [conf.joint_position(j) for j in finger.joint_names]
    points.append(conf.position(finger.tip_frame))
    return names, np.array(points, dtype=float)


def finger_clearances(
    conf: Configuration,
    obj: GraspedObject,
    *,
    fingers: Sequence[str] | None = None,
    spacing: float = SEGMENT_SPACING,
) -> list[FingerClearance]:
    """Clearance of each finger's link centre lines to the object (see the module docstring).

    Parameters
    ----------
    conf
        The hand's kinematics at the posture.
    obj
        The object.
    fingers
        Names of the fingers to check (default: all).
    spacing
        Largest distance between samples along a segment [m].

    Returns
    -------
    list of FingerClearance
        One per finger, in the hand's finger order.
    """
    wanted = None if fingers is None else set(fingers)
    out = []
    for finger in conf.hand.fingers:
        if wanted is not None and finger.name not in wanted:
            continue
        names, pts = chain_points(conf, finger)
        starts, ends = pts[:-1], pts[1:]
        lengths = np.linalg.norm(ends - starts, axis=1)
        # samples per segment, bounded before anything is allocated (a 10 km link would need 40 million)
        n = int(min(MAX_SAMPLES, max(2, np.ceil(lengths.max(initial=0.0) / spacing) + 1)))
        t = np.linspace(0.0, 1.0, n)
        samples = starts[:, None, :] + (ends - starts)[:, None, :] * t[None, :, None]  # (segments, n, 3)
        sd = np.asarray(obj.signed_distance(samples))
        seg, i = np.unravel_index(int(np.argmin(sd)), sd.shape)
        out.append(
            FingerClearance(
                finger=finger.name,
                clearance=float(sd[seg, i]),
                segment=(names[seg], names[seg + 1]),
                p_world_deepest=samples[seg, i].copy(),
            )
        )
    return out
