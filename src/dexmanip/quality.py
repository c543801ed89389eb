"""Grasp quality: the Ferrari-Canny epsilon and force closure of a grasp's primitive wrenches.

Conventions (the package's: SI units, world axes, wrenches [f; m] with the force first):

- Primitive wrenches w_ij (friction pyramids, torques over ``torque_length``): :mod:`dexmanip.friction`.
- **Epsilon (Ferrari-Canny, L1).** With W the set of primitive wrenches (sum of normal forces <= 1),
  epsilon is the *signed* distance from the origin to the boundary of conv(W), positive inside:

      epsilon = min_{|u| = 1} max_i u . w_i            (the support-function identity),

  which is the radius of the largest origin-centred ball inside conv(W) when the origin is strictly
  inside, and minus the Euclidean distance from the origin to conv(W) otherwise. The negative branch is a
  continuous measure of how far a grasp is from force closure, useful to an optimiser (1-Lipschitz: moving
  every wrench by at most d moves epsilon by at most d). ``force_closure`` is ``epsilon > tol``.
- **Degenerate sets.** A flat wrench set (rank < 6: antipodal pairs, frictionless contacts on a sphere)
  can never hold the origin in its interior: epsilon is 0.0 when the origin lies in the flat hull and
  -dist(0, conv W) < 0 when it does not (the signed distance in R^6, not within the affine hull).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigurationError, check_finite
from .friction import (
    as_vectors,
    check_settings,
    finite_scalar,
    primitive_wrenches,
    unit_normals,
    validated_wrenches,
    wrench_matrix,
)
from .manipulability.assembly import grasp_matrix
from .vocabulary import ContactModel

__all__ = [
    "DEFAULT_FORCE_CLOSURE_TOL",
    "GraspQuality",
    "epsilon_many",
    "epsilon_quality",
    "force_closure",
    "force_closure_lp",
    "grasp_matrix_sigma_min",
    "grasp_quality",
    "primitive_wrenches",
]

DEFAULT_FORCE_CLOSURE_TOL = 1e-9
"""Default margin of :func:`force_closure`: epsilon must exceed it (dimensionless, see the module notes)."""

_UNIT_TOL = 1e-6  # |  |n| - 1 | above this: not a unit normal, rejected
_TANGENT_MIN = 1e-9  # a given tangent closer than this to the normal line is rejected
_SOUTH_POLE = 1e-12  # 1 + n_z below this: the default tangent rule uses the world x axis
_RANK_RTOL = 1e-9  # sigma_6(W) <= _RANK_RTOL sigma_1(W): the wrench set is flat (rank < 6)
_IN_HULL_ATOL = 1e-10  # origin within this (times max |w_i|) of conv(W) counts as in it


def _scaled(W: np.ndarray) -> tuple[np.ndarray, float]:
    """W / s and s = max_i |w_i| (s = 0 for an all-zero W, returned unscaled)."""
    scale = float(np.max(np.linalg.norm(W, axis=1)))
    return (W / scale if scale > 0.0 else W), scale


def _rank(W: np.ndarray) -> int:
    """Numerical rank of W (m, 6): singular values above _RANK_RTOL times the largest."""
    s = np.linalg.svd(W, compute_uv=False)
    if s.size == 0 or s[0] == 0.0:
        return 0
    return int(np.sum(s > _RANK_RTOL * s[0]))


def _hull_distance(W: np.ndarray) -> float:
    """Euclidean distance from the origin to conv(W), W (m, 6) with |w_i| <= 1.

    Least-distance programming by NNLS (Lawson and Hanson, ch. 23): minimise |W^T y|^2 + (1^T y - 1)^2
    over y >= 0; then z = W^T y / 1^T y is the point of conv(W) nearest the origin (1^T y = 1 - |residual|^2
    > 0). It is 0 up to round-off when the origin lies in conv(W). Should NNLS hit its iteration limit,
    min |W^T lambda| over the simplex is solved by SLSQP instead (about 1e-8 accurate), with an exact LP
    test of 0 in conv(W) when that minimum is below 1e-7.
    """
    from scipy.optimize import nnls

    m = W.shape[0]
    A = np.vstack([W.T, np.ones((1, m))])
    b = np.zeros(A.shape[0])
    b[-1] = 1.0
    try:
        y, _ = nnls(A, b, maxiter=max(50 * m, 500))
    except RuntimeError:  # iteration limit: fall back to a general solver on the simplex
        from scipy.optimize import minimize

        res = minimize(
            lambda lam: float(np.sum((W.T @ lam) ** 2)),
            np.full(m, 1.0 / m),
            jac=lambda lam: 2.0 * W @ (W.T @ lam),
            bounds=[(0.0, None)] * m,
            constraints=[{"type": "eq", "fun": lambda lam: np.sum(lam) - 1.0}],
            method="SLSQP",
            options={"maxiter": 1000, "ftol": 1e-16},
        )
        y = np.clip(res.x, 0.0, None)
        if np.linalg.norm(W.T @ y) / max(float(np.sum(y)), 1e-300) < 1e-7 and _origin_in_hull_lp(W):
            return 0.0
    total = float(np.sum(y))
    if total <= 0.0:  # cannot happen for the exact NNLS optimum (y = 0 is never optimal)
        return float(np.min(np.linalg.norm(W, axis=1)))
    return float(np.linalg.norm(W.T @ y) / total)


def _origin_in_hull_lp(W: np.ndarray) -> bool:
    """Whether 0 = W^T lambda for some lambda >= 0 with 1^T lambda = 1 (``linprog`` feasibility)."""
    from scipy.optimize import linprog

    m = W.shape[0]
    A_eq = np.vstack([W.T, np.ones((1, m))])
    b_eq = np.zeros(A_eq.shape[0])
    b_eq[-1] = 1.0
    res = linprog(np.zeros(m), A_eq=A_eq, b_eq=b_eq, bounds=[(0.0, None)] * m, method="highs")
    return bool(res.status == 0)


def _inradius(W: np.ndarray) -> float | None:
    """Smallest distance from the origin to a facet plane of conv(W) (qhull); None if qhull fails.

    Qhull's facet equations are a . x + b <= 0 inside with |a| = 1, so the distance is -b (positive when
    the origin is inside). Retries with joggled input ("QJ") before giving up.
    """
    from scipy.spatial import ConvexHull, QhullError

    for options in (None, "QJ"):
        try:
            hull = ConvexHull(W, qhull_options=options)
        except (QhullError, ValueError):
            continue
        offsets = hull.equations[:, -1]
        if offsets.size:
            return float(np.min(-offsets))
    return None


def epsilon_quality(W: np.ndarray) -> float:
    """Ferrari-Canny L1 epsilon of a wrench set: signed distance from the origin to the boundary of conv(W).

    epsilon = min_{|u| = 1} max_i u . w_i. Three cases:

    - origin strictly inside a full-dimensional conv(W): epsilon > 0 is the radius of the largest
      origin-centred ball inside it, min over the facets of the origin's distance to the facet plane
      (``scipy.spatial.ConvexHull``, i.e. qhull, in 6-D);
    - origin outside conv(W): epsilon = -dist(0, conv W) < 0, the Euclidean distance to the nearest point
      of the hull (an NNLS least-distance program), whatever the hull's dimension;
    - origin in conv(W) but conv(W) flat (numerical rank of W below 6: sigma_6 <= 1e-9 sigma_1), or the
      origin on the boundary (within 1e-10 max_i |w_i|): epsilon = 0.0. The origin is never interior to a
      flat set in R^6, so such a grasp is not force closure; the exact value lies in [0, sigma_6(W)].

    The value is continuous in the wrenches (up to the two thresholds above), so a positive epsilon is a
    force-closure margin and a negative one a distance to force closure, in the units of W (per unit total
    normal force, torques divided by the torque length). Qhull errors never escape: a degenerate set is
    caught by the rank test before qhull runs, a qhull failure is retried with joggled input ("QJ"), and a
    second failure on a (numerically) full-rank set returns 0.0.

    Parameters
    ----------
    W
        Wrenches [f; m / L] as rows, shape (m, 6), e.g. from :func:`primitive_wrenches`.

    Returns
    -------
    float
        Signed epsilon (dimensionless for primitive wrenches).

    Raises
    ------
    ConfigurationError
        W not (m, 6) with m >= 1, or non-finite entries.
    """
    W = wrench_matrix(W)
    Ws, scale = _scaled(W)
    if scale == 0.0:  # every wrench is zero: conv(W) = {0}
        return 0.0
    full_rank = _rank(Ws) == 6
    r = _inradius(Ws) if full_rank else None
    if r is not None and r > _IN_HULL_ATOL:  # the origin strictly inside: no distance program needed
        return r * scale
    d = _hull_distance(Ws)
    if d > _IN_HULL_ATOL:
        return -d * scale
    return 0.0 if not full_rank or r is None or r <= 0.0 else r * scale


def force_closure(W: np.ndarray, tol: float = DEFAULT_FORCE_CLOSURE_TOL) -> bool:
    """Force closure by the epsilon margin: ``epsilon_quality(W) > tol``.

    Parameters
    ----------
    W
        Wrenches as rows, shape (m, 6).
    tol
        Margin (units of W); the default 1e-9 only absorbs round-off.
    """
    return bool(epsilon_quality(W) > finite_scalar("tol", tol))


def force_closure_lp(W: np.ndarray) -> bool:
    """Force closure by linear programming, independent of qhull (used as a cross-check).

    The origin is strictly inside conv(W) (equivalently the cone of W is all of R^6) if and only if
    rank W = 6 and some strictly positive combination of the wrenches vanishes. The scale of a strictly
    positive lambda is free, so the test is the feasibility of

        W^T lambda = 0,   lambda_i >= 1 for every i,

    solved as ``scipy.optimize.linprog`` (HiGHS) minimising 1^T lambda. Proof: if W spans R^6 and
    W^T lambda = 0 with lambda > 0, any v = W^T c becomes a non-negative combination W^T (c + t lambda)
    for large t; conversely, if the cone is R^6, -sum_i w_i = W^T mu with mu >= 0 gives lambda = 1 + mu.
    Near the boundary the answer depends on the solver's feasibility tolerance (about 1e-7).

    Parameters
    ----------
    W
        Wrenches as rows, shape (m, 6).
    """
    from scipy.optimize import linprog

    W = wrench_matrix(W)
    Ws, scale = _scaled(W)
    if scale == 0.0 or _rank(Ws) < 6:
        return False
    m = Ws.shape[0]
    res = linprog(np.ones(m), A_eq=Ws.T, b_eq=np.zeros(6), bounds=[(1.0, None)] * m, method="highs")
    return bool(res.status == 0)


# --------------------------------------------------------------------------------------------------
# grasp matrix


def grasp_matrix_sigma_min(G: np.ndarray) -> float:
    """Smallest singular value sigma_6 of a grasp matrix G (6, c); 0.0 when rank G < 6.

    The rank is numerical (numpy's rule: singular values above max(6, c) eps sigma_1 count), and c < 6
    gives 0.0. sigma_6 = sqrt(lambda_min(G G^T)) is the smallest object wrench produced by a unit contact
    force vector. Its units mix: the force rows of a hard-finger G are dimensionless and the torque rows
    carry [m], so sigma_6 is not scale invariant (the torque rows are not divided by a length here).

    Parameters
    ----------
    G
        Grasp matrix, shape (6, c).
    """
    G = check_finite("G", G)
    if G.ndim != 2 or G.shape[0] != 6:
        raise ConfigurationError(f"G must be a (6, c) grasp matrix, got shape {G.shape}")
    if G.shape[1] < 6:
        return 0.0
    s = np.linalg.svd(G, compute_uv=False)
    if s[0] == 0.0 or s[5] <= max(G.shape) * np.finfo(float).eps * s[0]:
        return 0.0
    return float(s[5])


# --------------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class GraspQuality:
    """Quality of one grasp (see the module notes for the conventions).

    Attributes
    ----------
    force_closure
        ``epsilon > tol`` (tol 1e-9 unless given to :func:`grasp_quality`).
    epsilon
        Signed Ferrari-Canny L1 epsilon (dimensionless: per unit total normal force, torques / L).
    sigma_min_G
        Smallest singular value of the grasp matrix (0 when rank < 6); mixed units, see
        :func:`grasp_matrix_sigma_min`.
    friction
        Coulomb coefficient mu used for the pyramid.
    cone_edges
        Pyramid edges m as passed (unused when friction is 0).
    torque_length
        L [m] dividing the torques.
    """

    force_closure: bool
    epsilon: float
    sigma_min_G: float
    friction: float
    cone_edges: int
    torque_length: float

    def to_dict(self) -> dict[str, bool | float | int]:
        """Plain JSON numbers (bool, float, int), keyed by the field names."""
        return {
            "force_closure": bool(self.force_closure),
            "epsilon": float(self.epsilon),
            "sigma_min_G": float(self.sigma_min_G),
            "friction": float(self.friction),
            "cone_edges": int(self.cone_edges),
            "torque_length": float(self.torque_length),
        }


def grasp_quality(
    p_world_contacts: np.ndarray,
    normals_world: np.ndarray,
    p_world_reference: np.ndarray,
    *,
    friction: float = 0.5,
    cone_edges: int = 8,
    torque_length: float,
    G: np.ndarray | None = None,
    tangents_world: np.ndarray | None = None,
    tol: float = DEFAULT_FORCE_CLOSURE_TOL,
) -> GraspQuality:
    """Epsilon, force closure and sigma_min(G) of a grasp in one call.

    epsilon = ``epsilon_quality(primitive_wrenches(...))``; force closure is epsilon > ``tol``. When ``G``
    is None the hard-finger grasp matrix is built with the same contacts and reference point:

        G = [G_1 ... G_k] (6, 3k),   G_i = [[I_3], [r_i x]],   r_i = p_i - p_A  [m], world axes,

    mapping contact forces (world axes) to the object wrench [f; m] at A, with torques *not* divided by
    ``torque_length``, as in :mod:`dexmanip.grasp`.

    Parameters
    ----------
    p_world_contacts, normals_world, p_world_reference, friction, cone_edges, torque_length, tangents_world
        As in :func:`primitive_wrenches`.
    G
        Optional grasp matrix (6, c) to use for sigma_min instead of the hard-finger one.
    tol
        Force-closure margin on epsilon.

    Returns
    -------
    GraspQuality
    """
    mu, m, length = check_settings(friction, cone_edges, torque_length)
    W = primitive_wrenches(
        p_world_contacts,
        normals_world,
        p_world_reference,
        friction=mu,
        cone_edges=m,
        torque_length=length,
        tangents_world=tangents_world,
    )
    eps = epsilon_quality(W)
    if G is None:
        r = np.asarray(p_world_contacts, float) - np.asarray(p_world_reference, float)
        G = grasp_matrix(r, np.asarray(normals_world, float), ContactModel.HARD_FINGER)
    return GraspQuality(
        force_closure=bool(eps > finite_scalar("tol", tol)),
        epsilon=eps,
        sigma_min_G=grasp_matrix_sigma_min(G),
        friction=mu,
        cone_edges=m,
        torque_length=length,
    )


def epsilon_many(
    p_world_contacts: np.ndarray,
    normals_world: np.ndarray,
    p_world_reference: np.ndarray,
    *,
    friction: float = 0.5,
    cone_edges: int = 8,
    torque_length: float,
    tangents_world: np.ndarray | None = None,
) -> np.ndarray:
    """Signed epsilon of N grasps with k contacts each (for optimisers and sweeps).

    The primitive wrenches of all grasps are built at once (as in :func:`primitive_wrenches`); the hull
    computations then run one grasp at a time.

    Parameters
    ----------
    p_world_contacts
        Contact points [m], world frame, shape (N, k, 3).
    normals_world
        Outward unit normals, world axes, shape (N, k, 3).
    p_world_reference
        Reference points [m], shape (N, 3), or (3,) shared by all grasps.
    friction, cone_edges, torque_length
        As in :func:`primitive_wrenches` (shared by all grasps).
    tangents_world
        Optional (N, k, 3) first-edge tangents (default rule as in :func:`primitive_wrenches`).

    Returns
    -------
    numpy.ndarray
        epsilon, shape (N,).
    """
    mu, m, length = check_settings(friction, cone_edges, torque_length)
    p = as_vectors("p_world_contacts", p_world_contacts)
    if p.ndim != 3 or p.shape[1] < 1:
        raise ConfigurationError(f"p_world_contacts must have shape (N, k, 3) with k >= 1, got {p.shape}")
    n = unit_normals(as_vectors("normals_world", normals_world, p.shape[:2]))
    ref = as_vectors("p_world_reference", p_world_reference)
    if ref.shape == (3,):
        ref = np.broadcast_to(ref, (p.shape[0], 3))
    elif ref.shape != (p.shape[0], 3):
        raise ConfigurationError(f"p_world_reference must have shape ({p.shape[0]}, 3) or (3,), got {ref.shape}")
    t = None if tangents_world is None else as_vectors("tangents_world", tangents_world, p.shape[:2])
    W = validated_wrenches(p, n, ref, t, mu, m, length)  # (N, k m, 6)
    return np.array([epsilon_quality(w) for w in W], dtype=float)
