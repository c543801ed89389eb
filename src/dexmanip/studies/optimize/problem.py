"""The optimisation problem of Problem 2, built (nothing solved): constraints, search settings, the problem.

:func:`optimization_problem` checks and normalises what :func:`~dexmanip.studies.optimize.optimize` solves: the
base grasp, the metric M and the task directions p_j (unit, world frame), the objective F (``min`` or ``mean``
of M(p_j)), one region per contact, the :class:`Constraints` and the :class:`SearchSettings`. The length L of
``OptimizationProblem.torque_length`` (``Constraints.torque_length``, else :func:`characteristic_length`)
divides the torques of the wrenches and the lengths in the local solve's constraints.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ConfigurationError, UnknownChoice
from ...grasp import Grasp, _GraspParts
from ...objects import GraspedObject
from ...vocabulary import Coupling, Metric
from ..sweep import Region
from .path import PathTask, Placement

__all__ = [
    "OBJECTIVES",
    "STABILITY",
    "Constraints",
    "OptimizationProblem",
    "SearchSettings",
    "characteristic_length",
    "optimization_problem",
]

#: Stability choices: force closure with epsilon > min_quality, or no stability constraint.
STABILITY = ("force_closure", "none")
#: Objective choices over the task directions.
OBJECTIVES = ("min", "mean")
_WHOLE_SURFACE = Region(azimuth_deg=(-180.0, 180.0), elevation_deg=(-90.0, 90.0))


@dataclass(frozen=True)
class Constraints:
    """The constraints of an optimisation (see :mod:`dexmanip.studies.optimize`).

    Attributes
    ----------
    stability
        ``"force_closure"`` (epsilon > ``min_quality``) or ``"none"``.
    friction
        Coulomb coefficient mu >= 0 of the friction pyramids.
    min_quality
        Lower bound on epsilon (dimensionless: per unit total normal force, torques divided by
        ``torque_length``).
    finger_collisions
        Keep the link centre lines of different fingers 2 ``link_radius`` apart.
    penetration_tolerance
        Deepest accepted link centre line inside the object [m].
    link_radius
        Radius of every link for the finger-finger distances [m].
    cone_edges
        Edges of each friction pyramid (an inner approximation of the cone: epsilon depends on it).
    torque_length
        L [m] dividing the torques in the wrenches; None: the object's characteristic length
        (:func:`characteristic_length`).
    """

    stability: str = "force_closure"
    friction: float = 0.5
    min_quality: float = 0.0
    finger_collisions: bool = True
    penetration_tolerance: float = 0.0
    link_radius: float = 0.0025
    cone_edges: int = 8
    torque_length: float | None = None

    def __post_init__(self) -> None:
        if self.stability not in STABILITY:
            raise UnknownChoice("stability", self.stability, list(STABILITY))
        for name, low in (("friction", 0.0), ("penetration_tolerance", 0.0), ("link_radius", 0.0)):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= low):
                raise ConfigurationError(f"constraints.{name} must be a finite number >= {low}, got {value!r}")
        if not math.isfinite(float(self.min_quality)):
            raise ConfigurationError(f"constraints.min_quality must be finite, got {self.min_quality!r}")
        if isinstance(self.cone_edges, bool) or int(self.cone_edges) != self.cone_edges or self.cone_edges < 3:
            raise ConfigurationError(f"cone_edges must be an integer >= 3, got {self.cone_edges!r}")
        if self.torque_length is not None and not (math.isfinite(self.torque_length) and self.torque_length > 0):
            raise ConfigurationError(f"constraints.torque_length must be > 0 [m], got {self.torque_length!r}")

    @property
    def stable(self) -> bool:
        """True when force closure is required."""
        return self.stability == "force_closure"

    def describe(self, length: float, geometry: bool = False) -> str:
        """One line naming every constraint.

        ``length``: the torque length used [m]; ``geometry``: the hand has collision geometry, which then
        replaces the centre lines and the link radius.
        """
        tol = f"{self.penetration_tolerance * 1e3:.3f} mm"
        parts = ["contacts on the surface", "joint limits"]
        if geometry:
            parts.append(
                f"collision geometry at most {tol} inside the object (every shape; a touching tip tangent, "
                "a point tip's last link leaving it outwards)"
            )
            if self.finger_collisions:
                parts.append("fingers' collision geometry apart")
        else:
            parts.append(f"link centre lines at most {tol} inside the object")
            if self.finger_collisions:
                parts.append(f"fingers apart (centre lines, link radius {self.link_radius * 1e3:.2f} mm)")
        if self.stable:
            parts.append(
                f"force closure with epsilon > {self.min_quality:g} (mu {self.friction:g}, {self.cone_edges} cone "
                f"edges, torques / {length * 1e3:.1f} mm)"
            )
        return "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data."""
        return {
            "stability": self.stability,
            "friction": float(self.friction),
            "min_quality": float(self.min_quality),
            "finger_collisions": bool(self.finger_collisions),
            "penetration_tolerance": float(self.penetration_tolerance),
            "link_radius": float(self.link_radius),
            "cone_edges": int(self.cone_edges),
            "torque_length": None if self.torque_length is None else float(self.torque_length),
        }


@dataclass(frozen=True)
class SearchSettings:
    """How the optimum is searched for (see :mod:`dexmanip.studies.optimize`).

    Attributes
    ----------
    seed
        Seeds the coarse samples and the IK restarts: same seed, same numbers.
    starts
        Local solves started from the coarse sampling (the base grasp is one more).
    samples_per_contact
        Coarse sampling density: seeded random points per contact (regions without their own grid or samples).
    ik_restarts
        Seeded random IK restarts of the coarse stage after the first start fails.
    ik_seeds
        Coarse sweeps, each from its own IK start posture (the base grasp's, then seeded random postures
        within the limits) and with its own samples: IK finds the branch nearest its start, so several
        starts reach several branches (a finger reaching over or under the object).
    manifold_samples
        Per finger group, seeded random postures within the limits whose contact points lie near the surface,
        projected onto it by a short IK: samples of the contact manifold in joint space, every IK branch
        included (the sweep's IK finds the branch nearest its one start).
    recombinations
        Second-round starts made by recombining the first round's optima finger group by finger group.
    max_iterations
        Iterations of each local solve.
    ftol
        The local solver's tolerance on the (normalised) objective.
    min_separation_deg
        Two candidates whose contacts are all closer than this (angle seen from the CoM) [deg] are near.
    max_checks
        The most coarse candidates checked for finger collisions and stability when choosing starts.
    method
        ``"SLSQP"`` (default) or ``"trust-constr"`` (scipy).
    max_candidates
        Budget of coarse combinations (the product of the per-contact counts).
    """

    seed: int = 0
    starts: int = 12
    samples_per_contact: int = 32
    ik_restarts: int = 0
    ik_seeds: int = 1
    manifold_samples: int = 48
    recombinations: int = 4
    max_iterations: int = 200
    ftol: float = 1e-10
    min_separation_deg: float = 20.0
    max_checks: int = 400
    method: str = "SLSQP"
    max_candidates: int = 2_000_000

    def __post_init__(self) -> None:
        for name, low in (
            ("seed", 0),
            ("starts", 0),
            ("samples_per_contact", 1),
            ("ik_restarts", 0),
            ("ik_seeds", 1),
            ("manifold_samples", 0),
            ("recombinations", 0),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < low:
                raise ConfigurationError(f"{name} must be an integer >= {low}, got {value!r}")
        if self.max_iterations < 1 or self.max_checks < 1 or self.max_candidates < 1:
            raise ConfigurationError("max_iterations, max_checks and max_candidates must be >= 1")
        if not (self.ftol > 0 and math.isfinite(self.ftol)):
            raise ConfigurationError(f"ftol must be > 0, got {self.ftol!r}")
        if not (0.0 <= self.min_separation_deg <= 180.0):
            raise ConfigurationError(f"min_separation_deg must be in [0, 180], got {self.min_separation_deg!r}")
        if self.method not in ("SLSQP", "trust-constr"):
            raise ConfigurationError(f"method {self.method!r} unknown; expected SLSQP or trust-constr")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data."""
        return {
            "seed": int(self.seed),
            "starts": int(self.starts),
            "samples_per_contact": int(self.samples_per_contact),
            "ik_restarts": int(self.ik_restarts),
            "ik_seeds": int(self.ik_seeds),
            "manifold_samples": int(self.manifold_samples),
            "recombinations": int(self.recombinations),
            "max_iterations": int(self.max_iterations),
            "ftol": float(self.ftol),
            "min_separation_deg": float(self.min_separation_deg),
            "max_checks": int(self.max_checks),
            "method": self.method,
        }


def characteristic_length(obj: GraspedObject) -> float:
    """L [m]: the radius of a sphere or cylinder, half the longest edge of a box (torques / L, scaling).

    Not :attr:`dexmanip.objects.GraspedObject.characteristic_length`, which takes half a box's diagonal.
    """
    if obj.shape == "box":
        assert obj.size is not None
        return float(np.max(obj.size)) / 2.0
    return float(obj.radius)


@dataclass(frozen=True)
class OptimizationProblem(_GraspParts):
    """An optimisation, built: what to maximise, over which contacts, under which constraints.

    Build one with :func:`optimization_problem` (or read an optimisation file with
    :func:`dexmanip.io.optimizations.load_optimization`); solve it with :func:`optimize`.

    Attributes
    ----------
    name
        Name of the optimisation (the best grasp is called ``<name>_best``).
    base
        The base grasp: hand, object, contact links (and offsets), contact model, reference point, tolerances;
        its joints (or its IK) start one local solve and every coarse IK.
    metric
        The metric maximised.
    directions
        Unit task directions p_j (m, 3), world frame.
    objective
        ``"min"`` or ``"mean"`` over the directions.
    regions
        Per contact name, the patch its point may lie in (every contact has one; the whole surface by default).
    constraints, search
        Constraints and search settings.
    coupling
        ``pure`` or ``free`` (standard contact models).
    source
        The file it was read from, if any.
    trajectory
        The object's known path (:class:`~.path.PathTask`): each start grasp is judged by following it, and
        ``directions`` are then its tangents t_k, one per waypoint. None: a single instant.
    placement
        Bounds of the workpiece's placement relative to the palm (:class:`~.path.Placement`), None: fixed.
    """

    name: str
    base: Grasp
    metric: Metric
    directions: np.ndarray
    objective: str
    regions: Mapping[str, Region]
    constraints: Constraints
    search: SearchSettings
    coupling: Coupling = Coupling.PURE
    source: str = ""
    inputs: tuple[str, ...] = ()  # the files it was read from: outputs never go over them
    trajectory: PathTask | None = None
    placement: Placement | None = None

    @property
    def _described(self) -> Grasp:
        return self.base

    @property
    def torque_length(self) -> float:
        """L [m] dividing the torques of the wrenches (the constraint's, or the object's length)."""
        t = self.constraints.torque_length
        return characteristic_length(self.obj) if t is None else float(t)

    def describe_objective(self) -> str:
        """E.g. ``min over 3 directions of M_v(p)``."""
        sym = f"{self.metric.symbol}({self.metric.argument})"
        if self.trajectory is not None:
            return f"{self.trajectory.objective} over {len(self.trajectory)} waypoints of {self.metric.symbol}(t_k)"
        if len(self.directions) == 1:
            d = self.directions[0]
            return f"{sym} along [{' '.join(f'{x:+.3f}' for x in d)}]"
        return f"{self.objective} over {len(self.directions)} directions of {sym}"


def optimization_problem(
    base: Grasp,
    task_directions: np.ndarray | Sequence[float] | Sequence[Sequence[float]] | None,
    *,
    metric: Metric | str = Metric.VELOCITY,
    objective: str = "min",
    regions: Mapping[str, Region] | None = None,
    constraints: Constraints | None = None,
    search: SearchSettings | None = None,
    coupling: Coupling | str = Coupling.PURE,
    name: str = "optimization",
    source: str = "",
    inputs: Sequence[str] = (),
    trajectory: PathTask | None = None,
    placement: Placement | None = None,
) -> OptimizationProblem:
    """Build an optimisation problem (nothing is solved).

    Parameters
    ----------
    base
        The base grasp (its contacts' points are only the base's; every contact's point is optimised).
    task_directions
        One direction (3,) or several (m, 3), world frame (normalised here); None with ``trajectory``
        (its tangents t_k are the directions then; give None).
    metric, objective, regions, constraints, search, coupling, name, source
        See :class:`OptimizationProblem`. ``regions`` omitted for a contact: the whole surface.
    trajectory, placement
        See :class:`OptimizationProblem`.

    Raises
    ------
    ConfigurationError
        A region for an unknown contact, two contacts on one link, a hand with n_q != n_v, bad settings.
    """
    from ...directions import normalize_directions

    hand = base.hand
    if hand.nq != hand.nv:
        raise ConfigurationError(f"optimize needs n_q == n_v (revolute/prismatic joints); {hand.source} has not")
    names = [c.name for c in base.contacts]
    regions = dict(regions or {})
    unknown = sorted(set(regions) - set(names))
    if unknown:
        raise ConfigurationError(
            f"regions.{unknown[0]}: the base grasp has no contact {unknown[0]!r}; contacts: {names}"
        )
    links = [c.link for c in base.contacts]
    if len(set(links)) != len(links):
        raise ConfigurationError(f"two contacts on one link ({links}): each contact needs its own link")
    if objective not in OBJECTIVES:
        raise UnknownChoice("objective", objective, list(OBJECTIVES))
    if trajectory is not None:
        if task_directions is not None:
            raise ConfigurationError("give a trajectory or task directions, not both")
        if Metric.parse(metric, "metric") is Metric.ANGULAR:
            raise ConfigurationError("a trajectory optimisation follows the CoM's motion: metric velocity or force")
        task_directions = trajectory.tangents()
    elif placement is not None:
        raise ConfigurationError("a workpiece placement needs a trajectory (not supported for task directions yet)")
    if task_directions is None:
        raise ConfigurationError("give at least one task direction [x, y, z] (or a trajectory)")
    dirs = normalize_directions(np.atleast_2d(np.asarray(task_directions, dtype=float)))
    if dirs.ndim != 2 or dirs.shape[0] == 0:
        raise ConfigurationError("give at least one task direction [x, y, z]")
    full = {c.name: regions.get(c.name, _WHOLE_SURFACE) for c in base.contacts}
    return OptimizationProblem(
        name=name,
        base=base,
        metric=Metric.parse(metric, "metric"),  # type: ignore[arg-type]
        directions=dirs,
        objective=objective,
        regions=full,
        constraints=constraints or Constraints(),
        search=search or SearchSettings(),
        coupling=Coupling.parse(coupling, "coupling"),  # type: ignore[arg-type]
        source=source,
        inputs=tuple(inputs),
        trajectory=trajectory,
        placement=placement,
    )
