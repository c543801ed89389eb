"""The shapes a collision check measures: coal shapes of the hand's geometry and of the object.

- :func:`collision_shapes`: a mesh becomes its convex hull (qhull, coal's ``buildConvexHull``), as MuJoCo
  collides it; a non-convex URDF mesh (:func:`mesh_is_convex`, trimesh's dihedral-angle test) also keeps
  its triangles for the object. Other shapes are measured as they are.
- :func:`object_shape`: the object as a coal ``Sphere``, ``Box`` or ``Cylinder`` in its own frame.
- :func:`tighten`: signed distances, GJK to :data:`GJK_TOLERANCE`, EPA to :data:`EPA_TOLERANCE`.
- :func:`finger_membership`: which finger owns each geometry object (None for the palm).

:mod:`dexmanip.geometry_collision` (the report) and :mod:`dexmanip.tangency` (placement) measure with these.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from .hand import Hand
from .hand.tips import convex_hull
from .objects import GraspedObject

#: Tolerance of coal's GJK and EPA iterations (pairs without a closed form: cylinders, boxes, hulls).
GJK_TOLERANCE = 1e-9
#: EPA's tolerance [m] for penetration depths (see :func:`tighten`).
EPA_TOLERANCE = 1e-7


def finger_membership(hand: Hand, geometry_model: pin.GeometryModel) -> tuple[str | None, ...]:
    """The finger of each geometry object of ``geometry_model`` (None: palm, shared joints, unnamed fingers).

    Rule (module docstring): walk up from the object's parent joint to the first joint that exactly one
    finger lists in its ``joint_names``; that finger owns the object.
    """
    model = hand.model
    own = _own_joints(hand)
    out: list[str | None] = []
    for g in geometry_model.geometryObjects:
        j = int(g.parentJoint)
        while j > 0 and j not in own:
            j = int(model.parents[j])
        out.append(own.get(j))
    return tuple(out)


def _own_joints(hand: Hand) -> dict[int, str]:
    """Joint id -> the finger that alone lists it."""
    owners: dict[int, list[str]] = {}
    for f in hand.fingers:
        for name in f.joint_names:
            owners.setdefault(int(hand.model.getJointId(name)), []).append(f.name)
    return {j: names[0] for j, names in owners.items() if len(names) == 1}


def object_shape(obj: GraspedObject) -> coal.ShapeBase:
    """The coal shape of an object in its own frame {C}: ``Sphere(R)``, ``Box(size)``, ``Cylinder(R, L)`` along z."""
    if obj.shape == "sphere":
        return coal.Sphere(float(obj.radius))
    if obj.shape == "box":
        assert obj.size is not None
        return coal.Box(*(float(s) for s in obj.size))
    return coal.Cylinder(float(obj.radius), float(obj.length))


def collision_shapes(
    geometry: coal.CollisionGeometry, hull_only: bool
) -> tuple[coal.CollisionGeometry, coal.CollisionGeometry | None]:
    """(the shape measured against other fingers, the triangles measured against the object or None).

    A mesh becomes its convex hull (qhull); a non-convex mesh of a URDF keeps its triangles for the object
    (module docstring). Other shapes are returned as they are.
    """
    if not isinstance(geometry, coal.BVHModelBase):
        return geometry, None
    hull = convex_hull(geometry)
    if hull is None:  # flat, or a hull coal cannot hold: its triangles serve for both
        return geometry, None
    if hull_only or mesh_is_convex(geometry):
        return hull, None
    return hull, geometry


def mesh_is_convex(mesh: coal.BVHModelBase) -> bool:
    """True when the triangle mesh bounds a convex solid (trimesh's test of every edge's dihedral angle)."""
    import trimesh  # only for URDF meshes: kept off the import path of the others

    faces = np.array([[t[0], t[1], t[2]] for t in map(mesh.tri_indices, range(mesh.num_tris))], dtype=np.int64)
    vertices = np.asarray(mesh.vertices(), dtype=float)
    return bool(trimesh.Trimesh(vertices, faces, process=True).is_convex)


def tighten(request: coal.DistanceRequest) -> coal.DistanceRequest:
    """Ask coal for signed distances, GJK to :data:`GJK_TOLERANCE` and EPA to :data:`EPA_TOLERANCE`.

    Coal's default GJK tolerance (1e-6) leaves up to 1 um; its EPA returns -DBL_MAX on deep cylinder overlaps
    at 1e-9 (48 of 1,051 random overlapping pairs of the built-in hand), never at 1e-7.
    """
    request.enable_signed_distance = True
    request.gjk_tolerance = GJK_TOLERANCE
    request.epa_tolerance = EPA_TOLERANCE
    return request
