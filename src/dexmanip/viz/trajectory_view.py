"""A known object trajectory in meshcat: the hand and the object moving along the path, as an animation.

The scene is the grasp view of :mod:`dexmanip.viz.meshcat_view` (:func:`~dexmanip.viz.meshcat_view.build_scene`)
at the first waypoint: hand, object, contacts, reference point, ellipsoids and best/worst axes. To it
:func:`build_trajectory_scene` adds a ``meshcat.animation.Animation`` with one frame per ok waypoint, at
``fps`` frames per second, which meshcat's control panel plays (``Animations``; paused at first). Frame i
sets, from waypoint i's posture q_i and object pose (p_i, R_i), world frame of the grasp [m]:

- every node of the hand (:func:`~dexmanip.viz.meshes.hand_transforms`: each visual geometry at its
  placement ``oMg`` by Pinocchio's ``updateGeometryPlacements``, or the skeleton's rods),
- the object's node at (p_i, R_i) (:func:`~dexmanip.viz.meshcat_view.object_geometry`),
- each contact's marker at its point and outward normal, the reference point, each ellipsoid (its axes, and
  its semi-axes drawn by the scene's rule: the longest finite one ``fraction`` x the object's size, so the
  shape changes and not the overall size) and each best/worst axis, from waypoint i's analysis.

The animation stops at the run's first failing waypoint: the frames are waypoints 0 to k - 1 when waypoint k
failed, and a legend line says where and why (:attr:`TrajectoryScene.stop`). A standalone page is the
visualizer's ``static_html()`` as for a grasp (:func:`trajectory_html`), the animation in it;
:func:`show_trajectory` draws the same on the live viewer (:func:`~dexmanip.viz.live.serve`).
"""

from __future__ import annotations

import html
import os
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

import numpy as np

with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    from meshcat.animation import Animation, AnimationFrameVisualizer

from ..analysis import GraspAnalysis, analyze
from ..errors import ConfigurationError
from ..trajectory.follow import TrajectoryResult, Waypoint
from .live import MeshcatView, serve
from .meshcat_view import SceneInfo, build_scene, object_geometry, with_legend
from .meshes import hand_transforms, with_visuals
from .scene import ELLIPSOID_FRACTION, METRIC_KINDS, ellipsoid_display, rotation_y_to, safe_name, transform
from .window import RecordingWindow

if TYPE_CHECKING:
    from typing_extensions import Unpack

__all__ = [
    "ANIMATION_FPS",
    "TrajectoryScene",
    "build_trajectory_scene",
    "export_trajectory_html",
    "show_trajectory",
    "trajectory_html",
]

#: Frames (waypoints) per second of the animation.
ANIMATION_FPS = 5
#: Times the animation plays when started (meshcat's ``repetitions``).
REPETITIONS = 1


@dataclass(frozen=True)
class TrajectoryScene:
    """What :func:`build_trajectory_scene` drew: the grasp scene and its animation.

    Attributes
    ----------
    scene
        The scene at the first waypoint (:class:`~dexmanip.viz.meshcat_view.SceneInfo`); its ``notes`` are
        the legend lines of the animation (:meth:`legend_notes`).
    waypoints
        The index of the waypoint each frame shows, in order (frame i shows ``waypoints[i]``).
    fps
        Frames per second.
    n_waypoints
        Waypoints of the whole path.
    stop
        Where the run stopped and why (``"completed: ..."`` when every waypoint is ok).
    """

    scene: SceneInfo
    waypoints: tuple[int, ...]
    fps: int
    n_waypoints: int
    stop: str

    @property
    def frames(self) -> int:
        """Number of animation frames (one per ok waypoint up to the first failure)."""
        return len(self.waypoints)

    @property
    def size_bytes(self) -> int | None:
        """Size of the written page [bytes] (None before it is written)."""
        return self.scene.size_bytes

    @property
    def duration(self) -> float:
        """Play time of the animation [s]: ``frames / fps``."""
        return self.frames / self.fps

    def summary(self) -> str:
        """One line: the frames, their rate and the waypoints they show."""
        if not self.frames:
            return f"animation: no frame (no waypoint of {self.n_waypoints} is ok); drawn at the base grasp"
        return (
            f"animation: {self.frames} frames at {self.fps} fps ({self.duration:.1f} s), one per ok waypoint "
            f"(0 to {self.waypoints[-1]} of {self.n_waypoints})"
        )

    def legend_notes(self) -> tuple[str, ...]:
        """The animation's legend lines: its frames, and where the run stopped and why."""
        head = self.summary()
        if self.frames:
            head += (
                "; play it from the Animations folder of the controls. The ellipsoids and axes follow each "
                "waypoint's analysis; the numbers above are waypoint 0's"
            )
        return (head, self.stop)

    def legend_lines(self) -> list[str]:
        """The scene's legend lines with the animation's (:meth:`legend_notes`)."""
        return self.scene.legend_lines()


def stop_line(result: TrajectoryResult) -> str:
    """One line: ``completed`` or where the run stopped and why (the first failing waypoint's status, reason)."""
    fail = result.first_failure
    if fail is None:
        n = len(result.problem)
        return f"completed: all {n} waypoints ok"
    return f"stopped at waypoint {fail.index}: {fail.status}: {fail.reason}"


def _ok_waypoints(result: TrajectoryResult) -> list[Waypoint]:
    """The waypoints before the first failure, each with its posture and analysis."""
    out = []
    for w in result.waypoints:
        if not w.ok or w.analysis is None:
            break
        out.append(w)
    return out


def _set_frame(
    frame: AnimationFrameVisualizer,
    analysis: GraspAnalysis,
    paths: dict[str, str],
    hand_nodes: dict[str, np.ndarray],
    target: float,
    previous: dict[str, np.ndarray],
) -> None:
    """Record one waypoint's transforms in an animation frame (``Animation.at_frame``) of the scene's root."""
    at = frame.__getitem__
    for node, T in hand_nodes.items():
        at(node).set_transform(T)
    obj = analysis.grasp.obj
    at(paths["object"]).set_transform(object_geometry(obj)[1])
    for state in analysis.contacts:
        node = f"{paths['contacts']}/{safe_name(state.contact.name, set())}"
        at(node).set_transform(transform(rotation_y_to(state.normal_world), state.p_world))
    p_ref = np.asarray(analysis.p_world_reference, float)
    at(paths["reference"]).set_transform(transform(translation=p_ref))
    for kind in METRIC_KINDS:
        summary = analysis.summary(kind)
        key = f"ellipsoids/{kind}"
        el = ellipsoid_display(kind, summary.ellipsoid.axes, summary.ellipsoid.semi_axes, target, paths[key])
        first = previous.setdefault(key, np.asarray(el.display_semi_axes, float))
        at(paths[key]).set_transform(transform(el.axes, p_ref))
        at(paths[key]).set_property("scale", "vector3", [float(x) for x in np.asarray(el.display_semi_axes) / first])
        ex = summary.extrema
        for which, axis in (("max", ex.max_axis), ("min", ex.min_axis)):
            akey = f"axes/{kind}_{which}"
            d = np.asarray(axis, float)
            if akey in previous and float(d @ previous[akey]) < 0:  # the same double-headed axis: no half turn
                d = -d
            previous[akey] = d
            at(paths[akey]).set_transform(transform(rotation_y_to(d), p_ref))


def build_trajectory_scene(
    vis: meshcat.Visualizer,
    result: TrajectoryResult,
    *,
    fps: int = ANIMATION_FPS,
    repetitions: int = REPETITIONS,
    fraction: float = ELLIPSOID_FRACTION,
    trust_model: bool = False,
    camera: str = "auto",
    play: bool = False,
) -> TrajectoryScene:
    """Draw the grasp at the first waypoint and animate hand and object along the path (see the module doc).

    Parameters
    ----------
    vis
        A meshcat visualizer (its root path).
    result
        A solved trajectory (:func:`dexmanip.trajectory.follow`).
    fps
        Frames per second of the animation, one frame per ok waypoint, in [1, 120].
    repetitions
        Times the animation plays when started (meshcat's ``set_animation(..., repetitions=)``), >= 1.
    fraction, trust_model, camera
        As for :func:`~dexmanip.viz.meshcat_view.build_scene`.
    play
        Start the animation as the page opens (meshcat's ``set_animation(..., play=True)``); else it waits,
        paused, for the control panel's play button.

    Returns
    -------
    TrajectoryScene
        The scene, the waypoints the frames show and where the run stopped.

    Raises
    ------
    ConfigurationError
        ``fps`` or ``repetitions`` out of range, or ``result`` not a :class:`TrajectoryResult`.
    """
    if not isinstance(result, TrajectoryResult):
        raise ConfigurationError(f"expected a TrajectoryResult (from dexmanip.trajectory), got {type(result).__name__}")
    if isinstance(fps, bool) or not isinstance(fps, int) or not 1 <= fps <= 120:
        raise ConfigurationError(f"the animation's fps must be an integer in [1, 120], got {fps!r}")
    if isinstance(repetitions, bool) or not isinstance(repetitions, int) or repetitions < 1:
        raise ConfigurationError(f"the animation's repetitions must be an integer >= 1, got {repetitions!r}")
    ok = _ok_waypoints(result)
    first = ok[0].analysis if ok else analyze(result.base, coupling=result.problem.coupling)
    assert first is not None  # an ok waypoint has its analysis
    info = build_scene(vis, first, fraction=fraction, trust_model=trust_model, camera=camera)
    layer = info.layers[0]
    hand = with_visuals(first.grasp.hand, trust_model)  # the hand build_scene drew
    target = fraction * layer.object_size
    anim = Animation(default_framerate=fps)
    previous: dict[str, np.ndarray] = {}
    for i, w in enumerate(ok):
        assert w.analysis is not None and w.q is not None
        hand_nodes = hand_transforms(hand, w.q, layer.paths["hand"])
        _set_frame(anim.at_frame(vis, i), w.analysis, layer.paths, hand_nodes, target, previous)
    if ok:
        vis.set_animation(anim, play=bool(play), repetitions=repetitions)
    drawn = TrajectoryScene(
        scene=info,
        waypoints=tuple(w.index for w in ok),
        fps=fps,
        n_waypoints=len(result.problem),
        stop=stop_line(result),
    )
    return replace(drawn, scene=replace(info, notes=drawn.legend_notes()))


class TrajectoryOptions(TypedDict, total=False):
    """How the animation is drawn: the keyword arguments of :func:`build_trajectory_scene` passed on below.

    ``fps``, ``repetitions``, ``fraction``, ``trust_model``, ``camera`` and ``play``; each defaults as there.
    """

    fps: int
    repetitions: int
    fraction: float
    trust_model: bool
    camera: str
    play: bool


def trajectory_html(result: TrajectoryResult, **options: Unpack[TrajectoryOptions]) -> tuple[str, TrajectoryScene]:
    """The standalone HTML page of the animated trajectory (no server needed) and what it shows.

    Meshcat's own ``static_html()`` of the scene (:class:`~dexmanip.viz.window.RecordingWindow`), the
    animation in it, with the legend (:func:`~dexmanip.viz.meshcat_view.with_legend`). ``options``: see
    :func:`build_trajectory_scene`.
    """
    vis = meshcat.Visualizer(window=RecordingWindow())
    drawn = build_trajectory_scene(vis, result, **options)  # random ids from build_scene; frames add no geometry
    page = with_legend(drawn.scene, vis.static_html())
    title = f"dexmanip: trajectory {result.problem.name} of {result.problem.base.name}"
    page = re.sub(r"<title>.*?</title>", lambda _: f"<title>{html.escape(title)}</title>", page, count=1)
    return page, replace(drawn, scene=replace(drawn.scene, size_bytes=len(page.encode("utf-8"))))


def export_trajectory_html(
    result: TrajectoryResult,
    path: str | os.PathLike[str],
    *,
    inputs: Sequence[str | os.PathLike[str]] = (),
    force: bool = False,
    **options: Unpack[TrajectoryOptions],
) -> TrajectoryScene:
    """Write the animated trajectory as one standalone HTML file (:func:`trajectory_html`).

    Written atomically; never over one of ``inputs`` nor over an existing file unless ``force``.
    ``options``: see :func:`build_trajectory_scene`.

    Returns
    -------
    TrajectoryScene
        What was drawn; ``size_bytes`` is the size of the written file [bytes].
    """
    from ..io.outputs import atomic_write

    page, drawn = trajectory_html(result, **options)
    atomic_write(Path(path), page, inputs=inputs, force=force)
    return drawn


def show_trajectory(
    result: TrajectoryResult, *, open_browser: bool = True, **options: Unpack[TrajectoryOptions]
) -> MeshcatView:
    """Start the live viewer (:func:`~dexmanip.viz.live.serve`) on the animated trajectory and return it.

    ``options``: see :func:`build_trajectory_scene`; ``open_browser`` as for :func:`~dexmanip.viz.live.show`.
    """
    if not isinstance(result, TrajectoryResult):  # before a server starts
        raise ConfigurationError(f"expected a TrajectoryResult (from dexmanip.trajectory), got {type(result).__name__}")
    return serve(lambda vis: build_trajectory_scene(vis, result, **options).scene, open_browser=open_browser)
