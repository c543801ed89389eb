"""Capacity polytopes: every resultant force (or translation speed) a grasp can reach, as a convex polytope.

The force capacity F(d) along a unit d (:mod:`dexmanip.capacity.lp`) is the radial function of the polytope
of achievable resultant forces at zero moment about the reference point A::

    P_f = { f = sum_g lambda_g f_g : sum_g lambda_g (r_g x f_g + c_g) = 0,
            lower <= sum_g lambda_g tau_g <= upper, lambda >= 0 }     [N],

F(d) = max { a >= 0 : a d in P_f } (the distance from the origin to P_f's boundary along d). Likewise the
velocity capacity V(d) is the radial function of P_v, the translation velocities v of the object (u = [v; 0]
at A) the joint speed limits allow with the contacts held [m/s]. Both contain the origin (zero force, zero
speed are feasible) and are convex (projections of the LP's feasible set).

**Inner approximation.** :func:`capacity_polytope` solves F(d_i) along n well-spread directions d_i (a
Fibonacci lattice, :func:`~dexmanip.directions.fibonacci_directions`, both poles included) and returns
P_n = conv { F(d_i) d_i } with its triangles (``scipy.spatial.ConvexHull``). Each point F(d_i) d_i lies on
P's boundary, so P_n is inside P: its radial function rho_n(d) <= F(d), with equality at the d_i. How far
inside is measured along extra, seeded random directions e_j (not in the lattice)::

    gap = max_j (1 - rho_n(e_j) / F(e_j))        (0: exact along every e_j),

and stated in the result (:attr:`CapacityPolytope.gap`). A vertex of P that falls between lattice directions
is cut off; more directions shrink the gap.

The LPs are those of :class:`~dexmanip.capacity.lp.CapacityProblem`, built once per grasp
(:func:`~dexmanip.capacity.lp.build_capacity`) and solved :data:`DIRECTIONS_PER_CALL` directions per HiGHS
call as one block-diagonal LP (maximising the sum of the values gives each its own maximum, as
:meth:`~dexmanip.capacity.lp.CapacityProblem.solve` does for the four capacities); a block whose LP is
unbounded is solved again one direction at a time to find which.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..directions import fibonacci_directions, normalize_directions
from ..errors import ConfigurationError
from ..vocabulary import Capacity
from .lp import CapacityProblem, _solve_blocks

__all__ = [
    "DEFAULT_POLYTOPE_DIRECTIONS",
    "DEFAULT_TEST_DIRECTIONS",
    "DIRECTIONS_PER_CALL",
    "CapacityPolytope",
    "capacity_polytope",
]

#: Directions of the Fibonacci lattice whose radial points span the polytope.
DEFAULT_POLYTOPE_DIRECTIONS = 200
#: Random directions along which the inner approximation's gap is measured.
DEFAULT_TEST_DIRECTIONS = 64
#: Directions solved per HiGHS call (one block-diagonal LP): the dense LP grows as its square, so 200 in one
#: call is slower than 13 calls of 16 (S1: 1.8 s against 0.1 s).
DIRECTIONS_PER_CALL = 16


@dataclass(frozen=True)
class CapacityPolytope:
    """The capacity polytope P_n of a grasp: conv of the radial points F(d_i) d_i (module notes). Frozen.

    All vectors are in world axes, about the reference point A (``p_world_reference``): a point x of the
    polytope is the resultant force [N] (``kind`` force) or the translation velocity [m/s] (velocity) x.

    Attributes
    ----------
    kind
        The capacity (``kind.units``: N for force, m/s for velocity, N m and rad/s for the others).
    p_world_reference
        The reference point A [m], world frame, (3,).
    directions
        The unit directions d_i, (n, 3); d_0 = +z and d_{n-1} = -z for the default lattice.
    radii
        F(d_i), the exact capacity along each d_i [N or m/s], (n,); inf where unbounded.
    vertices
        The polytope's vertices, (m, 3) [N or m/s]: the radial points F(d_i) d_i on its hull (a radial point
        inside a facet of the others is not a vertex). Empty unless ``status`` is ``"bounded"``.
    triangles
        The hull's triangles, indices into ``vertices``, (t, 3), counter-clockwise seen from outside.
    gap
        The inner approximation's measured gap, max_j (1 - rho_n(e_j) / F(e_j)) over ``test_directions``
        (dimensionless, >= 0; NaN unless bounded). Along every e_j, rho_n >= (1 - gap) F.
    test_directions
        The seeded random unit directions e_j of the gap, (n_test, 3).
    test_radii
        F(e_j) [N or m/s], (n_test,).
    status
        ``"bounded"``; ``"unbounded"`` (some F(d_i) = inf: a joint without a limit; nothing to draw); or
        ``"flat"`` (the points span less than 3-D: no hull, nothing to draw).
    seconds
        Wall-clock time of the LPs and the hull [s].
    problem
        The LP data (:class:`~dexmanip.capacity.lp.CapacityProblem`).
    """

    kind: Capacity
    p_world_reference: np.ndarray
    directions: np.ndarray = field(repr=False)
    radii: np.ndarray = field(repr=False)
    vertices: np.ndarray = field(repr=False)
    triangles: np.ndarray = field(repr=False)
    gap: float
    test_directions: np.ndarray = field(repr=False)
    test_radii: np.ndarray = field(repr=False)
    status: str
    seconds: float
    problem: CapacityProblem = field(repr=False)

    @property
    def units(self) -> str:
        """Units of the polytope's coordinates: N (force), m/s (velocity)."""
        return self.kind.units

    @property
    def is_bounded(self) -> bool:
        """Whether every F(d_i) is finite and the points span 3-D (a hull exists)."""
        return self.status == "bounded"

    @property
    def points(self) -> np.ndarray:
        """The radial points F(d_i) d_i, (n, 3) [N or m/s] (inf along unbounded directions)."""
        return self.radii[:, None] * self.directions

    def radial(self, directions: Sequence[float] | np.ndarray) -> np.ndarray:
        """rho_n(d) = max { t >= 0 : t d in P_n } of the hull along unit ``directions`` (..., 3) [N or m/s].

        With the hull's facets n_k . x <= h_k (n_k unit, outward): rho_n(d) = min over n_k . d > 0 of
        h_k / (n_k . d). NaN unless bounded.
        """
        d = normalize_directions(directions)
        if not self.is_bounded:
            return np.full(d.shape[:-1], math.nan)
        return _radial(self.vertices, self.triangles, d)

    def along(self, direction: Sequence[float] | np.ndarray) -> float:
        """The capacity along ``direction`` [N or m/s]: F(d) if d is a lattice direction, else rho_n(d).

        A lattice direction is one within 1e-12 of ``direction``; its value is the LP's, exact.
        """
        d = normalize_directions(direction)
        i = int(np.argmax(self.directions @ d))
        if float(np.linalg.norm(self.directions[i] - d)) <= 1e-12:
            return float(self.radii[i])
        return float(self.radial(d))

    @property
    def up(self) -> float:
        """The capacity along +z [N or m/s] (a lattice direction of the default set: exact)."""
        return self.along([0.0, 0.0, 1.0])

    @property
    def down(self) -> float:
        """The capacity along -z [N or m/s]."""
        return self.along([0.0, 0.0, -1.0])

    def describe(self) -> str:
        """One line: the kind, vertices, triangles, the measured gap and the values up and down."""
        u = self.units
        if not self.is_bounded:
            return f"{self.kind.value} capacity polytope: {self.status}, not drawn"
        return (
            f"{self.kind.value} capacity polytope: {len(self.vertices)} vertices, {len(self.triangles)} triangles "
            f"from {len(self.directions)} directions; up {self.up:.4g} {u}, down {self.down:.4g} {u}; inner "
            f"approximation, gap {100.0 * self.gap:.2g} % over {len(self.test_directions)} random directions"
        )


def _facets(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals (t, 3) and offsets h (t,) of the triangles' planes n . x = h."""
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, np.einsum("ij,ij->i", n, a)


def _radial(vertices: np.ndarray, triangles: np.ndarray, d: np.ndarray) -> np.ndarray:
    """rho(d) of the hull of ``vertices`` and ``triangles`` along unit ``d`` (..., 3) (see ``radial``)."""
    normals, h = _facets(vertices, triangles)
    dots = d @ normals.T  # (..., f)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dots > 1e-12, h / np.where(dots > 1e-12, dots, 1.0), np.inf)
    return np.asarray(np.clip(np.min(t, axis=-1), 0.0, None))


def _radii(problem: CapacityProblem, kind: Capacity, directions: np.ndarray) -> np.ndarray:
    """The exact capacity along each unit direction (n, 3), :data:`DIRECTIONS_PER_CALL` per HiGHS call."""
    out = np.empty(len(directions))
    bounds = problem._bounds(kind)
    for start in range(0, len(directions), DIRECTIONS_PER_CALL):
        chunk = directions[start : start + DIRECTIONS_PER_CALL]
        blocks = [problem._block(kind, d) for d in chunk]
        res = _solve_blocks(blocks, [bounds] * len(blocks))
        if res.status == 0:
            width = blocks[0][0].shape[1]
            out[start : start + len(chunk)] = np.asarray(res.x).reshape(len(chunk), width)[:, -1] + 0.0
        else:  # unbounded (or infeasible) somewhere in the chunk: one by one, to say where
            for j, d in enumerate(chunk):
                out[start + j] = problem.solve(d, kinds=[kind])[kind].value
    return out


def capacity_polytope(
    problem: CapacityProblem,
    kind: Capacity | str = Capacity.FORCE,
    *,
    directions: int | np.ndarray = DEFAULT_POLYTOPE_DIRECTIONS,
    test_directions: int = DEFAULT_TEST_DIRECTIONS,
    seed: int = 0,
) -> CapacityPolytope:
    """The capacity polytope P_n = conv { F(d_i) d_i } of a grasp, its triangles and its measured gap.

    Parameters
    ----------
    problem
        The grasp's LP data (:func:`~dexmanip.capacity.lp.build_capacity`: contact model, friction, limits).
    kind
        ``force`` (P_f [N], zero moment at A) or ``velocity`` (P_v [m/s], pure translation); ``torque`` and
        ``angular_velocity`` give the moment [N m] and rotation [rad/s] polytopes the same way.
    directions
        How many Fibonacci directions (:func:`~dexmanip.directions.fibonacci_directions`, >= 4), or the unit
        directions themselves (n, 3), world axes.
    test_directions
        How many seeded random directions measure the gap (>= 1).
    seed
        Seed of the test directions (``numpy.random.default_rng``).

    Returns
    -------
    CapacityPolytope
        Vertices, triangles and gap; ``status`` ``"unbounded"`` or ``"flat"`` when there is no hull to draw.

    Raises
    ------
    ConfigurationError
        Too few directions, or a capacity that is infeasible (limits that exclude zero effort or speed).
    """
    start = time.perf_counter()
    which = Capacity.parse(kind, "capacity")
    if isinstance(directions, int | np.integer):
        if directions < 4:
            raise ConfigurationError(f"a capacity polytope needs at least 4 directions, got {directions}")
        d = fibonacci_directions(int(directions))
    else:
        d = normalize_directions(directions).reshape(-1, 3)
    if int(test_directions) < 1:
        raise ConfigurationError(f"the gap needs at least 1 test direction, got {test_directions}")
    rng = np.random.default_rng(seed)
    e = normalize_directions(rng.normal(size=(int(test_directions), 3)))
    radii = _radii(problem, which, d)
    if np.any(np.isnan(radii)):
        bad = d[np.flatnonzero(np.isnan(radii))[0]]
        raise ConfigurationError(
            f"the {which.value} capacity of {problem.name!r} is infeasible along {np.round(bad, 3).tolist()}: "
            "the joint limits exclude zero; check the grasp file's limits"
        )

    def result(status: str, vertices: np.ndarray, tri: np.ndarray, gap: float, tr: np.ndarray) -> CapacityPolytope:
        return CapacityPolytope(
            kind=which,
            p_world_reference=problem.p_world_reference,
            directions=d,
            radii=radii,
            vertices=vertices,
            triangles=tri,
            gap=gap,
            test_directions=e,
            test_radii=tr,
            status=status,
            seconds=time.perf_counter() - start,
            problem=problem,
        )

    nothing = (np.zeros((0, 3)), np.zeros((0, 3), dtype=int), math.nan, np.full(len(e), math.nan))
    if not np.all(np.isfinite(radii)):
        return result("unbounded", *nothing)
    points = radii[:, None] * d
    try:
        hull = ConvexHull(points)
    except QhullError:
        return result("flat", *nothing)
    index = np.full(len(points), -1)
    index[hull.vertices] = np.arange(len(hull.vertices))
    tri = index[hull.simplices]
    vertices = points[hull.vertices]
    a, b, c = (vertices[tri[:, i]] for i in range(3))
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) < 0
    tri[inward] = tri[inward][:, ::-1]  # counter-clockwise seen from outside (qhull's simplices are not)
    test_radii = _radii(problem, which, e)
    rho = _radial(vertices, tri, e)
    positive = test_radii > 0
    gap = max(float(np.max(1.0 - rho[positive] / test_radii[positive], initial=0.0)), 0.0)
    return result("bounded", vertices, tri, gap, test_radii)
