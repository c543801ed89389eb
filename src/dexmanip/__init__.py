"""dexmanip: task-oriented grasp analysis of multi-fingered hands (directional manipulability).

Conventions (used in every module):

- SI units: metres, radians, newtons; degrees only in human-facing output.
- The world frame is the hand model's universe, which for a fixed-base hand is the palm frame {B}.
  ``oMf`` (Pinocchio's name) is the placement of frame f in the world.
- Twists are [v; w] and wrenches [f; m] (linear first), in world axes, at a named point.
  Jacobians are Pinocchio frame Jacobians in ``LOCAL_WORLD_ALIGNED``.
- Vector names carry frame and points: ``p_world_contact`` is the contact's position in the world frame,
  ``r_com_contact`` the vector from the object's centre of mass to the contact.
"""

from .analysis import GraspAnalysis, analyze
from .contacts import Contact
from .errors import (
    ConfigurationError,
    DexmanipError,
    FingerNotFound,
    FrameNotFound,
    GraspSpecError,
    InvalidDirection,
    ModelLoadError,
    SingularGrasp,
    UnreachableContact,
    VisualizationError,
)
from .grasp import Grasp
from .hand import LOCAL_WORLD_ALIGNED, Finger, Hand, load_hand
from .ik import IKResult, solve_position_ik
from .objects import GraspedObject

__version__ = "0.1.0"

__all__ = [
    "LOCAL_WORLD_ALIGNED",
    "ConfigurationError",
    "Contact",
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
    "InvalidDirection",
    "ModelLoadError",
    "SingularGrasp",
    "UnreachableContact",
    "VisualizationError",
    "__version__",
    "analyze",
    "load_hand",
    "solve_position_ik",
]
