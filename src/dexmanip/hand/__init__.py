"""Hands: loading a model (URDF, xacro, MJCF), its fingers, couplings and kinematics."""

from .configuration import LOCAL_WORLD_ALIGNED, Configuration
from .model import Finger, Hand, HandOrigin, load_hand

__all__ = ["LOCAL_WORLD_ALIGNED", "Configuration", "Finger", "Hand", "HandOrigin", "load_hand"]
