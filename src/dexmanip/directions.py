"""Directions: the paper's spherical parameterisation, grids, and axis angles.

p(alpha, beta) = (cos(alpha) cos(beta), cos(alpha) sin(beta), sin(alpha)), angles in radians here and
in degrees only in reports. Every metric is a quadratic form, so M(p) = M(-p): an optimum is an *axis*,
reached at (alpha, beta) and at (alpha + 180 deg, beta) alike, since p(alpha + pi, beta) = -p(alpha, beta).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InvalidDirection


def normalize_directions(directions: np.ndarray | Sequence[float], dim: int = 3) -> np.ndarray:
    """Unit vectors from an array of directions of shape (..., dim).

    Raises
    ------
    InvalidDirection
        On a wrong last dimension, a non-finite entry, or a direction of zero length.
    """
    try:
        p = np.asarray(directions, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidDirection(f"direction must be numeric, got {directions!r}") from exc
    if p.ndim == 0 or p.shape[-1] != dim:
        raise InvalidDirection(f"a direction must have {dim} components, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InvalidDirection(f"direction has non-finite entries: {p.tolist() if p.size <= 12 else '...'}")
    scale = np.max(np.abs(p), axis=-1, keepdims=True)  # scale first: no overflow, no absolute cut-off
    if np.any(scale == 0.0):
        raise InvalidDirection("a direction of zero length has no direction; give a non-zero vector")
    p = p / scale
    return p / np.linalg.norm(p, axis=-1, keepdims=True)


def direction(alpha: np.ndarray | float, beta: np.ndarray | float) -> np.ndarray:
    """p(alpha, beta) = (cos a cos b, cos a sin b, sin a), angles in radians; shape (..., 3)."""
    a = np.asarray(alpha, dtype=float)
    b = np.asarray(beta, dtype=float)
    ca = np.cos(a)
    return np.stack(np.broadcast_arrays(ca * np.cos(b), ca * np.sin(b), np.sin(a)), axis=-1)


def axis_angles(axis: np.ndarray) -> tuple[float, float]:
    """(alpha, beta) in degrees of a unit axis, with alpha in [-90, 90] and beta in [0, 360).

    On the vertical axis beta is undefined and reported as 0.
    """
    p = normalize_directions(axis)
    alpha = round(float(np.degrees(np.arcsin(np.clip(p[2], -1.0, 1.0)))), 9) + 0.0  # no -0.0
    if np.hypot(p[0], p[1]) < 1e-9:
        return alpha, 0.0
    beta = round(float(np.degrees(np.arctan2(p[1], p[0]))) % 360.0, 9) % 360.0 + 0.0
    return alpha, beta


@dataclass(frozen=True)
class DirectionGrid:
    """A grid of directions p(alpha_i, beta_j).

    Attributes
    ----------
    alpha_deg, beta_deg
        Grid angles in degrees, shapes (n_alpha,) and (n_beta,).
    directions
        Unit vectors, shape (n_alpha, n_beta, 3).
    """

    alpha_deg: np.ndarray
    beta_deg: np.ndarray
    directions: np.ndarray

    @property
    def step_deg(self) -> float:
        """Largest spacing of the grid [deg]."""
        steps = [np.diff(self.alpha_deg).max(initial=0.0), np.diff(self.beta_deg).max(initial=0.0)]
        return float(max(steps))


def direction_grid(step_deg: float = 2.0, *, paper_range: bool = False) -> DirectionGrid:
    """Grid of directions for surfaces M(alpha, beta).

    Parameters
    ----------
    step_deg
        Grid step [deg] in both angles.
    paper_range
        False (default): each direction once, alpha in [-90, 90], beta in [0, 360).
        True: the paper's alpha, beta in [0, 360] x [0, 360] (every direction appears several times).
    """
    if not np.isfinite(step_deg) or step_deg <= 0 or step_deg > 90:
        raise InvalidDirection(f"grid step must be in (0, 90] degrees, got {step_deg}")
    if paper_range:
        alpha = np.arange(0.0, 360.0 + 1e-9, step_deg)
        beta = np.arange(0.0, 360.0 + 1e-9, step_deg)
    else:
        alpha = np.arange(-90.0, 90.0 + 1e-9, step_deg)
        beta = np.arange(0.0, 360.0 - 1e-9, step_deg)
    A, B = np.meshgrid(np.radians(alpha), np.radians(beta), indexing="ij")
    return DirectionGrid(alpha_deg=alpha, beta_deg=beta, directions=direction(A, B))


def fibonacci_directions(n: int = 200) -> np.ndarray:
    """``n`` unit directions spread evenly over the sphere (a Fibonacci lattice), both poles included, (n, 3).

    z_i = 1 - 2 i / (n - 1) and the azimuth phi_i = pi (3 - sqrt 5) i (the golden angle), i = 0 .. n - 1:
    d_i = (rho_i cos phi_i, rho_i sin phi_i, z_i) with rho_i = sqrt(1 - z_i^2). Direction 0 is +z and
    direction n - 1 is -z exactly; every cap of area 4 pi / n holds about one direction.

    Raises
    ------
    InvalidDirection
        When ``n`` < 2.
    """
    if int(n) != n or n < 2:
        raise InvalidDirection(f"a Fibonacci lattice needs at least 2 directions, got {n}")
    i = np.arange(int(n), dtype=float)
    z = 1.0 - 2.0 * i / (n - 1)
    z[0], z[-1] = 1.0, -1.0
    phi = np.pi * (3.0 - 5.0**0.5) * i
    rho = np.sqrt(np.clip(1.0 - z**2, 0.0, None))
    out = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])
    out[[0, -1], :2] = 0.0
    return out
