"""Comparison of contact sets (dexmanip.studies.compare): numbers equal to analyze and to Pinocchio, ranking,
statuses, output formats. The sets here are grasps in memory; comparison files are tests/test_io_comparisons.py.
"""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from conftest import (
    ALLEGRO_FILE,
    ALLEGRO_SETS_FILE,
    S1_FILE,
    S1_JOINTS,
    S2_FILE,
    THREE_FINGER_TIPS,
    box_sphere_depths,
    fk,
    pinocchio_velocity_form,
    segment_depths,
    sphere_shape_distance,
    three_finger_shapes,
)

import dexmanip
from dexmanip import analyze, load_grasp, place
from dexmanip.studies import compare as compare_module
from dexmanip.studies.compare import ComparisonResult, ComparisonRow, SetFailure, compare, rank_rows, row_from_analysis
from dexmanip.vocabulary import Metric, Status

Z = np.array([0.0, 0.0, 1.0])
#: Accepts S2, whose link-3 cylinders are 3.034 mm inside the sphere (models/comparisons/paper_s1_vs_s2.yaml).
TOL = 3.1e-3


def geometry_depth(analysis) -> float:
    """Deepest finger shape of the built-in hand inside the sphere [m] (its tips are points): closed forms."""
    shapes = three_finger_shapes(analysis.grasp.hand, analysis.q)
    obj = analysis.grasp.obj
    inside = [
        -sphere_shape_distance(v, obj.position, obj.radius) for k, v in shapes.items() if not k.endswith("_tip_0")
    ]
    return max(0.0, *inside)


@pytest.fixture(scope="module")
def s1():
    return load_grasp(S1_FILE)


@pytest.fixture(scope="module")
def s2():
    return load_grasp(S2_FILE)


@pytest.fixture(scope="module")
def s1_vs_s2(s1, s2):
    return compare([s1, s2], task_direction=[0, 0, 1], penetration_tolerance=TOL, name="paper")


# ---------------------------------------------------------------------- S1 vs S2
def test_rows_equal_two_analyze_runs(s1_vs_s2):
    assert [r.name for r in s1_vs_s2.rows] == ["paper_s1", "paper_s2"]
    for row, path in zip(s1_vs_s2.rows, (S1_FILE, S2_FILE), strict=True):
        analysis = analyze(load_grasp(path))
        v = analysis.velocity
        assert row.status == "ok" and row.status is Status.OK
        assert row.task_value == pytest.approx(float(v(Z)), rel=1e-12)
        assert row.maximum == pytest.approx(v.extrema.max, rel=1e-12)
        assert row.minimum == pytest.approx(v.extrema.min, rel=1e-12)
        assert row.isotropy == pytest.approx(v.ellipsoid.isotropy, rel=1e-12)
        assert abs(float(row.max_axis @ v.extrema.max_axis)) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(row.analysis.q, analysis.q, atol=1e-12)


def test_numbers_against_pinocchio(s1_vs_s2):
    three = dexmanip.load_hand("three_finger")
    for row in s1_vs_s2.rows:
        a = row.analysis
        q = a.q
        # the contacts are where the fingertips are (IK for S2, given joints for S1)
        data = fk(three.model, q)
        for s in a.contacts:
            tip = data.oMf[three.model.getFrameId(s.contact.link)].translation
            assert np.linalg.norm(tip - s.p_world) < 1e-9
        Q = pinocchio_velocity_form(three, q, list(THREE_FINGER_TIPS.values()), a.grasp.obj.position)
        w, V = np.linalg.eigh(Q)
        assert row.task_value == pytest.approx(1.0 / Q[2, 2], rel=1e-9)
        assert row.maximum == pytest.approx(1.0 / w[0], rel=1e-9)
        assert row.minimum == pytest.approx(1.0 / w[2], rel=1e-9)
        assert row.isotropy == pytest.approx(w[0] / w[2], rel=1e-9)
        assert abs(float(V[:, 0] @ row.max_axis)) == pytest.approx(1.0, abs=1e-9)
    # S1's joints are the paper's: its vertical metric is the value of paper-notes E7
    assert s1_vs_s2.row("paper_s1").task_value == pytest.approx(2.0080e-4, rel=1e-4)
    np.testing.assert_allclose(s1_vs_s2.row("paper_s1").analysis.q, three.q_from_fingers(S1_JOINTS), atol=1e-15)
    with pytest.raises(KeyError, match="no set 'paper_s3'"):
        s1_vs_s2.row("paper_s3")


@pytest.mark.parametrize("direction", [[0, 0, 1], [1, 0, 0], [0, 1, 0], [1, 1, 1], [0.3, -0.2, 0.9], [1, 0, 0.05]])
def test_ranking_follows_the_metric(s1, s2, direction):
    result = compare([s1, s2], task_direction=direction, penetration_tolerance=TOL)
    p = np.asarray(direction, float) / np.linalg.norm(direction)
    values = {r.name: 1.0 / float(p @ r.analysis.J_Cv @ p) for r in result.rows}
    expected = sorted(values, key=lambda n: -values[n])
    assert [r.name for r in result.rows] == expected
    assert [r.rank for r in result.rows] == [1, 2]
    for r in result.rows:
        assert r.task_value == pytest.approx(values[r.name], rel=1e-12)
    assert result.best is not None and result.best.name == expected[0]
    np.testing.assert_allclose(result.task_direction, p, atol=1e-15)


def test_vertical_favours_s1_horizontal_favours_s2(s1, s2):
    # vertical: S1 2.008e-4 vs S2 1.486e-4; x axis: S2's minimum 1.0583e-5 beats S1's 1.0576e-5
    assert compare([s1, s2], task_direction=[0, 0, 1], penetration_tolerance=TOL).best.name == "paper_s1"
    assert compare([s1, s2], task_direction=[1, 0, 0], penetration_tolerance=TOL).best.name == "paper_s2"


def test_no_task_direction_keeps_the_given_order(s1, s2):
    result = compare([s2, s1], penetration_tolerance=TOL)
    assert [r.name for r in result.rows] == ["paper_s2", "paper_s1"]
    assert all(r.rank is None and r.task_value is None for r in result.rows)
    assert result.best is None and result.task_direction is None


def test_force_and_angular_metrics_match_analysis(s1, s2):
    for kind in ("force", "angular"):
        result = compare([s1, s2], task_direction=Z, metric=kind, penetration_tolerance=TOL)
        for r in result.rows:
            s = r.analysis.summary(kind)
            assert r.metric == kind
            assert r.maximum == pytest.approx(s.extrema.max, rel=1e-12)
            assert r.task_value == pytest.approx(float(s(Z)), rel=1e-12)
    # the built-in hand's angular metric reaches only the vertical axis: "singular", still ranked
    ang = compare([s1, s2], task_direction=Z, metric="angular", penetration_tolerance=TOL)
    assert {r.status for r in ang.rows} == {"singular"}
    assert all(r.reachable_dim == 1 and r.task_value == pytest.approx(1 / 3) for r in ang.rows)
    assert all("angular metric reaches only a 1-D subspace" in r.reason for r in ang.rows)
    assert [r.rank for r in ang.rows] == [1, 2]


def test_any_mix_of_descriptions_placed_grasps_and_analyses(s1, s2):
    placed, analysis = place(s2), analyze(s1)
    result = compare([placed, analysis], task_direction=Z, penetration_tolerance=TOL, names=["b", "a"])
    assert [r.name for r in result.rows] == ["a", "b"]
    assert result.row("a").analysis is analysis  # an analysis is used as it is
    assert result.row("b").analysis.grasp is placed
    assert result.row("b").task_value == pytest.approx(float(analyze(s2).velocity(Z)), rel=1e-12)


def test_coupling_reaches_standard_models(s1):
    hard = load_grasp(S1_FILE, model="hard_finger")
    pure, free = (compare([hard], task_direction=[1, 0, 0], coupling=c).rows[0] for c in ("pure", "free"))
    assert pure.task_value == pytest.approx(float(analyze(hard).velocity([1, 0, 0])), rel=1e-12)
    assert free.task_value == pytest.approx(float(analyze(hard, coupling="free").velocity([1, 0, 0])), rel=1e-12)
    assert free.task_value > pure.task_value * (1 + 1e-6)  # free rotation helps translation here


# ---------------------------------------------------------------------- statuses
def test_statuses_of_failing_sets_and_the_others_intact(s1, s2, tmp_path):
    lifted = dexmanip.Grasp(
        s1.hand,
        dexmanip.GraspedObject.sphere(0.02, [0.0, 0.0, 0.20]),
        s1.contacts,
        ik_start=s1.q,
        name="lifted",
    )
    s2_contacts = s2  # link 3's cylinder is 3.034 mm inside the sphere, beyond the default 0.2 mm tolerance
    hard = load_grasp(S1_FILE, model="hard_finger", name="s1_hard")
    typo = SetFailure("typo", "c.yaml: field 'sets[3].contacts[0].link': the hand has no frame 'f9_tip'")
    result = compare([s1, lifted, s2_contacts, typo, hard], task_direction=Z)
    by = {r.name: r for r in result.rows}
    assert by["lifted"].status == "unreachable" and by["lifted"].maximum is None and by["lifted"].analysis is None
    assert "cannot reach" in by["lifted"].reason
    assert by["typo"].status == "invalid" and by["typo"].reason == typo.reason
    pen = by["paper_s2"]
    assert pen.status == "colliding" and pen.rank is None
    depth = geometry_depth(pen.analysis)
    lines = [
        f"finger {f!r}: link {f}_link3 is {depth * 1e3:.3f} mm inside the object (geometry {f}_link3_0)"
        for f in ("f1", "f2", "f3")
    ]
    assert pen.reason == "; ".join(lines) + " (tolerance 0.200 mm)"
    assert pen.penetration == pytest.approx(depth, abs=1e-12)
    # the centre line is 0.534 mm deep (paper-notes S2), the cylinder around it deeper by its 2.5 mm radius
    centre_line = segment_depths(pen.analysis.grasp.hand, pen.analysis.q, pen.analysis.grasp.obj.position, 0.020)
    assert centre_line == pytest.approx(5.34e-4, abs=2e-6) and depth == pytest.approx(centre_line + 2.5e-3, abs=1e-12)
    # the feasible rows are ranked and equal to their own analyses
    values = {"paper_s1": float(analyze(s1).velocity(Z)), "s1_hard": float(analyze(hard).velocity(Z))}
    assert [r.name for r in result.rows[:2]] == sorted(values, key=lambda n: -values[n])
    assert [r.rank for r in result.rows[:2]] == [1, 2]
    for name, value in values.items():
        assert by[name].status == "ok" and by[name].task_value == pytest.approx(value, rel=1e-12)
    # the failing rows follow in the given order, unranked
    assert [r.name for r in result.rows[2:]] == ["lifted", "paper_s2", "typo"]
    assert all(r.rank is None for r in result.rows[2:])


def test_an_unexpected_error_is_a_failed_row_and_aborts_nothing(s1, s2, monkeypatch):
    real = compare_module.analyze

    def flaky(grasp, **kw):
        if grasp.name == "paper_s2":
            raise np.linalg.LinAlgError("SVD did not converge\n in the test")
        return real(grasp, **kw)

    monkeypatch.setattr(compare_module, "analyze", flaky)
    result = compare([s2, s1], task_direction=Z)
    bad = result.row("paper_s2")
    assert bad.status == "failed" and bad.status is Status.FAILED and bad.rank is None
    assert bad.reason == "LinAlgError: SVD did not converge in the test"
    assert result.row("paper_s1").status == "ok" and result.row("paper_s1").rank == 1


def test_penetration_tolerance_accepts_s2(s2):
    row = compare([s2], penetration_tolerance=TOL).rows[0]
    depth = geometry_depth(row.analysis)
    assert row.status == "ok" and depth < TOL
    assert sum(f"{depth * 1e3:.3f} mm inside the object" in w for w in row.warnings) == 3  # still warned of
    assert row.penetration == pytest.approx(depth, abs=1e-12)
    assert row.penetration == pytest.approx(3.034e-3, abs=1e-6)
    # just below the depth, S2 collides
    assert compare([s2], penetration_tolerance=depth - 1e-6).rows[0].status == "colliding"


def test_row_from_analysis_and_rank_rows(s1, s2):
    a1, a2 = analyze(s1), analyze(s2)
    r1 = row_from_analysis(a1, "velocity", Z)
    assert r1.status == "ok" and r1.task_value == pytest.approx(float(a1.velocity(Z)), rel=1e-15)
    assert r1.ik_residuals == {} and r1.ik_residual is None  # joints given
    r2 = row_from_analysis(a2, Metric.VELOCITY, Z, penetration_tolerance=TOL, name="two")
    assert r2.name == "two" and set(r2.ik_residuals) == {"c1", "c2", "c3"}
    assert r2.ik_residual == max(r2.ik_residuals.values()) < 1e-9
    failed = ComparisonRow("x", Status.UNREACHABLE, reason="far")
    ranked = rank_rows([r2, failed, r1], by_task=True)
    assert [(r.name, r.rank) for r in ranked] == [("paper_s1", 1), ("two", 2), ("x", None)]
    assert rank_rows([r2, failed, r1], by_task=False) == [r2, failed, r1]
    tie = rank_rows([r1, row_from_analysis(a1, "velocity", Z, name="copy")], by_task=True)
    assert [r.name for r in tie] == ["paper_s1", "copy"]  # ties keep the given order


def test_allegro_rows_equal_pinocchio():
    base = load_grasp(ALLEGRO_FILE)
    result = compare([base], task_direction=[1, 0, 0])
    row = result.rows[0]
    assert row.status == "ok" and row.ik_residual is None  # joints given
    a = row.analysis
    Q = pinocchio_velocity_form(a.grasp.hand, a.q, [c.link for c in base.contacts], a.grasp.obj.position)
    assert row.task_value == pytest.approx(1.0 / Q[0, 0], rel=1e-9)
    assert row.maximum == pytest.approx(1.0 / np.linalg.eigvalsh(Q)[0], rel=1e-9)
    # every link box is clear of the ball (closed form), the fingertip spheres touch it: no penetration
    depth = box_sphere_depths(a.grasp.hand, a.q, a.grasp.obj.position, a.grasp.obj.radius)
    assert max(depth.values()) < -1e-4 and row.penetration < 1e-9
    # the reach_over set of the comparison file: its ring's distal box enters the ball (closed form); at the
    # default 0.2 mm it is colliding, with the depth in its reason
    reach = next(r for r in dexmanip.compare(ALLEGRO_SETS_FILE).rows if r.name == "reach_over").analysis.grasp
    strict = compare([reach], task_direction=[1, 0, 0]).rows[0]
    depth = box_sphere_depths(reach.hand, strict.analysis.q, reach.obj.position, reach.obj.radius)["link_11.0_0"]
    assert strict.penetration == pytest.approx(depth, abs=1e-9) and depth > 3e-3
    assert strict.status == "colliding" and strict.task_value is not None and strict.rank is None
    assert strict.reason == (
        f"finger 'ring': link link_11.0 is {depth * 1e3:.3f} mm inside the object (geometry link_11.0_0) "
        "(tolerance 0.200 mm)"
    )


# ---------------------------------------------------------------------- output formats
def test_csv_json_markdown_and_table_carry_the_numbers(s1_vs_s2):
    result = s1_vs_s2
    rows = list(csv.DictReader(io.StringIO(result.render("csv"))))
    assert [r["name"] for r in rows] == ["paper_s1", "paper_s2"]
    for r, row in zip(rows, result.rows, strict=True):
        assert float(r["task_value"]) == row.task_value  # repr round-trips exactly
        assert float(r["max"]) == row.maximum and int(r["rank"]) == row.rank
        assert [float(r[f"max_axis_{a}"]) for a in "xyz"] == list(row.max_axis)
        assert r["status"] == "ok" and r["units"] == "m^2"
        assert float(r["penetration_m"]) == row.penetration == pytest.approx(geometry_depth(row.analysis), abs=1e-12)
        q = row.analysis.quality
        assert r["force_closure"] == str(q.force_closure).lower() and float(r["epsilon"]) == q.epsilon
    # S2's contacts, 30 deg above the equator, push down more steeply than the friction cones' atan(0.5) allow
    assert [r["force_closure"] for r in rows] == ["true", "false"]
    d = json.loads(result.render("json"))
    assert d["task_direction"] == [0.0, 0.0, 1.0] and d["units"] == "m^2" and d["name"] == "paper"
    assert [r["task_value"] for r in d["rows"]] == [r.task_value for r in result.rows]
    assert d["rows"][0]["maxima"]["force"]["units"] == "m^-2"
    md = result.render("markdown").splitlines()
    table = [line for line in md if line.startswith("|")]
    assert len(table) == 2 + 2 and "M_v(p_task) [m^2]" in table[0]
    assert "2.0080e-04" in table[2] and "1.4855e-04" in table[3]
    text = result.render("table").splitlines()
    assert text[0] == "Comparison 'paper': metric M_v (velocity) [m^2]"
    assert "ranked by M_v(p_task)" in text[1]
    assert any(line.startswith("1     paper_s1") for line in text)
    # notes are numbered once and referenced from each row
    assert "[1] angular metric: only a 1-D subspace of directions is reachable; every other direction has M = 0" in text
    assert "[2] finger 'f1': link f1_link3 is 3.034 mm inside the object (geometry f1_link3_0)" in text
    assert "[4] finger 'f3': link f3_link3 is 3.034 mm inside the object (geometry f3_link3_0)" in text
    header = next(t for t in text if t.startswith("rank"))
    assert header.split("  ")[-3:] == ["closure, epsilon", "IK residual [m]", "notes"]
    s1_line = next(t for t in text if t.startswith("1     paper_s1"))
    assert f"yes, {result.rows[0].epsilon:.3g}" in s1_line
    s2_line = next(t for t in text if t.startswith("2     paper_s2"))
    assert f"no, {result.rows[1].epsilon:.3g}" in s2_line and s2_line.endswith("[2],[3],[4],[1]")
    with pytest.raises(dexmanip.ConfigurationError, match="format 'xml' unknown"):
        result.render("xml")


def test_result_is_frozen_data(s1_vs_s2):
    assert isinstance(s1_vs_s2, ComparisonResult)
    with pytest.raises(AttributeError):
        s1_vs_s2.rows = ()  # type: ignore[misc]


def test_a_collision_the_status_names_is_not_noted_again():
    """A colliding row's reason lists its collisions; the same analysis warnings are not notes of their own."""
    result = compare([load_grasp(S2_FILE)])
    (row,) = result.rows
    assert str(row.status) == "colliding" and row.warnings
    text = result.render("table")
    notes = [line for line in text.splitlines() if line.startswith("[")]
    named = [w for w in row.warnings if w in row.reason]
    assert len(named) == 3  # S2's three links inside the ball
    for w in named:
        assert sum(w in n for n in notes) == 1  # only inside the reason's note


def test_a_comparison_files_coupling_is_used_unless_overridden(tmp_path):
    import yaml

    file = tmp_path / "free.yaml"
    sets = [{"name": "s1_hard", "file": str(S1_FILE), "model": "hard_finger"}]
    file.write_text(yaml.safe_dump({"task_direction": [1.0, 0.0, 0.0], "coupling": "free", "sets": sets}))
    grasp = load_grasp(S1_FILE, model="hard_finger")
    want = {c: float(analyze(grasp, coupling=c).metric("velocity", [1.0, 0.0, 0.0])) for c in ("pure", "free")}
    assert want["free"] > 1.03 * want["pure"]
    for override, coupling in ((None, "free"), ("pure", "pure")):
        result = dexmanip.compare(str(file), coupling=override)
        assert str(result.coupling) == coupling and result.to_dict()["coupling"] == coupling
        assert result.rows[0].task_value == pytest.approx(want[coupling], rel=1e-12)


def test_a_name_with_a_newline_and_a_pipe_keeps_one_row_in_every_format(tmp_path):
    import yaml
    from click.testing import CliRunner

    from dexmanip.cli import cli

    data = yaml.safe_load(S1_FILE.read_text())
    weird = tmp_path / "weird.yaml"
    weird.write_text(yaml.safe_dump({**data, "name": "a\nb|c"}))
    args = ["compare", str(weird), str(S2_FILE), "--task-direction", "0", "0", "1"]

    def run(fmt: str) -> str:
        res = CliRunner().invoke(cli, [*args, "--format", fmt])
        assert res.exit_code == 0, res.output
        return res.stdout

    table = run("table").splitlines()
    rule = next(i for i, line in enumerate(table) if line and set(line) == {"-", " "})
    rows = table[rule + 1 : table.index("", rule)]
    assert len(rows) == 2 and "a\\nb|c" in rows[0] and "paper_s2" in rows[1]
    assert all(line.isprintable() for line in table)
    md = [line for line in run("markdown").splitlines() if line.startswith("|")]
    assert len(md) == 4  # header, rule, two sets
    cells = [c.strip() for c in md[2 if "a\\\\nb" in md[2] else 3].replace("\\|", "\0").split("|")[1:-1]]
    assert len(cells) == len(md[0].split("|")) - 2 and "a\\\\nb\0c" in cells
    back = list(csv.DictReader(io.StringIO(run("csv"))))
    assert sorted(r["name"] for r in back) == ["a\nb|c", "paper_s2"]


@pytest.mark.parametrize("bad", [3.5, None, {"name": "x"}])
def test_a_set_that_is_not_a_grasp_is_an_error_naming_it(bad):
    with pytest.raises(dexmanip.ConfigurationError, match=r"contact set 2 is .* not a grasp") as info:
        dexmanip.compare([S1_FILE, bad])
    assert type(bad).__name__ in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(dexmanip.ConfigurationError, match=r"contact set 1 is .* not a grasp"):
        compare([bad])
