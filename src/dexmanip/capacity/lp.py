"""The four directional capacities of a placed grasp, each an exact linear programme (HiGHS).

Conventions: SI units, world axes, wrenches [f; m] and twists [v; w] at the reference point A (the
object's CoM unless the grasp says otherwise), r_i = p_i - p_A from A to contact i, n_i the object's outward
normal at contact i, J_i the ``LOCAL_WORLD_ALIGNED`` Jacobian (6, n_z) of contact point i welded to its link,
in the hand's independent coordinates z (J_z = J B, :meth:`~dexmanip.grasp.PlacedGrasp.contact_jacobians`).
Joint limits are those of :mod:`dexmanip.capacity.limits`: lower <= tau_z <= upper, |B z_dot| <= v.

**Contact wrenches as generators** g >= 0 (:mod:`dexmanip.capacity.generators`): the friction pyramid's
edges (hard finger), plus two torsion generators (soft finger), or +-e_1 .. +-e_6 (complete). Generator g
applies the force f_g, the moment r_g x f_g + c_g at A (c_g its couple) and needs the joint torques
tau_g = J_iv^T f_g + J_iw^T c_g [N m per unit].

**Force capacity** along a unit d [N] (internal forces free, zero moment at A)::

    max a  s.t.  sum_g lambda_g f_g = a d,  sum_g lambda_g (r_g x f_g + c_g) = 0,
                 lower <= sum_g lambda_g tau_g <= upper,  lambda >= 0, a >= 0.

**Moment capacity** about a unit k [N m]: the same with sum_g lambda_g f_g = 0 and the moment a k.

**Velocity capacity** along d [m/s] (pure translation u = [b d; 0], the contacts held)::

    max b  s.t.  A z_dot = S u,  -v <= B z_dot <= v,  b >= 0,

with A = H J and S = H G the contact model's constraint rows (:func:`~dexmanip.manipulability.assembly.
metric_constraints`: hard finger 3 rows per contact, soft finger 4, complete 6). **Angular velocity
capacity** about k [rad/s]: u = [0; b k], pure rotation about A.

The four programmes are independent; they are solved as one block-diagonal LP (maximising the sum of the
four values gives each its own maximum) with one HiGHS call (:func:`~dexmanip.capacity.highs.solve_lp`),
and again one by one only when one of them is unbounded. The limiting joints are the active limits (at
their bound at the optimum) of the coordinates a contact loads, strongest first by their dual value
d capacity / d limit (an LP with several optimal dual solutions shows one of them: a limit can be active
with a zero dual value).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.linalg import block_diag
from scipy.optimize import OptimizeResult

from ..directions import normalize_directions
from ..errors import ConfigurationError
from ..vocabulary import Capacity, ContactModel
from .generators import DEFAULT_CONE_EDGES, DEFAULT_FRICTION, DEFAULT_TORSIONAL_FRICTION, ContactBlocks, contact_blocks
from .highs import solve_lp
from .limits import JointLimits, joint_limits

if TYPE_CHECKING:
    from ..grasp import PlacedGrasp

__all__ = [
    "DEFAULT_CONE_EDGES",
    "DEFAULT_FRICTION",
    "DEFAULT_TORSIONAL_FRICTION",
    "CapacityProblem",
    "CapacityValue",
    "GraspCapacity",
    "build_capacity",
    "capacity",
]

_ACTIVE_TOL = 1e-7  # a limit within this (relative) of its bound at the optimum is active


@dataclass(frozen=True)
class CapacityValue:
    """One capacity along one direction, with the solution that reaches it.

    Attributes
    ----------
    kind
        Which capacity (its units: ``kind.units``).
    direction
        The unit direction d (force, velocity) or axis k (torque, angular velocity), world axes, (3,).
    value
        The capacity [N, N m, m/s or rad/s]; inf when no limit bounds it, nan when infeasible.
    status
        ``"optimal"``, ``"unbounded"`` or ``"infeasible"``.
    limiting
        Names of the limits active at the optimum (coordinates for effort, joints for velocity), largest
        dual value first.
    sensitivities
        The dual value d value / d limit of each limiting name [N per N m, N m per N m, m/s per rad/s, ...].
    contact_forces
        Force of each finger on the object at the optimum, world axes, (k, 3) [N]; None for speeds.
    contact_couples
        Couple of each finger on the object (soft finger torsion, complete contact), (k, 3) [N m]; None
        for speeds.
    joint_torques
        tau_z at the optimum, (n_z,) [N m]; None for speeds.
    joint_speeds
        q_dot = B z_dot at the optimum, (n_v,) [rad/s]; None for forces.
    x
        The LP's variables of this capacity (lambda then a, or z_dot then b).
    """

    kind: Capacity
    direction: np.ndarray
    value: float
    status: str
    limiting: tuple[str, ...] = ()
    sensitivities: tuple[float, ...] = ()
    contact_forces: np.ndarray | None = field(default=None, repr=False)
    contact_couples: np.ndarray | None = field(default=None, repr=False)
    joint_torques: np.ndarray | None = field(default=None, repr=False)
    joint_speeds: np.ndarray | None = field(default=None, repr=False)
    x: np.ndarray | None = field(default=None, repr=False)


@dataclass(frozen=True)
class CapacityProblem:
    """The LP data of one placed grasp, built once (:func:`build_capacity`); :meth:`solve` takes directions.

    Attributes
    ----------
    name, model, friction, cone_edges, torsional_friction
        The grasp, its contact model and the friction settings (module notes).
    contact_names
        The contacts, in order.
    p_world_reference
        The reference point A [m], world frame, (3,).
    limits
        The joint limits used.
    forces, moments
        Force f_g [N] and moment at A r_g x f_g + c_g [N m] of each generator, (n_g, 3) each.
    couples
        c_g [N m], (n_g, 3).
    torques
        tau_z of each generator, (n_z, n_g) [N m].
    A, S
        Velocity constraint A z_dot = S u of the contact model, (m, n_z) and (m, 6).
    """

    name: str
    model: ContactModel
    friction: float
    cone_edges: int
    torsional_friction: float
    contact_names: tuple[str, ...]
    p_world_reference: np.ndarray
    limits: JointLimits = field(repr=False)
    forces: np.ndarray = field(repr=False)
    moments: np.ndarray = field(repr=False)
    couples: np.ndarray = field(repr=False)
    torques: np.ndarray = field(repr=False)
    A: np.ndarray = field(repr=False)
    S: np.ndarray = field(repr=False)

    @classmethod
    def from_blocks(
        cls,
        blocks: Sequence[ContactBlocks],
        *,
        name: str,
        contact_names: Sequence[str],
        p_world_reference: np.ndarray,
        limits: JointLimits,
    ) -> CapacityProblem:
        """The problem of the contacts of ``blocks`` (one set of settings), in order; names one per contact."""
        first = blocks[0]
        forces = np.concatenate([b.forces for b in blocks])  # (k, g, 3)
        k, g = forces.shape[:2]
        return cls(
            name=name,
            model=first.model,
            friction=first.friction,
            cone_edges=first.cone_edges,
            torsional_friction=first.torsional_friction,
            contact_names=tuple(contact_names),
            p_world_reference=np.asarray(p_world_reference, dtype=float),
            limits=limits,
            forces=forces.reshape(k * g, 3),
            moments=np.concatenate([b.moments for b in blocks]).reshape(k * g, 3),
            couples=np.concatenate([b.couples for b in blocks]).reshape(k * g, 3),
            torques=np.concatenate([b.torques for b in blocks]).transpose(1, 0, 2).reshape(-1, k * g),
            A=np.concatenate([b.A for b in blocks]).reshape(-1, first.A.shape[2]),
            S=np.concatenate([b.S for b in blocks]).reshape(-1, 6),
        )

    # ------------------------------------------------------------------ the blocks
    @property
    def n_z(self) -> int:
        """Number of independent coordinates."""
        return int(self.torques.shape[0])

    @cached_property
    def _effort_rows(self) -> tuple[np.ndarray, np.ndarray, list[tuple[str, float]]]:
        """Rows (T on upper, -T on lower) <= b of the finite effort limits, and (name, sign) per row."""
        lim = self.limits
        moves = np.any(self.torques != 0.0, axis=1)  # a coordinate no contact force loads never limits
        up = np.flatnonzero(np.isfinite(lim.effort_upper) & moves)
        lo = np.flatnonzero(np.isfinite(lim.effort_lower) & moves)
        rows = np.vstack([self.torques[up], -self.torques[lo]])
        b = np.concatenate([lim.effort_upper[up], -lim.effort_lower[lo]])
        names = [(lim.coordinates[i], 1.0) for i in up] + [(lim.coordinates[i], -1.0) for i in lo]
        return rows, b, names

    @cached_property
    def _speed_rows(self) -> tuple[np.ndarray, np.ndarray, list[tuple[str, float]]]:
        """Rows +-B of the finite joint speed limits that move with z, and (joint, sign) per row."""
        lim = self.limits
        moved = np.any(self.A != 0.0, axis=0)  # coordinates that move a contact; the others stay free
        rows_idx = np.flatnonzero(np.isfinite(lim.velocity) & np.any(lim.B[:, moved] != 0.0, axis=1))
        Bk = lim.B[rows_idx]
        rows = np.vstack([Bk, -Bk])
        b = np.concatenate([lim.velocity[rows_idx], lim.velocity[rows_idx]])
        names = [(lim.joints[i], 1.0) for i in rows_idx] + [(lim.joints[i], -1.0) for i in rows_idx]
        return rows, b, names

    def _block(self, kind: Capacity, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list]:
        """(A_eq, b_eq, A_ub, b_ub, row names) of one capacity; its last variable is the value."""
        if kind.is_static:
            n = self.forces.shape[0]
            eq = np.zeros((6, n + 1))
            eq[:3, :n], eq[3:, :n] = self.forces.T, self.moments.T
            eq[(slice(0, 3) if kind is Capacity.FORCE else slice(3, 6)), n] = -u
            rows, b_ub, names = self._effort_rows
        else:
            n = self.n_z
            eq = np.zeros((self.A.shape[0], n + 1))
            eq[:, :n] = self.A
            eq[:, n] = -(self.S[:, :3] if kind is Capacity.VELOCITY else self.S[:, 3:]) @ u
            rows, b_ub, names = self._speed_rows
        ub = np.zeros((rows.shape[0], n + 1))
        ub[:, :n] = rows
        return eq, np.zeros(eq.shape[0]), ub, b_ub, names

    def _bounds(self, kind: Capacity) -> np.ndarray:
        """(2, n) lower and upper bounds: lambda >= 0 (forces) or z_dot free (speeds), then the value >= 0."""
        n = self.forces.shape[0] if kind.is_static else self.n_z
        out = np.empty((2, n + 1))
        out[0, :n] = 0.0 if kind.is_static else -np.inf
        out[0, n] = 0.0
        out[1] = np.inf
        return out

    # ------------------------------------------------------------------ solving
    def solve(
        self,
        direction: Sequence[float] | np.ndarray,
        axis: Sequence[float] | np.ndarray | None = None,
        kinds: Sequence[Capacity | str] = tuple(Capacity),
    ) -> GraspCapacity:
        """The capacities ``kinds`` along ``direction`` (force, velocity) and about ``axis`` (torque, angular).

        ``axis`` defaults to ``direction``. Both are normalised (world axes); one HiGHS call for all.
        """
        d = normalize_directions(direction)
        k = d if axis is None else normalize_directions(axis)
        wanted = [Capacity.parse(c, "capacity") for c in kinds]
        if not wanted:
            raise ConfigurationError(f"no capacity asked for; expected some of {', '.join(Capacity.choices())}")
        dirs = {c: (k if c.argument == "k" else d) for c in wanted}
        blocks = {c: self._block(c, dirs[c]) for c in wanted}
        res = _solve_blocks([blocks[c] for c in wanted], [self._bounds(c) for c in wanted])
        if res.status == 0:
            xs = _split(res, [blocks[c] for c in wanted])
            values = {c: self._value(c, dirs[c], "optimal", *xs[i], blocks[c]) for i, c in enumerate(wanted)}
        else:  # one of them is unbounded (or infeasible): solve each alone to say which
            values = {}
            for c in wanted:
                one = _solve_blocks([blocks[c]], [self._bounds(c)])
                if one.status == 0:
                    values[c] = self._value(c, dirs[c], "optimal", *_split(one, [blocks[c]])[0], blocks[c])
                else:
                    status = "unbounded" if one.status == 3 else "infeasible"
                    values[c] = CapacityValue(c, dirs[c], math.inf if one.status == 3 else math.nan, status)
        return GraspCapacity(problem=self, values=values, raw=res)

    def _value(
        self, kind: Capacity, u: np.ndarray, status: str, x: np.ndarray, duals: np.ndarray, block: tuple
    ) -> CapacityValue:
        value = float(x[-1]) + 0.0  # never -0.0
        _, _, ub, b_ub, names = block
        slack = b_ub - ub @ x
        active = np.flatnonzero(slack <= _ACTIVE_TOL * np.maximum(1.0, np.abs(b_ub)))
        order = active[np.argsort(duals[active], kind="stable")]  # HiGHS: marginals of <= rows are <= 0
        first = {names[i][0]: i for i in order[::-1]}  # a coordinate held at [0, 0] has both rows active
        keep = [i for i in order if first[names[i][0]] == i]
        limiting = tuple(names[i][0] for i in keep)
        sens = tuple(float(-duals[i]) for i in keep)
        if kind.is_static:
            lam = x[:-1]
            k = len(self.contact_names)  # generators are contact-major, as many per contact
            f = (lam[:, None] * self.forces).reshape(k, -1, 3).sum(axis=1)
            c = (lam[:, None] * self.couples).reshape(k, -1, 3).sum(axis=1)
            return CapacityValue(kind, u, value, status, limiting, sens, f, c, self.torques @ lam, None, x)
        qd = self.limits.B @ x[:-1]
        return CapacityValue(kind, u, value, status, limiting, sens, None, None, None, qd, x)


def _solve_blocks(blocks: list, bounds: list[np.ndarray]) -> OptimizeResult:
    """One LP of independent blocks (block-diagonal rows), maximising the sum of their last variables."""
    eqs, b_eqs, ubs, b_ubs, _ = zip(*blocks, strict=True)
    ends = np.cumsum([eq.shape[1] for eq in eqs])
    c = np.zeros(ends[-1])
    c[ends - 1] = -1.0
    lower, upper = np.concatenate(bounds, axis=1)
    return solve_lp(c, block_diag(*eqs), np.concatenate(b_eqs), block_diag(*ubs), np.concatenate(b_ubs), lower, upper)


def _split(res: OptimizeResult, blocks: list) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each block's variables and the dual values of its inequality rows."""
    duals = np.asarray(res.ineqlin.marginals) if res.ineqlin is not None else np.zeros(0)
    xs = np.split(np.asarray(res.x), np.cumsum([b[0].shape[1] for b in blocks])[:-1])
    return list(zip(xs, np.split(duals, np.cumsum([b[2].shape[0] for b in blocks])[:-1]), strict=True))


@dataclass(frozen=True)
class GraspCapacity:
    """The capacities of a grasp along a direction (:func:`capacity`). Frozen; checks itself.

    Attributes
    ----------
    problem
        The LP data (contact generators, constraints, limits).
    values
        One :class:`CapacityValue` per capacity asked for.
    raw
        The ``scipy.optimize.OptimizeResult`` of the HiGHS call (:func:`~dexmanip.capacity.highs.solve_lp`).
    """

    problem: CapacityProblem
    values: dict[Capacity, CapacityValue]
    raw: OptimizeResult = field(repr=False)

    def __getitem__(self, kind: Capacity | str) -> CapacityValue:
        return self.values[Capacity.parse(kind, "capacity")]

    @property
    def force(self) -> CapacityValue:
        """The force capacity along d [N]."""
        return self[Capacity.FORCE]

    @property
    def torque(self) -> CapacityValue:
        """The moment capacity about k [N m]."""
        return self[Capacity.TORQUE]

    @property
    def velocity(self) -> CapacityValue:
        """The velocity capacity along d [m/s]."""
        return self[Capacity.VELOCITY]

    @property
    def angular_velocity(self) -> CapacityValue:
        """The angular velocity capacity about k [rad/s]."""
        return self[Capacity.ANGULAR_VELOCITY]

    def is_feasible(self, tol: float = 1e-7) -> bool:
        """Whether every optimal solution satisfies its programme within ``tol`` (relative to its scale)."""
        for kind, v in self.values.items():
            if v.status != "optimal" or v.x is None:
                continue
            eq, beq, ub, bub, _ = self.problem._block(kind, v.direction)
            scale = max(1.0, float(np.max(np.abs(v.x))))
            lower = 0.0 if kind.is_static else -np.inf
            if (
                np.max(np.abs(eq @ v.x - beq), initial=0.0) > tol * scale
                or np.max(ub @ v.x - bub, initial=0.0) > tol * scale
                or np.min(v.x[:-1], initial=0.0) < lower - tol * scale
            ):
                return False
        return True

    def __repr__(self) -> str:
        parts = ", ".join(f"{k.value}={v.value:.4g} {k.units}" for k, v in self.values.items())
        return f"GraspCapacity({self.problem.name!r}, model={self.problem.model.value!r}, {parts})"


def build_capacity(
    placed: PlacedGrasp,
    *,
    model: ContactModel | str | None = None,
    friction: float = DEFAULT_FRICTION,
    cone_edges: int = DEFAULT_CONE_EDGES,
    torsional_friction: float = DEFAULT_TORSIONAL_FRICTION,
    limits: JointLimits | None = None,
    tangents_world: np.ndarray | None = None,
) -> CapacityProblem:
    """The LP data of a placed grasp (module notes), for :meth:`CapacityProblem.solve`.

    Parameters
    ----------
    placed
        The grasp at its posture.
    model
        ``hard_finger``, ``soft_finger`` or ``complete``; default: the grasp's own model, or ``hard_finger``
        when it is ``paper`` (the paper's model has no contact forces).
    friction, cone_edges
        Coulomb mu >= 0 and the pyramid's edges (>= 3 when mu > 0); see :mod:`dexmanip.quality`.
    torsional_friction
        gamma >= 0 [m] of the soft finger (torsion per unit normal force).
    limits
        Joint limits (default: :func:`~dexmanip.capacity.limits.joint_limits` of the hand with the grasp
        file's overrides).
    tangents_world
        Optional (k, 3) first tangent of each pyramid (default orientation: :mod:`dexmanip.quality`).

    Raises
    ------
    ConfigurationError
        The paper model asked for explicitly, or bad friction settings.
    """
    chosen = ContactModel.parse(model if model is not None else placed.model, "contact model")
    if chosen is ContactModel.PAPER:
        if model is not None:
            raise ConfigurationError(
                "capacities need a contact model with contact forces: hard_finger, soft_finger or complete "
                "(the paper's model welds the object to every fingertip and has no friction)"
            )
        chosen = ContactModel.HARD_FINGER
    p_ref = placed.p_world_reference()
    blocks = contact_blocks(
        placed.contact_jacobians(),
        placed.p_world_contacts,
        placed.normals_world,
        p_ref,
        model=chosen,
        friction=friction,
        cone_edges=cone_edges,
        torsional_friction=torsional_friction,
        tangents_world=tangents_world,
    )
    return CapacityProblem.from_blocks(
        [blocks],
        name=placed.name,
        contact_names=tuple(c.name for c in placed.contacts),
        p_world_reference=p_ref,
        limits=joint_limits(placed.hand, placed.grasp.limits) if limits is None else limits,
    )


def capacity(
    grasp: Any,
    direction: Sequence[float] | np.ndarray,
    *,
    axis: Sequence[float] | np.ndarray | None = None,
    model: ContactModel | str | None = None,
    friction: float = DEFAULT_FRICTION,
    cone_edges: int = DEFAULT_CONE_EDGES,
    torsional_friction: float = DEFAULT_TORSIONAL_FRICTION,
    tangents_world: np.ndarray | None = None,
) -> GraspCapacity:
    """The force, moment, velocity and angular velocity capacities of a grasp along ``direction``.

    ``grasp``: a :class:`~dexmanip.grasp.Grasp` (placed here) or :class:`~dexmanip.grasp.PlacedGrasp`;
    ``axis`` (default ``direction``) is k of the moment and angular capacities. The other arguments are
    those of :func:`build_capacity`. Values in [N], [N m], [m/s], [rad/s]; see the module notes.
    """
    from ..grasp import Grasp, place

    placed = place(grasp) if isinstance(grasp, Grasp) else grasp
    problem = build_capacity(
        placed,
        model=model,
        friction=friction,
        cone_edges=cone_edges,
        torsional_friction=torsional_friction,
        tangents_world=tangents_world,
    )
    return problem.solve(direction, axis)
