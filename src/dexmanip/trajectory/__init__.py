"""A known object trajectory: the object moves along a path, the contacts stay, the posture follows.

- :mod:`~dexmanip.trajectory.path`: object poses (world frame), straight-line / constant-axis
  interpolation, tangents t_k and arc length;
- :mod:`~dexmanip.trajectory.follow`: :func:`trajectory_problem` (build) and :func:`follow` (solve): IK
  from waypoint to waypoint, M along the tangent, quality, joint-limit margins, collisions, and the first
  failing waypoint with its reason.

The package itself can be called: ``dexmanip.trajectory(source, ...)`` is :func:`dexmanip.api.trajectory`
(a trajectory file, or a built problem)::

    import dexmanip as dm

    result = dm.trajectory("models/trajectories/push_x.yaml")
    print(result.completed, result.min_M_tangent)        # M_v along the path's tangent [m^2]
"""

from __future__ import annotations

import sys
import types
from typing import Any

from .follow import TrajectoryProblem, TrajectoryResult, Waypoint, follow, trajectory_problem
from .path import straight_path

__all__ = ["TrajectoryProblem", "TrajectoryResult", "Waypoint", "follow", "straight_path", "trajectory_problem"]


class _CallablePackage(types.ModuleType):
    """The package, callable as :func:`dexmanip.api.trajectory` (the package and the function share a name)."""

    def __call__(self, *args: Any, **kwargs: Any) -> TrajectoryResult:
        from ..api import trajectory

        return trajectory(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
