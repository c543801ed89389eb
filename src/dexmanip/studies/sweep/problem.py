"""A sweep, built: the base grasp and the candidate points of each contact on the object's surface.

A :class:`Region` is a patch of directions seen from the object's CoM, in the *object frame*:
d(az, el) = (cos el cos az, cos el sin az, sin el), and the candidate point is where the ray from the CoM
along d leaves the surface (sphere: R d; box and cylinder: the first face hit). ``grid = (n_az, n_el)``
takes evenly spaced angles, both ends included (n = 1 takes the middle of the range; a full azimuth
circle leaves out its duplicate end); ``samples = n`` draws n seeded random directions, uniform in solid
angle on the patch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...collision import PENETRATION_TOLERANCE
from ...directions import direction
from ...errors import ConfigurationError
from ...grasp import Grasp, _GraspParts
from ...objects import GraspedObject
from ...vocabulary import Coupling, Metric

#: Default budget of candidates of a sweep (raised by the caller, never by a file).
MAX_CANDIDATES = 2_000_000


# ---------------------------------------------------------------------- candidates
@dataclass(frozen=True)
class Region:
    """A patch of directions from the object's CoM (object frame, degrees) and how to sample it.

    Exactly one of ``grid`` (n_azimuth, n_elevation) and ``samples`` is given.
    """

    azimuth_deg: tuple[float, float]
    elevation_deg: tuple[float, float]
    grid: tuple[int, int] | None = None
    samples: int | None = None

    @property
    def count(self) -> int:
        """How many candidate points the region gives (a Python int: no overflow)."""
        return math.prod(self.grid) if self.grid is not None else int(self.samples or 0)


def surface_points(obj: GraspedObject, azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Object-frame points [m] where rays from the CoM along d(az, el) leave the surface, shape (..., 3).

    d = (cos el cos az, cos el sin az, sin el), angles [rad] in the object frame. Sphere: R d; box: the
    first face hit, t = min_i (size_i / 2) / |d_i|; cylinder (axis z): t = min(R / |d_xy|, (L / 2) / |d_z|).
    """
    az, el = np.broadcast_arrays(np.asarray(azimuth, float), np.asarray(elevation, float))
    d = direction(el, az)  # p(alpha = el, beta = az)
    with np.errstate(divide="ignore"):
        if obj.shape == "sphere":
            t = np.full(az.shape, obj.radius)
        elif obj.shape == "box":
            size = np.asarray(obj.size, dtype=float)
            t = np.min((size / 2.0) / np.abs(d), axis=-1)
        else:
            t = np.minimum(obj.radius / np.linalg.norm(d[..., :2], axis=-1), (obj.length / 2.0) / np.abs(d[..., 2]))
    return d * t[..., None]


def sample_region(region: Region, rng: np.random.Generator) -> np.ndarray:
    """(azimuth, elevation) pairs [deg] of a region's candidates, shape (n, 2) (grid or seeded random)."""
    a0, a1 = region.azimuth_deg
    e0, e1 = region.elevation_deg
    if region.grid is not None:
        na, ne = region.grid
        full = a1 - a0 >= 360.0 - 1e-9
        az = np.array([(a0 + a1) / 2]) if na == 1 else np.linspace(a0, a1, na, endpoint=not full)
        el = np.array([(e0 + e1) / 2]) if ne == 1 else np.linspace(e0, e1, ne)
        A, E = np.meshgrid(az, el, indexing="ij")
        return np.stack([A.ravel(), E.ravel()], axis=1)
    n = int(region.samples or 0)
    az = rng.uniform(a0, a1, n)
    s = rng.uniform(np.sin(np.radians(e0)), np.sin(np.radians(e1)), n)
    return np.stack([az, np.degrees(np.arcsin(s))], axis=1)


# ---------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class SweepProblem(_GraspParts):
    """A sweep, built: the base grasp, candidate points per contact, what to rank by.

    Build one with :func:`sweep_problem` (or read a sweep file with :func:`dexmanip.io.sweeps.load_sweep`);
    solve it with :func:`solve_sweep`.

    Attributes
    ----------
    name
        Sweep name (prefix of the top-k grasp names).
    base
        The base grasp (hand, object, contacts, model, tolerances).
    candidates
        Per contact of the base, candidate points in the object frame [m], shape (n_i, 3).
    angles_deg
        Per contact, (azimuth, elevation) [deg] of each candidate (NaN for a fixed contact), (n_i, 2).
    metric
        The metric ranked by.
    task_directions
        Unit task directions (m, 3), world frame, or None.
    q_start
        Where each IK starts, shape (n_q,).
    coupling
        ``pure`` or ``free`` (standard contact models).
    inputs
        The files it was read from (sweep, base grasp, hand model): outputs never go over them.
    """

    name: str
    base: Grasp
    candidates: tuple[np.ndarray, ...]
    angles_deg: tuple[np.ndarray, ...]
    metric: Metric = Metric.VELOCITY
    task_directions: np.ndarray | None = None
    q_start: np.ndarray = field(default_factory=lambda: np.zeros(0))
    seed: int = 0
    top_k: int = 5
    ik_restarts: int = 4
    penetration_tolerance: float = PENETRATION_TOLERANCE
    coupling: Coupling = Coupling.PURE
    source: str = ""
    inputs: tuple[str, ...] = ()

    @property
    def _described(self) -> Grasp:
        return self.base

    @property
    def n_candidates(self) -> int:
        """Number of contact-set candidates: the product of the per-contact counts."""
        return math.prod(len(c) for c in self.candidates)


def sweep_problem(
    base: Grasp,
    regions: dict[str, Region],
    *,
    name: str = "sweep",
    metric: Metric | str = Metric.VELOCITY,
    task_directions: np.ndarray | None = None,
    seed: int = 0,
    top_k: int = 5,
    ik_restarts: int = 4,
    penetration_tolerance: float = PENETRATION_TOLERANCE,
    coupling: Coupling | str = Coupling.PURE,
    max_candidates: int = MAX_CANDIDATES,
    source: str = "",
    inputs: Sequence[str] = (),
) -> SweepProblem:
    """Build a sweep: sample each region (seeded), place the candidate points on the object's surface.

    The candidate count is checked against ``max_candidates`` before anything is sampled.

    Raises
    ------
    ConfigurationError
        An unknown contact in ``regions``, or more candidates than ``max_candidates``.
    """
    names = [c.name for c in base.contacts]
    unknown = sorted(set(regions) - set(names))
    if unknown:
        raise ConfigurationError(
            f"regions.{unknown[0]}: the base grasp has no contact {unknown[0]!r}; contacts: {names}"
        )
    total = math.prod(r.count for r in regions.values())
    if total > max_candidates:
        raise ConfigurationError(
            f"{total} candidates exceed the budget of {max_candidates}; shrink the regions or raise --max-candidates"
        )
    rng = np.random.default_rng(seed)
    candidates, angles = [], []
    for c in base.contacts:
        region = regions.get(c.name)
        if region is None:
            candidates.append(np.asarray(c.p_object, float).reshape(1, 3))
            angles.append(np.full((1, 2), np.nan))
            continue
        ang = sample_region(region, rng)
        candidates.append(surface_points(base.obj, np.radians(ang[:, 0]), np.radians(ang[:, 1])))
        angles.append(ang)
    q_start = np.array(next(q for q in (base.ik_start, base.q, base.hand.neutral()) if q is not None))
    dirs = None if task_directions is None else np.atleast_2d(np.asarray(task_directions, dtype=float))
    return SweepProblem(
        name=name,
        base=base,
        candidates=tuple(candidates),
        angles_deg=tuple(angles),
        metric=Metric.parse(metric, "metric"),  # type: ignore[arg-type]
        task_directions=dirs,
        q_start=q_start,
        seed=seed,
        top_k=top_k,
        ik_restarts=ik_restarts,
        penetration_tolerance=penetration_tolerance,
        coupling=Coupling.parse(coupling, "coupling"),  # type: ignore[arg-type]
        source=source,
        inputs=tuple(inputs),
    )
