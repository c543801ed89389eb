"""The built-in hand against the paper's analytic finger kinematics, and hand loading (dexmanip.hand.model)."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from conftest import (
    BASE_RADIUS,
    BASE_YAW,
    H_CENTRE,
    L2,
    L3,
    MODELS,
    R_OBJECT,
    S1_AZIMUTHS,
    S1_CONTACTS_OBJECT,
    S1_JOINTS,
    analytic_angular_jacobian,
    analytic_linear_jacobian,
    analytic_tip_base,
    rot_z,
)

import dexmanip
import dexmanip.errors
from dexmanip.resources import builtin_path


def test_jacobian_matches_paper_analytic_at_s1_and_random(three_finger, rng):
    hand = three_finger
    postures = [hand.q_from_fingers(S1_JOINTS)]
    lo, hi = hand.lower_limits, hand.upper_limits
    postures += [rng.uniform(lo, hi) for _ in range(50)]
    for q in postures:
        conf = hand.configuration(q)
        for i, finger in enumerate(hand.fingers):
            theta = q[list(finger.idx_q)]
            J = conf.jacobian(finger.tip_frame)
            J_lin = np.zeros((3, hand.nv))
            J_lin[:, list(finger.idx_v)] = rot_z(BASE_YAW[i]) @ analytic_linear_jacobian(theta)
            np.testing.assert_allclose(J[:3], J_lin, atol=1e-12, rtol=0)
            J_ang = np.zeros((3, hand.nv))
            J_ang[:, list(finger.idx_v)] = analytic_angular_jacobian(theta, BASE_YAW[i])
            np.testing.assert_allclose(J[3:], J_ang, atol=1e-12, rtol=0)
            # the same numbers through the hand's one-shot query
            np.testing.assert_array_equal(hand.frame_jacobian(finger.tip_frame, q), J)


def test_printed_jacobian_entry_is_a_typo(three_finger):
    """Erratum E1: the printed (1,2) entry disagrees with Pinocchio by up to 27 mm per rad."""
    theta = np.array([0.0, np.pi / 6, np.pi / 2])
    hand = three_finger
    q = hand.q_from_fingers({"f1": theta})
    J = hand.frame_jacobian("f1_tip", q)
    t2, t3 = theta[1], theta[2]
    printed_12 = -(L3 * np.cos(t2 + t3) + L2 * np.sin(t2)) * np.cos(theta[0])
    pin_12 = (rot_z(BASE_YAW[0]).T @ J[:3, :3])[0, 1]
    assert abs(printed_12 - pin_12) > 0.02


def test_finger_bases_follow_the_paper_notes_placement(three_finger):
    """Base i: yaw azimuth(C_i) - theta_i1, at r - (l2 cos30 + l3 cos120) on the azimuth of C_i, z = 0."""
    # the paper-notes' numbers, written out
    np.testing.assert_allclose(np.degrees(BASE_YAW), [180.0, 240.0, 300.0], atol=1e-12)
    assert BASE_RADIUS == pytest.approx(4.0192e-3, abs=1e-7)
    assert H_CENTRE == pytest.approx(52.3205e-3, abs=1e-7)
    conf = three_finger.configuration(three_finger.neutral())
    for i, name in enumerate(("f1", "f2", "f3")):
        base = conf.placement(f"{name}_base")
        expected = BASE_RADIUS * np.array([np.cos(S1_AZIMUTHS[i]), np.sin(S1_AZIMUTHS[i]), 0.0])
        np.testing.assert_allclose(base.translation, expected, atol=1e-12)
        np.testing.assert_allclose(base.rotation, rot_z(BASE_YAW[i]), atol=1e-12)
    # neighbouring posts 6.96 mm apart, centre to centre (paper-notes: the hand is tight at the palm)
    posts = [conf.position(f"f{i}_base") for i in (1, 2, 3)]
    for a, b in itertools.combinations(posts, 2):
        assert np.linalg.norm(a - b) == pytest.approx(BASE_RADIUS * np.sqrt(3.0), rel=1e-12)
        assert np.linalg.norm(a - b) == pytest.approx(6.96e-3, abs=5e-6)


def test_s1_fingertips_on_contacts_and_no_link_inside_sphere(three_finger):
    hand = three_finger
    q = hand.q_from_fingers(S1_JOINTS)
    centre = np.array([0.0, 0.0, H_CENTRE])
    tips = hand.fingertip_positions(q)
    for i, name in enumerate(["f1", "f2", "f3"]):
        np.testing.assert_allclose(tips[name], centre + S1_CONTACTS_OBJECT[i], atol=1e-9, rtol=0)
    conf = hand.configuration(q)
    for finger in ["f1", "f2", "f3"]:
        pts = [conf.position(f"{finger}_{s}") for s in ("link1", "link2", "link3", "tip")]
        for a, b in itertools.pairwise(pts):
            t = np.clip(np.dot(centre - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
            dist = np.linalg.norm(a + t * (b - a) - centre)
            assert dist >= R_OBJECT - 1e-9, f"{finger}: a link enters the sphere ({dist})"


def test_xacro_arg_changes_model():
    base = dexmanip.load_hand("three_finger")
    longer = dexmanip.load_hand("three_finger", l2=0.040)
    assert longer is not base
    theta = np.array([0.3, 0.4, 0.5])
    q = base.q_from_fingers({"f2": theta})
    d = longer.frame_position("f2_tip", q) - base.frame_position("f2_tip", q)
    # the finger base moves too (its radius depends on l2): compare tips relative to the base frame
    d_base = longer.frame_position("f2_base", q) - base.frame_position("f2_base", q)
    expected = rot_z(BASE_YAW[1]) @ (analytic_tip_base(theta, l2=0.040) - analytic_tip_base(theta))
    np.testing.assert_allclose(d - d_base, expected, atol=1e-12)
    assert np.linalg.norm(expected) > 0.005


@pytest.mark.parametrize("name", ["three_finger", "allegro_right"])
def test_automatic_fingers_of_the_model_file_equal_the_builtin_table(name):
    """Leaf detection on the bare model file (no finger table) finds the built-in table's tips and chains."""
    path, table = builtin_path(name)
    assert table is not None
    auto = dexmanip.load_hand(path)  # a path, not the built-in name: the finger table is not used
    named = dexmanip.load_hand(name)
    assert {f.tip_frame for f in auto.fingers} == set(table.values())
    by_tip = {f.tip_frame: f for f in auto.fingers}
    for finger in named.fingers:
        assert table[finger.name] == finger.tip_frame
        other = by_tip[finger.tip_frame]
        assert other.joint_names == finger.joint_names and other.idx_q == finger.idx_q
        # the automatic name is the tip frame without its "_tip" suffix
        assert other.name == finger.tip_frame.removesuffix("_tip")


def test_fingers_of_the_builtin_hands(three_finger, allegro):
    assert [f.name for f in three_finger.fingers] == ["f1", "f2", "f3"]
    assert all(len(f.joint_names) == 3 for f in three_finger.fingers)
    assert [f.name for f in allegro.fingers] == ["index", "middle", "ring", "thumb"]
    assert all(len(f.idx_v) == 4 for f in allegro.fingers)
    # fingers share no joint: their indices partition q
    idx = sorted(i for f in allegro.fingers for i in f.idx_q)
    assert idx == list(range(allegro.nq))


def test_visuals_are_loaded_only_on_request(allegro):
    assert allegro.visual_model is None  # analyses never load meshes
    with_meshes = dexmanip.load_hand("allegro_right", load_visuals=True)
    assert with_meshes is not allegro
    assert with_meshes.visual_model is not None and with_meshes.visual_model.ngeoms > 0


def test_left_allegro_and_explicit_fingers():
    hand = dexmanip.load_hand("allegro_left", fingers={"thumb": "link_15.0_tip"})
    assert [f.name for f in hand.fingers] == ["thumb"]
    assert hand.finger("thumb").joint_names == ("joint_12.0", "joint_13.0", "joint_14.0", "joint_15.0")
    assert hand.origin.fingers == (("thumb", "link_15.0_tip"),)


def test_load_hand_caches_the_same_immutable_hand(tmp_path):
    a = dexmanip.load_hand("three_finger")
    assert dexmanip.load_hand("three_finger") is a
    assert dexmanip.load_hand("three_finger", cache=False) is not a
    assert dexmanip.load_hand("three_finger", l3=0.025) is not a
    # a file is cached by its contents' stamp: rewriting it gives a new hand
    src = (MODELS / "three_finger_hand.urdf.xacro").read_text()
    f = tmp_path / "hand.urdf.xacro"
    f.write_text(src)
    h1 = dexmanip.load_hand(f)
    assert dexmanip.load_hand(f) is h1
    f.write_text(src.replace('default="0.030"', 'default="0.031"'))
    h2 = dexmanip.load_hand(f)
    assert h2 is not h1
    q = h1.neutral()
    assert not np.allclose(h1.frame_position("f1_tip", q), h2.frame_position("f1_tip", q))


def test_hand_has_no_state(three_finger):
    for gone in ("q", "data", "forward_kinematics", "copy", "add_frame"):
        assert not hasattr(three_finger, gone), gone


def test_origin_and_to_dict(three_finger):
    longer = dexmanip.load_hand("three_finger", l2=0.04)
    assert three_finger.origin.source == "three_finger" and three_finger.origin.is_builtin
    assert longer.origin.xacro_args == (("l2", "0.04"),)
    d = json.loads(json.dumps(three_finger.to_dict()))
    assert (d["n_q"], d["n_v"]) == (9, 9) and d["palm_frame"] == "palm"
    assert [f["tip_link"] for f in d["fingers"]] == ["f1_tip", "f2_tip", "f3_tip"]
    j2 = next(j for j in d["joints"] if j["name"] == "f1_joint2")
    assert (j2["lower"], j2["upper"]) == pytest.approx((-np.pi / 2, np.pi / 2))
    assert len(d["frames"]) == len(three_finger.model.frames)


def test_repr_and_describe(three_finger):
    text = repr(three_finger)
    assert "n_q=9" in text and "f1(3 joints -> f1_tip)" in text
    desc = three_finger.describe()
    assert "f2_joint3" in desc and "[-2.3562,  2.3562]" in desc


@pytest.mark.parametrize("name", ["three_finger", "allegro_right"])
def test_neutral_within_limits(name):
    hand = dexmanip.load_hand(name)
    q = hand.neutral()
    assert np.all(q >= hand.lower_limits) and np.all(q <= hand.upper_limits)


@pytest.mark.parametrize("source", [None, 3, ["three_finger"]])
def test_a_source_that_is_no_path_is_one_clear_error(source):
    with pytest.raises(dexmanip.ModelLoadError, match="hand source must be a model file path or a built-in hand"):
        dexmanip.load_hand(source)


# ---------------------------------------------------------------------- automatic finger discovery
def _link(name: str, box: bool = True) -> str:
    geometry = '<collision><geometry><box size="0.01 0.01 0.01"/></geometry></collision>' if box else ""
    inertial = (
        '<inertial><mass value="0.01"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    return f'<link name="{name}">{inertial if box else ""}{geometry}</link>'


def _joint(name: str, parent: str, child: str, xyz: str, kind: str = "revolute", axis: str = "0 1 0") -> str:
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>' if kind == "revolute" else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>{limit}</joint>'
    )


def dclaw_like_urdf(palm: str = "base_link", extra: str = "") -> str:
    """Three 3-joint fingers on ``palm``, their tips named like D'Claw's: link_f1_head, link_f2_head, ..."""
    parts = []
    for i in (1, 2, 3):
        chain = [f"link_f{i}_0", f"link_f{i}_1", f"link_f{i}_2", f"link_f{i}_head"]
        parts += [_link(c) for c in chain]
        x = 0.03 * (i - 2)
        parts.append(_joint(f"joint_f{i}_0", palm, chain[0], f"{x} 0 0.01", axis="0 0 1"))
        parts.append(_joint(f"joint_f{i}_1", chain[0], chain[1], "0 0 0.02"))
        parts.append(_joint(f"joint_f{i}_2", chain[1], chain[2], "0 0 0.05"))
        parts.append(_joint(f"joint_f{i}_head", chain[2], chain[3], "0 0 0.05", kind="fixed"))
    return f'<robot name="claw">{_link(palm)}{"".join(parts)}{extra}</robot>'


def test_dclaw_like_tips_named_head_are_fingers(tmp_path):
    path = tmp_path / "claw.urdf"
    path.write_text(dclaw_like_urdf())
    hand = dexmanip.load_hand(path)
    assert [f.tip_frame for f in hand.fingers] == ["link_f1_head", "link_f2_head", "link_f3_head"]
    for i, f in enumerate(hand.fingers, start=1):
        assert f.joint_names == (f"joint_f{i}_0", f"joint_f{i}_1", f"joint_f{i}_2")
    assert hand.nv == 9


def test_sensor_dummy_and_side_branch_leaves_are_no_fingers(tmp_path):
    """On a wrist: a palm camera and IMU (sensor names), a bare marker frame on the palm and one on a middle
    link (side branches), a bare frame beside finger 2's tip link and a 'dummy' link: none is a finger."""
    extra = "".join(
        [
            _link("world"),
            _link("palm"),
            _joint("wrist", "world", "palm", "0 0 0.1", axis="1 0 0"),
            _link("palm_camera"),
            _joint("palm_camera_mount", "palm", "palm_camera", "0 0.02 0", kind="fixed"),
            _link("imu_link"),
            _joint("imu_mount", "palm", "imu_link", "0 -0.02 0", kind="fixed"),
            _link("palm_marker", box=False),
            _joint("palm_marker_mount", "palm", "palm_marker", "0.05 0 0", kind="fixed"),
            _link("f1_middle_marker", box=False),
            _joint("f1_middle_marker_mount", "link_f1_1", "f1_middle_marker", "0.01 0 0", kind="fixed"),
            _link("link_f2_frame", box=False),
            _joint("link_f2_frame_mount", "link_f2_2", "link_f2_frame", "0.01 0 0.02", kind="fixed"),
            _link("dummy_link"),
            _joint("dummy_joint", "link_f3_0", "dummy_link", "0 0 0.01", axis="1 0 0"),
        ]
    )
    xml = dclaw_like_urdf(palm="palm", extra=extra).replace(_link("palm"), "", 1)  # palm declared once
    path = tmp_path / "wrist.urdf"
    path.write_text(xml)
    hand = dexmanip.load_hand(path)
    assert [f.tip_frame for f in hand.fingers] == ["link_f1_head", "link_f2_head", "link_f3_head"]
    assert hand.finger("link_f2_head").joint_names == ("wrist", "joint_f2_0", "joint_f2_1", "joint_f2_2")
    # the user can still name any of them
    named = dexmanip.load_hand(path, fingers=["palm_camera", "link_f2_frame"])
    assert [f.tip_frame for f in named.fingers] == ["palm_camera", "link_f2_frame"]


def test_no_finger_found_lists_the_candidate_leaves(tmp_path):
    links = _link("base") + _link("arm") + _link("cam_left")
    joints = _joint("pan", "base", "arm", "0 0 0.1") + _joint("mount", "arm", "cam_left", "0 0 0.05", kind="fixed")
    xml = f'<robot name="cams">{links}{joints}</robot>'
    path = tmp_path / "cams.urdf"
    path.write_text(xml)
    with pytest.raises(dexmanip.errors.NoFingerFound) as info:
        dexmanip.load_hand(path)
    assert info.value.candidates == ["cam_left"]
    assert "cam_left" in str(info.value) and "--fingers" in str(info.value)
    assert [f.tip_frame for f in dexmanip.load_hand(path, fingers=["cam_left"]).fingers] == ["cam_left"]
