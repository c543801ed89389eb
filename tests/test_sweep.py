"""Sweeps: reproducible, equal to Grasp.analyze, statuses checked independently, files re-analysed."""

from __future__ import annotations

import csv
import itertools

import numpy as np
import pinocchio as pin
import pytest
import yaml
from click.testing import CliRunner
from conftest import MODELS

from dexmanip import GraspSpecError
from dexmanip.cli import cli
from dexmanip.compare import Comparison, run_comparison
from dexmanip.contacts import Contact
from dexmanip.grasp import Grasp
from dexmanip.objects import GraspedObject
from dexmanip.sweep import SweepProblem, _contact_groups, run_sweep, solve_sweep, surface_points

S1 = MODELS / "grasps" / "paper_s1.yaml"
ALLEGRO = MODELS / "grasps" / "allegro_sphere.yaml"
FINGER_LENGTH = 0.070  # l1 + l2 + l3 of the built-in hand


def small_sweep(tmp_path, name="small", **fields):
    data = {
        "name": name,
        "base": str(S1),
        "task_direction": [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],
        "seed": 11,
        "top_k": 3,
        "regions": {
            "c1": {"azimuth_deg": [160.0, 200.0], "elevation_deg": [-30.0, 30.0], "samples": 4},
            "c2": {"azimuth_deg": [280.0, 320.0], "elevation_deg": [-30.0, 30.0], "samples": 4},
            "c3": {"azimuth_deg": [40.0, 80.0], "elevation_deg": [-30.0, 30.0], "samples": 4},
        },
    }
    data.update(fields)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def allegro_sweep(tmp_path, **fields):
    data = {
        "name": "allegro_small",
        "base": str(ALLEGRO),
        "task_direction": [1.0, 0.0, 0.0],
        "seed": 5,
        "top_k": 3,
        "ik_restarts": 1,
        "regions": {
            "index": {"azimuth_deg": [80.0, 120.0], "elevation_deg": [-10.0, 40.0], "samples": 3},
            "middle": {"azimuth_deg": [160.0, 200.0], "elevation_deg": [50.0, 70.0], "samples": 3},
            "ring": {"azimuth_deg": [240.0, 280.0], "elevation_deg": [0.0, 40.0], "samples": 3},
            "thumb": {"azimuth_deg": [40.0, 120.0], "elevation_deg": [-89.0, -75.0], "samples": 2},
        },
    }
    data.update(fields)
    path = tmp_path / "allegro_small.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def direct_analysis(result, i, model=None):
    """Candidate i analysed by Grasp(...).analyze() with its contacts and joints, no sweep code."""
    p = result.problem
    contacts = [
        Contact(c.name, c.link, np.array(pt)) for c, pt in zip(p.contacts, result.points_object(i), strict=True)
    ]
    grasp = Grasp(hand=p.hand, obj=p.obj, contacts=contacts, q=result.q(i), model=model or p.base.model, name=f"c{i}")
    return grasp.analyze()


def assert_row_matches(result, i, analysis, rel=1e-9):
    kind = result.problem.metric
    s = analysis.summary(kind)
    assert result.maximum[i] == pytest.approx(s.extrema.max, rel=rel)
    assert result.minimum[i] == pytest.approx(s.extrema.min, rel=rel, abs=1e-300)
    assert result.isotropy[i] == pytest.approx(s.ellipsoid.isotropy, rel=rel, abs=1e-12)
    assert result.reachable_dim[i] == s.form.reachable_dim
    dirs = result.problem.task_directions
    if dirs is not None:
        np.testing.assert_allclose(result.task_values[i], s(dirs), rtol=rel)
        assert result.score[i] == pytest.approx(float(np.min(s(dirs))), rel=rel)
    w = np.linalg.eigvalsh(s.form.cost_reduced) if s.form.reachable_dim else np.zeros(1)
    if s.form.reachable_dim == 3 and w[1] - w[0] > 1e-6 * w[-1]:  # a unique best axis
        assert abs(float(result.max_axis[i] @ s.extrema.max_axis)) == pytest.approx(1.0, abs=1e-8)


# ---------------------------------------------------------------------- reproducibility and caching
def test_fixed_seed_is_reproducible(tmp_path):
    path = small_sweep(tmp_path)
    a, b = run_sweep(path), run_sweep(path)
    for name in ("point_indices", "status", "ik_residual", "task_values", "score", "maximum", "max_axis", "rank"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name
    for c in range(3):
        np.testing.assert_array_equal(a.problem.candidates[c], b.problem.candidates[c])
    a.write_csv(tmp_path / "a.csv")
    b.write_csv(tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    other = run_sweep(path, seed=12)
    assert not np.allclose(other.problem.candidates[0], a.problem.candidates[0])


def test_ik_once_per_finger_and_point(tmp_path):
    result = run_sweep(small_sweep(tmp_path))
    assert len(result) == 4**3
    assert result.summary.ik_solves == 3 * 4  # not 64 * 3: fingers share no joints
    assert result.summary.evaluated == 64
    # every candidate's joints put each fingertip on its point
    p = result.problem
    for i in np.flatnonzero(result.status != "unreachable"):
        q = result.q(int(i))
        for c, pt in zip(p.contacts, result.points_object(int(i)), strict=True):
            assert np.linalg.norm(p.hand.frame_position(c.link, q) - p.obj.to_world(pt)) < 1e-6


def test_candidate_points_are_on_the_surface_in_their_region(tmp_path):
    p = SweepProblem.from_file(small_sweep(tmp_path))
    for pts, ang in zip(p.candidates, p.angles_deg, strict=True):
        np.testing.assert_allclose(np.linalg.norm(pts, axis=1), 0.020, rtol=1e-12)
        el = np.degrees(np.arcsin(pts[:, 2] / 0.020))
        az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0])) % 360.0
        np.testing.assert_allclose(el, ang[:, 1], atol=1e-9)
        np.testing.assert_allclose(az, ang[:, 0] % 360.0, atol=1e-9)
        assert np.all((el >= -30.0) & (el <= 30.0))


# ---------------------------------------------------------------------- equal to Grasp.analyze
# Form.metric (manipulability.py) divides by max(cost, tiny) before choosing inf, which overflows when a
# soft-finger candidate's force cost is 0 everywhere (M_f = inf): a harmless numpy warning of the core.
@pytest.mark.filterwarnings("ignore:overflow encountered in divide:RuntimeWarning")
@pytest.mark.parametrize(
    ("metric", "model"),
    [("velocity", None), ("force", None), ("angular", None), ("velocity", "hard_finger"), ("force", "soft_finger")],
)
def test_every_candidate_equals_grasp_analyze(tmp_path, metric, model):
    path = small_sweep(tmp_path, metric=metric)
    problem = SweepProblem.from_file(path)
    if model is not None:
        s1 = yaml.safe_load(S1.read_text())
        s1["model"] = model
        problem = SweepProblem.from_file(small_sweep(tmp_path, base=s1, metric=metric))
    result = solve_sweep(problem)
    ok = np.flatnonzero(result.status == "ok")
    assert len(ok) >= 10
    if metric == "angular" and model is None:  # rank-2 finger blocks: every candidate takes the exact path
        assert result.summary.exact_path == len(ok)
    elif model is None:
        assert result.summary.exact_path == 0
    for i in ok[:: max(1, len(ok) // 12)]:
        assert_row_matches(result, int(i), direct_analysis(result, int(i), model))


def test_no_task_direction_scores_by_the_minimum(tmp_path):
    result = run_sweep(small_sweep(tmp_path, task_direction=None))
    ok = result.status == "ok"
    np.testing.assert_array_equal(result.score[ok], result.minimum[ok])
    best = result.top(1)[0]
    assert result.score[best] == np.nanmax(result.score)


def test_ranking_is_by_score(tmp_path):
    result = run_sweep(small_sweep(tmp_path))
    ok = np.flatnonzero(result.status == "ok")
    order = ok[np.argsort(result.rank[ok])]
    assert list(result.rank[order]) == list(range(1, len(ok) + 1))
    assert np.all(np.diff(result.score[order]) <= 0)
    np.testing.assert_array_equal(result.score[ok], result.task_values[ok].min(axis=1))
    assert np.all(result.rank[result.status != "ok"] == 0)


# ---------------------------------------------------------------------- statuses, checked independently
def _segment_depths(hand, q, centre, radius):
    """Deepest point of every finger's centre-line segments inside a sphere, closed form."""
    model = pin.Model(hand.model)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    worst = -np.inf
    for f in ("f1", "f2", "f3"):
        pts = [np.zeros(3)] + [data.oMi[model.getJointId(f"{f}_joint{k}")].translation for k in (1, 2, 3)]
        pts.append(data.oMf[model.getFrameId(f"{f}_tip")].translation)
        for p0, p1 in itertools.pairwise(pts):
            d = p1 - p0
            t = np.clip((centre - p0) @ d / (d @ d), 0.0, 1.0) if d @ d > 0 else 0.0
            worst = max(worst, radius - np.linalg.norm(p0 + t * d - centre))
    return worst


def test_unreachable_and_colliding_statuses(tmp_path):
    regions = {
        "c1": {"azimuth_deg": [160.0, 200.0], "elevation_deg": [-10.0, 90.0], "grid": [2, 6]},
        "c2": {"azimuth_deg": [300.0, 300.0], "elevation_deg": [-30.0, 30.0], "grid": [1, 4]},
    }
    result = run_sweep(small_sweep(tmp_path, regions=regions))
    p = result.problem
    counts = {s: int(np.sum(result.status == s)) for s in ("ok", "unreachable", "colliding")}
    assert counts["ok"] > 0 and counts["unreachable"] > 0 and counts["colliding"] > 0
    summary = result.summary
    assert counts == {"ok": summary.ok, "unreachable": summary.unreachable, "colliding": summary.colliding}
    bases = {c.link: p.hand.frame_position(c.link.replace("tip", "base"), p.q_start) for c in p.contacts}
    tol = p.penetration_tolerance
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
        depth = _segment_depths(p.hand, result.q(i), p.obj.position, p.obj.radius)
        if abs(depth - tol) < 1e-6:
            continue
        assert result.status[i] == ("colliding" if depth > tol else "ok"), (i, depth)
        assert result.penetration[i] == pytest.approx(max(depth, 0.0), abs=2e-6)


def test_shared_joints_put_contacts_in_one_group():
    from dexmanip import load_hand

    hand = load_hand("three_finger", load_visuals=False)
    contacts = [
        Contact("a", "f1_tip", np.zeros(3)),
        Contact("b", "f2_tip", np.zeros(3)),
        Contact("c", "f1_link3", np.zeros(3)),
        Contact("d", "f3_link2", np.zeros(3)),
    ]
    assert _contact_groups(hand, contacts) == [[0, 2], [1], [3]]


# ---------------------------------------------------------------------- files: CSV, top-k grasps
def test_top_k_grasp_files_reproduce_their_rows(tmp_path):
    result = run_sweep(small_sweep(tmp_path))
    paths = result.write_top_k(tmp_path / "out")
    assert [p.name for p in paths] == ["small_top01.yaml", "small_top02.yaml", "small_top03.yaml"]
    for path, i in zip(paths, result.top(), strict=True):
        text = path.read_text()
        assert "joints:" in text and "ik_start" not in text
        analysis = Grasp.from_file(str(path)).analyze()
        assert all(s.ik_residual is None for s in analysis.contacts)  # joints given, no IK
        assert_row_matches(result, int(i), analysis, rel=1e-10)


def test_allegro_sweep_top_k_reproduce(tmp_path):
    result = run_sweep(allegro_sweep(tmp_path))
    assert result.summary.ik_solves == 3 + 3 + 3 + 2
    assert result.summary.ok >= 3
    paths = result.write_top_k(tmp_path / "out")
    assert len(paths) == 3
    for path, i in zip(paths, result.top(), strict=True):
        analysis = Grasp.from_file(str(path)).analyze()
        assert_row_matches(result, int(i), analysis, rel=1e-10)
    # the top-k files compare like any grasp file, in the sweep's order
    cmp = run_comparison(Comparison.from_grasps(paths, task_direction=[1, 0, 0]))
    assert [r.name for r in cmp.rows] == [p.stem for p in paths]
    np.testing.assert_allclose([r.task_value for r in cmp.rows], result.score[result.top()], rtol=1e-10)


def test_csv_lists_every_candidate(tmp_path):
    result = run_sweep(small_sweep(tmp_path))
    path = result.write_csv(tmp_path / "c.csv")
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == len(result)
    assert {r["status"] for r in rows} <= {"ok", "unreachable", "colliding"}
    assert sum(r["status"] == "ok" for r in rows) == result.summary.ok
    for r in rows:
        i = int(r["candidate"])
        if r["status"] == "ok":
            assert float(r["score"]) == result.score[i] and int(r["rank"]) == result.rank[i]
            assert float(r["M_task_2"]) == result.task_values[i, 1]
        else:
            assert r["score"] == "" and r["rank"] == "" and r["reason"]
        np.testing.assert_array_equal([float(r[f"c1_{k}_m"]) for k in "xyz"], result.points_object(i)[0])


def test_progress_bars_go_to_stderr(tmp_path, capsys):
    result = solve_sweep(SweepProblem.from_file(small_sweep(tmp_path)), progress=True)
    captured = capsys.readouterr()
    assert "IK + Jacobians" in captured.err and "metrics" in captured.err and "12/12" in captured.err
    assert captured.out == "" and result.summary.evaluated == 64


def test_cli_sweep(tmp_path):
    path = small_sweep(tmp_path)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["sweep", str(path), "-o", str(out), "--top-k", "2", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "evaluated 64 candidates" in res.output and "best score" in res.output
    assert sorted(p.name for p in out.iterdir()) == ["candidates.csv", "small_top01.yaml", "small_top02.yaml"]
    res = CliRunner().invoke(cli, ["analyze", str(out / "small_top01.yaml")])
    assert res.exit_code == 0, res.output
    # task directions from the command line replace the file's
    res = CliRunner().invoke(
        cli, ["sweep", str(path), "-o", str(out), "--task-direction", "0", "1", "0", "--no-progress"]
    )
    assert res.exit_code == 0 and "[+0.000 +1.000 +0.000]" in res.output


# ---------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"regions": {"c9": {"azimuth_deg": [0, 1], "elevation_deg": [0, 1], "samples": 2}}}, "regions.c9", "c1, c2"),
        (
            {"regions": {"c1": {"azimuth_deg": [0, 1], "elevation_deg": [0, 1], "samples": 2, "grid": [1, 1]}}},
            "regions.c1",
            "exactly one of grid",
        ),
        ({"regions": {"c1": {"azimuth_deg": [0, 1], "elevation_deg": [0, 95], "samples": 2}}}, "regions.c1", "-90"),
        ({"regions": {}}, "regions", "at least 1"),
        ({"metrc": "force"}, "metrc", "unknown key"),
        ({"task_direction": [0, 0, 0]}, "task_direction", "zero length"),
        ({"base": "nope.yaml"}, "base", "not found"),
        ({"top_k": -1}, "top_k", "greater than or equal to 0"),
        ({"max_candidates": 10}, "regions", "max_candidates"),
    ],
)
def test_sweep_file_errors_name_the_field(tmp_path, change, field, words):
    path = small_sweep(tmp_path, **change)
    with pytest.raises(GraspSpecError) as info:
        SweepProblem.from_file(path)
    assert info.value.field == field and info.value.path == str(path)
    assert words in str(info.value)


def test_surface_points_of_box_and_cylinder(rng):
    az = rng.uniform(0, 2 * np.pi, 200)
    el = rng.uniform(-np.pi / 2, np.pi / 2, 200)
    box = GraspedObject("box", np.zeros(3), size=np.array([0.04, 0.02, 0.06]))
    cyl = GraspedObject("cylinder", np.zeros(3), radius=0.015, length=0.05)
    for obj in (box, cyl):
        pts = surface_points(obj, az, el)
        np.testing.assert_allclose(obj.signed_distance_object(pts), 0.0, atol=1e-15)
        d = pts / np.linalg.norm(pts, axis=1, keepdims=True)
        np.testing.assert_allclose(np.degrees(np.arcsin(d[:, 2])), np.degrees(el), atol=1e-9)


def test_huge_sweeps_are_refused_before_sampling(tmp_path):
    big = {"azimuth_deg": [0.0, 10.0], "elevation_deg": [0.0, 10.0], "samples": 2**21}
    path = small_sweep(tmp_path, regions={"c1": big, "c2": big, "c3": big})
    with pytest.raises(GraspSpecError, match=r"field 'regions': 9223372036854775808 candidates exceed max_candidates"):
        SweepProblem.from_file(path)
