"""Each contact's part of the capacity LPs: its wrench generators, their joint torques, its velocity rows.

Conventions as in :mod:`dexmanip.capacity.lp` (SI units, world axes, wrenches [f; m] at the reference point
A, r_i = p_i - p_A, n_i the object's outward normal, J_i the ``LOCAL_WORLD_ALIGNED`` contact-point Jacobian
in z). Contact i transmits the cone of wrenches spanned by its generators g (force f_g, couple c_g):

- ``hard_finger``: f_ij = -n_i + mu (cos t_j e1_i + sin t_j e2_i), t_j = 2 pi j / m, c = 0: the m-edge
  pyramid inscribed in the Coulomb cone, unit normal force, oriented as in
  :func:`dexmanip.quality.primitive_wrenches` (mu = 0: the single -n_i);
- ``soft_finger``: those, and [-n_i; +-gamma n_i] (gamma = ``torsional_friction`` [m]): a hull inscribed in the
  elliptic limit surface |f_t|^2 / mu^2 + m_n^2 / gamma^2 <= f_n^2;
- ``complete``: +-e_1 .. +-e_6, any wrench (a welded contact).

A generator adds the moment r_i x f_g + c_g at A and needs tau_z = J_iv^T f_g + J_iw^T c_g. The blocks of
a contact depend on that contact alone, so a sweep builds them once per candidate point and joins them per
candidate (:meth:`~dexmanip.capacity.lp.CapacityProblem.from_blocks`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigurationError
from ..manipulability.assembly import metric_constraints, skew_batch
from ..quality import primitive_wrenches
from ..vocabulary import ContactModel, Metric

__all__ = ["DEFAULT_CONE_EDGES", "DEFAULT_FRICTION", "DEFAULT_TORSIONAL_FRICTION", "ContactBlocks", "contact_blocks"]

DEFAULT_FRICTION = 0.5
"""Coulomb friction mu of the capacities unless told (the grasp-quality default)."""
DEFAULT_CONE_EDGES = 8
"""Edges of the friction pyramids unless told (the grasp-quality default)."""
DEFAULT_TORSIONAL_FRICTION = 1e-3
"""gamma [m] of the soft finger: the largest torsion per newton of normal force (about 2/3 mu a for a
circular patch of radius a: 1 mm for mu = 0.5 and a = 3 mm)."""


@dataclass(frozen=True)
class ContactBlocks:
    """The LP pieces of k contacts (contact-major), which :meth:`CapacityProblem.from_blocks` joins.

    Attributes
    ----------
    model, friction, cone_edges, torsional_friction
        The settings they were built with.
    forces, moments, couples
        Per contact and generator: force [N], moment at the reference point [N m], couple [N m], (k, g, 3).
    torques
        tau_z of each generator, (k, n_z, g) [N m].
    A, S
        Each contact's velocity constraint rows A_i z_dot = S_i u, (k, c, n_z) and (k, c, 6).
    """

    model: ContactModel
    friction: float
    cone_edges: int
    torsional_friction: float
    forces: np.ndarray = field(repr=False)
    moments: np.ndarray = field(repr=False)
    couples: np.ndarray = field(repr=False)
    torques: np.ndarray = field(repr=False)
    A: np.ndarray = field(repr=False)
    S: np.ndarray = field(repr=False)


def contact_blocks(
    J_contacts: np.ndarray,
    p_world_contacts: np.ndarray,
    normals_world: np.ndarray,
    p_world_reference: np.ndarray,
    *,
    model: ContactModel | str = ContactModel.HARD_FINGER,
    friction: float = DEFAULT_FRICTION,
    cone_edges: int = DEFAULT_CONE_EDGES,
    torsional_friction: float = DEFAULT_TORSIONAL_FRICTION,
    tangents_world: np.ndarray | None = None,
) -> ContactBlocks:
    """Each contact's generators and velocity rows (module notes), from its kinematics.

    Parameters
    ----------
    J_contacts
        Contact-point Jacobians in z, ``LOCAL_WORLD_ALIGNED``, (k, 6, n_z).
    p_world_contacts, normals_world
        Contact points [m] and the object's outward unit normals, world frame, (k, 3).
    p_world_reference
        The reference point A [m], world frame, (3,).
    model, friction, cone_edges, torsional_friction, tangents_world
        As in :func:`build_capacity` (``model`` one of hard_finger, soft_finger, complete).
    """
    chosen = ContactModel.parse(model, "contact model")
    if chosen is ContactModel.PAPER:
        raise ConfigurationError("contact blocks need hard_finger, soft_finger or complete")
    gamma = float(torsional_friction)
    if not (math.isfinite(gamma) and gamma >= 0.0):
        raise ConfigurationError(f"torsional_friction must be a finite length >= 0 [m], got {torsional_friction!r}")
    J = np.asarray(J_contacts, dtype=float)
    p, n = np.asarray(p_world_contacts, dtype=float), np.asarray(normals_world, dtype=float)
    p_ref = np.asarray(p_world_reference, dtype=float)
    r = p - p_ref
    k = len(p)
    if chosen is ContactModel.COMPLETE:
        f_c = np.broadcast_to(np.concatenate([np.eye(6), -np.eye(6)]), (k, 12, 6))  # [f; c] of any wrench
    else:
        W = primitive_wrenches(
            p, n, p_ref, friction=friction, cone_edges=cone_edges, torque_length=1.0, tangents_world=tangents_world
        )
        f = W[:, :3].reshape(k, W.shape[0] // k, 3)
        c = np.zeros_like(f)
        if chosen is ContactModel.SOFT_FINGER:
            f = np.concatenate([f, -n[:, None, :], -n[:, None, :]], axis=1)
            c = np.concatenate([c, gamma * n[:, None, :], -gamma * n[:, None, :]], axis=1)
        f_c = np.concatenate([f, c], axis=2)
    forces, couples = np.ascontiguousarray(f_c[..., :3]), np.ascontiguousarray(f_c[..., 3:])
    moments = skew_batch(r)[:, None] @ forces[..., None]  # r_i x f_g, (k, g, 3, 1)
    moments = moments[..., 0] + couples
    # tau_z = J_v^T f + J_w^T c per contact and generator: (k, n_z, g)
    torques = np.einsum("kan,kga->kng", J[:, :3, :], forces) + np.einsum("kan,kga->kng", J[:, 3:, :], couples)
    A, S = metric_constraints(Metric.VELOCITY, chosen, J, r, n)
    c_rows = A.shape[0] // k
    return ContactBlocks(
        model=chosen,
        friction=float(friction),
        cone_edges=int(cone_edges),
        torsional_friction=gamma,
        forces=forces,
        moments=moments,
        couples=couples,
        torques=torques,
        A=np.asarray(A).reshape(k, c_rows, -1),
        S=np.asarray(S).reshape(k, c_rows, 6),
    )
