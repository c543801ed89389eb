"""Touching shapes: the solid part of a link that meets the object, and where it touches.

A contact on a link with geometry is where that geometry touches the object, not a point fixed in the
link. This module gives each such link a :class:`TouchShape`: the union G of the convex pieces of the
link's geometry (the collision geometry, else the visual geometry), in the link frame, with its support
function

    s_G(u) = argmax_{x in G} u . x          (u a unit direction in the link frame),

the point of G farthest along u. For a convex object whose outward unit normal at the contact point c
is n (world axes), the link touches the object tangentially at c exactly when

    p_world_link + R_world_link s_G(-R_world_link^T n) = c,

that is when G's farthest point towards the object lies on c: then G lies in the half-space
n . (x - c) >= 0 and the object in n . (x - c) <= 0, so their signed distance is 0 and c is the
closest-point pair. Inverse kinematics (:mod:`dexmanip.ik`) solves this condition; the contact point
attached to the link for the Jacobians is s_G at the solution.

Pieces and their support points, in each piece's own frame (coal's conventions, axes along z):
sphere r u; capsule (0, 0, sgn(u_z) h) + r u; box (sgn(u_i) a_i); cylinder (0, 0, sgn(u_z) h) + r u_xy /
|u_xy|; ellipsoid a^2 u / |a u|; a mesh or convex its vertex of largest projection (the support of its
convex hull, which is how MuJoCo collides meshes). Ties (|u_i| below :data:`TIE_RELATIVE` of the unit
direction) pick the centre of the face, edge or cap, so rounding does not move the point.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..errors import ModelLoadError

#: Direction components at or below this (of a unit vector) count as zero in a support point.
TIE_RELATIVE = 1e-9

#: A tip frame with no geometry of its own touches with the geometry of the links it is fixed to only
#: when its origin lies within this fraction of that geometry's size of it (inside, or on its surface up
#: to rounding); farther out, the frame marks a point contact in free space (:func:`origin_distance`).
ON_SHAPE_RELATIVE = 0.02


@dataclass(frozen=True, eq=False)
class TouchPiece:
    """One convex piece of a touching shape, placed in the link frame.

    Attributes
    ----------
    name
        The geometry object's name.
    kind
        ``"points"`` (sphere, capsule, box, mesh: a vertex set swept by ``radius``), ``"cylinder"`` or
        ``"ellipsoid"``.
    R_link_piece, p_link_piece
        Rotation (3, 3) and position (3,) [m] of the piece's frame in the link frame.
    vertices
        ``"points"``: the vertices of the swept core, piece frame [m], shape (k, 3).
    radius
        Swept radius [m] (``"points"``, ``"cylinder"``), 0 otherwise.
    half_length
        Cylinder half length [m].
    radii
        Ellipsoid radii [m], shape (3,).
    """

    name: str
    kind: str
    R_link_piece: np.ndarray
    p_link_piece: np.ndarray
    vertices: np.ndarray
    radius: float = 0.0
    half_length: float = 0.0
    radii: np.ndarray | None = None

    @functools.cached_property
    def _tie_tolerance(self) -> float:
        """Projections within this of the largest tie [m]: TIE_RELATIVE of the vertices' span (computed once)."""
        return TIE_RELATIVE * max(_span(self.vertices), 1e-12)

    def support(self, u_link: np.ndarray) -> np.ndarray:
        """Support points of the piece along unit directions ``u_link`` (N, 3), link frame [m], (N, 3)."""
        u = u_link @ self.R_link_piece  # rows: R^T u
        if self.kind == "points":
            proj = u @ self.vertices.T  # (N, k)
            best = proj.max(axis=1, keepdims=True)
            tie = np.abs(proj - best) <= self._tie_tolerance
            s = (tie @ self.vertices) / tie.sum(axis=1, keepdims=True)  # the mean of the tied vertices
            s = s + self.radius * u
        elif self.kind == "cylinder":
            z = np.where(np.abs(u[:, 2]) <= TIE_RELATIVE, 0.0, np.sign(u[:, 2])) * self.half_length
            r = np.hypot(u[:, 0], u[:, 1])
            scale = np.where(r <= TIE_RELATIVE, 0.0, self.radius / np.where(r == 0, 1.0, r))
            s = np.column_stack([u[:, 0] * scale, u[:, 1] * scale, z])
        else:
            assert self.radii is not None
            a2 = self.radii**2
            s = a2 * u / np.sqrt((u * u) @ a2)[:, None]
        return s @ self.R_link_piece.T + self.p_link_piece


@dataclass(frozen=True, eq=False)
class TouchShape:
    """The touching shape of a link: the union of its convex pieces (link frame).

    Attributes
    ----------
    link
        The link (frame) name.
    pieces
        The convex pieces.
    source
        ``"collision geometry"`` or ``"visual geometry"``.
    """

    link: str
    pieces: tuple[TouchPiece, ...]
    source: str

    def support(self, u_link: np.ndarray) -> np.ndarray:
        """s_G(u) of the union: each piece's support point, the farthest along u winning, (N, 3) [m].

        ``u_link`` is (N, 3) or (3,) (then the result is (3,)); rows need not be normalised.
        """
        u = np.asarray(u_link, dtype=float)
        single = u.ndim == 1
        u = np.atleast_2d(u)
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        cands = np.stack([p.support(u) for p in self.pieces])  # (P, N, 3)
        scores = np.einsum("pnk,nk->pn", cands, u)
        best = np.argmax(scores, axis=0)
        out = cands[best, np.arange(len(u))]
        return out[0] if single else out


def _span(vertices: np.ndarray) -> float:
    return float(np.ptp(vertices, axis=0).max()) if len(vertices) > 1 else 0.0


def touch_piece(name: str, geometry: coal.CollisionGeometry, linkMg: pin.SE3) -> TouchPiece:
    """The :class:`TouchPiece` of a coal geometry placed at ``linkMg`` in the link frame.

    Raises
    ------
    ModelLoadError
        A geometry without a support point here (plane, half-space, height field, octree, cone), or a mesh
        without vertices.
    """
    R, t = np.array(linkMg.rotation, dtype=float), np.array(linkMg.translation, dtype=float)
    swept = float(geometry.getSweptSphereRadius()) if isinstance(geometry, coal.ShapeBase) else 0.0  # BVH: none
    if isinstance(geometry, (coal.BVHModelBase, coal.ConvexBase)):
        pts = np.asarray(geometry.vertices() if isinstance(geometry, coal.BVHModelBase) else geometry.points())
        if pts.size == 0:
            raise ModelLoadError(f"geometry {name!r}: mesh has no vertices")
        return TouchPiece(name, "points", R, t, np.array(pts, dtype=float).reshape(-1, 3), swept)
    if isinstance(geometry, coal.Sphere):
        return TouchPiece(name, "points", R, t, np.zeros((1, 3)), float(geometry.radius) + swept)
    if isinstance(geometry, coal.Capsule):
        h = float(geometry.halfLength)
        return TouchPiece(name, "points", R, t, np.array([[0, 0, -h], [0, 0, h]], float), geometry.radius + swept)
    if isinstance(geometry, coal.Box):
        a = np.asarray(geometry.halfSide, dtype=float)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * a
        return TouchPiece(name, "points", R, t, corners, swept)
    if isinstance(geometry, coal.Cylinder) and swept == 0.0:
        return TouchPiece(
            name, "cylinder", R, t, np.zeros((0, 3)), float(geometry.radius), half_length=float(geometry.halfLength)
        )
    if isinstance(geometry, coal.Ellipsoid) and swept == 0.0:
        return TouchPiece(name, "ellipsoid", R, t, np.zeros((0, 3)), radii=np.asarray(geometry.radii, dtype=float))
    raise ModelLoadError(
        f"geometry {name!r}: no support point for {type(geometry).__name__}; a touching link's geometry must "
        "be a sphere, capsule, box, cylinder, ellipsoid or mesh"
    )


def touch_shape(
    model: pin.Model, geometry_model: pin.GeometryModel, link: str, ids: tuple[int, ...], source: str
) -> TouchShape:
    """The touching shape of ``link`` from the geometry objects ``ids`` of ``geometry_model`` (all on its joint).

    Each object's placement in the link frame is linkMg = (jMlink)^-1 jMg, with jMlink the link frame's
    placement in its parent joint's frame and jMg the object's.
    """
    jMlink = model.frames[model.getFrameId(link)].placement
    pieces = []
    for i in ids:
        g = geometry_model.geometryObjects[i]
        pieces.append(touch_piece(str(g.name), g.geometry, jMlink.actInv(g.placement)))
    return TouchShape(link, tuple(pieces), source)


def origin_distance(
    model: pin.Model, geometry_model: pin.GeometryModel, link: str, ids: tuple[int, ...]
) -> tuple[float, float]:
    """Signed distance [m] from the origin of frame ``link`` to the union of objects ``ids``, and their size [m].

    The distance is coal's signed distance between each object (a mesh by its convex hull) and a point
    at the frame's origin, the smallest over the objects (<= 0 inside); the size is the largest edge of
    the objects' local bounding boxes. Both are fixed in the parent joint's frame (the objects and the
    frame move together), so no configuration is needed.
    """
    jMlink = model.frames[model.getFrameId(link)].placement
    point, at = coal.Sphere(1e-12), coal.Transform3s(np.eye(3), np.array(jMlink.translation, dtype=float))
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    best, size = np.inf, 0.0
    for i in ids:
        g = geometry_model.geometryObjects[i]
        geometry = g.geometry
        if isinstance(geometry, coal.BVHModelBase):  # its hull when coal can build one, else its triangles
            geometry = convex_hull(geometry) or geometry
        geometry.computeLocalAABB()
        box = geometry.aabb_local
        size = max(size, float(np.max(np.asarray(box.max_) - np.asarray(box.min_))))
        place = coal.Transform3s(np.array(g.placement.rotation), np.array(g.placement.translation))
        d = coal.distance(geometry, place, point, at, request, coal.DistanceResult())
        best = min(best, float(d))
    return best, size


#: coal keeps a hull vertex's neighbours in 8 bits: a hull with a vertex of more neighbours is refused by
#: coal ("Too many neighbors"), and a flat vertex set crashes its qhull call.
HULL_MAX_NEIGHBOURS = 255


def convex_hull(mesh: coal.BVHModelBase) -> coal.ConvexBase | None:
    """The mesh's convex hull as coal builds it (qhull, on a copy: the mesh is not changed), or None.

    None for a mesh coal cannot hull: fewer than 4 vertices, a flat one (rank < 3: scipy's qhull says so
    first, where coal's would crash the process), or one whose hull has a vertex with more than
    :data:`HULL_MAX_NEIGHBOURS` neighbours (a fan of 300 triangles about one vertex). Callers then measure
    the triangles themselves.
    """
    from scipy.spatial import ConvexHull, QhullError

    vertices = np.asarray(mesh.vertices(), dtype=float).reshape(-1, 3)
    if len(vertices) < 4:
        return None
    try:
        hull = ConvexHull(vertices)
    except (QhullError, ValueError):
        return None
    neighbours: dict[int, set[int]] = {}
    for a, b, c in hull.simplices:
        for i, j in ((a, b), (b, c), (c, a)):
            neighbours.setdefault(int(i), set()).add(int(j))
            neighbours.setdefault(int(j), set()).add(int(i))
    if max(len(n) for n in neighbours.values()) > HULL_MAX_NEIGHBOURS:
        return None
    copy = mesh.clone()
    copy.buildConvexHull(True, "Qt")
    return copy.convex
