"""The hand in the viewer: its visual meshes (in the model's colours, simplified when huge), or a skeleton.

What a page embeds: mesh files come only from the model's folder and the declared package folders
(:func:`check_mesh_files`) unless the model is trusted, and ids are random (:func:`random_ids`, not
meshcat's MAC-carrying ``uuid1``). Meshes above :data:`MESH_FACE_BUDGET` triangles (all together above
:data:`TOTAL_FACE_BUDGET`) are simplified (:func:`simplify_mesh`) before being sent.
"""

from __future__ import annotations

import contextlib
import types
import uuid
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg

from ..analysis import GraspAnalysis
from ..errors import VisualizationError
from ..hand import Hand
from ..hand.mjcf import mesh_files
from .scene import CONTACT_COLOR, CUBE_SIGNS, SKELETON_COLOR, object_size, rotation_y_to, safe_name, transform

#: Largest number of triangles of one embedded hand mesh; bigger meshes are simplified.
MESH_FACE_BUDGET = 20_000
#: Largest number of triangles of all the hand meshes of a page together.
TOTAL_FACE_BUDGET = 120_000
#: The folder under the hand's node where Pinocchio's ``MeshcatVisualizer`` draws the visual geometry.
VISUAL_GROUP = "visuals"


@dataclass(frozen=True)
class MeshDisplay:
    """A hand mesh as embedded in the page: its visual's name, its triangles in the model and as drawn.

    ``method`` says how it was simplified: ``""`` (drawn as it is), ``"quadric"`` (quadric decimation,
    ``fast_simplification``) or ``"clustering"`` (vertex clustering on a grid).
    """

    name: str
    faces: int
    drawn_faces: int
    method: str = ""


_COLLADA_NS = "{http://www.collada.org/2005/11/COLLADASchema}"
#: The mesh files Pinocchio's MeshcatVisualizer reads and embeds as they are.
_MESH_SUFFIXES = (".dae", ".obj", ".stl")


def mesh_roots(hand: Hand) -> list[Path]:
    """Folders whose files the hand's meshes may come from when they are embedded in a page (resolved).

    The loader's rule for an untrusted model (:func:`dexmanip.hand.policy.allowed_roots`): the model file's
    folder, that folder's parent (the ``urdf/`` + ``meshes/`` layout of a ROS package), and the package
    folders (``package_dirs`` / ``--package-dir``, ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH``'s ``share``
    folders, example-robot-data). Nothing a model file says can add to this list.
    """
    from ..hand.loading import package_search_dirs
    from ..hand.policy import allowed_roots
    from ..resources import builtin_path

    o = hand.origin
    source = builtin_path(o.source)[0] if o.is_builtin else Path(o.source).expanduser()
    roots = allowed_roots(source, package_search_dirs(o.package_dirs))
    return list(dict.fromkeys(r.resolve() for r in roots))


def _inside(path: Path, roots: Sequence[Path]) -> bool:
    return any(path.is_relative_to(root) for root in roots)


def _collada_images(dae: Path) -> list[Path]:
    """The texture files a COLLADA mesh names (what Pinocchio's ``DaeMeshGeometry`` would embed), resolved."""
    import defusedxml.ElementTree as DET

    try:
        root = DET.parse(str(dae)).getroot()
    except Exception:  # unreadable or malformed: Pinocchio fails on it too, and embeds nothing
        return []
    library = root.find(f"{_COLLADA_NS}library_images")
    if library is None:
        return []
    images = []
    for element in library.iter():
        if "init_from" in element.tag and element.text:
            image = Path(element.text.strip())
            images.append((image if image.is_absolute() else dae.parent / image).resolve())
    return images


def check_mesh_files(hand: Hand) -> None:
    """Refuse to embed a mesh (or a COLLADA texture) from outside :func:`mesh_roots`.

    Pinocchio's ``MeshcatVisualizer`` reads each visual's ``meshPath`` (and the images a ``.dae`` names)
    and ships the bytes in the scene, so a model saying ``package://../../secret/x.stl``, ``file:///...``
    or ``../../x.stl`` would put that file into the HTML page a user shares. The loader already refuses
    such mesh paths for an untrusted model; this check covers what it does not see (the textures a
    ``.dae`` names, a hand loaded under ``--trust-model`` and drawn later without it). Symbolic links are
    followed before the check.

    Raises
    ------
    VisualizationError
        Naming the file, the visual and the allowed folders, and how to allow it (``--trust-model``).
    """
    if hand.visual_model is None:
        return
    import coal

    roots = mesh_roots(hand)
    o = hand.origin
    source = Path(o.source).expanduser()
    if not o.is_builtin and source.suffix.lower() in (".xml", ".mjcf"):
        for f in mesh_files(source):  # MJCF visuals keep no meshPath: ask the file what MuJoCo read
            if not _inside(f, roots):
                raise _outside(
                    o.source, f"mesh file {f} (an MJCF <mesh file>, with its <compiler meshdir/assetdir>)", roots
                )
    for geom in hand.visual_model.geometryObjects:
        # primitives carry a marker ("BOX", "CYLINDER") as meshPath, and are drawn without reading a file
        primitive = (
            isinstance(geom.geometry, coal.ShapeBase) and Path(geom.meshPath).suffix.lower() not in _MESH_SUFFIXES
        )
        if not geom.meshPath or primitive:
            continue
        mesh = Path(geom.meshPath).resolve()
        files = [mesh, *(_collada_images(mesh) if mesh.suffix.lower() == ".dae" else [])]
        for f in files:
            if not _inside(f, roots):
                what = "mesh file" if f == mesh else f"texture (named by {mesh.name})"
                raise _outside(o.source, f"{what} {f} of visual {geom.name!r}", roots)


def _outside(source: str, what: str, roots: Sequence[Path]) -> VisualizationError:
    return VisualizationError(
        f"{source}: {what} is outside the model's folder and the declared package folders "
        f"({', '.join(map(str, roots))}), and would be embedded in the page; move it inside, declare its folder "
        "with --package-dir, or pass --trust-model (trust_model=True) if you trust the model"
    )


@contextlib.contextmanager
def random_ids() -> Iterator[None]:
    """Within the block, meshcat names geometries, materials and objects with random UUIDs (version 4).

    meshcat's ``SceneElement`` calls ``uuid.uuid1()``, whose last 12 hex digits are the machine's MAC
    address and whose first ones the time: every exported page would carry them. This swaps the ``uuid``
    module that ``meshcat.geometry`` sees (and only that) for one whose ``uuid1`` is ``uuid.uuid4``.
    """
    original = mg.uuid
    setattr(mg, "uuid", types.SimpleNamespace(uuid1=uuid.uuid4, uuid4=uuid.uuid4))  # noqa: B010
    try:
        yield
    finally:
        setattr(mg, "uuid", original)  # noqa: B010


def material(color: int, opacity: float = 1.0, wireframe: bool = False) -> mg.MeshPhongMaterial:
    """A Phong material of a colour (0xRRGGBB) and an opacity in [0, 1], optionally a wireframe."""
    return mg.MeshPhongMaterial(color=color, opacity=opacity, wireframe=wireframe, shininess=40)


def with_visuals(hand: Hand, trust_model: bool = False) -> Hand:
    """The same hand with its visual meshes (loaded here: only the viewer needs them).

    Loaded under the :class:`~dexmanip.hand.ModelPolicy` in force, trusted if ``trust_model``. When the
    meshes are missing, or refused (outside the model's folders, untrusted), the skeleton is drawn instead.
    """
    if hand.visual_model is not None:
        return hand
    from ..errors import ModelLoadError
    from ..hand import load_hand
    from ..hand.policy import model_policy, using_policy

    o = hand.origin
    policy = replace(model_policy(), trust_model=True) if trust_model else model_policy()
    try:
        with using_policy(policy):
            return load_hand(
                o.source,
                fingers=None if o.fingers is None else dict(o.fingers),
                xacro_args=dict(o.xacro_args),
                package_dirs=o.package_dirs,
                load_visuals=True,
            )
    except ModelLoadError:  # meshes missing or refused: the skeleton is drawn instead
        return hand


def simplify_mesh(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray, str]:
    """A mesh with at most ``max_faces`` triangles: ``(vertices (n, 3), faces (m, 3), method)``.

    Quadric decimation (trimesh's ``simplify_quadric_decimation``) when ``fast_simplification`` is
    installed; else vertex clustering: the vertices are merged per cell of a cubic grid (each cluster drawn
    at its mean) and the triangles that collapse are dropped, the grid coarsened until the count fits.
    ``method`` is ``"quadric"``, ``"clustering"`` or ``""`` (already small enough, unchanged).
    """
    v = np.asarray(vertices, float).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if len(f) <= max_faces:
        return v, f, ""
    import trimesh

    try:
        out = trimesh.Trimesh(v, f, process=False).simplify_quadric_decimation(face_count=max_faces)
        if 0 < len(out.faces) <= max_faces:
            return np.asarray(out.vertices, float), np.asarray(out.faces, np.int64), "quadric"
    except ImportError:  # fast_simplification is not installed: cluster instead
        pass
    lo = v.min(axis=0)
    extent = max(float(np.ptp(v, axis=0).max()), 1e-12)
    n = max(int(np.sqrt(max_faces / 2.0)), 2)  # grid cells along the longest edge
    while True:
        keys = np.floor((v - lo) / (extent / n)).astype(np.int64)
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        merged = np.zeros((len(counts), 3))
        np.add.at(merged, inverse, v)
        merged /= counts[:, None]
        g = inverse[f]
        g = g[(g[:, 0] != g[:, 1]) & (g[:, 1] != g[:, 2]) & (g[:, 0] != g[:, 2])]
        _, first = np.unique(np.sort(g, axis=1), axis=0, return_index=True)
        g = g[np.sort(first)]
        if len(g) <= max_faces or n <= 2:
            used, g = np.unique(g, return_inverse=True)
            return merged[used], g.reshape(-1, 3), "clustering"
        n = max(int(n * 0.85), 2)


def _face_count(geom: pin.GeometryObject) -> int:
    import coal

    return int(geom.geometry.num_tris) if isinstance(geom.geometry, coal.BVHModelBase) else 0


def _mesh_arrays(geom: pin.GeometryObject) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (in the mesh file's units, before ``meshScale``) and triangles of a mesh visual."""
    suffix = Path(geom.meshPath).suffix.lower()
    if suffix in (".stl", ".obj"):
        import trimesh

        with contextlib.suppress(Exception):  # unreadable here: use the triangles Pinocchio loaded
            mesh: Any = trimesh.load(geom.meshPath, force="mesh", process=False)
            return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    bvh = geom.geometry
    vertices = np.asarray(bvh.vertices(), float).reshape(-1, 3)
    faces = np.array([[t[0], t[1], t[2]] for t in (bvh.tri_indices(i) for i in range(bvh.num_tris))], np.int64)
    if suffix in _MESH_SUFFIXES:  # loaded from a file, scaled by Pinocchio: the viewer scales it again
        scale = np.asarray(geom.meshScale, float)
        vertices = vertices / np.where(scale == 0, 1.0, scale)
    return vertices, faces.reshape(-1, 3)


def rgba_color(rgba: Any) -> int:
    """The colour 0xRRGGBB of an RGBA quadruple in [0, 1] (alpha ignored)."""
    c = np.clip(np.round(np.asarray(rgba, float)[:3] * 255.0), 0, 255).astype(int)
    return int(c[0]) << 16 | int(c[1]) << 8 | int(c[2])


def _hand_material(geom: pin.GeometryObject) -> mg.MeshPhongMaterial:
    """The model's colour of a visual (``meshColor``: URDF material rgba, MJCF geom rgba), opacity = alpha."""
    rgba = np.asarray(geom.meshColor, float)
    alpha = float(rgba[3]) if rgba.size > 3 else 1.0
    return mg.MeshPhongMaterial(color=rgba_color(rgba), opacity=alpha, transparent=alpha < 1.0)


def draw_hand_meshes(
    vis: meshcat.Visualizer, hand: Hand, q: np.ndarray, path: str, budget: dict[str, int]
) -> list[MeshDisplay]:
    """Draw the visual model with Pinocchio's ``MeshcatVisualizer``, every mesh in its model colour.

    Meshes above the budget (``budget["mesh"]`` triangles each; ``budget["total"]`` for the hand, shared in
    proportion to their size) are simplified (:func:`simplify_mesh`) and sent as triangle meshes.
    """
    from pinocchio.visualize import MeshcatVisualizer

    assert hand.visual_model is not None
    per_mesh = int(budget.get("mesh", MESH_FACE_BUDGET))
    total_budget = int(budget.get("total", TOTAL_FACE_BUDGET))
    counts = {g.name: _face_count(g) for g in hand.visual_model.geometryObjects}
    total = sum(counts.values())
    simplified: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    drawn: list[MeshDisplay] = []
    for geom in hand.visual_model.geometryObjects:
        n = counts[geom.name]
        cap = per_mesh if total <= total_budget else min(per_mesh, max(200, int(n * total_budget / total)))
        if n > cap:
            v, f, method = simplify_mesh(*_mesh_arrays(geom), cap)
            simplified[geom.name] = (v, f)
            drawn.append(MeshDisplay(str(geom.name), n, len(f), method))

    class _Visualizer(MeshcatVisualizer):  # type: ignore[misc]
        def loadViewerGeometryObject(self, geometry_object: Any, geometry_type: Any, color: Any = None) -> None:
            mesh = simplified.get(geometry_object.name)
            if geometry_type != pin.GeometryType.VISUAL or mesh is None:
                return super().loadViewerGeometryObject(geometry_object, geometry_type, color)
            node = self.viewer[self.getViewerNodeName(geometry_object, geometry_type)]
            geometry = mg.TriangularMeshGeometry(mesh[0].astype(np.float32), mesh[1].astype(np.uint32))
            node.set_object(geometry, _hand_material(geometry_object))
            return None

    viz = _Visualizer(hand.model, None, hand.visual_model)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=path)
    viz.display(q)
    return drawn


def skeleton(hand: Hand, q: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray, bool]]:
    """The rods of a hand drawn without visual geometry: ``(name, a, b, joint)`` per frame, world [m].

    One rod per frame (but the universe and operational frames) from its parent frame's origin ``a`` to
    its own origin ``b``; ``joint`` says whether a joint sits at ``b`` (drawn as a ball). A rod of zero
    length is listed but not drawn.
    """
    model, data = hand.model, hand.model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    rods = []
    for i, frame in enumerate(model.frames):
        if i == 0 or frame.type == pin.FrameType.OP_FRAME:
            continue
        a = np.array(data.oMf[frame.parentFrame].translation)
        b = np.array(data.oMf[i].translation)
        rods.append((str(frame.name), a, b, frame.type == pin.FrameType.JOINT))
    return rods


def hand_outline(hand: Hand, q: np.ndarray) -> np.ndarray:
    """World positions [m] (n, 3) of what is drawn of the hand at q; their box holds the drawn hand.

    The visual geometry (:func:`visual_points`: mesh vertices, corners of primitives' boxes); without visual
    geometry, the ends of the skeleton's drawn rods and its joint balls (:func:`skeleton`). Frames with no
    geometry (a world frame far from the hand, say) are not part of it.
    """
    if hand.visual_model is not None and len(hand.visual_model.geometryObjects) > 0:
        return visual_points(hand, q)
    pts = [np.zeros((0, 3))]
    for _, a, b, joint in skeleton(hand, q):
        if float(np.linalg.norm(b - a)) > 1e-9:
            pts.append(np.array([a, b]))
        elif joint:
            pts.append(b[None, :])
    return np.vstack(pts)


def draw_hand(
    vis: meshcat.Visualizer,
    hand: Hand,
    result: GraspAnalysis,
    path: str,
    trust_model: bool = False,
    budget: dict[str, int] | None = None,
) -> list[MeshDisplay]:
    """Draw ``hand`` (:func:`with_visuals`) at the grasp: visual meshes, else a skeleton; the simplified meshes."""
    if hand.visual_model is None:  # no visual geometry: a skeleton of rods between the frames' origins
        radius = 0.06 * object_size(result.grasp.obj)
        rod, ball = material(SKELETON_COLOR), material(CONTACT_COLOR)
        for name, a, b, joint in skeleton(hand, result.q):
            node = vis[path]["skeleton"][safe_name(name, set())]
            length = float(np.linalg.norm(b - a))
            if length > 1e-9:
                node.set_object(mg.Cylinder(length, radius), rod)
            if joint:
                vis[path]["skeleton"][f"{safe_name(name, set())}_joint"].set_object(mg.Sphere(1.3 * radius), ball)
        for node_path, T in hand_transforms(hand, result.q, path).items():
            vis[node_path].set_transform(T)
        return []
    from ..hand.policy import model_policy

    if not (trust_model or model_policy().trust_model):
        check_mesh_files(hand)
    return draw_hand_meshes(vis, hand, result.q, path, budget or {})


def visual_points(hand: Hand, q: np.ndarray) -> np.ndarray:
    """World positions [m] of the hand's visual geometry at q: mesh vertices, corners of primitives' boxes."""
    import coal

    assert hand.visual_model is not None
    pts = [np.zeros((0, 3))]
    for geom, placement in zip(hand.visual_model.geometryObjects, visual_placements(hand, q), strict=True):
        shape = geom.geometry
        if isinstance(shape, coal.BVHModelBase):
            local = np.asarray(shape.vertices(), float).reshape(-1, 3)
        else:
            shape.computeLocalAABB()
            lo, hi = np.asarray(shape.aabb_local.min_, float), np.asarray(shape.aabb_local.max_, float)
            local = lo + (CUBE_SIGNS + 1.0) / 2.0 * (hi - lo)
        pts.append(local @ np.asarray(placement.rotation).T + np.asarray(placement.translation))
    return np.vstack(pts)


def visual_placements(hand: Hand, q: np.ndarray) -> list[pin.SE3]:
    """Placement ``oMg`` in the world frame of each visual geometry of the hand at q, in the visual model's order.

    Pinocchio's ``updateGeometryPlacements`` (what its ``MeshcatVisualizer.display`` places the meshes by):
    ``oMg = oMi[parent joint] * placement of the geometry in its joint's frame``.
    """
    assert hand.visual_model is not None
    data = hand.model.createData()
    vdata = hand.visual_model.createData()
    pin.updateGeometryPlacements(hand.model, data, hand.visual_model, vdata, np.asarray(q, float))
    return [pin.SE3(M) for M in vdata.oMg]


def hand_transforms(hand: Hand, q: np.ndarray, path: str) -> dict[str, np.ndarray]:
    """The transform (4, 4) of every node :func:`draw_hand` places under ``path``, for the posture q.

    With visual geometry, ``<path>/visuals/<geometry>`` (the node Pinocchio's ``MeshcatVisualizer`` draws it
    at) gets its placement :func:`visual_placements`, without the mesh scale: the scale set when the mesh was
    drawn stays (a meshcat animation moves a node by its position and orientation only). Without, the
    skeleton's rods ``<path>/skeleton/<frame>`` (y axis along the rod, at its middle) and joint balls
    ``<path>/skeleton/<frame>_joint`` (:func:`skeleton`). World frame of the grasp [m].
    """
    out: dict[str, np.ndarray] = {}
    if hand.visual_model is None:
        for name, a, b, joint in skeleton(hand, q):
            node = f"{path}/skeleton/{safe_name(name, set())}"
            if float(np.linalg.norm(b - a)) > 1e-9:
                out[node] = transform(rotation_y_to(b - a), (a + b) / 2.0)
            if joint:
                out[f"{node}_joint"] = transform(translation=b)
        return out
    for geom, M in zip(hand.visual_model.geometryObjects, visual_placements(hand, q), strict=True):
        out[f"{path}/{VISUAL_GROUP}/{geom.name}"] = np.array(M.homogeneous)
    return out
