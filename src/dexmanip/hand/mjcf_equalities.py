"""MJCF equalities and fixed tendons read from MuJoCo's compiled model: joint couplings and loop closures.

Every *active* equality (``eq_active0``) enters the hand or the model is refused with one line naming it;
none is dropped. Inactive equalities are left out (MuJoCo starts without them too).

Joint equalities
    ``<equality><joint joint1 joint2 polycoef="c0 c1 0 0 0">``: MuJoCo's constraint is
    y - y0 = c0 + c1 (x - x0), y = qpos[joint1], x = qpos[joint2], y0 and x0 their ``ref``; in q = qpos this
    is ``JointCoupling(follower=joint1, leader=joint2, multiplier=c1, offset=y0 + c0 - c1 x0)``. A nonzero
    quadratic or higher coefficient is refused (no linearisation), as is a joint equality without
    ``joint2`` (a locked joint).
Actuated fixed tendons
    A fixed tendon L = sum_j c_j q_j [rad or m] driven by an actuator, none of whose joints has an actuator
    of its own, leaves the split of L among its joints to the contact forces. It is linearised as the
    minimum-norm split, q = c L / |c|^2: with the leader l the first joint of nonzero coefficient, each
    other joint f follows q_f = (c_f / c_l) q_l, offset 0 (Menagerie's Shadow hand: tendon ``rh_FFJ0`` =
    ``rh_FFJ2`` + ``rh_FFJ1`` gives q[rh_FFJ1] = q[rh_FFJ2]). Where joint equalities already tie f to l
    (Robotiq 2F-85: tendon ``split`` and a joint equality both couple the two drivers), the split is not
    free and the equality's coupling stands alone: the coupling stated twice is merged, the equality's
    source names the tendon. Tendons that are not fixed, not actuated, or have an actuated joint are not
    couplings. A joint that would follow two couplings is refused.
Loop closures (``connect``, ``weld``)
    Linearised at the reference posture q_ref: MuJoCo's ``qpos0`` (where the compiler makes every connect
    and weld hold) moved onto the joint couplings. The rows are MuJoCo's own Jacobians (``mj_jac``) at the
    anchors: for a connect of points p1 on body1 and p2 on body2 (``eq_data``; sites for ``site1``/``site2``)
    C = Jp(body1, p1) - Jp(body2, p2) (3 rows [m/rad]); a weld adds Jr(body1) - Jr(body2) (3 rows [rad/rad],
    unless its ``torquescale`` is 0). :func:`dexmanip.hand.closures.constrained_map` makes B the null space.
    A closure that does not hold at q_ref (anchors more than ``CLOSURE_TOLERANCE`` apart), or that
    involves a free body, is refused naming the equality.
Springs on stops
    A closed chain can leave passive degrees of freedom: motions that move no actuated joint (the
    Robotiq 2F-85's adaptive fingertips: each side's 5-bar loop has 2 DoF, one driven). Where the model's
    own joint springs (``stiffness``, ``springref``) push such a motion into joint stops at q_ref, the
    mechanism rests on them until a contact force exceeds the spring's preload (the 2F-85 keeps its pads
    parallel in free motion), and dexmanip holds those joints at their limits: with B the closure map and
    P a basis of the passive z motions (B_a P = 0 for the actuated rows a), the spring force
    tau = -k (q_ref - q_spring) [N m] pushes along f = P^T B^T tau; the linear program max f . w subject to
    each stop (B_i P w <= 0 at an upper limit, >= 0 at a lower one) and |w|_inf <= 1 finds the stops that
    bind (a nonzero multiplier), and each becomes a constraint q_i = limit, named "spring stop". Passive
    motions with no spring stay independent coordinates.
Tendon equalities
    Between fixed tendons with a linear polycoef (c0 c1 0 0 0): L1 - L1_0 = c0 + c1 (L2 - L2_0) with L_0
    MuJoCo's ``tendon_length0``; exact linear rows (sum_j c_j e_j of tendon 1) - c1 (... of tendon 2).
    Spatial tendons, nonlinear polycoef and flex equalities are refused naming the equality.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
import pinocchio as pin

from ..errors import ConfigurationError, ModelLoadError
from .closures import LinearConstraint, constrained_map
from .couplings import CouplingMap, JointCoupling

__all__ = ["CLOSURE_TOLERANCE", "MjcfEqualities"]

_OBJ = mujoco.mjtObj
_EQ_CONNECT, _EQ_WELD, _EQ_JOINT, _EQ_TENDON = (
    int(getattr(mujoco.mjtEq, f"mjEQ_{k}")) for k in ("CONNECT", "WELD", "JOINT", "TENDON")
)
_TRN_JOINT, _TRN_JOINTINPARENT, _TRN_TENDON = (
    int(getattr(mujoco.mjtTrn, f"mjTRN_{k}")) for k in ("JOINT", "JOINTINPARENT", "TENDON")
)
_WRAP_JOINT = int(mujoco.mjtWrap.mjWRAP_JOINT)
_OBJ_SITE = int(_OBJ.mjOBJ_SITE)

#: Largest closure error at the reference posture [m for anchor points, rad for weld rotations].
CLOSURE_TOLERANCE = 1e-6


class MjcfEqualities:
    """The equalities and fixed tendons of a compiled MjModel, read as couplings and closure rows.

    Parameters
    ----------
    mj
        The compiled model.
    label
        The model's name in messages (its file).
    joint_names, body_names
        MuJoCo joint and body names as the Pinocchio model has them (unnamed ones generated).
    skipped
        Per body: True when it belongs to a free subtree left out of the hand.
    """

    def __init__(
        self,
        mj: mujoco.MjModel,
        label: str,
        joint_names: Sequence[str],
        body_names: Sequence[str],
        skipped: np.ndarray,
    ) -> None:
        self.mj, self.label = mj, label
        self.joint_names, self.body_names, self.skipped = list(joint_names), list(body_names), skipped

    # ------------------------------------------------------------ names and checks
    def _eq_name(self, e: int) -> str:
        return mujoco.mj_id2name(self.mj, _OBJ.mjOBJ_EQUALITY, e) or f"equality{e}"

    def _tendon_name(self, t: int) -> str:
        return mujoco.mj_id2name(self.mj, _OBJ.mjOBJ_TENDON, t) or f"tendon{t}"

    def _finite(self, what: str, values: np.ndarray) -> None:
        arr = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(arr)):
            shown = " ".join(f"{x:g}" for x in arr.reshape(-1)[:12])
            raise ModelLoadError(f"{self.label}: {what} has a non-finite value ({shown}); every number must be finite")

    def _refuse(self, e: int, why: str) -> ModelLoadError:
        return ModelLoadError(f"{self.label}: equality {self._eq_name(e)!r} {why}")

    def _active(self, kinds: Sequence[int]) -> list[int]:
        return [e for e in range(self.mj.neq) if self.mj.eq_active0[e] and int(self.mj.eq_type[e]) in kinds]

    # ------------------------------------------------------------ couplings
    def couplings(self) -> tuple[JointCoupling, ...]:
        """Joint couplings of the joint equalities and actuated fixed tendons (module docstring)."""
        mj = self.mj
        out: list[JointCoupling] = []
        for e in self._active([_EQ_JOINT]):
            name = self._eq_name(e)
            j1, j2 = int(mj.eq_obj1id[e]), int(mj.eq_obj2id[e])
            coef = np.array(mj.eq_data[e, :5], dtype=float)
            self._finite(f"equality {name!r} polycoef", coef)
            if j2 < 0:
                raise self._refuse(
                    e,
                    f"locks joint {self.joint_names[j1]!r} (no joint2); "
                    "a locked joint is not a coupling: remove the joint or give joint2",
                )
            if np.any(coef[2:] != 0.0):
                raise self._refuse(
                    e,
                    f"couples {self.joint_names[j1]!r} to {self.joint_names[j2]!r} "
                    f"with polycoef {' '.join(f'{c:g}' for c in coef)}: "
                    "only linear couplings (c0 c1 0 0 0) are supported",
                )
            y0 = float(mj.qpos0[mj.jnt_qposadr[j1]])
            x0 = float(mj.qpos0[mj.jnt_qposadr[j2]])
            out.append(
                JointCoupling(
                    follower=self.joint_names[j1],
                    leader=self.joint_names[j2],
                    multiplier=float(coef[1]),
                    offset=y0 + float(coef[0]) - float(coef[1]) * x0,
                    source=f"MJCF equality '{name}'",
                )
            )
        out = self._merge_tendons(out, self._tendon_couplings())
        followed: dict[str, str] = {}
        for c in out:
            if c.follower in followed:
                raise ModelLoadError(
                    f"{self.label}: joint {c.follower!r} follows both {followed[c.follower]} and {c.source}; "
                    "a joint can follow one coupling only"
                )
            followed[c.follower] = c.source
        return tuple(out)

    @staticmethod
    def _merge_tendons(equalities: list[JointCoupling], tendons: list[JointCoupling]) -> list[JointCoupling]:
        """Drop the tendon couplings between joints the equalities already tie; note them in their sources."""
        group: dict[str, str] = {}

        def find(x: str) -> str:
            while group.get(x, x) != x:
                x = group[x]
            return x

        for c in equalities:
            group[find(c.follower)] = find(c.leader)
        kept: list[JointCoupling] = []
        merged: dict[str, set[str]] = {}
        for t in tendons:
            if find(t.follower) == find(t.leader):
                merged.setdefault(find(t.leader), set()).add(t.source.removeprefix("MJCF "))
            else:
                kept.append(t)
        out = []
        for c in equalities:
            also = merged.get(find(c.leader))
            source = f"{c.source} (also {', '.join(sorted(also))})" if also else c.source
            out.append(JointCoupling(c.follower, c.leader, c.multiplier, c.offset, source=source))
        return out + kept

    def _actuated(self) -> tuple[set[int], set[int]]:
        mj = self.mj
        own = {
            int(mj.actuator_trnid[a, 0])
            for a in range(mj.nu)
            if int(mj.actuator_trntype[a]) in (_TRN_JOINT, _TRN_JOINTINPARENT)
        }
        driven = {int(mj.actuator_trnid[a, 0]) for a in range(mj.nu) if int(mj.actuator_trntype[a]) == _TRN_TENDON}
        return own, driven

    def _fixed_tendon(self, t: int) -> tuple[list[int], np.ndarray] | None:
        """(joints, coefficients) of fixed tendon t, or None for a spatial tendon."""
        mj = self.mj
        adr, num = int(mj.tendon_adr[t]), int(mj.tendon_num[t])
        if any(int(mj.wrap_type[w]) != _WRAP_JOINT for w in range(adr, adr + num)):
            return None
        coef = np.array([mj.wrap_prm[w] for w in range(adr, adr + num)], dtype=float)
        self._finite(f"fixed tendon {self._tendon_name(t)!r} coefficients", coef)
        return [int(mj.wrap_objid[w]) for w in range(adr, adr + num)], coef

    def _tendon_couplings(self) -> list[JointCoupling]:
        mj = self.mj
        own, driven = self._actuated()
        out: list[JointCoupling] = []
        for t in range(mj.ntendon):
            fixed = self._fixed_tendon(t)
            if fixed is None or len(fixed[0]) < 2 or t not in driven or any(j in own for j in fixed[0]):
                continue
            joints, coef = fixed
            name = self._tendon_name(t)
            nonzero = np.flatnonzero(coef != 0.0)
            if nonzero.size == 0:
                raise ModelLoadError(f"{self.label}: fixed tendon {name!r} has only zero coefficients")
            lead = int(nonzero[0])
            for k, j in enumerate(joints):
                if k == lead:
                    continue
                out.append(
                    JointCoupling(
                        follower=self.joint_names[j],
                        leader=self.joint_names[joints[lead]],
                        multiplier=float(coef[k] / coef[lead]),
                        offset=0.0,
                        source=f"MJCF fixed tendon '{name}'",
                    )
                )
        return out

    def actuated_joints(self) -> tuple[str, ...]:
        """Joints driven by an actuator, directly or through a fixed tendon, in MuJoCo's joint order."""
        own, driven = self._actuated()
        for t in driven:
            fixed = self._fixed_tendon(t) if 0 <= t < self.mj.ntendon else None
            own |= set(fixed[0]) if fixed else set()
        kept = [j for j in sorted(own) if 0 <= j < self.mj.njnt and not self.skipped[self.mj.jnt_bodyid[j]]]
        return tuple(self.joint_names[j] for j in kept)

    # ------------------------------------------------------------ closures
    def refuse_unsupported(self) -> None:
        """Refuse every active equality that is neither a joint, connect, weld nor tendon equality."""
        for e in range(self.mj.neq):
            kind = int(self.mj.eq_type[e])
            if self.mj.eq_active0[e] and kind not in (_EQ_JOINT, _EQ_CONNECT, _EQ_WELD, _EQ_TENDON):
                what = mujoco.mjtEq(kind).name.removeprefix("mjEQ_").lower()
                why = f"is a {what} equality, which dexmanip cannot represent: remove it or set active='false'"
                raise self._refuse(e, why)

    def closures(
        self, model: pin.Model, couplings: Sequence[JointCoupling]
    ) -> tuple[tuple[LinearConstraint, ...], np.ndarray]:
        """The connect, weld and tendon equalities as constraint rows, and the posture q_ref they hold at.

        Returns
        -------
        (constraints, q_ref)
            Rows C q = d in the Pinocchio model's velocity order, and q_ref (n_q,) [rad or m]: MuJoCo's
            ``qpos0`` moved onto ``couplings`` (the nearest configuration of the coupling map).
        """
        self.refuse_unsupported()
        mj = self.mj
        if not self._active([_EQ_CONNECT, _EQ_WELD, _EQ_TENDON]):
            return (), np.zeros(model.nq)
        cols = np.full(mj.nv, -1)  # MuJoCo dof -> Pinocchio velocity index
        for j in range(mj.njnt):
            if not self.skipped[mj.jnt_bodyid[j]] and model.existJointName(self.joint_names[j]):
                jid = model.getJointId(self.joint_names[j])
                n = int(model.nvs[jid])
                cols[int(mj.jnt_dofadr[j]) : int(mj.jnt_dofadr[j]) + n] = np.arange(n) + int(model.idx_vs[jid])
        qpos = np.array(mj.qpos0, dtype=float)
        q_ref = self._pin_q(model, qpos)
        try:
            cmap = CouplingMap.from_couplings(model, couplings) if couplings else CouplingMap.identity(model)
        except ConfigurationError as exc:
            raise ModelLoadError(f"{self.label}: {exc}") from None
        q_ref = cmap.q(cmap.z(q_ref))
        for j in range(mj.njnt):
            if not self.skipped[mj.jnt_bodyid[j]] and model.existJointName(self.joint_names[j]):
                jid = model.getJointId(self.joint_names[j])
                if int(model.nqs[jid]) == 1:
                    qpos[int(mj.jnt_qposadr[j])] = q_ref[int(model.idx_qs[jid])]
        data = mujoco.MjData(mj)
        data.qpos[:] = qpos
        mujoco.mj_kinematics(mj, data)
        mujoco.mj_comPos(mj, data)
        out = []
        for e in self._active([_EQ_CONNECT, _EQ_WELD, _EQ_TENDON]):
            if int(mj.eq_type[e]) == _EQ_TENDON:
                out.append(self._tendon_rows(e, model, cols))
                continue
            C_mj, error = self._closure_rows(e, data)
            used = np.flatnonzero(np.any(np.abs(C_mj) > 0.0, axis=0))
            if np.any(cols[used] < 0):
                raise self._refuse(e, "ties the hand to a body with a free joint, which the hand leaves out")
            if error > CLOSURE_TOLERANCE:
                raise self._refuse(
                    e,
                    f"does not hold at the reference posture (qpos0 on the joint couplings): error {error:.3g} "
                    f"(m or rad) > {CLOSURE_TOLERANCE:g}; dexmanip linearises loop closures where they hold",
                )
            C = np.zeros((C_mj.shape[0], model.nv))
            C[:, cols[used]] = C_mj[:, used]
            kind = "connect" if int(mj.eq_type[e]) == _EQ_CONNECT else "weld"
            out.append(LinearConstraint(f"MJCF equality '{self._eq_name(e)}' ({kind})", C, C @ q_ref))
        return tuple(out), q_ref

    def _pin_q(self, model: pin.Model, qpos: np.ndarray) -> np.ndarray:
        mj = self.mj
        q = np.array(pin.neutral(model))
        for j in range(mj.njnt):
            if self.skipped[mj.jnt_bodyid[j]] or not model.existJointName(self.joint_names[j]):
                continue
            jid, adr = model.getJointId(self.joint_names[j]), int(mj.jnt_qposadr[j])
            iq, nq = int(model.idx_qs[jid]), int(model.nqs[jid])
            q[iq : iq + nq] = qpos[adr : adr + 1] if nq == 1 else np.r_[qpos[adr + 1 : adr + 4], qpos[adr]]
        return q

    def _closure_rows(self, e: int, data: mujoco.MjData) -> tuple[np.ndarray, float]:
        """MuJoCo-dof rows (3 or 6, nv) of a connect or weld at ``data``, and its error there."""
        mj = self.mj
        eq = np.array(mj.eq_data[e], dtype=float)
        self._finite(f"equality {self._eq_name(e)!r} data", eq[:11])
        weld = int(mj.eq_type[e]) == _EQ_WELD
        ids = (int(mj.eq_obj1id[e]), int(mj.eq_obj2id[e]))
        points, bodies, rotations = [], [], []
        for k, obj in enumerate(ids):
            if int(mj.eq_objtype[e]) == _OBJ_SITE:
                bodies.append(int(mj.site_bodyid[obj]))
                points.append(np.array(data.site_xpos[obj]))
                rotations.append(np.array(data.site_xmat[obj]).reshape(3, 3))
            else:
                local = eq[3 * (1 - k) : 3 * (2 - k)] if weld else eq[3 * k : 3 * k + 3]
                R = np.array(data.xmat[obj]).reshape(3, 3)
                bodies.append(obj)
                points.append(np.array(data.xpos[obj]) + R @ local)
                rotations.append(R)
        if any(self.skipped[b] for b in bodies):
            raise self._refuse(e, "ties the hand to a body with a free joint, which the hand leaves out")
        jacs = []
        for p, b in zip(points, bodies, strict=True):
            jp, jr = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
            mujoco.mj_jac(mj, data, jp, jr, p, b)
            jacs.append((jp, jr))
        C = jacs[0][0] - jacs[1][0]
        error = float(np.linalg.norm(points[0] - points[1]))
        if weld and eq[10] != 0.0:
            C = np.vstack([C, jacs[0][1] - jacs[1][1]])
            flat = np.eye(3).reshape(9)
            if int(mj.eq_objtype[e]) != _OBJ_SITE:
                mujoco.mju_quat2Mat(flat, eq[6:10] / np.linalg.norm(eq[6:10]))
            rel = flat.reshape(3, 3)
            R_err = rotations[1].T @ rotations[0] @ rel
            angle = float(np.arccos(np.clip((np.trace(R_err) - 1.0) / 2.0, -1.0, 1.0)))
            error = max(error, angle)
        return C, error

    def _tendon_rows(self, e: int, model: pin.Model, cols: np.ndarray) -> LinearConstraint:
        mj = self.mj
        coef = np.array(mj.eq_data[e, :5], dtype=float)
        self._finite(f"equality {self._eq_name(e)!r} polycoef", coef)
        if np.any(coef[2:] != 0.0):
            raise self._refuse(
                e, f"has polycoef {' '.join(f'{c:g}' for c in coef)}: only linear tendon equalities (c0 c1 0 0 0)"
            )
        C = np.zeros(model.nv)
        d = coef[0]
        for t, scale in ((int(mj.eq_obj1id[e]), 1.0), (int(mj.eq_obj2id[e]), -coef[1])):
            if t < 0:
                continue
            fixed = self._fixed_tendon(t)
            if fixed is None:
                why = f"ties spatial tendon {self._tendon_name(t)!r}: only fixed tendons are represented"
                raise self._refuse(e, why)
            for j, c in zip(*fixed, strict=True):
                v = cols[int(mj.jnt_dofadr[j])]
                if v < 0:
                    raise self._refuse(e, "ties the hand to a joint of a free body, which the hand leaves out")
                C[v] += scale * c
            d += scale * float(mj.tendon_length0[t])
        return LinearConstraint(f"MJCF equality '{self._eq_name(e)}' (tendon)", C[None, :], np.array([d]))

    # ------------------------------------------------------------ passive motions resting on stops
    def spring_stops(
        self,
        model: pin.Model,
        couplings: Sequence[JointCoupling],
        closures: Sequence[LinearConstraint],
        q_ref: np.ndarray,
    ) -> tuple[LinearConstraint, ...]:
        """The joint stops the model's springs hold passive closure motions against (module docstring)."""
        mj = self.mj
        if not closures or mj.nu == 0:
            return ()
        prefer = self.actuated_joints()
        try:
            cmap = constrained_map(model, couplings, closures, q_ref, prefer)
        except ConfigurationError as exc:
            raise ModelLoadError(f"{self.label}: {exc}") from None
        B = cmap.B
        actuated = [int(model.idx_vs[model.getJointId(n)]) for n in prefer if model.existJointName(n)]
        if actuated:
            _, sv, vt = np.linalg.svd(B[actuated], full_matrices=True)
            P = vt[int(np.sum(sv > 1e-9 * sv[0])) :].T
        else:
            P = np.eye(B.shape[1])
        tau, springs = np.zeros(model.nv), []
        lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
        stops: list[tuple[np.ndarray, int, str, float]] = []  # (row g: g w <= 0, joint id, end, limit)
        for j in range(mj.njnt):
            name = self.joint_names[j]
            if self.skipped[mj.jnt_bodyid[j]] or not model.existJointName(name):
                continue
            jid = model.getJointId(name)
            if int(model.nvs[jid]) != 1:
                continue
            iq, iv = int(model.idx_qs[jid]), int(model.idx_vs[jid])
            k, q = float(mj.jnt_stiffness[j]), float(q_ref[iq])
            if k > 0.0 and q != float(mj.qpos_spring[mj.jnt_qposadr[j]]):
                tau[iv] = -k * (q - float(mj.qpos_spring[mj.jnt_qposadr[j]]))
                springs.append(name)
            g = B[iv] @ P
            if np.linalg.norm(g) <= 1e-9 * max(1.0, float(np.abs(B[iv]).max())):
                continue
            for end, limit, sign in (("upper", hi[iq], 1.0), ("lower", lo[iq], -1.0)):
                if np.isfinite(limit) and abs(q - limit) <= 1e-9 * (1.0 + abs(limit)):
                    stops.append((sign * g, jid, end, float(limit)))
        f = P.T @ (B.T @ tau)
        if not stops or P.shape[1] == 0 or np.linalg.norm(f) == 0.0:
            return ()
        from scipy.optimize import linprog  # lazily: its import is ~80 ms of start-up

        res = linprog(-f, A_ub=np.array([g for g, *_ in stops]), b_ub=np.zeros(len(stops)), bounds=(-1.0, 1.0))
        if res.status != 0:
            return ()
        marginals = np.asarray(res.ineqlin.marginals)
        held = []
        for (_, jid, end, limit), m in zip(stops, marginals, strict=True):
            if m < -1e-9 * np.linalg.norm(f):
                row = np.zeros((1, model.nv))
                row[0, int(model.idx_vs[jid])] = 1.0
                source = (
                    f"spring stop: {model.names[jid]} held at its {end} limit {limit:g} by the spring of "
                    f"{', '.join(springs)}"
                )
                held.append(LinearConstraint(source, row, np.array([limit])))
        return tuple(held)
