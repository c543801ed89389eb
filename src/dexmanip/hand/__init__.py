"""Hands: loading a model (URDF, xacro, MJCF), its fingers, couplings and kinematics."""

from .model import LOCAL_WORLD_ALIGNED, Finger, Hand, load_hand

__all__ = ["LOCAL_WORLD_ALIGNED", "Finger", "Hand", "load_hand"]
