"""Contact maps: the skew matrices, Jacobian shifts, constraint rows and grasp matrix of point contacts.

With r_i the vector from the reference point A to contact i [m] and n_i the object's outward unit normal
(world axes): [r x] is the skew matrix of r (:func:`skew_batch`); a Jacobian moved from one point to
another by r is J_v - [r x] J_w (:func:`shift_jacobian`); the contact twist map G_i = [[I, [r_i x]^T],
[0, I]] (:func:`contact_twist_maps`); the constraint rows H_i of a contact model (:func:`constraint_rows`)
and the grasp matrix G = [H_i G_i^T]_i of all contacts (:func:`grasp_matrix`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..vocabulary import ContactModel

_EYE3 = np.eye(3)
_EYE3.flags.writeable = False


def skew_batch(r: np.ndarray) -> np.ndarray:
    """[r x] for vectors of shape (..., 3): matrices (..., 3, 3) with [r x] a = r x a."""
    r = np.asarray(r, dtype=float)
    K = np.zeros((*r.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2] = -r[..., 2], r[..., 1]
    K[..., 1, 0], K[..., 1, 2] = r[..., 2], -r[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -r[..., 1], r[..., 0]
    return K


def shift_jacobian(J: np.ndarray, r_from_to: np.ndarray) -> np.ndarray:
    """The Jacobian (..., 6, n) of the point ``to`` rigidly attached to the body whose point ``from`` has J.

    J_to = [J_v + [r x] J_w; J_w] with r from ``from`` to ``to`` [m] in world axes (``LOCAL_WORLD_ALIGNED``
    rows [v; w]): v_to = v_from + w x r. Used to weld a contact point to a link frame, and to take the
    object twist at the reference point A (J_iC = G_i^{-1} J_i).
    """
    J = np.asarray(J, dtype=float)
    out = J.copy()
    out[..., :3, :] = J[..., :3, :] - skew_batch(r_from_to) @ J[..., 3:, :]
    return out


def constraint_rows(model: ContactModel, normals_world: np.ndarray) -> np.ndarray:
    """Rows H (..., c, 6) selecting the constrained components of a contact twist [v; w].

    ``hard_finger``: [I 0] (c = 3); ``soft_finger``: [I 0; 0 n^T] (c = 4); ``complete``: I_6. The paper
    model has no rows of its own (its metrics are assembled separately, see the module docstring).
    """
    n = np.asarray(normals_world, dtype=float)
    lead = n.shape[:-1]
    if model is ContactModel.HARD_FINGER:
        return np.broadcast_to(np.hstack([np.eye(3), np.zeros((3, 3))]), (*lead, 3, 6)).copy()
    if model is ContactModel.SOFT_FINGER:
        H = np.zeros((*lead, 4, 6))
        H[..., :3, :3] = np.eye(3)
        H[..., 3, 3:] = n / np.linalg.norm(n, axis=-1, keepdims=True)
        return H
    if model is ContactModel.COMPLETE:
        return np.broadcast_to(np.eye(6), (*lead, 6, 6)).copy()
    raise ValueError(f"no constraint rows for contact model {model!r}")


def contact_twist_maps(r_ref_contacts: np.ndarray) -> np.ndarray:
    """G_i = [[I, [r_i x]^T], [0, I]] (..., 6, 6): object twist at A -> object twist at C_i = A + r_i."""
    r = np.asarray(r_ref_contacts, dtype=float)
    G = np.broadcast_to(np.eye(6), (*r.shape[:-1], 6, 6)).copy()
    G[..., :3, 3:] = np.swapaxes(skew_batch(r), -1, -2)
    return G


def grasp_matrix(r_ref_contacts: np.ndarray, normals_world: np.ndarray, model: ContactModel) -> np.ndarray:
    """Grasp matrix G (..., 6, c k) of a standard model: contact force components -> wrench [f; m] at A.

    Column block i is (H_i G_i)^T: G^T u_A = H t stacks the constrained components of every contact twist.
    """
    H = constraint_rows(model, normals_world)  # (..., k, c, 6)
    blocks = H @ contact_twist_maps(r_ref_contacts)  # (..., k, c, 6)
    k, c = blocks.shape[-3], blocks.shape[-2]
    return np.swapaxes(blocks.reshape(*blocks.shape[:-3], k * c, 6), -1, -2)


# ---------------------------------------------------------------------- step 1: constraints
@lru_cache(maxsize=32)
def stacked_identity(k: int) -> np.ndarray:
    """S = [I_3; ...; I_3] (3 k, 3), read-only (shared between calls)."""
    S = np.tile(np.eye(3), (k, 1))
    S.flags.writeable = False
    return S
