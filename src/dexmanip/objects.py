"""Grasped objects: shape, pose, surface distance and outward normals.

The object frame {C} has its origin at the object's centre of mass C. ``position`` is C in the world
frame [m]; ``rotation`` maps object-frame vectors to world axes:
``p_world = position + rotation @ p_object``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .errors import ConfigurationError, UnknownChoice, check_finite

SHAPES = ("sphere", "box", "cylinder")


@dataclass(frozen=True)
class GraspedObject:
    """A rigid object (sphere, box or cylinder) with its CoM at the geometric centre.

    A sphere needs ``radius``, a box ``size`` (full edge lengths), a cylinder ``radius`` and ``length``
    (along the object's z axis).

    Attributes
    ----------
    shape
        ``"sphere"``, ``"box"`` or ``"cylinder"``.
    position
        CoM in the world frame [m], shape (3,).
    rotation
        Object-to-world rotation, shape (3, 3).
    radius, size, length
        Dimensions [m] as the shape needs them.
    """

    shape: str
    position: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    radius: float = 0.0
    size: np.ndarray | None = None
    length: float = 0.0

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise UnknownChoice("object shape", self.shape, SHAPES)
        pos = check_finite("object position", self.position).reshape(-1)
        rot = check_finite("object rotation", self.rotation)
        if pos.shape != (3,) or rot.shape != (3, 3):
            raise ConfigurationError("object position must be (3,) and rotation (3, 3)")
        if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
            raise ConfigurationError("object rotation is not a rotation matrix")
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "rotation", rot)
        if self.shape in ("sphere", "cylinder") and not (np.isfinite(self.radius) and self.radius > 0):
            raise ConfigurationError(f"{self.shape} radius must be > 0 [m], got {self.radius}")
        if self.shape == "cylinder" and not (np.isfinite(self.length) and self.length > 0):
            raise ConfigurationError(f"cylinder length must be > 0 [m], got {self.length}")
        if self.shape == "box":
            size = check_finite("box size", self.size if self.size is not None else []).reshape(-1)
            if size.shape != (3,) or np.any(size <= 0):
                raise ConfigurationError(f"box size must be 3 positive lengths [m], got {size.tolist()}")
            object.__setattr__(self, "size", size)

    @classmethod
    def sphere(cls, radius: float, position: np.ndarray, rotation: np.ndarray | None = None) -> GraspedObject:
        """A sphere of ``radius`` [m] centred at ``position`` (world frame) [m]."""
        return cls("sphere", np.asarray(position, float), np.eye(3) if rotation is None else rotation, radius)

    @staticmethod
    def rotation_from_rpy(rpy: np.ndarray) -> np.ndarray:
        """Rotation matrix from roll, pitch, yaw [rad] (URDF convention, R = Rz(y) Ry(p) Rx(r))."""
        r = check_finite("orientation_rpy", rpy).reshape(-1)
        return np.array(pin.rpy.rpyToMatrix(r[0], r[1], r[2]))

    def to_world(self, p_object: np.ndarray) -> np.ndarray:
        """World coordinates [m] of points given in the object frame [m], shape (..., 3)."""
        return self.position + np.asarray(p_object, float) @ self.rotation.T

    def to_object(self, p_world: np.ndarray) -> np.ndarray:
        """Object-frame coordinates [m] of world points [m], shape (..., 3)."""
        return (np.asarray(p_world, float) - self.position) @ self.rotation

    def signed_distance_object(self, p_object: np.ndarray) -> np.ndarray:
        """Signed distance [m] of object-frame points to the surface: > 0 outside, < 0 inside."""
        p = np.asarray(p_object, float)
        if self.shape == "sphere":
            return np.linalg.norm(p, axis=-1) - self.radius
        if self.shape == "box":
            assert self.size is not None
            q = np.abs(p) - self.size / 2.0
            outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
            inside = np.minimum(np.max(q, axis=-1), 0.0)
            return outside + inside
        # cylinder along z
        d = np.stack([np.linalg.norm(p[..., :2], axis=-1) - self.radius, np.abs(p[..., 2]) - self.length / 2], -1)
        return np.minimum(np.max(d, axis=-1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=-1)

    def signed_distance(self, p_world: np.ndarray) -> np.ndarray:
        """Signed distance [m] of world points to the surface: > 0 outside, < 0 inside."""
        return self.signed_distance_object(self.to_object(p_world))

    def normal_object(self, p_object: np.ndarray) -> np.ndarray:
        """Outward unit normal (object frame) at the surface point nearest ``p_object``, shape (3,)."""
        p = check_finite("surface point", p_object).reshape(3)
        if self.shape == "sphere":
            n = p
        else:  # gradient of the signed distance by central differences (exact away from edges)
            h = 1e-7
            n = np.array(
                [
                    (self.signed_distance_object(p + h * e) - self.signed_distance_object(p - h * e)) / (2 * h)
                    for e in np.eye(3)
                ]
            )
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            raise ConfigurationError(f"no outward normal at object point {p.tolist()} (the centre)")
        return n / norm

    def normal(self, p_world: np.ndarray) -> np.ndarray:
        """Outward unit normal in world axes at the surface point nearest ``p_world``."""
        return self.rotation @ self.normal_object(self.to_object(p_world))

    def normals(self, p_world: np.ndarray) -> np.ndarray:
        """Outward unit normals in world axes at many points (..., 3), vectorised.

        The gradient of the signed distance: exact for a sphere, central differences (step 1e-7 m) for a
        box or cylinder (exact away from edges). A point at a sphere's centre gets NaN.
        """
        p = self.to_object(np.asarray(p_world, dtype=float))
        if self.shape == "sphere":
            n = p
        else:
            h = 1e-7
            n = np.stack(
                [
                    (self.signed_distance_object(p + h * e) - self.signed_distance_object(p - h * e)) / (2 * h)
                    for e in np.eye(3)
                ],
                axis=-1,
            )
        norm = np.linalg.norm(n, axis=-1, keepdims=True)
        n = np.divide(n, norm, out=np.full_like(n, np.nan), where=norm > 1e-12)
        return n @ self.rotation.T

    @property
    def characteristic_length(self) -> float:
        """The object's size for torque scaling [m]: a sphere's or cylinder's radius, half a box's diagonal."""
        if self.shape == "box":
            return float(np.linalg.norm(np.asarray(self.size, dtype=float)) / 2)
        return float(self.radius)

    def describe(self) -> str:
        """One-line summary with dimensions in millimetres."""
        c = ", ".join(f"{x * 1e3:.3f}" for x in self.position)
        if self.shape == "sphere":
            dims = f"radius {self.radius * 1e3:.3f} mm"
        elif self.shape == "cylinder":
            dims = f"radius {self.radius * 1e3:.3f} mm, length {self.length * 1e3:.3f} mm"
        else:
            assert self.size is not None
            dims = "size " + " x ".join(f"{s * 1e3:.3f}" for s in self.size) + " mm"
        return f"{self.shape} ({dims}) centred at [{c}] mm"
