"""Sweeps (dexmanip.studies.sweep): reproducible, every candidate equal to analyze, statuses checked independently."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import yaml
from conftest import (
    FINGER_LENGTH,
    S1_FILE,
    assert_row_matches,
    candidate_analysis,
    segment_depths,
    shape_sdf,
    shape_shape_bounds,
    small_sweep,
    sphere_shape_distance,
    three_finger_shapes,
)

import dexmanip
from dexmanip import analyze, load_grasp
from dexmanip.contacts import Contact
from dexmanip.io.sweeps import load_sweep
from dexmanip.objects import GraspedObject
from dexmanip.studies.sweep import (
    Region,
    SweepProblem,
    contact_groups,
    sample_region,
    solve_sweep,
    surface_points,
    sweep_problem,
)
from dexmanip.vocabulary import Metric

ARRAYS = ("point_indices", "status_code", "ik_residual", "task_values", "score", "maximum", "max_axis", "rank")


def solve(path, **overrides):
    return solve_sweep(load_sweep(path, **overrides))


def closed_form_collisions(result, i: int):
    """Candidate i of a sweep of the built-in hand, by closed forms (conftest.three_finger_shapes), no dexmanip code.

    Returns each finger's closest shape to the object, (signed distance [m], shape name) (the tips are points
    on the object: no shape of theirs), and for each pair of fingers the (lower, upper) bounds of the signed
    distance of their closest shapes, with the pair of shapes of the smallest upper bound (the closest pair
    when the bounds meet).
    """
    p = result.problem
    shapes = three_finger_shapes(p.hand, result.q(i))
    # the tip of each contact is on the object; link 3's shapes end short of it
    for c, pw in zip(p.contacts, p.obj.to_world(result.points_object(i)), strict=True):
        finger = c.link.removesuffix("_tip")
        assert min(shape_sdf(shapes[f"{finger}_link3_{k}"], pw) for k in (0, 1)) > 1e-3
    closest: dict[str, tuple[float, str]] = {}
    for name, shape in shapes.items():
        d = sphere_shape_distance(shape, p.obj.position, p.obj.radius)
        closest[name[:2]] = min(closest.get(name[:2], (np.inf, "")), (d, name))
    pairs: dict[tuple[str, str], tuple[float, float, tuple[str, str]]] = {}
    for a, b in itertools.combinations(shapes, 2):
        if a[:2] == b[:2]:
            continue
        lo, hi = shape_shape_bounds(shapes[a], shapes[b])
        old = pairs.get((a[:2], b[:2]), (np.inf, np.inf, ("", "")))
        pairs[(a[:2], b[:2])] = (min(old[0], lo), min(old[1], hi), (a, b) if hi < old[1] else old[2])
    return closest, pairs


def inside_line(finger: str, distance: float, name: str) -> str:
    link = name.rsplit("_", 1)[0]
    return f"finger {finger!r}: link {link} is {-distance * 1e3:.3f} mm inside the object (geometry {name})"


def overlap_line(fingers: tuple[str, str], distance: float, names: tuple[str, str]) -> str:
    a, b = names
    links = f"links {a.rsplit('_', 1)[0]} and {b.rsplit('_', 1)[0]}"
    return (
        f"fingers {fingers[0]!r} and {fingers[1]!r}: {links} overlap by {-distance * 1e3:.3f} mm (geometry {a} and {b})"
    )


# ---------------------------------------------------------------------- candidates
def test_sample_region_grid_and_samples(rng):
    grid = sample_region(Region((10.0, 50.0), (-20.0, 20.0), grid=(5, 3)), rng)
    assert grid.shape == (15, 2)
    np.testing.assert_allclose(np.unique(grid[:, 0]), [10.0, 20.0, 30.0, 40.0, 50.0])  # both ends included
    np.testing.assert_allclose(np.unique(grid[:, 1]), [-20.0, 0.0, 20.0])
    full = sample_region(Region((0.0, 360.0), (0.0, 0.0), grid=(4, 1)), rng)
    np.testing.assert_allclose(full[:, 0], [0.0, 90.0, 180.0, 270.0])  # no duplicate of 0 at 360
    np.testing.assert_allclose(full[:, 1], 0.0)
    one = sample_region(Region((10.0, 50.0), (-20.0, 40.0), grid=(1, 1)), rng)
    np.testing.assert_allclose(one, [[30.0, 10.0]])  # the middle of the patch
    a = sample_region(Region((10.0, 50.0), (-30.0, 60.0), samples=20000), np.random.default_rng(4))
    b = sample_region(Region((10.0, 50.0), (-30.0, 60.0), samples=20000), np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)  # seeded
    assert np.all((a[:, 0] >= 10.0) & (a[:, 0] <= 50.0) & (a[:, 1] >= -30.0) & (a[:, 1] <= 60.0))
    # uniform in solid angle: sin(el) is uniform on [sin(-30), sin(60)], so its mean is the midpoint
    s = np.sin(np.radians(a[:, 1]))
    mid = 0.5 * (np.sin(np.radians(-30.0)) + np.sin(np.radians(60.0)))
    assert abs(s.mean() - mid) < 4 * s.std() / np.sqrt(len(s))
    assert Region((0, 1), (0, 1), grid=(3, 7)).count == 21 and Region((0, 1), (0, 1), samples=5).count == 5


def test_surface_points_of_sphere_box_and_cylinder(rng):
    az = rng.uniform(0, 2 * np.pi, 200)
    el = rng.uniform(-np.pi / 2, np.pi / 2, 200)
    sphere = GraspedObject.sphere(0.02, np.zeros(3))
    box = GraspedObject("box", np.zeros(3), size=np.array([0.04, 0.02, 0.06]))
    cyl = GraspedObject("cylinder", np.zeros(3), radius=0.015, length=0.05)
    for obj in (sphere, box, cyl):
        pts = surface_points(obj, az, el)
        np.testing.assert_allclose(obj.signed_distance_object(pts), 0.0, atol=1e-15)
        d = pts / np.linalg.norm(pts, axis=1, keepdims=True)  # on the ray d(az, el)
        np.testing.assert_allclose(np.degrees(np.arcsin(d[:, 2])), np.degrees(el), atol=1e-9)
        np.testing.assert_allclose(np.arctan2(d[:, 1], d[:, 0]) % (2 * np.pi), az % (2 * np.pi), atol=1e-9)
    np.testing.assert_allclose(surface_points(box, np.array([0.0]), np.array([0.0])), [[0.02, 0.0, 0.0]], atol=1e-15)


def test_candidate_points_are_on_the_surface_in_their_region(tmp_path):
    p = load_sweep(small_sweep(tmp_path))
    assert isinstance(p, SweepProblem) and p.n_candidates == 64
    for pts, ang in zip(p.candidates, p.angles_deg, strict=True):
        np.testing.assert_allclose(np.linalg.norm(pts, axis=1), 0.020, rtol=1e-12)
        el = np.degrees(np.arcsin(pts[:, 2] / 0.020))
        az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0])) % 360.0
        np.testing.assert_allclose(el, ang[:, 1], atol=1e-9)
        np.testing.assert_allclose(az, ang[:, 0] % 360.0, atol=1e-9)
        assert np.all((el >= -30.0) & (el <= 30.0))


def test_sweep_problem_in_memory_keeps_fixed_contacts_and_checks_its_budget():
    base = load_grasp(S1_FILE)
    problem = sweep_problem(
        base,
        {"c2": Region((280.0, 320.0), (0.0, 0.0), grid=(3, 1))},
        name="one",
        task_directions=[0.0, 0.0, 1.0],
    )
    assert [len(c) for c in problem.candidates] == [1, 3, 1]
    np.testing.assert_array_equal(problem.candidates[0][0], base.contacts[0].p_object)
    assert np.all(np.isnan(problem.angles_deg[0]))
    np.testing.assert_array_equal(problem.q_start, base.q)  # IK starts from the base's joints
    assert problem.task_directions.shape == (1, 3)
    result = solve_sweep(problem)
    assert len(result) == 3 and result.summary.ik_solves == 1 + 3 + 1  # fixed contacts are solved once each
    with pytest.raises(dexmanip.ConfigurationError, match="9 candidates exceed the budget of 8"):
        sweep_problem(
            base, {"c1": Region((0, 1), (0, 1), samples=3), "c2": Region((0, 1), (0, 1), samples=3)}, max_candidates=8
        )
    with pytest.raises(dexmanip.ConfigurationError, match="no contact 'c9'"):
        sweep_problem(base, {"c9": Region((0, 1), (0, 1), samples=3)})


# ---------------------------------------------------------------------- reproducibility and sharing
def test_fixed_seed_is_reproducible(tmp_path):
    path = small_sweep(tmp_path)
    a, b = solve(path), solve(path)
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name
    for c in range(3):
        np.testing.assert_array_equal(a.problem.candidates[c], b.problem.candidates[c])
    np.testing.assert_array_equal(a.joint_configurations(), b.joint_configurations())
    other = solve(path, seed=12)
    assert not np.allclose(other.problem.candidates[0], a.problem.candidates[0])


def test_ik_once_per_finger_and_point(tmp_path):
    result = solve(small_sweep(tmp_path))
    assert len(result) == 4**3
    assert result.summary.ik_solves == 3 * 4  # not 64 * 3: fingers share no joints
    assert result.summary.evaluated == 64
    # every candidate's joints put each fingertip on its point
    p = result.problem
    for i in np.flatnonzero(result.status != "unreachable"):
        q = result.q(int(i))
        for c, pt in zip(p.contacts, result.points_object(int(i)), strict=True):
            assert np.linalg.norm(p.hand.frame_position(c.link, q) - p.obj.to_world(pt)) < 1e-6
    np.testing.assert_array_equal(result.joint_configurations(np.array([5, 9]))[1], result.q(9))


def test_shared_joints_put_contacts_in_one_group(three_finger):
    contacts = [
        Contact("a", "f1_tip", np.zeros(3)),
        Contact("b", "f2_tip", np.zeros(3)),
        Contact("c", "f1_link3", np.zeros(3)),
        Contact("d", "f3_link2", np.zeros(3)),
    ]
    assert contact_groups(three_finger, contacts) == [[0, 2], [1], [3]]


def test_a_wrist_joins_every_finger_in_one_group(tmp_path):
    from conftest import wrapped_three_finger_urdf

    hand = dexmanip.load_hand(wrapped_three_finger_urdf(tmp_path, wrist=True))
    contacts = [Contact(f"c{i}", f"f{i}_tip", np.zeros(3)) for i in (1, 2, 3)]
    assert contact_groups(hand, contacts) == [[0, 1, 2]]


# ---------------------------------------------------------------------- equal to analyze
# Form.metric divides by max(cost, tiny) before choosing inf, which overflows when a soft-finger
# candidate's force cost is 0 everywhere (M_f = inf): a harmless numpy warning of the core.
@pytest.mark.filterwarnings("ignore:overflow encountered in divide:RuntimeWarning")
@pytest.mark.parametrize(
    ("metric", "model"),
    [("velocity", None), ("force", None), ("angular", None), ("velocity", "hard_finger"), ("force", "soft_finger")],
)
def test_every_candidate_equals_analyze(tmp_path, metric, model):
    if model is None:
        problem = load_sweep(small_sweep(tmp_path, metric=metric))
    else:
        s1 = yaml.safe_load(S1_FILE.read_text())
        s1["model"] = model
        problem = load_sweep(small_sweep(tmp_path, base=s1, metric=metric))
    result = solve_sweep(problem)
    ok = np.flatnonzero(result.status == "ok")
    assert len(ok) >= 10
    if metric == "angular" and model is None:  # rank-2 finger blocks: every candidate takes the exact path
        assert result.summary.exact_path == len(ok)
    elif model is None:
        assert result.summary.exact_path == 0
    for i in ok[:: max(1, len(ok) // 12)]:
        assert_row_matches(result, int(i), candidate_analysis(result, int(i), model))


def test_free_coupling_equals_analyze(tmp_path):
    s1 = yaml.safe_load(S1_FILE.read_text())
    s1["model"] = "hard_finger"
    result = solve_sweep(load_sweep(small_sweep(tmp_path, base=s1), coupling="free"))
    assert result.problem.coupling == "free"
    ok = np.flatnonzero(result.status == "ok")
    for i in ok[:: max(1, len(ok) // 8)]:
        assert_row_matches(result, int(i), candidate_analysis(result, int(i)))


def test_the_grasp_of_a_candidate_has_its_joints(tmp_path):
    result = solve(small_sweep(tmp_path))
    i = int(result.top(1)[0])
    g = result.grasp(i, name="best")
    assert g.name == "best" and g.ik_start is None
    np.testing.assert_array_equal(g.q, result.q(i))
    for c, pt in zip(g.contacts, result.points_object(i), strict=True):
        np.testing.assert_array_equal(c.p_object, pt)
    assert_row_matches(result, i, analyze(g), rel=1e-10)


# ---------------------------------------------------------------------- scores and ranks
def test_no_task_direction_scores_by_the_minimum(tmp_path):
    result = solve(small_sweep(tmp_path, task_direction=None))
    ok = result.status == "ok"
    assert result.task_values.shape == (64, 0)
    np.testing.assert_array_equal(result.score[ok], result.minimum[ok])
    best = result.top(1)[0]
    assert result.score[best] == np.nanmax(result.score)


def test_ranking_is_by_score(tmp_path):
    result = solve(small_sweep(tmp_path))
    ok = np.flatnonzero(result.status == "ok")
    order = ok[np.argsort(result.rank[ok])]
    assert list(result.rank[order]) == list(range(1, len(ok) + 1))
    assert np.all(np.diff(result.score[order]) <= 0)
    np.testing.assert_array_equal(result.score[ok], result.task_values[ok].min(axis=1))
    assert np.all(result.rank[result.status != "ok"] == 0)
    assert np.all(np.isnan(result.score[result.status != "ok"]))
    np.testing.assert_array_equal(result.top(), order[:3])  # the file's top_k
    assert result.summary.best_index == order[0] and result.summary.best_score == result.score[order[0]]


def test_table_lists_the_top_candidates(tmp_path):
    result = solve(small_sweep(tmp_path))
    lines = result.table(2).splitlines()
    assert lines[0].split()[:3] == ["rank", "candidate", "score"] and len(lines) == 4
    i = int(result.top(1)[0])
    az, el = result.problem.angles_deg[0][result.point_indices[i, 0]]
    assert lines[2].startswith(f"1     {i:<9}  {result.score[i]:.4e}")
    assert f"{az:.1f}, {el:.1f}" in lines[2]
    assert "M_v" in lines[0] and "c3 (az, el) [deg]" in lines[0]


# ---------------------------------------------------------------------- statuses, checked independently
def test_unreachable_and_colliding_statuses(tmp_path):
    regions = {
        "c1": {"azimuth_deg": [160.0, 200.0], "elevation_deg": [-10.0, 90.0], "grid": [2, 6]},
        "c2": {"azimuth_deg": [300.0, 300.0], "elevation_deg": [-30.0, 30.0], "grid": [1, 4]},
    }
    result = solve(small_sweep(tmp_path, regions=regions))
    p = result.problem
    counts = {s: int(np.sum(result.status == s)) for s in ("ok", "unreachable", "colliding")}
    assert counts["ok"] > 0 and counts["unreachable"] > 0 and counts["colliding"] > 0
    summary = result.summary
    assert counts == {"ok": summary.ok, "unreachable": summary.unreachable, "colliding": summary.colliding}
    assert f"evaluated {len(result)} candidates: {summary.ok} ok" in summary.describe()
    bases = {c.link: p.hand.frame_position(c.link.replace("tip", "base"), p.q_start) for c in p.contacts}
    tol = p.penetration_tolerance
    checked = {"ok": 0, "colliding": 0}
    for i in range(len(result)):
        pts = p.obj.to_world(result.points_object(i))
        far = any(
            np.linalg.norm(pw - bases[c.link]) > FINGER_LENGTH + 1e-9 for c, pw in zip(p.contacts, pts, strict=True)
        )
        if far:  # out of a 70 mm finger's reach, whatever the joints
            assert result.status[i] == "unreachable"
        if result.status[i] == "unreachable":
            assert result.ik_residual[i] > p.base.ik_tolerance
            assert "unreachable" in result.reason(i)
            continue
        # the collision geometry against the sphere, by closed forms
        closest, pairs = closed_form_collisions(result, i)
        depth = max(0.0, *(-d for d, _ in closest.values()))
        if abs(depth - tol) < 1e-8:
            continue
        assert result.status[i] == ("colliding" if depth > tol else "ok"), (i, depth)
        assert result.penetration[i] == pytest.approx(depth, abs=1e-9)
        expected = [inside_line(f, d, name) for f, (d, name) in closest.items() if -d > tol]
        assert result.reason(i) == "; ".join(expected)
        if result.status[i] == "ok":  # and no two fingers of an ok candidate overlap (lower bounds)
            assert all(lo > -tol for lo, _, _ in pairs.values())
        checked[str(result.status[i])] += 1
    assert checked["ok"] > 0 and checked["colliding"] > 0
    # link 3's cylinder enters the sphere where its centre line stays within the tolerance
    colliding = np.flatnonzero(result.status == "colliding")
    assert any(segment_depths(p.hand, result.q(i), p.obj.position, p.obj.radius) < tol for i in colliding)


@pytest.mark.parametrize("top_k", [5, 7])
def test_fingers_of_different_groups_are_checked_down_the_ranking(top_k):
    """c1 and c2 swept over one arc between f1 and f2: some combinations drive f1 and f2 into each other.

    Each finger is its own group, so f1 and f2 meet only in a combination: the candidates are checked for
    finger-finger overlaps best first until top_k of them are free of any; the rest are left unchecked.
    """
    arc = Region((220.0, 260.0), (0.0, 0.0), grid=(5, 1))
    problem = sweep_problem(load_grasp(S1_FILE), {"c1": arc, "c2": arc}, task_directions=[0.0, 0.0, 1.0], top_k=top_k)
    result = solve_sweep(problem)
    tol = problem.penetration_tolerance
    closed = {i: closed_form_collisions(result, i) for i in range(len(result))}
    assert not np.any(result.status == "unreachable")
    free = [i for i, (closest, _) in closed.items() if all(-d <= tol for d, _ in closest.values())]
    order = sorted(free, key=lambda i: (-float(result.task_values[i].min()), i))
    clean, ranked, flagged = 0, [], []
    for i in order:
        pairs = closed[i][1]
        if clean >= top_k:  # not checked for overlaps
            assert result.status[i] == "ok"
            ranked.append(i)
            continue
        if any(hi < -tol for _, hi, _ in pairs.values()):
            bad = [(f, lo, hi, names) for f, (lo, hi, names) in pairs.items() if lo < -tol]
            assert all(hi - lo < 1e-9 for _, lo, hi, _ in bad)  # the bounds meet: the depths are known
            assert result.status[i] == "colliding" and result.rank[i] == 0 and np.isnan(result.score[i])
            assert result.reason(i) == "; ".join(overlap_line(f, hi, names) for f, _, hi, names in bad)
            assert result.penetration[i] == pytest.approx(max(-hi for _, _, hi, _ in bad), abs=2e-7)
            flagged.append(i)
        else:
            assert all(lo > -tol for lo, _, _ in pairs.values())
            assert result.status[i] == "ok"
            clean += 1
            ranked.append(i)
    assert [int(result.rank[i]) for i in ranked] == list(range(1, len(ranked) + 1))
    assert result.summary.ok == len(ranked) and result.summary.best_index == ranked[0]
    # 6 combinations are free of overlaps; in the next 3 the joint-3 balls or the link-2 cylinders cross
    assert clean == min(top_k, 6) and len(flagged) == (3 if top_k == 7 else 0)
    if flagged:
        assert "overlap by 4.836 mm (geometry f1_link3_1 and f2_link3_1)" in result.reason(flagged[0])


def test_progress_bars_go_to_stderr(tmp_path, capsys):
    result = solve_sweep(load_sweep(small_sweep(tmp_path)), progress=True)
    captured = capsys.readouterr()
    assert "IK + Jacobians" in captured.err and "metrics" in captured.err and "12/12" in captured.err
    assert captured.out == "" and result.summary.evaluated == 64
    assert result.summary.metric is Metric.VELOCITY
