"""Contacts and contact models.

A contact attaches a point of the object (given in the object frame) to a link of the hand. Each contact
model says which components of the relative twist between the finger and the object it constrains
(Prattichizzo and Trinkle's classification), written as rows acting on twists [v; w] at the contact:

- ``paper``: the seed paper's model; the object moves rigidly with every fingertip frame (all 6
  components, with the paper's separate linear, angular and force ellipsoids).
- ``hard_finger``: point contact with friction, the 3 linear components.
- ``soft_finger``: hard finger plus the torsion about the contact normal n (4 rows).
- ``complete``: all 6 components (a welded contact).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Contact:
    """A contact point.

    Attributes
    ----------
    name
        Contact name (also the name of the Pinocchio ``OP_FRAME`` placed there).
    link
        Hand frame (a link or a tip frame) the contact is attached to.
    p_object
        Contact point in the object frame [m], shape (3,).
    offset
        The point of the link that touches, in the link's frame [m] (a fingertip pad), or None: then IK
        brings the link frame's origin to the contact, and with joints given the contact is attached to
        the link wherever the object point is.
    """

    name: str
    link: str
    p_object: np.ndarray
    offset: np.ndarray | None = None
