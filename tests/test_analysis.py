"""Directional manipulability (dexmanip.analysis) against independent derivations and invariances."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import (
    BASE_RADIUS,
    BASE_YAW,
    H_CENTRE,
    JOINT_BALL,
    MODELS,
    R_OBJECT,
    S1_CONTACTS_OBJECT,
    S1_JOINTS,
    analytic_angular_jacobian,
    analytic_linear_jacobian,
    fk,
    random_grasp,
    rot_z,
    s1_grasp,
    skew,
    unit_sphere_directions,
    wrapped_three_finger_urdf,
)

import dexmanip
from dexmanip import analyze
from dexmanip.contacts import Contact
from dexmanip.directions import axis_angles, direction, direction_grid
from dexmanip.grasp import Grasp, PlacedGrasp
from dexmanip.objects import GraspedObject
from dexmanip.vocabulary import ContactModel, Coupling


@pytest.fixture(scope="module")
def s1():
    return analyze(s1_grasp())


# ---------------------------------------------------------------- the paper's S1 grasp
def test_s1_velocity_max_on_vertical_axis(s1):
    ex = s1.velocity.extrema
    assert ex.max == pytest.approx(2.0080e-4, rel=1e-4)
    np.testing.assert_allclose(np.abs(ex.max_axis), [0, 0, 1], atol=1e-9)
    # vertical for every beta: the surface row alpha = +-90 deg is the maximum whatever beta is
    betas = np.radians(np.arange(0, 360, 15))
    for alpha in (np.pi / 2, -np.pi / 2, 3 * np.pi / 2):
        vals = s1.metric("velocity", direction(alpha, betas))
        np.testing.assert_allclose(vals, 2.0080e-4, rtol=1e-4)
    # and every other direction is worse
    rng = np.random.default_rng(1)
    others = unit_sphere_directions(2000, rng)
    assert np.all(s1.metric("velocity", others) <= ex.max * (1 + 1e-12))


def test_s1_angular_reachable_only_about_vertical(s1):
    ang = s1.angular
    assert ang.extrema.reachable_dim == 1
    assert float(ang(np.array([0, 0, 1.0]))) == pytest.approx(1 / 3, rel=1e-12)
    assert float(ang(np.array([0, 0, -1.0]))) == pytest.approx(1 / 3, rel=1e-12)
    yz = direction(np.radians(np.arange(-80, 81, 10)), np.pi / 2)
    vals = ang(yz)
    assert np.all(np.isfinite(vals))
    assert np.all(vals == 0.0)  # unreachable: 0, never NaN nor a pseudo-inverse value


def test_s1_force_max_on_vertical_axis(s1):
    ex = s1.force.extrema
    np.testing.assert_allclose(np.abs(ex.max_axis), [0, 0, 1], atol=1e-9)
    assert ex.max >= 556.0  # erratum E5's lower bound for this finger
    rng = np.random.default_rng(2)
    assert np.all(s1.metric("force", unit_sphere_directions(2000, rng)) <= ex.max * (1 + 1e-12))


def test_metric_is_even(s1, rng):
    p = unit_sphere_directions(500, rng)
    for kind in ("velocity", "angular", "force"):
        np.testing.assert_array_equal(s1.metric(kind, p), s1.metric(kind, -p))


def test_zero_direction_is_an_error(s1):
    with pytest.raises(dexmanip.InvalidDirection, match="zero length"):
        s1.metric("velocity", np.zeros(3))
    with pytest.raises(dexmanip.InvalidDirection, match="non-finite"):
        s1.metric("force", np.array([np.nan, 0, 1]))


# ---------------------------------------------------------------- stacked form == paper block sums
def test_stacked_form_equals_paper_block_sums(three_finger, rng):
    for _ in range(20):
        res = analyze(random_grasp(rng, three_finger))
        J_Cv = sum(np.linalg.inv(JC[:3] @ JC[:3].T) for JC in res.object_jacobians)
        J_Cf = np.linalg.inv(sum(np.linalg.inv(J[:3] @ J[:3].T) for J in res.contact_jacobians))
        assert res.velocity.extrema.reachable_dim == 3
        np.testing.assert_allclose(res.J_Cv, J_Cv, rtol=1e-10, atol=1e-10 * np.abs(J_Cv).max())
        np.testing.assert_allclose(res.J_Cf, J_Cf, rtol=1e-10, atol=1e-10 * np.abs(J_Cf).max())


def test_object_jacobian_formula(s1):
    for J, JC, s in zip(s1.contact_jacobians, s1.object_jacobians, s1.contacts, strict=True):
        r = s.p_world - s1.p_world_reference
        np.testing.assert_allclose(JC[:3], J[:3] + skew(r) @ J[3:], atol=1e-15)
        np.testing.assert_array_equal(JC[3:], J[3:])


def test_shared_wrist_joint_matches_least_norm_solution(tmp_path, rng):
    """With a wrist, fingers share a joint: the stacked form equals the least-norm joint motion (lstsq)."""
    hand = dexmanip.load_hand(wrapped_three_finger_urdf(tmp_path, wrist=True))
    assert hand.nv == 10 and all("root_joint" in f.joint_names for f in hand.fingers)
    for _ in range(10):
        res = analyze(random_grasp(rng, hand))
        A = res.object_jacobians[:, :3].reshape(-1, hand.nv)
        S = np.vstack([np.eye(3)] * 3)
        for p in unit_sphere_directions(5, rng):
            qdot, *_ = np.linalg.lstsq(A, S @ p, rcond=None)
            assert np.allclose(A @ qdot, S @ p, atol=1e-12), "test posture should reach p"
            assert float(res.metric("velocity", p)) == pytest.approx(1.0 / (qdot @ qdot), rel=1e-9)
        # the paper's block sum ignores the coupling and is wrong here
        blocks = sum(np.linalg.inv(JC[:3] @ JC[:3].T) for JC in res.object_jacobians)
        assert not np.allclose(blocks, res.J_Cv, rtol=1e-3)


# ---------------------------------------------------------------- kinematic meaning of J_iCv
def test_coupling_term_sign_from_frame_welded_at_com(s1):
    """A frame welded at the CoM to each fingertip link moves with J_iCv q_dot (pins the sign of G_i).

    The frame is added to a copy of the Pinocchio model (raw Pinocchio, not dexmanip's kinematics).
    """
    q = s1.q
    com = s1.grasp.obj.position
    rng = np.random.default_rng(3)
    qdot = rng.normal(size=s1.grasp.hand.nv)
    for s, JC in zip(s1.contacts, s1.object_jacobians, strict=True):
        model = pin.Model(s1.grasp.hand.model)
        link = model.getFrameId(s.contact.link)
        jid = model.frames[link].parentJoint
        placement = pin.SE3(np.eye(3), fk(model, q).oMi[jid].actInv(com))
        fid = model.addFrame(pin.Frame("com_on_link", jid, link, placement, pin.FrameType.OP_FRAME))
        data = model.createData()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        np.testing.assert_allclose(data.oMf[fid].translation, com, atol=1e-15)
        v_pin = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3] @ qdot
        np.testing.assert_allclose(JC[:3] @ qdot, v_pin, atol=1e-15)
        # and by finite differences of forward kinematics
        eps = 1e-7
        p_plus = fk(model, pin.integrate(model, q, eps * qdot)).oMf[fid].translation
        p_minus = fk(model, pin.integrate(model, q, -eps * qdot)).oMf[fid].translation
        np.testing.assert_allclose((p_plus - p_minus) / (2 * eps), JC[:3] @ qdot, atol=1e-9)


# ---------------------------------------------------------------- reference point
def test_reference_point_changes_linear_not_angular(s1):
    moved = analyze(s1.grasp, reference_point=[0.0, 0.0, 0.015])
    assert not np.allclose(moved.J_Cv, s1.J_Cv, rtol=1e-3)
    np.testing.assert_allclose(moved.J_Cw, s1.J_Cw, atol=1e-12)
    np.testing.assert_allclose(moved.J_Cf, s1.J_Cf, rtol=1e-12)  # G_if = I: independent of the point
    # velocity of A = v_C + w x (A - C): check the shifted rows directly
    d = moved.p_world_reference - s1.p_world_reference
    for JC, JA in zip(s1.object_jacobians, moved.object_jacobians, strict=True):
        np.testing.assert_allclose(JA[:3], JC[:3] - skew(d) @ JC[3:], atol=1e-15)


# ---------------------------------------------------------------- invariances
def test_world_rotation_rotates_axes_and_keeps_maxima(tmp_path, s1, rng):
    rpy = rng.uniform(-np.pi, np.pi, 3)
    R = pin.rpy.rpyToMatrix(*rpy)
    shift = np.array([0.1, -0.05, 0.2])
    hand = dexmanip.load_hand(wrapped_three_finger_urdf(tmp_path, rpy=rpy, xyz=shift))
    obj = GraspedObject("sphere", shift + R @ np.array([0, 0, H_CENTRE]), R, radius=R_OBJECT)
    contacts = [Contact(f"c{i + 1}", f"f{i + 1}_tip", S1_CONTACTS_OBJECT[i]) for i in range(3)]
    rot = analyze(Grasp(hand, obj, contacts, q=hand.q_from_fingers(S1_JOINTS)))
    assert not any(w.startswith("contact") for w in rot.warnings)  # contacts still on the surface
    for kind in ("velocity", "force"):
        a, b = s1.summary(kind).extrema, rot.summary(kind).extrema
        assert b.max == pytest.approx(a.max, rel=1e-9)
        assert b.min == pytest.approx(a.min, rel=1e-9)
        assert abs(np.dot(R @ a.max_axis, b.max_axis)) == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(
            rot.summary(kind).matrix,
            R @ s1.summary(kind).matrix @ R.T,
            rtol=1e-9,
            atol=1e-9 * np.abs(s1.summary(kind).matrix).max(),
        )
    assert rot.angular.extrema.reachable_dim == 1
    assert rot.angular.extrema.max == pytest.approx(1 / 3, rel=1e-12)
    p = unit_sphere_directions(50, rng)
    np.testing.assert_allclose(rot.metric("velocity", p @ R.T), s1.metric("velocity", p), rtol=1e-9)


@pytest.mark.parametrize("s", [0.5, 2.0])
def test_scaling_link_lengths(s, s1):
    hand = dexmanip.load_hand("three_finger", l1=0.02 * s, l2=0.03 * s, l3=0.02 * s, r_object=0.02 * s)
    obj = GraspedObject.sphere(R_OBJECT * s, [0, 0, H_CENTRE * s])
    contacts = [Contact(f"c{i + 1}", f"f{i + 1}_tip", S1_CONTACTS_OBJECT[i] * s) for i in range(3)]
    res = analyze(Grasp(hand, obj, contacts, q=hand.q_from_fingers(S1_JOINTS)))
    # The collision radii do not scale with the links (models/three_finger_hand.urdf.xacro): at half size the
    # neighbouring joint-2 balls, 2 rho s sin60 apart, overlap by 2 (3.4 mm) - 2 rho s sin60; at double size
    # nothing collides. The fingers stay out of the sphere either way.
    overlap = 2 * JOINT_BALL - 2 * BASE_RADIUS * s * np.sin(np.pi / 3)
    data = fk(hand.model, res.q)
    expected = []
    for a, b in itertools.combinations(("f1", "f2", "f3"), 2):
        pa, pb = (data.oMi[hand.model.getJointId(f"{f}_joint2")].translation for f in (a, b))
        assert np.linalg.norm(pa - pb) == pytest.approx(2 * JOINT_BALL - overlap, abs=1e-15)
        if overlap > 0:
            expected.append(
                f"fingers {a!r} and {b!r}: links {a}_link2 and {b}_link2 overlap by {overlap * 1e3:.3f} mm "
                f"(geometry {a}_link2_1 and {b}_link2_1)"
            )
    assert list(res.grasp.warnings) == expected and len(expected) == (3 if s < 1 else 0)
    assert not res.grasp.collisions.penetrates(0.0)
    assert res.grasp.collisions.overlap == pytest.approx(max(overlap, 0.0), abs=1e-15)
    assert res.velocity.extrema.max == pytest.approx(s**2 * s1.velocity.extrema.max, rel=1e-10)
    assert res.velocity.extrema.min == pytest.approx(s**2 * s1.velocity.extrema.min, rel=1e-10)
    assert res.force.extrema.max == pytest.approx(s**-2 * s1.force.extrema.max, rel=1e-10)
    assert res.angular.extrema.max == pytest.approx(s1.angular.extrema.max, rel=1e-10)


# ---------------------------------------------------------------- Problem 1: closed form vs grid
@pytest.mark.parametrize(("model", "coupling"), [("paper", "pure"), ("hard_finger", "pure"), ("hard_finger", "free")])
def test_closed_form_optimum_equals_grid_optimum(model, coupling, three_finger, rng):
    checked: list[float] = []
    for _ in range(5):
        res = analyze(random_grasp(rng, three_finger, model), coupling=coupling)
        for kind in ("velocity", "force"):
            ex = res.summary(kind).extrema
            if ex.reachable_dim < 3 or not np.isfinite(ex.max):
                continue
            grid, vals = res.surface(kind, direction_grid(1.0))
            i, j = np.unravel_index(np.argmax(vals), vals.shape)
            best = grid.directions[i, j]
            angle = np.degrees(np.arccos(min(1.0, abs(float(best @ ex.max_axis)))))
            assert vals.max() <= ex.max * (1 + 1e-12)
            # the grid's best is no worse than the grid point nearest the exact axis
            flat = grid.directions.reshape(-1, 3)
            nearest = flat[np.argmax(np.abs(flat @ ex.max_axis))]
            assert vals.max() >= float(res.metric(kind, nearest)) * (1 - 1e-12)
            # Near the axis M / M_max = 1 - a t2^2 - b t3^2 (a = l2/l1 - 1 <= b = l3/l1 - 1, t the angles
            # along the other eigenvectors). The grid point nearest the axis (within step/sqrt(2)) has a
            # deficit <= b step^2 / 2, so the argmax lies within step * max(1, sqrt(b / 2a)) of the axis.
            w = np.linalg.eigvalsh(res.summary(kind).form.cost_reduced)
            a, b = w[1] / w[0] - 1, w[2] / w[0] - 1
            if a > 0.01:
                bound = grid.step_deg * max(1.0, np.sqrt(b / (2 * a))) * 1.05
                assert angle <= bound, f"{kind}: grid optimum {angle:.2f} deg off the exact axis"
                checked.append(angle)
    assert len(checked) >= 3


def test_paper_range_grid_covers_both_ends_of_an_axis(s1):
    grid, vals = s1.surface("velocity", direction_grid(5.0, paper_range=True))
    a90 = list(grid.alpha_deg).index(90.0)
    a270 = list(grid.alpha_deg).index(270.0)
    np.testing.assert_allclose(vals[a90], vals[a270], rtol=1e-12)  # E3: same axis
    np.testing.assert_allclose(vals[a90], s1.velocity.extrema.max, rtol=1e-9)


def test_axis_angles_roundtrip(rng):
    for p in unit_sphere_directions(100, rng):
        a, b = axis_angles(p)
        np.testing.assert_allclose(direction(np.radians(a), np.radians(b)), p, atol=1e-9)


# ---------------------------------------------------------------- standard contact models
def test_hard_finger_force_velocity_duality(three_finger, rng):
    for _ in range(5):
        res = analyze(random_grasp(rng, three_finger, "hard_finger"))
        assert res.twist.reachable_dim == 6
        # the 6-D twist and wrench ellipsoids: same axes, inverse lengths
        tw = res.twist.ellipsoid()
        wr = res.twist.dual().ellipsoid()
        np.testing.assert_allclose(np.sort(tw.semi_axes), np.sort(1.0 / wr.semi_axes), rtol=1e-8)
        # the 3-D velocity (pure translation) and force (free moment) ellipsoids
        v, f = res.velocity.ellipsoid, res.force.ellipsoid
        np.testing.assert_allclose(v.semi_axes, 1.0 / f.semi_axes[::-1], rtol=1e-8)
        for k in range(3):
            assert abs(float(v.axes[:, k] @ f.axes[:, 2 - k])) == pytest.approx(1.0, abs=1e-6)
        p = unit_sphere_directions(20, rng)
        # along a principal axis M_v * M_f = 1 exactly
        for k in range(3):
            ax = v.axes[:, k]
            assert float(res.metric("velocity", ax) * res.metric("force", ax)) == pytest.approx(1.0, rel=1e-8)
        assert np.all(res.metric("velocity", p) * res.metric("force", p) <= 1.0 + 1e-9)  # Cauchy-Schwarz


def test_hard_finger_matrices_from_literature(three_finger, rng):
    res = analyze(random_grasp(rng, three_finger, "hard_finger"))
    G, J, Q = res.G, res.J, res.Q
    assert G.shape == (6, 9) and J.shape == (9, three_finger.nv)
    for i, s in enumerate(res.contacts):
        r = s.p_world - res.p_world_reference
        np.testing.assert_allclose(G[:, 3 * i : 3 * i + 3], np.vstack([np.eye(3), skew(r)]), atol=1e-15)
        np.testing.assert_allclose(J[3 * i : 3 * i + 3], res.contact_jacobians[i][:3], atol=1e-15)
    np.testing.assert_allclose(Q, G @ np.linalg.inv(J @ J.T) @ G.T, rtol=1e-9, atol=1e-9 * np.abs(Q).max())
    # pure translation: the linear block; free rotation: the Schur complement
    np.testing.assert_allclose(res.J_Cv, Q[:3, :3], rtol=1e-9, atol=1e-9 * np.abs(Q).max())
    free = analyze(res.grasp, coupling="free")
    schur = Q[:3, :3] - Q[:3, 3:] @ np.linalg.inv(Q[3:, 3:]) @ Q[3:, :3]
    np.testing.assert_allclose(free.J_Cv, schur, rtol=1e-8, atol=1e-8 * np.abs(schur).max())
    p = unit_sphere_directions(10, rng)
    assert np.all(free.metric("velocity", p) >= res.metric("velocity", p) * (1 - 1e-12))


def test_soft_finger_rows_add_torsion(three_finger, rng):
    res = analyze(random_grasp(rng, three_finger, "soft_finger"))
    assert res.G.shape == (6, 12) and res.J.shape == (12, three_finger.nv)
    for i, s in enumerate(res.contacts):
        n = s.normal_world
        np.testing.assert_allclose(res.G[3:, 4 * i + 3], n, atol=1e-15)
        np.testing.assert_allclose(res.J[4 * i + 3], n @ res.contact_jacobians[i][3:], atol=1e-15)


def test_complete_constraint_s1_cannot_move(three_finger):
    res = analyze(s1_grasp(model="complete"))
    assert res.twist.reachable_dim == 0
    assert res.velocity.extrema.max == 0.0
    assert np.isinf(res.force.extrema.max)
    assert any("unbounded in every direction (the hand resists any with no torque)" in w for w in res.warnings)
    assert res.to_dict()["force"]["max"] == "inf"


def test_s1_matrices_from_the_finger_equations_alone(s1):
    """J_Cv, J_Cw, J_Cf of S1 from the analytic finger Jacobians (no Pinocchio), with the corrected E1/E2."""
    centre = np.array([0.0, 0.0, H_CENTRE])
    J_Cv = np.zeros((3, 3))
    J_Cf_inv = np.zeros((3, 3))
    P_w = np.zeros((3, 3))
    for i, theta in enumerate(S1_JOINTS.values()):
        R = rot_z(BASE_YAW[i])
        Jv = R @ analytic_linear_jacobian(np.array(theta))
        Jw = analytic_angular_jacobian(np.array(theta), BASE_YAW[i])
        r = S1_CONTACTS_OBJECT[i]  # from the CoM to the contact (object axes = world axes)
        JCv = Jv + skew(r) @ Jw
        J_Cv += np.linalg.inv(JCv @ JCv.T)
        J_Cf_inv += np.linalg.inv(Jv @ Jv.T)
        P_w += np.linalg.pinv(Jw @ Jw.T)
        np.testing.assert_allclose(centre + r, s1.contacts[i].p_world, atol=1e-12)
    J_Cf = np.linalg.inv(J_Cf_inv)
    np.testing.assert_allclose(s1.J_Cv, J_Cv, rtol=1e-10, atol=1e-10 * np.abs(J_Cv).max())
    np.testing.assert_allclose(s1.J_Cf, J_Cf, rtol=1e-10, atol=1e-10 * np.abs(J_Cf).max())
    z = np.array([0.0, 0.0, 1.0])
    assert s1.velocity.extrema.max == pytest.approx(1.0 / (z @ J_Cv @ z), rel=1e-12)
    assert s1.force.extrema.max == pytest.approx(1.0 / (z @ J_Cf @ z), rel=1e-12)
    # the common range of the angular Jacobians is the z axis; there the restricted pseudo-inverse applies
    assert float(s1.angular(z)) == pytest.approx(1.0 / (z @ P_w @ z), rel=1e-12)


# ---------------------------------------------------------------- the result object
def test_analyze_places_a_description_and_reuses_a_placed_grasp(s1):
    assert isinstance(s1.grasp, PlacedGrasp)
    again = analyze(s1.grasp)
    assert again.grasp is s1.grasp
    np.testing.assert_array_equal(again.J_Cv, s1.J_Cv)
    np.testing.assert_array_equal(s1.q, s1.grasp.q)
    assert s1.contacts is s1.grasp.contact_states


def test_model_and_coupling_are_vocabulary_words(s1, three_finger, rng):
    assert s1.model is ContactModel.PAPER and s1.model == "paper"
    assert s1.twist is None and s1.G is None and s1.J is None and s1.Q is None
    hard = analyze(random_grasp(rng, three_finger, "hard_finger"), coupling="free")
    assert hard.model == "hard_finger" and hard.coupling is Coupling.FREE and hard.coupling == "free"
    assert hard.twist is not None and hard.twist.dim == 6
    d = json.loads(json.dumps(hard.to_dict()))
    assert d["model"] == "hard_finger" and d["coupling"] == "free" and len(d["G"]) == 6
    assert json.loads(json.dumps(s1.to_dict()))["coupling"] is None
    with pytest.raises(dexmanip.ConfigurationError, match="coupling 'loose' unknown; expected one of pure, free"):
        analyze(s1.grasp, coupling="loose")


def test_to_dict_numbers_are_the_analysis_numbers(s1):
    d = json.loads(json.dumps(s1.to_dict()))
    np.testing.assert_array_equal(np.array(d["J_Cv"]), s1.J_Cv)
    assert d["velocity"]["max"] == s1.velocity.extrema.max
    assert d["velocity"]["units"] == "m^2" and d["force"]["units"] == "m^-2"
    assert d["angular"]["reachable_dim"] == 1
    a, b = axis_angles(s1.velocity.extrema.max_axis)
    assert d["velocity"]["max_axis_angles_deg"] == [[a, b], [a + 180.0, b]]
    assert d["joints"] == {k: pytest.approx(v) for k, v in S1_JOINTS.items()}


def test_contact_kinematics_many_on_a_coupled_hand_with_a_shared_wrist(rng):
    """The batched contact kinematics of the Shadow hand (shared wrist, J1/J2 couplings) against finite
    differences of the contact points in z (linear rows) and Pinocchio's own frame Jacobian (angular rows)."""
    from dexmanip.analysis import contact_kinematics_many
    from dexmanip.io.files import load_grasp

    placed = dexmanip.place(load_grasp(MODELS / "grasps" / "shadow_sphere.yaml"))
    hand = placed.hand
    assert hand.is_coupled
    B = hand.coupling_map.B
    Q = rng.uniform(hand.lower_limits, hand.upper_limits, size=(4, hand.nq))
    J, p_world, _ = contact_kinematics_many(placed, Q)
    assert J.shape == (4, len(placed.contact_states), 6, B.shape[1])
    model, data = hand.model, hand.model.createData()

    def points(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, q)
        return np.stack([data.oMf[hand.frame_id(s.contact.link)].act(s.p_link) for s in placed.contact_states])

    h = 1e-7
    for i, q in enumerate(Q):
        np.testing.assert_allclose(p_world[i], points(q), atol=1e-14)
        fd = np.stack([(points(q + h * B[:, j]) - points(q - h * B[:, j])) / (2 * h) for j in range(B.shape[1])], -1)
        np.testing.assert_allclose(J[i, :, :3], fd, atol=1e-8)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for c, s in enumerate(placed.contact_states):
            J_frame = pin.getFrameJacobian(model, data, hand.frame_id(s.contact.link), pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(J[i, c, 3:], J_frame[3:] @ B, atol=1e-14)


def test_two_hard_finger_contacts_report_the_free_spin_as_unbounded():
    """S1 with contacts c1 and c2 only: the object may spin about the line c1-c2 with no joint motion."""
    from dexmanip.report import analysis_report

    c1, c2 = [-0.020, 0.0, 0.0], [0.010, -0.017320508075688773, 0.0]
    contacts = [{"name": "c1", "link": "f1_tip", "point": c1}, {"name": "c2", "link": "f2_tip", "point": c2}]
    res = analyze(s1_grasp(model="hard_finger", contacts=contacts), coupling="free")
    line = np.subtract(c2, c1) / np.linalg.norm(np.subtract(c2, c1))  # object frame = world axes here
    assert res.metric("angular", line) == np.inf
    assert res.to_dict()["angular"]["max"] == "inf"
    assert abs(float(res.angular.extrema.max_axis @ line)) == pytest.approx(1.0, abs=1e-9)
    assert np.isfinite(res.metric("angular", [0.0, 0.0, 1.0]))
    axis = "[-0.8660, 0.5000, 0.0000]"  # the line's axis, canonical sign
    assert any(
        w.startswith(f"angular metric: unbounded along {axis} (the contacts do not constrain") for w in res.warnings
    )
    assert res.twist.free_dim == 1 and res.to_dict()["twist_unconstrained_dim"] == 1
    # pure rotation (the reference point held still) is free only about a line through the reference point
    grasp = s1_grasp(model="hard_finger", contacts=contacts)
    assert np.isfinite(analyze(grasp, coupling="pure").metric("angular", line))
    mid = list(np.add(c1, c2) / 2)  # object frame
    assert analyze(grasp, coupling="pure", reference_point=mid).metric("angular", line) == np.inf
    assert "6-D twist form: reachable subspace 6-D, unconstrained by the contacts 1-D (M = inf)" in analysis_report(res)
