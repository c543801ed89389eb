"""Display maths of the viewer: colours, ellipsoid scales, axis arrows, camera and layout (no meshcat here).

Display scale. The velocity ellipsoid's semi-axes are sqrt(M_v) [m per rad/s of joint speed], the force
ellipsoid's sqrt(M_f) [m^-1, N per N m of joint torque], the angular one's sqrt(M_w) [dimensionless]:
none of them is a length in the scene. Each ellipsoid is therefore scaled on its own so that its longest
finite semi-axis is drawn ``fraction`` times the object's size (the sphere's or cylinder's radius, half the
box's longest edge), centred at the reference point; :class:`EllipsoidDisplay` and the legend state each
scale. A zero semi-axis (a direction the grasp cannot move in) is drawn flat, with a thickness of
:data:`FLAT_FRACTION` of the drawn longest axis; an infinite one is clipped to :data:`CLIP_FACTOR` times
that length. Both are said in the legend. The force ellipsoid, which usually encloses the object and the
fingertips, is drawn as a wireframe.

No ellipsoid hides the object entirely: a solid one (not a wireframe) that would enclose it (no point of its
surface further out than :data:`ENCLOSING_MARGIN` in the ellipsoid's norm, a large ``fraction`` or a round
ellipsoid) is drawn translucent, at :data:`ENCLOSING_OPACITY` (:func:`keep_object_visible`).

Coordinates: the scene is the first grasp's world (palm) frame [m]; grasp i is translated by
``GraspLayer.offset``. The viewer shows the whole scene shifted by the camera's target (so that its orbit
centre, the viewer's origin, is the middle of the scene); :class:`Camera` is given in scene coordinates.
"""

from __future__ import annotations

import itertools
import math
import re
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..analysis import GraspAnalysis
from ..directions import axis_angles, direction
from ..errors import ConfigurationError
from ..formatting import fmt_value
from ..objects import GraspedObject

if TYPE_CHECKING:
    from .polytope import PolytopeDisplay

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
#: The ellipsoids drawn as a wireframe (the others are solid).
WIREFRAME_KINDS = ("force",)
#: Largest opacity of a solid ellipsoid that encloses the object (so that the object shows through it).
ENCLOSING_OPACITY = 0.4
#: A solid ellipsoid encloses the object when no point of the object's surface lies further out than this,
#: in the ellipsoid's norm (1: on its surface), i.e. the object sticks out by less than 5 %.
ENCLOSING_MARGIN = 1.05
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
#: Camera distance as a multiple of the smallest one that keeps every framed point inside the view.
CAMERA_FIT_MARGIN = 1.15
#: Camera presets (:func:`camera_direction`); ``"auto"`` looks at the grasp from the palm side.
CAMERA_PRESETS = ("auto", "palm", "top", "front", "side")

METRIC_KINDS = ("velocity", "force", "angular")
_UNITS = {"velocity": "m", "force": "m^-1", "angular": "1"}
_SYMBOL = {"velocity": "M_v", "force": "M_f", "angular": "M_w"}
_METRIC_UNITS = {"velocity": "m^2", "force": "m^-2", "angular": ""}
# Axis arrows: half-length as a multiple of the drawn longest semi-axis, shaft radius in object sizes.
ARROW_LENGTH = {"velocity": 1.38, "force": 1.26, "angular": 1.14}
ARROW_RADIUS = {"velocity": 0.035, "force": 0.05, "angular": 0.065}
#: The corners (8, 3) of the cube [-1, 1]^3, x slowest.
CUBE_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))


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
    opacity
        Opacity it is drawn with, in (0, 1] (:data:`OPACITY`, lowered by :func:`keep_object_visible`).
    encloses_object
        Whether the drawn ellipsoid (solid) would enclose the object, and is drawn translucent for it.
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
    opacity: float = 1.0
    encloses_object: bool = False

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
        if self.encloses_object:
            notes.append(f"translucent ({self.opacity:g}): it encloses the object")
        extra = f"; {'; '.join(notes)}" if notes else ""
        hidden = "" if self.visible else " (hidden at first)"
        name = self.kind if short else f"{self.kind} ellipsoid"
        values = ", ".join(fmt_value(x, ".4g") for x in semi)
        return f"{name}{hidden}: semi-axes sqrt({_SYMBOL[self.kind]}) = [{values}] {unit}, {scale}{extra}"


@dataclass(frozen=True)
class AxisDisplay:
    """A best or worst axis of a metric, drawn as a double-headed arrow through the reference point.

    ``visible`` says whether the arrow is shown at first: not when its metric's ellipsoid starts hidden (the
    angular one), nor when the metric is 0 in every direction (``zero``: no axis is better than another).
    """

    kind: str
    which: str
    path: str
    direction: np.ndarray
    value: float
    half_length: float
    visible: bool = True
    multiplicity: int = 1
    zero: bool = False

    def describe(self, short: bool = False) -> str:
        """One line: the metric's value along the axis and its (alpha, beta) angles."""
        if self.zero:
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
        Lower and upper corners (2, 3) of the box of the hand's drawn geometry and the object, in scene
        coordinates [m]; the camera looks at the centre of the grasps' boxes (:func:`frame_camera`).
    outline
        Points (n, 3) whose convex hull holds what is shown at first, in scene coordinates [m]: the hand's
        visual vertices (or frames), the object's corners, the visible ellipsoids' boxes and arrow ends. The
        legend opens only where it leaves their projection free (:meth:`SceneInfo.screen_box`).
    ellipsoids, axes
        How the ellipsoids and axes are drawn, by kind and by ``"<kind>_<max|min>"``.
    paths
        meshcat path of each layer (``hand``, ``object``, ``contacts``, ``reference``, ...).
    polytopes
        How the capacity polytopes asked for are drawn, by kind (:mod:`dexmanip.viz.polytope`).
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
    polytopes: dict[str, PolytopeDisplay] = field(default_factory=dict)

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


# ---------------------------------------------------------------------------- geometry helpers
def half_extents(obj: GraspedObject) -> np.ndarray:
    """Half the edges (3,) [m] of the object's bounding box in its own axes: (r, r, r), size / 2 or (r, r, L / 2)."""
    if obj.shape == "sphere":
        return np.full(3, float(obj.radius))
    if obj.shape == "box":
        assert obj.size is not None
        return np.asarray(obj.size, float) / 2.0
    return np.array([obj.radius, obj.radius, obj.length / 2.0])


def object_size(obj: GraspedObject) -> float:
    """Characteristic size of an object [m]: sphere/cylinder radius (or half length), half longest box edge."""
    return float(np.max(half_extents(obj)))


def tint(color: int, amount: float) -> int:
    """Mix a colour with white (amount 0: unchanged, 1: white)."""
    rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], float)
    mixed = np.round(rgb + (255.0 - rgb) * amount).astype(int)
    return int(mixed[0]) << 16 | int(mixed[1]) << 8 | int(mixed[2])


def ellipsoid_display(
    kind: str, axes: np.ndarray, semi_axes: np.ndarray, target: float, path: str, visible: bool = True
) -> EllipsoidDisplay:
    """Scale an ellipsoid for display: the longest finite semi-axis drawn ``target`` [m] (see module doc).

    Drawn with the opacity of its kind (:data:`OPACITY`); :func:`keep_object_visible` lowers it.
    """
    semi = np.asarray(semi_axes, float).reshape(3)
    R = np.array(axes, float).reshape(3, 3)
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    finite = np.isfinite(semi) & (semi > 0)
    scale = target / float(semi[finite].max()) if finite.any() else float("nan")
    flat, clipped = np.flatnonzero(semi == 0), np.flatnonzero(np.isinf(semi))
    shown = np.where(semi == 0, FLAT_FRACTION * target, np.where(np.isinf(semi), CLIP_FACTOR * target, semi * scale))
    return EllipsoidDisplay(
        kind=kind,
        path=path,
        axes=R,
        semi_axes=semi,
        scale=scale,
        display_semi_axes=shown,
        flat=tuple(flat.tolist()),
        clipped=tuple(clipped.tolist()),
        visible=visible,
        opacity=float(OPACITY[kind]),
    )


def object_surface(obj: GraspedObject, n: int = 400) -> np.ndarray:
    """Points (m, 3) of the object's surface, in the grasp's world frame [m], whose convex hull is the object.

    A box's 8 corners; a cylinder's two rim circles (64 points each); a sphere's ``n`` points of a Fibonacci
    lattice (no direction more than some 0.1 rad from one of them for n = 400).
    """
    if obj.shape == "box":
        return object_corners(obj)
    if obj.shape == "cylinder":
        t = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
        ring = np.column_stack([obj.radius * np.cos(t), obj.radius * np.sin(t), np.zeros_like(t)])
        ends = [ring + np.array([0.0, 0.0, z]) for z in (-obj.length / 2.0, obj.length / 2.0)]
        return obj.to_world(np.vstack(ends))
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5.0**0.5) * i
    rho = np.sqrt(1.0 - z**2)
    return obj.to_world(obj.radius * np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z]))


def ellipsoid_norm(el: EllipsoidDisplay, centre: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The drawn ellipsoid's norm of ``points`` (n, 3) [m] about ``centre``: 1 on its surface, < 1 inside."""
    local = (np.atleast_2d(points) - np.asarray(centre, float)) @ np.asarray(el.axes, float)
    return np.asarray(np.linalg.norm(local / el.display_semi_axes, axis=1))


def keep_object_visible(el: EllipsoidDisplay, centre: np.ndarray, obj: GraspedObject) -> EllipsoidDisplay:
    """The ellipsoid, translucent if it is solid and would hide the object, drawn about ``centre`` [m].

    A solid ellipsoid (not one of :data:`WIREFRAME_KINDS`) encloses the object when no point of the object's
    surface (:func:`object_surface`) lies further out than :data:`ENCLOSING_MARGIN` (:func:`ellipsoid_norm`);
    it is then drawn at most :data:`ENCLOSING_OPACITY` opaque, and says so (``encloses_object``).

    Parameters
    ----------
    el
        The ellipsoid as scaled (:func:`ellipsoid_display`).
    centre
        Where it is drawn: the reference point, in the grasp's world frame [m].
    obj
        The grasped object (same frame).

    Returns
    -------
    EllipsoidDisplay
        ``el``, or a copy with the lowered ``opacity`` and ``encloses_object`` set.
    """
    semi = np.asarray(el.display_semi_axes, float)
    if el.kind in WIREFRAME_KINDS or not np.all(np.isfinite(semi) & (semi > 0)):
        return el
    if float(ellipsoid_norm(el, centre, object_surface(obj)).max()) > ENCLOSING_MARGIN:
        return el
    return replace(el, opacity=min(el.opacity, ENCLOSING_OPACITY), encloses_object=True)


def object_corners(obj: GraspedObject) -> np.ndarray:
    """The 8 corners (8, 3) of the object's bounding box (its own axes) in the grasp's world frame [m]."""
    return obj.to_world(CUBE_SIGNS * half_extents(obj))


def screen_right(direction: np.ndarray | None = None) -> np.ndarray:
    """Horizontal unit vector pointing to the right of a view from ``direction`` (target to camera).

    Without a direction: the default view (:data:`CAMERA_AZIMUTH_DEG`).
    """
    if direction is None:
        az = np.radians(CAMERA_AZIMUTH_DEG)
        return np.array([-np.sin(az), np.cos(az), 0.0])
    right = np.array([-direction[1], direction[0], 0.0])  # (-d) x z
    return right / np.linalg.norm(right)


def unit_vector(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    """The unit vector (cos el cos az, cos el sin az, sin el) of an elevation and azimuth [deg]."""
    return direction(np.radians(elevation_deg), np.radians(azimuth_deg))  # p(alpha = el, beta = az)


def palm_to_object(result: GraspAnalysis) -> np.ndarray:
    """Unit vector (world frame) from the palm to the object's centre: the side the palm faces.

    The palm is the centroid of the fingers' first own joints (the knuckles: the first joint of each chain
    that no other finger shares, so a wrist or forearm is left out); with no such joint, the palm frame.
    """
    hand = result.grasp.hand
    model, data = hand.model, hand.model.createData()
    pin.forwardKinematics(model, data, result.q)
    pin.updateFramePlacements(model, data)
    counts = Counter(j for f in hand.fingers for j in f.joint_names)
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
    fixed = {"top": (80.0, -90.0), "front": (15.0, -90.0), "side": (15.0, 0.0)}  # (elevation, azimuth) [deg]
    if preset in fixed:
        return unit_vector(*fixed[preset])
    if preset == "palm":
        if horizontal < 0.3:
            el = 73.0 if d0[2] > 0 else -73.0
            return unit_vector(el, CAMERA_AZIMUTH_DEG)
        return d0
    if preset != "auto":
        raise ConfigurationError(f"unknown camera preset {preset!r}; choose one of {', '.join(CAMERA_PRESETS)}")
    if horizontal < np.sin(np.radians(20.0)):
        el = CAMERA_ELEVATION_DEG if d0[2] >= 0 else -CAMERA_ELEVATION_DEG
        return unit_vector(el, CAMERA_AZIMUTH_DEG)
    az = np.degrees(np.arctan2(d0[1], d0[0])) + 35.0
    el = float(np.clip(np.degrees(np.arcsin(np.clip(d0[2], -1.0, 1.0))) + 20.0, -30.0, 60.0))
    d = unit_vector(el, az)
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
    right = screen_right(d)
    up = np.cross(right, -d)
    q = np.atleast_2d(points) - target
    t = np.tan(np.radians(fov_deg) / 2.0)
    need = q @ d + np.maximum(np.abs(q @ right), np.abs(q @ up)) / t
    distance = CAMERA_FIT_MARGIN * max(float(need.max()), float((q @ d).max()) * 1.05, 1e-3)
    return Camera(position=target + distance * d, target=np.asarray(target, float).copy(), fov_deg=fov_deg)


def box_corners(box: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of an axis-aligned box given by its lower and upper corners (2, 3)."""
    lo, hi = np.asarray(box, float)
    return lo + (CUBE_SIGNS + 1.0) / 2.0 * (hi - lo)


def bounding_box(points: np.ndarray) -> np.ndarray:
    """Lower and upper corners (2, 3) of the axis-aligned box of ``points`` (n, 3), n > 0."""
    pts = np.atleast_2d(np.asarray(points, float))
    return np.array([pts.min(axis=0), pts.max(axis=0)])


def frame_camera(box: np.ndarray, shown: np.ndarray, direction: np.ndarray, fov_deg: float = CAMERA_FOV_DEG) -> Camera:
    """The initial camera: looking from ``direction`` at the middle of the grasps, far enough to show it all.

    ``box`` (2, 3) is the bounding box of the hands' drawn geometry and the objects, ``shown`` (n, 3) the
    other points shown at first (visible ellipsoids and arrows), scene coordinates [m]. The target is the
    centre of the box of both, moved (per axis) into ``box``: the view is centred on what it shows, and on
    the hands and objects however far a hand's base (or world frame) lies from them. The distance
    (:func:`fit_camera`) keeps the box's eight corners and the ``shown`` points inside the field of view.
    """
    box = np.asarray(box, float)
    points = np.vstack([box_corners(box), np.reshape(shown, (-1, 3))])
    target = np.clip(bounding_box(points).mean(axis=0), box[0], box[1])
    return fit_camera(points, target, direction, fov_deg)


def layout_offsets(extents: list[np.ndarray], u: np.ndarray | None = None) -> list[np.ndarray]:
    """Offsets [m] placing grasps side by side along ``u`` (left to right in the initial view), 30 % gaps.

    ``extents`` holds per grasp the points (n, 3) whose span along ``u`` it takes (its world frame [m]).
    """
    u = screen_right() if u is None else u
    spans = [(float((pts @ u).min()), float((pts @ u).max())) for pts in extents]
    gap = 0.3 * max(hi - lo for lo, hi in spans)
    shifts = [0.0]
    for (_, hi_prev), (lo, _) in itertools.pairwise(spans):
        shifts.append(shifts[-1] + hi_prev + gap - lo)
    return [s * u for s in shifts]


def screen_box(camera: Camera, points: np.ndarray) -> tuple[float, float, float, float]:
    """Where ``points`` (n, 3) appear in the view of ``camera``: ``(left, right, bottom, top)`` in half heights.

    The pinhole of three.js's ``PerspectiveCamera`` (vertical field of view ``fov_deg``) in any window: in a
    W x H window a point at ``(a, b)`` is at pixel ``(W/2 + a H/2, H/2 - b H/2)``, with a = (d . right) /
    (d . forward) / tan(fov / 2) and b likewise with ``up``, d the point's offset from the camera. No point
    gives ``(0, 0, 0, 0)``; a point behind the camera makes the box the whole plane.
    """
    if len(points) == 0:
        return (0.0, 0.0, 0.0, 0.0)
    f = camera.target - camera.position
    f = f / np.linalg.norm(f)
    right = np.cross(f, camera.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    d = np.atleast_2d(points) - camera.position
    depth = d @ f
    if np.any(depth <= 1e-9):
        return (-math.inf, math.inf, -math.inf, math.inf)
    t = math.tan(math.radians(camera.fov_deg) / 2.0)
    a, b = (d @ right) / depth / t, (d @ up) / depth / t
    return (float(a.min()), float(a.max()), float(b.min()), float(b.max()))


def transform(rotation: np.ndarray | None = None, translation: np.ndarray | None = None) -> np.ndarray:
    """The homogeneous transform (4, 4) of a rotation (3, 3) and a translation (3,) [m] (identity parts if None)."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    if translation is not None:
        T[:3, 3] = translation
    return T


def rotation_y_to(d: np.ndarray) -> np.ndarray:
    """A rotation whose y column is the unit vector d (three.js cylinders and cones lie along y)."""
    d = np.asarray(d, float) / np.linalg.norm(d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(d, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, d)
    return np.column_stack([x, d, z])


def safe_name(name: str, taken: set[str]) -> str:
    """``name`` as a meshcat path element (letters, digits, ``_.-``), made unique among ``taken`` (updated)."""
    base = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "grasp"
    out, i = base, 2
    while out in taken:
        out, i = f"{base}_{i}", i + 1
    taken.add(out)
    return out
