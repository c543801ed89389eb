"""The exact gradient of the metric in the joints: Pinocchio's kinematic Hessians through the assembly.

:func:`metric_gradient` differentiates M(p) = 1 / (p^T C p) of the one assembly
(:func:`~dexmanip.manipulability.assembly.metric_constraints`, :func:`~dexmanip.manipulability.assembly.finish`)
along every joint; :func:`_hessian_order` reads Pinocchio's kinematic Hessian tensor, ``LOCAL_WORLD_ALIGNED``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from ...hand import LOCAL_WORLD_ALIGNED
from ...manipulability.assembly import metric_constraints
from ...vocabulary import ContactModel, Coupling, Metric

__all__ = ["FD_STEP_Q", "metric_gradient"]

#: Central-difference step in q [rad] where the metric takes the assembly's exact path.
FD_STEP_Q = 1e-6


@lru_cache(maxsize=1)
@lru_cache(maxsize=1)
def _hessian_order() -> str:
    """How to read ``getFrameKinematicHessian``'s array as H[a, j, k] = dJ[a, j] / dq_k ('C' or 'F').

    Some eigenpy versions hand the (6, n, n) tensor over with its column-major buffer read in C order; this
    is decided once per process against central differences on Pinocchio's sample manipulator.
    """
    model = pin.buildSampleModelManipulator()
    data, work = model.createData(), model.createData()
    n = model.nv
    q = np.linspace(0.2, 0.7, model.nq)
    jid = model.njoints - 1
    pin.computeJointJacobians(model, data, q)
    pin.computeJointKinematicHessians(model, data, q)
    raw = np.array(pin.getJointKinematicHessian(model, data, jid, LOCAL_WORLD_ALIGNED))

    def jac(qq: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(model, work, qq)
        return np.array(pin.getJointJacobian(model, work, jid, LOCAL_WORLD_ALIGNED))

    h = 1e-6
    fd = np.stack([(jac(q + h * e) - jac(q - h * e)) / (2 * h) for e in np.eye(n)], axis=-1)
    for order in ("C", "F"):
        H = raw.reshape(-1, order="C").reshape((6, n, n), order=order)  # type: ignore[call-overload]
        if np.allclose(H, fd, atol=1e-6):
            return order
    raise RuntimeError("dexmanip cannot read Pinocchio's kinematic Hessian layout (checked against differences)")


def metric_gradient(
    metric: Metric,
    model: ContactModel,
    coupling: Coupling,
    J: np.ndarray,
    H: np.ndarray,
    r: np.ndarray,
    normals: np.ndarray,
    dnormals: np.ndarray,
    directions: np.ndarray,
    values: np.ndarray,
) -> np.ndarray:
    """Exact dM(p_j)/dq of one posture on the assembly's fast path, shape (m, n).

    With the constraint ``A q_dot = S u`` of :func:`~dexmanip.manipulability.assembly.metric_constraints`
    (A (c, n) of full row rank, S (c, d)) and K = (A A^T)^{-1}, Q = S^T K S and, for every joint k,

        dQ_k = dS_k^T Y + Y^T dS_k - Y^T dA_k Z - Z^T dA_k^T Y,   Y = K S,  Z = A^T Y.

    dA_k and dS_k come from ``metric_constraints`` itself, which is linear in the Jacobians and affine in
    r: dA_k = A(dJ_k, r) + A(J, r + dr_k) - A(J, r), with dJ_k = H[..., k] (the contact points' kinematic
    Hessians, ``LOCAL_WORLD_ALIGNED``) and dr_k = J_v[:, k] (r_i moves with its contact point); the soft
    finger's normal rows by central differences along dn_k. The metric's reduction follows
    :func:`~dexmanip.manipulability.assembly.finish`: paper C = Q; pure the block C = Q_kk (k: v, or w for the
    angular metric); free the Schur complement, dC = dQ_kk - dQ_ko X - X^T dQ_ok + X^T dQ_oo X with
    X = Q_oo^{-1} Q_ok; force the dual C_f = C^{-1}, dC_f = -C_f dC C_f. Finally M = 1 / (p^T C p) gives
    dM = -M^2 p^T dC p.

    Parameters
    ----------
    metric, model, coupling
        The metric, contact model and coupling.
    J
        Contact-point Jacobians (k, 6, n), ``LOCAL_WORLD_ALIGNED``.
    H
        Their derivatives H[i, a, j, l] = dJ_i[a, j] / dq_l, (k, 6, n, n).
    r
        From the reference point to the contacts [m], (k, 3), world axes.
    normals, dnormals
        Outward normals (k, 3) and their derivatives dn_i / dq_l as (n, k, 3).
    directions
        Unit directions p_j (m, 3).
    values
        M(p_j) at the posture (m,), as the assembly computed them.
    """
    n = J.shape[-1]
    mc = metric if model is ContactModel.PAPER else Metric.VELOCITY
    A, S = metric_constraints(mc, model, J, r, normals)
    S = np.asarray(S)
    dJ = np.moveaxis(H, -1, 0)  # (n, k, 6, n)
    rb = np.broadcast_to(r, (n, *r.shape))
    nb = np.broadcast_to(normals, (n, *normals.shape))
    Jb = np.broadcast_to(J, (n, *J.shape))
    dr = np.moveaxis(J[:, :3, :], -1, 0)  # (n, k, 3)
    A_J, _ = metric_constraints(mc, model, dJ, rb, nb)
    A_r, S_r = metric_constraints(mc, model, Jb, rb + dr, nb)
    dA = A_J + (A_r - A)
    dS = np.zeros((n, *S.shape)) if S_r.ndim == 2 else S_r - S
    if model is ContactModel.SOFT_FINGER:
        h = 1e-6
        A_p, S_p = metric_constraints(mc, model, Jb, rb, nb + h * dnormals)
        A_m, S_m = metric_constraints(mc, model, Jb, rb, nb - h * dnormals)
        dA = dA + (A_p - A_m) / (2 * h)
        dS = dS + (S_p - S_m) / (2 * h)
    Y = np.linalg.solve(A @ A.T, S)  # (c, d)
    Q = S.T @ Y
    Z = A.T @ Y  # (n, d)
    T1 = np.einsum("kcd,ce->kde", dS, Y)
    T2 = np.einsum("cd,kcn,ne->kde", Y, dA, Z)
    dQ = T1 + np.swapaxes(T1, 1, 2) - T2 - np.swapaxes(T2, 1, 2)
    if model is ContactModel.PAPER:
        C, dC = Q, dQ
    else:
        keep, other = (slice(3, 6), slice(0, 3)) if metric is Metric.ANGULAR else (slice(0, 3), slice(3, 6))
        C, dC = Q[keep, keep], dQ[:, keep, keep]
        if coupling is Coupling.FREE:
            X = np.linalg.solve(Q[other, other], Q[other, keep])
            C = C - Q[keep, other] @ X
            XT = X.T
            dC = dC - dQ[:, keep, other] @ X - XT @ dQ[:, other, keep] + XT @ dQ[:, other, other] @ X
    if metric is Metric.FORCE:
        Cf = np.linalg.inv(C)
        dC = -Cf @ dC @ Cf
    quad = np.einsum("ji,kil,jl->jk", directions, dC, directions)  # (m, n)
    return -(np.asarray(values)[:, None] ** 2) * quad
