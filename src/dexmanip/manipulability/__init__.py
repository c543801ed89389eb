"""Manipulability: quadratic forms with explicit reachable subspaces, and the one metric assembly."""

from .form import RANK_RTOL, SUBSPACE_TOL, TIE_RTOL, Ellipsoid, Extrema, Form, canonical_signs, extrema

__all__ = [
    "RANK_RTOL",
    "SUBSPACE_TOL",
    "TIE_RTOL",
    "Ellipsoid",
    "Extrema",
    "Form",
    "canonical_signs",
    "extrema",
]
