"""A one-joint 'finger' against its closed form (Pinocchio returns a (6,) Jacobian when n_v = 1)."""

from __future__ import annotations

import numpy as np
import pytest

import dexmanip
from dexmanip import analyze
from dexmanip.contacts import Contact
from dexmanip.grasp import Grasp
from dexmanip.objects import GraspedObject

L = 0.05


@pytest.fixture()
def one_joint(tmp_path):
    p = tmp_path / "one.urdf"
    p.write_text(
        "<robot name='one'><link name='base'/><link name='arm'/><link name='tip'/>"
        "<joint name='j1' type='revolute'><parent link='base'/><child link='arm'/><axis xyz='0 0 1'/>"
        "<limit lower='-3' upper='3' effort='1' velocity='1'/></joint>"
        f"<joint name='t' type='fixed'><parent link='arm'/><child link='tip'/><origin xyz='{L} 0 0'/></joint>"
        "</robot>"
    )
    return dexmanip.load_hand(p)


def test_jacobian_shape_and_value(one_joint):
    theta = 0.7
    J = one_joint.frame_jacobian("tip", np.array([theta]))
    assert J.shape == (6, 1)
    np.testing.assert_allclose(J[:, 0], [-L * np.sin(theta), L * np.cos(theta), 0, 0, 0, 1], atol=1e-15)


def test_metrics_of_a_one_joint_grasp(one_joint):
    theta, R = 0.3, 0.01
    radial = np.array([np.cos(theta), np.sin(theta), 0.0])
    obj = GraspedObject.sphere(R, (L + R) * radial)  # the tip touches the sphere, CoM beyond it on the arm
    res = analyze(Grasp(one_joint, obj, [Contact("c", "tip", -R * radial)], q=np.array([theta])))
    assert not res.grasp.warnings
    tangent = np.array([-np.sin(theta), np.cos(theta), 0.0])
    assert res.velocity.extrema.reachable_dim == 1
    # the CoM turns with the arm about z: |v_C| = (L + R) per rad/s
    assert float(res.metric("velocity", tangent)) == pytest.approx((L + R) ** 2, rel=1e-12)
    assert float(res.metric("velocity", radial)) == 0.0
    assert float(res.metric("angular", [0, 0, 1])) == pytest.approx(1.0)
    # a tangential force f at the tip needs the torque tau = f L (G_if = I: the CoM does not enter)
    assert float(res.metric("force", tangent)) == pytest.approx(1 / L**2, rel=1e-12)
    assert np.isinf(res.metric("force", [0, 0, 1]))  # resisted by the bearing, no torque
