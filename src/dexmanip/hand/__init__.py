"""Hands: loading a model (URDF, xacro, MJCF), its fingers, couplings and kinematics."""

from .configuration import LOCAL_WORLD_ALIGNED, Configuration
from .loading import load_hand
from .model import Finger, Hand, HandOrigin

__all__ = ["LOCAL_WORLD_ALIGNED", "Configuration", "Finger", "Hand", "HandOrigin", "load_hand"]
