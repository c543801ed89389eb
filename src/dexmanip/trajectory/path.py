"""The object's path: poses in the world frame, straight-line interpolation, tangents and arc length.

A path is N >= 2 object poses (p_k, R_k): the CoM's position p_k [m] and the object's orientation R_k
(object axes in world axes), both in the world frame. Everything here is vectorised over the poses.

- :func:`straight_path`: p(s) = p_0 + s (p_1 - p_0) and R(s) = exp(s log(R_1 R_0^T)) R_0, s = 0 .. 1 in
  N equal steps: a straight line of the CoM and a turn about one fixed world axis (through the CoM).
- :func:`translation_tangents`: t_k = unit(p_{k+1} - p_{k-1}) (central), one-sided at the ends:
  unit(p_1 - p_0) and unit(p_{N-1} - p_{N-2}).
- :func:`rotation_tangents`: the same differences of orientations, the axis of R_{k+1} R_{k-1}^T (world axes):
  for a small turn, the unit vector of vee(D - D^T) / 2 = sin(theta) axis, with D = R_{k+1} R_{k-1}^T.
- :func:`arc_lengths`: s_k = sum_{j<=k} |p_j - p_{j-1}| [m], or the sum of the turn angles [rad].
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigurationError, check_finite

__all__ = [
    "arc_lengths",
    "rotation_tangents",
    "rotation_vector",
    "rotvec_to_matrix",
    "straight_path",
    "translation_tangents",
    "turn_angles",
]

#: Two poses closer than this [m, or rad for turns] count as the same: no tangent between them.
STILL = 1e-12


def rotvec_to_matrix(w: np.ndarray) -> np.ndarray:
    """Rodrigues: exp([w x]) = I + sin(t) [u x] + (1 - cos(t)) [u x]^2, t = |w|, u = w / t; (..., 3) -> (..., 3, 3)."""
    w = np.asarray(w, dtype=float)
    t = np.linalg.norm(w, axis=-1)
    safe = np.where(t > 0, t, 1.0)
    u = w / safe[..., None]
    K = np.zeros((*w.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -u[..., 2], u[..., 1], -u[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = u[..., 2], -u[..., 1], u[..., 0]
    s, c = np.sin(t)[..., None, None], np.cos(t)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector of R (3, 3): axis times angle [rad], angle in [0, pi]."""
    import pinocchio as pin

    return np.asarray(pin.log3(np.asarray(R, dtype=float)), dtype=float)


def straight_path(
    p_world_start: np.ndarray,
    R_start: np.ndarray,
    p_world_end: np.ndarray,
    R_end: np.ndarray,
    samples: int,
) -> tuple[np.ndarray, np.ndarray]:
    """``samples`` poses from (p_0, R_0) to (p_1, R_1): a straight CoM line and a constant-axis turn.

    p(s) = p_0 + s (p_1 - p_0) [m], R(s) = exp(s log(R_1 R_0^T)) R_0, s = k / (samples - 1); the turn is
    about the fixed world axis of R_1 R_0^T, through the CoM, by at most pi.

    Returns
    -------
    positions, rotations
        (N, 3) [m] and (N, 3, 3), world frame.
    """
    if isinstance(samples, bool) or int(samples) != samples or samples < 2:
        raise ConfigurationError(f"a path needs at least 2 samples (both ends), got {samples!r}")
    p0 = check_finite("path start", p_world_start).reshape(3)
    p1 = check_finite("path end", p_world_end).reshape(3)
    R0 = check_finite("path start orientation", R_start).reshape(3, 3)
    R1 = check_finite("path end orientation", R_end).reshape(3, 3)
    s = np.linspace(0.0, 1.0, int(samples))
    positions = p0 + s[:, None] * (p1 - p0)
    w = rotation_vector(R1 @ R0.T)
    rotations = rotvec_to_matrix(s[:, None] * w) @ R0
    rotations[-1] = R1
    return positions, rotations


def _neighbour_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (ahead, behind) of the differences at each pose: central inside, one-sided at the ends."""
    idx = np.arange(n)
    return np.minimum(idx + 1, n - 1), np.maximum(idx - 1, 0)


def translation_tangents(positions: np.ndarray) -> np.ndarray:
    """t_k = unit(p_{k+1} - p_{k-1}), one-sided at the ends; (N, 3) -> (N, 3), world frame.

    Raises
    ------
    ConfigurationError
        Naming the waypoint where the CoM does not move (its neighbours are at one place).
    """
    P = np.asarray(positions, dtype=float)
    ahead, behind = _neighbour_pairs(len(P))
    return _unit_rows(
        P[ahead] - P[behind],
        ahead,
        behind,
        "the object's centre does not move around waypoint {k} (waypoints {behind} and {ahead} are at one "
        "place): no direction of motion there; a pure rotation takes metric: angular",
    )


def rotation_tangents(rotations: np.ndarray) -> np.ndarray:
    """The world axis of R_{k+1} R_{k-1}^T at each pose (one-sided at the ends); (N, 3, 3) -> (N, 3).

    Raises
    ------
    ConfigurationError
        Naming the waypoint where the object does not turn.
    """
    R = np.asarray(rotations, dtype=float)
    ahead, behind = _neighbour_pairs(len(R))
    D = R[ahead] @ np.swapaxes(R[behind], -1, -2)
    v = 0.5 * np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0], D[:, 1, 0] - D[:, 0, 1]], axis=1)
    return _unit_rows(
        v,
        ahead,
        behind,
        "the object does not turn around waypoint {k} (or turns by 180 deg between waypoints {behind} and "
        "{ahead}): no axis of rotation there; a translation takes metric: velocity or force",
    )


def _unit_rows(v: np.ndarray, ahead: np.ndarray, behind: np.ndarray, still_message: str) -> np.ndarray:
    """v_k / |v_k| (N, 3); a row shorter than :data:`STILL` raises ``still_message`` naming its waypoint."""
    norm = np.linalg.norm(v, axis=1)
    still = np.flatnonzero(norm <= STILL)
    if still.size:
        k = int(still[0])
        raise ConfigurationError(still_message.format(k=k, behind=int(behind[k]), ahead=int(ahead[k])))
    return v / norm[:, None]


def turn_angles(rotations: np.ndarray) -> np.ndarray:
    """The angle [rad] of R_k R_{k-1}^T for k = 1 .. N-1, (N - 1,): arccos((trace - 1) / 2)."""
    R = np.asarray(rotations, dtype=float)
    D = R[1:] @ np.swapaxes(R[:-1], -1, -2)
    return np.arccos(np.clip((np.trace(D, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0))


def arc_lengths(positions: np.ndarray, rotations: np.ndarray, *, turning: bool) -> np.ndarray:
    """s_k from the first pose, (N,): the CoM's path length [m], or with ``turning`` the summed turn [rad]."""
    steps = turn_angles(rotations) if turning else np.linalg.norm(np.diff(np.asarray(positions, float), axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])
