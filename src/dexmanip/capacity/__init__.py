"""Directional capacities: what the hand's motors can do along a direction, exactly, under the model's limits.

- :mod:`~dexmanip.capacity.limits`: effort and velocity limits (URDF, MJCF actuators, the grasp file),
  mapped to the hand's independent coordinates z (q = q0 + B z);
- :mod:`~dexmanip.capacity.generators`: each contact's wrench generators (friction pyramids), joint torques
  and velocity rows;
- :mod:`~dexmanip.capacity.lp`: the force, moment, velocity and angular-velocity capacities along a unit
  direction at the reference point, each a linear programme; :mod:`~dexmanip.capacity.highs` solves it;
- :mod:`~dexmanip.capacity.polytope`: the force (or velocity) capacity polytope, conv of the radial points
  F(d_i) d_i over a Fibonacci lattice, with its triangles and its measured gap (an inner approximation);
- :mod:`~dexmanip.capacity.present`: tables and JSON; :mod:`~dexmanip.capacity.ranking`: a sweep's
  candidates ranked by a capacity.

The package itself can be called: ``dexmanip.capacity(grasp, direction, ...)`` is
:func:`dexmanip.api.capacity` (a grasp file or object, the direction in the world frame)::

    import dexmanip as dm

    result = dm.capacity("models/grasps/paper_s1.yaml", [0, 0, 1])
    print(result.force.value, result.force.limiting)     # [N], the joints at their effort limits
"""

from __future__ import annotations

import sys
import types
from typing import Any

from .generators import ContactBlocks, contact_blocks
from .limits import JointLimits, LimitOverrides, joint_limits
from .lp import CapacityProblem, CapacityValue, GraspCapacity, build_capacity
from .polytope import CapacityPolytope, capacity_polytope

__all__ = [
    "CapacityPolytope",
    "CapacityProblem",
    "CapacityValue",
    "ContactBlocks",
    "GraspCapacity",
    "JointLimits",
    "LimitOverrides",
    "build_capacity",
    "capacity_polytope",
    "contact_blocks",
    "joint_limits",
]


class _CallablePackage(types.ModuleType):
    """The package, callable as :func:`dexmanip.api.capacity` (the package and the function share a name)."""

    def __call__(self, *args: Any, **kwargs: Any) -> GraspCapacity:
        from ..api import capacity

        return capacity(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
