"""Placing a first grasp (dexmanip.placement): fitted objects against constructions, placed pads on the surface."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import dexmanip
from dexmanip.errors import CollidingGrasp, ConfigurationError
from dexmanip.placement import Placement, fit_object, named_posture, nearest_surface_point, place_object

ROOT = Path(__file__).resolve().parent.parent


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


# ---------------------------------------------------------------------- fits
def test_sphere_through_points_on_a_known_sphere(rng):
    centre, radius = np.array([0.01, -0.02, 0.05]), 0.037
    d = rng.normal(size=(6, 3))
    P = centre + radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    obj = fit_object(P, "sphere")
    np.testing.assert_allclose(obj.position, centre, atol=1e-12)
    assert obj.radius == pytest.approx(radius, rel=1e-12)


def test_sphere_through_three_points_is_their_circumcircle_sphere():
    # three points of a circle of radius 0.02 about (0, 0, 0.1) in the plane z = 0.1
    a = np.radians([10.0, 130.0, 250.0])
    P = np.column_stack([0.02 * np.cos(a), 0.02 * np.sin(a), np.full(3, 0.1)])
    obj = fit_object(P, "sphere")
    np.testing.assert_allclose(obj.position, [0.0, 0.0, 0.1], atol=1e-12)
    assert obj.radius == pytest.approx(0.02, rel=1e-12)
    two = fit_object(P[:2], "sphere")  # two points: the sphere with them as a diameter
    assert two.radius == pytest.approx(np.linalg.norm(P[1] - P[0]) / 2, rel=1e-12)


def test_box_and_cylinder_put_the_points_on_their_surface(rng):
    R = random_rotation(rng)
    centre = np.array([0.0, 0.03, 0.08])
    # points on the faces of a 60 x 40 x 16 mm box (symmetric: centroid at its centre, its axes principal)
    local = np.array([[0.03, 0, 0], [-0.03, 0, 0], [0, 0.02, 0], [0, -0.02, 0], [0, 0, 0.008], [0, 0, -0.008]])
    box = fit_object(centre + local @ R.T, "box")
    np.testing.assert_allclose(np.sort(box.size)[::-1], [0.06, 0.04, 0.016], rtol=1e-9)
    np.testing.assert_allclose(box.position, centre, atol=1e-12)
    a = np.radians([0.0, 100.0, 200.0, 300.0])
    ring = np.column_stack([0.025 * np.cos(a), 0.025 * np.sin(a), np.zeros(4)]) @ R.T + centre
    cyl = fit_object(ring, "cylinder")
    assert cyl.radius == pytest.approx(0.025, rel=1e-9)
    axis = cyl.rotation[:, 2]
    assert abs(axis @ R[:, 2]) == pytest.approx(1.0, abs=1e-9)  # along the ring's normal
    for obj, pts in ((box, centre + local @ R.T), (cyl, ring)):
        on = obj.to_world(nearest_surface_point(obj, pts))
        np.testing.assert_allclose(on, pts, atol=1e-9)


def test_a_box_through_coplanar_points_has_the_extreme_points_on_its_faces(rng):
    """Three points in a plane, not symmetric about their centroid: the box spans their extent along each
    principal axis, so each side's outermost point is on a face, and it is a slab a quarter as thick as
    its smaller edge."""
    R = random_rotation(rng)
    centre = np.array([0.01, -0.02, 0.05])
    local = np.array([[-0.046, 0.009, 0.0], [0.003, -0.019, 0.0], [0.044, 0.010, 0.0]])
    P = centre + local @ R.T
    box = fit_object(P, "box")
    inside = box.to_object(P)
    half = np.asarray(box.size) / 2
    # each point lies on the box (within its half edges) and on at least one face
    assert np.all(np.abs(inside) <= half + 1e-12)
    on_face = np.isclose(np.abs(inside), half, atol=1e-12)
    assert on_face.any(axis=1).all()
    # the two in-plane edges are the points' spans along the principal axes, the third a quarter of the smaller
    c = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P - c)
    spans = np.ptp((P - c) @ vt[:2].T, axis=0)
    np.testing.assert_allclose(np.sort(box.size)[::-1], [spans.max(), spans.min(), spans.min() / 4], rtol=1e-9)
    np.testing.assert_allclose(box.to_world(nearest_surface_point(box, P)), P, atol=1e-12)


def test_nearly_coplanar_pads_fit_the_sphere_on_their_circle(rng):
    """Four pads near a 30 mm circle (a few % off it), 0.1 mm out of its plane (fingers side by side): the
    sphere through them is 0.6 m wide (it used to be taken), the sphere on their best-fit circle about 30 mm."""
    R = random_rotation(rng)
    a = np.radians([10.0, 60.0, 115.0, 170.0])
    rho = 0.03 * np.array([1.0, 1.02, 1.0, 0.97])
    local = np.column_stack([rho * np.cos(a), 0.03 * np.sin(a), [1e-4, -1e-4, -1e-4, 1e-4]])
    P = np.array([0.01, 0.02, 0.05]) + local @ R.T
    M = np.column_stack([2 * P, np.ones(4)])  # the least-squares sphere, for the record
    sol = np.linalg.lstsq(M, np.sum(P**2, axis=1), rcond=None)[0]
    assert np.sqrt(sol[3] + sol[:3] @ sol[:3]) > 0.3
    obj = fit_object(P, "sphere")
    assert obj.radius == pytest.approx(0.03, rel=0.03)
    assert np.abs(np.linalg.norm(P - obj.position, axis=1) - obj.radius).max() < 1.5e-3


def test_degenerate_pads_are_clear_errors():
    with pytest.raises(ConfigurationError, match="at least 2 fingers"):
        fit_object(np.zeros((1, 3)))
    with pytest.raises(ConfigurationError, match="all at one place"):
        fit_object(np.zeros((3, 3)))
    with pytest.raises(ConfigurationError, match="collinear"):
        fit_object(np.array([[0.0, 0, 0], [0.01, 0, 0], [0.02, 0, 0]]), "box")


# ---------------------------------------------------------------------- placing
def pads_in_world(hand: dexmanip.Hand, q: np.ndarray, fingers) -> np.ndarray:
    """The fingers' pad points at q through Pinocchio's own frame placements."""
    model = hand.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    out = []
    for name in fingers:
        f = hand.finger(name)
        p = np.zeros(3) if f.pad_point is None else f.pad_point
        out.append(data.oMf[model.getFrameId(f.tip_frame)].act(p))
    return np.array(out)


def surface_distance(obj, points: np.ndarray) -> np.ndarray:
    return np.abs(np.linalg.norm(points - obj.position, axis=1) - obj.radius)


def test_place_object_on_the_built_in_hand_puts_the_tips_on_the_sphere():
    hand = dexmanip.load_hand("three_finger")
    q = named_posture(hand, "mid")
    result = place_object(hand, q)
    g = result.grasp
    assert g.obj.shape == "sphere" and len(g.contacts) == 3
    tips = pads_in_world(hand, g.q, [f.name for f in hand.fingers])
    assert surface_distance(g.obj, tips).max() <= 1e-6


@pytest.mark.parametrize("posture", ["mid", "neutral"])
def test_a_box_the_links_would_enter_is_refused_naming_the_deepest_link(posture):
    """The box fitted through the three coplanar tips is a slab the fingers reach from below: with every tip
    on its face, link 3 of a finger is inside it. That is no grasp: CollidingGrasp names the link and its depth
    beyond the 0.2 mm tolerance."""
    hand = dexmanip.load_hand("three_finger")
    with pytest.raises(CollidingGrasp) as info:
        place_object(hand, named_posture(hand, posture), shape="box")
    assert info.value.depth > 10 * info.value.tolerance and info.value.tolerance == pytest.approx(2e-4)
    assert "_link3 is" in info.value.deepest and "inside the object" in info.value.deepest


@pytest.mark.parametrize("shape", ["cylinder"])
@pytest.mark.parametrize("posture", ["mid", "neutral"])
def test_place_a_cylinder_on_the_built_in_hand_puts_every_tip_on_its_surface(shape, posture):
    hand = dexmanip.load_hand("three_finger")
    result = place_object(hand, named_posture(hand, posture), shape=shape)
    g = result.grasp
    tips = pads_in_world(hand, g.q, [c.name for c in g.contacts])
    on = g.obj.to_world(nearest_surface_point(g.obj, tips))  # the surface point nearest each tip: the tip itself
    assert np.linalg.norm(on - tips, axis=1).max() <= 1e-6
    np.testing.assert_allclose(g.obj.to_world(np.stack([c.p_object for c in g.contacts])), tips, atol=1e-6)


def _mesh_distances(hand: dexmanip.Hand, q: np.ndarray, centre: np.ndarray, radius: float) -> dict[str, float]:
    """Signed distance [m] of every collision mesh of ``hand`` at q to a ball: exact triangle distances (numpy,
    Ericson's closest point) from the centre minus the radius (the centre lies outside every mesh here)."""
    import trimesh
    from test_contact_truth import point_triangle_distance

    gm = hand.collision_model
    gdata = pin.GeometryData(gm)
    pin.updateGeometryPlacements(hand.model, pin.Data(hand.model), gm, gdata, q)
    out = {}
    for i, g in enumerate(gm.geometryObjects):
        if not Path(g.meshPath).is_file():  # a primitive (the collision check measures those with coal)
            continue
        mesh = trimesh.load(g.meshPath, force="mesh")
        mesh.apply_scale(np.asarray(g.meshScale))
        mesh.apply_transform(gdata.oMg[i].homogeneous)
        tris = np.asarray(mesh.triangles)
        near = np.linalg.norm(tris - centre, axis=2).min(axis=1) <= np.linalg.norm(tris - centre, axis=2).min() + 0.05
        out[str(g.name)] = min(point_triangle_distance(centre, *t) for t in tris[near]) - radius
    return out


def test_a_fit_far_larger_than_the_pads_spread_is_a_warning():
    g = dexmanip.load_grasp(Path(__file__).resolve().parent.parent / "models" / "grasps" / "paper_s1.yaml")
    pads = np.stack([g.obj.to_world(c.p_object) for c in g.contacts])
    huge = dexmanip.GraspedObject.sphere(1.0, pads.mean(axis=0) - [0.0, 0.0, 1.0])  # 1 m ball under the pads
    contacts = [replace(c, p_object=huge.to_object(p)) for c, p in zip(g.contacts, pads, strict=True)]
    grasp = replace(g, obj=huge, contacts=contacts)
    result = Placement(grasp=grasp, placed=dexmanip.place(grasp), fit_residual=0.0, joint_change=0.0)
    spread = max(np.linalg.norm(a - b) for a in pads for b in pads)
    (line,) = [w for w in result.warnings if "times as large as the pads' spread" in w]
    assert f"({spread * 1e3:.1f} mm)" in line and f"{1.0 / spread:.1f} times" in line
    assert set(result.placed.warnings) <= set(result.warnings)
    s1 = Placement(grasp=g, placed=dexmanip.place(g), fit_residual=0.0, joint_change=0.0)
    assert not [w for w in s1.warnings if "times as large" in w]  # S1: a 20 mm ball, pads 35 mm apart
