"""Closest points of link centre-line segments (vectorised): segment-segment and point-segment distances.

The centre-line model of the optimiser for a hand without collision geometry
(:mod:`dexmanip.studies.optimize.constraints`): Ericson, Real-Time Collision Detection, 5.1.9 (segments) and
the clamped projection onto a segment (a point).
"""

from __future__ import annotations

import numpy as np

__all__: list[str] = []


def _segment_segment(
    p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segments [p1, q1] and [p2, q2] (..., 3): (distance, s, t, unit c1 - c2).

    Ericson, Real-Time Collision Detection, 5.1.9 (the clamped solution, degenerate segments included).
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    tiny = 1e-18
    a_ok, e_ok = a > tiny, e > tiny
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > tiny * np.maximum(a * e, tiny), np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = np.where(e_ok, (b * s + f) / np.where(e_ok, e, 1.0), 0.0)
        s_lo = np.clip(-c / np.where(a_ok, a, 1.0), 0.0, 1.0)
        s_hi = np.clip((b - c) / np.where(a_ok, a, 1.0), 0.0, 1.0)
    s = np.where(t < 0.0, s_lo, np.where(t > 1.0, s_hi, s))
    t = np.clip(t, 0.0, 1.0)
    # degenerate segments
    s = np.where(~a_ok, 0.0, np.where(~e_ok, s_lo, s))
    t = np.where(~e_ok, 0.0, np.where(~a_ok, np.clip(f / np.where(e_ok, e, 1.0), 0.0, 1.0), t))
    c1 = p1 + d1 * s[..., None]
    c2 = p2 + d2 * t[..., None]
    diff = c1 - c2
    dist = np.linalg.norm(diff, axis=-1)
    u = np.divide(diff, dist[..., None], out=np.zeros_like(diff), where=dist[..., None] > 1e-15)
    return dist, s, t, u


def _point_segment(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance from point c (3,) to segments [a, b] (..., 3): (distance, t, unit x* - c)."""
    ab = b - a
    L2 = np.einsum("...i,...i", ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(L2 > 1e-18, np.clip(np.einsum("...i,...i", c - a, ab) / np.where(L2 > 0, L2, 1.0), 0, 1), 0.0)
    x = a + ab * t[..., None]
    diff = x - c
    dist = np.linalg.norm(diff, axis=-1)
    u = np.divide(diff, dist[..., None], out=np.zeros_like(diff), where=dist[..., None] > 1e-15)
    return dist, t, u
