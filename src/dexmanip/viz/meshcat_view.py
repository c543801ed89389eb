"""3-D view of analysed grasps in meshcat: hand, object, contacts, ellipsoids and best/worst axes.

Every grasp is a group ``dexmanip/<grasp>`` of named layers that the meshcat control panel can toggle:

- ``hand`` (the hand's visual geometry at the grasp's joints, drawn by Pinocchio's ``MeshcatVisualizer``),
- ``object``, ``contacts/<name>`` (a marker and the outward normal), ``reference`` (the point A),
- ``ellipsoids/velocity``, ``ellipsoids/force``, ``ellipsoids/angular`` (hidden at first),
- ``axes/<metric>_max`` and ``axes/<metric>_min``: the best and worst axis of each directional metric
  (the angular metric's hidden at first, like its ellipsoid: a layer hidden at first draws nothing),
- ``capacity/force``, ``capacity/velocity``: the capacity polytopes given (:mod:`dexmanip.viz.polytope`),
  translucent triangle meshes about the reference point, hidden at first unless ``show_polytopes``.

The display scales, the camera and the layout are computed in :mod:`dexmanip.viz.scene`, the hand is drawn
by :mod:`dexmanip.viz.meshes`, the legend written by :mod:`dexmanip.viz.legend`. Everything is drawn through
a ``meshcat.Visualizer``; a standalone page is that visualizer's ``static_html()`` with the legend added,
produced with no server (:class:`~dexmanip.viz.window.RecordingWindow`). The live viewer is in
:mod:`dexmanip.viz.live`.

What a page embeds: ids are random (:func:`~dexmanip.viz.meshes.random_ids`, not meshcat's MAC-carrying
``uuid1``), and mesh files come only from the model's folder and the declared package folders
(:func:`~dexmanip.viz.meshes.check_mesh_files`) unless ``trust_model`` is given.
"""

from __future__ import annotations

import html
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

import numpy as np

with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg

from ..analysis import GraspAnalysis
from ..capacity.polytope import CapacityPolytope
from ..errors import ConfigurationError
from ..hand import Hand
from ..objects import GraspedObject
from .legend import overlay_html
from .meshes import (
    MESH_FACE_BUDGET,
    TOTAL_FACE_BUDGET,
    MeshDisplay,
    draw_hand,
    hand_outline,
    material,
    random_ids,
    with_visuals,
)
from .polytope import PolytopeDisplay, Polytopes, polytope_display, polytopes_per_grasp
from .scene import (
    ARROW_LENGTH,
    ARROW_RADIUS,
    BACKGROUND,
    CAMERA_FOV_DEG,
    CAMERA_PRESETS,
    COLORS,
    CONTACT_COLOR,
    CUBE_SIGNS,
    ELLIPSOID_FRACTION,
    METRIC_KINDS,
    OBJECT_COLOR,
    OPACITY,
    REFERENCE_COLOR,
    WIREFRAME_KINDS,
    AxisDisplay,
    Camera,
    EllipsoidDisplay,
    GraspLayer,
    bounding_box,
    camera_direction,
    ellipsoid_display,
    frame_camera,
    keep_object_visible,
    layout_offsets,
    object_corners,
    object_size,
    palm_to_object,
    rotation_y_to,
    safe_name,
    screen_box,
    screen_right,
    tint,
    transform,
)
from .window import RecordingWindow

if TYPE_CHECKING:
    from typing_extensions import Unpack


@dataclass(frozen=True)
class SceneInfo:
    """What :func:`build_scene` drew: the grasps' layers, the camera and the display scales.

    ``centre`` (scene coordinates [m]) is drawn at the viewer's origin; grasps are laid out along the unit
    vector ``layout_axis``, which points to the right of the initial view. ``camera_preset`` is the preset
    the camera was placed by, ``meshes`` the simplified hand meshes (:class:`MeshDisplay`), and
    ``size_bytes`` the size of the written page (set by :func:`export_html`, else None). ``notes`` are lines
    added at the end of the legend (an animation's frames and where it stopped:
    :mod:`dexmanip.viz.trajectory_view`).
    """

    layers: tuple[GraspLayer, ...]
    camera: Camera
    centre: np.ndarray
    fraction: float
    layout_axis: np.ndarray = field(default_factory=lambda: screen_right())
    camera_preset: str = "auto"
    meshes: tuple[MeshDisplay, ...] = ()
    size_bytes: int | None = None
    notes: tuple[str, ...] = ()

    def layer(self, name: str) -> GraspLayer:
        """The layer of grasp ``name``."""
        for g in self.layers:
            if g.name == name or g.group.split("/")[-1] == name:
                return g
        raise ConfigurationError(f"no grasp {name!r} in the scene; it has {[g.name for g in self.layers]}")

    def legend_lines(self) -> list[str]:
        """Human-readable legend: colours, display scales, clipped or flat axes, optima."""
        lines = [
            f"display scale: each ellipsoid's longest finite semi-axis is drawn {self.fraction:g} x the "
            "object's size; thick arrows = best axis (max M), thin pale arrows = worst axis (min M)",
        ]
        for g in self.layers:
            off = ", ".join(f"{round(float(x) * 1e3)}" for x in g.offset)
            lines.append(f"{g.name} (model {g.model}; {g.object_description}; group offset [{off}] mm):")
            shown: list[EllipsoidDisplay | AxisDisplay | PolytopeDisplay] = [g.ellipsoids[k] for k in METRIC_KINDS]
            shown += [g.axes[f"{k}_max"] for k in METRIC_KINDS] + list(g.polytopes.values())
            lines += ["  " + d.describe() for d in shown]
        return lines + list(self.notes)

    def screen_box(self) -> tuple[float, float, float, float]:
        """Where the grasps appear in the initial view: ``(left, right, bottom, top)`` in half view heights.

        Every :attr:`GraspLayer.outline` point projected by the initial camera
        (:func:`~dexmanip.viz.scene.screen_box`).
        """
        return screen_box(self.camera, np.vstack([np.zeros((0, 3)), *(g.outline for g in self.layers)]))

    def overlay_html(self) -> str:
        """The legend as an HTML block for the viewer page (:func:`~dexmanip.viz.legend.overlay_html`)."""
        return overlay_html(self.layers, self.fraction, self.screen_box(), self.notes)


def object_geometry(obj: GraspedObject) -> tuple[mg.Geometry, np.ndarray]:
    """The meshcat geometry of the object and its placement in the grasp's world frame (4, 4)."""
    T = transform(obj.rotation, obj.position)
    if obj.shape == "sphere":
        return mg.Sphere(obj.radius), T
    if obj.shape == "box":
        assert obj.size is not None
        return mg.Box([float(s) for s in obj.size]), T
    # three.js cylinders lie along y; the object's cylinder along its z axis
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    return mg.Cylinder(obj.length, obj.radius), T @ transform(Rx)


def _draw_arrow(node: meshcat.Visualizer, half_length: float, radius: float, color: int) -> None:
    """A double-headed arrow along the node's y axis, centred at the node's origin."""
    head = min(3.5 * radius * 2.0, 0.4 * half_length)
    mat = material(color)
    node["shaft"].set_object(mg.Cylinder(2.0 * (half_length - head), radius), mat)
    flip = np.diag([1.0, -1.0, -1.0])
    cone = mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.4 * radius)
    node["head_pos"].set_object(cone, mat)
    node["head_pos"].set_transform(transform(translation=np.array([0.0, half_length - head / 2, 0.0])))
    node["head_neg"].set_object(mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.4 * radius), mat)
    node["head_neg"].set_transform(transform(flip, np.array([0.0, -(half_length - head / 2), 0.0])))


def _draw_grasp(
    vis: meshcat.Visualizer,
    result: GraspAnalysis,
    hand: Hand,
    group: str,
    offset: np.ndarray,
    fraction: float,
    trust_model: bool = False,
    budget: dict[str, int] | None = None,
    meshes: list[MeshDisplay] | None = None,
    polytopes: Sequence[CapacityPolytope] = (),
    show_polytopes: bool = False,
) -> GraspLayer:
    obj = result.grasp.obj
    size = object_size(obj)
    target = fraction * size
    p_ref = np.asarray(result.p_world_reference, float)
    g = vis[group]
    g.set_transform(transform(translation=offset))
    paths = {name: f"{group}/{name}" for name in ("hand", "object", "contacts", "reference", "ellipsoids", "axes")}

    drawn = draw_hand(vis, hand, result, paths["hand"], trust_model, budget or {})
    if meshes is not None:
        meshes.extend(drawn)

    geom, T = object_geometry(obj)
    vis[paths["object"]].set_object(geom, material(OBJECT_COLOR, OPACITY["object"]))
    vis[paths["object"]].set_transform(T)

    marker = 0.1 * size
    for state in result.contacts:
        node = vis[paths["contacts"]][safe_name(state.contact.name, set())]
        node.set_transform(transform(rotation_y_to(state.normal_world), state.p_world))
        node["marker"].set_object(mg.Sphere(marker), material(CONTACT_COLOR))
        needle = 0.45 * size
        node["normal"].set_object(mg.Cylinder(needle, 0.018 * size), material(CONTACT_COLOR))
        node["normal"].set_transform(transform(translation=np.array([0.0, needle / 2.0, 0.0])))

    vis[paths["reference"]].set_object(mg.Sphere(0.07 * size), material(REFERENCE_COLOR))
    vis[paths["reference"]].set_transform(transform(translation=p_ref))

    ellipsoids: dict[str, EllipsoidDisplay] = {}
    axes: dict[str, AxisDisplay] = {}
    for kind in METRIC_KINDS:
        summary = result.summary(kind)
        visible = kind != "angular"
        epath = f"{paths['ellipsoids']}/{kind}"
        el = ellipsoid_display(
            kind, summary.ellipsoid.axes, summary.ellipsoid.semi_axes, target, epath, visible=visible
        )
        el = keep_object_visible(el, p_ref, obj)  # translucent where it would hide the object
        ellipsoids[kind] = el
        node = vis[epath]
        node.set_transform(transform(el.axes, p_ref))
        node.set_object(
            mg.Ellipsoid([float(x) for x in el.display_semi_axes]),
            material(COLORS[kind], el.opacity, wireframe=kind in WIREFRAME_KINDS),
        )
        if not visible:
            node.set_property("visible", False)
        ex = summary.extrema
        for which, direction, value, mult in (
            ("max", ex.max_axis, ex.max, ex.max_multiplicity),
            ("min", ex.min_axis, ex.min, ex.min_multiplicity),
        ):
            key = f"{kind}_{which}"
            apath = f"{paths['axes']}/{key}"
            half = ARROW_LENGTH[kind] * target
            radius = ARROW_RADIUS[kind] * size * (1.0 if which == "max" else 0.55)
            color = COLORS[kind] if which == "max" else tint(COLORS[kind], 0.45)
            anode = vis[apath]
            anode.set_transform(transform(rotation_y_to(direction), p_ref))
            _draw_arrow(anode, half, radius, color)
            zero = not bool(ex.max > 0)
            if zero or not visible:  # a layer hidden at first draws nothing, its arrows neither
                anode.set_property("visible", False)
            axes[key] = AxisDisplay(
                kind=kind,
                which=which,
                path=apath,
                direction=np.asarray(direction, float),
                value=float(value),
                half_length=half,
                visible=visible and not zero,
                multiplicity=mult,
                zero=zero,
            )
        paths[f"ellipsoids/{kind}"] = epath
    for key in axes:
        paths[f"axes/{key}"] = axes[key].path
    drawn_polytopes = _draw_polytopes(vis, polytopes, f"{group}/capacity", p_ref, target, show_polytopes)
    paths |= {f"capacity/{k}": pd.path for k, pd in drawn_polytopes.items()}

    geometry = np.vstack([hand_outline(hand, result.q), object_corners(obj)])
    shown = [geometry]
    shown += [
        p_ref + (CUBE_SIGNS * e.display_semi_axes) @ np.asarray(e.axes).T for e in ellipsoids.values() if e.visible
    ]
    shown += [p_ref + np.outer([-1.0, 1.0], a.direction) * a.half_length for a in axes.values() if a.visible]
    shown += [p_ref + pd.display_vertices for pd in drawn_polytopes.values() if pd.visible]
    return GraspLayer(
        name=result.name,
        group=group,
        offset=np.asarray(offset, float),
        p_world_reference=p_ref,
        object_size=size,
        bounds=bounding_box(geometry + offset),
        ellipsoids=ellipsoids,
        axes=axes,
        paths=paths,
        object_description=obj.describe(),
        model=result.model,
        outline=np.vstack(shown) + offset,
        polytopes=drawn_polytopes,
    )


def _draw_polytopes(
    vis: meshcat.Visualizer,
    polytopes: Sequence[CapacityPolytope],
    path: str,
    p_ref: np.ndarray,
    target: float,
    visible: bool,
) -> dict[str, PolytopeDisplay]:
    """Each polytope at ``path/<kind>``: a translucent mesh about ``p_ref``, its farthest vertex ``target`` [m].

    A layer hidden at first is drawn under a hidden node (nothing of it shows); an unbounded or flat
    polytope draws nothing and says so in the legend.
    """
    out: dict[str, PolytopeDisplay] = {}
    for poly in polytopes:
        kind = poly.kind.value
        if kind in out:
            raise ConfigurationError(f"two {kind} capacity polytopes for one grasp; give one of each kind")
        pd = polytope_display(poly, target, f"{path}/{kind}", visible=visible)
        out[kind] = pd
        if not pd.drawn:
            continue
        node = vis[pd.path]
        node.set_transform(transform(translation=p_ref))
        v, f = pd.mesh()
        node.set_object(
            mg.TriangularMeshGeometry(v.astype(np.float32), f.astype(np.uint32)),
            mg.MeshLambertMaterial(color=pd.color, opacity=pd.opacity, transparent=True),
        )
        if not visible:
            node.set_property("visible", False)
    return out


def as_list(results: GraspAnalysis | Sequence[GraspAnalysis]) -> list[GraspAnalysis]:
    """One analysis or a sequence of them as a non-empty list, checked."""
    items = [results] if isinstance(results, GraspAnalysis) else list(results)
    if not items:
        raise ConfigurationError("nothing to show: give at least one GraspAnalysis")
    for r in items:
        if not isinstance(r, GraspAnalysis):
            raise ConfigurationError(f"expected GraspAnalysis objects (from Grasp.analyze()), got {type(r).__name__}")
    return items


def build_scene(
    vis: meshcat.Visualizer,
    results: GraspAnalysis | Sequence[GraspAnalysis],
    *,
    fraction: float = ELLIPSOID_FRACTION,
    trust_model: bool = False,
    camera: str = "auto",
    polytopes: Polytopes = None,
    show_polytopes: bool = False,
) -> SceneInfo:
    """Draw analysed grasps into a meshcat visualizer, side by side, and set the camera.

    Every geometry drawn here gets a random (version 4) id (:func:`random_ids`), and no mesh file from
    outside the model's folder and the declared package folders is embedded (:func:`check_mesh_files`).

    Parameters
    ----------
    vis
        A meshcat visualizer (its root path).
    results
        One analysis or a list (from :meth:`dexmanip.grasp.Grasp.analyze`).
    fraction
        Display scale: the longest finite semi-axis of each ellipsoid is drawn ``fraction`` x object size.
    trust_model
        Embed mesh files from anywhere the model names (also when the :class:`~dexmanip.hand.ModelPolicy`
        in force trusts models: the command line's ``--trust-model``).
    camera
        Camera preset, one of :data:`CAMERA_PRESETS` (:func:`camera_direction`; ``"auto"``: from the palm
        side of the first grasp). It looks at the centre of the box of the hands' drawn geometry and the
        objects, far enough to show that box, the ellipsoids and the arrows whole
        (:func:`~dexmanip.viz.scene.frame_camera`).
    polytopes
        Capacity polytopes to draw (:func:`~dexmanip.capacity.polytope.capacity_polytope`, force or
        velocity): one per grasp, or a sequence of them, or None, in the order of ``results``. Each is drawn
        about the grasp's reference point, its farthest vertex ``fraction`` x object size
        (:mod:`dexmanip.viz.polytope`).
    show_polytopes
        Show the polytopes at first (default: hidden, toggled in meshcat's control panel).

    Hand meshes above :data:`MESH_FACE_BUDGET` triangles (or, all together, above
    :data:`TOTAL_FACE_BUDGET`) are simplified before being embedded (:attr:`SceneInfo.meshes`); every
    hand geometry is drawn in its model colour (URDF ``<material><color rgba>``, MJCF geom ``rgba``).

    Returns
    -------
    SceneInfo
        The layers' paths, offsets, display scales, and the camera (scene coordinates, [m]).

    Raises
    ------
    VisualizationError
        A visual mesh (or COLLADA texture) outside the allowed folders, unless ``trust_model``.
    """
    items = as_list(results)
    if not (np.isfinite(fraction) and 0 < fraction <= 100):
        raise ConfigurationError(
            f"the display scale (--scale, the ellipsoids' size in object sizes) must be in (0, 100], got {fraction}"
        )
    if camera not in CAMERA_PRESETS:
        raise ConfigurationError(f"unknown camera preset {camera!r}; choose one of {', '.join(CAMERA_PRESETS)}")
    extra = polytopes_per_grasp(polytopes, len(items))
    with random_ids():
        return _build_scene(vis, items, fraction, trust_model, camera, extra, show_polytopes)


def _build_scene(
    vis: meshcat.Visualizer,
    items: list[GraspAnalysis],
    fraction: float,
    trust_model: bool,
    preset: str = "auto",
    polytopes: Sequence[Sequence[CapacityPolytope]] = (),
    show_polytopes: bool = False,
) -> SceneInfo:
    vis["/Background"].set_property("top_color", BACKGROUND[0])
    vis["/Background"].set_property("bottom_color", BACKGROUND[1])
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    root = vis["dexmanip"]
    taken: set[str] = set()
    layers = []
    direction = camera_direction(preset, palm_to_object(items[0]))
    u = screen_right(direction)
    hands = [with_visuals(r.grasp.hand, trust_model) for r in items]
    extents = [
        np.vstack(
            [
                hand_outline(h, r.q),
                object_corners(r.grasp.obj),
                r.p_world_reference + np.outer([-1, 1], u) * 1.45 * fraction * object_size(r.grasp.obj),
            ]
        )
        for h, r in zip(hands, items, strict=True)
    ]
    offsets = layout_offsets(extents, u)
    budget = {"mesh": MESH_FACE_BUDGET, "total": max(TOTAL_FACE_BUDGET // len(items), MESH_FACE_BUDGET)}
    meshes: list[MeshDisplay] = []
    extra = list(polytopes) or [[] for _ in items]
    for r, h, off, polys in zip(items, hands, offsets, extra, strict=True):
        group = f"dexmanip/{safe_name(r.name, taken)}"
        layers.append(_draw_grasp(vis, r, h, group, off, fraction, trust_model, budget, meshes, polys, show_polytopes))
    box = bounding_box(np.vstack([g.bounds for g in layers]))
    camera = frame_camera(box, np.vstack([g.outline for g in layers]), direction)
    centre = camera.target
    root.set_transform(transform(translation=-centre))
    offset = camera.position - centre
    distance = float(np.linalg.norm(offset))
    cam = vis["/Cameras/default/rotated/<object>"]
    cam.set_object(mg.PerspectiveCamera(fov=CAMERA_FOV_DEG, near=distance / 50.0, far=distance * 50.0))
    # the camera lives in meshcat's y-up "rotated" frame: world (x, y, z) -> local (x, z, -y)
    cam.set_property("position", [float(offset[0]), float(offset[2]), float(-offset[1])])
    return SceneInfo(
        layers=tuple(layers),
        camera=camera,
        centre=centre,
        fraction=float(fraction),
        layout_axis=u,
        camera_preset=preset,
        meshes=tuple(meshes),
    )


def with_legend(info: SceneInfo, page: str) -> str:
    """Meshcat's standalone ``page`` with the grasps' names as its title and the legend added."""
    title = "dexmanip: " + ", ".join(g.name for g in info.layers)
    page = page.replace("<title>MeshCat</title>", f"<title>{html.escape(title)}</title>", 1)
    return page.replace("</body>", info.overlay_html() + "\n</body>", 1)


# ---------------------------------------------------------------------------- public API
class SceneOptions(TypedDict, total=False):
    """How the scene is drawn: the keyword arguments of :func:`build_scene` that the functions below pass on.

    ``fraction`` (the display scale), ``trust_model``, ``camera`` (a preset), ``polytopes`` and
    ``show_polytopes``; each defaults as in :func:`build_scene`.
    """

    fraction: float
    trust_model: bool
    camera: str
    polytopes: Polytopes
    show_polytopes: bool


def scene_html(
    results: GraspAnalysis | Sequence[GraspAnalysis], **options: Unpack[SceneOptions]
) -> tuple[str, SceneInfo]:
    """The standalone HTML page of the scene (no server needed to view it) and what it shows.

    ``options`` (``fraction``, ``trust_model``, ``camera``, ``polytopes``, ``show_polytopes``): see
    :func:`build_scene`.
    """
    vis = meshcat.Visualizer(window=RecordingWindow())
    info = build_scene(vis, results, **options)
    page = with_legend(info, vis.static_html())
    return page, replace(info, size_bytes=len(page.encode("utf-8")))


@dataclass(frozen=True)
class StaticScene:
    """A standalone scene page that a Jupyter notebook shows inline (``_repr_html_``: an iframe ``srcdoc``).

    Needs no IPython: any front end that calls ``_repr_html_`` shows it. ``size_bytes`` is the page's size.
    """

    page: str
    info: SceneInfo
    height_px: int = 520

    @property
    def size_bytes(self) -> int:
        """Size of the page in UTF-8 [bytes]."""
        return len(self.page.encode("utf-8"))

    def _repr_html_(self) -> str:
        return (
            f'<iframe srcdoc="{html.escape(self.page, quote=True)}" style="width:100%;height:{self.height_px}px;'
            'border:1px solid #ccc" sandbox="allow-scripts"></iframe>'
        )

    def __repr__(self) -> str:
        names = ", ".join(g.name for g in self.info.layers)
        return f"StaticScene(grasps=[{names}], {self.size_bytes / 1e6:.2f} MB)"


def notebook(
    results: GraspAnalysis | Sequence[GraspAnalysis], *, height_px: int = 520, **options: Unpack[SceneOptions]
) -> StaticScene:
    """The scene for a Jupyter cell: the standalone page of :func:`scene_html`, shown inline (no server).

    Put it last in a cell (or pass it to ``IPython.display.display``). ``options`` (``fraction``,
    ``trust_model``, ``camera``, ``polytopes``, ``show_polytopes``): see :func:`build_scene`.
    """
    return StaticScene(*scene_html(results, **options), height_px)


def export_html(
    results: GraspAnalysis | Sequence[GraspAnalysis],
    path: str | os.PathLike[str],
    *,
    inputs: Sequence[str | os.PathLike[str]] = (),
    force: bool = False,
    **options: Unpack[SceneOptions],
) -> SceneInfo:
    """Write the scene as one standalone HTML file that any browser opens with no server.

    Written atomically; never over one of ``inputs`` nor over an existing file unless ``force``.

    Parameters
    ----------
    results
        One analysis or a list of them (drawn side by side).
    path
        Output file (``.html``).
    **options
        ``fraction`` (display scale), ``trust_model``, ``camera`` (preset), ``polytopes`` and ``show_polytopes``
        (:class:`SceneOptions`): as for :func:`build_scene`.

    Returns
    -------
    SceneInfo
        What was drawn; ``size_bytes`` is the size of the written file [bytes].
    """
    from ..io.outputs import atomic_write

    page, info = scene_html(results, **options)
    atomic_write(Path(path), page, inputs=inputs, force=force)
    return info
