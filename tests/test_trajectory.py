"""Known object trajectories (dexmanip.trajectory, dexmanip trajectory): against a closed-form oracle.

The oracle is written here from the paper's hand geometry alone (conftest: finger bases, link lengths): each
finger's 3R inverse kinematics in closed form for the fixed contact points as the ball moves (joint 1 about
the base z axis, joints 2 and 3 about parallel horizontal axes), the paper's finger Jacobians written by hand
(erratum E1 corrected) and the paper's metrics from them, M_v(p) = 1 / (p^T [sum_i (J_iCv J_iCv^T)^-1] p)
with J_iCv = J_iv + [r_i x] J_iw, and M_w(k) = 1 / sum_i |J_iw^+ k|^2 (k in every finger's range).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from conftest import (
    BASE_RADIUS,
    BASE_YAW,
    H_CENTRE,
    L1,
    L2,
    L3,
    MODELS,
    R_OBJECT,
    S1_AZIMUTHS,
    S1_CONTACTS_OBJECT,
    S1_FILE,
    S1_JOINTS,
    S2_FILE,
    analytic_angular_jacobian,
    analytic_linear_jacobian,
    analytic_tip_base,
    rot_z,
    skew,
    sphere_shape_distance,
    three_finger_shapes,
)

import dexmanip as dm
from dexmanip import ConfigurationError
from dexmanip.cli import cli
from dexmanip.trajectory import follow, straight_path, trajectory_problem
from dexmanip.trajectory.path import rotation_tangents, translation_tangents
from dexmanip.vocabulary import WaypointStatus

PUSH_X = MODELS / "trajectories" / "push_x.yaml"
TURN_Z = MODELS / "trajectories" / "turn_z.yaml"
CENTRE = np.array([0.0, 0.0, H_CENTRE])
#: The joint limits of the built-in hand's xacro, per finger joint [rad].
LIMITS = np.array([[-np.pi, np.pi], [-np.pi / 2, np.pi / 2], [-3 * np.pi / 4, 3 * np.pi / 4]])


# ---------------------------------------------------------------------- the oracle
def finger_base(i: int) -> tuple[np.ndarray, np.ndarray]:
    """Finger i's base: its origin (world, on the palm plane z = 0) and its yaw rotation."""
    a = S1_AZIMUTHS[i]
    return BASE_RADIUS * np.array([np.cos(a), np.sin(a), 0.0]), rot_z(BASE_YAW[i])


def finger_ik(i: int, p_world: np.ndarray, previous: np.ndarray) -> np.ndarray | None:
    """Closed-form IK of finger i's tip at p_world, on the branch of ``previous``; None outside its reach or limits.

    In the base frame: theta_1 = atan2(y, x) (rho > 0), zz = z - l1, cos theta_3 = (rho^2 + zz^2 - l2^2 - l3^2)
    / (2 l2 l3) with theta_3 of the sign of the previous one (the elbow), theta_2 = atan2(zz, rho) - atan2(l3 s3,
    l2 + l3 c3).
    """
    b, R = finger_base(i)
    x, y, z = R.T @ (p_world - b)
    t1 = np.arctan2(y, x)
    t1 += 2 * np.pi * np.round((previous[0] - t1) / (2 * np.pi))
    rho, zz = np.hypot(x, y), z - L1
    c3 = (rho**2 + zz**2 - L2**2 - L3**2) / (2 * L2 * L3)
    if abs(c3) > 1.0:
        return None
    t3 = np.sign(previous[2]) * np.arccos(c3)
    t2 = np.arctan2(zz, rho) - np.arctan2(L3 * np.sin(t3), L2 + L3 * np.cos(t3))
    theta = np.array([t1, t2, t3])
    if np.any(theta < LIMITS[:, 0]) or np.any(theta > LIMITS[:, 1]):
        return None
    np.testing.assert_allclose(R @ analytic_tip_base(theta) + b, p_world, atol=1e-12)  # the oracle's own check
    return theta


def oracle_path(
    positions: np.ndarray, rotations: np.ndarray, contacts: np.ndarray = S1_CONTACTS_OBJECT
) -> list[np.ndarray | None]:
    """Joints (3, 3) per waypoint from S1's branch, fingers by rows; None from the first waypoint out of reach."""
    previous = np.array([S1_JOINTS[f] for f in ("f1", "f2", "f3")])
    out: list[np.ndarray | None] = []
    for p, R in zip(positions, rotations, strict=True):
        rows = [finger_ik(i, p + R @ contacts[i], previous[i]) for i in range(3)]
        if any(r is None for r in rows):
            out.append(None)
            break
        previous = np.array(rows)
        out.append(previous)
    return out


def finger_jacobians(theta: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Linear and angular Jacobians (3, 3) of each fingertip, world axes, from the paper's closed forms."""
    Jv = [finger_base(i)[1] @ analytic_linear_jacobian(theta[i]) for i in range(3)]
    Jw = [analytic_angular_jacobian(theta[i], BASE_YAW[i]) for i in range(3)]
    return Jv, Jw


def object_jacobians(theta: np.ndarray, R: np.ndarray, contacts: np.ndarray = S1_CONTACTS_OBJECT) -> list[np.ndarray]:
    """J_iCv = J_iv + [r_i x] J_iw (3, 3) per finger, r_i = R c_i from the CoM to contact i (world axes)."""
    Jv, Jw = finger_jacobians(theta)
    return [Jv[i] + skew(R @ contacts[i]) @ Jw[i] for i in range(3)]


def oracle_velocity_matrix(
    theta: np.ndarray, p_com: np.ndarray, R: np.ndarray, contacts: np.ndarray = S1_CONTACTS_OBJECT
) -> np.ndarray:
    """J_Cv = sum_i (J_iCv J_iCv^T)^-1."""
    return sum(np.linalg.inv(A @ A.T) for A in object_jacobians(theta, R, contacts))


def oracle_M_v(
    theta: np.ndarray, p_com: np.ndarray, R: np.ndarray, p: np.ndarray, contacts: np.ndarray = S1_CONTACTS_OBJECT
) -> float:
    p = np.asarray(p, float) / np.linalg.norm(p)
    return float(1.0 / (p @ oracle_velocity_matrix(theta, p_com, R, contacts) @ p))


def oracle_conditioning(theta: np.ndarray, R: np.ndarray) -> float:
    """s_min / s_max of A = [J_1Cv; J_2Cv; J_3Cv] (block-diagonal over the fingers' joints): over every block."""
    s = np.concatenate([np.linalg.svd(A, compute_uv=False) for A in object_jacobians(theta, R)])
    return float(s.min() / s.max())


def oracle_M_w(theta: np.ndarray, k: np.ndarray) -> float:
    """M_w(k) = 1 / sum_i |J_iw^+ k|^2, each finger's minimum-norm joint speed for w = k (k in its range)."""
    _, Jw = finger_jacobians(theta)
    cost = 0.0
    for J in Jw:
        qd = np.linalg.pinv(J) @ k
        assert np.linalg.norm(J @ qd - k) < 1e-12  # k is in the finger's range (z always is)
        cost += float(qd @ qd)
    return 1.0 / cost


def oracle_deepest_in_ball(hand: dm.Hand, q: np.ndarray, centre: np.ndarray) -> float:
    """Smallest signed distance [m] of the hand's finger shapes to the ball (closed-form shapes of conftest)."""
    return min(sphere_shape_distance(s, centre, R_OBJECT) for s in three_finger_shapes(hand, q).values())


def run_json(args: list[str]) -> dict:
    res = CliRunner().invoke(cli, ["trajectory", *args, "--format", "json"], prog_name="dexmanip")
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


# ---------------------------------------------------------------------- the oracle's paths
def push_poses(n: int = 11, dx: float = 0.010) -> tuple[np.ndarray, np.ndarray]:
    s = np.linspace(0.0, 1.0, n)
    return CENTRE + s[:, None] * np.array([dx, 0.0, 0.0]), np.stack([np.eye(3)] * n)


def test_oracle_reproduces_s1():
    (theta,) = oracle_path(CENTRE[None], np.eye(3)[None])
    np.testing.assert_allclose(theta, [S1_JOINTS[f] for f in ("f1", "f2", "f3")], atol=1e-12)
    assert oracle_M_v(theta, CENTRE, np.eye(3), [1, 0, 0]) == pytest.approx(1.0576272513e-05, rel=1e-9)
    assert oracle_M_v(theta, CENTRE, np.eye(3), [0, 0, 1]) == pytest.approx(2.0080e-4, rel=1e-4)  # paper-notes E7


# ---------------------------------------------------------------------- straight path
def test_push_x_matches_the_oracle_and_stops_where_a_finger_enters_the_ball(tmp_path, three_finger):
    out = run_json([str(PUSH_X), "--out-dir", str(tmp_path / "out")])
    positions, rotations = push_poses()
    thetas = oracle_path(positions, rotations)
    assert len(thetas) == 11 and all(t is not None for t in thetas)  # the whole push is in the workspace
    # the oracle's collision check: the first waypoint where a finger shape is 0.2 mm inside the ball
    depths = [oracle_deepest_in_ball(three_finger, t.reshape(-1), p) for t, p in zip(thetas, positions, strict=True)]
    first_in = next(k for k, d in enumerate(depths) if d < -2e-4)
    assert first_in == 5 and out["completed"] is False
    assert out["first_failure"]["index"] == first_in and out["first_failure"]["status"] == "colliding"
    assert "inside the object" in out["first_failure"]["reason"]
    assert len(out["waypoints"]) == first_in + 1
    for w, theta, p, depth in zip(out["waypoints"], thetas, positions, depths, strict=False):
        np.testing.assert_allclose(w["position"], p, atol=1e-15)
        np.testing.assert_allclose(w["tangent"], [1.0, 0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(w["q"], theta.reshape(-1), atol=1e-8)
        assert w["M_tangent"] == pytest.approx(oracle_M_v(theta, p, np.eye(3), [1, 0, 0]), rel=1e-6)
        assert w["s"] == pytest.approx(0.001 * w["index"], abs=1e-15)
        assert w["deepest_collision_m"] <= depth + 1e-9  # finger-finger pairs count too
        margin = min(min(t - LIMITS[:, 0]) for t in theta)
        margin = min(margin, min(min(LIMITS[:, 1] - t) for t in theta))
        assert w["limit_margin_rad"] == pytest.approx(margin, abs=1e-8)
    assert [w["status"] for w in out["waypoints"]] == ["ok"] * first_in + ["colliding"]
    ms = [oracle_M_v(t, p, np.eye(3), [1, 0, 0]) for t, p in zip(thetas[:first_in], positions, strict=False)]
    assert out["min_M_tangent"] == pytest.approx(min(ms), rel=1e-6)
    saved = json.loads((tmp_path / "out" / "trajectory.json").read_text())
    assert saved["waypoints"] == out["waypoints"] and saved["min_M_tangent"] == out["min_M_tangent"]
    assert (tmp_path / "out" / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_push_x_past_the_collision_check_matches_the_oracle_at_every_waypoint():
    result = dm.trajectory(PUSH_X, penetration_tolerance=1.0)  # the kinematics alone: fingers may enter the ball
    positions, rotations = push_poses()
    thetas = oracle_path(positions, rotations)
    assert result.completed and len(result.waypoints) == 11
    expected = np.array([oracle_M_v(t, p, np.eye(3), [1, 0, 0]) for t, p in zip(thetas, positions, strict=True)])
    np.testing.assert_allclose(result.M_tangent, expected, rtol=1e-6)
    assert result.min_index == int(np.argmin(expected)) == 6
    assert expected[0] / expected.min() > 50  # M_v(+x) falls 71x by 6 mm, then recovers
    # every metric of each waypoint's analysis, not only along the tangent
    for w, t, p in zip(result.waypoints, thetas, positions, strict=True):
        assert w.analysis is not None
        np.testing.assert_allclose(w.analysis.J_Cv, oracle_velocity_matrix(t, p, np.eye(3)), rtol=1e-7, atol=1e-3)


def test_push_x_force_metric_matches_the_oracle(tmp_path):
    out = run_json([str(PUSH_X), "--metric", "force", "--out-dir", str(tmp_path / "out"), "--no-plot"])
    positions, rotations = push_poses()
    thetas = oracle_path(positions, rotations)
    assert out["metric"] == "force" and out["metric_units"] == "m^-2"
    for w, t in zip(out["waypoints"], thetas, strict=False):
        Jv, _ = finger_jacobians(t)
        J_Cf = np.linalg.inv(sum(np.linalg.inv(J @ J.T) for J in Jv))  # M_f(p) = 1 / (p^T J_Cf p), G_if = I
        assert w["M_tangent"] == pytest.approx(1.0 / J_Cf[0, 0], rel=1e-6)


def test_a_finer_push_finds_the_dip_the_coarse_one_steps_over():
    fine = dm.trajectory(PUSH_X, penetration_tolerance=1.0, path={"to": [0.01, 0.0, H_CENTRE], "samples": 101})
    positions, rotations = push_poses(101)
    thetas = oracle_path(positions, rotations)
    expected = np.array([oracle_M_v(t, p, np.eye(3), [1, 0, 0]) for t, p in zip(thetas, positions, strict=True)])
    np.testing.assert_allclose(fine.M_tangent, expected, rtol=1e-6)
    assert fine.min_index == 56 and fine.min_M_tangent == pytest.approx(expected[56], rel=1e-6)
    assert fine.min_M_tangent < 1e-9  # 10^4 below S1's 1.06e-5 m^2 at 5.6 mm


def test_singular_postures_stop_the_run_where_the_oracle_says():
    result = dm.trajectory(PUSH_X, penetration_tolerance=1.0, singular_rtol=0.02)
    positions, rotations = push_poses()
    thetas = oracle_path(positions, rotations)
    cond = [oracle_conditioning(t, np.eye(3)) for t in thetas]
    first = next(k for k, c in enumerate(cond) if c < 0.02)
    assert first == 5
    fail = result.first_failure
    assert fail is not None and fail.index == first and fail.status is WaypointStatus.SINGULAR
    assert f"s_min / s_max = {cond[first]:.2e}" in fail.reason
    for w, c in zip(result.waypoints, cond, strict=False):
        assert w.conditioning == pytest.approx(c, rel=1e-6)


def test_fixed_contacts_keep_the_quality_and_two_contacts_are_no_force_closure():
    full = dm.trajectory(PUSH_X, penetration_tolerance=1.0)
    eps = [w.epsilon for w in full.waypoints]
    assert eps == pytest.approx([eps[0]] * 11, abs=1e-12)  # the contacts do not move on the ball
    base = dm.load_grasp(S1_FILE)
    pair = dataclasses.replace(base, contacts=base.contacts[:2])
    # two contacts are in force closure only if the chord between them lies in both friction cones: here the
    # chord c1 -> c2 is 30 deg off c1's inward normal, beyond atan(0.5) = 26.6 deg
    chord = (S1_CONTACTS_OBJECT[1] - S1_CONTACTS_OBJECT[0]) / np.linalg.norm(
        S1_CONTACTS_OBJECT[1] - S1_CONTACTS_OBJECT[0]
    )
    angle = np.degrees(np.arccos(chord @ np.array([1.0, 0.0, 0.0])))
    assert angle == pytest.approx(30.0) and angle > np.degrees(np.arctan(0.5))
    positions, rotations = push_poses(3, 0.002)
    held = follow(trajectory_problem(pair, positions, rotations, penetration_tolerance=1.0))
    fail = held.first_failure
    assert fail is not None and fail.index == 0 and fail.status is WaypointStatus.NO_FORCE_CLOSURE
    assert "force closure lost" in fail.reason and held.min_M_tangent is None
    free = follow(
        trajectory_problem(pair, positions, rotations, penetration_tolerance=1.0, require_force_closure=False)
    )
    assert free.completed


def test_base_override_follows_s2_as_the_oracle_says(tmp_path, three_finger):
    r = R_OBJECT
    s2 = np.array([rot_z(a) @ np.array([r * np.cos(np.pi / 6), 0.0, r / 2]) for a in S1_AZIMUTHS])
    positions, rotations = push_poses()
    thetas = oracle_path(positions, rotations, s2)
    # S2's own posture has every link 3 inside the ball (paper-notes): the command stops at once, and says so
    out = run_json([str(PUSH_X), "--base", str(S2_FILE), "--out-dir", str(tmp_path / "out"), "--no-plot"])
    assert out["base"] == "paper_s2" and out["first_failure"]["index"] == 0
    assert out["first_failure"]["status"] == "colliding"
    depth = oracle_deepest_in_ball(three_finger, thetas[0].reshape(-1), positions[0])
    assert depth < -2e-4 and out["waypoints"][0]["deepest_collision_m"] == pytest.approx(depth, abs=1e-6)
    # the kinematics alone, no force closure asked (S2 has none): every waypoint against the oracle
    result = dm.trajectory(PUSH_X, base=str(S2_FILE), penetration_tolerance=1.0, stability="none")
    assert result.completed
    for w, t, p in zip(result.waypoints, thetas, positions, strict=True):
        np.testing.assert_allclose(w.q, t.reshape(-1), atol=1e-8)
        assert w.M_tangent == pytest.approx(oracle_M_v(t, p, np.eye(3), [1, 0, 0], s2), rel=1e-6)


# ---------------------------------------------------------------------- rotation
def test_turn_about_z_matches_the_oracle(tmp_path):
    out = run_json([str(TURN_Z), "--out-dir", str(tmp_path / "out"), "--no-plot"])
    result = dm.trajectory(TURN_Z)
    n = 11
    angles = np.linspace(0.0, 0.3, n)
    rotations = np.stack([rot_z(a) for a in angles])
    positions = np.repeat(CENTRE[None], n, axis=0)
    thetas = oracle_path(positions, rotations)
    assert out["completed"] is True and out["metric"] == "angular" and out["s_units"] == "rad"
    for w, wr, theta, a, R in zip(out["waypoints"], result.waypoints, thetas, angles, rotations, strict=True):
        np.testing.assert_allclose(w["tangent"], [0.0, 0.0, 1.0], atol=1e-12)
        assert w["s"] == pytest.approx(a, abs=1e-12)
        np.testing.assert_allclose(w["q"], theta.reshape(-1), atol=1e-8)
        assert w["M_tangent"] == pytest.approx(oracle_M_w(theta, np.array([0.0, 0.0, 1.0])), rel=1e-6)
        for d in np.eye(3):  # M_v of the turned grasp: the postures change as the contacts go round
            assert wr.analysis.metric("velocity", d) == pytest.approx(oracle_M_v(theta, CENTRE, R, d), rel=1e-6)
    assert np.abs(thetas[-1] - thetas[0]).max() > 0.3  # the fingers' postures change as the ball turns
    assert out["min_M_tangent"] == pytest.approx(1.0 / 3.0, rel=1e-12)


# ---------------------------------------------------------------------- leaving the workspace
def test_a_lift_out_of_reach_stops_at_the_oracles_first_unreachable_waypoint(tmp_path, three_finger):
    n = 21  # 1 mm steps up to 20 mm
    data = {"base": str(S1_FILE), "path": {"to": [0.0, 0.0, float(H_CENTRE) + 0.020], "samples": n}}
    lift = write_yaml(tmp_path / "lift.yaml", data)
    positions = CENTRE + np.linspace(0.0, 0.020, n)[:, None] * np.array([0.0, 0.0, 1.0])
    thetas = oracle_path(positions, np.stack([np.eye(3)] * n))
    k_out = len(thetas) - 1
    assert thetas[-1] is None and k_out == 16  # l2 + l3 = 50 mm from joint 2 is passed between 15 and 16 mm
    # the kinematics alone (fingers may enter the ball, joints may move 1 rad a step): the first unreachable one
    res = dm.trajectory(lift, penetration_tolerance=1.0, max_joint_step=1.0)
    fail = res.first_failure
    assert fail is not None and fail.index == k_out and fail.status is WaypointStatus.UNREACHABLE
    assert "outside the finger's workspace" in fail.reason and "mm from its point of the object" in fail.reason
    for w, t, p in zip(res.waypoints[:k_out], thetas, positions, strict=False):
        assert w.M_tangent == pytest.approx(oracle_M_v(t, p, np.eye(3), [0, 0, 1]), rel=1e-6)
    # at the default bound (0.25 rad) the straightening elbow stops it one waypoint earlier, as the oracle says
    steps = [np.abs(thetas[k] - thetas[k - 1]).max() for k in range(1, k_out)]
    k_jump = 1 + next(k for k, d in enumerate(steps) if d > 0.25)
    assert k_jump == 15
    fail = dm.trajectory(lift, penetration_tolerance=1.0).first_failure
    assert fail is not None and fail.index == k_jump and fail.status is WaypointStatus.JOINT_JUMP
    assert f"moves {steps[k_jump - 1]:.4f} rad from waypoint 14 (bound 0.25 rad)" in fail.reason
    # with the default checks the run stops earlier, and says where a finger enters the ball
    out = run_json([str(lift), "--out-dir", str(tmp_path / "out"), "--no-plot"])
    depths = [
        oracle_deepest_in_ball(three_finger, t.reshape(-1), p) for t, p in zip(thetas[:k_out], positions, strict=False)
    ]
    first_in = next(k for k, d in enumerate(depths) if d < -2e-4)
    assert out["first_failure"]["index"] == first_in < k_out
    assert out["first_failure"]["status"] == "colliding"


def test_a_lowered_ball_stops_where_the_oracles_elbow_passes_its_limit(tmp_path):
    n = 26  # 1 mm steps down to 25 mm
    data = {"base": str(S1_FILE), "path": {"to": [0.0, 0.0, float(H_CENTRE) - 0.025], "samples": n}}
    lower = write_yaml(tmp_path / "lower.yaml", {**data, "penetration_tolerance": 1.0})
    positions = CENTRE - np.linspace(0.0, 0.025, n)[:, None] * np.array([0.0, 0.0, 1.0])
    thetas = oracle_path(positions, np.stack([np.eye(3)] * n))
    k_limit = len(thetas) - 1
    # why the oracle stops there: the tip is within reach, but the elbow would pass 3 pi / 4
    b, R = finger_base(2)
    x, y, z = R.T @ (positions[k_limit] + S1_CONTACTS_OBJECT[2] - b)
    c3 = (x**2 + y**2 + (z - L1) ** 2 - L2**2 - L3**2) / (2 * L2 * L3)
    assert k_limit == 19 and abs(c3) < 1.0 and np.arccos(c3) > 3 * np.pi / 4 > thetas[-2][2, 2]
    res = dm.trajectory(lower)
    fail = res.first_failure
    assert fail is not None and fail.index == k_limit and fail.status is WaypointStatus.JOINT_LIMIT
    assert "joint3 is held at its upper limit 2.3562 rad" in fail.reason and fail.q is None
    margin = min(3 * np.pi / 4 - thetas[k_limit - 1][:, 2])
    assert res.waypoints[k_limit - 1].limit_margin == pytest.approx(margin, abs=1e-8)


def test_a_joint_jump_is_a_failure_not_a_silent_flip(tmp_path):
    far = write_yaml(
        tmp_path / "jump.yaml",
        {
            "base": str(S1_FILE),
            "max_joint_step": 0.05,
            "waypoints": [{"position": CENTRE.tolist()}, {"position": (CENTRE + np.array([0.004, 0.0, 0.0])).tolist()}],
            "penetration_tolerance": 1.0,
        },
    )
    out = run_json([str(far), "--out-dir", str(tmp_path / "out"), "--no-plot"])
    (before, after) = oracle_path(np.array([CENTRE, CENTRE + np.array([0.004, 0.0, 0.0])]), np.stack([np.eye(3)] * 2))
    step = np.abs(after - before).reshape(-1)
    assert step.max() > 0.05
    fail = out["first_failure"]
    assert fail["index"] == 1 and fail["status"] == "joint_jump"
    names = [f"f{i}_joint{j}" for i in (1, 2, 3) for j in (1, 2, 3)]
    assert f"joint {names[int(np.argmax(step))]} moves {step.max():.4f} rad from waypoint 0" in fail["reason"]


# ---------------------------------------------------------------------- the path's maths
def test_central_tangents_of_a_uniformly_sampled_circle_are_the_circles_tangents():
    a = np.linspace(0.0, 1.2, 9)
    P = np.stack([0.03 * np.cos(a), 0.03 * np.sin(a), 0.01 * np.ones_like(a)], axis=1)
    t = translation_tangents(P)
    exact = np.stack([-np.sin(a), np.cos(a), np.zeros_like(a)], axis=1)
    np.testing.assert_allclose(t[1:-1], exact[1:-1], atol=1e-12)  # a chord p_{k+1} - p_{k-1} is parallel to it
    np.testing.assert_allclose(t[0], (P[1] - P[0]) / np.linalg.norm(P[1] - P[0]), atol=1e-15)
    R = np.stack([rot_z(x) @ dm.GraspedObject.rotation_from_rpy(np.array([0.3, 0.0, 0.0])) for x in a])
    np.testing.assert_allclose(rotation_tangents(R), np.tile([0.0, 0.0, 1.0], (9, 1)), atol=1e-12)


def test_straight_path_turns_about_one_axis():
    R1 = dm.GraspedObject.rotation_from_rpy(np.array([0.2, -0.1, 0.4]))
    P, R = straight_path(np.zeros(3), np.eye(3), np.array([0.0, 0.01, 0.0]), R1, 5)
    np.testing.assert_allclose(P[2], [0.0, 0.005, 0.0], atol=1e-15)
    np.testing.assert_allclose(R[-1], R1, atol=1e-15)
    steps = [R[k + 1] @ R[k].T for k in range(4)]
    for s in steps[1:]:
        np.testing.assert_allclose(s, steps[0], atol=1e-12)  # equal steps about one fixed axis
    np.testing.assert_allclose(R[2] @ R[2].T, np.eye(3), atol=1e-12)


def test_a_pure_rotation_needs_the_angular_metric():
    base = dm.load_grasp(S1_FILE)
    P = np.repeat(CENTRE[None], 3, axis=0)
    R = np.stack([rot_z(a) for a in (0.0, 0.1, 0.2)])
    with pytest.raises(ConfigurationError, match=r"does not move around waypoint 0.*metric: angular"):
        trajectory_problem(base, P, R, metric="velocity")
    assert trajectory_problem(base, P, R).metric == "angular"  # the default for a pure rotation
    with pytest.raises(ConfigurationError, match="at least 2 waypoints"):
        trajectory_problem(base, P[:1])


# ---------------------------------------------------------------------- bad files
BASE = {"base": str(S1_FILE)}
TWO = [{"position": CENTRE.tolist()}, {"position": (CENTRE + np.array([0.001, 0.0, 0.0])).tolist()}]


@pytest.mark.parametrize(
    ("data", "field", "words"),
    [
        ({"waypoints": TWO}, "base", "required field is missing"),
        ({**BASE, "waypoints": TWO[:1]}, "waypoints", "at least 2"),
        (
            {**BASE, "waypoints": [TWO[0], {"position": [0.0, float("nan"), 0.05]}]},
            "waypoints[1].position[1]",
            "finite",
        ),
        ({**BASE, "path": {"to": [0.0, 0.0, float("inf")], "samples": 3}}, "path.to[2]", "finite"),
        ({**BASE, "metric": "speed", "waypoints": TWO}, "metric", "velocity"),
        ({**BASE, "waypoints": TWO, "path": {"samples": 3}}, "path", "not both"),
        ({**BASE}, "waypoints", "required field is missing"),
        ({**BASE, "path": {"to": [0.01, 0.0, 0.05], "samples": 1}}, "path.samples", "integer >= 2"),
        ({**BASE, "waypoints": TWO, "max_joint_step": -1}, "max_joint_step", "positive angle"),
        ({**BASE, "waypoints": TWO, "metric": "angular"}, "waypoints", "does not turn"),
    ],
)
def test_bad_files_are_one_line_naming_the_field(tmp_path, data, field, words):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    res = CliRunner().invoke(cli, ["trajectory", str(path), "--out-dir", str(tmp_path / "out")], prog_name="dexmanip")
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("dexmanip: error: ") and f"field '{field}': " in lines[0] and words in lines[0], lines[0]
    assert not (tmp_path / "out").exists()


def test_waypoint_statuses_are_vocabulary():
    assert WaypointStatus.choices() == [
        "ok",
        "unreachable",
        "joint_limit",
        "joint_jump",
        "colliding",
        "no_force_closure",
        "singular",
    ]
    assert all(len(s.description) > 10 for s in WaypointStatus)


def test_a_trajectory_file_given_to_analyze_names_the_command_that_reads_it():
    res = CliRunner().invoke(cli, ["analyze", str(PUSH_X)], prog_name="dexmanip")
    assert res.exit_code == 2
    assert "this is a trajectory file" in res.stderr and f"`dexmanip trajectory {PUSH_X}`" in res.stderr


def test_the_plot_draws_M_along_the_path_and_marks_the_failure():
    from dexmanip.viz.trajectory_plot import plot_trajectory

    result = dm.trajectory(PUSH_X)
    info = plot_trajectory(result, dpi=60)
    assert info.png[:8] == b"\x89PNG\r\n\x1a\n" and info.s_scale == 1e3
    assert info.failure_x == pytest.approx(5.0)  # waypoint 5, 5 mm along
    (line,) = info.axes[0].get_lines()[:1]
    np.testing.assert_allclose(line.get_xdata(), np.arange(6.0))
    np.testing.assert_allclose(line.get_ydata(), [w.M_tangent for w in result.waypoints])
    assert info.axes[0].get_yscale() == "log" and info.axes[2].get_xlim()[1] > 10.0  # the whole 10 mm path


def test_the_waypoint_budget_is_the_callers():
    res = CliRunner().invoke(cli, ["trajectory", str(PUSH_X), "--max-waypoints", "5"], prog_name="dexmanip")
    assert res.exit_code == 2
    assert "field 'path.samples': 11 waypoints exceed the budget of 5; raise --max-waypoints" in res.stderr
