"""Contact wrenches: the friction pyramids of point contacts and their primitive wrenches.

Conventions (the package's: SI units, world axes, wrenches [f; m] with the force first):

- **Normals.** ``normals_world[i]`` is the object's *outward* unit normal at contact i. A finger pushes
  into the object, so a contact force is f = f_n (-n) + f_t with f_n >= 0 and |f_t| <= mu f_n (Coulomb).
- **Friction pyramid.** The Coulomb cone of half-angle atan(mu) is replaced by the pyramid *inscribed* in
  it, with ``cone_edges`` = m edges, each scaled to a unit normal force:

      f_ij = -n_i + mu (cos t_j e1_i + sin t_j e2_i),   t_j = 2 pi j / m,   j = 0 .. m-1,

  so -n_i . f_ij = 1 [N per N of normal force] and |f_ij| = sqrt(1 + mu^2). (e1_i, e2_i) is a
  right-handed orthonormal basis of the tangent plane (e2 = n x e1); see :func:`primitive_wrenches` for
  the default choice of e1. The pyramid is an inner approximation: it contains the cone of friction
  mu cos(pi / m), so epsilon depends on m (and on the pyramid's orientation about n); it never decreases
  when m is multiplied (the old edges stay edges) and approaches the circular-cone value as m grows.
  With mu = 0 each contact gives the single force -n_i.
- **Primitive wrenches.** w_ij = [f_ij; (r_i x f_ij) / L] (6,), world axes, at the reference point A,
  with r_i = p_i - p_A [m] and L = ``torque_length`` [m] (the object's radius or characteristic length).
  Dividing the torque by L makes every component a force [N per N of total normal force]: the two halves
  of a wrench become commensurable, and epsilon is dimensionless. Rows are contact-major: row i m + j.
"""

from __future__ import annotations

import numpy as np

from .errors import ConfigurationError, check_finite

_UNIT_TOL = 1e-6  # |  |n| - 1 | above this: not a unit normal, rejected
_TANGENT_MIN = 1e-9  # a given tangent closer than this to the normal line is rejected
_SOUTH_POLE = 1e-12  # 1 + n_z below this: the default tangent rule uses the world x axis


# --------------------------------------------------------------------------------------------------
# validation


#: Largest friction coefficient accepted: beyond it the pyramid is a half-space for every purpose, and
#: mu 1e308 overflowed the wrench norms (force closure turned to "no").
MAX_FRICTION = 100.0
#: Torque lengths accepted [m]: a micrometre to the 1000 m bound of every length (1e-300 overflowed).
TORQUE_LENGTH_RANGE = (1e-6, 1e3)


def finite_scalar(name: str, value: object) -> float:
    """``value`` as a finite float, or :class:`ConfigurationError` naming it."""
    arr = check_finite(name, value)  # type: ignore[arg-type]
    if arr.ndim != 0:
        raise ConfigurationError(f"{name} must be a single number, got shape {arr.shape}")
    return float(arr)


def check_settings(friction: float, cone_edges: int, torque_length: float) -> tuple[float, int, float]:
    """Validate the pyramid and torque settings; return them as (float, int, float)."""
    mu = finite_scalar("friction", friction)
    if not 0.0 <= mu <= MAX_FRICTION:
        raise ConfigurationError(
            f"friction must be in [0, {MAX_FRICTION:g}] (Coulomb coefficient mu; rubber on steel: about 1), got {mu!r}"
        )
    if isinstance(cone_edges, bool) or not isinstance(cone_edges, (int, np.integer)):
        raise ConfigurationError(f"cone_edges must be an integer (edges of the friction pyramid), got {cone_edges!r}")
    m = int(cone_edges)
    if mu > 0.0 and m < 3:
        raise ConfigurationError(
            f"cone_edges must be >= 3 when friction > 0 (a pyramid needs 3 edges; 8 is usual), got {m}"
        )
    length = finite_scalar("torque_length", torque_length)
    if not TORQUE_LENGTH_RANGE[0] <= length <= TORQUE_LENGTH_RANGE[1]:
        lo, hi = TORQUE_LENGTH_RANGE
        raise ConfigurationError(
            f"torque_length must be in [{lo:g}, {hi:g}] m (pass the object's radius or characteristic length), "
            f"got {length!r}"
        )
    return mu, m, length


def as_vectors(name: str, value: object, batch: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a finite float array of shape (..., 3); ``batch`` fixes the leading shape if given."""
    arr = check_finite(name, value)  # type: ignore[arg-type]
    if arr.ndim < 1 or arr.shape[-1] != 3 or (batch is not None and arr.shape[:-1] != batch):
        want = "(..., 3)" if batch is None else f"({''.join(f'{b}, ' for b in batch)}3{',' if not batch else ''})"
        raise ConfigurationError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


def unit_normals(normals: np.ndarray, name: str = "normals_world") -> np.ndarray:
    """Reject normals whose norm is not 1 (within 1e-6); return them renormalised exactly."""
    norms = np.linalg.norm(normals, axis=-1)
    bad = np.abs(norms - 1.0) > _UNIT_TOL
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ConfigurationError(
            f"{name}{list(idx)} has norm {float(norms[idx]):.6g}; expected the object's outward unit normal "
            f"(|n| = 1 within {_UNIT_TOL:g}): normalise it first"
        )
    return normals / norms[..., None]


def wrench_matrix(W: object) -> np.ndarray:
    """``W`` as a finite float array of shape (m, 6), m >= 1."""
    arr = check_finite("W", W)  # type: ignore[arg-type]
    if arr.ndim != 2 or arr.shape[1] != 6 or arr.shape[0] < 1:
        raise ConfigurationError(f"W must be an (m, 6) array of wrenches [f; m / L] (m >= 1), got shape {arr.shape}")
    return arr


# --------------------------------------------------------------------------------------------------
# the friction pyramid and the primitive wrenches


def _default_tangents(normals: np.ndarray) -> np.ndarray:
    """e1 of the default tangent basis, shape (..., 3): world x carried onto the tangent plane.

    e1 = R x, with R the smallest rotation taking +z to n (Frisvad's formula): with a = 1 / (1 + n_z),
    e1 = (1 - a n_x^2, -a n_x n_y, -n_x). Smooth in n except at n = -z, where e1 = x is used.
    """
    nx, ny, nz = normals[..., 0], normals[..., 1], normals[..., 2]
    south = 1.0 + nz < _SOUTH_POLE
    a = 1.0 / np.where(south, 1.0, 1.0 + nz)
    e1 = np.stack([1.0 - a * nx * nx, -a * nx * ny, -nx], axis=-1)
    e1[south] = (1.0, 0.0, 0.0)
    return e1


def _tangent_bases(normals: np.ndarray, tangents: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal (e1, e2), each (..., 3), with e2 = n x e1; e1 from ``tangents`` projected or the default."""
    e1 = _default_tangents(normals) if tangents is None else tangents
    e1 = e1 - np.sum(e1 * normals, axis=-1, keepdims=True) * normals
    norms = np.linalg.norm(e1, axis=-1)
    if tangents is not None and (norms < _TANGENT_MIN).any():
        idx = tuple(int(i) for i in np.argwhere(norms < _TANGENT_MIN)[0])
        raise ConfigurationError(
            f"tangents_world{list(idx)} is parallel to the normal (or zero): it must have a component in the "
            "tangent plane, where it fixes the first pyramid edge"
        )
    e1 = e1 / norms[..., None]
    return e1, np.cross(normals, e1)


def _pyramid_forces(normals: np.ndarray, tangents: np.ndarray | None, friction: float, cone_edges: int) -> np.ndarray:
    """Edge forces (..., k, m, 3) of unit normal force; m = 1 (the force -n) when friction is 0."""
    if friction == 0.0:
        return -normals[..., None, :]
    e1, e2 = _tangent_bases(normals, tangents)
    t = 2.0 * np.pi * np.arange(cone_edges) / cone_edges
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]  # (m, 1)
    tangential = c * e1[..., None, :] + s * e2[..., None, :]  # (..., k, m, 3)
    return -normals[..., None, :] + friction * tangential


def validated_wrenches(
    p_contacts: np.ndarray,
    normals: np.ndarray,
    p_reference: np.ndarray,
    tangents: np.ndarray | None,
    friction: float,
    cone_edges: int,
    torque_length: float,
) -> np.ndarray:
    """Primitive wrenches (..., k m, 6) of validated inputs (contacts (..., k, 3), reference (..., 3))."""
    forces = _pyramid_forces(normals, tangents, friction, cone_edges)  # (..., k, m, 3)
    r = (p_contacts - p_reference[..., None, :])[..., None, :]  # (..., k, 1, 3)
    torques = np.cross(np.broadcast_to(r, forces.shape), forces) / torque_length
    w = np.concatenate([forces, torques], axis=-1)  # (..., k, m, 6)
    return w.reshape(*w.shape[:-3], w.shape[-3] * w.shape[-2], 6)


def primitive_wrenches(
    p_world_contacts: np.ndarray,
    normals_world: np.ndarray,
    p_world_reference: np.ndarray,
    *,
    friction: float,
    cone_edges: int,
    torque_length: float,
    tangents_world: np.ndarray | None = None,
) -> np.ndarray:
    """Primitive contact wrenches of a grasp: friction-pyramid edges of unit normal force.

    For contact i (position p_i, outward unit normal n_i) and edge j:

        f_ij = -n_i + mu (cos t_j e1_i + sin t_j e2_i),   t_j = 2 pi j / m,
        w_ij = [f_ij; (r_i x f_ij) / L],                  r_i = p_i - p_A,

    the edges of the pyramid inscribed in the Coulomb cone of half-angle atan(mu), each with unit normal
    force (-n_i . f_ij = 1). With ``friction`` = 0 each contact gives its single frictionless normal
    wrench [-n_i; (r_i x -n_i) / L] and ``cone_edges`` is ignored.

    Parameters
    ----------
    p_world_contacts
        Contact points p_i [m], world frame, shape (k, 3).
    normals_world
        The object's outward unit normals n_i at the contacts, world axes, shape (k, 3). Contact forces
        push along -n_i. Norms must be 1 within 1e-6 (then renormalised exactly); anything else is
        rejected, since a non-unit "normal" is usually a position or an unnormalised gradient.
    p_world_reference
        The reference point A of the wrenches (usually the object's centre of mass) [m], shape (3,).
    friction
        Coulomb friction coefficient mu >= 0 (dimensionless).
    cone_edges
        Number m >= 3 of pyramid edges (when friction > 0). The pyramid is an inner approximation, so the
        value of epsilon depends on m.
    torque_length
        L [m] > 0 dividing the torques, e.g. the object's radius.
    tangents_world
        Optional (k, 3): for each contact, a vector whose projection on the tangent plane is e1 (the
        direction of the first edge's tangential part). Default: the world x axis carried onto the tangent
        plane by the smallest rotation taking +z to n_i (smooth in n_i except at n_i = -z, where x is
        used). No tangent field on the sphere is continuous everywhere, so pass tangents to control the
        pyramid's orientation (e.g. along an optimiser's path, or to rotate a grasp rigidly).

    Returns
    -------
    numpy.ndarray
        W, shape (k m, 6) (k when friction is 0): rows [f; m / L] in world axes at A, dimensionless per
        unit normal force, contact-major (row i m + j).

    Raises
    ------
    ConfigurationError
        Wrong shapes, non-finite entries, non-unit normals, a tangent parallel to its normal, friction < 0,
        cone_edges < 3 with friction > 0, or torque_length <= 0.
    """
    mu, m, length = check_settings(friction, cone_edges, torque_length)
    p = as_vectors("p_world_contacts", p_world_contacts)
    if p.ndim != 2 or p.shape[0] < 1:
        raise ConfigurationError(f"p_world_contacts must have shape (k, 3) with k >= 1, got {p.shape}")
    n = unit_normals(as_vectors("normals_world", normals_world, p.shape[:1]))
    ref = as_vectors("p_world_reference", p_world_reference, ())
    t = None if tangents_world is None else as_vectors("tangents_world", tangents_world, p.shape[:1])
    return validated_wrenches(p, n, ref, t, mu, m, length)


# --------------------------------------------------------------------------------------------------
# epsilon and force closure
