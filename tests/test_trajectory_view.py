"""The animated trajectory in meshcat (dexmanip.viz.trajectory_view, dexmanip trajectory --html).

The pages' meshcat commands are decoded as tests/test_viz_meshcat.py does; the frames are checked against
forward kinematics computed here with Pinocchio alone (``forwardKinematics`` and each visual's placement in
its joint's frame), and against the waypoints' object poses.
"""

from __future__ import annotations

import base64
import html
import re

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from click.testing import CliRunner
from conftest import MODELS

import dexmanip as dm
from dexmanip import ConfigurationError
from dexmanip.cli import cli
from dexmanip.hand import load_hand
from dexmanip.viz.meshes import hand_transforms
from dexmanip.viz.trajectory_view import ANIMATION_FPS, show_trajectory, trajectory_html

PUSH_X = MODELS / "trajectories" / "push_x.yaml"
GROUP = "/meshcat/dexmanip/paper_s1"


def scene_commands(page: str) -> list[dict]:
    """Every meshcat command embedded in a static page, decoded."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def animation_of(page: str) -> dict:
    """The page's one ``set_animation`` command."""
    found = [c for c in scene_commands(page) if c["type"] == "set_animation"]
    assert len(found) == 1
    return found[0]


def clips(page: str) -> dict[str, dict]:
    """The animation's clip of each node path."""
    return {a["path"]: a["clip"] for a in animation_of(page)["animations"]}


def pose_at(clip: dict, frame: int) -> np.ndarray:
    """The node's transform (4, 4) at ``frame``, from its position and quaternion ([x, y, z, w]) tracks."""
    tracks = {t["name"]: {k["time"]: k["value"] for k in t["keys"]} for t in clip["tracks"]}
    x, y, z, w = tracks[".quaternion"][frame]
    T = np.eye(4)
    T[:3, :3] = pin.Quaternion(w, x, y, z).matrix()
    T[:3, 3] = tracks[".position"][frame]
    return T


@pytest.fixture(scope="module")
def stopped() -> tuple[dm.trajectory.TrajectoryResult, str]:
    """push_x as shipped: 5 waypoints ok, link 3 of f3 enters the ball at waypoint 5."""
    result = dm.trajectory(PUSH_X)
    return result, trajectory_html(result)[0]


@pytest.fixture(scope="module")
def whole() -> tuple[dm.trajectory.TrajectoryResult, str]:
    """push_x with the collision check relaxed: all 11 waypoints ok."""
    result = dm.trajectory(PUSH_X, penetration_tolerance=1.0)
    return result, trajectory_html(result)[0]


def test_one_frame_per_waypoint_of_a_completed_path(whole):
    result, page = whole
    assert result.completed and len(result.waypoints) == 11
    command = animation_of(page)
    assert command["options"] == {"play": False, "repetitions": 1}
    started = animation_of(trajectory_html(result, play=True, repetitions=2)[0])  # scripts/snap_trajectory.py
    assert started["options"] == {"play": True, "repetitions": 2}
    by_path = clips(page)
    assert f"{GROUP}/object" in by_path and any("/hand/visuals/" in p for p in by_path)
    for clip in by_path.values():
        assert clip["fps"] == ANIMATION_FPS
        for track in clip["tracks"]:
            assert [k["time"] for k in track["keys"]] == list(range(11))
    assert html.escape("completed: all 11 waypoints ok") in page
    assert "animation: 11 frames at 5 fps" in page


def test_frames_place_the_fingertips_by_forward_kinematics_and_the_object_at_its_pose(whole):
    result, page = whole
    hand = load_hand("three_finger", load_visuals=True)
    model, data, visuals = hand.model, hand.model.createData(), hand.visual_model
    by_path = clips(page)
    tips = [g for g in visuals.geometryObjects if g.name.startswith("f1_tip") or g.name.startswith("f3_link3")]
    assert tips
    for frame in (3, 8):
        w = result.waypoints[frame]
        assert w.index == frame and w.q is not None
        pin.forwardKinematics(model, data, w.q)
        for geom in tips:
            expected = (data.oMi[geom.parentJoint] * geom.placement).homogeneous
            got = pose_at(by_path[f"{GROUP}/hand/visuals/{geom.name}"], frame)
            np.testing.assert_allclose(got, expected, atol=1e-9)
        obj = pose_at(by_path[f"{GROUP}/object"], frame)
        np.testing.assert_allclose(obj[:3, 3], w.position, atol=1e-12)
        np.testing.assert_allclose(obj[:3, :3], w.rotation, atol=1e-9)
        np.testing.assert_allclose(w.position, result.problem.positions[frame], atol=1e-15)
    # the hand moves: the tip is elsewhere at the two frames (the check above is not of a static scene)
    tip = by_path[f"{GROUP}/hand/visuals/{tips[0].name}"]
    assert np.linalg.norm(pose_at(tip, 8)[:3, 3] - pose_at(tip, 3)[:3, 3]) > 1e-3


def test_a_path_that_stops_early_has_frames_up_to_the_failure_and_says_why(stopped):
    result, page = stopped
    fail = result.first_failure
    assert fail is not None and fail.index == 5 and str(fail.status) == "colliding"
    for clip in clips(page).values():
        for track in clip["tracks"]:
            assert [k["time"] for k in track["keys"]] == list(range(fail.index))  # waypoints 0 to 4
    line = f"stopped at waypoint 5: colliding: {fail.reason}"
    assert "inside the object" in fail.reason
    assert html.escape(line) in page  # the legend line, in the page
    assert "animation: 5 frames at 5 fps" in page and "(0 to 4 of 11)" in page
    _, drawn = trajectory_html(result, fps=10)
    assert drawn.frames == 5 and drawn.waypoints == (0, 1, 2, 3, 4) and drawn.duration == pytest.approx(0.5)
    assert drawn.stop == line and line in drawn.legend_lines()


def test_bad_animation_settings_are_refused(stopped):
    result, _ = stopped
    for bad in (0, 121, 2.5, True):
        with pytest.raises(ConfigurationError, match="fps"):
            trajectory_html(result, fps=bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="repetitions"):
        trajectory_html(result, repetitions=0)
    with pytest.raises(ConfigurationError, match="TrajectoryResult"):
        trajectory_html("push_x.yaml")  # type: ignore[arg-type]


def test_cli_writes_the_animated_page(tmp_path):
    out = tmp_path / "anim" / "push_x.html"
    args = ["trajectory", str(PUSH_X), "--out-dir", str(tmp_path / "out"), "--no-plot", "--html", str(out)]
    run = CliRunner().invoke(cli, [*args, "--fps", "2"])
    assert run.exit_code == 0, run.output
    assert f"animation: {out}" in run.output and "animation: 5 frames at 2 fps" in run.output
    page = out.read_text()
    assert "viewer.connect" not in page  # standalone
    assert {c["fps"] for c in clips(page).values()} == {2}
    assert "<title>dexmanip: trajectory push_x of paper_s1</title>" in page
    bad = CliRunner().invoke(cli, [*args[:-1], str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "name it .html" in bad.output
    again = CliRunner().invoke(cli, [*args[:3], str(tmp_path / "out2"), *args[4:]])
    assert again.exit_code == 2 and "exists" in again.output  # never over a file without --force


def test_the_live_viewer_gets_the_same_animation(stopped):
    result, page = stopped
    view = show_trajectory(result, open_browser=False)
    try:
        live = view.static_html()
    finally:
        view.close()
    assert not view.running
    live_clips, static_clips = clips(live), clips(page)
    assert live_clips.keys() == static_clips.keys()
    for path, clip in live_clips.items():
        for frame in range(5):
            np.testing.assert_allclose(pose_at(clip, frame), pose_at(static_clips[path], frame), atol=1e-12)
    assert html.escape(f"stopped at waypoint 5: colliding: {result.first_failure.reason}") in live


def test_contacts_ride_on_the_object_and_the_reference_point_follows(whole):
    """Each contact's marker at p_k + R_k c_i (its fixed point c_i of the object, object frame), frame by frame."""
    result, page = whole
    by_path = clips(page)
    contacts = result.base.grasp.contacts
    assert len(contacts) == 3
    for frame in (0, 5, 10):
        w = result.waypoints[frame]
        for c in contacts:
            got = pose_at(by_path[f"{GROUP}/contacts/{c.name}"], frame)[:3, 3]
            np.testing.assert_allclose(got, w.position + w.rotation @ np.asarray(c.p_object), atol=1e-7)
        ref = pose_at(by_path[f"{GROUP}/reference"], frame)[:3, 3]
        np.testing.assert_allclose(ref, w.position, atol=1e-12)  # S1's reference point is the ball's centre


def test_a_run_that_fails_at_its_first_waypoint_has_no_frame_and_says_why():
    result = dm.trajectory(PUSH_X, min_limit_margin=3.0)  # no posture keeps 3 rad from every limit
    fail = result.first_failure
    assert fail is not None and fail.index == 0 and str(fail.status) == "joint_limit"
    page, drawn = trajectory_html(result)
    assert drawn.frames == 0 and not [c for c in scene_commands(page) if c["type"] == "set_animation"]
    assert "animation: no frame" in page
    assert html.escape(f"stopped at waypoint 0: joint_limit: {fail.reason}") in page


def test_a_hand_without_meshes_moves_its_skeleton_by_its_frames():
    """Without visual geometry the skeleton's joint balls sit at the frames' origins oMf (Pinocchio here)."""
    hand = load_hand("three_finger")  # no visual meshes loaded: the skeleton's nodes
    assert hand.visual_model is None
    q = np.array([0.1, 0.4, 0.9, 2.0, 0.3, 1.2, -1.0, 0.5, 1.0])
    nodes = hand_transforms(hand, q, "h")
    model, data = hand.model, hand.model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    joints = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.JOINT]
    assert len(joints) == 9  # one ball per joint
    for i in joints:
        ball = nodes[f"h/skeleton/{model.frames[i].name}_joint"]
        np.testing.assert_allclose(ball[:3, 3], data.oMf[i].translation, atol=1e-12)


def test_the_velocity_ellipsoid_turns_and_changes_shape_with_each_waypoints_analysis(whole):
    """Frame k: the axes are waypoint k's (up to sign), the semi-axes k's over their longest, per frame 0's."""
    result, page = whole
    clip = clips(page)[f"{GROUP}/ellipsoids/velocity"]
    scales = {k["time"]: np.asarray(k["value"]) for t in clip["tracks"] if t["name"] == ".scale" for k in t["keys"]}
    shape = [None] * 11
    for k in (0, 6, 10):
        e = result.waypoints[k].analysis.summary("velocity").ellipsoid
        semi = np.asarray(e.semi_axes, float)
        assert np.all(np.isfinite(semi) & (semi > 0))
        shape[k] = semi / semi.max()
        R = pose_at(clip, k)[:3, :3]
        np.testing.assert_allclose(np.abs(np.sum(R * np.asarray(e.axes), axis=0)), 1.0, atol=1e-7)
        np.testing.assert_allclose(scales[k], shape[k] / shape[0], rtol=1e-9)
    assert not np.allclose(shape[6], shape[0], rtol=1e-2)  # the shape does change along the push
