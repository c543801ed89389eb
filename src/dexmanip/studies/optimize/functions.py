"""The local solve's functions at any joints, for checking them: values, gradients, constraints.

:func:`task_values` and :func:`task_gradient` evaluate M(p_j) and dM(p_j)/dq at one posture;
:class:`LocalFunctions` holds one problem's evaluator and gives every constraint function by name.
"""

from __future__ import annotations

import numpy as np

from ...errors import ConfigurationError, UnknownChoice
from .constraints import (
    couplings,
    finger_distances,
    geometry_constraints,
    object_clearance,
    regions,
    stability,
    surface,
)
from .evaluator import _Evaluator, _Kin
from .problem import OptimizationProblem

__all__ = ["CONSTRAINT_FUNCTIONS", "LocalFunctions", "task_gradient", "task_values"]


def task_values(problem: OptimizationProblem, q: np.ndarray) -> np.ndarray:
    """M(p_j) at joints q with each contact at its link point (not placed on the surface), (m,).

    Every direction of the problem, in order (through the one assembly).
    """
    return LocalFunctions(problem).values(q)[0]


def task_gradient(problem: OptimizationProblem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M(p_j) (m,) and dM(p_j)/dq (m, n) at joints q [rad], each contact at its link point.

    Exact (:func:`metric_gradient`, Pinocchio's kinematic Hessians) where the assembly takes its fast path;
    central differences (step ``FD_STEP_Q``) through one batched assembly elsewhere. Units: the metric's per
    radian.
    """
    f = LocalFunctions(problem)
    kin, vals, fast = f._at(q)
    return vals[f._rows], f._ev.gradient(kin, vals, fast)[f._rows]


CONSTRAINT_FUNCTIONS = ("surface", "couplings", "regions", "object", "fingers", "geometry", "stability")


class LocalFunctions:
    """The local solve's functions of one problem at any joints q [rad], for checking them.

    The evaluator the local solve uses (its own Pinocchio data and collision checker), with each contact at
    its link point c_i(q) (not placed on the surface): M(p_j; q) along every task direction of the problem,
    in order, through the one assembly; dM(p_j)/dq, exact or by central differences; and each constraint
    function of the local solve with its exact Jacobian in q (see :mod:`dexmanip.studies.optimize`).

    Parameters
    ----------
    problem
        The optimisation (:func:`~dexmanip.studies.optimize.optimization_problem`).
    """

    def __init__(self, problem: OptimizationProblem) -> None:
        self.problem = problem
        self._ev = _Evaluator(problem)
        self._rows = [int(np.argmax(np.abs(self._ev.axes @ d))) for d in problem.directions]

    @property
    def uses_geometry(self) -> bool:
        """True when the hand has collision geometry (it then replaces the link centre lines)."""
        return self._ev.geometry

    def values(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        """M(p_j) at q, shape (m,), and whether the assembly took its exact (fast) path there."""
        _, vals, fast = self._at(q)
        return vals[self._rows], fast

    def _at(self, q: np.ndarray) -> tuple[_Kin, np.ndarray, bool]:
        """Kinematics at q, M along the unique axes (m_u,), and whether the assembly took its fast path."""
        kin = self._ev.kin(np.asarray(q, float))
        vals, fast = self._ev.values_at(kin.J[None], kin.p[None], kin.normals[None])
        return kin, vals[0], bool(fast[0])

    def gradient(self, q: np.ndarray, method: str = "auto") -> np.ndarray:
        """dM(p_j)/dq at q, shape (m, n), in the metric's units per radian.

        Parameters
        ----------
        q
            Joints [rad], (n,).
        method
            ``"exact"``: :func:`metric_gradient` with Pinocchio's kinematic Hessians (only where the assembly
            takes its fast path); ``"differences"``: central differences of step ``FD_STEP_Q`` in one batched
            assembly, (M(q + h e_k) - M(q - h e_k)) / 2h; ``"auto"``: exact where possible, as
            :func:`task_gradient` and the local solve.

        Raises
        ------
        ConfigurationError
            An unknown method, or ``"exact"`` where the assembly does not take its fast path.
        """
        if method not in ("auto", "exact", "differences"):
            raise ConfigurationError(f"method {method!r} unknown; expected auto, exact or differences")
        kin, vals, fast = self._at(q)
        if method == "exact" and not fast:
            raise ConfigurationError("the exact gradient needs the assembly's fast path, which it does not take here")
        exact = fast if method == "auto" else method == "exact"
        return self._ev.gradient(kin, vals, exact)[self._rows]

    def constraint(self, name: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One constraint function at q: its values (r,) and its Jacobian (r, n), lengths divided by L.

        Parameters
        ----------
        name
            One of :data:`CONSTRAINT_FUNCTIONS`: ``"surface"`` sdf(c_i) / L (= 0 on the surface);
            ``"regions"`` the azimuth and elevation bounds of the restricted regions [rad]; ``"object"``
            every moving link segment against the object (a segment ending at a contact: the half-space of
            its tangent plane; centre lines also where collision geometry replaces them in the local solve);
            ``"fingers"`` the centre-line distance minus 2 ``link_radius`` of every segment pair of different
            fingers (also with collision geometry); ``"geometry"`` the collision geometry's signed distances
            (empty without geometry); ``"stability"`` the smallest facet offset g of conv(W) (epsilon when
            positive), before the margin ``min_quality + FORCE_CLOSURE_MARGIN``. Each is >= 0 when satisfied.
        q
            Joints [rad], (n,).

        Raises
        ------
        ConfigurationError
            An unknown name.
        """
        ev = self._ev
        kin = ev._kinematics(np.asarray(q, float))
        if name == "surface":
            return surface(ev, kin)
        if name == "couplings":
            return couplings(ev, kin)
        if name == "regions":
            return regions(ev, kin)
        if name == "object":
            return object_clearance(ev, kin, all_segments=True)
        if name == "fingers":
            return finger_distances(ev, kin, always=True)
        if name == "geometry":
            return geometry_constraints(ev, kin)
        if name == "stability":
            g, grad, _ = stability(ev, kin)
            return np.array([g]), grad[None, :]
        raise UnknownChoice("constraint", name, list(CONSTRAINT_FUNCTIONS))
