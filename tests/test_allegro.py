"""The Allegro hand as a first-class citizen: its shipped grasp, invariance, and what M means for 4-joint fingers.

Each Allegro finger has 4 joints for a 3-D contact point, so the joint motion producing an object motion
is not unique. The metric is that of the minimum-norm joint motion: with A the stacked linear Jacobians of
points welded to each contact link at the object's CoM and S the stacked identities, the least ||q_dot||
with A q_dot = S u is q_dot = A^+ S u and ||q_dot||^2 = u^T Q u, so M_v(p) = 1 / ||q_dot||^2 for unit speed
along p. The tests check that against Pinocchio directly, by finite differences of its forward kinematics.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pinocchio as pin
import pytest
from conftest import ALLEGRO_FILE, ALLEGRO_TIPS, box_sphere_depths, fk

from dexmanip import Hand, analyze, load_grasp, load_hand, place
from dexmanip.collision import finger_clearances
from dexmanip.grasp import Grasp, PlacedGrasp
from dexmanip.objects import GraspedObject

ALLEGRO = ALLEGRO_FILE
TIPS = ALLEGRO_TIPS


@pytest.fixture(scope="module")
def grasp() -> PlacedGrasp:
    return place(load_grasp(ALLEGRO))


@pytest.fixture(scope="module")
def analysis(grasp):
    return analyze(grasp)


def with_com_frames(model: pin.Model, q: np.ndarray, p_com: np.ndarray) -> tuple[pin.Model, list[int]]:
    """A copy of the model with an OP_FRAME at the object's CoM on each fingertip link (raw Pinocchio)."""
    model = pin.Model(model)
    data = fk(model, q)
    ids = []
    for name, tip in TIPS.items():
        fid = model.getFrameId(tip)
        jid = model.frames[fid].parentJoint
        placement = pin.SE3(np.eye(3), data.oMi[jid].actInv(p_com))
        ids.append(model.addFrame(pin.Frame(f"com_{name}", jid, fid, placement, pin.FrameType.OP_FRAME)))
    return model, ids


def rotated_hand(hand: Hand, T: pin.SE3) -> Hand:
    """The same hand with its palm placed at T in the world: every child of the universe pre-multiplied."""
    model = pin.Model(hand.model)
    for j in range(1, model.njoints):
        if model.parents[j] == 0:
            model.jointPlacements[j] = T * model.jointPlacements[j]
    for i in range(1, len(model.frames)):
        f = model.frames[i]
        if f.parentJoint == 0:
            f.placement = T * f.placement
            model.frames[i] = f
    collision = pin.GeometryModel(hand.collision_model)  # geometry on the universe (the palm) moves with it
    for g in collision.geometryObjects:
        if g.parentJoint == 0:
            g.placement = T * g.placement
    return Hand(model, None, source="allegro_right (rotated)", fingers=TIPS, collision_model=collision)


# ---------------------------------------------------------------------- the shipped grasp
BALL, PAD = 0.035, 0.012  # the ball's radius and the fingertip spheres' (example-robot-data's collision spheres)


def test_fingertip_spheres_touch_the_ball_at_the_contacts(grasp):
    """The tip frames are the fingertip spheres' centres: at the file's joints each is BALL + PAD from the ball's
    centre, and the contact is where the two spheres touch, BALL along that line; IK from the contact points
    (the fingertip spheres tangent to the ball there) reaches the same contacts."""
    model = load_hand("allegro_right").model
    data = fk(model, grasp.q)
    c = grasp.obj.position
    assert grasp.obj.radius == BALL
    for s in grasp.contact_states:
        tip = data.oMf[model.getFrameId(s.contact.link)]
        assert np.linalg.norm(tip.translation - c) == pytest.approx(BALL + PAD, abs=1e-9)
        touch = c + BALL * (tip.translation - c) / np.linalg.norm(tip.translation - c)
        np.testing.assert_allclose(grasp.obj.to_world(s.contact.p_object), touch, atol=1e-9)
        np.testing.assert_allclose(s.p_world, touch, atol=1e-9)
        np.testing.assert_allclose(s.p_link, tip.actInv(touch), atol=1e-9)  # the point of the sphere that touches
        assert s.link_offset < 1e-9 and s.ik_residual is None  # joints given; the sphere touches at its contact
    lo, hi = grasp.hand.lower_limits, grasp.hand.upper_limits
    assert np.all(grasp.q >= lo) and np.all(grasp.q <= hi)
    by_ik = place(dataclasses.replace(grasp.grasp, q=None))
    assert all(s.ik_residual < 1e-9 for s in by_ik.contact_states)
    d = fk(model, by_ik.q)
    for s in by_ik.contact_states:
        centre = d.oMf[model.getFrameId(s.contact.link)].translation
        target = grasp.obj.to_world(s.contact.p_object)
        np.testing.assert_allclose(centre, c + (BALL + PAD) / BALL * (target - c), atol=1e-8)  # tangent at target
    assert np.abs(by_ik.q - grasp.q).max() < 1e-2


def _ball_point(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    return BALL * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def test_the_distal_box_of_the_index_enters_the_ball_unless_the_contact_is_moved(grasp):
    """example-robot-data's link_3.0 box (27.5 mm wide) is wider than the 24 mm fingertip sphere on top of it:
    with the index contact at (90, 5) deg (the file's earlier design) the box enters the ball by 1.770 mm, by
    the closed form of a ball against a box (conftest.box_sphere_depths), and the report says so; at the
    shipped (105, 20) deg every link but the fingertips is clear by that closed form."""
    depth = box_sphere_depths(grasp.hand, grasp.q, grasp.obj.position, grasp.obj.radius)
    assert len(depth) == 17  # every link but the fingertips, the palm's box included
    assert max(depth.values()) < 0.0 and not grasp.collisions.collides()
    np.testing.assert_allclose(grasp.contacts[0].p_object, _ball_point(105, 20), atol=1e-10)
    old = [dataclasses.replace(grasp.contacts[0], p_object=_ball_point(90, 5)), *grasp.contacts[1:]]
    placed = place(dataclasses.replace(grasp.grasp, contacts=old, q=None))
    depth = box_sphere_depths(placed.hand, placed.q, placed.obj.position, placed.obj.radius)
    deepest = max(depth, key=depth.get)
    assert deepest == "link_3.0_0" and depth[deepest] == pytest.approx(1.770e-3, abs=5e-6)
    assert sorted(n for n, d in depth.items() if d > 1e-5) == ["link_3.0_0"]
    assert placed.collisions.depth == pytest.approx(depth[deepest], abs=1e-9)
    assert placed.warnings == (
        f"finger 'index': link link_3.0 is {depth[deepest] * 1e3:.3f} mm inside the object (geometry link_3.0_0)",
    )
    # the fingertip spheres are measured too (nothing is excused): each touches the ball, its centre
    # r_tip + R from the ball's centre (closed form), and the report's signed distance says the same
    hand = placed.hand
    gdata = pin.GeometryData(hand.collision_model)
    pin.updateGeometryPlacements(hand.model, pin.Data(hand.model), hand.collision_model, gdata, placed.q)
    tips = {}
    for i, o in enumerate(hand.collision_model.geometryObjects):
        if o.name.endswith("_tip_0"):
            centre = gdata.oMg[i].translation
            tips[o.name] = np.linalg.norm(centre - placed.obj.position) - o.geometry.radius - placed.obj.radius
    assert sorted(tips) == ["link_11.0_tip_0", "link_15.0_tip_0", "link_3.0_tip_0", "link_7.0_tip_0"]
    measured = {d.a: d.distance for d in placed.collisions.finger_object if d.a in tips}
    assert measured == {k: pytest.approx(v, abs=1e-9) for k, v in tips.items()}
    assert max(abs(v) for v in tips.values()) < 1e-8


def test_no_finger_link_enters_the_sphere(grasp):
    model = load_hand("allegro_right").model
    data = fk(model, grasp.q)
    c, R = grasp.obj.position, grasp.obj.radius
    for tip in TIPS.values():
        fid = model.getFrameId(tip)
        jids = list(model.supports[model.frames[fid].parentJoint])  # universe, then the finger's joints
        pts = [data.oMi[j].translation for j in jids] + [data.oMf[fid].translation]
        for p0, p1 in itertools.pairwise(pts):
            d = p1 - p0
            t = np.clip((c - p0) @ d / (d @ d), 0.0, 1.0) if d @ d > 0 else 0.0
            assert np.linalg.norm(p0 + t * d - c) - R > -1e-6
    assert all(cl.clearance > -1e-6 for cl in finger_clearances(grasp.configuration, grasp.obj))


def test_metrics_are_finite(analysis):
    for kind in ("velocity", "force"):
        s = analysis.summary(kind)
        assert s.form.reachable_dim == 3
        assert np.isfinite(s.extrema.max) and np.isfinite(s.extrema.min) and s.extrema.min > 0
    # the fingers' angular ranges (2-D for index/middle/ring) have no common direction: M_w = 0 everywhere
    assert analysis.angular.form.reachable_dim == 0 and analysis.angular.extrema.max == 0.0
    assert np.all(np.isfinite(analysis.J_Cv)) and np.all(np.isfinite(analysis.J_Cf))


# ---------------------------------------------------------------------- redundancy: minimum-norm motion
def test_metric_is_the_minimum_norm_joint_motion_by_finite_differences(grasp, analysis, rng):
    hand = load_hand("allegro_right")
    q = grasp.q
    c = grasp.obj.position
    model, frames = with_com_frames(hand.model, q, c)
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    A = np.vstack([pin.getFrameJacobian(model, data, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3] for f in frames])
    S = np.vstack([np.eye(3)] * 4)
    assert A.shape == (12, 16) and np.linalg.matrix_rank(A) == 12  # redundant: a 4-D null space
    # dexmanip's J_iCv are the same matrices
    np.testing.assert_allclose(analysis.object_jacobians[:, :3].reshape(12, 16), A, atol=1e-12)
    N = np.linalg.svd(A)[2][12:].T  # null-space basis (16, 4)
    directions = [analysis.velocity.extrema.max_axis, analysis.velocity.extrema.min_axis, rng.normal(size=3)]
    for u in directions:
        u = u / np.linalg.norm(u)  # unit object speed [m/s] along u
        q_dot = np.linalg.pinv(A) @ S @ u
        np.testing.assert_allclose(A @ q_dot, S @ u, atol=1e-10)
        # ||q_dot||^2 = u^T Q u = 1 / M_v(u)
        assert q_dot @ q_dot == pytest.approx(float(u @ analysis.J_Cv @ u), rel=1e-9)
        assert q_dot @ q_dot == pytest.approx(1.0 / float(analysis.velocity(u)), rel=1e-9)
        # any other solution q_dot + N z costs more, by exactly ||N z||^2 (q_dot is orthogonal to the null space)
        z = rng.normal(size=4) * 0.3
        other = q_dot + N @ z
        np.testing.assert_allclose(A @ other, S @ u, atol=1e-10)
        assert other @ other == pytest.approx(q_dot @ q_dot + z @ z, rel=1e-9)
        assert other @ other > q_dot @ q_dot
        # move the joints along q_dot: every finger's welded CoM point moves by u dt (central differences)
        dt = 1e-5
        plus = fk(model, pin.integrate(model, q, q_dot * dt))
        minus = fk(model, pin.integrate(model, q, -q_dot * dt))
        for f in frames:
            v = (plus.oMf[f].translation - minus.oMf[f].translation) / (2 * dt)
            np.testing.assert_allclose(v, u, atol=1e-6)
        # and one-sided, a small step: displacement u dt to first order
        dt = 1e-7
        step = fk(model, pin.integrate(model, q, q_dot * dt))
        for f in frames:
            assert np.linalg.norm(step.oMf[f].translation - c - u * dt) < 1e-3 * dt


# ---------------------------------------------------------------------- invariance under a rotation of the scene
def test_rotation_of_the_whole_scene(grasp, analysis):
    T = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.7, 1.1), np.array([0.05, -0.02, 0.10]))
    R = T.rotation
    hand_rot = rotated_hand(load_hand("allegro_right"), T)
    obj = grasp.obj
    obj_rot = GraspedObject("sphere", T.act(obj.position), R @ obj.rotation, radius=obj.radius)
    # the rotated model is the original placed at T
    q = grasp.q
    d0, d1 = fk(grasp.hand.model, q), fk(hand_rot.model, q)
    for tip in TIPS.values():
        np.testing.assert_allclose(
            d1.oMf[hand_rot.frame_id(tip)].translation, T.act(d0.oMf[grasp.hand.frame_id(tip)].translation), atol=1e-14
        )
    same_q = analyze(Grasp(hand=hand_rot, obj=obj_rot, contacts=grasp.contacts, q=q))
    by_ik = analyze(Grasp(hand=hand_rot, obj=obj_rot, contacts=grasp.contacts, ik_start=grasp.grasp.ik_start))
    # IK is equivariant: the same joints as IK in the unrotated scene (the file's joints are one of the redundant
    # fingers' solutions, not necessarily the one IK settles on)
    unrotated = place(Grasp(hand=grasp.hand, obj=obj, contacts=grasp.contacts, ik_start=grasp.grasp.ik_start))
    np.testing.assert_allclose(by_ik.q, unrotated.q, atol=1e-6)
    for rot, ref in ((same_q, analysis), (by_ik, analyze(unrotated))):
        for kind in ("velocity", "force"):
            a, b = ref.summary(kind), rot.summary(kind)
            assert b.extrema.max == pytest.approx(a.extrema.max, rel=1e-8)
            assert b.extrema.min == pytest.approx(a.extrema.min, rel=1e-8)
            assert b.ellipsoid.isotropy == pytest.approx(a.ellipsoid.isotropy, rel=1e-8)
            assert abs(float(b.extrema.max_axis @ (R @ a.extrema.max_axis))) == pytest.approx(1.0, abs=1e-8)
            np.testing.assert_allclose(b.matrix, R @ a.matrix @ R.T, rtol=1e-7, atol=1e-7 * np.abs(a.matrix).max())
            p = np.array([0.2, -0.5, 0.8])
            assert float(b(R @ p)) == pytest.approx(float(a(p)), rel=1e-8)
    # the rotated grasp is no longer axis-aligned: the unrotated axis would be wrong
    assert abs(float(same_q.velocity.extrema.max_axis @ analysis.velocity.extrema.max_axis)) < 0.99


def test_allegro_grasp_analyses_through_the_cli(tmp_path):
    import json

    from click.testing import CliRunner

    from dexmanip.cli import cli

    res = CliRunner().invoke(cli, ["analyze", str(ALLEGRO), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert set(d["joints"]) == set(TIPS) and all(len(v) == 4 for v in d["joints"].values())
    assert all(c["ik_residual"] is None for c in d["contacts"])  # the file gives the joints
    grasp = place(load_grasp(ALLEGRO))
    assert d["q"] == pytest.approx(grasp.q.tolist(), abs=1e-12)
    c = grasp.obj.position
    model = grasp.hand.model
    data = fk(model, grasp.q)
    for entry in d["contacts"]:
        tip = data.oMf[model.getFrameId(entry["link"])].translation
        touch = c + 0.035 * (tip - c) / np.linalg.norm(tip - c)  # where the 12 mm fingertip sphere meets the ball
        np.testing.assert_allclose(np.array(entry["position"]), touch, atol=1e-9)
        assert abs(entry["surface_distance"]) < 1e-9
    assert d["collision"]["clean"] and not any("inside the object" in w for w in d["warnings"])
