"""Grasped objects (dexmanip.objects): poses, signed distances of known points, outward normals."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import unit_sphere_directions

from dexmanip import ConfigurationError
from dexmanip.objects import GraspedObject

RPY = np.array([0.3, -0.5, 1.1])


def shapes(rotation: np.ndarray, centre: np.ndarray) -> dict[str, GraspedObject]:
    return {
        "sphere": GraspedObject.sphere(0.02, centre, rotation),
        "box": GraspedObject("box", centre, rotation, size=np.array([0.04, 0.02, 0.06])),
        "cylinder": GraspedObject("cylinder", centre, rotation, radius=0.015, length=0.05),
    }


# (object-frame point, signed distance [m]) worked out by hand for each shape
KNOWN = {
    "sphere": [
        ([0.03, 0, 0], 0.01),
        ([0, 0, 0], -0.02),
        ([0, -0.02, 0], 0.0),
        ([0.01, 0.01, 0.01], np.sqrt(3e-4) - 0.02),
    ],
    "box": [
        ([0.03, 0, 0], 0.01),
        ([0, 0, 0], -0.01),  # the nearest face is the 20 mm side's
        ([0.015, 0, 0], -0.005),
        ([0.03, 0.02, 0.04], np.sqrt(3) * 0.01),  # beyond a corner
        ([0, 0.01, 0], 0.0),
    ],
    "cylinder": [
        ([0.02, 0, 0], 0.005),
        ([0, 0, 0.03], 0.005),
        ([0.02, 0, 0.03], np.hypot(0.005, 0.005)),
        ([0, 0, 0], -0.015),
        ([0, 0.01, 0.02], -0.005),
    ],
}


@pytest.mark.parametrize("shape", ["sphere", "box", "cylinder"])
def test_signed_distance_of_known_points_in_any_pose(shape):
    R = GraspedObject.rotation_from_rpy(RPY)
    centre = np.array([0.01, -0.02, 0.05])
    for obj in (shapes(np.eye(3), np.zeros(3))[shape], shapes(R, centre)[shape]):
        pts = np.array([p for p, _ in KNOWN[shape]], dtype=float)
        expected = np.array([d for _, d in KNOWN[shape]])
        np.testing.assert_allclose(obj.signed_distance_object(pts), expected, atol=1e-15)
        np.testing.assert_allclose(obj.signed_distance(obj.to_world(pts)), expected, atol=1e-15)
        for p, d in KNOWN[shape]:
            assert float(obj.signed_distance(obj.to_world(np.array(p)))) == pytest.approx(d, abs=1e-15)


def test_pose_transforms(rng):
    R = GraspedObject.rotation_from_rpy(RPY)
    np.testing.assert_allclose(R, pin.rpy.rpyToMatrix(*RPY), atol=0)
    np.testing.assert_allclose(
        R, pin.utils.rotate("z", RPY[2]) @ pin.utils.rotate("y", RPY[1]) @ pin.utils.rotate("x", RPY[0]), atol=1e-15
    )
    obj = GraspedObject.sphere(0.02, [0.1, 0.2, 0.3], R)
    p = rng.normal(size=(5, 3))
    np.testing.assert_allclose(obj.to_world(p), np.array([0.1, 0.2, 0.3]) + p @ R.T, atol=1e-15)
    np.testing.assert_allclose(obj.to_object(obj.to_world(p)), p, atol=1e-15)


@pytest.mark.parametrize("shape", ["sphere", "box", "cylinder"])
def test_vectorised_normals_equal_the_normal_point_by_point(shape, rng):
    R = GraspedObject.rotation_from_rpy(RPY)
    obj = shapes(R, np.array([0.01, -0.02, 0.05]))[shape]
    # points near the surface, away from edges: rays from the centre scaled to the surface and perturbed
    from dexmanip.studies.sweep import surface_points

    az, el = rng.uniform(0, 2 * np.pi, 200), rng.uniform(-1.2, 1.2, 200)
    p_obj = surface_points(obj, az, el) * (1.0 + rng.uniform(-0.05, 0.05, (200, 1)))
    p_world = obj.to_world(p_obj)
    many = obj.normals(p_world)
    assert many.shape == (200, 3)
    one = np.array([obj.normal(p) for p in p_world])
    np.testing.assert_allclose(many, one, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(many, axis=1), 1.0, atol=1e-12)
    assert obj.normals(p_world.reshape(10, 20, 3)).shape == (10, 20, 3)


def test_normals_against_closed_forms(rng):
    R = GraspedObject.rotation_from_rpy(RPY)
    c = np.array([0.01, -0.02, 0.05])
    objs = shapes(R, c)
    d = unit_sphere_directions(20, rng)
    p = c + 0.02 * d
    np.testing.assert_allclose(objs["sphere"].normals(p), d, atol=1e-15)  # radial, exactly
    # face centres of the box: the face's axis, in world axes
    half = np.array([0.02, 0.01, 0.03])
    for k in range(3):
        for sign in (1.0, -1.0):
            e = np.zeros(3)
            e[k] = sign
            n = objs["box"].normal(objs["box"].to_world(e * half))
            np.testing.assert_allclose(n, R @ e, atol=1e-7)
    # the cylinder's side: radial in its xy plane; its caps: its axis
    side = objs["cylinder"].to_world(np.array([0.015 * np.cos(0.7), 0.015 * np.sin(0.7), 0.01]))
    np.testing.assert_allclose(objs["cylinder"].normal(side), R @ [np.cos(0.7), np.sin(0.7), 0.0], atol=1e-7)
    cap = objs["cylinder"].to_world(np.array([0.003, -0.002, -0.025]))
    np.testing.assert_allclose(objs["cylinder"].normal(cap), R @ [0.0, 0.0, -1.0], atol=1e-7)


def test_the_centre_has_no_normal():
    obj = GraspedObject.sphere(0.02, [0.0, 0.0, 0.05])
    with pytest.raises(ConfigurationError, match="no outward normal"):
        obj.normal(obj.position)
    assert np.all(np.isnan(obj.normals(obj.position[None])))


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"shape": "cone", "position": np.zeros(3)}, "shape 'cone' unknown"),
        ({"shape": "sphere", "position": np.zeros(3), "radius": -1.0}, "radius must be > 0"),
        ({"shape": "cylinder", "position": np.zeros(3), "radius": 0.01}, "length must be > 0"),
        ({"shape": "box", "position": np.zeros(3), "size": np.array([0.01, 0.0, 0.01])}, "3 positive lengths"),
        ({"shape": "sphere", "position": np.zeros(2), "radius": 0.01}, r"position must be \(3,\)"),
        ({"shape": "sphere", "position": np.zeros(3), "rotation": 2 * np.eye(3), "radius": 0.01}, "not a rotation"),
        (
            {"shape": "sphere", "position": np.zeros(3), "rotation": np.diag([1.0, 1.0, -1.0]), "radius": 0.01},
            "not a rotation",
        ),
        ({"shape": "sphere", "position": np.array([0.0, np.nan, 0.0]), "radius": 0.01}, "non-finite"),
    ],
)
def test_invalid_objects(kwargs, words):
    with pytest.raises(ConfigurationError, match=words):
        GraspedObject(**kwargs)


def test_describe_in_millimetres():
    objs = shapes(np.eye(3), np.array([0.0, 0.0, 0.05]))
    assert objs["sphere"].describe() == "sphere (radius 20.000 mm) centred at [0.000, 0.000, 50.000] mm"
    assert "size 40.000 x 20.000 x 60.000 mm" in objs["box"].describe()
    assert "radius 15.000 mm, length 50.000 mm" in objs["cylinder"].describe()
