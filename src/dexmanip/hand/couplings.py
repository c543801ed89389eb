"""Joint couplings: the hand's joints as an affine map of its independent coordinates, q = q0 + B z.

Real hands couple joints: URDF ``<mimic>`` tags, MJCF joint equalities and fixed tendons, user postural
synergies (as in SynGrasp). A :class:`CouplingMap` holds q0 (n_q,) and B (n_v, n_z) such that every
configuration of the hand is q = q0 + B z for its n_z independent coordinates z, joint velocities are
v = B z_dot, and every Jacobian J (.., n_v) becomes J_z = J B (.., n_z): all metrics are computed in z.

How the pieces compose (each step returns a new map):

1. couplings (:meth:`CouplingMap.from_couplings`): a follower's row of B is its multiplier times its
   leader's row; q0 holds the offsets;
2. locks (:meth:`CouplingMap.locked`): a locked joint's coordinate is removed and its value enters q0;
3. synergies (:meth:`CouplingMap.with_synergies`): B becomes B S for a synergy matrix S (n_z, k).

Rows of B and entries of q follow Pinocchio's joint order (``model.idx_vs``, ``model.idx_qs``); joint
values are in [rad] (revolute) or [m] (prismatic).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import ConfigurationError, DexmanipError, FrameNotFound, NotWithinJointLimits, check_finite


@dataclass(frozen=True)
class JointCoupling:
    """One linear coupling between two 1-DoF joints: q[follower] = offset + multiplier * q[leader].

    Attributes
    ----------
    follower, leader
        Joint names (Pinocchio / model names).
    multiplier
        d q_follower / d q_leader [rad/rad, or m/m for prismatic joints].
    offset
        q_follower when q_leader = 0 [rad or m].
    source
        Where the coupling comes from, for messages: ``"URDF mimic"``, ``"MJCF equality 'name'"``,
        ``"MJCF fixed tendon 'name'"``.
    """

    follower: str
    leader: str
    multiplier: float
    offset: float = 0.0
    source: str = ""


def _resolve_chains(
    couplings: Sequence[JointCoupling], error: type[DexmanipError], prefix: str
) -> tuple[JointCoupling, ...]:
    """Compose chains F -> L -> K into F -> K; reject a joint that follows twice, itself, or a cycle."""
    by_follower: dict[str, JointCoupling] = {}
    for c in couplings:
        if c.follower == c.leader:
            raise error(f"{prefix}joint {c.follower!r} is coupled to itself ({c.source or 'coupling'})")
        if c.follower in by_follower:
            first = by_follower[c.follower]
            raise error(
                f"{prefix}joint {c.follower!r} follows two joints: {first.leader!r} ({first.source or 'coupling'}) "
                f"and {c.leader!r} ({c.source or 'coupling'}); a joint follows at most one"
            )
        for attr in ("multiplier", "offset"):
            if not math.isfinite(getattr(c, attr)):
                raise error(f"{prefix}joint {c.follower!r}: coupling {attr} {getattr(c, attr)!r} is not finite")
        by_follower[c.follower] = c
    out = []
    for c in couplings:
        path = [c.follower, c.leader]
        multiplier, offset, leader = c.multiplier, c.offset, c.leader
        while leader in by_follower:
            nxt = by_follower[leader]
            if nxt.leader in path:
                cycle = " -> ".join([*path[path.index(nxt.leader) :], nxt.leader])
                raise error(f"{prefix}joint {c.follower!r}: coupling cycle {cycle}; some joint must be independent")
            offset, multiplier = offset + multiplier * nxt.offset, multiplier * nxt.multiplier
            leader = nxt.leader
            path.append(leader)
        if len(path) == 2:
            out.append(c)
        else:
            via = ", ".join(path[1:-1])
            source = f"{c.source}, via {via}" if c.source else f"via {via}"
            out.append(JointCoupling(c.follower, leader, multiplier, offset, source=source))
    return tuple(out)


# ---------------------------------------------------------------------- the map q = q0 + B z
def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _joint_id(model: pin.Model, name: str) -> int:
    if not isinstance(name, str) or not model.existJointName(name):
        names = [model.names[j] for j in range(1, model.njoints)]
        raise FrameNotFound(str(name), names, kind="joint")
    return int(model.getJointId(name))


def _one_dof(model: pin.Model, j: int, role: str, verb: str) -> None:
    """Raise ConfigurationError unless joint j has n_q = n_v = 1 (q and v index alike)."""
    nq, nv = int(model.nqs[j]), int(model.nvs[j])
    if nq == 1 and nv == 1:
        return
    name = model.names[j]
    hint = ""
    if nq == 0 and nv == 0:
        hint = " (a Pinocchio mimic joint? build the plain model, mimic=False, and couple it with a CouplingMap)"
    elif nq != nv:
        hint = " (e.g. a continuous joint, whose q is (cos, sin)); q = q0 + B z needs q and v to index alike"
    raise ConfigurationError(
        f"{role} {name!r} ({model.joints[j].shortname()}) has n_q = {nq}, n_v = {nv}; "
        f"only 1-DoF joints with n_q = n_v = 1 can be {verb}{hint}"
    )


#: Largest |multiplier * leader value| and |offset| of a coupling [rad or m]: beyond it B^T B overflows.
MAX_COUPLING = 1e150


def _check_scale(model: pin.Model, c: JointCoupling, jl: int) -> None:
    """Raise ConfigurationError naming ``c`` when its numbers overflow q = q0 + B z (see MAX_COUPLING)."""
    iq = int(model.idx_qs[jl])
    lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
    reach = abs(c.multiplier) * max([1.0, *(abs(x) for x in (lo, hi) if math.isfinite(x))])
    if math.isfinite(reach) and reach <= MAX_COUPLING and abs(c.offset) <= MAX_COUPLING:
        return
    shown = f"[{lo:g}, {hi:g}]"
    raise ConfigurationError(
        f"coupling {c.follower} = {c.offset:g} + {c.multiplier:g} * {c.leader} ({c.source or 'coupling'}): "
        f"multiplier times the leader's limits {shown} or the offset exceeds {MAX_COUPLING:g}, which overflows "
        "q = q0 + B z; check the multiplier's units"
    )


def _joint_columns(model: pin.Model) -> list[tuple[int, str]]:
    """(joint id, name) of each velocity coordinate in model order; ``"name:k"`` for a multi-DoF joint."""
    out: list[tuple[int, str]] = []
    for j in range(1, model.njoints):
        nv = int(model.nvs[j])
        out.extend([(j, model.names[j])] if nv == 1 else [(j, f"{model.names[j]}:{k}") for k in range(nv)])
    return out


@dataclass(frozen=True, eq=False)
class CouplingMap:
    """The hand's configuration as an affine map of its independent coordinates z: q = q0 + B z.

    Every quantity of the hand is computed in z: joint velocities are v = B z_dot, so a frame Jacobian
    J (..., n_v) becomes J_z = J B (..., n_z) in the same reference frame (``LOCAL_WORLD_ALIGNED`` for the
    Jacobians dexmanip uses).

    Build one with :meth:`identity`, :meth:`from_couplings` (URDF mimic tags, MJCF joint equalities, fixed
    tendons read as :class:`JointCoupling`), then :meth:`locked` and :meth:`with_synergies`.

    Attributes
    ----------
    model
        The plain Pinocchio model (every joint free), whose joint order (``model.idx_qs``,
        ``model.idx_vs``, ``model.names``) indexes q, v and the rows of B.
    q0
        Configuration at z = 0, shape (n_q,) [rad or m]: the neutral configuration with each follower at
        its coupling's offset and each locked joint at its value.
    B
        d q / d z, shape (n_v, n_z) [rad/rad, m/m, or per synergy unit].
    independent
        Names of the z coordinates, length n_z: independent joint names (``"name:k"`` for coordinate k of a
        multi-DoF joint such as a free flyer), or synergy names.
    couplings
        The couplings the map applies (chains resolved: every leader is independent or locked).
    constraints
        Where the map's other linear constraints come from (loop closures linearised at a posture, see
        :func:`dexmanip.hand.closures.constrained_map`), e.g. ``"MJCF equality 'name' (connect)"``.
    locks
        ``(joint name, value [rad or m])`` of every locked joint, in locking order.
    synergies
        None, or the synergy matrix over the joint coordinates: B = B_joints @ synergies, shape
        (n_joint_coordinates, n_z) (the product when :meth:`with_synergies` was applied twice).

    Notes
    -----
    Assumption: q = q0 + B z holds coordinate-wise only where q and v index alike, i.e. for joints with
    n_q = n_v (revolute, prismatic, helical; every joint of a hand). A coupled or locked joint must have
    n_q = n_v = 1 (checked: a continuous joint, whose q is (cos, sin), or a Pinocchio mimic joint with
    n_q = n_v = 0, is a :class:`ConfigurationError`). If the model also has joints with n_q != n_v (a
    free-flyer root, an uncoupled continuous joint), the map is read as q = q0 (+) B z with Pinocchio's
    ``integrate``, which is exactly q0 + B z on every 1-DoF joint, and :meth:`z` uses ``difference``.
    """

    model: pin.Model = field(repr=False)
    q0: np.ndarray
    B: np.ndarray
    independent: tuple[str, ...]
    couplings: tuple[JointCoupling, ...] = ()
    constraints: tuple[str, ...] = ()
    locks: tuple[tuple[str, float], ...] = ()
    synergies: np.ndarray | None = None

    def __post_init__(self) -> None:
        q0 = check_finite("q0", self.q0).reshape(-1)
        B = check_finite("B", self.B)
        if q0.shape != (self.model.nq,):
            raise ConfigurationError(f"q0 has shape {q0.shape}, the model has n_q = {self.model.nq}")
        if B.ndim != 2 or B.shape[0] != self.model.nv:
            raise ConfigurationError(f"B has shape {B.shape}, expected (n_v = {self.model.nv}, n_z)")
        if len(self.independent) != B.shape[1]:
            raise ConfigurationError(
                f"{len(self.independent)} independent names for {B.shape[1]} columns of B: {self.independent}"
            )
        object.__setattr__(self, "q0", _readonly(q0))
        object.__setattr__(self, "B", _readonly(B))
        object.__setattr__(self, "independent", tuple(str(n) for n in self.independent))
        if self.synergies is not None:
            object.__setattr__(self, "synergies", _readonly(self.synergies))

    # -------------------------------------------------------------- constructors
    @classmethod
    def identity(cls, model: pin.Model) -> CouplingMap:
        """The map of a hand without couplings: q0 = ``pin.neutral(model)``, B = I (n_v, n_v).

        The z coordinates are the joint coordinates themselves, named after their joints in model order.
        """
        names = tuple(name for _, name in _joint_columns(model))
        return cls(model=model, q0=np.array(pin.neutral(model)), B=np.eye(model.nv), independent=names)

    @classmethod
    def from_couplings(cls, model: pin.Model, couplings: Sequence[JointCoupling]) -> CouplingMap:
        """The map of a plain model (every joint free) whose joints follow ``couplings``.

        A coupling q_F = o + m q_L sets the row of follower F in B to m times the row of its leader L,
        and q0_F = o + m q0_L with q0 the neutral configuration (q0_L = 0 for revolute and prismatic
        joints, so q0_F = o). The independent coordinates z are the remaining joints, in model order.
        Chains (a leader that itself follows) are composed into couplings on independent joints.

        Raises
        ------
        FrameNotFound
            A follower or leader that is not a joint of the model.
        ConfigurationError
            A joint coupled to itself, following two joints, a cycle, a non-finite multiplier or offset,
            a coupled joint without n_q = n_v = 1 (continuous joint, Pinocchio mimic joint), or a coupling
            whose |multiplier| * max(1, |leader limit|) or offset exceeds ``MAX_COUPLING`` (1e150; the
            products B^T B of least squares would overflow), naming the coupling.
        """
        resolved = _resolve_chains(list(couplings), ConfigurationError, "")
        base = cls.identity(model)
        followers: dict[int, JointCoupling] = {}
        for c in resolved:
            jf, jl = _joint_id(model, c.follower), _joint_id(model, c.leader)
            _one_dof(model, jf, "coupled joint", "coupled")
            _one_dof(model, jl, "coupled joint", "coupled")
            _check_scale(model, c, jl)
            followers[jf] = c
        if not followers:
            return base
        col_of_leader: dict[int, int] = {}
        keep: list[int] = []
        for k, (j, _) in enumerate(_joint_columns(model)):
            if j in followers:
                continue
            col_of_leader[j] = len(keep)
            keep.append(k)
        B = np.zeros((model.nv, len(keep)))
        for new, old in enumerate(keep):
            B[:, new] = base.B[:, old]
        q0 = base.q0.copy()
        for jf, c in followers.items():
            jl = int(model.getJointId(c.leader))
            B[model.idx_vs[jf], col_of_leader[jl]] = c.multiplier
            q0[model.idx_qs[jf]] = c.offset + c.multiplier * q0[model.idx_qs[jl]]
        return cls(
            model=model,
            q0=q0,
            B=B,
            independent=tuple(base.independent[k] for k in keep),
            couplings=resolved,
        )

    def locked(self, values: Mapping[str, float]) -> CouplingMap:
        """A new map with model joints held at fixed values: their z coordinates removed, q0 updated.

        Locking joint j at c solves row j of q = q0 + B z for one coordinate z_k it depends on (the one of
        largest |B[j, k]|), z_k = (c - q0_j - sum_{i != k} B[j, i] z_i) / B[j, k], moves q0 to
        q0 + B[:, k] (c - q0_j) / B[j, k] (a locked leader takes its followers along; a locked follower
        fixes its leader), replaces B by B - B[:, k] B[j, :] / B[j, k] (a joint of a closed chain) and deletes
        column k. Lock before adding synergies: a joint moved by several synergies cannot be locked.

        Parameters
        ----------
        values
            Model joint names mapped to values [rad or m]; 1-DoF joints only.

        Raises
        ------
        FrameNotFound
            An unknown joint name.
        ConfigurationError
            A non-finite value, a joint that is not 1-DoF, a joint moved by several coordinates (synergies),
            a joint already fixed at another value, or a joint left outside its limits by the locks.
        """
        model = self.model
        q0, B = self.q0.copy(), self.B.copy()
        names = list(self.independent)
        locks = list(self.locks)
        for name, raw in values.items():
            j = _joint_id(model, name)
            _one_dof(model, j, "locked joint", "locked")
            value = check_finite(f"value of locked joint {name!r}", raw).reshape(-1)
            if value.shape != (1,):
                raise ConfigurationError(f"locked joint {name!r} takes one value, got {value.shape[0]}")
            c = float(value[0])
            iq, iv = int(model.idx_qs[j]), int(model.idx_vs[j])
            cols = np.flatnonzero(B[iv] != 0.0)
            if cols.size > 1 and self.synergies is not None:
                moved_by = ", ".join(names[k] for k in cols)
                raise ConfigurationError(
                    f"cannot lock joint {name!r}: it moves with several coordinates ({moved_by}); "
                    "lock joints before adding synergies"
                )
            if cols.size == 0:
                if abs(q0[iq] - c) > 1e-12:
                    raise ConfigurationError(
                        f"cannot lock joint {name!r} at {c:.6g}: the map already fixes it at {q0[iq]:.6g}"
                    )
            else:  # eliminate z_k = (c - q0_j - sum_{i != k} B[j, i] z_i) / B[j, k], largest |B[j, k]|
                k = int(cols[np.argmax(np.abs(B[iv, cols]))])
                col, row_j = B[:, k].copy(), B[iv] / B[iv, k]
                zk = (c - q0[iq]) / B[iv, k]
                for row in np.flatnonzero(col != 0.0):
                    q0[self._q_index_of_v(int(row))] += col[row] * zk
                q0[iq] = c  # exact, whatever the rounding of the division
                B = B - np.outer(col, row_j)  # only column k changes when j moves with z_k alone
                B[iv] = 0.0
                B = np.delete(B, k, axis=1)
                del names[k]
            locks.append((name, c))
        self._check_fixed_within_limits(q0, B, [n for n, _ in locks])
        return CouplingMap(
            model=model,
            q0=q0,
            B=B,
            independent=tuple(names),
            couplings=self.couplings,
            constraints=self.constraints,
            locks=tuple(locks),
            synergies=self.synergies,
        )

    def with_synergies(self, S: np.ndarray, names: Sequence[str]) -> CouplingMap:
        """A new map over k synergy coordinates s: q = q0 + B S s.

        Parameters
        ----------
        S
            Synergy matrix over the current independent coordinates, shape (n_z, k), 1 <= k <= n_z, of
            full column rank k: column i is the motion of z per unit of synergy i.
        names
            The k synergy names (distinct, non-empty).

        Raises
        ------
        ConfigurationError
            S not 2-D, with a row count other than n_z, non-finite, or of rank < k; names of the wrong
            count, empty or repeated.
        """
        S = check_finite("synergy matrix S", S)
        n_z = self.n_independent
        if S.ndim != 2 or S.shape[0] != n_z or not 1 <= S.shape[1] <= n_z:
            raise ConfigurationError(
                f"synergy matrix S has shape {S.shape}; expected (n_z = {n_z}, k) with 1 <= k <= {n_z}, rows "
                f"ordered as the independent coordinates ({', '.join(self.independent)})"
            )
        names = tuple(names) if not isinstance(names, str) else (names,)
        k = S.shape[1]
        if len(names) != k:
            raise ConfigurationError(f"{len(names)} synergy names {names} for the {k} columns of S")
        if any(not isinstance(n, str) or not n for n in names) or len(set(names)) != k:
            raise ConfigurationError(f"synergy names must be distinct non-empty strings, got {names}")
        rank = int(np.linalg.matrix_rank(S))
        if rank < k:
            raise ConfigurationError(
                f"synergy matrix S ({n_z} x {k}) has rank {rank} < {k}: some synergy is a combination of others"
            )
        total = S if self.synergies is None else self.synergies @ S
        return CouplingMap(
            model=self.model,
            q0=self.q0,
            B=self.B @ S,
            independent=names,
            couplings=self.couplings,
            constraints=self.constraints,
            locks=self.locks,
            synergies=total,
        )

    # -------------------------------------------------------------- the map
    @property
    def n_independent(self) -> int:
        """Number of independent coordinates n_z (columns of B)."""
        return int(self.B.shape[1])

    @property
    def is_vector_space(self) -> bool:
        """True when every joint has n_q = n_v, so that q = q0 + B z holds entry by entry."""
        return all(self.model.nqs[j] == self.model.nvs[j] for j in range(self.model.njoints))

    def q(self, z: np.ndarray | Sequence[float]) -> np.ndarray:
        """The configuration q = q0 + B z [rad or m], shape (n_q,) or (..., n_q) for z of shape (..., n_z).

        On a model with joints of n_q != n_v (see the class notes) q = ``pin.integrate(model, q0, B z)``.
        """
        zz = self._check_last(z, self.n_independent, "z")
        dq = zz @ self.B.T
        if self.is_vector_space:
            return self.q0 + dq
        flat = dq.reshape(-1, self.model.nv)
        out = np.array([pin.integrate(self.model, self.q0, d) for d in flat])
        return out.reshape((*dq.shape[:-1], self.model.nq))

    def z(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        """Independent coordinates of q: the least-squares solution of B z = q - q0, shape (..., n_z).

        Exact (to rounding) when q satisfies the map; otherwise the z whose configuration is closest to q
        in the Euclidean norm of the joint coordinates (:meth:`residual` says how far).
        """
        d = self._offsets(q)
        flat = d.reshape(-1, self.model.nv)
        sol = np.linalg.lstsq(self.B, flat.T, rcond=None)[0].T
        return sol.reshape((*d.shape[:-1], self.n_independent))

    def residual(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        """How far q is from the map: r = (q - q0) - B z(q), shape (..., n_v) [rad or m].

        r is the component of q - q0 orthogonal to range(B), so ||r|| is the Euclidean distance from q to
        the nearest configuration the map can produce; r = 0 exactly when every coupling, lock and synergy
        holds (for a single mimic coupling, r is proportional to q_F - o - m q_L).
        """
        d = self._offsets(q)
        return d - self.z(q) @ self.B.T

    def jacobian(self, J: np.ndarray) -> np.ndarray:
        """A Jacobian in the independent coordinates: J_z = J B, shape (..., n_z) for J of shape (..., n_v).

        The reference frame of J is kept (``LOCAL_WORLD_ALIGNED`` for dexmanip's frame Jacobians).
        """
        JJ = self._check_last(J, self.model.nv, "J")
        return JJ @ self.B

    # -------------------------------------------------------------- helpers
    def hold(self, q: np.ndarray | Sequence[float], fixed: Sequence[int], tol: float = 1e-6) -> np.ndarray:
        """The configuration of the map nearest q whose joints ``fixed`` keep q's values.

        With d = q - q0 split into the held rows F and the others R: z solves B_F z = d_F (to ``tol``), and
        among those z, the least-squares B_R z = d_R. A leader held moves its followers; a follower held
        moves its leader. Vector-space maps only (n_q = n_v: ``fixed`` indexes both).

        Raises
        ------
        ConfigurationError
            The held values break a coupling between themselves by more than ``tol`` [rad or m] (no
            configuration of the map has them all), naming the size.
        """
        if not self.is_vector_space:
            raise ConfigurationError("holding joints needs a hand whose joints all have n_q = n_v")
        d = self._offsets(q)
        F = np.asarray(sorted(set(int(i) for i in fixed)), dtype=int)
        if F.size == 0:
            return self.q(self.z(q))
        R = np.setdiff1d(np.arange(d.shape[-1]), F)
        BF = self.B[F]
        z, *_ = np.linalg.lstsq(BF, d[F], rcond=None)
        gap = float(np.max(np.abs(BF @ z - d[F])))
        if gap > tol:
            raise ConfigurationError(f"break the hand's couplings by {gap:.3g} rad between themselves")
        _, sv, vt = np.linalg.svd(BF, full_matrices=True)
        rank = int(np.sum(sv > 1e-10 * max(float(sv[0]) if sv.size else 0.0, 1e-300)))
        N = vt[rank:].T  # directions of z that leave the held joints as they are
        if N.shape[1] and R.size:
            w, *_ = np.linalg.lstsq(self.B[R] @ N, d[R] - self.B[R] @ z, rcond=None)
            z = z + N @ w
        return self.q(z)

    def _offsets(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        qq = self._check_last(q, self.model.nq, "q")
        if self.is_vector_space:
            return qq - self.q0
        flat = qq.reshape(-1, self.model.nq)
        out = np.array([pin.difference(self.model, self.q0, x) for x in flat])
        return out.reshape((*qq.shape[:-1], self.model.nv))

    @staticmethod
    def _check_last(x: np.ndarray | Sequence[float], n: int, name: str) -> np.ndarray:
        arr = check_finite(name, x)
        if arr.ndim == 0 or arr.shape[-1] != n:
            raise ConfigurationError(f"{name} has shape {arr.shape}; expected (..., {n})")
        return arr

    def _q_index_of_v(self, iv: int) -> int:
        """The q index of velocity index iv, for a joint with n_q = n_v (q and v index alike)."""
        model = self.model
        for j in range(1, model.njoints):
            lo = int(model.idx_vs[j])
            if lo <= iv < lo + int(model.nvs[j]):
                if model.nqs[j] != model.nvs[j]:
                    raise ConfigurationError(f"joint {model.names[j]!r} has n_q != n_v; q and v do not index alike")
                return int(model.idx_qs[j]) + (iv - lo)
        raise ConfigurationError(f"velocity index {iv} is outside the model (n_v = {model.nv})")

    def _check_fixed_within_limits(self, q0: np.ndarray, B: np.ndarray, locked: Sequence[str]) -> None:
        """Raise if a joint the map fixes (a zero row of B) lies outside its position limits."""
        model = self.model
        lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
        bad: list[tuple[str, int]] = []
        for j in range(1, model.njoints):
            if model.nqs[j] != 1 or model.nvs[j] != 1 or np.any(B[model.idx_vs[j]] != 0.0):
                continue
            iq = int(model.idx_qs[j])
            if q0[iq] < lo[iq] - 1e-9 or q0[iq] > hi[iq] + 1e-9:
                bad.append((str(model.names[j]), iq))
        if bad:
            names, idx = [n for n, _ in bad], [i for _, i in bad]
            context = f"locking {', '.join(locked)} puts joints outside their limits"
            raise NotWithinJointLimits(names, q0[idx], lo[idx], hi[idx], context=context)

    def __repr__(self) -> str:
        parts = [
            f"n_q={self.model.nq}",
            f"n_v={self.model.nv}",
            f"n_z={self.n_independent}",
            f"independent=[{', '.join(self.independent)}]",
        ]
        if self.couplings:
            parts.append(
                "couplings=["
                + ", ".join(f"{c.follower} = {c.offset:.6g} + {c.multiplier:.6g} {c.leader}" for c in self.couplings)
                + "]"
            )
        if self.constraints:
            parts.append(f"constraints=[{', '.join(self.constraints)}]")
        if self.locks:
            parts.append("locked=[" + ", ".join(f"{n} = {v:.6g}" for n, v in self.locks) + "]")
        if self.synergies is not None:
            parts.append(f"synergies={self.synergies.shape[1]}")
        return "CouplingMap(" + ", ".join(parts) + ")"
