"""Problem 2 along a known object path (``trajectory:`` in an optimisation file) and the workpiece's placement.

Every number the optimiser writes is recomputed independently from the written ``best.yaml`` with the
closed-form oracle of ``tests/test_trajectory.py`` (each finger's 3R inverse kinematics for the contacts fixed
on the ball, the paper's finger Jacobians, the closed-form collision shapes of conftest), and by running
``dexmanip trajectory`` on the written ``best_trajectory.yaml``.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from conftest import MODELS, S1_JOINTS
from test_trajectory import CENTRE, finger_ik, object_jacobians, oracle_deepest_in_ball, oracle_M_v, push_poses

from dexmanip.cli import cli
from dexmanip.errors import GraspSpecError
from dexmanip.io.files import load_grasp
from dexmanip.io.optimizations import load_optimization
from dexmanip.objects import GraspedObject
from dexmanip.studies.optimize.path import judge
from dexmanip.vocabulary import Metric, WaypointStatus

OPT = MODELS / "optimizations"
S1 = MODELS / "grasps" / "paper_s1.yaml"
TRAJ = OPT / "three_finger_push_x_trajectory.yaml"
#: Small search settings for the tests (the shipped file searches more).
SMALL = {"starts": 1, "samples_per_contact": 32, "manifold_samples": 48, "max_iterations": 60}
#: The optimiser's distance slack [m] on top of penetration_tolerance (0 in the default constraints).
SLACK = 1e-6
#: Poses per segment the optimiser's judge follows (the default ``refine``).
REFINE = 4
#: The tests' push: +x 3 mm in 4 waypoints, 1 mm apart (S1 follows it; over 10 mm no start the small search
#: finds does: see test_the_10_mm_push_defeats_the_single_instant_optimum).
DX, WAYPOINTS = 0.003, 4
N_JUDGED = (WAYPOINTS - 1) * REFINE + 1


def run(args: list[str], code: int = 0) -> str:
    res = CliRunner().invoke(cli, args, prog_name="dexmanip")
    assert res.exit_code == code, res.output
    return res.output


def small_file(tmp_path: Path, source: Path = TRAJ, **extra: object) -> Path:
    """The shipped file with the small settings and the 3 mm push."""
    data = yaml.safe_load(source.read_text())
    data.update(SMALL)
    data["trajectory"]["path"] = {"to": [DX, 0.0, float(CENTRE[2])], "samples": WAYPOINTS}
    data.update(extra)
    data["base"] = str(S1)
    path = tmp_path / source.name
    path.write_text(yaml.safe_dump(data))
    return path


def oracle_signs(grasp_file: Path, path: list[tuple[np.ndarray, float, float]], rotations: np.ndarray) -> np.ndarray:
    """sign det J_iCv (the paper's closed forms) per pose and finger, (n, 3): a change is a singularity crossed."""
    contacts = np.stack([np.asarray(c.p_object, float) for c in load_grasp(grasp_file).contacts])
    rows = [
        [np.sign(np.linalg.det(A)) for A in object_jacobians(t, R, contacts)]
        for (t, _, _), R in zip(path, rotations[: len(path)], strict=True)
    ]
    return np.array(rows)


def oracle_follow(
    grasp_file: Path, positions: np.ndarray, rotations: np.ndarray
) -> list[tuple[np.ndarray, float, float]]:
    """(joints (3, 3), M_v along +x, deepest finger-object distance [m]) per waypoint, from the grasp file alone.

    The contacts' object-frame points and the joints are read from the file; each finger's posture follows by
    closed-form IK on the file's branch; stops at the first waypoint out of reach.
    """
    grasp = load_grasp(grasp_file)
    assert [c.link for c in grasp.contacts] == ["f1_tip", "f2_tip", "f3_tip"]
    contacts = np.stack([np.asarray(c.p_object, float) for c in grasp.contacts])
    assert grasp.q is not None
    previous = np.asarray(grasp.q, float).reshape(3, 3)
    tangent = positions[-1] - positions[0]
    out = []
    for p, R in zip(positions, rotations, strict=True):
        rows = [finger_ik(i, p + R @ contacts[i], previous[i]) for i in range(3)]
        if any(r is None for r in rows):
            break
        previous = np.array(rows)
        depth = oracle_deepest_in_ball(grasp.hand, previous.reshape(-1), p)
        out.append((previous, oracle_M_v(previous, p, R, tangent, contacts), depth))
    return out


@pytest.fixture(scope="module")
def push(tmp_path_factory):
    """The +x 3 mm trajectory optimisation (small settings), written by the command line."""
    tmp = tmp_path_factory.mktemp("trajopt")
    out = tmp / "out"
    run(["optimize", str(small_file(tmp)), "--out-dir", str(out), "--no-progress"])
    return out, json.loads((out / "result.json").read_text())


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    """The single-instant +x optimum of the shipped three_finger_push_x.yaml."""
    out = tmp_path_factory.mktemp("single") / "out"
    run(["optimize", str(OPT / "three_finger_push_x.yaml"), "--out-dir", str(out), "--no-progress"])
    return out


def test_the_trajectory_optimum_follows_the_whole_path_as_the_oracle_says(push):
    out, result = push
    # the judge's path: 4 steps per millimetre, waypoint k at pose 4 k
    positions, rotations = push_poses(n=N_JUDGED, dx=DX)
    path = oracle_follow(out / "best.yaml", positions, rotations)
    assert len(path) == N_JUDGED  # every pose in reach, from best.yaml's own branch
    best = result["trajectory"]["best"]
    assert best["completed"] and best["first_failure"] is None and result["feasible"]
    assert best["judged_poses"] == N_JUDGED
    expected = np.array([m for _, m, _ in path])
    np.testing.assert_allclose(best["values"], expected[::REFINE], rtol=1e-6)  # at the 4 waypoints
    assert result["value"] == pytest.approx(expected.min(), rel=1e-6)  # the bottleneck, between waypoints too
    assert best["min_judged_index"] == int(np.argmin(expected))
    assert result["values"] == best["values"]
    # no finger shape inside the ball at any waypoint (the default constraints: tolerance 0, + 1e-6 m slack)
    assert min(d for _, _, d in path) >= -SLACK - 1e-9
    # and no finger passes a singularity of its J_iCv (where M_v would fall to 0 between two poses)
    signs = oracle_signs(out / "best.yaml", path, rotations)
    assert np.all(signs == signs[0])
    # consecutive postures within the joint step bound (no branch jump)
    steps = [np.abs(b[0] - a[0]).max() for a, b in itertools.pairwise(path)]
    assert max(steps) <= 0.25


def test_best_trajectory_yaml_reruns_the_path_with_dexmanip_trajectory(push):
    out, result = push
    text = run(["trajectory", str(out / "best_trajectory.yaml"), "--out-dir", str(out / "rerun"), "--no-plot"])
    rerun = json.loads((out / "rerun" / "trajectory.json").read_text())
    assert rerun["completed"] and f"{N_JUDGED} of {N_JUDGED} waypoints ok" in text
    m = [w["M_tangent"] for w in rerun["waypoints"]]
    np.testing.assert_allclose(m[::REFINE], result["trajectory"]["best"]["values"])
    assert rerun["min_M_tangent"] == pytest.approx(result["value"])
    assert rerun["settings"]["penetration_tolerance_m"] == pytest.approx(SLACK)


def test_the_base_grasp_is_judged_where_the_oracle_stops_it(push):
    _, result = push
    fine = push_poses(n=N_JUDGED, dx=DX)
    oracle = oracle_follow(S1, *fine)  # S1 follows the 3 mm push: its bottleneck is at the end
    assert result["trajectory"]["base"]["completed"]
    assert result["base_value"] == pytest.approx(min(m for _, m, _ in oracle), rel=1e-6)
    assert result["value"] >= result["base_value"]  # the base grasp is a start: the optimum is at least it
    # over 10 mm S1 stops where the oracle's finger shape first enters the ball (between waypoints 3 and 4)
    task = load_optimization(TRAJ).trajectory
    assert task is not None
    trajectory = task.trajectory(load_grasp(S1), Metric.VELOCITY, penetration_tolerance=0.0, force_closure=True)
    outcome = judge(trajectory, load_grasp(S1), "min", np.zeros(6), REFINE)
    positions, rotations = push_poses(n=10 * REFINE + 1)
    oracle = oracle_follow(S1, positions, rotations)
    first_in = next(j for j, (_, _, d) in enumerate(oracle) if d < -SLACK)  # a judged pose
    assert outcome.failure is not None
    k, status, why = outcome.failure
    assert k == -(-first_in // REFINE) == 4 and status is WaypointStatus.COLLIDING and "of the way from" in why
    ms = [m for _, m, _ in oracle[:first_in]]
    np.testing.assert_allclose(outcome.values[:k], ms[::REFINE][:k], rtol=1e-6)
    assert np.all(np.isnan(outcome.values[k:])) and outcome.value == pytest.approx(min(ms), rel=1e-6)


def test_the_10_mm_push_defeats_the_single_instant_optimum(single):
    """The single-instant +x optimum enters the ball within the first millimetre of the 10 mm push.

    Recomputed from its best.yaml by the oracle. Its kinematic path (the collision check off) reads M_v(+x)
    1.24e-5 m^2 at 2 mm (the issue's figure), but two of its fingers pass a singularity of J_iCv just after:
    M_v(+x) is 0 between 2 and 3 mm, and the judge calls that path ``singular``.
    """
    positions, rotations = push_poses()
    one = oracle_follow(single / "best.yaml", positions, rotations)
    assert len(one) == 11
    m_one = np.array([m for _, m, _ in one])
    assert m_one[0] == pytest.approx(3.1371e-4, rel=1e-3)  # README: the default +x optimum
    assert m_one.min() == pytest.approx(1.2365e-5, rel=1e-3) and int(np.argmin(m_one)) == 2
    first_in = next(k for k, (_, _, d) in enumerate(one) if d < -SLACK)
    assert first_in == 1  # it sits on the collision limit: the push stops at once
    # and, the collision check off, fingers f2 and f3 pass a singularity of J_iCv between 2 and 3 mm: the dip
    # 1.24e-5 is where the sampling lands, M_v(+x) is 0 between the two waypoints
    signs = oracle_signs(single / "best.yaml", one, rotations)
    flips = np.flatnonzero(np.any(signs != signs[0], axis=1))
    assert flips[0] == 3 and set(np.flatnonzero(signs[3] != signs[0])) == {1, 2}
    # the optimiser's judge says so too (the collision at 0.25 mm first)
    task = load_optimization(TRAJ).trajectory
    assert task is not None
    grasp = load_grasp(single / "best.yaml")
    trajectory = task.trajectory(grasp, Metric.VELOCITY, penetration_tolerance=0.0, force_closure=True)
    outcome = judge(trajectory, grasp, "min", np.zeros(6), REFINE)
    assert outcome.failure is not None and outcome.failure[:2] == (1, WaypointStatus.COLLIDING)
    relaxed = task.trajectory(grasp, Metric.VELOCITY, penetration_tolerance=1.0, force_closure=True)
    outcome = judge(relaxed, grasp, "min", np.zeros(6), REFINE)
    assert outcome.failure is not None and outcome.failure[:2] == (3, WaypointStatus.SINGULAR)


def test_placement_is_at_least_the_fixed_placement_and_the_oracle_agrees(tmp_path, push):
    _, fixed = push
    source = OPT / "three_finger_push_x_trajectory_placement.yaml"
    path = small_file(tmp_path, source, placement={"translation": [[-0.003, 0.003], [0, 0], [0, 0]]})
    out = tmp_path / "out"
    run(["optimize", str(path), "--out-dir", str(out), "--no-progress"])
    result = json.loads((out / "result.json").read_text())
    assert result["value"] >= fixed["value"]  # x = 0 starts the search, a move is kept only when better
    found = result["trajectory"]["best"]["placement"]
    t, rpy = np.array(found["translation_m"]), np.radians(found["rotation_rpy_deg"])
    assert -0.003 <= t[0] <= 0.003 and t[1] == t[2] == 0.0 and np.all(rpy == 0.0)
    # the placed path, independently: p_k' = p_0 + t + R (p_k - p_0), R_k' = R R_k (4 poses per millimetre)
    positions, rotations = push_poses(n=N_JUDGED, dx=DX)
    R = GraspedObject.rotation_from_rpy(rpy)
    placed = positions[0] + t + (positions - positions[0]) @ R.T
    grasp = load_grasp(out / "best.yaml")
    np.testing.assert_allclose(grasp.obj.position, placed[0], atol=1e-12)
    oracle = oracle_follow(out / "best.yaml", placed, R @ rotations)
    assert len(oracle) == N_JUDGED and min(d for _, _, d in oracle) >= -SLACK - 1e-9
    signs = oracle_signs(out / "best.yaml", oracle, R @ rotations)
    assert np.all(signs == signs[0])
    assert result["value"] == pytest.approx(min(m for _, m, _ in oracle), rel=1e-6)


def test_work_budget_counts_waypoints(tmp_path):
    many = small_file(tmp_path, trajectory={"path": {"to": [0.01, 0.0, float(CENTRE[2])], "samples": 1000}})
    with pytest.raises(GraspSpecError) as err:
        load_optimization(many)
    assert err.value.field == "trajectory" and "1000 waypoints" in str(err.value) and "--max-work" in str(err.value)
    # the same run with one waypoint's work is within the budget: the waypoints are the culprit
    assert load_optimization(many, max_work=10**9).trajectory is not None
    msg = run(["optimize", str(many), "--out-dir", str(tmp_path / "o")], code=2)
    assert "trajectory" in msg and "--max-work" in msg and msg.count("\n") <= 2


def _bad(tmp_path: Path, body: dict) -> Path:
    data = {"base": str(S1), "trajectory": {"path": {"to": [0.01, 0.0, float(CENTRE[2])], "samples": 11}}}
    data.update(body)
    data = {k: v for k, v in data.items() if v is not None}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("body", "field", "words"),
    [
        ({"task_direction": [1, 0, 0]}, "trajectory", "not both"),
        ({"task_directions": [[1, 0, 0]]}, "trajectory", "not both"),
        ({"trajectory": {"path": {"samples": 11}, "waypoints": [{"position": [0, 0, 0.05]}] * 2}}, "trajectory", "one"),
        ({"trajectory": {}}, "trajectory", "exactly one of waypoints"),
        ({"trajectory": {"path": {"to": [0.01, 0, 0.05], "samples": 1}}}, "trajectory.path.samples", ">= 2"),
        ({"trajectory": {"path": {"samples": 11}}}, "trajectory.path", "does not move"),
        (
            {"trajectory": {"path": {"to": [0.01, 0, 0.05], "samples": 11}, "max_joint_step": 0}},
            "trajectory.max_joint_step",
            "positive",
        ),
        (
            {"trajectory": None, "task_direction": [1, 0, 0], "trajectory_objective": "min"},
            "trajectory_objective",
            "only with",
        ),
        ({"trajectory_objective": "max"}, "trajectory_objective", "min or mean"),
        (
            {"trajectory": {"path": {"to": [0.01, 0, 0.05], "samples": 11}, "refine": 0}},
            "trajectory.refine",
            "1 to 100",
        ),
        ({"metric": "angular"}, "metric", "velocity or force"),
        (
            {"placement": {"translation": [[0.002, -0.002], [0, 0], [0, 0]]}},
            "placement.translation[0]",
            "lo 0.002 > hi",
        ),
        ({"placement": {"rotation_deg": [[0, 0], [0, 0], [10, -10]]}}, "placement.rotation_deg[2]", "empty bounds"),
        ({"placement": {"translation": [[0, float("inf")], [0, 0], [0, 0]]}}, "placement.translation[0][1]", "finite"),
        ({"placement": {"translation": [[0, float("nan")], [0, 0], [0, 0]]}}, "placement.translation[0][1]", "finite"),
        ({"placement": {"translation": [[-0.001, 0.001]]}}, "placement.translation", "3"),
        ({"placement": {"translation": [[0, 0], [0, 0], [0, 0]]}}, "placement", "nothing to search"),
        ({"placement": {"shift": [[0, 1]] * 3}}, "placement.shift", "unknown key"),
        (
            {"trajectory": None, "task_direction": [1, 0, 0], "placement": {"translation": [[0, 0.001]] * 3}},
            "placement",
            "needs trajectory",
        ),
    ],
)
def test_bad_trajectory_and_placement_fields_are_one_line_errors(tmp_path, body, field, words):
    path = _bad(tmp_path, body)
    with pytest.raises(GraspSpecError) as err:
        load_optimization(path)
    msg = str(err.value)
    assert "\n" not in msg and err.value.field == field, msg
    assert words in msg, msg
    out = run(["optimize", str(path), "--out-dir", str(tmp_path / "o")], code=2)
    assert field.split("[")[0] in out and out.strip().count("\n") == 0, out


def test_too_many_waypoints_for_the_waypoint_budget(tmp_path):
    path = _bad(tmp_path, {"trajectory": {"waypoints": [{"position": [0.001 * k, 0, 0.05]} for k in range(6)]}})
    with pytest.raises(GraspSpecError) as err:
        load_optimization(path, max_waypoints=5)
    assert err.value.field == "trajectory.waypoints" and "budget of 5" in str(err.value)


def test_the_shipped_trajectory_files_load_as_documented():
    push = load_optimization(TRAJ)
    assert push.trajectory is not None and len(push.trajectory) == 11 and push.trajectory.objective == "min"
    np.testing.assert_allclose(push.directions, np.tile([1.0, 0.0, 0.0], (11, 1)), atol=1e-12)
    np.testing.assert_allclose(np.diff(push.trajectory.positions[:, 0]), 0.001, atol=1e-15)
    placed = load_optimization(OPT / "three_finger_push_x_trajectory_placement.yaml")
    assert placed.placement is not None
    np.testing.assert_allclose(placed.placement.rotation[2], np.radians([-15.0, 15.0]))
    np.testing.assert_allclose(placed.placement.translation, [[-0.004, 0.004]] * 3)
    assert math.isclose(S1_JOINTS["f1"][0], load_grasp(S1).q[0])  # the base is paper_s1


def test_the_mean_objective_averages_every_judged_pose(tmp_path):
    task = load_optimization(small_file(tmp_path), trajectory_objective="mean").trajectory
    assert task is not None and task.objective == "mean"
    grasp = load_grasp(S1)
    trajectory = task.trajectory(grasp, Metric.VELOCITY, penetration_tolerance=0.0, force_closure=True)
    outcome = judge(trajectory, grasp, "mean", np.zeros(6), REFINE)
    oracle = oracle_follow(S1, *push_poses(n=N_JUDGED, dx=DX))
    assert outcome.completed
    assert outcome.value == pytest.approx(np.mean([m for _, m, _ in oracle]), rel=1e-6)
    assert outcome.value > float(np.nanmin(outcome.judged))  # the mean is not the bottleneck
