"""Which leaves of a hand's kinematic tree are fingertips, and the frame-tree walks that tell.

Pinocchio merges fixed links into their body, so a fingertip is a *body frame* with no body frame below it
(:func:`leaf_body_frames`), moved by a joint, below the hand's root frame (:func:`under_root`). The rules
that drop sensors, side branches and bare frames are :func:`automatic_tips`'s.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import pinocchio as pin

#: Leaf frames that are not fingers: sensors, cameras, end-effector and dummy links, a humanoid's head and feet.
#: A name part that says a leaf is a sensor or a dummy frame, not a fingertip (see :func:`automatic_tips`).
NOT_A_FINGER = re.compile(r"(^|[_\-.])(imu|sensor|camera|cam|lidar|depth|dummy)($|[_\-.]|\d)", re.IGNORECASE)


def frames_at_or_below(model: pin.Model, fid: int) -> set[int]:
    """Frame ``fid`` and the frames below it in the frame tree on the same joint (links fixed to it)."""
    joint = model.frames[fid].parentJoint
    out = {fid}
    for i in range(len(model.frames)):
        k = i
        while model.frames[k].parentJoint == joint and k not in out and model.frames[k].parentFrame != k:
            k = int(model.frames[k].parentFrame)
        if k in out:
            out.add(i)
    return {i for i in out if model.frames[i].parentJoint == joint}


def finger_name_from_tip(tip: str) -> str:
    """A finger's name from its tip frame's: ``index_tip`` -> ``index``."""
    return tip[: -len("_tip")] if tip.endswith("_tip") and len(tip) > 4 else tip


def under_root(model: pin.Model, root: str | None, frame: str) -> bool:
    """True when ``frame`` is in the sub-tree of the hand's root frame (always, without a root)."""
    if root is None:
        return True
    k, root_id = model.getFrameId(frame), model.getFrameId(root)
    root_joint = model.frames[root_id].parentJoint
    j = model.frames[k].parentJoint
    while j > root_joint:
        j = model.parents[j]
    if j != root_joint:
        return False
    if model.frames[k].parentJoint != root_joint:
        return True
    while k > 0 and k != root_id:  # same joint: follow the frame tree up to the root frame
        k = model.frames[k].parentFrame
    return k == root_id


def automatic_tips(
    model: pin.Model, root: str | None, geometry_models: Sequence[pin.GeometryModel | None]
) -> list[str]:
    """The fingertips found without a finger table: leaves of the kinematic tree moved by a joint.

    A leaf body frame below the root and moved by a joint is a fingertip, except (each rule conservative,
    so that a real fingertip is never dropped for its name alone):

    - a sensor or dummy by its name: a name part ``imu``, ``sensor``, ``camera``, ``cam``, ``lidar``,
      ``depth`` or ``dummy`` (``palm_imu``, ``ff_camera_link``, ``dummy2``; not ``link_f1_head``);
    - a side branch: a leaf whose moving joint also moves another leaf's joint (a frame on the palm of a
      hand on a wrist, a marker on a middle phalanx), since a fingertip ends its chain;
    - of several leaves on the same moving body, those without collision or visual geometry when one
      has some (a bare frame beside the tip link). Pinocchio merges fixed links into their body, so
      masses cannot tell a bare frame; geometry can.
    """
    leaves = [t for t in leaf_body_frames(model) if under_root(model, root, t) and not NOT_A_FINGER.search(t)]
    frames, parents = model.frames, model.parents
    joint_of = {t: int(frames[model.getFrameId(t)].parentJoint) for t in leaves}
    above: set[int] = set()  # every joint strictly above some leaf's joint
    for j in joint_of.values():
        k = int(parents[j])
        while k > 0:
            above.add(k)
            k = int(parents[k])
    ends = [t for t in leaves if joint_of[t] not in above]
    dressed = {
        str(frames[o.parentFrame].name)
        for geometry in geometry_models
        if geometry is not None
        for o in geometry.geometryObjects
    }
    dressed_joints = {joint_of[t] for t in ends if t in dressed}
    return [t for t in ends if t in dressed or joint_of[t] not in dressed_joints]


def leaf_body_frames(model: pin.Model) -> list[str]:
    """Body frames of ``model`` moved by a joint with no body frame below them."""
    frames = model.frames
    has_child = set()
    for i, f in enumerate(frames):
        if f.type != pin.FrameType.BODY:
            continue
        k = f.parentFrame
        while True:
            if frames[k].type == pin.FrameType.BODY and k != i:
                has_child.add(k)
                break
            if k == 0:
                break
            k = frames[k].parentFrame
    leaves = []
    for i, f in enumerate(frames):
        if f.type == pin.FrameType.BODY and i not in has_child and f.parentJoint > 0:
            leaves.append(str(f.name))
    return leaves
