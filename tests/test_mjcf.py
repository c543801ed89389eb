"""The MJCF version of the built-in hand (models/three_finger_hand.xml) equals the URDF/xacro one."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import MODELS, S1_JOINTS

from dexmanip import analyze, load_grasp, load_hand

XML = MODELS / "three_finger_hand.xml"
S1 = MODELS / "grasps" / "paper_s1.yaml"
S2 = MODELS / "grasps" / "paper_s2.yaml"


@pytest.fixture(scope="module")
def hands():
    return load_hand(str(XML)), load_hand("three_finger")


def grasp_file_on_mjcf(tmp_path, source):
    data = yaml.safe_load(source.read_text())
    data["hand"] = str(XML)
    path = tmp_path / f"mjcf_{source.name}"
    path.write_text(yaml.safe_dump(data))
    return path


def test_same_structure(hands):
    mjcf, urdf = hands
    assert mjcf.nq == urdf.nq == 9
    assert mjcf.joint_names == urdf.joint_names
    assert [(f.name, f.tip_frame, f.joint_names) for f in mjcf.fingers] == [
        (f.name, f.tip_frame, f.joint_names) for f in urdf.fingers
    ]
    np.testing.assert_array_equal(mjcf.lower_limits, urdf.lower_limits)
    np.testing.assert_array_equal(mjcf.upper_limits, urdf.upper_limits)
    assert mjcf.visual_model is None and urdf.visual_model is None  # analyses load no meshes
    with_visuals = load_hand(str(XML), load_visuals=True)
    assert with_visuals.visual_model is not None and with_visuals.visual_model.ngeoms > 0


def test_same_kinematics_at_random_postures(hands, rng):
    mjcf, urdf = hands
    for _ in range(20):
        q = rng.uniform(urdf.lower_limits, urdf.upper_limits)
        for frame in ("f1_tip", "f2_tip", "f3_tip", "f2_link2", "f3_link3"):
            np.testing.assert_allclose(mjcf.frame_position(frame, q), urdf.frame_position(frame, q), atol=1e-15)
            np.testing.assert_allclose(mjcf.frame_jacobian(frame, q), urdf.frame_jacobian(frame, q), atol=1e-15)


@pytest.mark.parametrize("source", [S1, S2])
def test_metrics_equal_to_1e10(tmp_path, source):
    a = analyze(load_grasp(grasp_file_on_mjcf(tmp_path, source)))
    b = analyze(load_grasp(source))
    np.testing.assert_allclose(a.q, b.q, atol=1e-12)
    for name in ("J_Cv", "J_Cw", "J_Cf"):
        A, B = getattr(a, name), getattr(b, name)
        assert np.linalg.norm(A - B) <= 1e-10 * np.linalg.norm(B), name
    for kind in ("velocity", "angular", "force"):
        x, y = a.summary(kind), b.summary(kind)
        assert x.form.reachable_dim == y.form.reachable_dim
        assert x.extrema.max == pytest.approx(y.extrema.max, rel=1e-10)
        assert x.extrema.min == pytest.approx(y.extrema.min, rel=1e-10, abs=1e-300)
        d = np.array([0.3, -0.4, 0.5])
        assert float(x(d)) == pytest.approx(float(y(d)), rel=1e-10, abs=1e-300)
    if source == S1:  # the paper's S1 joints, given in the file
        np.testing.assert_allclose(a.q, load_hand(str(XML)).q_from_fingers(S1_JOINTS), atol=0)
        assert a.velocity.extrema.max == pytest.approx(2.0080e-4, rel=1e-4)
