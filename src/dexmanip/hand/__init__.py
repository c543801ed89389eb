"""Hands: loading a model (URDF, xacro, MJCF), its fingers, couplings and kinematics."""

from .configuration import LOCAL_WORLD_ALIGNED, Configuration
from .loading import load_hand
from .model import Finger, Hand, HandOrigin
from .policy import ModelPolicy, model_policy, using_policy

__all__ = [
    "LOCAL_WORLD_ALIGNED",
    "Configuration",
    "Finger",
    "Hand",
    "HandOrigin",
    "ModelPolicy",
    "load_hand",
    "model_policy",
    "using_policy",
]
