"""3-D view of analysed grasps in meshcat: hand, object, contacts, ellipsoids and best/worst axes.

Every grasp is a group ``dexmanip/<grasp>`` of named layers that the meshcat control panel can toggle:

- ``hand`` (the hand's visual geometry at the grasp's joints, drawn by Pinocchio's ``MeshcatVisualizer``),
- ``object``, ``contacts/<name>`` (a marker and the outward normal), ``reference`` (the point A),
- ``ellipsoids/velocity``, ``ellipsoids/force``, ``ellipsoids/angular`` (hidden at first),
- ``axes/<metric>_max`` and ``axes/<metric>_min``: the best and worst axis of each directional metric.

Display scale. The velocity ellipsoid's semi-axes are sqrt(M_v) [m per rad/s of joint speed], the force
ellipsoid's sqrt(M_f) [m^-1, N per N m of joint torque], the angular one's sqrt(M_w) [dimensionless]:
none of them is a length in the scene. Each ellipsoid is therefore scaled on its own so that its longest
finite semi-axis is drawn ``fraction`` times the object's size (the sphere's or cylinder's radius, half the
box's longest edge), centred at the reference point; :class:`EllipsoidDisplay` and the legend state each
scale. A zero semi-axis (a direction the grasp cannot move in) is drawn flat, with a thickness of
:data:`FLAT_FRACTION` of the drawn longest axis; an infinite one is clipped to :data:`CLIP_FACTOR` times
that length. Both are said in the legend. The force ellipsoid, which usually encloses the object and the
fingertips, is drawn as a wireframe.

Coordinates: the scene is the first grasp's world (palm) frame [m]; grasp i is translated by
``GraspLayer.offset``. The viewer shows the whole scene shifted by ``-SceneInfo.centre`` (so that its
orbit centre, the viewer's origin, is the middle of the scene); :class:`Camera` is given in scene
coordinates.

The live viewer runs meshcat's server bound to 127.0.0.1 only (:mod:`dexmanip.viz.server`): it answers
only requests whose ``Host`` (and ``Origin``) name it, and takes scene commands only with the secret token
that it gives this process. Static HTML is produced without any server: the commands are replayed into
meshcat's own scene tree and turned into its standalone page (what ``meshcat.Visualizer.static_html()``
returns), with a legend added.

What a page embeds: ids are random (:func:`random_ids`, not meshcat's MAC-carrying ``uuid1``), and mesh
files come only from the model's folder and the declared package folders (:func:`check_mesh_files`) unless
``trust_model`` is given.
"""

from __future__ import annotations

import atexit
import contextlib
import html
import itertools
import math
import os
import re
import subprocess
import sys
import tempfile
import time
import types
import uuid
import warnings
import webbrowser
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO, Any

import numpy as np
import pinocchio as pin
import umsgpack

with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.servers.tree import SceneTree
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

from ..analysis import GraspAnalysis
from ..directions import axis_angles
from ..errors import ConfigurationError, VisualizationError
from ..formatting import fmt_value
from ..hand import Hand
from ..hand.mjcf import mesh_files
from ..objects import GraspedObject

# ---------------------------------------------------------------------------- colours (0xRRGGBB)
#: Colour of the grasped object (drawn translucent).
OBJECT_COLOR = 0x2E9E4F
#: Colour of the velocity ellipsoid and of the velocity metric's axes.
VELOCITY_COLOR = 0xE02A20
#: Colour of the force ellipsoid and of the force metric's axes.
FORCE_COLOR = 0x8E24D0
#: Colour of the angular-velocity ellipsoid and of that metric's axes.
ANGULAR_COLOR = 0x00B8C8
#: Colour of the contact markers and contact normals.
CONTACT_COLOR = 0x151515
#: Colour of the reference-point marker.
REFERENCE_COLOR = 0xFFD000
#: Colour of the hand's rods when the hand has no visual geometry.
SKELETON_COLOR = 0x3366CC
#: Colours by layer name.
COLORS = {
    "object": OBJECT_COLOR,
    "velocity": VELOCITY_COLOR,
    "force": FORCE_COLOR,
    "angular": ANGULAR_COLOR,
    "contacts": CONTACT_COLOR,
    "reference": REFERENCE_COLOR,
}
#: Opacity of the object, the velocity, force and angular ellipsoids.
OPACITY = {"object": 0.25, "velocity": 1.0, "force": 1.0, "angular": 0.6}
#: Viewer background, top and bottom colours (RGB in [0, 1]).
BACKGROUND = ([1.0, 1.0, 1.0], [0.86, 0.88, 0.91])

#: Default display scale: the longest finite semi-axis of each ellipsoid is drawn this many object sizes.
ELLIPSOID_FRACTION = 1.5
#: Thickness of a zero semi-axis, as a fraction of the drawn longest semi-axis.
FLAT_FRACTION = 0.02
#: Length of an infinite semi-axis, as a multiple of the drawn longest finite one.
CLIP_FACTOR = 1.25
#: Camera field of view (vertical) [deg], elevation and azimuth of the viewing direction [deg].
CAMERA_FOV_DEG = 40.0
CAMERA_ELEVATION_DEG = 24.0
CAMERA_AZIMUTH_DEG = -120.0
#: Camera distance as a multiple of the one that fits the scene's bounding sphere in the field of view.
CAMERA_MARGIN = 0.72
#: Camera distance as a multiple of the smallest one that keeps every framed point inside the view.
CAMERA_FIT_MARGIN = 1.15
#: Camera presets (:func:`camera_direction`); ``"auto"`` looks at the grasp from the palm side.
CAMERA_PRESETS = ("auto", "palm", "top", "front", "side")
#: Largest number of triangles of one embedded hand mesh; bigger meshes are simplified.
MESH_FACE_BUDGET = 20_000
#: Largest number of triangles of all the hand meshes of a page together.
TOTAL_FACE_BUDGET = 120_000
#: Smallest window (width, height) [px] in which the legend opens at first; smaller ones show it collapsed.
LEGEND_OPEN_MIN_SIZE = (1200, 760)
#: Smallest gap [px] the open legend leaves to the grasps' projected box; else it stays collapsed.
LEGEND_CLEARANCE_PX = 8

METRIC_KINDS = ("velocity", "force", "angular")
_UNITS = {"velocity": "m", "force": "m^-1", "angular": "1"}
_SYMBOL = {"velocity": "M_v", "force": "M_f", "angular": "M_w"}
_METRIC_UNITS = {"velocity": "m^2", "force": "m^-2", "angular": ""}
# Axis arrows: half-length as a multiple of the drawn longest semi-axis, shaft radius in object sizes.
_ARROW_LENGTH = {"velocity": 1.38, "force": 1.26, "angular": 1.14}
_ARROW_RADIUS = {"velocity": 0.035, "force": 0.05, "angular": 0.065}


# ---------------------------------------------------------------------------- scene description
@dataclass(frozen=True)
class EllipsoidDisplay:
    """How one ellipsoid is drawn.

    Attributes
    ----------
    kind
        ``"velocity"``, ``"force"`` or ``"angular"``.
    path
        meshcat path of the layer.
    axes
        Principal axes, columns (3, 3), world axes, a right-handed frame.
    semi_axes
        True semi-axis lengths sqrt(M) along ``axes`` [m, m^-1 or 1], longest first (0 and inf allowed).
    scale
        Display metres per unit of semi-axis (NaN when no semi-axis is finite and positive).
    display_semi_axes
        Drawn semi-axis lengths [m], shape (3,).
    flat, clipped
        Indices of the zero semi-axes drawn flat and of the infinite ones clipped.
    visible
        Whether the layer is shown at first.
    """

    kind: str
    path: str
    axes: np.ndarray
    semi_axes: np.ndarray
    scale: float
    display_semi_axes: np.ndarray
    flat: tuple[int, ...]
    clipped: tuple[int, ...]
    visible: bool

    @property
    def units(self) -> str:
        """Units of the true semi-axes."""
        return _UNITS[self.kind]

    def describe(self, short: bool = False) -> str:
        """One line: the true semi-axes, the display scale, and what was drawn flat or clipped."""
        if self.kind == "velocity":
            semi, unit = self.semi_axes * 1e3, "mm per rad/s"
        else:
            semi, unit = self.semi_axes, "m^-1" if self.kind == "force" else "(dimensionless)"
        if math.isnan(self.scale) and not np.any(self.semi_axes):
            scale = "M = 0 in every direction, drawn as a dot"
        elif math.isnan(self.scale):
            scale = "no finite semi-axis, drawn at the reference size"
        elif self.kind == "velocity":
            scale = f"drawn x{self.scale:.4g}"
        elif self.kind == "force":
            scale = f"drawn {self.scale * 1e3:.4g} mm per m^-1"
        else:
            scale = f"drawn {self.scale * 1e3:.4g} mm per unit"
        notes = []
        if self.flat:
            notes.append(f"{len(self.flat)} zero semi-ax{'es' if len(self.flat) > 1 else 'is'} drawn flat")
        if self.clipped:
            n = len(self.clipped)
            notes.append(f"{n} infinite semi-ax{'es' if n > 1 else 'is'} clipped to {CLIP_FACTOR:g} x longest")
        extra = f"; {'; '.join(notes)}" if notes else ""
        hidden = "" if self.visible else " (hidden at first)"
        name = self.kind if short else f"{self.kind} ellipsoid"
        values = ", ".join(fmt_value(x, ".4g") for x in semi)
        return f"{name}{hidden}: semi-axes sqrt({_SYMBOL[self.kind]}) = [{values}] {unit}, {scale}{extra}"


@dataclass(frozen=True)
class AxisDisplay:
    """A best or worst axis of a metric, drawn as a double-headed arrow through the reference point.

    ``visible`` is False (the arrow hidden at first) when the metric is 0 in every direction: no axis is
    better than another then.
    """

    kind: str
    which: str
    path: str
    direction: np.ndarray
    value: float
    half_length: float
    visible: bool = True
    multiplicity: int = 1

    def describe(self, short: bool = False) -> str:
        """One line: the metric's value along the axis and its (alpha, beta) angles."""
        if not self.visible:
            return f"{_SYMBOL[self.kind]} = 0 in every direction (arrows hidden)"
        a, b = axis_angles(self.direction)
        units = _METRIC_UNITS[self.kind]
        value = f"{fmt_value(self.value, '.4g')}{' ' + units if units else ''}"
        shared = f" (one of a {self.multiplicity}-D family of equal axes)" if self.multiplicity > 1 else ""
        if short:
            return f"{_SYMBOL[self.kind]} {value} at ({a:.0f}, {b:.0f}) deg{shared}"
        return f"{_SYMBOL[self.kind]} {self.which} = {value} along (alpha, beta) = ({a:.1f}, {b:.1f}) deg{shared}"


@dataclass(frozen=True)
class GraspLayer:
    """One grasp in the scene.

    Attributes
    ----------
    name
        The grasp's name.
    group
        meshcat path of its group, ``dexmanip/<name>``.
    offset
        Translation of the group in the scene [m] (side-by-side layout).
    p_world_reference
        Reference point A in the grasp's world frame [m] (add ``offset`` for scene coordinates).
    object_size
        Characteristic size of the object [m].
    bounds
        Lower and upper corners (2, 3) of the drawn content in scene coordinates [m].
    outline
        Points (n, 3) whose convex hull holds what is shown at first, in scene coordinates [m]: the hand's
        visual vertices (or frames), the object's corners, the visible ellipsoids' boxes and arrow ends. The
        legend opens only where it leaves their projection free (:meth:`SceneInfo.screen_box`).
    ellipsoids, axes
        How the ellipsoids and axes are drawn, by kind and by ``"<kind>_<max|min>"``.
    paths
        meshcat path of each layer (``hand``, ``object``, ``contacts``, ``reference``, ...).
    """

    name: str
    group: str
    offset: np.ndarray
    p_world_reference: np.ndarray
    object_size: float
    bounds: np.ndarray
    ellipsoids: dict[str, EllipsoidDisplay]
    axes: dict[str, AxisDisplay]
    paths: dict[str, str]
    object_description: str
    model: str
    outline: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def p_scene_reference(self) -> np.ndarray:
        """Reference point in scene coordinates [m]."""
        return self.p_world_reference + self.offset


@dataclass(frozen=True)
class Camera:
    """The initial camera, in scene coordinates [m]: a pinhole at ``position`` looking at ``target``.

    ``up`` is the world z axis; ``fov_deg`` the vertical field of view (three.js ``PerspectiveCamera``).
    """

    position: np.ndarray
    target: np.ndarray
    fov_deg: float
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))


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


@dataclass(frozen=True)
class SceneInfo:
    """What :func:`build_scene` drew: the grasps' layers, the camera and the display scales.

    ``centre`` (scene coordinates [m]) is drawn at the viewer's origin; grasps are laid out along the unit
    vector ``layout_axis``, which points to the right of the initial view. ``camera_preset`` is the preset
    the camera was placed by, ``meshes`` the simplified hand meshes (:class:`MeshDisplay`), and
    ``size_bytes`` the size of the written page (set by :func:`export_html`, else None).
    """

    layers: tuple[GraspLayer, ...]
    camera: Camera
    centre: np.ndarray
    fraction: float
    layout_axis: np.ndarray = field(default_factory=lambda: _screen_right())
    camera_preset: str = "auto"
    meshes: tuple[MeshDisplay, ...] = ()
    size_bytes: int | None = None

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
            for kind in METRIC_KINDS:
                lines.append("  " + g.ellipsoids[kind].describe())
            for key in ("velocity_max", "force_max", "angular_max"):
                lines.append("  " + g.axes[key].describe())
        return lines

    def screen_box(self) -> tuple[float, float, float, float]:
        """Where the grasps appear in the initial view: ``(left, right, bottom, top)`` in half view heights.

        Every :attr:`GraspLayer.outline` point projected by the initial camera (vertical field of view
        ``fov_deg``, as three.js draws it in any window): in a W x H window a point at ``(a, b)`` is at pixel
        ``(W/2 + a H/2, H/2 - b H/2)``. A point behind the camera makes the box the whole plane.
        """
        cam = self.camera
        f = cam.target - cam.position
        f = f / np.linalg.norm(f)
        right = np.cross(f, cam.up)
        right /= np.linalg.norm(right)
        up = np.cross(right, f)
        pts = [g.outline for g in self.layers if len(g.outline)]
        if not pts:
            return (0.0, 0.0, 0.0, 0.0)
        d = np.vstack(pts) - cam.position
        depth = d @ f
        if np.any(depth <= 1e-9):
            return (-math.inf, math.inf, -math.inf, math.inf)
        t = math.tan(math.radians(cam.fov_deg) / 2.0)
        a, b = (d @ right) / depth / t, (d @ up) / depth / t
        return (float(a.min()), float(a.max()), float(b.min()), float(b.max()))

    def overlay_html(self) -> str:
        """The legend as an HTML block for the viewer page (fixed at the top left).

        Collapsed at first; it opens when the window is at least :data:`LEGEND_OPEN_MIN_SIZE` and the open
        legend leaves the grasps' box (:meth:`screen_box`) free, and follows window resizes until the user
        opens or closes it.
        """
        sw = (
            '<span style="display:inline-block;width:0.85em;height:0.85em;margin-right:0.3em;'
            'vertical-align:-0.08em;border:1px solid #444;background:#{:06x}"></span>'
        )
        names = {
            "object": "object",
            "velocity": "velocity",
            "force": "force (wire)",
            "angular": "angular",
            "contacts": "contacts",
            "reference": "reference point",
        }
        keys = "".join(f"<span style='margin-right:0.7em'>{sw.format(c)}{names[k]}</span>" for k, c in COLORS.items())
        rows = [
            f"<div>{keys}</div>",
            "<div style='margin-top:0.2em'>display scale: each ellipsoid's longest finite semi-axis is drawn "
            f"{self.fraction:g} &times; the object's size. Arrows through the reference point: thick = best "
            "axis (max M), thin pale = worst axis (min M)</div>",
        ]
        for g in self.layers:
            rows.append(
                f"<div style='margin-top:0.3em'><b>{html.escape(g.name)}</b> ({html.escape(g.model)} model)</div>"
            )
            for kind in METRIC_KINDS:
                text = html.escape(g.ellipsoids[kind].describe(short=True))
                rows.append(f"<div>{sw.format(COLORS[kind])}{text}</div>")
            opt = "; ".join(g.axes[f"{k}_max"].describe(short=True) for k in METRIC_KINDS)
            rows.append(f"<div>best axes: {html.escape(opt)}</div>")
        return (
            '<details id="dexmanip-legend" style="position:fixed;left:6px;top:6px;'
            "max-width:min(30vw,380px);max-height:min(45vh,calc(100vh - 12px));overflow:auto;padding:3px 6px;"
            "background:rgba(255,255,255,0.86);border:1px solid #aaa;border-radius:4px;"
            'font:11px/1.3 sans-serif;color:#111"><summary style="cursor:pointer;font-weight:bold">'
            "dexmanip legend</summary>" + "".join(rows) + "</details>" + _legend_script(self.screen_box())
        )


def _legend_script(box: tuple[float, float, float, float]) -> str:
    """The script that opens the legend (collapsed at first) when it fits and leaves the grasps free.

    It opens when the window is at least :data:`LEGEND_OPEN_MIN_SIZE` and the open legend's rectangle (as laid
    out) stays left of or above ``box`` (:meth:`SceneInfo.screen_box`) by :data:`LEGEND_CLEARANCE_PX`.
    Evaluated at load and on every resize until the user toggles the legend: a window's size at load (an
    iframe's, a headless browser's) is not always its final one.
    """
    left, _, _, top = (f"{x:.6g}" if math.isfinite(x) else ("-1e9" if x < 0 else "1e9") for x in box)
    return (
        "<script>(function(){var d=document.getElementById('dexmanip-legend');if(!d)return;var user=false;"
        "d.querySelector('summary').addEventListener('click',function(){user=true;});"
        "function fit(){if(user)return;var W=window.innerWidth,H=window.innerHeight,open=false;"
        f"if(window.innerWidth>={LEGEND_OPEN_MIN_SIZE[0]}&&window.innerHeight>={LEGEND_OPEN_MIN_SIZE[1]})"
        "{d.open=true;var r=d.getBoundingClientRect();"
        f"open=r.right+{LEGEND_CLEARANCE_PX}<=W/2+{left}*H/2||r.bottom+{LEGEND_CLEARANCE_PX}<=H/2-{top}*H/2;}}"
        "d.open=open;}fit();window.addEventListener('resize',fit);})();</script>"
    )


# ---------------------------------------------------------------------------- geometry helpers
def object_size(obj: GraspedObject) -> float:
    """Characteristic size of an object [m]: sphere/cylinder radius (or half length), half longest box edge."""
    if obj.shape == "sphere":
        return float(obj.radius)
    if obj.shape == "cylinder":
        return float(max(obj.radius, obj.length / 2.0))
    assert obj.size is not None
    return float(np.max(obj.size) / 2.0)


def _transform(rotation: np.ndarray | None = None, translation: np.ndarray | None = None) -> np.ndarray:
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    if translation is not None:
        T[:3, 3] = translation
    return T


def _rotation_y_to(d: np.ndarray) -> np.ndarray:
    """A rotation whose y column is the unit vector d (three.js cylinders and cones lie along y)."""
    d = np.asarray(d, float) / np.linalg.norm(d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(d, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, d)
    return np.column_stack([x, d, z])


def _tint(color: int, amount: float) -> int:
    """Mix a colour with white (amount 0: unchanged, 1: white)."""
    rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], float)
    mixed = np.round(rgb + (255.0 - rgb) * amount).astype(int)
    return int(mixed[0]) << 16 | int(mixed[1]) << 8 | int(mixed[2])


def _safe_name(name: str, taken: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "grasp"
    out, i = base, 2
    while out in taken:
        out, i = f"{base}_{i}", i + 1
    taken.add(out)
    return out


def ellipsoid_display(
    kind: str, axes: np.ndarray, semi_axes: np.ndarray, target: float, path: str, visible: bool = True
) -> EllipsoidDisplay:
    """Scale an ellipsoid for display: the longest finite semi-axis drawn ``target`` [m] (see module doc)."""
    semi = np.asarray(semi_axes, float).reshape(3)
    R = np.array(axes, float).reshape(3, 3)
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    finite = np.isfinite(semi) & (semi > 0)
    scale = target / float(semi[finite].max()) if finite.any() else float("nan")
    longest = target
    shown = np.empty(3)
    flat, clipped = [], []
    for i, s in enumerate(semi):
        if s == 0:
            shown[i] = FLAT_FRACTION * longest
            flat.append(i)
        elif math.isinf(s):
            shown[i] = CLIP_FACTOR * longest
            clipped.append(i)
        else:
            shown[i] = s * scale
    return EllipsoidDisplay(
        kind=kind,
        path=path,
        axes=R,
        semi_axes=semi,
        scale=scale,
        display_semi_axes=shown,
        flat=tuple(flat),
        clipped=tuple(clipped),
        visible=visible,
    )


def _object_geometry(obj: GraspedObject) -> tuple[mg.Geometry, np.ndarray]:
    """The meshcat geometry of the object and its placement in the grasp's world frame (4, 4)."""
    T = _transform(obj.rotation, obj.position)
    if obj.shape == "sphere":
        return mg.Sphere(obj.radius), T
    if obj.shape == "box":
        assert obj.size is not None
        return mg.Box([float(s) for s in obj.size]), T
    # three.js cylinders lie along y; the object's cylinder along its z axis
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    return mg.Cylinder(obj.length, obj.radius), T @ _transform(Rx)


def _object_corners(obj: GraspedObject) -> np.ndarray:
    if obj.shape == "sphere":
        half = np.full(3, obj.radius)
    elif obj.shape == "box":
        assert obj.size is not None
        half = obj.size / 2.0
    else:
        half = np.array([obj.radius, obj.radius, obj.length / 2.0])
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return obj.to_world(signs * half)


def hand_points(result: GraspAnalysis) -> np.ndarray:
    """World positions of every frame and visual geometry of the hand at the grasp [m]."""
    hand = result.grasp.hand
    model = hand.model
    data = model.createData()
    pin.forwardKinematics(model, data, result.q)
    pin.updateFramePlacements(model, data)
    pts = [np.array(f.translation) for f in data.oMf]
    if hand.visual_model is not None:
        vdata = hand.visual_model.createData()
        pin.updateGeometryPlacements(model, data, hand.visual_model, vdata)
        pts += [np.array(m.translation) for m in vdata.oMg]
    return np.array(pts)


# ---------------------------------------------------------------------------- meshcat windows
class _Reply:
    """Stands in for a ZeroMQ socket: keeps the bridge's last reply."""

    def __init__(self) -> None:
        self.last = b""

    def send(self, data: bytes) -> None:
        self.last = data


class _SceneRecorder:
    """meshcat's own scene tree and static-page generator, run in-process with no server."""

    def __init__(self) -> None:
        self.tree = SceneTree()
        self.zmq_socket = _Reply()

    def forward_to_websockets(self, frames: list[bytes]) -> None:
        """No browser is attached to a recorder."""

    def handle(self, frames: list[bytes]) -> bytes:
        ZMQWebSocketBridge.handle_zmq(self, frames)  # type: ignore[arg-type]
        return self.zmq_socket.last

    def static_html(self) -> str:
        return self.handle([b"get_scene"]).decode("utf-8")


class _Window:
    """A meshcat window that records every command (for static HTML) and forwards it to a live server.

    Every command sent to the server starts with the session token frame (:mod:`dexmanip.viz.server`);
    a reply other than ``ok`` (the server refused the command) or no reply within ``timeout`` seconds is a
    :class:`VisualizationError`.
    """

    def __init__(
        self, zmq_url: str | None = None, token: bytes = b"", web_url: str | None = None, timeout: float = 30.0
    ) -> None:
        self.recorder = _SceneRecorder()
        self.live: Any = None
        self.web_url: str | None = web_url
        self.token = token
        self.timeout = timeout
        if zmq_url is not None:
            import zmq

            socket: Any = zmq.Context.instance().socket(zmq.REQ)
            socket.setsockopt(zmq.LINGER, 0)
            socket.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
            socket.setsockopt(zmq.SNDTIMEO, int(timeout * 1000))
            socket.connect(zmq_url)
            self.live = socket

    def _request(self, frames: list[bytes]) -> bytes:
        import zmq

        try:
            self.live.send_multipart([self.token, *frames])
            reply = bytes(self.live.recv())
        except zmq.Again as exc:
            self.close()
            raise VisualizationError(f"the meshcat server did not answer within {self.timeout:.0f} s") from exc
        if reply.startswith(b"error"):
            raise VisualizationError(f"the meshcat server refused a command: {reply.decode('utf-8', 'replace')}")
        return reply

    def send(self, command: Any) -> None:
        data = command.lower()
        frames = [data["type"].encode("utf-8"), data["path"].encode("utf-8"), umsgpack.packb(data)]
        self.recorder.handle(frames)
        if self.live is not None:
            self._request(frames)

    def send_raw(self, frames: list[bytes]) -> bytes:
        if self.live is None:
            return b""
        return self._request(frames)

    def get_scene(self) -> str:
        return self.recorder.static_html()

    def open(self) -> None:
        if self.web_url:
            webbrowser.open(self.web_url, new=2)

    def close(self) -> None:
        if self.live is not None:
            self.live.close(linger=0)
            self.live = None


# ---------------------------------------------------------------------------- what a page may embed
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
                raise VisualizationError(
                    f"{o.source}: mesh file {f} (an MJCF <mesh file>, with its <compiler meshdir/assetdir>) is "
                    f"outside the model's folder and the declared package folders ({', '.join(map(str, roots))}), "
                    "and its vertices would be embedded in the page; move it inside, or pass --trust-model "
                    "(trust_model=True) if you trust the model"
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
                raise VisualizationError(
                    f"{hand.origin.source}: {what} {f} of visual {geom.name!r} is outside the model's folder and "
                    f"the declared package folders ({', '.join(str(r) for r in roots)}), and would be embedded "
                    "in the page; move it inside, declare its folder with --package-dir, or pass --trust-model "
                    "(trust_model=True) if you trust the model"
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


# ---------------------------------------------------------------------------- drawing
def _material(color: int, opacity: float = 1.0, wireframe: bool = False) -> mg.MeshPhongMaterial:
    return mg.MeshPhongMaterial(color=color, opacity=opacity, wireframe=wireframe, shininess=40)


def _draw_arrow(node: meshcat.Visualizer, half_length: float, radius: float, color: int) -> None:
    """A double-headed arrow along the node's y axis, centred at the node's origin."""
    head = min(3.5 * radius * 2.0, 0.4 * half_length)
    mat = _material(color)
    node["shaft"].set_object(mg.Cylinder(2.0 * (half_length - head), radius), mat)
    flip = np.diag([1.0, -1.0, -1.0])
    cone = mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.4 * radius)
    node["head_pos"].set_object(cone, mat)
    node["head_pos"].set_transform(_transform(translation=np.array([0.0, half_length - head / 2, 0.0])))
    node["head_neg"].set_object(mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.4 * radius), mat)
    node["head_neg"].set_transform(_transform(flip, np.array([0.0, -(half_length - head / 2), 0.0])))


def _with_visuals(hand: Hand, trust_model: bool = False) -> Hand:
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


def _rgba_color(rgba: Any) -> int:
    c = np.clip(np.round(np.asarray(rgba, float)[:3] * 255.0), 0, 255).astype(int)
    return int(c[0]) << 16 | int(c[1]) << 8 | int(c[2])


def _hand_material(geom: pin.GeometryObject) -> mg.MeshPhongMaterial:
    """The model's colour of a visual (``meshColor``: URDF material rgba, MJCF geom rgba), opacity = alpha."""
    rgba = np.asarray(geom.meshColor, float)
    alpha = float(rgba[3]) if rgba.size > 3 else 1.0
    return mg.MeshPhongMaterial(color=_rgba_color(rgba), opacity=alpha, transparent=alpha < 1.0)


def _draw_hand_meshes(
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
            if geometry_type != pin.GeometryType.VISUAL:
                return super().loadViewerGeometryObject(geometry_object, geometry_type, color)
            node = self.viewer[self.getViewerNodeName(geometry_object, geometry_type)]
            if mesh is not None:
                v, f = mesh
                node.set_object(
                    mg.TriangularMeshGeometry(v.astype(np.float32), f.astype(np.uint32)),
                    _hand_material(geometry_object),
                )
                return None
            super().loadViewerGeometryObject(geometry_object, geometry_type, color)
            return None

    viz = _Visualizer(hand.model, None, hand.visual_model)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=path)
    viz.display(q)
    return drawn


def _draw_hand(
    vis: meshcat.Visualizer,
    result: GraspAnalysis,
    path: str,
    trust_model: bool = False,
    budget: dict[str, int] | None = None,
) -> tuple[list[MeshDisplay], np.ndarray]:
    """Draw the hand (visual meshes, else a skeleton); the simplified meshes and its outline (world [m])."""
    hand = _with_visuals(result.grasp.hand, trust_model)
    if hand.visual_model is None:  # no visual geometry: a skeleton of rods between the frames' origins
        model, data = hand.model, hand.model.createData()
        pin.forwardKinematics(model, data, result.q)
        pin.updateFramePlacements(model, data)
        radius = 0.06 * object_size(result.grasp.obj)
        rod, joint = _material(SKELETON_COLOR), _material(CONTACT_COLOR)
        for i, frame in enumerate(model.frames):
            if i == 0 or frame.type == pin.FrameType.OP_FRAME:
                continue
            a = np.array(data.oMf[frame.parentFrame].translation)
            b = np.array(data.oMf[i].translation)
            length = float(np.linalg.norm(b - a))
            node = vis[path]["skeleton"][_safe_name(str(frame.name), set())]
            if length > 1e-9:
                node.set_object(mg.Cylinder(length, radius), rod)
                node.set_transform(_transform(_rotation_y_to(b - a), (a + b) / 2.0))
            if frame.type == pin.FrameType.JOINT:
                vis[path]["skeleton"][f"{_safe_name(str(frame.name), set())}_joint"].set_object(
                    mg.Sphere(1.3 * radius), joint
                )
                vis[path]["skeleton"][f"{_safe_name(str(frame.name), set())}_joint"].set_transform(
                    _transform(translation=b)
                )
        return [], hand_points(result)
    from ..hand.policy import model_policy

    if not (trust_model or model_policy().trust_model):
        check_mesh_files(hand)
    drawn = _draw_hand_meshes(vis, hand, result.q, path, budget or {})
    return drawn, np.vstack([hand_points(result), _visual_points(hand, result.q)])


def _visual_points(hand: Hand, q: np.ndarray) -> np.ndarray:
    """World positions [m] of the hand's visual geometry at q: mesh vertices, corners of primitives' boxes."""
    import coal

    assert hand.visual_model is not None
    data = hand.model.createData()
    vdata = hand.visual_model.createData()
    pin.updateGeometryPlacements(hand.model, data, hand.visual_model, vdata, q)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    pts = [np.zeros((0, 3))]
    for geom, placement in zip(hand.visual_model.geometryObjects, vdata.oMg, strict=True):
        shape = geom.geometry
        if isinstance(shape, coal.BVHModelBase):
            local = np.asarray(shape.vertices(), float).reshape(-1, 3)
        else:
            shape.computeLocalAABB()
            lo, hi = np.asarray(shape.aabb_local.min_, float), np.asarray(shape.aabb_local.max_, float)
            local = lo + corners * (hi - lo)
        pts.append(local @ np.asarray(placement.rotation).T + np.asarray(placement.translation))
    return np.vstack(pts)


def _draw_grasp(
    vis: meshcat.Visualizer,
    result: GraspAnalysis,
    group: str,
    offset: np.ndarray,
    fraction: float,
    trust_model: bool = False,
    budget: dict[str, int] | None = None,
    meshes: list[MeshDisplay] | None = None,
) -> GraspLayer:
    obj = result.grasp.obj
    size = object_size(obj)
    target = fraction * size
    p_ref = np.asarray(result.p_world_reference, float)
    g = vis[group]
    g.set_transform(_transform(translation=offset))
    paths = {name: f"{group}/{name}" for name in ("hand", "object", "contacts", "reference", "ellipsoids", "axes")}

    drawn, hand_outline = _draw_hand(vis, result, paths["hand"], trust_model, budget or {})
    if meshes is not None:
        meshes.extend(drawn)

    geom, T = _object_geometry(obj)
    vis[paths["object"]].set_object(geom, _material(OBJECT_COLOR, OPACITY["object"]))
    vis[paths["object"]].set_transform(T)

    marker = 0.1 * size
    for state in result.contacts:
        node = vis[paths["contacts"]][_safe_name(state.contact.name, set())]
        node.set_transform(_transform(_rotation_y_to(state.normal_world), state.p_world))
        node["marker"].set_object(mg.Sphere(marker), _material(CONTACT_COLOR))
        needle = 0.45 * size
        node["normal"].set_object(mg.Cylinder(needle, 0.018 * size), _material(CONTACT_COLOR))
        node["normal"].set_transform(_transform(translation=np.array([0.0, needle / 2.0, 0.0])))

    vis[paths["reference"]].set_object(mg.Sphere(0.07 * size), _material(REFERENCE_COLOR))
    vis[paths["reference"]].set_transform(_transform(translation=p_ref))

    ellipsoids: dict[str, EllipsoidDisplay] = {}
    axes: dict[str, AxisDisplay] = {}
    for kind in METRIC_KINDS:
        summary = result.summary(kind)
        visible = kind != "angular"
        epath = f"{paths['ellipsoids']}/{kind}"
        el = ellipsoid_display(
            kind, summary.ellipsoid.axes, summary.ellipsoid.semi_axes, target, epath, visible=visible
        )
        ellipsoids[kind] = el
        node = vis[epath]
        node.set_transform(_transform(el.axes, p_ref))
        wire = kind == "force"
        node.set_object(
            mg.Ellipsoid([float(x) for x in el.display_semi_axes]),
            _material(COLORS[kind], OPACITY[kind], wireframe=wire),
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
            half = _ARROW_LENGTH[kind] * target
            radius = _ARROW_RADIUS[kind] * size * (1.0 if which == "max" else 0.55)
            color = COLORS[kind] if which == "max" else _tint(COLORS[kind], 0.45)
            anode = vis[apath]
            anode.set_transform(_transform(_rotation_y_to(direction), p_ref))
            _draw_arrow(anode, half, radius, color)
            meaningful = bool(ex.max > 0)
            if not meaningful:
                anode.set_property("visible", False)
            axes[key] = AxisDisplay(
                kind=kind,
                which=which,
                path=apath,
                direction=np.asarray(direction, float),
                value=float(value),
                half_length=half,
                visible=meaningful,
                multiplicity=mult,
            )
        paths[f"ellipsoids/{kind}"] = epath
    for key in axes:
        paths[f"axes/{key}"] = axes[key].path

    pts = [hand_points(result), _object_corners(obj), p_ref + np.array([[-1, -1, -1], [1, 1, 1]]) * 1.45 * target]
    allpts = np.vstack(pts) + offset
    bounds = np.array([allpts.min(axis=0), allpts.max(axis=0)])
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    shown = [hand_outline, _object_corners(obj)]
    shown += [p_ref + (signs * e.display_semi_axes) @ np.asarray(e.axes).T for e in ellipsoids.values() if e.visible]
    shown += [p_ref + np.outer([-1.0, 1.0], a.direction) * a.half_length for a in axes.values() if a.visible]
    return GraspLayer(
        name=result.name,
        group=group,
        offset=np.asarray(offset, float),
        p_world_reference=p_ref,
        object_size=size,
        bounds=bounds,
        ellipsoids=ellipsoids,
        axes=axes,
        paths=paths,
        object_description=obj.describe(),
        model=result.model,
        outline=np.vstack(shown) + offset,
    )


def _as_list(results: GraspAnalysis | Sequence[GraspAnalysis]) -> list[GraspAnalysis]:
    items = [results] if isinstance(results, GraspAnalysis) else list(results)
    if not items:
        raise ConfigurationError("nothing to show: give at least one GraspAnalysis")
    for r in items:
        if not isinstance(r, GraspAnalysis):
            raise ConfigurationError(f"expected GraspAnalysis objects (from Grasp.analyze()), got {type(r).__name__}")
    return items


def _screen_right(direction: np.ndarray | None = None) -> np.ndarray:
    """Horizontal unit vector pointing to the right of a view from ``direction`` (target to camera).

    Without a direction: the default view (:data:`CAMERA_AZIMUTH_DEG`).
    """
    if direction is None:
        az = np.radians(CAMERA_AZIMUTH_DEG)
        return np.array([-np.sin(az), np.cos(az), 0.0])
    right = np.array([-direction[1], direction[0], 0.0])  # (-d) x z
    return right / np.linalg.norm(right)


def _unit(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    el, az = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def palm_to_object(result: GraspAnalysis) -> np.ndarray:
    """Unit vector (world frame) from the palm to the object's centre: the side the palm faces.

    The palm is the centroid of the fingers' first own joints (the knuckles: the first joint of each chain
    that no other finger shares, so a wrist or forearm is left out); with no such joint, the palm frame.
    """
    hand = result.grasp.hand
    model, data = hand.model, hand.model.createData()
    pin.forwardKinematics(model, data, result.q)
    pin.updateFramePlacements(model, data)
    counts: dict[str, int] = {}
    for f in hand.fingers:
        for j in f.joint_names:
            counts[j] = counts.get(j, 0) + 1
    knuckles = []
    for f in hand.fingers:
        own = [j for j in f.joint_names if counts[j] == 1] or list(f.joint_names)
        if own and model.existJointName(own[0]):
            knuckles.append(np.array(data.oMi[model.getJointId(own[0])].translation))
    if knuckles:
        p_world_palm = np.mean(knuckles, axis=0)
    else:
        p_world_palm = np.array(data.oMf[model.getFrameId(hand.palm_frame)].translation)
    d = np.asarray(result.grasp.obj.position, float) - p_world_palm
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])


def camera_direction(preset: str, palm_direction: np.ndarray) -> np.ndarray:
    """Unit vector from the target to the camera (world frame) for a camera preset.

    - ``"auto"``: from the palm side, a three-quarter view: the horizontal part of ``palm_direction`` (palm
      to object, :func:`palm_to_object`) turned 35 deg about z, raised 20 deg above it (clipped to
      [-30, 60] deg); when the palm faces up or down (within 20 deg of vertical) the default view
      (:data:`CAMERA_ELEVATION_DEG`, :data:`CAMERA_AZIMUTH_DEG`), below the scene if the palm faces down.
      The result always makes less than 75 deg with ``palm_direction``: the camera is never behind the hand.
    - ``"palm"``: along ``palm_direction`` (tilted 17 deg off the vertical when it is vertical).
    - ``"top"``: from above (elevation 80 deg, from -y); ``"front"``: from -y; ``"side"``: from +x (both at
      elevation 15 deg). These three ignore the hand.
    """
    d0 = np.asarray(palm_direction, float)
    d0 = d0 / np.linalg.norm(d0)
    horizontal = float(np.hypot(d0[0], d0[1]))
    if preset == "top":
        return _unit(80.0, -90.0)
    if preset == "front":
        return _unit(15.0, -90.0)
    if preset == "side":
        return _unit(15.0, 0.0)
    if preset == "palm":
        if horizontal < 0.3:
            el = 73.0 if d0[2] > 0 else -73.0
            return _unit(el, CAMERA_AZIMUTH_DEG)
        return d0
    if preset != "auto":
        raise ConfigurationError(f"unknown camera preset {preset!r}; choose one of {', '.join(CAMERA_PRESETS)}")
    if horizontal < np.sin(np.radians(20.0)):
        el = CAMERA_ELEVATION_DEG if d0[2] >= 0 else -CAMERA_ELEVATION_DEG
        return _unit(el, CAMERA_AZIMUTH_DEG)
    az = np.degrees(np.arctan2(d0[1], d0[0])) + 35.0
    el = float(np.clip(np.degrees(np.arcsin(np.clip(d0[2], -1.0, 1.0))) + 20.0, -30.0, 60.0))
    d = _unit(el, az)
    while d @ d0 < np.cos(np.radians(75.0)):
        d = (d + d0) / np.linalg.norm(d + d0)
    return d


def fit_camera(
    points: np.ndarray, target: np.ndarray, direction: np.ndarray, fov_deg: float = CAMERA_FOV_DEG
) -> Camera:
    """The camera at ``target + D direction`` looking at ``target`` that keeps every point in view.

    With f = -direction, right r = f x z, up u = r x f, a point p at q = p - target is in a pinhole's
    vertical field of view when |q . u| <= tan(fov / 2) (D - q . direction), and in the horizontal one
    (window at least as wide as tall) when |q . r| <= the same. D is the smallest distance satisfying both
    for every point, times :data:`CAMERA_FIT_MARGIN` [m].
    """
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    right = _screen_right(d)
    up = np.cross(right, -d)
    q = np.atleast_2d(points) - target
    t = np.tan(np.radians(fov_deg) / 2.0)
    need = q @ d + np.maximum(np.abs(q @ right), np.abs(q @ up)) / t
    distance = CAMERA_FIT_MARGIN * max(float(need.max()), float((q @ d).max()) * 1.05, 1e-3)
    return Camera(position=target + distance * d, target=np.asarray(target, float).copy(), fov_deg=fov_deg)


def content_points(result: GraspAnalysis, fraction: float) -> np.ndarray:
    """What the view must show of one grasp [m], world frame: hand points, object corners, ellipsoid box."""
    target = fraction * object_size(result.grasp.obj)
    p_ref = np.asarray(result.p_world_reference, float)
    box = p_ref + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * 1.45 * target
    return np.vstack([hand_points(result), _object_corners(result.grasp.obj), box])


def _layout_offsets(results: list[GraspAnalysis], fraction: float, u: np.ndarray | None = None) -> list[np.ndarray]:
    """Offsets [m] placing the grasps side by side (left to right in the initial view), 30 % gaps."""
    u = _screen_right() if u is None else u
    extents = []
    for r in results:
        size = object_size(r.grasp.obj)
        pts = np.vstack(
            [
                hand_points(r),
                _object_corners(r.grasp.obj),
                r.p_world_reference + np.array([[-1, 0, 0], [1, 0, 0]]) * 1.45 * fraction * size,
            ]
        )
        along = pts @ u
        extents.append((float(along.min()), float(along.max())))
    gap = 0.3 * max(hi - lo for lo, hi in extents)
    shifts = [0.0]
    for (_, hi_prev), (lo, _) in itertools.pairwise(extents):
        shifts.append(shifts[-1] + hi_prev + gap - lo)
    return [s * u for s in shifts]


def build_scene(
    vis: meshcat.Visualizer,
    results: GraspAnalysis | Sequence[GraspAnalysis],
    *,
    fraction: float = ELLIPSOID_FRACTION,
    trust_model: bool = False,
    camera: str = "auto",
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
        side of the first grasp). The distance fits every hand frame, the object and the ellipsoids in the
        field of view (:func:`fit_camera`).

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
    items = _as_list(results)
    if not (np.isfinite(fraction) and 0 < fraction <= 100):
        raise ConfigurationError(
            f"the display scale (--scale, the ellipsoids' size in object sizes) must be in (0, 100], got {fraction}"
        )
    if camera not in CAMERA_PRESETS:
        raise ConfigurationError(f"unknown camera preset {camera!r}; choose one of {', '.join(CAMERA_PRESETS)}")
    with random_ids():
        return _build_scene(vis, items, fraction, trust_model, camera)


def _build_scene(
    vis: meshcat.Visualizer, items: list[GraspAnalysis], fraction: float, trust_model: bool, preset: str = "auto"
) -> SceneInfo:
    vis["/Background"].set_property("top_color", BACKGROUND[0])
    vis["/Background"].set_property("bottom_color", BACKGROUND[1])
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    root = vis["dexmanip"]
    taken: set[str] = set()
    layers = []
    direction = camera_direction(preset, palm_to_object(items[0]))
    u = _screen_right(direction)
    offsets = _layout_offsets(items, fraction, u)
    budget = {"mesh": MESH_FACE_BUDGET, "total": max(TOTAL_FACE_BUDGET // len(items), MESH_FACE_BUDGET)}
    meshes: list[MeshDisplay] = []
    for r, off in zip(items, offsets, strict=True):
        group = f"dexmanip/{_safe_name(r.name, taken)}"
        layers.append(_draw_grasp(vis, r, group, off, fraction, trust_model, budget, meshes))
    lo = np.min([g.bounds[0] for g in layers], axis=0)
    hi = np.max([g.bounds[1] for g in layers], axis=0)
    centre = (lo + hi) / 2.0
    root.set_transform(_transform(translation=-centre))
    points = np.vstack([content_points(r, fraction) + off for r, off in zip(items, offsets, strict=True)])
    camera = fit_camera(points, centre, direction)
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


def _page(info: SceneInfo, page: str) -> str:
    title = "dexmanip: " + ", ".join(g.name for g in info.layers)
    page = page.replace("<title>MeshCat</title>", f"<title>{html.escape(title)}</title>", 1)
    return page.replace("</body>", info.overlay_html() + "\n</body>", 1)


# ---------------------------------------------------------------------------- public API
def scene_html(
    results: GraspAnalysis | Sequence[GraspAnalysis],
    *,
    fraction: float = ELLIPSOID_FRACTION,
    trust_model: bool = False,
    camera: str = "auto",
) -> tuple[str, SceneInfo]:
    """The standalone HTML page of the scene (no server needed to view it) and what it shows.

    ``trust_model``, ``camera``: see :func:`build_scene`.
    """
    window = _Window()
    vis = meshcat.Visualizer(window=window)
    info = build_scene(vis, results, fraction=fraction, trust_model=trust_model, camera=camera)
    page = _page(info, vis.static_html())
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
    results: GraspAnalysis | Sequence[GraspAnalysis],
    *,
    fraction: float = ELLIPSOID_FRACTION,
    trust_model: bool = False,
    camera: str = "auto",
    height_px: int = 520,
) -> StaticScene:
    """The scene for a Jupyter cell: the standalone page of :func:`scene_html`, shown inline (no server).

    Put it last in a cell (or pass it to ``IPython.display.display``).
    """
    page, info = scene_html(results, fraction=fraction, trust_model=trust_model, camera=camera)
    return StaticScene(page, info, height_px)


def export_html(
    results: GraspAnalysis | Sequence[GraspAnalysis],
    path: str | os.PathLike[str],
    *,
    fraction: float = ELLIPSOID_FRACTION,
    inputs: Sequence[str | os.PathLike[str]] = (),
    force: bool = False,
    trust_model: bool = False,
    camera: str = "auto",
) -> SceneInfo:
    """Write the scene as one standalone HTML file that any browser opens with no server.

    Written atomically; never over one of ``inputs`` nor over an existing file unless ``force``.

    Parameters
    ----------
    results
        One analysis or a list of them (drawn side by side).
    path
        Output file (``.html``).
    fraction
        Display scale (see :func:`build_scene`).
    trust_model
        Embed mesh files from anywhere the model names (see :func:`build_scene`).
    camera
        Camera preset (see :func:`build_scene`).

    Returns
    -------
    SceneInfo
        What was drawn; ``size_bytes`` is the size of the written file [bytes].
    """
    from ..io.outputs import atomic_write

    page, info = scene_html(results, fraction=fraction, trust_model=trust_model, camera=camera)
    atomic_write(Path(path), page, inputs=inputs, force=force)
    return info


class MeshcatView:
    """A live meshcat viewer (server on 127.0.0.1) showing analysed grasps. Close it with :meth:`close`.

    Attributes
    ----------
    url
        The viewer's address, ``http://127.0.0.1:<port>/static/``.
    zmq_url
        The server's ZeroMQ address (``ipc://`` in a private folder, or ``tcp://127.0.0.1:<port>``). The
        server refuses commands that do not start with this session's secret token, which only
        ``visualizer`` holds: other meshcat clients cannot drive it.
    scene
        What was drawn (:class:`SceneInfo`).
    visualizer
        The ``meshcat.Visualizer``, to add to the scene. Geometry created outside :func:`build_scene`
        carries meshcat's default ``uuid1`` ids; wrap it in :func:`random_ids` before exporting a page.
    """

    def __init__(self, process: subprocess.Popen[bytes], window: _Window, scene: SceneInfo, zmq_url: str) -> None:
        self._process = process
        self._window = window
        self.visualizer = meshcat.Visualizer(window=window)
        self.scene = scene
        assert window.web_url is not None
        self.url: str = window.web_url
        self.zmq_url = zmq_url

    def _repr_html_(self) -> str:
        """The live viewer in a notebook cell (an iframe on the server's page)."""
        return (
            '<div style="height:520px;width:100%;resize:both;overflow:hidden">'
            f'<iframe src="{html.escape(self.url)}" style="width:100%;height:100%;border:none"></iframe></div>'
        )

    def static_html(self) -> str:
        """The current scene as a standalone HTML page (with the legend)."""
        return _page(self.scene, self.visualizer.static_html())

    def export_html(self, path: str | os.PathLike[str], *, force: bool = False) -> Path:
        """Write :meth:`static_html` to ``path`` (atomically; an existing file only with ``force``)."""
        from ..io.outputs import atomic_write

        return atomic_write(Path(path), self.static_html(), force=force)

    def open(self) -> None:
        """Open the viewer in the default web browser."""
        webbrowser.open(self.url, new=2)

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self._process.poll() is None

    def wait(self) -> None:
        """Block until the server stops or the user presses Ctrl-C (then close, without a traceback)."""
        try:
            while self.running:
                time.sleep(0.25)
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def close(self) -> None:
        """Stop the server."""
        self._window.close()
        _stop(self._process)

    def __enter__(self) -> MeshcatView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        names = ", ".join(g.name for g in self.scene.layers)
        state = "running" if self.running else "stopped"
        return f"MeshcatView({self.url!r}, grasps=[{names}], {state})"


def _stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    if process.stdout is not None:
        process.stdout.close()


def _line_waiter(stream: IO[bytes]) -> Any:
    """A function ``wait(seconds) -> bool``: whether ``stream`` has output to read within ``seconds``.

    POSIX ``select``; elsewhere it always says True (and ``readline`` blocks).
    """
    if os.name != "posix":
        return lambda seconds: True
    import select

    def wait(seconds: float) -> bool:
        readable, _, _ = select.select([stream], [], [], max(seconds, 0.0))
        return bool(readable)

    return wait


def _start_server(timeout: float = 30.0) -> tuple[subprocess.Popen[bytes], str, str, bytes]:
    """Start :mod:`dexmanip.viz.server`; return the process, its ZeroMQ URL, its web URL and the token.

    The token arrives on the server's stdout pipe, which only this process reads; it never appears on a
    command line or in the environment.
    """
    log: IO[bytes] = tempfile.TemporaryFile()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "dexmanip.viz.server"],
        bufsize=0,  # unbuffered: select() on the pipe then sees every line readline has not consumed
        stdout=subprocess.PIPE,
        stderr=log,
        stdin=subprocess.DEVNULL,
        env=env,
        start_new_session=True,
    )
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout
    found: dict[str, str] = {}
    ready = _line_waiter(proc.stdout)
    try:
        while time.monotonic() < deadline and "web_url" not in found:
            if not ready(deadline - time.monotonic()):
                continue  # nothing yet: the loop ends at the deadline
            line = proc.stdout.readline().decode("utf-8", "replace").strip()
            key, sep, value = line.partition("=")
            if sep and key in ("token", "zmq_url", "web_url"):
                found[key] = value
            if not line and proc.poll() is not None:
                log.seek(0)
                tail = log.read().decode("utf-8", "replace").strip().splitlines()[-5:]
                raise VisualizationError(
                    "the meshcat server exited at start-up (exit code "
                    f"{proc.returncode}): {' | '.join(tail) or 'no output'}"
                )
        if not {"token", "zmq_url", "web_url"} <= found.keys():
            raise VisualizationError(f"the meshcat server did not start within {timeout:.0f} s")
    except BaseException:
        _stop(proc)
        raise
    finally:
        log.close()
    return proc, found["zmq_url"], found["web_url"], found["token"].encode("ascii")


def show(
    results: GraspAnalysis | Sequence[GraspAnalysis],
    *,
    open_browser: bool = True,
    fraction: float = ELLIPSOID_FRACTION,
    trust_model: bool = False,
    camera: str = "auto",
) -> MeshcatView:
    """Start a meshcat server on 127.0.0.1, draw the grasps, and return the live view.

    The server answers only requests that name it (``Host`` / ``Origin`` 127.0.0.1, localhost or [::1] with
    its port) and takes scene commands only from this process (see :mod:`dexmanip.viz.server`).

    Parameters
    ----------
    results
        One analysis or a list of them (drawn side by side).
    open_browser
        Open the viewer in the default web browser (False: headless server).
    fraction
        Display scale (see :func:`build_scene`).
    trust_model
        Embed mesh files from anywhere the model names (see :func:`build_scene`).
    camera
        Camera preset (see :func:`build_scene`).

    Returns
    -------
    MeshcatView
        ``.url``, ``.scene``; ``.wait()`` blocks until Ctrl-C, ``.close()`` stops the server.
    """
    items = _as_list(results)
    proc, zmq_url, web_url, token = _start_server()
    atexit.register(_stop, proc)
    try:
        window = _Window(zmq_url, token, web_url)
        vis = meshcat.Visualizer(window=window)
        info = build_scene(vis, items, fraction=fraction, trust_model=trust_model, camera=camera)
        window.send_raw([b"dexmanip_overlay", info.overlay_html().encode("utf-8")])
        view = MeshcatView(proc, window, info, zmq_url)
    except BaseException:
        _stop(proc)
        raise
    if open_browser:
        view.open()
    return view
