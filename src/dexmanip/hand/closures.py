"""Loop closures and other linear constraints on the joints: q = q0 + B z from a null space.

A closed chain (an MJCF ``connect`` or ``weld`` equality, a tendon equality) ties joints together by
constraints that are not "follower = multiplier * leader". Linearised at a reference posture q_ref they
read

    C (q - q_ref) = 0,    C = d phi / d q at q_ref, shape (m, n_v),

for the constraint's residual phi(q) (e.g. the difference of two anchor points [m]). Together with the
joint couplings q_F - m q_L = o (rows e_F - m e_L) they form one linear system A q = d, and the hand's
configurations are its solutions

    q = q0 + B z,    A B = 0,    B = N N_S^-1,

with N (n_v, n_z) an orthonormal basis of the null space of A (rank by a test relative to the largest
singular value of the row-normalised A) and S the n_z joints chosen as the independent coordinates:
joints in the caller's order of preference (e.g. the actuated joints first), then in model order, each
kept when it adds rank. Then B_S = I and q0_S = 0, so z holds the values of the joints S [rad or m], as
for couplings. The map is exact for joint couplings and first-order for closures: along B the closure
error grows as O(|z - z_ref|^2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ConfigurationError
from .couplings import CouplingMap, JointCoupling, _joint_columns, _joint_id, _resolve_chains

__all__ = ["LinearConstraint", "constrained_map"]

#: Singular values of the row-normalised constraint matrix below this fraction of the largest are zero.
RANK_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class LinearConstraint:
    """Linear constraint rows on the joint velocities: C q = d (a closure linearised at a posture).

    Attributes
    ----------
    source
        Where it comes from, for messages (``"MJCF equality 'name' (connect)"``).
    C
        Constraint Jacobian, shape (m, n_v), in the model's velocity order [m/rad, m/m, rad/rad ...].
    d
        Right-hand side, shape (m,): C q_ref for a constraint linearised at q_ref.
    """

    source: str
    C: np.ndarray
    d: np.ndarray


def constrained_map(
    model: pin.Model,
    couplings: Sequence[JointCoupling],
    constraints: Sequence[LinearConstraint],
    q_ref: np.ndarray,
    prefer: Sequence[str] = (),
) -> CouplingMap:
    """The map q = q0 + B z of a plain model under joint couplings and linear constraints (module docstring).

    Parameters
    ----------
    model
        The plain Pinocchio model; every joint must have n_q = n_v (q and v index alike).
    couplings
        Joint couplings q_F = o + m q_L (chains are resolved first).
    constraints
        The constraint rows C q = d.
    q_ref
        Reference configuration (n_q,) [rad or m]: q0 is the solution of A q = d nearest to it.
    prefer
        Joint names to make independent first, in this order (unknown names are an error).

    Raises
    ------
    ConfigurationError
        A joint with n_q != n_v, couplings and constraints that contradict each other (A q = d has no
        solution; the message names the sources of the rows that fail), or no joint left free.
    """
    if any(model.nqs[j] != model.nvs[j] for j in range(1, model.njoints)):
        raise ConfigurationError("loop-closure constraints need a model whose joints all have n_q = n_v")
    resolved = _resolve_chains(list(couplings), ConfigurationError, "")
    rows: list[np.ndarray] = []
    rhs: list[float] = []
    sources: list[str] = []
    for c in resolved:
        row = np.zeros(model.nv)
        row[model.idx_vs[_joint_id(model, c.follower)]] = 1.0
        row[model.idx_vs[_joint_id(model, c.leader)]] -= c.multiplier
        rows.append(row)
        rhs.append(c.offset)
        sources.append(c.source or f"coupling of {c.follower}")
    for k in constraints:
        C = np.atleast_2d(np.asarray(k.C, dtype=float))
        d = np.asarray(k.d, dtype=float).reshape(-1)
        if C.shape != (d.size, model.nv) or not (np.all(np.isfinite(C)) and np.all(np.isfinite(d))):
            raise ConfigurationError(f"{k.source}: constraint rows of shape {C.shape}, expected ({d.size}, {model.nv})")
        rows.extend(C)
        rhs.extend(d)
        sources.extend([k.source] * d.size)
    A = np.array(rows).reshape(-1, model.nv)
    d_all = np.array(rhs)
    norms = np.linalg.norm(A, axis=1)
    live = norms > 1e-12 * max(float(norms.max(initial=0.0)), 1e-300)  # rows that constrain anything
    A_n, d_n = A[live] / norms[live, None], d_all[live] / norms[live]
    q_ref = np.asarray(q_ref, dtype=float).reshape(-1)
    if A_n.size:
        _, sv, vt = np.linalg.svd(A_n, full_matrices=True)
        rank = int(np.sum(sv > RANK_RTOL * sv[0]))
        N = vt[rank:].T
        dq = np.linalg.lstsq(A_n, d_n - A_n @ q_ref, rcond=RANK_RTOL)[0]
    else:
        N, dq = np.eye(model.nv), np.zeros(model.nv)
    q_p = q_ref + dq
    gap = np.abs(A_n @ q_p - d_n)
    bad = gap > 1e-9 * (1.0 + np.abs(d_n))
    if np.any(bad):
        culprits = sorted({s for s, b in zip(np.array(sources)[live], bad, strict=True) if b})
        raise ConfigurationError(
            f"the couplings and constraints contradict each other (no configuration satisfies them all, "
            f"off by {float(gap.max()):.3g}): {'; '.join(culprits)}"
        )
    if N.shape[1] == 0:
        raise ConfigurationError(f"the constraints leave no joint free ({'; '.join(dict.fromkeys(sources))})")
    columns = _joint_columns(model)
    order = [int(model.idx_vs[_joint_id(model, name)]) for name in prefer]
    order += [k for k in range(model.nv) if k not in order]
    chosen: list[int] = []
    for col in order:
        if np.linalg.matrix_rank(N[[*chosen, col]], tol=1e-8) == len(chosen) + 1:
            chosen.append(col)
        if len(chosen) == N.shape[1]:
            break
    chosen.sort()
    B = N @ np.linalg.inv(N[chosen])
    B[np.abs(B) < 1e-12 * np.abs(B).max()] = 0.0
    B[chosen] = np.eye(len(chosen))
    q0 = q_p - B @ q_p[chosen]
    q0[chosen] = 0.0
    return CouplingMap(
        model=model,
        q0=q0,
        B=B,
        independent=tuple(columns[k][1] for k in chosen),
        couplings=resolved,
        constraints=tuple(dict.fromkeys(c.source for c in constraints)),
    )
