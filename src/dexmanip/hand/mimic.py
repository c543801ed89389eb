"""URDF ``<mimic>`` tags read as joint couplings (:class:`~dexmanip.hand.couplings.JointCoupling`)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from ..errors import ModelLoadError
from .couplings import JointCoupling, _resolve_chains

__all__ = ["urdf_couplings"]

_URDF_1DOF_TYPES = ("revolute", "continuous", "prismatic")


def urdf_couplings(root: ET.Element, label: str) -> tuple[JointCoupling, ...]:
    """The ``<mimic>`` couplings of a parsed URDF ``<robot>``, chains resolved to independent leaders.

    A URDF joint F with ``<mimic joint="L" multiplier="m" offset="o"/>`` follows L:
    q_F = o + m q_L [rad, or m for prismatic joints]; ``multiplier`` defaults to 1 and ``offset`` to 0
    (the URDF specification). A chain F -> L -> K (L itself mimics K: q_L = o' + m' q_K) is resolved into
    one coupling of F on K with the composed values

        q_F = (o + m o') + (m m') q_K,

    so every returned leader is an independent joint. Couplings come in document order of the followers.

    Parameters
    ----------
    root
        The parsed ``<robot>`` element.
    label
        What the model is called in messages (its file name, say).

    Returns
    -------
    tuple of JointCoupling
        One per mimic joint, ``source`` ``"URDF mimic"`` (``"URDF mimic, via L"`` for a resolved chain).

    Raises
    ------
    ModelLoadError
        Naming the joint: a mimic without ``joint=``, of a joint the URDF does not define, of itself, of or
        on a joint that is not revolute, continuous or prismatic, a non-numeric or non-finite multiplier or
        offset, two ``<mimic>`` tags in one joint, or a cycle of mimics (A -> B -> A).
    """
    joints = {}
    for el in root.findall("joint"):
        name = el.attrib.get("name")
        if name:
            joints[name] = el
    raw: list[JointCoupling] = []
    for name, el in joints.items():
        mimics = el.findall("mimic")
        if not mimics:
            continue
        if len(mimics) > 1:
            raise ModelLoadError(f"{label}: joint {name!r} has {len(mimics)} <mimic> tags; a joint follows at most one")
        mimic = mimics[0]
        leader = mimic.attrib.get("joint")
        if not leader:
            raise ModelLoadError(
                f"{label}: joint {name!r}: <mimic> has no joint= attribute naming the joint it follows"
            )
        if leader == name:
            raise ModelLoadError(f"{label}: joint {name!r} mimics itself")
        if leader not in joints:
            raise ModelLoadError(
                f"{label}: joint {name!r} mimics {leader!r}, which the URDF does not define "
                f"(joints: {', '.join(joints)})"
            )
        for who, subject in ((name, f"mimic joint {name!r}"), (leader, f"joint {leader!r}, mimicked by {name!r},")):
            jtype = joints[who].attrib.get("type")
            if jtype not in _URDF_1DOF_TYPES:
                raise ModelLoadError(
                    f"{label}: {subject} has type {jtype!r}; mimic couples {', '.join(_URDF_1DOF_TYPES)} joints"
                )
        values = []
        for attr, default in (("multiplier", 1.0), ("offset", 0.0)):
            text = mimic.attrib.get(attr)
            try:
                value = default if text is None else float(text)
            except ValueError:
                raise ModelLoadError(f"{label}: joint {name!r}: mimic {attr}={text!r} is not a number") from None
            if not math.isfinite(value):
                raise ModelLoadError(f"{label}: joint {name!r}: mimic {attr}={text!r} is not finite")
            values.append(value)
        raw.append(JointCoupling(name, leader, values[0], values[1], source="URDF mimic"))
    return _resolve_chains(raw, ModelLoadError, f"{label}: ")
