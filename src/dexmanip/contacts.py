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

CONTACT_MODELS = ("paper", "hard_finger", "soft_finger", "complete")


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
    """

    name: str
    link: str
    p_object: np.ndarray


def constraint_rows(model: str, normal_world: np.ndarray) -> np.ndarray:
    """Rows H (c, 6) selecting the constrained components of a twist [v; w] at a contact.

    ``hard_finger``: [I 0] (3 rows); ``soft_finger``: [I 0; 0 n^T] (4 rows); ``complete``: I_6.
    """
    if model == "hard_finger":
        return np.hstack([np.eye(3), np.zeros((3, 3))])
    if model == "soft_finger":
        n = np.asarray(normal_world, float).reshape(3)
        H = np.zeros((4, 6))
        H[:3, :3] = np.eye(3)
        H[3, 3:] = n / np.linalg.norm(n)
        return H
    if model == "complete":
        return np.eye(6)
    raise ValueError(f"no constraint rows for contact model {model!r}")
