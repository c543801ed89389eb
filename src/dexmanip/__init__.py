"""dexmanip: task-oriented grasp analysis of multi-fingered hands (directional manipulability).

Conventions (used in every module):

- SI units: metres, radians, newtons; degrees only in human-facing output.
- The world frame is the hand model's world frame, which for a fixed-base hand is the palm frame {B}
  (for an MJCF file: the MJCF world frame). ``oMf`` (Pinocchio's name) is the placement of frame f in the
  world.
- Twists are [v; w] and wrenches [f; m] (linear first), in world axes, at a named point.
  Jacobians are Pinocchio frame Jacobians in ``LOCAL_WORLD_ALIGNED``.
- Vector names carry frame and points: ``p_world_contact`` is the contact's position in the world frame,
  ``r_com_contact`` the vector from the object's centre of mass to the contact.

The public API is imported lazily (``import dexmanip`` costs next to nothing; the first use of a name
loads what it needs).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.2.0"

_EXPORTS = {
    "LOCAL_WORLD_ALIGNED": "dexmanip.hand",
    "Configuration": "dexmanip.hand.configuration",
    "Finger": "dexmanip.hand",
    "Hand": "dexmanip.hand",
    "load_hand": "dexmanip.hand",
    "Contact": "dexmanip.contacts",
    "GraspedObject": "dexmanip.objects",
    "Grasp": "dexmanip.grasp",
    "PlacedGrasp": "dexmanip.grasp",
    "place": "dexmanip.grasp",
    "GraspAnalysis": "dexmanip.analysis",
    "analyze": "dexmanip.analysis",
    "analyze_many": "dexmanip.analysis",
    "IKResult": "dexmanip.ik",
    "solve_position_ik": "dexmanip.ik",
    "Metric": "dexmanip.vocabulary",
    "ContactModel": "dexmanip.vocabulary",
    "Coupling": "dexmanip.vocabulary",
    "Status": "dexmanip.vocabulary",
    "Capacity": "dexmanip.vocabulary",
    "Shape": "dexmanip.vocabulary",
    "load_grasp": "dexmanip.api",
    "capacity": "dexmanip.capacity",
    "compare": "dexmanip.api",
    "sweep": "dexmanip.api",
    "optimize": "dexmanip.api",
    "study": "dexmanip.api",
    "trajectory": "dexmanip.trajectory",
    "CollidingGrasp": "dexmanip.errors",
    "ConfigurationError": "dexmanip.errors",
    "DexmanipError": "dexmanip.errors",
    "FingerNotFound": "dexmanip.errors",
    "FrameNotFound": "dexmanip.errors",
    "GraspSpecError": "dexmanip.errors",
    "InvalidDirection": "dexmanip.errors",
    "ModelLoadError": "dexmanip.errors",
    "NotWithinJointLimits": "dexmanip.errors",
    "OutputError": "dexmanip.errors",
    "InputFileError": "dexmanip.errors",
    "UnknownChoice": "dexmanip.errors",
    "UnreachableContact": "dexmanip.errors",
    "VisualizationError": "dexmanip.errors",
}

__all__ = [
    "LOCAL_WORLD_ALIGNED",
    "Capacity",
    "CollidingGrasp",
    "Configuration",
    "ConfigurationError",
    "Contact",
    "ContactModel",
    "Coupling",
    "DexmanipError",
    "Finger",
    "FingerNotFound",
    "FrameNotFound",
    "Grasp",
    "GraspAnalysis",
    "GraspSpecError",
    "GraspedObject",
    "Hand",
    "IKResult",
    "InputFileError",
    "InvalidDirection",
    "Metric",
    "ModelLoadError",
    "NotWithinJointLimits",
    "OutputError",
    "PlacedGrasp",
    "Shape",
    "Status",
    "UnknownChoice",
    "UnreachableContact",
    "VisualizationError",
    "__version__",
    "analyze",
    "analyze_many",
    "capacity",
    "compare",
    "load_grasp",
    "load_hand",
    "optimize",
    "place",
    "solve_position_ik",
    "study",
    "sweep",
    "trajectory",
]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module = importlib.import_module(_EXPORTS[name])
        # dexmanip.capacity and dexmanip.trajectory are packages that can be called: dexmanip.capacity(grasp, d)
        value = module if name in ("capacity", "trajectory") else getattr(module, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'dexmanip' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from . import capacity, trajectory
    from .analysis import GraspAnalysis, analyze, analyze_many
    from .api import compare, load_grasp, optimize, study, sweep
    from .contacts import Contact
    from .errors import (
        ConfigurationError,
        DexmanipError,
        FingerNotFound,
        FrameNotFound,
        GraspSpecError,
        InputFileError,
        InvalidDirection,
        ModelLoadError,
        NotWithinJointLimits,
        OutputError,
        UnknownChoice,
        UnreachableContact,
        VisualizationError,
    )
    from .grasp import Grasp, PlacedGrasp, place
    from .hand import LOCAL_WORLD_ALIGNED, Finger, Hand, load_hand
    from .hand.configuration import Configuration
    from .ik import IKResult, solve_position_ik
    from .objects import GraspedObject
    from .vocabulary import Capacity, ContactModel, Coupling, Metric, Shape, Status
